"""Monte Carlo TCP-error simulation (paper Sec. 3.2, 3.3, 4.2; Algorithms 1-3).

Joint errors act on the position-controlled chains only; the force-controlled
chain contributes none. The perturbed pose is the EXACT forward kinematics of
the perturbed lengths of the position-controlled chains (Algorithm 1, line 8),
solved by batched Newton and checked per solve; the TCP error is
e = TCP(p) - TCP(p_r) [m] in the base frame. The linear map of Eq. (25)
gives the prediction the simulation is compared with:

    rms(e_k) ~= sqrt(sum_j (Lambda_k J_t J_be^-1)_kj^2 s_j^2),   s_j = std of leg j's error.

Every actuator's error is drawn in its own unit (issue #10): a length [m] for a P actuator, an
angle [rad] for an R one (model.actuator_units); JointErrorModel holds a bound per unit (or per
actuator) and refuses a model whose units it has no bound for, so a length bound is never taken for
an angle. Theta (Eq. 23) stays a dimensionless relative weight: s_j = theta_j bound_j / sqrt(3)
(uniform) or theta_j sigma_j (normal), in actuator j's unit.

Statistics follow conventions.md ("Error simulations").
"""

from __future__ import annotations

from collections import abc
from dataclasses import dataclass, field

import numpy as np

from .. import validate
from ..core.linalg import inverse_or_singular_T
from ..errors import InputError, NoUsableDataError, require_memory
from .indices import counterpart_subsets, first_minimiser, force_label, force_legs, tcp_error_gains
from .kinematics import FK_STATUS, compiled_fk_plan, DIVERGE_FACTOR, divergence_size, forward_kinematics, inverse_kinematics, kinematic_state, least_squares_pose, tcp_position
from ..model import Manipulator
from ..validate import count, seed_value
from .workspace import CLOSURE, JOINT_LIMIT, SINGULAR, STROKE, evaluate_poses

#: Why a drawn pose or a trajectory sample is left out of the statistics, by priority (the first
#: that applies is counted): the pose itself, then the counterpart in position control, then the
#: exact forward kinematics of the perturbed lengths (its FK_STATUS name follows the colon).
EXCLUDED_STROKE = "stroke limit violated"
EXCLUDED_JOINT = "passive-joint limit violated"
EXCLUDED_SINGULAR = "every counterpart singular"
EXCLUDED_COUNTERPART = "position-controlled counterpart singular"
EXCLUDED_FK = "forward kinematics failed"
EXCLUDED_CLOSURE = "the motion or a leg does not close"

#: Upper bounds of the counts (the memory estimate usually refuses far less).
MAX_POSES, MAX_DRAWS, MAX_RUNS, MAX_SAMPLES = 10**9, 10**7, 10**7, 10**8

# ---------------------------------------------------------------- joint errors


#: Units an actuator error may be written in: suffix -> (SI unit of the actuator, factor to SI).
#: A P actuator's value is a length [m]; an R actuator's an angle [rad] (model.actuator_units).
ERROR_UNITS = {"m": ("m", 1.0), "mm": ("m", 1e-3), "um": ("m", 1e-6),
               "rad": ("rad", 1.0), "mrad": ("rad", 1e-3), "urad": ("rad", 1e-6), "deg": ("rad", np.pi / 180.0)}
#: How people read each SI actuator unit in tables and lines: (unit shown, factor from SI).
SHOWN_UNIT = {"m": ("mm", 1e3), "rad": ("mrad", 1e3)}
ERRORS_FORM = ("KIND:SPEC with KIND uniform (bound) or normal (sigma); SPEC a length bound in m for "
               "models whose actuators are all lengths (uniform:1e-4), one bound per unit "
               "(uniform:1e-4m,2e-4rad), or one per actuator (uniform:1e-4,1e-4,2e-4rad; a bare number is in m); "
               "units m, mm, um, rad, mrad, urad, deg")


def _positive(value, what: str) -> float:
    try:
        ok = not isinstance(value, (bool, np.bool_)) and bool(np.isfinite(value) and value > 0)
    except TypeError:
        ok = False
    if not ok:
        raise InputError(f"errors: {what} must be a positive finite number, got {value!r}")
    return float(value)


def _legs_text(legs) -> str:
    return ",".join(str(i + 1) for i in legs)


