"""Reachable space on a pose grid and the global indices (paper Sec. 2.3, Eqs. 27-29).

The grid is a regular lattice over a pose box; every sample gets its local
indices and a reachability verdict. Global indices:

    mean LFNI over the reachable samples                      Eq. (27)
    GFNI = best(worst(LFNI in V)), V a sliding window          Eqs. (28)-(29)

The worst-best subsampling is a separable sliding maximum along each grid axis
followed by a minimum over window positions; an unreachable sample (+inf) makes
every window holding it +inf.
"""

from __future__ import annotations

import contextlib
import math
import weakref
from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from .. import validate
from . import indices
from . import fused
from .crossing import CrossingMap, crossing_map, determinant_signs_T, grid_signs_T, jacobian_signs_T
from ..errors import InputError, ResourceLimitError, require_memory
from .indices import LocalIndices, checked_subsets, counterpart_errors_T, counterpart_subsets, indices_from_T
from .kinematics import closure_failed_T, kinematic_state_T, reachability_T
from ..kernels.backend import SMALL_REQUEST_POSES, compiled_for, reference_while_small
from ..kernels.tables import kernel_tables
from ..model import Manipulator, WorkspaceSettings

#: Reachability flags (bits of :attr:`WorkspaceMap.reason`).
STROKE, SINGULAR, JOINT_LIMIT, CLOSURE = 1, 2, 4, 8
REASONS = {STROKE: "stroke limit violated", SINGULAR: "every counterpart singular", JOINT_LIMIT: "passive-joint limit violated",
           CLOSURE: "the motion or a leg does not close"}

#: Windows whose value is within this of the best count as tied (conventions.md).
TIE_ATOL = 1e-9
_ALIGN_RTOL = 1e-9
CHUNK = 8192

#: More samples than this along one grid axis can never be evaluated (and would overflow
#: the integer sample counts): refused outright, whatever the memory limit.
MAX_AXIS_SAMPLES = 2**40


def workspace_bytes_per_sample(m: int, n: int, s: int) -> int:
    """Peak bytes per grid sample of :func:`evaluate_workspace` for m legs, n pose coordinates
    and s counterparts: the float arrays per sample (points n, E s, E_dir 3s, q m, lfni 1) twice
    (the evaluation is built from pose-last copies), 4 more floats of flags and argmin, and the
    bool stroke flags. Model A (m 4, n 3, s 4): 432 B against a measured tracemalloc peak of
    426 B per sample (benchmarks/memory_estimates.py)."""
    return 8 * (2 * (n + 4 * s + m + 1) + 4) + 2 * m + 8



def chunk_bytes(samples: int) -> float:
    """Temporaries of one chunk of CHUNK samples (kinematic state, Jacobians, indices): 1400 B per
    sample of the chunk (measured about 1200 B for model A and the design family)."""
    return float(min(samples, CHUNK)) * 1400


#: Extra bytes per sample of the worst-best subsampling (the sliding maxima along each axis).
GFNI_BYTES_PER_SAMPLE = 8 * 3


def _steps(span: np.ndarray, step: np.ndarray, field: str) -> np.ndarray:
    """Number of steps span / step, required to be a whole number."""
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        k = span / step
    if not (np.isfinite(k).all() and (k < MAX_AXIS_SAMPLES).all()):
        bad = int(np.argmax(~(np.isfinite(k) & (k < MAX_AXIS_SAMPLES))))
        raise ResourceLimitError(
            f"{field}: step {step[bad]:g} over a span of {span[bad]:g} gives {k[bad]:.3g} samples along "
            f"coordinate {bad + 1}, far more than can be evaluated; use a coarser step"
        )
    if not (np.abs(k - np.round(k)) <= _ALIGN_RTOL * np.maximum(1, np.abs(k))).all():  # np.allclose, rtol 0
        bad = int(np.argmax(np.abs(k - np.round(k))))
        raise InputError(f"{field}: step {step[bad]} does not divide {span[bad]} (coordinate {bad + 1}); choose a step that does")
    return np.round(k).astype(int)


