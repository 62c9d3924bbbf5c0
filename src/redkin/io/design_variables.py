"""Design variables (issue #11): a model's [design.variables] applied to its model-file structure.

Here until the design package takes them (issue 21: variables applied to the model object)."""

from __future__ import annotations

import copy
import re

import numpy as np

from ..errors import InputError
from ..model import Manipulator
from .files import ModelFileError
from .toml_read import model_from_dict
from .toml_write import model_to_dict

_PATH_STEP = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[(?:\*|[0-9]+)\])*)")


def _path_targets(doc, path: str, where: str) -> list[tuple[list, int | None]]:
    """The numbers a design path names: (container list, index or None for the whole vector) pairs.

    ``legs[1].joints[2].point[1]``: keys separated by '.', list indices counted from 1, ``[*]`` every
    entry; the last index (if any) picks one component of a vector.
    """
    steps = path.split(".")
    nodes = [doc]
    for k, step in enumerate(steps):
        m = _PATH_STEP.fullmatch(step)
        if m is None:
            raise ModelFileError(f"{where}: {path!r}: expected keys and [index] (from 1) or [*], e.g. legs[1].platform[2]")
        key, indices = m.group(1), re.findall(r"\[(\*|[0-9]+)\]", m.group(2))
        nxt = []
        for node in nodes:
            if not isinstance(node, dict) or key not in node:
                raise ModelFileError(f"{where}: {path!r}: no field {key!r} there")
            nxt.append(node[key])
        nodes = nxt
        last = k == len(steps) - 1
        for j, ix in enumerate(indices):
            if last and j == len(indices) - 1 and ix != "*":  # a component of the vectors reached
                i = int(ix) - 1
                out = []
                for node in nodes:
                    if not isinstance(node, list) or not 0 <= i < len(node) or not isinstance(node[i], (int, float)):
                        raise ModelFileError(f"{where}: {path!r}: index {ix} does not name a number (counted from 1)")
                    out.append((node, i))
                return out
            nxt = []
            for node in nodes:
                if not isinstance(node, list):
                    raise ModelFileError(f"{where}: {path!r}: {key!r} is not a list")
                if ix == "*":
                    nxt.extend(node)
                elif 1 <= int(ix) <= len(node):
                    nxt.append(node[int(ix) - 1])
                else:
                    raise ModelFileError(f"{where}: {path!r}: index {ix} outside 1..{len(node)}")
            nodes = nxt
    out = []
    for node in nodes:
        if not isinstance(node, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in node):
            raise ModelFileError(f"{where}: {path!r}: does not name a number or a vector of numbers")
        out.extend((node, i) for i in range(len(node)))
    return out


def _rotate_targets(doc, path: str, where: str) -> list[list]:
    """The 3-vectors a ``rotate`` path names (each a list of 3 numbers, edited in place): a point or a
    direction (``legs[1].joints[1].point``, ``legs[*].platform``), or every direction of a list
    (``legs[1].joints[1].axes[*]``); a single component is refused (a rotation moves whole vectors)."""
    try:
        pairs = _path_targets(doc, path, where)
    except ModelFileError as exc:
        raise ModelFileError(f"{exc} (rotate names whole 3-vectors; for a list of directions such as axes write axes[*])") from None
    vectors: dict = {}
    for c, i in pairs:
        vectors.setdefault(id(c), (c, set()))[1].add(i)
    for c, idx in vectors.values():
        if len(c) != 3 or idx != {0, 1, 2}:
            raise ModelFileError(f"{where}: {path!r}: rotate needs whole 3-vectors (a point [m] or a direction), "
                                 f"not {'a component' if len(idx) == 1 else f'a vector of {len(c)} numbers'}")
    return [c for c, _ in vectors.values()]