@dataclass(frozen=True)
class JointErrorModel:
    """Independent actuator errors of the position-controlled chains, each in its actuator's unit.

    kind : "uniform" (on [-bound, bound]) or "normal" (sigma = bound).
    scale : [m] the bound of a length (P) actuator, 1e-4 m (0.1 mm) by default, the paper's (Sec. 3.2);
        None: not given (then the model must have no P actuator).
    angle_scale : [rad] the bound of an angle (R) actuator; None (default): not given, and a model
        with an R actuator is refused (:meth:`actuator_scales`) rather than given a length as an angle.
    per_actuator : optional ((value, unit), ...), one per actuator in leg order, value in SI of its
        unit ("m" or "rad"); overrides scale and angle_scale and must match the model's actuator units.
    The error of actuator i is bound_i * theta_i * u, u uniform on [-1, 1] or standard normal: the
    Theta weights (Eq. 23) are dimensionless relative weights, the bound carries the unit.
    """

    kind: str = "uniform"
    scale: float | None = 1e-4
    angle_scale: float | None = None
    per_actuator: tuple | None = None

    def __post_init__(self):
        if not isinstance(self.kind, str) or self.kind not in ("uniform", "normal"):
            raise InputError(f"errors: kind must be 'uniform' or 'normal', got {self.kind!r}")
        if self.scale is not None:
            try:
                ok = not isinstance(self.scale, (bool, np.bool_)) and bool(np.isfinite(self.scale) and self.scale > 0)
            except TypeError:
                ok = False
            if not ok:
                raise InputError(f"errors: scale must be a positive finite length [m], got {self.scale!r}")
        if self.angle_scale is not None:
            _positive(self.angle_scale, "angle_scale (an angle [rad])")
        if self.per_actuator is not None:
            try:
                pairs = tuple((_positive(v, f"the bound of actuator {i + 1}"), u)
                              for i, (v, u) in enumerate(self.per_actuator))
            except (TypeError, ValueError) as exc:
                if isinstance(exc, InputError):
                    raise
                raise InputError(f"errors: per_actuator must be ((value, 'm' or 'rad'), ...), got {self.per_actuator!r}") from None
            if not pairs or any(u not in ("m", "rad") for _, u in pairs):
                raise InputError(f"errors: per_actuator must be ((value, 'm' or 'rad'), ...), got {self.per_actuator!r}")
            object.__setattr__(self, "per_actuator", pairs)
        elif self.scale is None and self.angle_scale is None:
            raise InputError("errors: give a length bound (scale [m]), an angle bound (angle_scale [rad]) or per_actuator")

    @classmethod
    def parse(cls, text: str) -> "JointErrorModel":
        """The error model of ``text`` (the CLI's --errors form, :data:`ERRORS_FORM`), InputError otherwise.

        uniform:1e-4 -> scale 1e-4 m; uniform:1e-4m,2e-4rad (or 0.1mm,0.2mrad) -> a bound per unit;
        uniform:1e-4,1e-4,2e-4rad -> a bound per actuator (a bare number is a length in m)."""
        if not isinstance(text, str) or not text.strip():
            raise InputError(f"errors: expected {ERRORS_FORM}, got {text!r}")
        kind, colon, spec = text.strip().partition(":")
        if not colon or not spec.strip():
            raise InputError(f"errors: expected {ERRORS_FORM}, got {text!r}")
        items = []
        for item in spec.split(","):
            item = item.strip().lower()
            number = item.rstrip("abcdefghijklmnopqrstuvwxyz")
            suffix = item[len(number):]
            if suffix and suffix not in ERROR_UNITS:
                raise InputError(f"errors: unknown unit {suffix!r} in {text!r}; expected {ERRORS_FORM}")
            try:
                value = float(number)
            except ValueError:
                raise InputError(f"errors: {item!r} is not a number with an optional unit; expected {ERRORS_FORM}") from None
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"errors: every bound must be a finite number > 0, got {item!r} in {text!r}")
            unit, factor = ERROR_UNITS[suffix or "m"]
            items.append((value * factor, unit, bool(suffix)))
        units = [u for _, u, _ in items]
        if len(items) == 1 and not items[0][2]:
            return cls(kind, items[0][0])  # a bare number: the length bound [m]
        if all(tagged for *_, tagged in items) and len(set(units)) == len(units):  # one bound per unit
            by = {u: v for v, u, _ in items}
            return cls(kind, by.get("m"), by.get("rad"))
        return cls(kind, None, None, tuple((v, u) for v, u, _ in items))

    def actuator_scales(self, model) -> np.ndarray:
        """(m,) the bound (uniform) or sigma (normal) of every actuator of ``model``, each in its unit
        (model.actuator_units: m or rad). InputError (naming errors and the model's units) when a
        unit has no bound or a per-actuator list does not match."""
        units = tuple(getattr(model, "actuator_units", ("m",) * model.m))
        shown = f"model {model.name!r} has actuator units [{', '.join(units)}] (legs 1..{len(units)})"
        if self.per_actuator is not None:
            if len(self.per_actuator) != len(units):
                raise InputError(f"errors: {len(self.per_actuator)} per-actuator bounds given; {shown}, one bound each")
            wrong = [i for i, ((_, u), mu) in enumerate(zip(self.per_actuator, units)) if u != mu]
            if wrong:
                i = wrong[0]
                raise InputError(f"errors: the bound of actuator {i + 1} is in {self.per_actuator[i][1]} but {shown} "
                                 f"(a bare number is in m; write e.g. 2e-4rad for an angle)")
            return np.array([v for v, _ in self.per_actuator])
        by = {"m": self.scale, "rad": self.angle_scale}
        missing = sorted({u for u in units if by.get(u) is None})
        if missing:
            legs = [i for i, u in enumerate(units) if u in missing]
            what = {"rad": "an angle bound (e.g. uniform:1e-4m,2e-4rad or uniform:2e-4rad)",
                    "m": "a length bound (e.g. uniform:1e-4m,2e-4rad)"}
            raise InputError(f"errors: no bound in {' or '.join(missing)} for legs {_legs_text(legs)}: {shown}; give "
                             + " and ".join(what[u] for u in missing))
        return np.array([by[u] for u in units], float)

    def actuator_std(self, model) -> np.ndarray:
        """(m,) standard deviation of every actuator's error with theta = 1, in its unit [m or rad]."""
        s = self.actuator_scales(model)
        return s / np.sqrt(3.0) if self.kind == "uniform" else s

    @property
    def unit_std(self) -> float:
        """Standard deviation [m] of a length (P) actuator with theta = 1: bound / sqrt(3) (uniform) or sigma."""
        if self.scale is None:
            raise InputError("errors: no length bound [m] given (this error model has angle bounds only)")
        return self.scale / np.sqrt(3.0) if self.kind == "uniform" else self.scale

    def sample(self, rng: np.random.Generator, shape: tuple, theta, scales=None) -> np.ndarray:
        """Errors (*shape, m) for actuators weighted by theta (m,), each scaled by its bound
        ``scales`` (m,) in its unit [m or rad] (None: the length bound for every actuator)."""
        theta = np.asarray(theta, float)
        if scales is None:
            self.unit_std  # noqa: B018 (InputError when there is no length bound)
            scales = self.scale
        scales = np.asarray(scales, float)
        if self.kind == "uniform":
            unit = rng.uniform(-1.0, 1.0, size=tuple(shape) + theta.shape)
        else:
            unit = rng.standard_normal(size=tuple(shape) + theta.shape)
        return scales * theta * unit

    def draw(self, model, rng: np.random.Generator, shape: tuple) -> np.ndarray:
        """Errors (*shape, m) of ``model``'s actuators, each in its unit [m or rad] (theta-weighted)."""
        return self.sample(rng, shape, model.theta, self.actuator_scales(model))

    @staticmethod
    def _one(kind: str, value: float, unit: str) -> str:
        name, factor = SHOWN_UNIT[unit]
        v = value * factor
        return f"uniform on [-{v:g}, {v:g}] {name}" if kind == "uniform" else f"normal, sigma {v:g} {name}"

    def describe(self, model=None) -> str:
        """One line: the distribution and its bound per unit (or per actuator); with ``model``, the
        legs each bound applies to. ``uniform on [-0.1, 0.1] mm`` for the paper's default."""
        if self.per_actuator is not None:
            return f"{self.kind}, per actuator: " + ", ".join(
                f"leg {i + 1} " + self._one(self.kind, v, u).split(" on ")[-1].split(", ")[-1]
                for i, (v, u) in enumerate(self.per_actuator))
        parts = [(u, s) for u, s in (("m", self.scale), ("rad", self.angle_scale)) if s is not None]
        units = tuple(getattr(model, "actuator_units", ("m",) * model.m)) if model is not None else ()
        used = [(u, s) for u, s in parts if u in units]
        if used:  # with a model: the bounds it uses, and the legs they apply to
            if len(used) == 1 and len(set(units)) == 1:
                return self._one(self.kind, used[0][1], used[0][0]) + f" ({'P' if used[0][0] == 'm' else 'R'} actuators)"
            return "; ".join(self._one(self.kind, s, u) + f" ({'P' if u == 'm' else 'R'} actuators, legs "
                             f"{_legs_text(i for i, x in enumerate(units) if x == u)})" for u, s in used)
        if parts == [("m", self.scale)]:
            return self._one(self.kind, self.scale, "m")
        return "; ".join(self._one(self.kind, s, u) + (" (P actuators)" if u == "m" else " (R actuators)") for u, s in parts)


def _position_legs(m: int, n: int, force_legs) -> tuple[int, ...]:
    """The position-controlled legs (0-based) when ``force_legs`` (0-based) are in force control."""
    force_legs = () if force_legs is None else force_legs
    if np.ndim(force_legs) == 0 and not isinstance(force_legs, abc.Set):  # a set is 0-d to NumPy
        force_legs = (force_legs,)
    force = set(validate.legs_subset(force_legs, m, "force_legs", ordered=False)) if len(force_legs) else set()
    legs = tuple(i for i in range(m) if i not in force)
    if len(legs) < n:
        raise InputError(f"force_legs: with the 0-based legs {tuple(sorted(force))} in force control, "
                         f"{len(legs)} position-controlled legs cannot fix {n} DOF")
    return legs


def counterpart_singular(model: Manipulator, p, legs) -> np.ndarray:
    """(N,) True where the legs' rows J_b[legs] of J_b at poses p (N, n) have rank < n
    (the counterpart in position control cannot hold the pose; core.linalg's threshold);
    legs : distinct 0-based legs."""
    legs = list(validate.legs_subset(legs, model.m, "legs"))
    J = kinematic_state(model, p).J_b[..., legs, :]  # (N, k, n)
    M = J if len(legs) == model.n else np.swapaxes(J, -1, -2) @ J  # least squares: J^T J
    _, singular = inverse_or_singular_T(np.moveaxis(M, 0, -1))
    return np.asarray(singular, bool) | ~np.isfinite(J).all(axis=(-2, -1))


#: Exclusion codes (0 = valid); FK_CODE + status for a failed exact forward kinematics.
_LABELS = {1: EXCLUDED_STROKE, 2: EXCLUDED_JOINT, 3: EXCLUDED_SINGULAR, 4: EXCLUDED_COUNTERPART, 5: EXCLUDED_FK,
           6: EXCLUDED_CLOSURE}
FK_CODE = 8


def _exclusion(reason_bits: np.ndarray, singular_counterpart: np.ndarray) -> np.ndarray:
    """Exclusion code (N,) int8 (0 = valid) from workspace reason bits, by priority."""
    code = np.zeros(reason_bits.shape, np.int8)
    for mask, c in ((singular_counterpart, 4), ((reason_bits & SINGULAR) > 0, 3),
                    ((reason_bits & JOINT_LIMIT) > 0, 2), ((reason_bits & STROKE) > 0, 1),
                    ((reason_bits & CLOSURE) > 0, 6)):  # off the motion: nothing else is meaningful
        code[mask] = c  # lowest priority first: the last assignment wins
    return code