@dataclass(frozen=True, eq=False)
class PoseGrid:
    """Regular grid over the pose box [lower, upper] with the given step (pose units).

    The box ends are samples, and so is 0 where the box contains it (the grid is
    aligned to the origin). ``axes[k]`` (shape[k],) are the sample coordinates.
    """

    lower: np.ndarray
    upper: np.ndarray
    step: np.ndarray

    def __post_init__(self):
        lo = validate.finite_array(self.lower, "grid lower", None, "(n,)")
        hi = validate.finite_array(self.upper, "grid upper", None, "(n,)")
        st = validate.finite_array(self.step, "grid step", None, "(n,)")
        if not (lo.ndim == hi.ndim == st.ndim == 1 and lo.shape == hi.shape == st.shape):
            raise InputError(f"grid: lower, upper and step must be lists of the same length n, got lengths {lo.size}, {hi.size}, {st.size}")
        if (st <= 0).any():
            raise InputError(f"grid step: every step must be > 0, got {st.tolist()}")
        if (hi < lo).any():
            k = int(np.argmax(hi < lo))
            raise InputError(f"grid: lower > upper for coordinate {k + 1} ({lo[k]} > {hi[k]})")
        _steps(hi - lo, st, "grid step")
        straddles = (lo < 0) & (hi > 0)
        if straddles.any():  # 0 must be a sample
            _steps(np.where(straddles, -lo, st), st, "grid alignment (0 must be a sample)")
        for name, value in (("lower", lo), ("upper", hi), ("step", st)):
            object.__setattr__(self, name, value)
        # the shape and the axes, once (hot paths ask for them often; the grid is frozen)
        shape = tuple(int(k) + 1 for k in _steps(hi - lo, st, "grid step"))
        object.__setattr__(self, "_shape", shape)
        object.__setattr__(self, "_axes", None)
        object.__setattr__(self, "_windows", {})

    @classmethod
    def from_settings(cls, ws: WorkspaceSettings, step=None) -> "PoseGrid":
        return cls(ws.lower, ws.upper, ws.step if step is None else step)

    @property
    def n(self) -> int:
        return len(self.lower)

    @property
    def shape(self) -> tuple[int, ...]:
        return self._shape

    @property
    def size(self) -> int:
        """Number of samples (a Python int: no overflow however fine the step)."""
        return math.prod(self.shape)

    def require_memory(self, bytes_per_sample: float, what: str = "the workspace grid", max_memory=None) -> None:
        """Refuse (ResourceLimitError) before any allocation when the grid's samples would need
        more than the memory limit (:func:`redkin.errors.require_memory`)."""
        shape = " x ".join(map(str, self.shape))
        require_memory(float(self.size) * bytes_per_sample, f"{what} of {float(self.size):.3g} samples ({shape})", limit=max_memory)

    @property
    def axes(self) -> tuple[np.ndarray, ...]:
        """(shape[k],) sample coordinates per axis, read-only (built once)."""
        if self._axes is None:
            # rounded so that printed window bounds read 0.55, not 0.5499999999999999
            axes = tuple(np.round(np.linspace(lo, hi, k), 12) for lo, hi, k in zip(self.lower, self.upper, self.shape))
            for a in axes:
                a.flags.writeable = False
            object.__setattr__(self, "_axes", axes)
        return self._axes

    def points(self) -> np.ndarray:
        """All samples, (*shape, n)."""
        return np.stack(np.meshgrid(*self.axes, indexing="ij"), axis=-1)

    def window_samples(self, size) -> np.ndarray:
        """Samples per axis of a window of ``size`` (n,) pose units: size / step + 1 (a copy)."""
        try:  # the check below runs once per window size of this grid
            key = tuple(float(v) for v in np.asarray(size, float).reshape(-1))
        except (TypeError, ValueError):
            key = None
        if key is not None and key in self._windows:
            return self._windows[key].copy()
        w = self._window_samples(size)
        if key is not None:
            self._windows[key] = w.copy()
        return w

    def _window_samples(self, size) -> np.ndarray:
        size = validate.finite_array(size, "window", self.n, f"({self.n},) pose units")
        if (size < 0).any():
            raise InputError(f"window: sizes must be >= 0, got {size.tolist()}")
        w = _steps(size, self.step, "window") + 1
        too_big = w > np.array(self.shape)
        if too_big.any():
            k = int(np.argmax(too_big))
            raise InputError(
                f"window: size {size[k]} of coordinate {k + 1} is larger than the box "
                f"[{self.lower[k]}, {self.upper[k]}]"
            )
        return w


@dataclass(frozen=True, eq=False)
class PoseEvaluation:
    """Local indices and reachability at a batch of poses (..., n).

    indices : LocalIndices, with +inf (and argmin -1) wherever the pose is unreachable;
        its fields are also readable here (``ev.lfni``, ``ev.E``, ``ev.E_dir``, ...).
    reachable (...,) bool; reason (...,) int bit flags STROKE | SINGULAR | JOINT_LIMIT;
    stroke_violated (..., m) bool; q (..., m) [m].
    """

    indices: LocalIndices
    reachable: np.ndarray
    reason: np.ndarray
    stroke_violated: np.ndarray
    q: np.ndarray

    def __getattr__(self, name):  # subsets, E, E_dir, lfni, argmin from the local indices
        if name == "indices":
            raise AttributeError(name)
        return getattr(self.indices, name)


def _reachability_T(model: Manipulator, state: dict) -> tuple[np.ndarray, np.ndarray]:
    """Stroke violations (m, N) and passive-joint limit violations (N,): :func:`redkin.analysis.kinematics.reachability_T`."""
    return reachability_T(model, state)


def evaluate_poses_T(model: Manipulator, pT: np.ndarray, subsets, A=None, B=None, signs=None):
    """Pose-last evaluation of pT (n, N): E (s, N), E_dir (s, 3, N), q (m, N), stroke (m, N), joint (N,)
    int8 bits JOINT_LIMIT (a passive-joint limit) | CLOSURE (the motion or a leg does not close).

    A, B override the model's joint centres, (m, 3) or per sample (m, 3, N) (design studies).
    signs : optional (s, N) int8, filled with the signs of det J_be(S) from the same kinematic state
    (analysis.crossing.jacobian_signs_T: the singularity-crossing check without a second state).
    """
    N, s = pT.shape[1], len(subsets)
    E, E_dir = np.empty((s, N)), np.empty((s, 3, N))
    q, stroke, joint = np.empty((model.m, N)), np.empty((model.m, N), bool), np.empty(N, np.int8)
    for lo in range(0, N, CHUNK):
        sl = slice(lo, lo + CHUNK)
        cut = (lambda G: G if G is None or G.ndim == 2 else G[..., sl])
        state = kinematic_state_T(model, pT[:, sl], A=cut(A), B=cut(B))
        E[:, sl], E_dir[..., sl] = counterpart_errors_T(state, model.theta, subsets)
        q[:, sl] = state["q"]
        stroke[:, sl], limit = _reachability_T(model, state)
        joint[sl] = np.where(limit, JOINT_LIMIT, 0) | np.where(closure_failed_T(state), CLOSURE, 0)
        if signs is not None:
            signs[:, sl] = jacobian_signs_T(state["J_b"], subsets)
    return E, E_dir, q, stroke, joint


