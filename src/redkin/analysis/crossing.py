"""Assembly-mode connectivity of a workspace grid (issue 22): which samples the machine reaches from
its nominal pose without crossing a singularity, and which GFNI windows straddle one.

Each counterpart S (n actuators, rows J_be(S) of J_b) has its own forward kinematics, whose assembly
mode flips where det J_be(S) changes sign: between two grid neighbours with opposite signs (or a
singular end) that counterpart crosses a type-II singularity, even when no sample hits it. Per
counterpart, the samples joined to the nominal sample by uncut grid edges are in the nominal pose's
assembly mode of that counterpart (``counterpart_connected``).

The machine (the summary, ``connected``): a redundant machine (m > n) loses rank, a type-II
singularity of the whole J_b, only where every counterpart is singular, so an edge cuts the machine's
workspace only when it is cut for every counterpart (some counterpart keeps one sign along any other
edge, and the machine may run that one in position control there). For m = n the one counterpart is
the machine. This machine-level cut is what the worst-best windows are checked against: a GFNI window
holding a machine-cut edge straddles a singularity no sample hits (LFNI is +inf on it), and is left out
of the GFNI like a window holding an unreachable sample (``workspace.worst_best``'s ``straddle``).

Reachability (strokes, passive-joint limits) is not part of this check; a sample where the motion or
a leg does not close has no Jacobian and counts as singular. The determinant's singular threshold is
the local indices' (core.linalg.SINGULAR_RTOL), so a sample where every counterpart is singular here
is the workspace map's "every counterpart singular".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import validate
from ..core.linalg import SINGULAR_RTOL, determinant_or_singular_T
from ..errors import InputError
from ..kernels import crossing as K
from ..kernels.backend import compiled, compiled_for
from ..model import Manipulator
from .fused import fused_frames
from .indices import counterpart_subsets
from .kinematics import inverse_jacobian_T, kinematic_state_T, legs_T, platform_points_in_base_T

CHUNK = 8192


def counterpart_determinants_T(J_b: np.ndarray, subsets) -> np.ndarray:
    """det J_be(S) (s, N) of every counterpart from J_b (m, n, N), NaN where singular (the local
    indices' threshold: core.linalg.SINGULAR_RTOL)."""
    J_be = np.moveaxis(J_b[np.asarray(subsets)], 0, 2)  # (n, n, s, N): matrix axes first
    return determinant_or_singular_T(J_be, SINGULAR_RTOL)[0]


def inverse_jacobian_only_T(model: Manipulator, pT: np.ndarray, A=None, B=None) -> np.ndarray:
    """J_b (m, n, N) at pT (n, N). Distance legs with an explicit pattern: Eqs. (7)-(14) alone
    (frames, legs, rows; kinematic_state_T's NumPy path without J_t, a third of its time on the
    paper's grids); any other model: its kinematic state. A, B (m, 3): platform and base joint
    centres of a design in place of the model's (as kinematic_state_T's)."""
    if not model.is_explicit_distance:
        return kinematic_state_T(model, pT, A=A, B=B)["J_b"]
    r, R, J_r, J_w = model.parameterisation.frames_T(pT)
    a = platform_points_in_base_T(R, model.platform_points if A is None else A)
    _, w = legs_T(r, a, model.base_points if B is None else B)
    return inverse_jacobian_T(w, a, J_r, J_w, model.parameterisation.structural_zeros)


def jacobian_signs_T(J_b: np.ndarray, subsets) -> np.ndarray:
    """Signs (s, N) int8 of det J_be(S) from J_b (m, n, N): the compiled kernel or the reference, which
    performs its operations (n <= 3 the cofactor expansion, n >= 4 kernels.crossing.elimination_signs):
    equal bit for bit (tested), so a small batch may take the reference."""
    n, N = J_b.shape[1:]
    if compiled_for(N):
        from ..kernels.crossing_compiled import counterpart_signs_T
        from ..kernels.backend import apply_threads, readonly

        apply_threads(J_b.shape[2])
        legs = np.ascontiguousarray(np.asarray(subsets, np.int64).reshape(len(subsets), J_b.shape[1]))
        return counterpart_signs_T(*readonly(np.ascontiguousarray(J_b, float), legs, SINGULAR_RTOL))
    if n >= 4:
        return K.elimination_signs(np.moveaxis(J_b[np.asarray(subsets)], 0, 2), SINGULAR_RTOL)
    return K.determinant_signs(counterpart_determinants_T(J_b, subsets))


def _zbg_signs(model: Manipulator, subsets, z, b, g, grid: bool, A=None, B=None, within: bool = False) -> np.ndarray:
    """kernels.lfni_zbg.zbg_signs_T (D, s, N) of a z-beta-gamma distance-leg model: the axes z, beta,
    gamma of a grid (C order), else N poses' coordinates; A, B (D, m, 3) the platform and base joint
    centres of D designs (default: the model's, D = 1); ``within``: +1 out of the model's strokes."""
    from ..kernels.backend import apply_threads
    from ..kernels.lfni_zbg import zbg_signs_T

    m = model.m
    A = model.platform_points[None] if A is None else A
    B = model.base_points[None] if B is None else B
    legs = np.ascontiguousarray(np.asarray(subsets, np.int64).reshape(len(subsets), 3))
    z, b, g = (np.ascontiguousarray(v, float) for v in (z, b, g))
    apply_threads((z.size * b.size * g.size if grid else z.size) * A.shape[0])
    trig = (np.cos(b), np.sin(b), np.cos(g), np.sin(g)) if grid else (b, b, g, g)  # angles: trig inside
    no_limit = np.full(m, -3.0)  # cones do not enter the signs
    lo, hi = (np.ascontiguousarray(model.strokes[:, k], float) for k in (0, 1))
    return zbg_signs_T(z, trig[0], trig[1], trig[2], trig[3], grid, np.ascontiguousarray(A, float),
                       np.ascontiguousarray(B, float), np.asarray(model.tool, float),
                       lo, hi, no_limit, no_limit, legs, SINGULAR_RTOL, within)


def design_grid_signs_T(model: Manipulator, axes, A: np.ndarray, B: np.ndarray, subsets,
                        within_strokes: bool = False) -> np.ndarray:
    """Signs (D, s, N) of D designs of ``model`` that differ in their joint centres only (platform A,
    base B (D, m, 3)) on the grid axes[0] x ... x axes[n-1] in C order: :func:`grid_signs_T` of each
    design's model. The fused z-beta-gamma path in one call (the frames once per block for every
    design); any other model per design from its J_b (:func:`inverse_jacobian_only_T`).

    within_strokes : the fused path leaves the determinants of the poses out of their strokes
    uncomputed and gives them the placeholder +1. For a GFNI this changes nothing: such a pose's LFNI
    is +inf, so every window holding an edge at it is +inf already whatever its sign (and the straddle
    count counts finite windows only); it saves the determinants of most of a design's grid (B's sweep
    box: about 80 %), and the placeholder cuts no edge between two such poses, so a design without a
    crossing among its reachable poses has no cut edge to slide windows over."""
    A, B = np.asarray(A, float), np.asarray(B, float)
    if compiled() and fused_frames(model):
        return _zbg_signs(model, subsets, *axes, True, A, B, within_strokes)
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=0).reshape(len(axes), -1)
    out = np.empty((A.shape[0], len(subsets), pts.shape[1]), np.int8)
    for d in range(A.shape[0]):
        for lo in range(0, pts.shape[1], CHUNK):
            sl = slice(lo, lo + CHUNK)
            out[d, :, sl] = jacobian_signs_T(inverse_jacobian_only_T(model, pts[:, sl], A[d], B[d]), subsets)
    return out


