"""Design variables applied to the model object (issue #11; issue 21: not to its model-file text).

A variable x of ``[design.variables]`` (docs/model-files.md) scales (value * x / default) or moves
(value + x - default) the numbers its paths name, or turns the 3-vectors its ``rotate`` paths name
about an axis through the origin by x - default [rad] (:func:`rotation_about`), rotations after the
scales and offsets. A path names numbers of the model file: ``legs[2].joints[1].point[3]``,
``legs[*].platform`` (:func:`path_targets`), for a model of distance legs under an explicit pattern in
the three-letter form (:func:`design_form`), else as joint chains.

:class:`DesignVariables` resolves every path once, to the targets it names in the model's own data
(a leg's base or platform point, a joint's point, axis, axes or value, the tool, ...) and the edits in
the order they apply. That one resolution has two implementations:

- :meth:`DesignVariables.model`: x (k,) -> the Manipulator, the edits applied to the objects they name
  and only those rebuilt through their constructors (a joint, its leg, the derived motion when a
  constraining leg changed, then ``Manipulator.replace``), checked as the model-file loader checks them
  (a refused design is one ModelFileError naming the field, as in a model file);
- :meth:`DesignVariables.points`: X (D, k) -> the joint centres A, B (D, m, 3) of a batch of designs of
  a distance-leg model at once (what :mod:`redkin.explore.batched` evaluates in one kernel call).

Both apply the same float operations in the same order, and equal the model-file semantics (the file's
numbers edited and read again) bit for bit (tests/test_design_variables.py, tests/test_explore.py).
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np

from ..chains import DerivedMotion
from ..errors import InputError
from ..cases.paper import design_vector
from ..model import JointAxis, Manipulator, ModelError, WorkspaceSettings, numbers
from ..model.legs import as_chain_leg
from ..model.pose import DerivedPose
from ..io import ModelFileError, model_to_dict
from ..io.toml_read import accelerated, chain_leg, check_grid, file_error, make_joint, probe_poses

_PATH_STEP = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[(?:\*|[0-9]+)\])*)")


def path_targets(doc, path: str, where: str) -> list[tuple[list, int]]:
    """The numbers a design path names in a model file's structure ``doc``: (vector, component) pairs.

    ``legs[1].joints[2].point[1]``: keys separated by '.', list indices counted from 1, ``[*]`` every
    entry; the last index (if any) picks one component of a vector, else every component is named.
    ModelFileError naming ``where`` and the path for anything else.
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


def rotate_targets(doc, path: str, where: str) -> list[list]:
    """The 3-vectors a ``rotate`` path names in ``doc``: a point or a direction (``legs[1].joints[1].point``,
    ``legs[*].platform``), or every direction of a list (``legs[1].joints[1].axes[*]``); a single component
    is refused (a rotation moves whole vectors)."""
    try:
        pairs = path_targets(doc, path, where)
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


def variable_meaning(variable: dict) -> str:
    """What the value x of a ``[design.variables]`` entry is, for people: "dimensionless (its numbers
    times x / 1; 1 as in the file)" where it scales, "angle [rad]" where it turns, "offset [m]" where it
    moves points, joined where it does several (docs/model-files.md: a scale is dimensionless, an
    offset has the unit of the numbers it moves, a rotation is in rad)."""
    kinds = [k for k in ("scale", "offset", "rotate") if variable.get(k)]
    points = all(re.search(r"(point|platform|base|tool)(\[[0-9*]+\])?$", path) for path in variable.get("offset", ()))
    default = f"{float(variable.get('default', 1.0)):g}"
    said = {"scale": f"dimensionless (its numbers times x / {default}; {default} as in the file)",
            "offset": "offset [m]" if points else "offset [m or rad, as the numbers it moves]", "rotate": "angle [rad]"}
    return " and ".join(said[k] for k in kinds)


def design_form(model: Manipulator) -> str:
    """How design paths address the model: 'distance' (legs[i].base / .platform, three-letter legs)
    for a model of distance legs with an explicit pattern, else 'auto' (the file's joint chains)."""
    try:
        model_to_dict(model, "distance")
        return "distance"
    except InputError:
        return "auto"