def pose_evaluation_from_T(subsets, E, E_dir, q, stroke, joint, batch) -> PoseEvaluation:
    """PoseEvaluation (leading shape ``batch``) from the pose-last outputs of :func:`evaluate_poses_T`."""
    # joint: bits JOINT_LIMIT | CLOSURE per pose (a bool array means JOINT_LIMIT)
    joint = np.where(joint, JOINT_LIMIT, 0) if joint.dtype == bool else joint.astype(np.int16)
    reason = np.where(stroke.any(axis=0), STROKE, 0) | joint
    regular = np.isfinite(E) & np.isfinite(E_dir).all(axis=1)  # a NaN index (degenerate leg) counts as singular
    reason |= np.where(regular.any(axis=0), 0, SINGULAR)
    reachable = reason == 0
    E = np.where(regular, E, np.inf)
    E_dir = np.where(regular[:, None], E_dir, np.inf)
    E = np.where(reachable, E, np.inf)
    E_dir = np.where(reachable[None, None], E_dir, np.inf)
    m = q.shape[0]
    return PoseEvaluation(
        indices=indices_from_T(subsets, E, E_dir, batch, reason, m),
        reachable=reachable.reshape(batch),
        reason=reason.reshape(batch).astype(np.int8),
        stroke_violated=stroke.T.reshape(batch + (m,)),
        q=q.T.reshape(batch + (m,)),
    )


def evaluate_poses(model: Manipulator, p, subsets=None, max_memory=None, signs=None) -> PoseEvaluation:
    """Local indices and reachability at poses p (..., n) (one batched call).

    subsets : counterparts, each n distinct 0-based legs (default: every n-subset, as
    :func:`~redkin.analysis.indices.local_indices`). max_memory : as in :func:`evaluate_workspace` (the estimate is checked before the work).
    signs : optional (s, N) int8 array filled with the determinant signs (:func:`evaluate_poses_T`).
    """
    p = validate.poses(p, model.parameterisation)
    subsets = counterpart_subsets(model.m, model.n) if subsets is None else checked_subsets(subsets, model.m, model.n)
    batch = p.shape[:-1]
    N = math.prod(batch)
    require_memory(float(N) * workspace_bytes_per_sample(model.m, model.n, len(subsets)) + chunk_bytes(N),
                   f"the evaluation of {N} poses", limit=max_memory)
    out = evaluate_poses_T(model, p.reshape(-1, model.n).T, subsets, signs=signs)
    return pose_evaluation_from_T(subsets, *out, batch)


@dataclass(frozen=True, eq=False)
class WorkspaceMap:
    """A model evaluated on a grid: :class:`PoseEvaluation` fields shaped like ``grid.shape``."""

    grid: PoseGrid
    evaluation: PoseEvaluation
    #: The singularity crossings of the grid (analysis.crossing.CrossingMap), or None when not checked.
    crossing: CrossingMap | None = None

    def __getattr__(self, name):  # lfni, E, reachable, ... straight from the evaluation
        if name in ("grid", "evaluation", "crossing"):
            raise AttributeError(name)
        return getattr(self.evaluation, name)

    @property
    def reachable_fraction(self) -> float:
        return float(np.mean(self.evaluation.reachable))

    def mean_lfni(self) -> float:
        """Eq. (27): the mean of LFNI over the reachable samples (uniform grid cells); inf if none."""
        L = self.evaluation.lfni[self.evaluation.reachable]
        return float(L.mean()) if L.size else float("inf")

    def reason_counts(self) -> dict[str, int]:
        r = self.evaluation.reason
        return {text: int(np.count_nonzero(r & bit)) for bit, text in REASONS.items()}


def workspace_grid(model: Manipulator, grid: PoseGrid | None = None) -> PoseGrid:
    """``grid``, or the grid of the model's workspace settings; checked against the model."""
    if grid is None:
        if model.workspace is None:
            raise InputError(f"model {model.name!r}: no [workspace] settings; pass a PoseGrid")
        grid = PoseGrid.from_settings(model.workspace)
    if not isinstance(grid, PoseGrid):
        raise InputError(f"grid: expected a PoseGrid, got {type(grid).__name__}")
    if grid.n != model.n:
        raise InputError(f"grid: {grid.n} coordinates for a model with n = {model.n}")
    return grid


def window_size(model: Manipulator, window=None) -> np.ndarray:
    """``window`` [pose units], or the model's [workspace] window; InputError when neither is given."""
    if window is None:
        if model.workspace is None:
            raise InputError(f"model {model.name!r}: no window size; pass window=")
        window = model.workspace.window
    return window