def design_straddles(model: Manipulator, axes, A: np.ndarray, B: np.ndarray, subsets, window_samples,
                     bits: np.ndarray | None = None) -> np.ndarray:
    """(D, *window positions) bool: the windows of D designs (joint centres A, B (D, m, 3)) on the grid
    axes that straddle a singularity crossing of the machine, for their GFNI (:func:`straddling_of_signs`
    of :func:`design_grid_signs_T` with ``within_strokes``).

    bits : optional (D, s) int8 sign bits of the designs' reachable poses (workspace.distance_lfni_grid_T
    with ``signs``: 1 det > 0, 2 det < 0, 4 singular). A design with a counterpart of one sign at every
    reachable pose (bits 1 or 2) has no machine-cut edge between two reachable poses, and every window
    holding an unreachable pose is +inf already: its windows are left as they are, without signs on
    the grid; the others (rare: B's sweep box has none) get the whole check."""
    shape = tuple(len(a) for a in axes)
    D = np.asarray(A).shape[0]
    out = np.zeros((D,) + tuple(k - int(v) + 1 for k, v in zip(shape, np.ravel(window_samples))), bool)
    need = np.ones(D, bool) if bits is None else ~((bits == 1) | (bits == 2)).any(axis=1)
    if need.any():
        signs = design_grid_signs_T(model, axes, np.asarray(A)[need], np.asarray(B)[need], subsets, within_strokes=True)
        out[need] = straddling_of_signs(signs, shape, window_samples, lead=1)
    return out


