"""A model's study settings and tables: the workspace grid (:class:`WorkspaceSettings`), its named
trajectories (:class:`TrajectorySpec`, [trajectories.NAME]) and its design table ([design]:
provenance, design variables, constraints), each checked against the model's coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from .. import validate
from ..core.frozen import Frozen
from ..errors import InputError
from .fields import ModelError, as_table, frozen_array, number, numbers, safe_name, show, text
from .pose import PoseParameterisation

#: A workspace grid may have at most this many steps along one coordinate (beyond it no grid is
#: usable and the sample counts overflow).
MAX_GRID_STEPS = 1e9
#: Provenance fields of ``Manipulator.design``.
DESIGN_FIELDS = ("family", "lambda", "l0", "variables", "constraints")
#: Fields of one design variable of ``[design.variables]`` and of ``[design.constraints]``.
DESIGN_VARIABLE_FIELDS = ("default", "lower", "upper", "scale", "offset", "rotate", "description")
#: Fields of one rotation of a ``rotate`` design variable.
DESIGN_ROTATE_FIELDS = ("axis", "paths")
DESIGN_CONSTRAINTS = ("min_reachable", "max_travel", "max_lfni")


@dataclass(frozen=True, eq=False)
class WorkspaceSettings(Frozen):
    """Study settings of the reachable-space grid (Sec. 2.3, 3.1; conventions.md).

    lower, upper : (n,) pose box in pose units [m or rad], lower <= upper.
    step : (n,) grid step Delta > 0.
    window : (n,) size of the sliding window V_work (0.1 m x 0.1 rad x 0.1 rad, Eq. 31), >= 0
        and no larger than the box.

    That the steps divide the box and the window (the grid rule) is checked by
    :class:`redkin.analysis.workspace.PoseGrid`, which the model file loader builds from these settings.
    """

    lower: np.ndarray
    upper: np.ndarray
    step: np.ndarray
    window: np.ndarray

    def __post_init__(self):
        first = self.lower if isinstance(self.lower, (list, tuple, np.ndarray)) else ()
        n = len(first)
        if n == 0:
            raise ModelError("workspace.lower", f"expected a list of n pose coordinates, got {show(self.lower)}")
        for name in ("lower", "upper", "step", "window"):
            arr = numbers(getattr(self, name), f"workspace.{name}", (n,), f"{n} numbers (one per pose coordinate)")
            object.__setattr__(self, name, frozen_array(arr))
        if not (self.step > 0).all():
            raise ModelError("workspace.step", f"expected every step > 0, got {show(self.step)}")
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            counts = (self.upper - self.lower) / self.step
        if (counts > MAX_GRID_STEPS).any():
            k = int(np.argmax(counts > MAX_GRID_STEPS))
            raise ModelError(
                "workspace.step", f"step {float(self.step[k])!r} makes more than {MAX_GRID_STEPS:g} samples along "
                f"coordinate {k + 1} of the box [{float(self.lower[k])!r}, {float(self.upper[k])!r}]"
            )
        if (self.lower > self.upper).any():
            k = int(np.argmax(self.lower > self.upper))
            raise ModelError(
                "workspace", f"lower > upper for coordinate {k + 1} ({float(self.lower[k])!r} > {float(self.upper[k])!r})"
            )
        span = self.upper - self.lower
        if (self.window < 0).any() or (self.window > span + 1e-9 * np.maximum(1.0, span)).any():
            raise ModelError(
                "workspace.window",
                f"expected sizes in [0, upper - lower] = [0, {show(span)}], got {show(self.window)}",
            )


#: Named trajectory generators a model file may use in [trajectories] (:data:`redkin.cases.GENERATORS`
#: maps them to functions).
TRAJECTORY_GENERATORS = {"paper-eq33": ("z", "beta", "gamma")}  # name -> the coordinates it moves
#: Interpolations of waypoint trajectories, in the model's own coordinates.
TRAJECTORY_INTERPOLATIONS = ("linear", "cubic")
TRAJECTORY_KEYS = ("description", "generator", "window", "duration", "t", "poses", "interpolation", "samples")
MAX_TRAJECTORY_SAMPLES = 1_000_000


@dataclass(frozen=True, eq=False)
class TrajectorySpec(Frozen):
    """One named trajectory of a model ([trajectories.NAME]), validated against the model.

    Either a generator: ``generator`` (a name of :data:`TRAJECTORY_GENERATORS`, e.g. "paper-eq33",
    Eq. 33), ``window`` (a name of the model's [windows]; None: the caller gives the window) and
    ``duration`` [s]; or waypoints: ``t`` (K,) [s] strictly increasing, K >= 2, ``poses`` (K, n) in
    the model's coordinates and ``interpolation`` ("linear": piecewise linear in every coordinate;
    "cubic": the natural cubic spline through the waypoints, C2). ``samples`` (>= 2) uniform time
    samples on [t_0, t_K] (or [0, duration]); ``outside`` counts waypoints outside the workspace
    box (flagged, not refused).
    """

    name: str
    generator: str | None = None
    window: str | None = None
    duration: float | None = None
    t: np.ndarray | None = None
    poses: np.ndarray | None = None
    interpolation: str = "linear"
    samples: int = 401
    description: str = ""
    outside: int = 0

    def to_dict(self) -> dict:
        """The [trajectories.NAME] table (inverse of :func:`trajectory_spec`)."""
        doc: dict = {}
        if self.description:
            doc["description"] = self.description
        if self.generator is not None:
            doc["generator"] = self.generator
            if self.window is not None:
                doc["window"] = self.window
            doc["duration"] = float(self.duration)
        else:
            doc.update(interpolation=self.interpolation, t=self.t.tolist(), poses=self.poses.tolist())
        doc["samples"] = int(self.samples)
        return doc


def trajectory_spec(name: str, value, par: PoseParameterisation, windows: Mapping, workspace=None) -> TrajectorySpec:
    """A [trajectories.NAME] table (or a TrajectorySpec) checked against the model's coordinates
    ``par``, its ``windows`` and its ``workspace`` box; ModelError naming trajectories.NAME.FIELD."""
    at = f"trajectories.{name}"
    safe_name(name, "trajectories")
    if isinstance(value, TrajectorySpec):
        value = value.to_dict()
    doc = as_table(value, at)
    extra = sorted(set(doc) - set(TRAJECTORY_KEYS), key=str)
    if extra:
        raise ModelError(at, f"unknown field(s) {extra}; allowed: {list(TRAJECTORY_KEYS)}")
    description = text(doc.get("description", ""), f"{at}.description", one_line=True)
    try:  # a count, as everywhere (validate.count: 3.0 and "3" are refused)
        samples = validate.count(doc.get("samples", 401), f"{at}.samples", 2, MAX_TRAJECTORY_SAMPLES)
    except InputError as exc:
        raise ModelError(f"{at}.samples", str(exc).removeprefix(f"{at}.samples: ")) from None
    if "generator" in doc:
        for k in ("t", "poses", "interpolation"):
            if k in doc:
                raise ModelError(f"{at}.{k}", "give either generator (with window, duration) or waypoints (t, poses, interpolation), not both")
        gen = doc["generator"]
        if gen not in TRAJECTORY_GENERATORS:
            raise ModelError(f"{at}.generator", f"unknown generator {show(gen)}; expected one of {sorted(TRAJECTORY_GENERATORS)}")
        if tuple(par.coordinates) != TRAJECTORY_GENERATORS[gen]:
            raise ModelError(f"{at}.generator", f"{gen} is a ({', '.join(TRAJECTORY_GENERATORS[gen])}) trajectory; this model's "
                             f"coordinates are ({', '.join(par.coordinates)})")
        window = doc.get("window")
        if window is not None and (not isinstance(window, str) or window not in windows):
            raise ModelError(f"{at}.window", f"expected the name of one of the model's windows {sorted(windows)}, got {show(window)}")
        duration = number(doc.get("duration", 4.0), f"{at}.duration", "a positive time [s]")
        if not duration > 0:
            raise ModelError(f"{at}.duration", f"expected a positive time [s], got {show(doc.get('duration'))}")
        return TrajectorySpec(name, gen, window, duration, samples=samples, description=description)
    for k in ("window", "duration"):
        if k in doc:
            raise ModelError(f"{at}.{k}", "only a generator takes a window or a duration; waypoints give t and poses")
    for k in ("t", "poses"):
        if k not in doc:
            raise ModelError(at, f"expected generator = NAME or waypoints t = [...] and poses = [[...], ...]; {k} is missing")
    raw_t = doc["t"]
    size = len(raw_t) if isinstance(raw_t, (list, tuple, np.ndarray)) else -1
    t = numbers(raw_t, f"{at}.t", (max(size, 2),), "a list of at least 2 times [s]")
    if not (np.diff(t) > 0).all():
        k = int(np.argmax(~(np.diff(t) > 0)))
        raise ModelError(f"{at}.t", f"expected strictly increasing times [s], got t[{k + 1}] = {float(t[k])!r} then t[{k + 2}] = {float(t[k + 1])!r} (counted from 1)")
    n = par.n
    poses = numbers(doc["poses"], f"{at}.poses", (t.size, n), f"{t.size} poses (one per time) of {n} numbers ({par.describe()})")
    interpolation = doc.get("interpolation", "linear")
    if interpolation not in TRAJECTORY_INTERPOLATIONS:
        raise ModelError(f"{at}.interpolation", f"expected one of {list(TRAJECTORY_INTERPOLATIONS)}, got {show(interpolation)}")
    outside = 0
    if workspace is not None:
        tol = 1e-9 * np.maximum(1.0, np.abs(workspace.upper - workspace.lower))
        outside = int(np.count_nonzero(((poses < workspace.lower - tol) | (poses > workspace.upper + tol)).any(axis=1)))
    return TrajectorySpec(name, t=frozen_array(t), poses=frozen_array(poses), interpolation=interpolation, samples=samples,
                          description=description, outside=outside)



def design_table(value) -> dict:
    """The checked [design] table of a model: provenance (family (str), lambda (positive ratios), l0
    (positive length [m])), ``variables`` (:func:`_design_variables`) and ``constraints``."""
    design = as_table(value, "design")
    extra = sorted(set(design) - set(DESIGN_FIELDS), key=str)
    if extra:
        raise ModelError("design", f"unknown field(s) {extra}; allowed: {list(DESIGN_FIELDS)}")
    out = {}
    if "family" in design:
        out["family"] = text(design["family"], "design.family", empty=False, one_line=True)
    if "lambda" in design:
        lam = design["lambda"]
        size = len(lam) if isinstance(lam, (list, tuple, np.ndarray)) else -1
        arr = numbers(lam, "design.lambda", (max(size, 1),), "a list of positive ratios [-]")
        if not (arr > 0).all():
            raise ModelError("design.lambda", f"expected a list of positive ratios [-], got {show(lam)}")
        out["lambda"] = tuple(arr.tolist())
    if "l0" in design:
        l0 = number(design["l0"], "design.l0", "a positive length [m]")
        if not l0 > 0:
            raise ModelError("design.l0", f"expected a positive length [m], got {show(design['l0'])}")
        out["l0"] = l0
    if "variables" in design:
        out["variables"] = _design_variables(design["variables"])
    if "constraints" in design:
        out["constraints"] = _design_constraints(design["constraints"])
    return out


def _design_variables(value) -> dict:
    """[design.variables]: name -> {default, lower, upper, scale = [paths], offset = [paths],
    rotate = {axis, paths}} (issue #11).

    A variable x scales (value * x / default) or moves (value + x - default) the model-file numbers
    its paths name (``legs[1].joints[2].point[1]``, ``legs[*].platform``; legs and components from 1),
    or rotates the 3-vectors they name about an axis through the origin by (x - default) [rad]
    (:func:`_design_rotations`).
    """
    table = as_table(value, "design.variables")
    if not table:
        raise ModelError("design.variables", "expected at least one variable")
    out = {}
    for name, var in table.items():
        where = f"design.variables.{name}"
        safe_name(name, where)
        var = as_table(var, where)
        extra = sorted(set(var) - set(DESIGN_VARIABLE_FIELDS), key=str)
        if extra:
            raise ModelError(where, f"unknown field(s) {extra}; allowed: {list(DESIGN_VARIABLE_FIELDS)}")
        missing = [k for k in ("default", "lower", "upper") if k not in var]
        if missing:
            raise ModelError(where, f"missing field(s) {missing}")
        d, lo, hi = (number(var[k], f"{where}.{k}", "a number") for k in ("default", "lower", "upper"))
        if not lo <= d <= hi or not lo < hi:
            raise ModelError(where, f"expected lower < upper and lower <= default <= upper, got {lo}, {d}, {hi}")
        entry = {"default": d, "lower": lo, "upper": hi}
        for kind in ("scale", "offset"):
            paths = var.get(kind, [])
            if not isinstance(paths, (list, tuple)) or not all(isinstance(x, str) and x for x in paths):
                raise ModelError(f"{where}.{kind}", f"expected a list of paths such as \"legs[1].platform[2]\", got {show(paths)}")
            if paths:
                entry[kind] = tuple(paths)
        if "rotate" in var:
            entry["rotate"] = _design_rotations(var["rotate"], f"{where}.rotate")
        if not entry.get("scale") and not entry.get("offset") and not entry.get("rotate"):
            raise ModelError(where, "expected scale = [paths] or offset = [paths], or rotate = {axis = [x, y, z], paths = [...]}: "
                             "the numbers the variable changes")
        if entry.get("scale") and d == 0:
            raise ModelError(f"{where}.default", "a variable that scales needs a non-zero default")
        if "description" in var:
            entry["description"] = text(var["description"], f"{where}.description", one_line=True)
        out[name] = entry
    return out


def _design_rotations(value, where: str) -> tuple:
    """``rotate`` of a design variable: one table {axis = [x, y, z], paths = [...]} or a list of them ->
    a tuple of {"axis": (3,) unit direction, "paths": (...)}; each rotates the 3-vectors its paths name
    (points [m], directions) about ``axis`` through the origin by (x - default) [rad], right-handed."""
    tables = [value] if isinstance(value, Mapping) else value
    hint = "a table {axis = [x, y, z], paths = [\"legs[1].joints[1].point\", ...]} or a list of such tables"
    if not isinstance(tables, (list, tuple)) or not tables or not all(isinstance(t, Mapping) for t in tables):
        raise ModelError(where, f"expected {hint}, got {show(value)}")
    out = []
    for k, table in enumerate(tables, start=1):
        at = where if isinstance(value, Mapping) else f"{where}[{k}]"
        extra = sorted(set(table) - set(DESIGN_ROTATE_FIELDS), key=str)
        if extra:
            raise ModelError(at, f"unknown field(s) {extra}; allowed: {list(DESIGN_ROTATE_FIELDS)}")
        missing = [f for f in DESIGN_ROTATE_FIELDS if f not in table]
        if missing:
            raise ModelError(at, f"missing field(s) {missing}; expected {hint}")
        axis = numbers(table["axis"], f"{at}.axis", (3,), "3 numbers (a direction)")
        norm = float(np.linalg.norm(axis))
        if not norm > 0:
            raise ModelError(f"{at}.axis", f"expected a non-zero direction, got {show(table['axis'])}")
        paths = table["paths"]
        if not isinstance(paths, (list, tuple)) or not paths or not all(isinstance(x, str) and x for x in paths):
            raise ModelError(f"{at}.paths", f"expected a non-empty list of paths to 3-vectors such as "
                             f"\"legs[1].joints[1].point\", got {show(paths)}")
        out.append({"axis": tuple((axis / norm).tolist()), "paths": tuple(paths)})
    return tuple(out)


def _design_constraints(value) -> dict:
    """[design.constraints]: min_reachable (fraction of the workspace box in (0, 1]), max_travel
    (the largest actuator travel over the reachable samples, m or rad, > 0) and max_lfni (the largest
    LFNI at a reachable sample: a distance to singularity, where LFNI grows without bound)."""
    table = as_table(value, "design.constraints")
    extra = sorted(set(table) - set(DESIGN_CONSTRAINTS), key=str)
    if extra:
        raise ModelError("design.constraints", f"unknown field(s) {extra}; allowed: {list(DESIGN_CONSTRAINTS)}")
    out = {}
    if "min_reachable" in table:
        f = number(table["min_reachable"], "design.constraints.min_reachable", "a fraction in (0, 1]")
        if not 0 < f <= 1:
            raise ModelError("design.constraints.min_reachable", f"expected a fraction in (0, 1], got {f}")
        out["min_reachable"] = f
    if "max_travel" in table:
        t = number(table["max_travel"], "design.constraints.max_travel", "a positive travel (m or rad)")
        if not t > 0:
            raise ModelError("design.constraints.max_travel", f"expected a positive travel (m or rad), got {t}")
        out["max_travel"] = t
    if "max_lfni" in table:  # keeps the box away from singularity: LFNI grows without bound towards one
        e = number(table["max_lfni"], "design.constraints.max_lfni", "a positive LFNI bound [m per unit actuator error]")
        if not e > 0:
            raise ModelError("design.constraints.max_lfni", f"expected a positive LFNI bound, got {e}")
        out["max_lfni"] = e
    return out