def workspace_bytes(model: Manipulator, grid: PoseGrid, extra_per_sample: float = 0.0) -> float:
    """Estimated peak memory [bytes] of :func:`evaluate_workspace` on ``grid`` (plus ``extra_per_sample``)."""
    s = len(counterpart_subsets(model.m, model.n))
    return float(grid.size) * (workspace_bytes_per_sample(model.m, model.n, s) + extra_per_sample) + chunk_bytes(grid.size)


def evaluate_workspace(model: Manipulator, grid: PoseGrid | None = None, max_memory=None,
                       extra_bytes_per_sample: float = 0.0, what: str = "the workspace grid",
                       crossing: bool = True) -> WorkspaceMap:
    """Evaluate every sample of ``grid`` (default: the model's workspace settings), and (``crossing``)
    check it for singularity crossings from the nominal pose (:func:`redkin.analysis.crossing.crossing_map`).

    max_memory : bytes, a size string ('4G') or None (``$REDKIN_MAX_MEMORY``, else half the
        machine's memory). The estimated peak (:func:`workspace_bytes`) is checked before any
        allocation; ResourceLimitError (an InputError) says the estimate and the override.
    """
    grid = workspace_grid(model, grid)
    s = len(counterpart_subsets(model.m, model.n))
    grid.require_memory(workspace_bytes_per_sample(model.m, model.n, s) + extra_bytes_per_sample
                        + chunk_bytes(grid.size) / max(grid.size, 1), what, max_memory)
    with small_request(model, grid.size):
        if not crossing:
            return WorkspaceMap(grid, evaluate_poses(model, grid.points(), max_memory=max_memory))
        signs = np.empty((s, grid.size), np.int8)
        ev = evaluate_poses(model, grid.points(), max_memory=max_memory, signs=signs)
        return WorkspaceMap(grid, ev, crossing_map(model, grid, max_memory=max_memory, sign=signs))


def small_request(model: Manipulator, poses: int):
    """The context of a grid request over ``poses`` poses: for n >= 4 :func:`redkin.kernels.backend.
    reference_while_small` (a small grid on the reference throughout: its kernels would compile for
    10-16 s at a first run), for every step of the request equals the kernels bit for bit: the kinematic
    state, E(S) and the value-only LFNI by the kernels' Gauss-Jordan (general_indices.counterpart_errors_gj_T),
    the determinant signs by their elimination (kernels.crossing.elimination_signs), the window maxima
    (exact); n <= 3 decides call by call (compiled_for, whose small calls cost less)."""
    return reference_while_small(poses) if model.n >= 4 else contextlib.nullcontext()


# ---------------------------------------------------------------- worst-best subsampling


@dataclass(frozen=True, eq=False)
class GFNIResult:
    """GFNI (Eq. 29) and its optimal window.

    value : float, +inf when no window is fully reachable.
    lower, upper : (n,) bounds of the chosen window (pose units); NaN if value is +inf.
    ties : (k, 2, n) every window within TIE_ATOL of the best, as [lower, upper], in
        lexicographic order of the lower corner (the first is the chosen one).
    window_values : (*positions) the worst value of every window position (+inf for a window left out).
    straddling : windows left out because they straddle a singularity no sample hits (a grid edge
        across which the machine crosses one, analysis.crossing), that would otherwise be finite;
        None when the grid was not checked.
    """

    value: float
    lower: np.ndarray
    upper: np.ndarray
    ties: np.ndarray
    window_values: np.ndarray
    window_samples: np.ndarray
    straddling: int | None = None

    @property
    def finite(self) -> bool:
        return bool(np.isfinite(self.value))


def sliding_worst(values: np.ndarray, window_samples, axes=None) -> np.ndarray:
    """Max over every window of ``window_samples`` samples along ``axes`` (default: all).

    Separable: the max over a box is the max along each axis in turn. Result shape
    shape[k] - w[k] + 1 along each windowed axis.
    """
    out = np.asarray(values, float)
    axes = range(out.ndim) if axes is None else axes
    for ax, w in zip(axes, window_samples):
        out = sliding_window_view(out, int(w), axis=ax).max(axis=-1)
    return out


#: Maps up to this many samples take the one-call direct window scan (its cost is the call's).
SMALL_MAP = 1 << 15