def exclusion_label(code: int) -> str:
    """The reason behind exclusion code ``code`` ("" for a valid pose or sample)."""
    if code >= FK_CODE and 0 < code - FK_CODE < len(FK_STATUS):
        return f"{EXCLUDED_FK}: {FK_STATUS[code - FK_CODE]}"
    return _LABELS.get(int(code), EXCLUDED_FK if code else "")


def _counts(codes: np.ndarray) -> dict[str, int]:
    """{reason: count} of the excluded entries (code > 0), in priority order."""
    tally = np.bincount(np.asarray(codes, np.int64).ravel(), minlength=1)
    return {exclusion_label(c): int(tally[c]) for c in range(1, tally.size) if tally[c]}


def _fk_codes(status: np.ndarray, accepted: np.ndarray) -> np.ndarray:
    """Exclusion codes of solves: 0 accepted, else FK_CODE + status (status 0 'converged' but
    refused by the independent check -> code 5)."""
    return np.where(accepted, 0, np.where(status > 0, FK_CODE + status, 5)).astype(np.int8)


def window_pair(window, what: str):
    """(lower, upper) from ``window``, or InputError naming ``window``."""
    try:
        pair = list(window)
    except TypeError:
        pair = []
    if len(pair) != 2:
        raise InputError(f"window: expected (lower, upper), {what}, got {window!r}")
    return pair


def _describe(excluded: dict) -> str:
    return ", ".join(f"{v} {k}" for k, v in excluded.items()) or "none excluded"


def linear_rms(model: Manipulator, p, legs, errors: JointErrorModel) -> np.ndarray:
    """Predicted rms (..., 3) [m] of e_x, e_y, e_z from the linear map (Eq. 25) for the
    counterpart ``legs`` (n distinct 0-based legs; with more, the least-squares map J_t (J_S^T J_S)^-1 J_S^T):
    sqrt(sum_j G_kj^2 s_j^2) with G = J_t J_be^-1 Theta and s_j the standard deviation of actuator
    j's error in its own unit (m or rad; JointErrorModel.actuator_std)."""
    legs = list(validate.legs_subset(legs, model.m, "legs"))
    if len(legs) < model.n:
        raise InputError(f"legs: {len(legs)} legs cannot fix {validate.a_or_an(f'{model.n}-DOF')} pose (need at least {model.n})")
    st = kinematic_state(model, p)
    if len(legs) == model.n:
        G, _ = tcp_error_gains(st.J_b, st.J_t, model.theta, (tuple(legs),))
        G = G[..., 0, :, :]
    else:
        J = st.J_b[..., legs, :]
        G = st.J_t @ np.linalg.pinv(J) * model.theta[legs]
    G = G * errors.actuator_std(model)[legs]  # column j: per unit error of actuator j, in its unit
    return np.sqrt(np.sum(G * G, axis=-1))


def linear_rotation_rms(model: Manipulator, p, legs, errors: JointErrorModel) -> np.ndarray:
    """Predicted rms (...,) [rad] of the rotation-error angle |dtheta| for the position-controlled
    ``legs`` (0-based): ||J_w J_be^-1 Theta||_F s = E_R(S) s for n legs (issue #11), ||J_w J_S^+ Theta_S||_F s
    for more (least squares through all of them); s the unit standard deviation."""
    legs = list(validate.legs_subset(legs, model.m, "legs"))
    if len(legs) < model.n:
        raise InputError(f"legs: {len(legs)} legs cannot fix {validate.a_or_an(f'{model.n}-DOF')} pose (need at least {model.n})")
    st = kinematic_state(model, p)
    if len(legs) == model.n:
        G, _ = tcp_error_gains(st.J_b, st.J_w, model.theta, (tuple(legs),))
        G = G[..., 0, :, :]
    else:
        G = st.J_w @ np.linalg.pinv(st.J_b[..., legs, :]) * model.theta[legs]
    G = G * errors.actuator_std(model)[legs]
    return np.sqrt(np.sum(G * G, axis=(-2, -1)))


#: Control modes of :func:`simulate_workspace`.
MODES = ("hybrid", "all-position")


# ---------------------------------------------------------------- Algorithm 1: workspace


@dataclass(frozen=True, eq=False)
class WorkspaceSimulation:
    """Algorithm 1 output. Only valid poses enter ``poses``, ``errors``, ``rms``, ``predicted``
    and every statistic; the others are counted in ``excluded``.

    poses (N_c, n) the valid poses; errors (N_c, N_t, 3) [m] their TCP errors (all finite);
    rms (N_c, 4) [m] per-pose rms of e_x, e_y, e_z and of |e| over the draws;
    predicted (N_c, 4) [m] the linear prediction of the same;
    failed_solves : draws whose exact FK failed (their poses are excluded);
    fk_residual_max [m] the largest |IK(p_r) - q_r| over the accepted solves;
    n_requested : poses drawn; excluded : {reason: poses} (reasons in priority order, see
    EXCLUDED_*; each excluded pose counted once); drawn (n_requested, n) every drawn pose and
    exclusion (n_requested,) its exclusion code (0 valid, :func:`exclusion_label`);
    position_legs : the 0-based position-controlled legs (``force_legs`` the others).
    """

    model: str
    poses: np.ndarray
    errors: np.ndarray
    rms: np.ndarray
    predicted: np.ndarray
    failed_solves: int
    fk_residual_max: float
    position_legs: tuple[int, ...]
    window: tuple[np.ndarray, np.ndarray]
    error_model: JointErrorModel
    seed: int
    n_requested: int = 0
    excluded: dict = field(default_factory=dict)
    drawn: np.ndarray | None = None
    exclusion: np.ndarray | None = None
    #: (N_c,) [rad] per-pose rms of the rotation-error angle |dtheta| over the draws, and its linear
    #: prediction ||J_w J^-1 Theta||_F s (E_R for a counterpart, the all-position map for k > n legs).
    rotation_rms: np.ndarray | None = None
    predicted_rotation: np.ndarray | None = None

    #: 0-based actuators in force control; () when every actuator is position-controlled.
    force_legs: tuple = ()

    @property
    def mode(self) -> str:
        """"all-position" when no actuator is in force control (least-squares pose of all m), else "hybrid"."""
        return "hybrid" if self.force_legs else "all-position"

    @property
    def n_valid(self) -> int:
        """Number of poses in the statistics."""
        return int(self.poses.shape[0])

    def exclusion_text(self) -> str:
        """One line for people: "300 poses drawn, 180 in the statistics; excluded: 120 stroke limit violated"."""
        return (f"{self.n_requested} poses drawn, {self.n_valid} in the statistics"
                + (f"; excluded: {_describe(self.excluded)}" if self.excluded else ""))

    def summary(self) -> dict:
        """Table 3 form [m]: statistics of the per-pose rms values, and of the raw samples |e_k|, |e|,
        over the valid poses only."""
        keys = ("x", "y", "z", "length")
        raw = np.concatenate((np.abs(self.errors), np.linalg.norm(self.errors, axis=-1)[..., None]), axis=-1)
        raw = raw.reshape(-1, 4)
        raw = raw[np.isfinite(raw).all(axis=1)]
        stat = lambda X: {s: dict(zip(keys, map(float, f(X, axis=0)))) for s, f in  # noqa: E731
                          (("min", np.min), ("mean", np.mean), ("max", np.max))}
        return {"per_pose_rms": stat(self.rms), "raw_samples": stat(raw), "predicted_rms": stat(self.predicted)}


