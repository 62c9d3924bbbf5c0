"""Singularity crossings on a pose grid (issue 22): the grid edges across which a signed determinant
changes sign, the samples connected without crossing one, and the worst-best windows that straddle one.

Array level only: no model. ``analysis.crossing`` feeds it the counterparts' Jacobian determinants.

A grid of ``shape`` (k_0, ..., k_{d-1}) has face neighbours i and i + e_a. The edges along axis a
form an array of ``shape`` with k_a - 1 along a: edge [i] joins samples i and i + e_a. An edge is
*cut* for a determinant when its sign differs at the two ends or either end is singular (0 or NaN):
det is continuous along the edge, so a sign change means det = 0 somewhere between the samples even
when no sample hits it (an even number of crossings inside one edge is below the grid's resolution).
Several determinants (the counterparts of a redundant machine) cut an edge together when every one
of them is cut there (:func:`common_cuts`): some counterpart keeps one sign along an uncut edge.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from ..errors import InputError


def determinant_signs(det, ndim: int | None = None) -> np.ndarray:
    """Sign of each determinant, int8 +1 / -1, and 0 where singular (det 0 or NaN); det (..., *shape)
    with ``ndim`` grid axes last (default: all)."""
    det = np.asarray(det, float)
    ndim = det.ndim if ndim is None else ndim
    if det.ndim < 1 or not 1 <= ndim <= det.ndim:
        raise InputError(f"det: expected an array (..., *grid shape) with {ndim} grid axes, got shape {det.shape}")
    return np.sign(np.nan_to_num(det, nan=0.0, posinf=0.0, neginf=0.0)).astype(np.int8)


def elimination_signs(M: np.ndarray, rtol: float) -> np.ndarray:
    """Sign of det M, int8 +1 / -1 / 0 singular, of each square matrix M (n, n, ...) (matrix axes first),
    by Gaussian elimination with partial pivoting: ``crossing_compiled._sign``'s operations for n >= 4 on
    every matrix at once, in its order, so the signs are the kernel's bit for bit (the LU of LAPACK's
    slogdet rounds apart near the threshold). det = +- prod of the pivots; 0 where |det| <= rtol
    prod_i ||row_i|| (Hadamard's bound, each row's sum of squares left to right) or NaN.

    The kernel stops at a pivot 0 or not finite; here the elimination runs on, which changes no sign: det
    becomes 0 or NaN (0 then), or +-inf where the bound is +inf or NaN too (an entry +-inf: 0 then; finite
    entries whose squares do not overflow cannot grow to inf in n <= 6 steps of partial pivoting). In blocks
    of :data:`SIGN_LANES` matrices (each matrix's sign is its own: the blocks change no bit; the block's
    arrays stay in the cache between the steps: 6-UPS+2's grid, 28 x 15625 matrices, 0.8 s against 3.1 s at once)."""
    M = np.asarray(M, float)
    flat = M.reshape(M.shape[:2] + (-1,))
    out = np.empty(flat.shape[2], np.int8)
    for lo in range(0, flat.shape[2], SIGN_LANES):
        out[lo:lo + SIGN_LANES] = _elimination_signs(flat[:, :, lo:lo + SIGN_LANES], rtol)
    return out.reshape(M.shape[2:])


#: Matrices per block of :func:`elimination_signs`.
SIGN_LANES = 4096


def _elimination_signs(M: np.ndarray, rtol: float) -> np.ndarray:
    """:func:`elimination_signs` of one block M (n, n, L)."""
    W = np.array(M, float)  # a copy: eliminated in place
    n = W.shape[0]
    scale = None
    for i in range(n):  # small3.row_norm_product
        ss = W[i, 0] * W[i, 0]
        for j in range(1, n):
            ss = ss + W[i, j] * W[i, j]
        scale = np.sqrt(ss) if scale is None else scale * np.sqrt(ss)
    det = np.ones(W.shape[2:])
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for k in range(n):
            piv, best = np.full(W.shape[2:], k), np.abs(W[k, k])
            for i in range(k + 1, n):  # the first largest |W[i, k]|, a strict > (NaN never wins)
                better = np.abs(W[i, k]) > best
                piv, best = np.where(better, i, piv), np.where(better, np.abs(W[i, k]), best)
            swap_pivot_rows(W, k, piv)
            det = np.where(piv != k, -det, det) * W[k, k]
            update = np.empty_like(W[k, k:])
            for i in range(k + 1, n):
                f = W[i, k] / W[k, k]
                np.subtract(W[i, k:], np.multiply(f, W[k, k:], out=update), out=W[i, k:])
    sign = np.where(det > 0.0, 1, -1).astype(np.int8)
    return np.where(np.abs(det) > rtol * scale, sign, np.int8(0))


def swap_pivot_rows(W: np.ndarray, k: int, piv: np.ndarray) -> None:
    """Partial pivoting's row swap on a stack of matrices, in place: rows k and piv of each matrix W (n, c, ...)
    (matrix rows first), where piv (...) >= k names the pivot row; each matrix swaps one row at most."""
    for i in range(k + 1, W.shape[0]):
        swap = piv == i
        if swap.any():
            top = W[k].copy()
            np.copyto(W[k], W[i], where=swap)
            np.copyto(W[i], top, where=swap)


def sign_cuts(sign: np.ndarray, ndim: int | None = None) -> tuple[np.ndarray, ...]:
    """Cut edges of signs (..., *shape) (int +1 / -1 / 0 singular, :func:`determinant_signs`), ``ndim``
    grid axes last: one bool array per grid axis a, (..., *shape) with k_a - 1 along a."""
    sign = np.asarray(sign)
    ndim = sign.ndim if ndim is None else ndim
    lead = sign.ndim - ndim
    out = []
    for a in range(lead, sign.ndim):
        lo = np.take(sign, np.arange(sign.shape[a] - 1), axis=a)
        hi = np.take(sign, np.arange(1, sign.shape[a]), axis=a)
        out.append((lo != hi) | (lo == 0) | (hi == 0))
    return tuple(out)


def crossing_cuts(det, ndim: int | None = None) -> tuple[np.ndarray, ...]:
    """Cut edges of determinants det (..., *shape): sign change or a singular (0, NaN) end."""
    return sign_cuts(determinant_signs(det, ndim), ndim)


def common_cuts(cuts, axis: int = 0) -> tuple[np.ndarray, ...]:
    """Edges cut for every determinant: cuts (s, *edge shape) per axis -> (*edge shape) per axis;
    ``axis``: where the s determinants sit (e.g. 1 for (D, s, ...) of D designs)."""
    return tuple(np.asarray(c, bool).all(axis=axis) for c in cuts)


def _checked_cuts(cuts, shape, lead: int = 0) -> tuple[np.ndarray, ...]:
    shape = tuple(int(k) for k in shape)
    cuts = tuple(np.asarray(c, bool) for c in cuts)
    want = tuple(tuple(k - (b == a) for b, k in enumerate(shape)) for a in range(len(shape)))
    if len(cuts) != len(shape) or any(c.ndim != lead + len(shape) for c in cuts) or tuple(
            c.shape[lead:] for c in cuts) != want or len({c.shape[:lead] for c in cuts}) > 1:
        raise InputError(f"cuts: expected one bool array per grid axis of shapes {list(want)}"
                         f"{f' after {lead} leading axes' if lead else ''}, got {[c.shape for c in cuts]}")
    return cuts


def cut_components(cuts, regular: np.ndarray) -> np.ndarray:
    """Connected components of the regular samples (*shape) bool joined by their uncut face edges.

    Returns labels (*shape) int64: -1 where not regular, else 0, 1, ... numbered in C order of each
    component's first sample. Vectorised: one sparse graph of at most d N edges (scipy's
    connected_components), memory O(d N).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    regular = np.asarray(regular, bool)
    cuts = _checked_cuts(cuts, regular.shape)
    N = regular.size
    flat = np.arange(N).reshape(regular.shape)
    rows, cols = [], []
    for a, cut in enumerate(cuts):
        lo = np.take(flat, np.arange(regular.shape[a] - 1), axis=a)
        keep = ~cut & np.take(regular, np.arange(regular.shape[a] - 1), axis=a) & np.take(regular, np.arange(1, regular.shape[a]), axis=a)
        rows.append(lo[keep])
        cols.append(lo[keep] + flat.strides[a] // flat.itemsize)
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    graph = coo_matrix((np.ones(rows.size, np.int8), (rows, cols)), shape=(N, N))
    _, raw = connected_components(graph, directed=False)
    reg = regular.reshape(-1)
    labels = np.full(N, -1, np.int64)
    _, first, inverse = np.unique(raw[reg], return_index=True, return_inverse=True)
    rank = np.empty(first.size, np.int64)
    rank[np.argsort(first)] = np.arange(first.size)  # numbered by first sample in C order
    labels[reg] = rank[inverse.reshape(-1)]
    return labels.reshape(regular.shape)


def connected_to(labels: np.ndarray, index) -> np.ndarray:
    """(*shape) bool: the samples in the component of sample ``index`` (a tuple of grid indices);
    all False when that sample is singular (label -1)."""
    labels = np.asarray(labels)
    try:
        index = tuple(int(i) for i in index)
    except (TypeError, ValueError):
        raise InputError(f"index: expected {labels.ndim} grid indices, got {index!r}") from None
    if len(index) != labels.ndim or not all(0 <= i < k for i, k in zip(index, labels.shape)):
        raise InputError(f"index: expected {labels.ndim} grid indices within the grid shape {labels.shape}, got {list(index)}")
    own = labels[index]
    return (labels == own) & (own >= 0)


def straddling_windows(cuts, shape, window_samples, lead: int = 0) -> np.ndarray:
    """(*positions) bool: the windows of ``window_samples`` (d,) samples that hold a cut edge (both its
    ends inside the window), positions k_a - w_a + 1 per axis as the worst-best window values.
    ``lead``: leading axes of the cuts (e.g. D designs' cuts, (D, *edge shape) per axis), kept in front.

    A window holding a cut edge straddles a singularity that no sample need hit: its worst sampled
    value does not bound the index inside it (the index is +inf at the singularity).
    """
    cuts = _checked_cuts(cuts, shape, lead)
    w = np.asarray(window_samples, int).reshape(-1)
    if w.shape != (len(shape),) or (w < 1).any() or (w > np.array(shape)).any():
        raise InputError(f"window samples: expected {len(shape)} counts from 1 to the grid shape {tuple(shape)}, got {w.tolist()}")
    out = np.zeros(cuts[0].shape[:lead] + tuple(int(k) - int(v) + 1 for k, v in zip(shape, w)), bool)
    for a, cut in enumerate(cuts):
        if w[a] < 2 or not cut.any():  # a window one sample wide holds no edge along a
            continue
        for b in range(len(shape)):  # the edges inside a window: w_a - 1 along a, w_b along the others
            cut = _slide_any(cut, int(w[b]) - (b == a), lead + b)
        out |= cut
    return out


def _slide_any(x: np.ndarray, w: int, axis: int) -> np.ndarray:
    """Windows of w consecutive entries of bool x along ``axis`` that hold a True one (k - w + 1 along
    it): the OR of w shifted slices (no strided reduction over a short window axis)."""
    k = x.shape[axis]
    at = lambda i: x[(slice(None),) * axis + (slice(i, i + k - w + 1),)]  # noqa: E731
    out = at(0).copy()
    for i in range(1, w):
        out |= at(i)
    return out


class StreamingStraddle:
    """:func:`straddling_windows` of the common cuts of s determinants, fed plane by plane along grid
    axis 0 (memory: w0 reduced planes and one plane of signs), for a streamed worst-best.

    :meth:`push` takes the signs (s, k_1, ..., k_{d-1}) of the next plane and returns the straddle
    mask (k_1 - w_1 + 1, ...) of the window that ends at that plane (None before the first).
    ``cut_edges`` counts the common cut edges seen.
    """

    def __init__(self, shape, window_samples):
        self.shape = tuple(int(k) for k in shape)
        self.w = np.asarray(window_samples, int).reshape(-1)
        self.plane_shape = tuple(k - v + 1 for k, v in zip(self.shape[1:], self.w[1:]))
        self.inside = deque(maxlen=int(self.w[0]))  # windows holding an in-plane cut, last w0 planes
        self.across = deque(maxlen=max(int(self.w[0]) - 1, 1))  # ... an axis-0 cut to the previous plane
        self.previous = None
        self.cut_edges = 0

    def push(self, sign: np.ndarray):
        sign = np.asarray(sign)
        d = len(self.shape)
        within = common_cuts(sign_cuts(sign, d - 1)) if d > 1 else ()  # edges inside the plane
        self.cut_edges += int(sum(int(c.sum()) for c in within))
        self.inside.append(straddling_windows(within, self.shape[1:], self.w[1:]) if within
                           else np.zeros(self.plane_shape, bool))
        if self.previous is not None:  # the edges along axis 0, from the previous plane to this one
            lo, hi = self.previous, sign
            across = ((lo != hi) | (lo == 0) | (hi == 0)).all(axis=0)
            self.cut_edges += int(across.sum())
            if self.w[0] > 1:
                self.across.append(sliding_any(across, self.w[1:]))
        self.previous = sign
        if len(self.inside) < self.w[0]:
            return None
        mask = np.logical_or.reduce(list(self.inside))
        if self.w[0] > 1:
            mask = mask | np.logical_or.reduce(list(self.across))
        return mask


def sliding_any(plane: np.ndarray, window_samples) -> np.ndarray:
    """Windows of ``window_samples`` samples of a bool array that hold a True sample."""
    out = np.asarray(plane, bool)
    for ax, w in enumerate(window_samples):
        out = _slide_any(out, int(w), ax)
    return out