def worst_best(values: np.ndarray, grid: PoseGrid, window_samples, straddle=None) -> GFNIResult:
    """GFNI = best(worst(values in V)) over all window positions V (Eqs. 28-29).

    straddle : optional (*positions) bool, the windows that straddle a singularity
        (:meth:`redkin.analysis.crossing.CrossingMap.straddling`): left out (+inf), and counted.
    """
    values = np.asarray(values, float)
    try:
        w = np.asarray(window_samples, int).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(f"window samples: expected {grid.n} whole numbers, got {window_samples!r}") from None
    if values.shape != grid.shape:
        raise InputError(f"values: expected the grid's shape {grid.shape}, got {values.shape}")
    if w.shape != (grid.n,) or (w < 1).any() or (w > np.array(grid.shape)).any():
        raise InputError(f"window samples: expected {grid.n} counts from 1 to the grid shape {grid.shape}, got {w.tolist()}")
    # the maxima are exact (the same values on either path), so a small map may take the reference (a
    # few comparisons per value: a 6-DOF model's 15625-sample map in ~2 ms, its kernel compiles ~1 s)
    fast = compiled_for(values.size, SMALL_REQUEST_POSES)
    if grid.n == 3 and fast and values.size <= SMALL_MAP:  # one call costs less than three
        from ..kernels.gfni_compiled import window_max_3d

        W = window_max_3d(np.ascontiguousarray(values), int(w[0]), int(w[1]), int(w[2]))
    elif fast:  # van Herk per axis (NaN as +inf; maxima exact: the same values)
        from ..kernels.gfni_compiled import sliding_max

        W = sliding_max(values, w)
    else:
        if np.isnan(values).any():  # NaN is no value: unreachable (NaN would poison min and max)
            values = np.where(np.isnan(values), np.inf, values)
        W = sliding_worst(values, w)
    straddling = None
    if straddle is not None:
        W, straddling = _leave_out(W, straddle)
    best = float(W.min())
    axes = grid.axes
    if not np.isfinite(best):
        nan = np.full(grid.n, np.nan)
        return GFNIResult(float("inf"), nan, nan, np.zeros((0, 2, grid.n)), W, w, straddling)
    idx = np.argwhere(W <= best + TIE_ATOL)  # lexicographic: lowest (z, beta, gamma) corner first
    lower = np.stack([axes[k][idx[:, k]] for k in range(grid.n)], axis=-1)
    upper = np.stack([axes[k][idx[:, k] + w[k] - 1] for k in range(grid.n)], axis=-1)
    ties = np.stack((lower, upper), axis=1)
    return GFNIResult(best, ties[0, 0], ties[0, 1], ties, W, w, straddling)


def _leave_out(W: np.ndarray, straddle) -> tuple[np.ndarray, int]:
    """W with its straddling windows set to +inf, and the number of them that were finite."""
    straddle = np.asarray(straddle, bool)
    if straddle.shape != W.shape:
        raise InputError(f"straddle: expected the window positions' shape {W.shape}, got {straddle.shape}")
    if not straddle.any():  # nothing touched: the values stay bit for bit
        return W, 0
    return np.where(straddle, np.inf, W), int(np.count_nonzero(straddle & np.isfinite(W)))


def gfni(model: Manipulator, grid: PoseGrid | None = None, window=None, max_memory=None) -> tuple[GFNIResult, WorkspaceMap]:
    """GFNI of a model on its grid with a window of ``window`` pose units (default: the model's).

    max_memory : as in :func:`evaluate_workspace` (checked before any allocation).
    """
    grid = workspace_grid(model, grid)
    w = grid.window_samples(window_size(model, window))  # checked before the grid is evaluated
    with small_request(model, grid.size):
        wmap = evaluate_workspace(model, grid, max_memory, GFNI_BYTES_PER_SAMPLE, "the GFNI grid")
        return worst_best(wmap.lfni, wmap.grid, w, wmap.crossing.straddling(w)), wmap


# ---------------------------------------------------------------- streamed GFNI (value-only kernels)

#: Poses per evaluation chunk of a streamed grid, and the target size of one slab of planes.
STREAM_CHUNK = 1 << 16
#: A streamed GFNI keeps every window value (GFNIResult.window_values) up to this many windows.
KEEP_WINDOWS_MAX = 1 << 22


def lfni_values_T(model: Manipulator, pT: np.ndarray, subsets=None, signs=None) -> np.ndarray:
    """LFNI (N,) at pT (n, N), value only: min_S E(S) (Eq. 26), +inf where the pose is unreachable
    (stroke, passive-joint limit, closure, every counterpart singular), as ``evaluate_workspace``'s map.

    Compiled backend: a model of distance legs with n = 3 runs a fused kernel (the z-beta-gamma pose:
    :func:`redkin.kernels.lfni_zbg.zbg_lfni_T`, trig -> frames -> legs -> J_b, J_t -> LFNI; any other
    pose: :func:`redkin.kernels.lfni.distance_lfni_T` from its frames); any other model its kinematic
    state and the model-free value kernel. NumPy: the reference (:func:`evaluate_poses_T`). Equal bit
    for bit (n >= 4: the kernels' Gauss-Jordan, which the reference performs on arrays), +inf at the same
    poses (tested).
    signs : optional (s, N) int8, filled with the signs of det J_be(S) (analysis.crossing), from the
    same kinematic state where one is computed.
    """
    subsets = counterpart_subsets(model.m, model.n) if subsets is None else subsets
    # the value-only LFNI repeats the reference bit for bit (n >= 4 by the reference's Gauss-Jordan): a small
    # grid may take the reference while numba is not loaded (a first gfni of a chain model compiled ~10 s
    # for 1331 poses the reference evaluates in 0.1 s)
    if not compiled_for(pT.shape[1]):
        out = evaluate_poses_T(model, pT, subsets, signs=signs)
        return pose_evaluation_from_T(subsets, *out, (pT.shape[1],)).lfni
    from .indices import lfni_value_T
    if fused.fused_frames(model):  # no temporary per pose: one call
        c = _distance_consts(model)
        if signs is not None:
            signs[:] = determinant_signs_T(model, pT, subsets)
        return distance_lfni_values_T(model, pT, c[0], c[1], model_kernel_tables(model, subsets))[0]
    if signs is None and model.n == 3 and not model.is_explicit_distance and pT.shape[1] > 1:  # closed-form chain legs:
        # fused (bit for bit, tested; a single pose is not: the reference rounds it apart from a batch, measured)
        out = fused.chain_lfni_values(model, pT, subsets, indices.reference_indices_T)
        if out is not None:
            return out
    if signs is None and model.n == 2 and pT.shape[1] > 1:  # the x-y machines' fused kernel (bit for bit, tested)
        from .fused_planar import planar_lfni_values

        out = planar_lfni_values(model, pT, subsets)
        if out is not None:
            return out
    N = pT.shape[1]
    out = np.empty(N)
    step = STREAM_CHUNK if model.is_explicit_distance else CHUNK  # chain states: cache-sized, no concatenation
    for lo in range(0, N, step):
        sl = slice(lo, lo + step)
        if model.is_explicit_distance and model.n == 3:
            out[sl] = distance_lfni_values_T(model, pT[:, sl], model.platform_points[None], model.base_points[None],
                                             kernel_tables(model.theta, subsets))[0]
            if signs is not None:
                signs[:, sl] = determinant_signs_T(model, pT[:, sl], subsets)
            continue
        state = kinematic_state_T(model, pT[:, sl])
        if signs is not None:
            signs[:, sl] = jacobian_signs_T(state["J_b"], subsets)
        v = lfni_value_T(state["J_b"], state["J_t"], model.theta, subsets)
        stroke, joint = reachability_T(model, state)
        out[sl] = np.where(stroke.any(axis=0) | joint | closure_failed_T(state), np.inf, v)
    return out