@dataclass(frozen=True, eq=False)
class PerturbedSolves:
    """Exact FK of perturbed lengths (Algorithm 1, lines 6-9).

    e (N, D, 3) [m] TCP errors, NaN where the solve is not accepted; code (N, D) int8 exclusion
    code of every solve (0 accepted); fk_residual_max [m] the largest |IK(p_r)[legs] - q_r| over
    the accepted solves.
    """

    e: np.ndarray
    code: np.ndarray
    fk_residual_max: float
    rotation: np.ndarray | None = None  # (N, D, 3) [rad] rotation vectors of R(p_r) R(p)^T, NaN where not accepted

    @property
    def failures(self) -> int:
        return int(np.count_nonzero(self.code))


def _accepted(sol) -> np.ndarray:
    """Solves that realise the lengths: converged (for k > n legs: at the least-squares pose)."""
    return np.asarray(sol.success, bool) & np.isfinite(sol.p).all(axis=-1)


def rotation_vector(R: np.ndarray) -> np.ndarray:
    """The rotation vector (..., 3) [rad] (axis times angle, angle in [0, pi)) of rotations R (..., 3, 3)."""
    v = 0.5 * np.stack((R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]), axis=-1)
    s = np.linalg.norm(v, axis=-1)  # sin(angle)
    c = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    angle = np.arctan2(s, c)
    with np.errstate(invalid="ignore", divide="ignore"):
        factor = np.where(s > 1e-300, angle / np.where(s > 1e-300, s, 1.0), 1.0)  # angle / sin(angle) -> 1
    return v * factor[..., None]


def rotation_error(model: Manipulator, p, p_r) -> np.ndarray:
    """Orientation error (..., 3) [rad] of the platform at p_r against p (..., n): the rotation vector of
    R(p_r) R(p)^T in the base frame (to first order J_w (p_r - p), the quantity E_R bounds)."""
    par = model.parameterisation
    R, R_r = par.rotation(p), par.rotation(p_r)
    return rotation_vector(R_r @ np.swapaxes(R, -1, -2))


#: Solves per chunk of the exact-FK Monte Carlo on the NumPy path: a working set that stays in cache (issue
#: 12 measured a cliff past ~16 k solves at once). The compiled kernel keeps its own working set per block of
#: 256 solves, so :func:`perturbed_tcp_solves` takes COMPILED_CHUNK per call there unless told otherwise.
CHUNK = 8192
COMPILED_CHUNK = 65536


class _Auto:
    def __repr__(self):
        return "AUTO"


#: The default ``chunk`` of :func:`simulate_workspace`: the solver path's own (:func:`perturbed_tcp_solves`).
AUTO = _Auto()

#: NaN is written into a new output array this many elements at a time (32 MiB of float64), so that
#: Ctrl-C / SIGTERM is handled between the pieces: one np.full of gigabytes is one C call of seconds.
FILL_PIECE = 1 << 22


def nan_array(shape) -> np.ndarray:
    """np.full(shape, np.nan) written piece by piece (:data:`FILL_PIECE` elements), interruptible."""
    out = np.empty(shape)
    flat = out.reshape(-1)
    for lo in range(0, flat.size, FILL_PIECE):
        flat[lo:lo + FILL_PIECE] = np.nan
    return out


class StreamedErrors:
    """Joint errors of the poses ``at`` (sorted indices into n_poses drawn poses) drawn on demand, in pose
    order, from ``rng``: ``errors.draw(model, rng, (n_poses, n_draws))[at][..., legs]`` number for number (a
    Generator fills a request in C order, so consecutive requests continue one stream), without holding
    the (n_poses, n_draws, m) array. shape (len(at), n_draws, len(legs)); :meth:`rows` in increasing order."""

    def __init__(self, errors, model, rng, n_poses: int, n_draws: int, at, legs):
        self.errors, self.model, self.rng, self.at, self.legs = errors, model, rng, np.asarray(at), list(legs)
        self.shape = (self.at.size, int(n_draws), len(self.legs))
        self.done = 0  # poses whose errors have been drawn

    def rows(self, lo: int, hi: int) -> np.ndarray:
        """(hi - lo, n_draws, k) errors of the poses at[lo:hi] (after those of at[:lo])."""
        upto = int(self.at[hi - 1]) + 1 if hi > lo else self.done
        block = self.errors.draw(self.model, self.rng, (upto - self.done, self.shape[1]))
        out = block[self.at[lo:hi] - self.done][..., self.legs]
        self.done = upto
        return out


