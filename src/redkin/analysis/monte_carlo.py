"""Monte Carlo TCP-error simulation over a workspace window (paper Sec. 3.2, 3.3; Algorithm 1).

Joint errors (:mod:`redkin.analysis.joint_errors`) act on the position-controlled chains only; the
force-controlled chain contributes none. The perturbed pose is the EXACT forward kinematics of
the perturbed lengths of the position-controlled chains (Algorithm 1, line 8),
solved by batched Newton and checked per solve; the TCP error is
e = TCP(p) - TCP(p_r) [m] in the base frame. The linear map of Eq. (25)
gives the prediction the simulation is compared with:

    rms(e_k) ~= sqrt(sum_j (Lambda_k J_t J_be^-1)_kj^2 s_j^2),   s_j = std of leg j's error.

The same perturbed solves serve the trajectories (:mod:`redkin.analysis.trajectory`) and the
comparison of the best hybrid mode with all-position control (:func:`redkin.analysis.mode_comparison.compare_modes`, issue #11).
Statistics follow conventions.md ("Error simulations").
"""

from __future__ import annotations

from collections import abc
from dataclasses import dataclass, field

import numpy as np

from .. import validate
from ..core.linalg import inverse_or_singular_T
from ..errors import InputError, NoUsableDataError, require_memory
from .forward import FK_STATUS, compiled_fk_plan, DIVERGE_FACTOR, divergence_size, forward_kinematics, least_squares_pose
from .indices import counterpart_subsets, tcp_error_gains
from .joint_errors import JointErrorModel, StreamedErrors
from .kinematics import inverse_kinematics, kinematic_state, kinematic_state_T, tcp_position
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
MAX_POSES, MAX_DRAWS = 10**9, 10**7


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


def exclusion_codes(reason_bits: np.ndarray, singular_counterpart: np.ndarray) -> np.ndarray:
    """Exclusion code (N,) int8 (0 = valid) from workspace reason bits, by priority."""
    code = np.zeros(reason_bits.shape, np.int8)
    for mask, c in ((singular_counterpart, 4), ((reason_bits & SINGULAR) > 0, 3),
                    ((reason_bits & JOINT_LIMIT) > 0, 2), ((reason_bits & STROKE) > 0, 1),
                    ((reason_bits & CLOSURE) > 0, 6)):  # off the motion: nothing else is meaningful
        code[mask] = c  # lowest priority first: the last assignment wins
    return code


def exclusion_label(code: int) -> str:
    """The reason behind exclusion code ``code`` ("" for a valid pose or sample). The table (the
    numbers ``exclusion`` arrays and the npz files of `simulate workspace --out` hold): 1 stroke,
    2 joint limit, 3 singular, 4 counterpart singular, 5 exact FK refused by the check, 6 closure,
    FK_CODE (8) + the FK status: 9 max_iterations, 10 singular, 11 non_finite, 12 diverged, 13 unreachable."""
    if code >= FK_CODE and 0 < code - FK_CODE < len(FK_STATUS):
        return f"{EXCLUDED_FK}: {FK_STATUS[code - FK_CODE]}"
    return _LABELS.get(int(code), EXCLUDED_FK if code else "")


def exclusion_counts(codes: np.ndarray) -> dict[str, int]:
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


def describe_exclusions(excluded: dict) -> str:
    """One line of {reason: count} (:func:`exclusion_counts`): "120 stroke limit violated, ..." or "none excluded"."""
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
                + (f"; excluded: {describe_exclusions(self.excluded)}" if self.excluded else ""))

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


def _solved_pose_outputs(model, p_r, legs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q (K, k) [m or rad] the legs' IK, TCP (K, 3) [m], R (K, 3, 3)) at solved poses p_r (K, n): what
    ``inverse_kinematics``, ``tcp_position`` and ``parameterisation.rotation`` give. A derived motion is
    solved once, by the state the FK itself iterates on (``kinematic_state_T``: its fast path), not once per
    output with every leg's joints (two thirds of a chain model's Monte Carlo time)."""
    if model.is_explicit_distance:  # closed-form frames: the reference formulas themselves
        return inverse_kinematics(model, p_r)[0][:, legs], tcp_position(model, p_r), model.parameterisation.rotation(p_r)
    st = kinematic_state_T(model, np.ascontiguousarray(p_r.T))
    return st["q"][legs].T, st["tcp"].T, np.moveaxis(st["R"], -1, 0)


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

def perturbed_tcp_solves(model, poses, legs, dq, chunk: int | None = None, progress=None) -> PerturbedSolves:
    """Exact FK of the lengths q(p)[legs] + dq for every draw (Algorithm 1, lines 6-9).

    poses (N, n), dq (N, D, k) [m] or a :class:`StreamedErrors` of that shape. Solves ``chunk`` at a time (None: :data:`CHUNK`, or :data:`COMPILED_CHUNK`
    on the compiled path) from p itself, ``chunk // D`` poses per call of ``progress``; every accepted
    solve is checked independently (the IK of its pose against the lengths asked for). With the
    compiled backend and distance legs (:func:`redkin.analysis.forward.compiled_fk_plan`) each chunk is one
    call of :func:`redkin.kernels.fk.perturbed_solves` (the same Newton, check, TCP and rotation
    errors, fused); a test holds the two paths equal. legs : k distinct 0-based legs (the columns of dq).
    """
    legs = list(validate.legs_subset(legs, model.m, "legs"))
    nominal = kinematic_state_T(model, np.ascontiguousarray(validate.poses(poses, model.parameterisation).reshape(-1, model.n).T))
    tcp, q, R_nominal = nominal["tcp"].T, nominal["q"][legs].T, np.moveaxis(nominal["R"], -1, 0)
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
            back, tcp_r, R_r = _solved_pose_outputs(model, sol.p[ok], legs)
            worst = max(worst, float(np.max(np.abs(back - q_r[ok]))))  # independent check of every solve
            block = np.full(q_r.shape[:2] + (3,), np.nan)
            block[ok] = np.broadcast_to(tcp[sl, None, :], block.shape)[ok] - tcp_r
            e[sl] = block
            # the orientation error: the rotation vector of R(p_r) R(p)^T in the base frame (to first order
            # J_w (p_r - p), the quantity E_R bounds), R(p) the nominal's
            R_p = np.broadcast_to(R_nominal[sl, None], q_r.shape[:2] + (3, 3))[ok]
            block = np.full(q_r.shape[:2] + (3,), np.nan)
            block[ok] = rotation_vector(R_r @ np.swapaxes(R_p, -1, -2))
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


def error_rms(e: np.ndarray, axis: int) -> np.ndarray:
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
        forward.least_squares_pose; ``force_legs`` ignored). The rotation error of every draw
        (the rotation vector of R(p_r) R(p)^T) is kept beside the TCP error (``rotation_rms``).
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
    code = exclusion_codes(np.asarray(ev.reason), counterpart_singular(model, drawn, legs) & ev.reachable)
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
    excluded = exclusion_counts(code)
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
            f"is usable ({describe_exclusions(excluded)}){why}"
        )
    whole = not failed.any()  # then the outputs are the solves' own arrays (no (N, D, 3) copies)
    poses, e = drawn[keep], (solves.e if whole else solves.e[~failed])
    rms = error_rms(e, axis=1)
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