#: Per model (immutable): the fused kernels' constant arguments and subset tables, built once.
_KERNEL_ARGS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _distance_consts(model: Manipulator) -> tuple:
    """(A (1, m, 3), B (1, m, 3), tool (3,), lo, hi (m,) strokes, base_cos, platform_cos (m,)) of a
    distance-leg model, contiguous float64, built once per model (the per-call cost of small grids)."""
    entry = _KERNEL_ARGS.setdefault(model, {})
    if "consts" not in entry:
        legs = model.kernel_legs
        cone = lambda x: -3.0 if x is None else float(np.cos(x))  # noqa: E731  (-3: no limit)
        entry["consts"] = (np.ascontiguousarray(model.platform_points[None], float),
                           np.ascontiguousarray(model.base_points[None], float), np.asarray(model.tool, float),
                           np.ascontiguousarray(model.strokes[:, 0], float),
                           np.ascontiguousarray(model.strokes[:, 1], float),
                           np.array([cone(leg.base_cone_max) for leg in legs]),
                           np.array([cone(leg.platform_cone_max) for leg in legs]))
    return entry["consts"]


def model_kernel_tables(model: Manipulator, subsets) -> tuple:
    """:func:`redkin.kernels.tables.kernel_tables` of the model's weights and ``subsets`` (s, n), built
    once per model (kept beside the model's other kernel arguments while the model lives)."""
    key = ("tables", tuple(map(tuple, subsets)))
    entry = _KERNEL_ARGS.setdefault(model, {})
    if key not in entry:
        entry[key] = kernel_tables(model.theta, subsets)
    return entry[key]


def distance_lfni_values_T(model: Manipulator, pT: np.ndarray, A: np.ndarray, B: np.ndarray, tables,
                           lean: bool = False) -> np.ndarray:
    """LFNI (D, N) of D designs of the model's legs with joint centres A, B (D, m, 3) at pT (3, N), by the
    fused compiled kernels (the reference's operations; ``lean``: the lean form, 1e-14 relative);
    ``tables`` from :func:`redkin.kernels.tables.kernel_tables` (n = 3). The z-beta-gamma pose: the
    vectorised kernel :func:`redkin.kernels.lfni_zbg.zbg_lfni_T`, trig and frames included; any other
    pose its frames."""
    from ..core.linalg import SINGULAR_RTOL
    from ..kernels import lfni as K
    from ..kernels.backend import apply_threads, readonly

    _, _, tool, lo, hi, base, plat = _distance_consts(model)
    A, B = np.ascontiguousarray(A, float), np.ascontiguousarray(B, float)
    apply_threads(pT.shape[1] * A.shape[0])
    if fused.fused_frames(model):
        from ..kernels.lfni_zbg import zbg_lfni_T

        return zbg_lfni_T(pT[0], pT[1], pT[1], pT[2], pT[2], False, A, B, tool, lo, hi, base, plat,  # angles: trig inside
                          *tables, SINGULAR_RTOL, not lean)
    r, R, J_r, J_w = model.parameterisation.frames_T(pT)
    return K.distance_lfni_T(*readonly(r, R, J_r, J_w, A, B, tool, lo, hi, base, plat, *tables, SINGULAR_RTOL, not lean))