def perturbed_tcp_solves(model, poses, legs, dq, chunk: int | None = None, progress=None) -> PerturbedSolves:
    """Exact FK of the lengths q(p)[legs] + dq for every draw (Algorithm 1, lines 6-9).

    poses (N, n), dq (N, D, k) [m] or a :class:`StreamedErrors` of that shape. Solves ``chunk`` at a time (None: :data:`CHUNK`, or :data:`COMPILED_CHUNK`
    on the compiled path) from p itself, ``chunk // D`` poses per call of ``progress``; every accepted
    solve is checked independently (the IK of its pose against the lengths asked for). With the
    compiled backend and distance legs (:func:`redkin.analysis.kinematics.compiled_fk_plan`) each chunk is one
    call of :func:`redkin.kernels.fk.perturbed_solves` (the same Newton, check, TCP and rotation
    errors, fused); a test holds the two paths equal. legs : k distinct 0-based legs (the columns of dq).
    """
    legs = list(validate.legs_subset(legs, model.m, "legs"))
    nominal = kinematic_state(model, poses)
    tcp, q = nominal.tcp, nominal.q[:, legs]
    N, D = dq.shape[:2]
    plan = compiled_fk_plan(model, legs)
    e = nan_array((N, D, 3)) if plan is None else np.empty((N, D, 3))  # the kernel writes every entry
    rot = nan_array((N, D, 3)) if plan is None else np.empty((N, D, 3))
    code = np.zeros((N, D), np.int8)
    worst = 0.0
    if chunk is None:
        chunk = CHUNK if plan is None else COMPILED_CHUNK
    per = max(1, chunk // max(D, 1))
    if plan is not None:
        from ..core.linalg import SINGULAR_RTOL
        from ..kernels import fk
        from ..kernels.backend import readonly

        fk.use_threads(min(N * D, chunk))
        code_k, A_k, B_k, zr, zw = plan
        size, absolute = divergence_size(model, legs)
        poses_c, q_c, tcp_c = (np.ascontiguousarray(x, dtype=float) for x in (poses, q, tcp))
        tool = np.ascontiguousarray(model.tool, dtype=float)
    for lo in range(0, N, per):
        sl = slice(lo, lo + per)
        dq_sl = dq[sl] if isinstance(dq, np.ndarray) else dq.rows(lo, min(lo + per, N))
        q_r = q[sl, None, :] + dq_sl
        if plan is not None:
            dq_c = np.ascontiguousarray(dq_sl, dtype=float)
            rows = min(lo + per, N) - lo
            status, ok, check = np.empty((rows, D), np.int8), np.empty((rows, D), bool), np.empty(rows)
            fk.perturbed_solves(*readonly(code_k, A_k, B_k, zr, zw, tool, poses_c[sl], q_c[sl], tcp_c[sl], dq_c), 1e-12, 30,
                                len(legs) > model.n, size, absolute, DIVERGE_FACTOR, SINGULAR_RTOL, status, ok, e[sl], rot[sl], check)
            code[sl] = _fk_codes(status, ok)
            if ok.any():
                worst = max(worst, float(check.max()))
            if progress is not None:
                progress(min(lo + per, N))
            continue
        start = np.broadcast_to(poses[sl, None, :], q_r.shape[:2] + (model.n,))
        # k = n: the exact pose of the counterpart; k > n legs all in position control: the
        # least-squares pose (perturbed lengths of more than n legs are never met exactly)
        solve = forward_kinematics if len(legs) == model.n else least_squares_pose
        sol = solve(model, q_r, legs=legs, start=start)
        ok = _accepted(sol)
        code[sl] = _fk_codes(np.asarray(sol.status), ok)
        if ok.any():  # a failed solve may hold NaN: only accepted poses go further
            p_r = sol.p[ok]
            back = inverse_kinematics(model, p_r)[0][:, legs]  # independent check of every solve
            worst = max(worst, float(np.max(np.abs(back - q_r[ok]))))
            block = np.full(q_r.shape[:2] + (3,), np.nan)
            block[ok] = np.broadcast_to(tcp[sl, None, :], block.shape)[ok] - tcp_position(model, p_r)
            e[sl] = block
            block = np.full(q_r.shape[:2] + (3,), np.nan)
            block[ok] = rotation_error(model, start[ok], p_r)
            rot[sl] = block
        if progress is not None:
            progress(min(lo + per, N))
    return PerturbedSolves(e, code, worst, rot)


def perturbed_tcp_errors(model, poses, legs, dq, chunk: int | None = None, progress=None):
    """:func:`perturbed_tcp_solves` as (e (N, D, 3) [m], failed solves, largest |IK(p_r) - q_r|)."""
    out = perturbed_tcp_solves(model, poses, legs, dq, chunk, progress)
    return out.e, out.failures, out.fk_residual_max


def squared_norms(v: np.ndarray) -> np.ndarray:
    """|v|^2 of v (..., 3) -> (...): np.sum(v * v, axis=-1) without its (..., 3) temporary and short-axis
    reduction (~15 % of a 10^6-draw Monte Carlo). NumPy sums a length-3 last axis left to right, so these
    are the same doubles (a test holds it)."""
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return x * x + y * y + z * z


def _rms(e: np.ndarray, axis: int) -> np.ndarray:
    """rms of e_x, e_y, e_z and |e| along ``axis`` over the finite draws -> (..., 4) (NaN if none).
    (N, D, 3) along axis 1 with the compiled backend: :func:`redkin.kernels.fk.rms_over_draws`, equal."""
    from ..kernels import compiled

    if e.ndim == 3 and axis == 1 and e.shape[0] * e.shape[1] >= 4096 and compiled():
        from ..kernels import fk

        fk.use_threads(e.shape[0] * e.shape[1])
        return fk.rms_over_draws(np.ascontiguousarray(e, dtype=float))
    sq = np.concatenate((e * e, np.sum(e * e, axis=-1, keepdims=True)), axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        n = np.sum(np.isfinite(sq), axis=axis)
        return np.sqrt(np.where(n > 0, np.nansum(sq, axis=axis) / np.maximum(n, 1), np.nan))


def fk_chunk_bytes(n: int, k: int) -> int:
    """Peak bytes per draw of one chunk of batched exact FK (Newton state, Jacobians and their
    inverses, the IK check): about 20 (n + k) + 4 k n floats (measured 1130 B for n = k = 3)."""
    return 8 * (20 * (n + k) + 4 * k * n)


def monte_carlo_bytes(model: Manipulator, n_poses: int, n_draws: int, k: int, chunk: int | None = None) -> float:
    """Estimated peak memory [bytes] of :func:`simulate_workspace`: per draw the outputs (TCP and
    rotation errors, 3 + 3 floats), the statistics' temporaries (about k + 3 floats) and the
    exclusion code (the joint errors are drawn chunk by chunk, :class:`StreamedErrors`); per pose
    the reachability evaluation (:func:`redkin.analysis.workspace.workspace_bytes_per_sample`) and about 120
    floats of kinematic state, linear predictions and statistics; one solver chunk (:func:`fk_chunk_bytes`).
    Model A, 3 legs in position control, 300 x 400 draws, chunk 8192: 182 B per draw in all against a
    tracemalloc peak of 130 B (NumPy path) and 98 B (compiled); model B, 100000 poses x 1 draw: a peak
    of 1364 B per pose (issue #20; 60 floats per pose, the earlier estimate, gave 577 B)."""
    from .workspace import workspace_bytes_per_sample

    draws = float(n_poses) * float(n_draws)
    per_draw = 8 * (k + 9) + 1
    per_pose = workspace_bytes_per_sample(model.m, model.n, len(counterpart_subsets(model.m, model.n))) + 8 * 120
    chunk = CHUNK if chunk is None else chunk
    return draws * per_draw + float(n_poses) * per_pose + min(draws, float(max(chunk, n_draws))) * fk_chunk_bytes(model.n, k)


def simulate_workspace(
    model: Manipulator,
    window,
    n_poses: int = 10_000,
    n_draws: int = 100,
    force_legs=(0,),
    errors: JointErrorModel = JointErrorModel(),
    seed: int = 0,
    chunk: int = AUTO,
    progress=None,
    max_memory=None,
    mode: str = "hybrid",
) -> WorkspaceSimulation:
    """Algorithm 1: TCP errors at n_poses poses drawn uniformly in ``window`` = (lower, upper).

    force_legs : 0-based legs in force control (default chain 1); the others get errors.
    mode : "hybrid" (``force_legs`` in force control) or "all-position" (every actuator in position
        control with its error, the pose the least-squares fit of all m lengths,
        kinematics.least_squares_pose; ``force_legs`` ignored). The rotation error of every draw
        (:func:`rotation_error`) is kept beside the TCP error (``rotation_rms``).
    chunk : solves per batch (default :data:`AUTO`: :data:`CHUNK` on the NumPy path,
        :data:`COMPILED_CHUNK` on the compiled one); the statistics do not depend on it.
    progress : optional callable(poses_done), once per chunk of solves (the excluded poses count
        as done), rising to n_poses.
    max_memory : bytes, a size string or None (see :func:`redkin.errors.memory_limit`); the
        estimate (:func:`monte_carlo_bytes`) is checked before anything is drawn.

    A drawn pose that violates a stroke or passive-joint limit, where the position-controlled
    counterpart is singular, or where an exact solve fails, is left out of every statistic and
    counted per reason (``excluded``). Raises NoUsableDataError when no pose is left.
    """
    lower, upper = window_pair(window, f"two poses of {model.n} coordinates")
    lower, upper = (validate.poses(w, model.parameterisation, "window") for w in (lower, upper))
    if lower.shape != (model.n,) or upper.shape != (model.n,):
        raise InputError(f"window: expected (lower, upper), two poses of {model.n} coordinates, got shapes {lower.shape}, {upper.shape}")
    if (lower > upper).any():
        raise InputError(f"window: lower > upper ({lower.tolist()} > {upper.tolist()})")
    n_poses = count(n_poses, "n_poses (poses)", 1, MAX_POSES)
    n_draws = count(n_draws, "n_draws (draws)", 1, MAX_DRAWS)
    chunk = None if chunk is AUTO else count(chunk, "chunk", 1, 10**9)  # AUTO: the solver path's own (perturbed_tcp_solves)
    seed = seed_value(seed)
    if not isinstance(errors, JointErrorModel):
        raise InputError(f"errors: expected a JointErrorModel, got {type(errors).__name__}")
    if not isinstance(mode, str) or mode not in MODES:
        raise InputError(f"mode: expected one of {', '.join(MODES)}, got {mode!r}")
    legs = _position_legs(model.m, model.n, () if mode == "all-position" else force_legs)
    require_memory(monte_carlo_bytes(model, n_poses, n_draws, len(legs), chunk),
                   f"the Monte Carlo run of {n_poses} poses x {n_draws} draws", limit=max_memory)
    rng = np.random.default_rng(seed)
    drawn = rng.uniform(lower, upper, size=(n_poses, model.n))  # Algorithm 1, P
    errors.actuator_scales(model)  # line 7's bounds, checked before anything is solved (InputError)
    # reachability first: an unreachable pose (or a singular position counterpart) is data, not a sample
    ev = evaluate_poses(model, drawn, max_memory=max_memory)
    code = _exclusion(np.asarray(ev.reason), counterpart_singular(model, drawn, legs) & ev.reachable)
    at = np.flatnonzero(code == 0)
    # poses done = the excluded ones (done once classified) + those solved so far: one call per chunk
    # of solves, the last one n_poses; a single call n_poses when nothing is left to solve
    skipped = n_poses - at.size
    step = None if progress is None else (lambda k: progress(skipped + k))
    # line 7, each actuator in its unit: drawn chunk by chunk, the same numbers as one draw of every pose
    dq = StreamedErrors(errors, model, rng, n_poses, n_draws, at, legs)
    solves = perturbed_tcp_solves(model, drawn[at], legs, dq, chunk, step)
    failed = solves.code.any(axis=1)  # a pose with a failed draw would bias its rms low
    first = solves.code[np.arange(at.size), np.argmax(solves.code != 0, axis=1)] if at.size else solves.code[:, 0]
    code[at[failed]] = first[failed]
    if progress is not None and at.size == 0:
        progress(n_poses)
    excluded = _counts(code)
    keep = at[~failed]
    if keep.size == 0:
        lo, hi = np.round(lower, 6).tolist(), np.round(upper, 6).tolist()
        if ((code >= 1) & (code <= 3)).all():
            why = "; the window lies outside the reachable space"
        elif ((code >= 1) & (code <= 4)).all():
            why = (f"; the window lies outside the space that legs {','.join(str(i + 1) for i in legs)} "
                   "(counted from 1) can hold in position control")
        else:
            why = ""
        raise NoUsableDataError(
            f"simulate workspace ({model.name}): none of the {n_poses} poses drawn in the window {lo} .. {hi} "
            f"is usable ({_describe(excluded)}){why}"
        )
    whole = not failed.any()  # then the outputs are the solves' own arrays (no (N, D, 3) copies)
    poses, e = drawn[keep], (solves.e if whole else solves.e[~failed])
    rms = _rms(e, axis=1)
    lin = linear_rms(model, poses, legs, errors)
    predicted = np.concatenate((lin, np.linalg.norm(lin, axis=-1, keepdims=True)), axis=-1)
    rot = solves.rotation if whole else solves.rotation[~failed]
    rotation_rms = np.sqrt(np.mean(squared_norms(rot), axis=1))
    return WorkspaceSimulation(model.name, poses, e, rms, predicted, solves.failures, solves.fk_residual_max, legs,
                               (lower, upper), errors, seed, n_requested=n_poses, excluded=excluded, drawn=drawn,
                               exclusion=code, rotation_rms=rotation_rms,
                               predicted_rotation=linear_rotation_rms(model, poses, legs, errors),
                               force_legs=tuple(i for i in range(model.m) if i not in legs))


# ---------------------------------------------------------------- trajectories and strategies


def interpolate_waypoints(t_knots, poses, t, method: str = "linear") -> np.ndarray:
    """Poses (T, n) at times t (T,) [s] from waypoints (t_knots (K,) strictly increasing, poses (K, n)),
    in the model's own coordinates: "linear" piecewise linear in every coordinate (continuous, exact
    at the waypoints); "cubic" the natural cubic spline (C2, exact at the waypoints, zero second
    derivative at both ends). Times outside [t_0, t_K] are refused."""
    tk = validate.finite_array(t_knots, "t_knots", None, "(K,) [s]")
    pk = validate.finite_array(poses, "waypoints", None, "(K, n)")
    t = validate.finite_array(t, "t", None, "(T,) [s]")
    if tk.ndim != 1 or tk.size < 2 or pk.ndim != 2 or pk.shape[0] != tk.size or t.ndim != 1:
        raise InputError(f"waypoints: expected times (K,) with K >= 2 and poses (K, n), got shapes {tk.shape}, {pk.shape}")
    if not (np.diff(tk) > 0).all():
        raise InputError("t_knots: expected strictly increasing times [s]")
    if t.size and (t.min() < tk[0] or t.max() > tk[-1]):
        raise InputError(f"t: expected times inside the waypoints' [{tk[0]!r}, {tk[-1]!r}] s")
    if method == "linear":
        return np.stack([np.interp(t, tk, pk[:, k]) for k in range(pk.shape[1])], axis=-1).reshape(t.size, pk.shape[1])
    if method == "cubic":
        from scipy.interpolate import CubicSpline

        return CubicSpline(tk, pk, axis=0, bc_type="natural")(t)
    raise InputError(f"interpolation: expected 'linear' or 'cubic', got {method!r}")


@dataclass(frozen=True)
class Strategy:
    """Which counterpart runs in position control at each time sample (Sec. 4.1).

    name : row label. subset : fixed 0-based position legs, or None to switch per sample to
    the counterpart minimising E(S) (direction None) or EX / EY / EZ (direction 0 / 1 / 2).
    """

    name: str
    subset: tuple[int, ...] | None = None
    direction: int | None = None

    def choose(self, indices) -> np.ndarray:
        """Subset index (T,) into indices.subsets at every time sample; exact ties (the
        mirror-symmetric designs tie chains 1 and 3 in EX) go to the lowest force chain."""
        if self.subset is not None:
            subset = tuple(sorted(self.subset))
            if subset not in indices.subsets:
                raise InputError(f"strategy {self.name!r}: subset {subset} (0-based legs) is not a counterpart; "
                                 f"expected one of {list(indices.subsets)}")
            return np.full(indices.E.shape[0], indices.subsets.index(subset))
        V = indices.E if self.direction is None else indices.E_dir[..., self.direction]
        force = force_legs(indices.subsets, indices.m)
        return first_minimiser(V, sorted(range(len(force)), key=lambda k: force[k]))


def all_strategies(model: Manipulator) -> list[Strategy]:
    """Every strategy redkin compares (the default of :func:`simulate_trajectory`): every fixed force
    chain (m - n = 1) or fixed counterpart, force chain 1 first, then the switching strategies argmin
    E, EX, EY, EZ (Sec. 4.1; for the paper's machine the rows of its Table 5)."""
    subsets = counterpart_subsets(model.m, model.n)
    force = force_legs(subsets, model.m)
    rows = []
    for k in sorted(range(len(subsets)), key=lambda k: force[k]):  # chain 1 first
        name = force_label(force[k]) if len(force[k]) == 1 else "legs " + ",".join(str(i + 1) for i in subsets[k])
        rows.append(Strategy(name, subsets[k]))
    rows.append(Strategy("argmin E"))
    return rows + [Strategy(f"argmin E{axis}", direction=k) for k, axis in enumerate("XYZ")]


@dataclass(frozen=True, eq=False)
class TrajectorySimulation:
    """Algorithms 2-3 output.

    t (T,) [s]; poses (T, n); strategies; choice (S, T) subset index per strategy and time
    (-1 where the sample is unreachable or the strategy's counterpart is singular there);
    errors (S, R, T, 3) [m] TCP errors of every run, NaN wherever ``valid`` is False;
    valid (S, T): the samples that enter strategy S's statistics (reachable, counterpart
    regular, the exact solve accepted in every run, so every run averages the same samples);
    unreachable_samples: samples that violate a stroke or joint limit or have no regular
    counterpart; excluded : {reason: samples} of those; strategy_excluded : per strategy,
    {reason: samples} of the further samples left out (counterpart singular, FK failed).
    """

    model: str
    t: np.ndarray
    poses: np.ndarray
    strategies: tuple[Strategy, ...]
    subsets: tuple[tuple[int, ...], ...]
    choice: np.ndarray
    errors: np.ndarray
    failed_solves: int
    fk_residual_max: float
    error_model: JointErrorModel
    seed: int
    runs: int
    unreachable_samples: int = 0
    tcp: np.ndarray | None = None  # (T, 3) [m] the nominal TCP path
    valid: np.ndarray | None = None
    excluded: dict = field(default_factory=dict)
    strategy_excluded: tuple = ()

    def exclusion_text(self) -> str:
        """One line for people: samples, unreachable ones by reason, and per strategy the further
        samples left out."""
        T = self.poses.shape[0]
        text = f"{T} time samples, {T - self.unreachable_samples} reachable"
        if self.excluded:
            text += f" (unreachable: {_describe(self.excluded)})"
        extra = [f"{s.name}: {_describe(c)}" for s, c in zip(self.strategies, self.strategy_excluded) if c]
        return text + (f"; also left out: {'; '.join(extra)}" if extra else "")

    def table(self) -> list[dict]:
        """Per strategy [m]: E(rms e_x), E(rms e_y), E(rms e_z) (mean over runs of the rms over time),
        mean |e| over all samples, E(rms |e|); and the standard errors over runs; over the
        strategy's valid samples only (``valid_samples``; NaN statistics where there are none)."""
        rows = []
        for k, strat in enumerate(self.strategies):
            e = self.errors[k]  # (R, T, 3)
            n_valid = int(np.count_nonzero(self.valid[k])) if self.valid is not None else int(e.shape[1])
            per_run = _rms(e, axis=1)  # (R, 4), NaN if the strategy has no valid sample
            length = np.linalg.norm(e, axis=-1)
            usable = n_valid > 0
            mean = lambda x: float(np.mean(x[np.isfinite(x)])) if usable and np.isfinite(x).any() else float("nan")  # noqa: E731
            finite_runs = per_run[np.isfinite(per_run[:, 3]), 3]
            rows.append({
                "strategy": strat.name,
                "rms_x": mean(per_run[:, 0]),
                "rms_y": mean(per_run[:, 1]),
                "rms_z": mean(per_run[:, 2]),
                "mean_length": mean(length),
                "rms_length": mean(per_run[:, 3]),
                "se_rms_length": float(np.std(finite_runs, ddof=1) / np.sqrt(finite_runs.size)) if finite_runs.size > 1 else float("nan"),
                "valid_samples": n_valid,
            })
        return rows


def _strategies(model: Manipulator, strategies) -> tuple[Strategy, ...]:
    """Validated strategies (fixed subsets sorted, directions in 0..2), InputError otherwise."""
    subsets = counterpart_subsets(model.m, model.n)
    strategies = all_strategies(model) if strategies is None else strategies
    try:
        strategies = tuple(strategies)
    except TypeError:
        raise InputError(f"strategies: expected a list of Strategy, got {type(strategies).__name__}") from None
    if not strategies:
        raise InputError("strategies: expected at least one strategy")
    out = []
    for s in strategies:
        if not isinstance(s, Strategy):
            raise InputError(f"strategies: expected Strategy objects, got {type(s).__name__}")
        if s.subset is not None:
            legs = tuple(sorted(validate.legs_subset(s.subset, model.m, f"strategy {s.name!r} subset", ordered=False)))  # a counterpart is a set
            if legs not in subsets:
                raise InputError(f"strategy {s.name!r}: subset must be {model.n} distinct 0-based legs, got {legs}")
            s = Strategy(s.name, legs, s.direction)
        elif s.direction not in (None, 0, 1, 2) or isinstance(s.direction, bool):
            raise InputError(f"strategy {s.name!r}: direction must be None (E) or 0, 1, 2 (EX, EY, EZ), got {s.direction!r}")
        out.append(s)
    return tuple(out)


def trajectory_bytes(model: Manipulator, T: int, runs: int, S: int, chunk: int = CHUNK) -> float:
    """Estimated peak memory [bytes] of :func:`simulate_trajectory`: per (run, sample) the joint
    errors (R, T, m), the TCP errors of every strategy (S, R, T, 3), one strategy's copies of its
    errors and the table's temporaries (about m + 8 floats); one solver chunk
    (:func:`fk_chunk_bytes`); about 80 floats per sample and strategy. Model B, 8 strategies:
    320 B per (run, sample) + 1248 B per chunk draw against a tracemalloc peak of 311 B + 1055 B."""
    draws = float(T) * float(runs)
    per = 8 * (2 * model.m + 3 * S + 8)
    return draws * per + min(draws, float(max(chunk, runs))) * fk_chunk_bytes(model.n, model.m) + float(T) * 8 * 80 * S


def simulate_trajectory(
    model: Manipulator,
    poses,
    t=None,
    strategies=None,
    runs: int = 100,
    errors: JointErrorModel = JointErrorModel(),
    seed: int = 0,
    progress=None,
    max_memory=None,
    chunk: int | None = None,
) -> TrajectorySimulation:
    """Tracking errors along ``poses`` (T, n) for every strategy, ``runs`` runs with fresh errors
    at every time sample (Algorithms 2 and 3).

    Common random numbers: one error draw per (run, time, leg) serves every strategy (a leg in
    force control simply ignores its draw), so rows differ by the strategy, not by the luck
    of the draw. progress : optional callable(strategies_done). max_memory : as in
    :func:`simulate_workspace`. chunk : about this many (run, sample) draws at a time (None:
    :data:`CHUNK`); the errors are drawn a block of runs at a time, the same numbers as one draw, so
    the results do not depend on it.

    An unreachable sample, a sample where the strategy's counterpart is singular, and a sample
    whose exact solve fails in any run are data: NaN errors, left out of the statistics and
    counted. Raises NoUsableDataError when no sample is valid for any strategy.
    """
    poses = validate.poses(poses, model.parameterisation, "trajectory")
    if poses.ndim != 2 or poses.shape[0] < 1:
        raise InputError(f"trajectory: expected (T, {model.n}) poses with T >= 1, got shape {poses.shape}")
    runs = count(runs, "runs", 1, MAX_RUNS)
    seed = seed_value(seed)
    if not isinstance(errors, JointErrorModel):
        raise InputError(f"errors: expected a JointErrorModel, got {type(errors).__name__}")
    strategies = _strategies(model, strategies)
    T = poses.shape[0]
    if t is None:
        t = np.arange(T, dtype=float)
    else:
        t = validate.finite_array(t, "t", None, f"({T},) [s]")
        if t.shape != (T,):
            raise InputError(f"t: expected {T} times [s], one per trajectory sample, got shape {t.shape}")
    require_memory(trajectory_bytes(model, T, runs, len(strategies)),
                   f"the trajectory simulation of {T} samples x {runs} runs x {len(strategies)} strategies", limit=max_memory)
    ev = evaluate_poses(model, poses, max_memory=max_memory)  # an unreachable sample is data: NaN errors, counted
    li = ev.indices
    reach_code = _exclusion(np.asarray(ev.reason), np.zeros(T, bool))
    excluded = _counts(reach_code)
    if not ev.reachable.any():
        raise NoUsableDataError(f"simulate trajectory ({model.name}): none of the {T} samples is reachable "
                                f"({_describe(excluded)}); the trajectory lies outside the reachable space")
    rng = np.random.default_rng(seed)
    choice = np.stack([s.choose(li) for s in strategies])  # (S, T)
    regular = np.isfinite(np.take_along_axis(li.E.T, np.clip(choice, 0, None), axis=0)) & (choice >= 0)
    code = np.where(ev.reachable[None], np.where(regular, 0, 4), 0).astype(np.int8)  # 4: counterpart singular
    choice[~(regular & ev.reachable[None])] = -1
    S = len(strategies)
    out = nan_array((S, runs, T, 3))
    first = np.zeros((S, T), np.int8)  # the code of a sample's first failing run (0: none yet)
    failures, worst = 0, 0.0
    # the errors (R, T, m) are drawn a block of runs at a time: the C-order stream of one draw of them all,
    # so the same numbers (common random numbers: one draw per run, sample and actuator serves every strategy)
    per = max(1, (chunk if chunk is not None else CHUNK) // T)
    for r0 in range(0, runs, per):
        r1 = min(runs, r0 + per)
        dq = errors.draw(model, rng, (r1 - r0, T))  # (runs r0..r1-1, T, m), each actuator in its unit [m or rad]
        for k in range(S):
            for j in np.unique(choice[k][choice[k] >= 0]):  # one batched exact-FK call per counterpart used
                legs = li.subsets[j]
                at = np.flatnonzero(choice[k] == j)
                sol = perturbed_tcp_solves(model, poses[at], legs, np.swapaxes(dq[:, at][..., list(legs)], 0, 1))
                out[k][r0:r1, at] = np.swapaxes(sol.e, 0, 1)  # (runs, T_at, 3)
                new = (first[k, at] == 0) & sol.code.any(axis=1)  # a first failing run in this block
                first[k, at[new]] = sol.code[new][np.arange(int(new.sum())), np.argmax(sol.code[new] != 0, axis=1)]
                failures, worst = failures + sol.failures, max(worst, sol.fk_residual_max)
            if progress is not None and r1 == runs:
                progress(k + 1)
    bad = first != 0  # (S, T): a sample failing in any run leaves every run
    out[np.broadcast_to(bad[:, None, :], out.shape[:3])] = np.nan
    code[bad] = first[bad]
    valid = ev.reachable[None] & (code == 0)
    if not valid.any():
        raise NoUsableDataError(f"simulate trajectory ({model.name}): no sample is usable for any strategy "
                                f"({_describe(_counts(code))} beyond {_describe(excluded)})")
    return TrajectorySimulation(model.name, t, poses, strategies, li.subsets, choice, out, failures, worst, errors, seed,
                                runs, int(np.count_nonzero(~ev.reachable)), kinematic_state(model, poses).tcp,
                                valid=valid, excluded=excluded, strategy_excluded=tuple(_counts(c) for c in code))


# ---------------------------------------------------------------- issue #11: what redundancy buys

BEST_HYBRID = "best hybrid (per pose the LFNI counterpart, m - n chains in force control)"
ALL_POSITION = "all-position (every actuator in position control, least-squares pose)"


@dataclass(frozen=True, eq=False)
class ModeComparison:
    """The best hybrid mode against all-position control on common poses and common error draws.

    rows : mode label -> {"rms_length", "rms_rotation", "predicted_length", "predicted_rotation"}
        [m, rad]: the root mean square over every valid pose and draw of |e| and |dtheta|, and the
        linear predictions (LFNI s and ||J_t J_b^+ Theta||_F s; E_R, ||J_w J_b^+ Theta||_F s).
    reduction_pct : 100 (1 - all-position / best hybrid) of each quantity (> 0: redundancy pays).
    poses : (N_c, n) the valid poses (reachable, both modes solved in every draw); excluded :
        {reason: poses}; n_requested : poses drawn; seed; error_model.
    note : the one line for m = n ("" otherwise).
    """

    model: str
    rows: dict
    reduction_pct: dict
    poses: np.ndarray
    excluded: dict
    n_requested: int
    seed: int
    error_model: JointErrorModel
    note: str = ""


def compare_modes(model: Manipulator, window, n_poses: int = 1000, n_draws: int = 50,
                  errors: JointErrorModel = JointErrorModel(), seed: int = 0, max_memory=None,
                  chunk: int | None = None) -> ModeComparison:
    """Monte Carlo of the best hybrid mode (at each pose the counterpart attaining LFNI, Eq. 26,
    exact forward kinematics of its n perturbed lengths) against every actuator in position
    control (:func:`kinematics.least_squares_pose` of all m perturbed lengths), with one error draw
    per (pose, draw, actuator) serving both modes. A pose is kept only where both modes solve
    every draw. With m = n the two modes coincide and ``note`` says so. chunk : about this many
    solves per batch (None: the solver path's own); the errors are drawn a block of poses at a time,
    the same numbers as one draw, so the results do not depend on it."""
    from .indices import nothing_to_choose
    from ..kernels import compiled

    lower, upper = window_pair(window, f"two poses of {model.n} coordinates")
    lower, upper = (validate.poses(w, model.parameterisation, "window") for w in (lower, upper))
    if lower.shape != (model.n,) or upper.shape != (model.n,) or (lower > upper).any():
        raise InputError(f"window: expected (lower, upper), two poses of {model.n} coordinates with lower <= upper")
    n_poses = count(n_poses, "n_poses (poses)", 1, MAX_POSES)
    n_draws = count(n_draws, "n_draws (draws)", 1, MAX_DRAWS)
    seed = seed_value(seed)
    if not isinstance(errors, JointErrorModel):
        raise InputError(f"errors: expected a JointErrorModel, got {type(errors).__name__}")
    require_memory(2 * monte_carlo_bytes(model, n_poses, n_draws, model.m),
                   f"the mode comparison of {n_poses} poses x {n_draws} draws", limit=max_memory)
    rng = np.random.default_rng(seed)
    drawn = rng.uniform(lower, upper, size=(n_poses, model.n))
    ev = evaluate_poses(model, drawn, max_memory=max_memory)
    code = _exclusion(np.asarray(ev.reason), np.zeros(n_poses, bool))
    at = np.flatnonzero(code == 0)
    everyone = tuple(range(model.m))
    # each actuator in its unit [m or rad], drawn a block of poses at a time (StreamedErrors: the numbers of
    # one draw of (n_poses, n_draws, m)); per draw only |e| and |dtheta| of each mode are kept
    dq = StreamedErrors(errors, model, rng, n_poses, n_draws, at, everyone)
    size = {k: nan_array((at.size, n_draws)) for k in ("best", "rot best", "all", "rot all")}
    bad = np.zeros(at.size, np.int8)
    best = np.asarray(ev.indices.argmin)[at]
    per = max(1, (chunk if chunk is not None else COMPILED_CHUNK if compiled() else CHUNK) // n_draws)
    for lo in range(0, at.size, per):
        hi = min(at.size, lo + per)
        dq_c = dq.rows(lo, hi)  # (hi - lo, D, m)
        for j in np.unique(best[lo:hi]):
            legs = ev.indices.subsets[j]
            k = np.flatnonzero(best[lo:hi] == j)
            sol = perturbed_tcp_solves(model, drawn[at[lo + k]], legs, dq_c[k][..., list(legs)])
            size["best"][lo + k], size["rot best"][lo + k] = np.linalg.norm(sol.e, axis=-1), np.linalg.norm(sol.rotation, axis=-1)
            bad[lo + k] = np.where(sol.code.any(axis=1), sol.code.max(axis=1), bad[lo + k])
        sol = perturbed_tcp_solves(model, drawn[at[lo:hi]], everyone, dq_c)
        size["all"][lo:hi], size["rot all"][lo:hi] = np.linalg.norm(sol.e, axis=-1), np.linalg.norm(sol.rotation, axis=-1)
        bad[lo:hi] = np.where((bad[lo:hi] == 0) & sol.code.any(axis=1), sol.code.max(axis=1), bad[lo:hi])
    code[at] = bad
    keep = bad == 0
    if not keep.any():
        raise NoUsableDataError(f"compare modes ({model.name}): none of the {n_poses} poses drawn is usable "
                                f"({_describe(_counts(code))})")
    poses = drawn[at[keep]]
    # linear predictions, each actuator's standard deviation in its own unit (m or rad): for the
    # best counterpart sqrt(sum_j (J_t J_be^-1 Theta)_kj^2 s_j^2) (= LFNI s when every s_j = s), for
    # all-position the same with J_b^+
    kept = best[keep]
    pred_len, pred_rot = np.empty(poses.shape[0]), np.empty(poses.shape[0])
    for j in np.unique(kept):
        k = np.flatnonzero(kept == j)
        pred_len[k] = np.linalg.norm(linear_rms(model, poses[k], ev.indices.subsets[j], errors), axis=-1)
        pred_rot[k] = linear_rotation_rms(model, poses[k], ev.indices.subsets[j], errors)
    all_len = np.linalg.norm(linear_rms(model, poses, everyone, errors), axis=-1)
    all_rot = linear_rotation_rms(model, poses, everyone, errors)
    rms = lambda x: float(np.sqrt(np.mean(x * x)))  # noqa: E731
    rows = {
        BEST_HYBRID: {"rms_length": rms(size["best"][keep]),
                      "rms_rotation": rms(size["rot best"][keep]),
                      "predicted_length": rms(pred_len), "predicted_rotation": rms(pred_rot)},
        ALL_POSITION: {"rms_length": rms(size["all"][keep]),
                       "rms_rotation": rms(size["rot all"][keep]),
                       "predicted_length": rms(all_len), "predicted_rotation": rms(all_rot)},
    }
    a, b = rows[BEST_HYBRID], rows[ALL_POSITION]
    reduction = {k: 100.0 * (1.0 - b[k] / a[k]) if a[k] else float("nan") for k in a}
    return ModeComparison(model.name, rows, reduction, poses, _counts(code), n_poses, seed, errors, nothing_to_choose(model))