def straddling_of_signs(sign: np.ndarray, shape, window_samples, lead: int = 0) -> np.ndarray:
    """(*positions) bool: the windows of ``window_samples`` that hold an edge cut for the machine, from
    the determinant signs (s, N) or (s, *shape) of a grid of ``shape``: :meth:`CrossingMap.straddling`
    (the same cuts: kernels.crossing's sign_cuts, common_cuts, straddling_windows) without the map, for
    a caller that has only the signs (a design's GFNI). ``lead``: leading axes in front of s (the
    signs (D, s, N) of D designs -> (D, *positions)), all at once."""
    shape = tuple(int(k) for k in shape)
    sign = np.asarray(sign, np.int8)
    sign = sign.reshape(sign.shape[:lead + 1] + shape)
    if lead:  # a grid with a counterpart of one nonzero sign everywhere has no edge cut for every counterpart
        batch = sign.shape[:lead]
        flat = sign.reshape((-1, sign.shape[lead], int(np.prod(shape))))
        some = ~((flat == flat[..., :1]).all(axis=-1) & (flat[..., 0] != 0)).any(axis=1)
        flat = flat.reshape((-1,) + sign.shape[lead:])
        out = np.zeros((flat.shape[0],) + tuple(k - int(v) + 1 for k, v in zip(shape, np.ravel(window_samples))), bool)
        if some.any():
            cuts = K.common_cuts(K.sign_cuts(flat[some], len(shape)), axis=1)
            out[some] = K.straddling_windows(cuts, shape, window_samples, 1)
        return out.reshape(batch + out.shape[1:])
    cuts = K.common_cuts(K.sign_cuts(sign, len(shape)))
    return K.straddling_windows(cuts, shape, window_samples)


def grid_signs_T(model: Manipulator, axes, subsets) -> np.ndarray:
    """Signs (s, N) of the grid axes[0] x ... x axes[n-1] in C order, as :func:`determinant_signs_T` of
    its meshgrid; the fused z-beta-gamma path from the axes' trig (no pose array)."""
    if compiled() and fused_frames(model):
        return _zbg_signs(model, subsets, *axes, True)[0]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=0).reshape(len(axes), -1)
    return determinant_signs_T(model, pts, subsets)


def determinant_signs_T(model: Manipulator, pT: np.ndarray, subsets) -> np.ndarray:
    """Signs (s, N) int8 of det J_be(S) at poses pT (n, N): +1, -1, 0 singular (or no Jacobian).

    Compiled backend: the z-beta-gamma distance-leg models by kernels.lfni_zbg.zbg_signs_T (the fused
    LFNI path's rows, no J_b stored), equal to this NumPy reference away from the singular threshold
    (tested); any other model from its J_b by :func:`jacobian_signs_T` (bit for bit)."""
    if compiled() and fused_frames(model):
        return _zbg_signs(model, subsets, pT[0], pT[1], pT[2], False)[0]
    out = np.empty((len(subsets), pT.shape[1]), np.int8)
    for lo in range(0, pT.shape[1], CHUNK):
        sl = slice(lo, lo + CHUNK)
        out[:, sl] = jacobian_signs_T(inverse_jacobian_only_T(model, pT[:, sl]), subsets)
    return out


def nominal_sample(grid, pose) -> tuple[int, ...] | None:
    """Grid index of the sample nearest ``pose`` (n,), or None when the pose is outside the box."""
    p = validate.finite_array(pose, "nominal pose", grid.n, f"({grid.n},) pose units")
    if ((p < grid.lower - 1e-12) | (p > grid.upper + 1e-12)).any():
        return None
    k = np.round((p - grid.lower) / grid.step).astype(int)
    return tuple(int(v) for v in np.clip(k, 0, np.array(grid.shape) - 1))