def distance_lfni_grid_T(model: Manipulator, axes, A: np.ndarray, B: np.ndarray, tables,
                         lean: bool = False, signs: bool = False):
    """LFNI (D, N) of D designs (joint centres A, B (D, m, 3)) of a z-beta-gamma model on the grid
    axes[0] x axes[1] x axes[2] in C order, by :func:`redkin.kernels.lfni_zbg.zbg_lfni_T` with the
    trig of the axes only (no pose array); equal to :func:`distance_lfni_values_T` of its meshgrid.
    signs (exact only): (LFNI, sign bits (D, s) int8) in the same pass
    (:func:`redkin.kernels.lfni_zbg.zbg_lfni_signs_T`: which signs of det J_be(S) occur at each
    design's reachable poses, from the determinants the LFNI computes; analysis.crossing.design_straddles)."""
    from ..core.linalg import SINGULAR_RTOL
    from ..kernels.backend import apply_threads
    from ..kernels.lfni_zbg import zbg_lfni_signs_T, zbg_lfni_T

    _, _, tool, lo, hi, base, plat = _distance_consts(model)
    z, beta, gamma = (np.ascontiguousarray(a, float) for a in axes)
    apply_threads(z.size * beta.size * gamma.size * A.shape[0])
    if signs:
        if lean:
            raise InputError("signs: the determinant signs come with the exact LFNI only (lean=False)")
        return zbg_lfni_signs_T(z, np.cos(beta), np.sin(beta), np.cos(gamma), np.sin(gamma), True,
                                np.ascontiguousarray(A, float), np.ascontiguousarray(B, float), tool, lo, hi, base,
                                plat, *tables, SINGULAR_RTOL)
    return zbg_lfni_T(z, np.cos(beta), np.sin(beta), np.cos(gamma), np.sin(gamma), True,
                      np.ascontiguousarray(A, float), np.ascontiguousarray(B, float), tool, lo, hi, base, plat,
                      *tables, SINGULAR_RTOL, not lean)


def lfni_grid_T(model: Manipulator, axes, subsets=None, signs=None) -> np.ndarray:
    """LFNI (N,) of the grid axes[0] x ... x axes[n-1] in C order (as :func:`lfni_values_T` of its
    meshgrid): the z-beta-gamma kernel takes the axes themselves (trig of the axes only, no pose
    array); any other model its meshgrid's poses. signs : as :func:`lfni_values_T`."""
    subsets = counterpart_subsets(model.m, model.n) if subsets is None else subsets
    if fused.fused_frames(model) and compiled_for(math.prod(len(a) for a in axes)):  # as lfni_values_T
        A, B = _distance_consts(model)[:2]
        if signs is not None:
            signs[:] = grid_signs_T(model, axes, subsets)
        return distance_lfni_grid_T(model, axes, A, B, model_kernel_tables(model, subsets))[0]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=0).reshape(len(axes), -1)
    return lfni_values_T(model, pts, subsets, signs)


@dataclass(frozen=True, eq=False)
class GFNIStream:
    """A streamed GFNI (:func:`gfni_streaming`): the result and what the map would have said.

    result : GFNIResult (its ``window_values`` None when more than KEEP_WINDOWS_MAX windows);
    samples, reachable : grid samples and reachable ones; lfni_min, lfni_mean (Eq. 27),
    lfni_max : over the reachable samples (NaN when none); bytes : the memory estimate checked;
    cut_edges : grid edges across which the machine crosses a singularity (analysis.crossing; the
    windows holding one are left out, ``result.straddling``), None when not checked.
    """

    result: GFNIResult
    samples: int
    reachable: int
    lfni_min: float
    lfni_mean: float
    lfni_max: float
    bytes: float
    cut_edges: int | None = None