def rotation_about(axis, angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` [rad] about the unit ``axis`` (3,) through the origin, right-handed
    (Rodrigues: R = I + sin(a) [k]x + (1 - cos(a)) [k]x^2)."""
    k = np.asarray(axis, float)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


#: A P joint runs along the line of its neighbours' centres when |sin| of the angle is below this.
ALONG_LINE_TOL = 1e-9


def _reaim_prismatic(doc: dict, before: dict) -> None:
    """After a design edit, a P joint of a joint chain that ran along the line of its neighbouring joints'
    centres (a UPS, RPR, UPU leg: the actuator is the joint-centre distance) still does: its axis turns to
    the new line (same sense) and its reference value changes by the change of the distance. A P joint
    whose neighbours did not move, or that was off that line (an offset slider), is left as written."""
    for leg, old in zip(doc.get("legs") or [], before.get("legs") or []):
        joints, was = leg.get("joints"), old.get("joints")
        if not isinstance(joints, list):
            continue
        for k in range(1, len(joints) - 1):
            j, prev, nxt = joints[k], joints[k - 1], joints[k + 1]
            if j.get("type") != "P" or "point" not in prev or "point" not in nxt:
                continue
            d0 = np.subtract(was[k + 1]["point"], was[k - 1]["point"])
            d1 = np.subtract(nxt["point"], prev["point"])
            if np.array_equal(d0, d1) or not np.linalg.norm(d0) > 0 or not np.linalg.norm(d1) > 0:
                continue
            a = np.asarray(was[k]["axis"], float)
            a = a / np.linalg.norm(a)
            u0 = d0 / np.linalg.norm(d0)
            if np.linalg.norm(np.cross(a, u0)) > ALONG_LINE_TOL:
                continue  # an offset slider: its axis is a design choice of its own
            sense = 1.0 if a @ u0 > 0 else -1.0
            j["axis"] = (sense * d1 / np.linalg.norm(d1)).tolist()
            if "value" in j:
                j["value"] = float(was[k]["value"]) + sense * float(np.linalg.norm(d1) - np.linalg.norm(d0))


def design_form(model: Manipulator) -> str:
    """How design paths address the model: 'distance' (legs[i].base / .platform, three-letter legs)
    for a model of distance legs with an explicit pattern, else 'auto' (the file's joint chains)."""
    try:
        model_to_dict(model, "distance")
        return "distance"
    except InputError:
        return "auto"


def design_builder(model: Manipulator):
    """x (k,) -> the model with its [design.variables] applied (issue #11).

    Each variable scales (value * x / default) or moves (value + x - default) the numbers its paths
    name in the model's TOML structure (:func:`design_form`), or rotates the 3-vectors its ``rotate``
    paths name about the axis through the origin by (x - default) [rad] (:func:`rotation_about`;
    rotations apply after the scales and offsets). A P joint between two joint centres that ran along
    their line keeps doing so (:func:`_reaim_prismatic`). x = the defaults gives the model back.
    The result's [design] table carries x as the new defaults (and, for the RPU-UPR-2UPU family,
    the lambda read back from the geometry), so a written optimum is a model file to start from.
    """
    variables = dict(model.design.get("variables") or {})
    form = design_form(model)
    base = model_to_dict(model, form)
    names = list(variables)
    for name in names:  # every path is checked once, before any optimisation
        for kind in ("scale", "offset"):
            for path in variables[name].get(kind, ()):
                _path_targets(copy.deepcopy(base), path, f"design.variables.{name}.{kind}")
        for k, rot in enumerate(variables[name].get("rotate", ()), start=1):
            for path in rot["paths"]:
                _rotate_targets(copy.deepcopy(base), path, f"design.variables.{name}.rotate[{k}].paths")

    def build(x) -> Manipulator:
        doc = copy.deepcopy(base)
        targets, turns = [], []
        for name, value in zip(names, np.asarray(x, float)):
            var = variables[name]
            for path in var.get("scale", ()):
                targets += [(c, i, "scale", value / var["default"]) for c, i in _path_targets(doc, path, name)]
            for path in var.get("offset", ()):
                targets += [(c, i, "offset", value - var["default"]) for c, i in _path_targets(doc, path, name)]
            for rot in var.get("rotate", ()):
                if value != var["default"]:
                    R = rotation_about(rot["axis"], value - var["default"])
                    turns += [(v, R) for path in rot["paths"] for v in _rotate_targets(doc, path, name)]
        for c, i, kind, f in targets:  # every target is found before any change
            c[i] = c[i] * f if kind == "scale" else c[i] + f
        for v, R in turns:
            v[:] = (R @ np.asarray(v, float)).tolist()
        if targets or turns:
            _reaim_prismatic(doc, base)
        doc["design"]["variables"] = {
            n: {**variables[n], "default": float(v)} for n, v in zip(names, np.asarray(x, float))}
        built = model_from_dict(doc, f"model {model.name!r} at design {np.round(np.asarray(x, float), 6).tolist()}")
        if form == "distance" and model.reference is not None:
            built = built.replace(reference=model.reference)
        if built.design.get("family") == "rpu-upr-2upu" and "lambda" in built.design:
            from ..model import design_vector
            built = built.replace(design={**built.design, "lambda": design_vector(built).tolist()})
        return built

    return build


def design_problem(model: Manipulator, max_memory=None):
    """The :class:`redkin.design.ModelDesignProblem` of a model's [design] table."""
    from ..design import ModelDesignProblem

    return ModelDesignProblem(model, design_builder(model), max_memory)