@dataclass(frozen=True, eq=False)
class CrossingMap:
    """Singularity crossings of a model on a grid (module docstring).

    subsets : s counterparts (0-based actuators); nominal : (n,) pose; nominal_index : its nearest
        sample's grid index, None when the pose is outside the box (then nothing counts as connected).
    sign : (s, *shape) int8 sign of det J_be(S), 0 where singular.
    cuts : per grid axis a, (*shape with k_a - 1 along a) bool: edges cut for the machine (every
        counterpart's sign changes or is singular across it); counterpart_cuts : the same per
        counterpart, (s, ...) per axis; counterpart_cut_edges : (s,) int edges cut per counterpart.
    connected : (*shape) bool, joined to the nominal sample by edges that do not cut the machine.
    counterpart_connected : (s, *shape) bool, per counterpart (its own FK's assembly mode).
    The two labellings run on first use of ``connected`` / ``counterpart_connected``.
    """

    subsets: tuple
    nominal: np.ndarray
    nominal_index: tuple | None
    sign: np.ndarray
    cuts: tuple
    counterpart_cuts: tuple
    counterpart_cut_edges: np.ndarray

    def _cached(self, name, build):
        # the labellings (s + 1 sparse-graph calls) run on first use only: the GFNI needs the cuts alone
        if name not in self.__dict__:
            object.__setattr__(self, name, build())
        return self.__dict__[name]

    @property
    def connected(self) -> np.ndarray:
        return self._cached("_connected", lambda: self._connected_to(self.cuts, (self.sign != 0).any(axis=0)))

    @property
    def counterpart_connected(self) -> np.ndarray:
        return self._cached("_counterpart_connected", lambda: np.stack([
            self._connected_to(tuple(c[j] for c in self.counterpart_cuts), self.sign[j] != 0)
            for j in range(len(self.subsets))]))

    def _connected_to(self, cuts, regular) -> np.ndarray:
        if self.nominal_index is None:
            return np.zeros(regular.shape, bool)
        if regular.all() and not any(c.any() for c in cuts):  # nothing cut: one component (no graph)
            return np.ones(regular.shape, bool)
        return K.connected_to(K.cut_components(cuts, regular), self.nominal_index)

    @property
    def cut_edges(self) -> int:
        """Grid edges across which the machine crosses a singularity."""
        return int(sum(int(c.sum()) for c in self.cuts))

    @property
    def disconnected(self) -> int:
        """Samples not connected to the nominal pose without crossing a singularity of the machine."""
        return int(self.connected.size - np.count_nonzero(self.connected))

    @property
    def counterpart_disconnected(self) -> np.ndarray:
        """(s,) samples outside the nominal assembly mode of each counterpart."""
        return self.counterpart_connected.size // len(self.subsets) - np.count_nonzero(
            self.counterpart_connected.reshape(len(self.subsets), -1), axis=1)

    def straddling(self, window_samples) -> np.ndarray:
        """(*positions) bool: the windows of ``window_samples`` that hold a machine-cut edge
        (:func:`straddling_of_signs` of ``sign``: the same cuts)."""
        return K.straddling_windows(self.cuts, self.sign.shape[1:], window_samples)

    def summary(self) -> dict:
        """The counts: machine cut edges, disconnected samples, and per counterpart."""
        return {"cut_edges": self.cut_edges, "disconnected_samples": self.disconnected,
                "nominal_in_box": self.nominal_index is not None,
                "counterpart_cut_edges": [int(v) for v in self.counterpart_cut_edges],
                "counterpart_disconnected_samples": [int(v) for v in self.counterpart_disconnected]}


def crossing_bytes_per_sample(s: int, n: int) -> float:
    """Bytes per grid sample of :func:`crossing_map`: the signs (s int8), the cuts per counterpart and
    axis (s n bool), the poses (2 n floats), labels and the component graph (about 6 n + 2 int64)."""
    return float(s + s * n + 8 * (8 * n + 2))


def crossing_map(model: Manipulator, grid, nominal=None, max_memory=None, sign=None) -> CrossingMap:
    """The singularity crossings of ``model`` on ``grid`` (a workspace.PoseGrid: this module sits
    below the workspace, which calls it) from the pose
    ``nominal`` (n,) (default: the model's nominal pose, Manipulator.nominal_pose). ``sign``: the
    determinant signs (s, grid.size) when the caller has them (evaluate_workspace, from its own
    kinematic state), else computed here (:func:`determinant_signs_T`)."""
    if not all(hasattr(grid, k) for k in ("shape", "n", "lower", "step", "points", "require_memory")):
        raise InputError(f"grid: expected a PoseGrid (redkin.analysis.workspace), got {type(grid).__name__}")
    if grid.n != model.n:
        raise InputError(f"grid: {grid.n} coordinates for a model with n = {model.n}")
    subsets = counterpart_subsets(model.m, model.n)
    s = len(subsets)
    grid.require_memory(crossing_bytes_per_sample(s, model.n), "the singularity-crossing check", max_memory)
    if sign is None:
        sign = determinant_signs_T(model, grid.points().reshape(-1, model.n).T, subsets)
    sign = np.asarray(sign, np.int8)
    if sign.shape not in ((s, grid.size), (s,) + grid.shape):
        raise InputError(f"sign: expected ({s}, {grid.size}) or {(s,) + grid.shape} determinant signs, got {sign.shape}")
    sign = sign.reshape((s,) + grid.shape)
    nominal = np.asarray(model.nominal_pose() if nominal is None else nominal, float)
    index = nominal_sample(grid, nominal)
    per = K.sign_cuts(sign, grid.n)  # (s, edges) per axis
    cuts = K.common_cuts(per)
    per_count = np.sum([c.reshape(s, -1).sum(axis=1) for c in per], axis=0)
    return CrossingMap(subsets, nominal, index, sign, cuts, per, per_count)