def _vectors(doc, path=()) -> dict:
    """id -> (key path (a tuple), the list) of every list of numbers in ``doc``: the vectors a path can name."""
    out = {}
    items = doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else ()
    for key, value in items:
        if isinstance(value, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            out[id(value)] = (path + (key,), value)
        elif isinstance(value, (dict, list)):
            out.update(_vectors(value, path + (key,)))
    return out


def _joint_fields(joint, values, limits, actuated: bool) -> dict:
    """A joint's fields as a model file names them (what :func:`redkin.io.toml_read.make_joint` checks)."""
    k = joint.n_coords
    fields = joint.fields()
    if k:
        fields["value"] = float(values[0]) if k == 1 else values.tolist()
    if limits is not None:
        fields["limits"] = limits[0].tolist() if k == 1 else limits.tolist()
    if actuated:
        fields["actuated"] = True
    return fields


def _reaimed(chain, after: list) -> dict:
    """{joint index: (axis (3,), value [m])} of every P joint of ``chain`` that ran along the line of its
    neighbours' centres (a UPS, RPR, UPU leg: the actuator is the joint-centre distance) and still does
    with the joint points ``after`` (each (3,) or None): its axis turns to the new line (same sense), its
    reference value changes by the change of the distance. A P joint whose neighbours did not move, or
    that was off that line (an offset slider: its axis is a design choice of its own), is left."""
    joints, out = chain.joints, {}
    starts = np.cumsum([0] + [j.n_coords for j in joints])
    for k in range(1, len(joints) - 1):
        prev, nxt = getattr(joints[k - 1], "point", None), getattr(joints[k + 1], "point", None)
        if joints[k].letter != "P" or prev is None or nxt is None:
            continue
        d0 = np.subtract(nxt, prev)
        d1 = np.subtract(after[k + 1], after[k - 1])
        if np.array_equal(d0, d1) or not np.linalg.norm(d0) > 0 or not np.linalg.norm(d1) > 0:
            continue
        a = np.asarray(joints[k].direction, float)
        a = a / np.linalg.norm(a)
        u0 = d0 / np.linalg.norm(d0)
        if np.linalg.norm(np.cross(a, u0)) > ALONG_LINE_TOL:
            continue
        sense = 1.0 if a @ u0 > 0 else -1.0
        value = float(chain.home_values[starts[k]]) + sense * float(np.linalg.norm(d1) - np.linalg.norm(d0))
        out[k] = ((sense * d1 / np.linalg.norm(d1)).tolist(), value)
    return out


class DesignVariables:
    """The [design.variables] of ``model``, resolved once (see the module docstring).

    ``names`` (k,) and ``defaults`` (k,) the variables; ``DesignVariables(model)(x)`` is :meth:`model`.
    A path that names no number (a field that is not there, an index outside its list) is refused here,
    before any design, with a ModelFileError naming ``design.variables.NAME.scale`` (or ``.offset``,
    ``.rotate[k].paths``) and the path.
    """

    def __init__(self, model: Manipulator):
        if not isinstance(model, Manipulator):
            raise InputError(f"model: expected a Manipulator, got {type(model).__name__}")
        self.base = model
        self.variables = dict(model.design.get("variables") or {})
        self.names = tuple(self.variables)
        self.defaults = np.array([float(v["default"]) for v in self.variables.values()])
        self.form = design_form(model)
        doc = model_to_dict(model, self.form)  # the address space of the paths: the model file's numbers, once
        vectors = _vectors(doc)
        self.ops, self.turns = [], []  # (vector key, component, variable, 'scale' | 'offset'); (variable, axis, keys)
        for v, name in enumerate(self.names):
            var = self.variables[name]
            for kind in ("scale", "offset"):
                for path in var.get(kind, ()):
                    self.ops += [(vectors[id(c)][0], i, v, kind) for c, i in path_targets(doc, path, f"design.variables.{name}.{kind}")]
            for k, rot in enumerate(var.get("rotate", ()), start=1):
                keys = [vectors[id(c)][0] for path in rot["paths"]
                        for c in rotate_targets(doc, path, f"design.variables.{name}.rotate[{k}].paths")]
                self.turns.append((v, rot["axis"], keys))
        named = {key for key, *_ in self.ops} | {key for *_, keys in self.turns for key in keys}
        self.start = {  # every named vector as the file has it
            key: np.array(c, float) for key, c in vectors.values() if key in named}
        # each leg as its [[legs]] entry has it: a three-letter entry as its distance form (a Leg, edited
        # through its fields), a chain entry as the chain leg; and the platform point [m] that entry names
        # (a chain leg's: home_R^T (last joint point - home_r))
        self.legs, self.platforms, self.three_letter = [], [], []
        forms = model.distance_legs + (None,) * len(model.passive_legs)
        for leg, form, entry in zip(model.legs + model.passive_legs, forms, doc["legs"]):
            self.three_letter.append(isinstance(entry.get("joints"), str))
            self.legs.append(form if self.three_letter[-1] else leg)
            self.platforms.append(entry.get("platform"))
        self.batched = self._batchable()

    def _batchable(self) -> bool:
        """Whether :meth:`points` serves: a distance-leg model whose variables only scale or offset base /
        platform components, the file's numbers being the model's joint centres."""
        m = self.base
        if not self.ops or self.turns or self.form != "distance" or not m.is_explicit_distance:
            return False
        if any(len(key) != 3 or key[0] != "legs" or key[2] not in ("base", "platform") for key, *_ in self.ops):
            return False
        return all(np.array_equal(a, (m.base_points if key[2] == "base" else m.platform_points)[key[1]]) for key, a in self.start.items())

    # ------------------------------------------------------------ the batched implementation

    def points(self, X) -> tuple[np.ndarray, np.ndarray]:
        """X (D, k) -> platform points A (D, m, 3) (platform frame) and base points B (D, m, 3) [m] of the
        designs X of a distance-leg model (when ``batched``), bit for bit those of :meth:`model`."""
        if not self.batched:
            raise InputError(f"model {self.base.name!r}: its design variables change more than base / platform points")
        X = np.atleast_2d(np.asarray(X, float))
        P = {side: np.repeat(np.asarray(pts, float)[None], X.shape[0], axis=0)
             for side, pts in (("platform", self.base.platform_points), ("base", self.base.base_points))}
        for (_, leg, side), i, v, kind in self.ops:
            if kind == "scale":
                P[side][:, leg, i] = P[side][:, leg, i] * (X[:, v] / self.defaults[v])
            else:
                P[side][:, leg, i] = P[side][:, leg, i] + (X[:, v] - self.defaults[v])
        return P["platform"], P["base"]

    # ------------------------------------------------------------ the object implementation

    def edited(self, x) -> dict:
        """key path -> (len,) array: the vectors the variables name at design x (k,), after the scales and
        offsets in order, then the rotations of the variables away from their default."""
        x = np.asarray(x, float)
        out = {key: a.copy() for key, a in self.start.items()}
        for key, i, v, kind in self.ops:
            a = out[key]
            a[i] = a[i] * (x[v] / self.defaults[v]) if kind == "scale" else a[i] + (x[v] - self.defaults[v])
        for v, axis, keys in self.turns:
            if x[v] != self.defaults[v]:
                R = rotation_about(axis, x[v] - self.defaults[v])
                for key in keys:
                    out[key] = R @ out[key]
        return out

    def __call__(self, x) -> Manipulator:
        return self.model(x)

    def model(self, x) -> Manipulator:
        """The manipulator of design x (k,): the base model with the variables applied and its [design]
        defaults at x (for the RPU-UPR-2UPU family also the lambda read back from the geometry). A refused
        geometry is a ModelFileError naming the design and the field, as in a model file."""
        x = np.asarray(x, float)
        m = self.base
        origin = f"model {m.name!r} at design {np.round(x, 6).tolist()}"
        edits: dict = {}  # top-level key -> {the rest of the key path: vector}
        for key, value in self.edited(x).items():
            edits.setdefault(key[0], {})[key[1:]] = value
        par, reference, home = m.parameterisation, m.reference, None
        if ("reference",) in edits.get("motion", {}):
            home, reference = self._home(edits["motion"][("reference",)], origin)
        accelerate = self.form == "auto" and not isinstance(par, DerivedPose) and reference is not None
        own, legs, probes = m.legs + m.passive_legs, [], None
        for i, written in enumerate(self.legs):
            leg = self._leg(i, written, {key[1:]: v for key, v in edits.get("legs", {}).items() if key[0] == i}, home, origin)
            if leg is written:
                leg = own[i]  # unchanged: the model's own leg (a distance leg written as a chain stays one)
            elif accelerate:  # a leg under an explicit pattern: with its distance form, as the loader reads it
                if probes is None:
                    ws = {"lower": m.workspace.lower, "upper": m.workspace.upper} if m.workspace is not None else None
                    probes = probe_poses(par, reference, dict(m.poses), ws)
                try:
                    leg = as_chain_leg(leg, *(home if home is not None else m.reference_frame()))
                except ModelError as exc:
                    raise file_error(exc, origin, legs + [leg]) from None
                leg = accelerated(leg, par, probes, origin, i + 1)
            legs.append(leg)
        changes = self._fields(x, edits, home, reference)
        if any(a is not b for a, b in zip(legs, own)) or home is not None:
            changes["legs"] = tuple(leg for leg in legs if leg.actuated)
            changes["passive_legs"] = tuple(leg for leg in legs if not leg.actuated)
            if isinstance(par, DerivedPose):
                changes["parameterisation"] = self._motion(legs, home, reference, origin)
        try:
            if "workspace" in edits:
                ws = edits["workspace"]
                changes["workspace"] = WorkspaceSettings(**{k: ws[(k,)].tolist() if (k,) in ws else getattr(m.workspace, k)
                                                            for k in ("lower", "upper", "step", "window")})
            built = m.replace(**changes)
        except ModelError as exc:
            raise file_error(exc, origin, legs) from None
        if "workspace" in edits:
            check_grid(built.workspace, origin)
        if built.design.get("family") == "rpu-upr-2upu" and "lambda" in built.design:
            built = built.replace(design={**built.design, "lambda": design_vector(built).tolist()})
        return built

    def _home(self, ref, origin: str):
        """(the home frame (R (3, 3), r (3,)), the Manipulator's reference) at an edited reference pose."""
        par = self.base.parameterisation
        if isinstance(par, DerivedPose):
            description, n, what = par.motion.description, 6, f"6 numbers {list(par.motion.description.coordinates)}"
        else:
            description, n, what = par, par.n, f"{par.n} numbers ({par.describe()})"
        try:
            ref = numbers(ref.tolist(), "reference", (n,), what)
        except ModelError as exc:
            raise ModelFileError(f"{origin}: motion.reference: {exc.detail}") from None
        r, R, _, _ = description.frames(ref)
        return (R, r), ref

    def _fields(self, x, edits: dict, home, reference) -> dict:
        """The Manipulator fields other than the legs that design x changes (its [design] table always)."""
        m = self.base
        design = {**m.design, "variables": {n: {**self.variables[n], "default": float(v)} for n, v in zip(self.names, x)}}
        if ("lambda",) in edits.get("design", {}):
            design["lambda"] = edits["design"][("lambda",)].tolist()
        changes = {"design": design}
        if home is not None and not isinstance(m.parameterisation, DerivedPose):
            changes["reference"] = reference.tolist()
        for key in ("tool", "theta"):
            if key in edits:
                changes[key] = edits[key][()].tolist()
        if "poses" in edits:
            changes["poses"] = {k: edits["poses"][(k,)].tolist() if (k,) in edits["poses"] else v for k, v in m.poses.items()}
        if "windows" in edits:
            w = edits["windows"]
            changes["windows"] = {k: tuple(w[(k, side)].tolist() if (k, side) in w else v for side, v in zip(("lower", "upper"), lohi))
                                  for k, lohi in m.windows.items()}
        if "trajectories" in edits:
            changes["trajectories"] = dict(m.trajectories)
            for name in {key[0] for key in edits["trajectories"]}:
                spec = m.trajectories[name].to_dict()
                for key, v in edits["trajectories"].items():
                    if key[0] == name and len(key) == 2:
                        spec[key[1]] = v.tolist()
                    elif key[0] == name:
                        spec[key[1]][key[2]] = v.tolist()
                changes["trajectories"][name] = spec
        return changes

    def _motion(self, legs, home, reference, origin: str):
        """The derived motion of the design's legs: rebuilt when a constraining leg (fewer than 6 joint
        coordinates) changed or the reference moved, else the model's own."""
        m = self.base
        par = m.parameterisation
        R0, r0 = home if home is not None else m.reference_frame()
        try:
            chains = [as_chain_leg(leg, R0, r0).chain for leg in legs]
            own = m.legs + m.passive_legs
            if home is None and not any(c.n_coords < 6 for c, a, b in zip(chains, legs, own) if a is not b):
                return par
            motion = par.motion
            return DerivedPose(DerivedMotion(motion.description, motion.independent, tuple(c for c in chains if c.n_coords < 6),
                                             reference if home is not None else motion.reference))
        except InputError as exc:
            raise ModelFileError(f"{origin}: motion: {str(exc).removeprefix('motion: ')}") from None

    def _leg(self, i: int, leg, edits: dict, home, origin: str):
        """Leg i (0-based, the file's order) with ``edits`` (its key paths -> vectors), rebuilt through its
        constructors, or the leg itself when nothing of it changed."""
        if not edits and home is None:
            return leg
        where = f"legs[{i + 1}]"
        if self.three_letter[i]:  # a distance Leg: its fields edited
            axes = {}
            for side in ("base_axes", "platform_axes"):
                if any(key[0] == side for key in edits):
                    new = []
                    for j, ax in enumerate(getattr(leg, side)):
                        if (side, j, "vector") not in edits:
                            new.append(ax)
                            continue
                        try:
                            new.append(JointAxis(ax.frame, edits[(side, j, "vector")].tolist()))
                        except ModelError as exc:
                            raise ModelFileError(f"{origin}: {where}.{side}[{j + 1}].{exc.field}: {exc.detail}") from None
                    axes[side] = tuple(new)
            given = lambda key, value: edits[(key,)].tolist() if (key,) in edits else value  # noqa: E731
            try:
                return dataclasses.replace(leg, base_point=given("base", leg.base_point), stroke=given("stroke", leg.stroke),
                                           platform_point=given("platform", leg.platform_point), **axes)
            except ModelError as exc:
                raise ModelFileError(f"{origin}: {where}.{exc.field}: {exc.detail}") from None
        chain = leg.chain
        after = [edits.get(("joints", k, "point"), getattr(j, "point", None)) for k, j in enumerate(chain.joints)]
        turned = _reaimed(chain, after)
        parts, s = [], 0
        for k, joint in enumerate(chain.joints):
            n = joint.n_coords
            values = chain.home_values[s:s + n]
            limits = leg.limits[s:s + n] if leg.limits is not None else None
            limits = limits if limits is not None and np.isfinite(limits).any() else None  # as a file writes them
            actuated = any(s <= a < s + n for a in chain.actuators)
            s += n
            changed = {key[2:]: v for key, v in edits.items() if key[:2] == ("joints", k)}
            if not changed and k not in turned:
                parts.append((joint, values, actuated, limits))
                continue
            if set(changed) == {("point",)} and k not in turned and np.isfinite(changed[("point",)]).all():
                # only its (finite) point moved: the joint's own constructor, given the other fields as it
                # holds them (what make_joint gives from them written out and read again, without the reading)
                parts.append((dataclasses.replace(joint, point=changed[("point",)]), values, actuated, limits))
                continue
            fields = _joint_fields(joint, values, limits, actuated)
            for key, v in changed.items():  # point, axis, value (k > 1), limits (k = 1): a vector; axes, limits rows
                if len(key) == 1:
                    fields[key[0]] = v.tolist()
                else:
                    fields[key[0]][key[1]] = v.tolist()
            if k in turned:
                fields["axis"], fields["value"] = turned[k]
            parts.append(make_joint("rigid" if joint.letter == "-" else joint.letter, fields, origin, f"{where}.joints[{k + 1}]"))
        platform = edits[("platform",)].tolist() if ("platform",) in edits else self.platforms[i]
        rng = edits[("range",)].tolist() if ("range",) in edits else leg.range
        frame = home if home is not None else (chain.home_R, chain.home_r)
        return chain_leg(leg.name, parts, platform, rng, leg.mode, leg.label, frame, origin, i + 1)