def _slab_rows(grid: PoseGrid) -> int:
    plane = max(1, math.prod(grid.shape[1:]))
    return max(1, STREAM_CHUNK * 4 // plane)


def gfni_stream_bytes(model: Manipulator, grid: PoseGrid, window_samples, keep_windows: bool,
                      crossing: bool = False) -> float:
    """Peak memory [bytes] of :func:`gfni_streaming`: the accumulator's reduced planes, one slab of
    LFNI values and its poses (n + 1 floats per pose), the temporaries of one evaluation chunk, and
    (``crossing``) the slab's determinant signs and cuts (s (n + 1) bytes per pose, s counterparts)."""
    from ..kernels.gfni import StreamingWorstBest

    plane = max(1, math.prod(grid.shape[1:]))
    slab = min(grid.size, _slab_rows(grid) * plane)
    signs = slab * len(counterpart_subsets(model.m, model.n)) * (grid.n + 1) if crossing else 0.0
    return (StreamingWorstBest.bytes(grid.shape, window_samples, keep_windows) + 8.0 * slab * (grid.n + 2)
            + chunk_bytes(min(slab, STREAM_CHUNK)) * STREAM_CHUNK / CHUNK + signs)


def gfni_streaming(model: Manipulator, grid: PoseGrid | None = None, window=None, max_memory=None,
                   progress=None, keep_windows: bool | None = None, crossing: bool = True) -> GFNIStream:
    """GFNI (Eq. 29) of a model on a grid of any size: the grid is evaluated in slabs of planes along
    its first axis by the value-only LFNI (:func:`lfni_values_T`), and the worst-best subsampling runs
    as the slabs arrive (:class:`redkin.kernels.gfni.StreamingWorstBest`), so the memory holds one slab
    and w0 + 1 reduced planes, never the map. Value, window and ties equal :func:`gfni`'s (tested). A
    grid of one slab is one request (:func:`small_request`).

    progress : optional callable(poses) called after each slab. keep_windows : keep every window
    value (default: when at most KEEP_WINDOWS_MAX). max_memory : as :func:`evaluate_workspace`.
    crossing : check every grid edge for a singularity crossing of the machine (the slab's
    counterpart determinants, analysis.crossing) and leave out the windows that straddle one.
    """
    from ..kernels.backend import hot_path
    from ..kernels.crossing import StreamingStraddle, common_cuts, sign_cuts, straddling_windows
    from ..kernels.gfni import StreamingWorstBest

    grid = workspace_grid(model, grid)
    window = window_size(model, window)
    w = grid.window_samples(window)
    windows = math.prod(int(k) - int(v) + 1 for k, v in zip(grid.shape, w))
    keep = windows <= KEEP_WINDOWS_MAX if keep_windows is None else bool(keep_windows)
    need = gfni_stream_bytes(model, grid, w, keep, crossing)
    require_memory(need, f"the streamed GFNI of {float(grid.size):.3g} samples ({' x '.join(map(str, grid.shape))})",
                   limit=max_memory)
    subsets = counterpart_subsets(model.m, model.n)
    axes, rows = grid.axes, _slab_rows(grid)
    s = len(subsets)
    if rows >= grid.shape[0] and keep:  # one slab holds the grid: the in-memory worst-best itself
        with small_request(model, grid.size):
            sg = np.empty((s, grid.size), np.int8) if crossing else None  # det J_be(S) signs (analysis.crossing)
            with hot_path(grid.size):
                L = lfni_grid_T(model, axes, subsets, sg)
            if progress is not None:
                progress(L.size)
            ok = np.isfinite(L)
            Lr = L[ok]
            nan = float("nan")
            stats = (float(Lr.min()), float(Lr.mean()), float(Lr.max())) if Lr.size else (nan, nan, nan)
            cuts = common_cuts(sign_cuts(sg.reshape((s,) + grid.shape), grid.n)) if crossing else None
            straddle = None if cuts is None else straddling_windows(cuts, grid.shape, w)
            return GFNIStream(worst_best(L.reshape(grid.shape), grid, w, straddle), grid.size, int(Lr.size), *stats,
                              need, None if cuts is None else int(sum(int(c.sum()) for c in cuts)))
    acc = StreamingWorstBest(grid.shape, w, TIE_ATOL, keep)
    guard = StreamingStraddle(grid.shape, w) if crossing else None
    reachable, total, low, high = 0, 0.0, np.inf, -np.inf
    with hot_path(grid.size):
        for i0 in range(0, grid.shape[0], rows):
            shape = (len(axes[0][i0:i0 + rows]),) + grid.shape[1:]
            sg = np.empty((s, math.prod(shape)), np.int8) if guard is not None else None
            L = lfni_grid_T(model, (axes[0][i0:i0 + rows],) + tuple(axes[1:]), subsets, sg)
            ok = np.isfinite(L)
            if ok.any():
                Lr = L[ok]
                reachable, total = reachable + int(ok.sum()), total + float(Lr.sum())
                low, high = min(low, float(Lr.min())), max(high, float(Lr.max()))
            if guard is None:
                acc.push(L.reshape(shape))
            else:
                sg = sg.reshape((s,) + shape)
                acc.push(L.reshape(shape), [guard.push(sg[:, k]) for k in range(shape[0])])
            if progress is not None:
                progress(L.size)
    best, idx, W = acc.result()
    straddling = None if guard is None else acc.straddling
    if not np.isfinite(best):
        nan = np.full(grid.n, np.nan)
        res = GFNIResult(float("inf"), nan, nan, np.zeros((0, 2, grid.n)), W, w, straddling)
    else:
        lower = np.stack([axes[k][idx[:, k]] for k in range(grid.n)], axis=-1)
        upper = np.stack([axes[k][idx[:, k] + w[k] - 1] for k in range(grid.n)], axis=-1)
        ties = np.stack((lower, upper), axis=1)
        res = GFNIResult(best, ties[0, 0], ties[0, 1], ties, W, w, straddling)
    nan = float("nan")
    return GFNIStream(res, grid.size, reachable, low if reachable else nan, total / reachable if reachable else nan,
                      high if reachable else nan, need, None if guard is None else guard.cut_edges)


def reason_counts_streaming(model: Manipulator, grid: PoseGrid) -> dict[str, int]:
    """:meth:`WorkspaceMap.reason_counts` of ``grid`` evaluated slab by slab (memory of one slab), for
    the message of a streamed analysis that found nothing reachable."""
    subsets = counterpart_subsets(model.m, model.n)
    axes, rows = grid.axes, _slab_rows(grid)
    counts = dict.fromkeys(REASONS.values(), 0)
    for i0 in range(0, grid.shape[0], rows):
        pts = np.stack(np.meshgrid(axes[0][i0:i0 + rows], *axes[1:], indexing="ij"), axis=0).reshape(grid.n, -1)
        for lo in range(0, pts.shape[1], STREAM_CHUNK):
            pT = pts[:, lo:lo + STREAM_CHUNK]
            reason = pose_evaluation_from_T(subsets, *evaluate_poses_T(model, pT, subsets), (pT.shape[1],)).reason
            for bit, text in REASONS.items():
                counts[text] += int(np.count_nonzero(reason & bit))
    return counts
