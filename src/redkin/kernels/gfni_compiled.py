"""Compiled worst-best minimum of a batch of 3-D LFNI maps (paper Eq. 29), for the design search.

GFNI_d = min over window positions of max(map_d over the window): the separable sliding maximum
(axis 2, then 1, then 0; maxima are exact, so equal to ``workspace.sliding_worst`` bit for bit)
and its minimum, per design, with NaN counting as +inf. Compiled at first call (numba, cache=True).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True, parallel=True)
def worst_best_min_3d(maps, w0, w1, w2):
    """(D,) min over window positions of the window max; maps (D, k0, k1, k2) float64."""
    D, k0, k1, k2 = maps.shape
    r0, r1, r2 = k0 - w0 + 1, k1 - w1 + 1, k2 - w2 + 1
    out = np.empty(D)
    for d in prange(D):
        a = np.empty((k0, k1, r2))
        for i in range(k0):
            for j in range(k1):
                for k in range(r2):
                    m = -np.inf
                    for t in range(w2):
                        v = maps[d, i, j, k + t]
                        if v != v:
                            v = np.inf
                        if v > m:
                            m = v
                    a[i, j, k] = m
        b = np.empty((k0, r1, r2))
        for i in range(k0):
            for j in range(r1):
                for k in range(r2):
                    m = a[i, j, k]
                    for t in range(1, w1):
                        if a[i, j + t, k] > m:
                            m = a[i, j + t, k]
                    b[i, j, k] = m
        best = np.inf
        for i in range(r0):
            for j in range(r1):
                for k in range(r2):
                    m = b[i, j, k]
                    for t in range(1, w0):
                        if b[i + t, j, k] > m:
                            m = b[i + t, j, k]
                    if m < best:
                        best = m
        out[d] = best
    return out


@njit(cache=True, parallel=True, error_model="numpy")
def sliding_max_axis1(x, w):
    """Sliding max along axis 1 of x (A, k, C) over windows of w samples: out (A, k - w + 1, C),
    NaN counting as +inf. Van Herk / Gil-Werman: prefix maxima g and suffix maxima h within blocks
    of w samples, and max over [i, i + w - 1] = max(h[i], g[i + w - 1]): three comparisons per
    value whatever w (the direct scan costs w). Maxima are exact: equal to the direct scan bit
    for bit. The inner loop runs along C (contiguous: SIMD); parallel over A."""
    A, k, C = x.shape
    r = k - w + 1
    out = np.empty((A, r, C))
    for a in prange(A):
        g = np.empty((k, C))
        h = np.empty((k, C))
        for i in range(k):
            first = i % w == 0
            for c in range(C):
                v = x[a, i, c]
                v = v if v == v else np.inf
                g[i, c] = v if first or v > g[i - 1, c] else g[i - 1, c]
        for i in range(k - 1, -1, -1):
            last = i == k - 1 or (i + 1) % w == 0
            for c in range(C):
                v = x[a, i, c]
                v = v if v == v else np.inf
                h[i, c] = v if last or v > h[i + 1, c] else h[i + 1, c]
        for i in range(r):
            for c in range(C):
                u, v = h[i, c], g[i + w - 1, c]
                out[a, i, c] = u if u > v else v
    return out


def sliding_max(values: np.ndarray, window_samples) -> np.ndarray:
    """Every window's max of an n-D map (windows of window_samples, the last axes may be omitted: no
    sliding there), NaN counting as +inf, axis by axis with :func:`sliding_max_axis1` (exact: equal
    to ``workspace.sliding_worst`` bit for bit)."""
    out = np.asarray(values, float)
    if len(window_samples) == 0:  # a 0-d plane (n = 1)
        return np.where(np.isnan(out), np.inf, out)
    out = np.ascontiguousarray(out)
    for ax, w in enumerate(window_samples):
        shape = out.shape
        view = out.reshape(int(np.prod(shape[:ax], dtype=np.int64)), shape[ax], int(np.prod(shape[ax + 1:], dtype=np.int64)))
        out = sliding_max_axis1(view, int(w)).reshape(shape[:ax] + (shape[ax] - int(w) + 1,) + shape[ax + 1:])
    return out


@njit(cache=True, error_model="numpy")
def window_max_3d(values, w0, w1, w2):
    """Every window's max (k0 - w0 + 1, k1 - w1 + 1, k2 - w2 + 1) of a 3-D map, NaN counting as +inf:
    ``workspace.sliding_worst`` (axis 0, then 1, then 2; maxima are exact: equal bit for bit). One
    thread: the grids it serves are small (the paper grid's 1215 samples), the call is what costs."""
    k0, k1, k2 = values.shape
    r0, r1, r2 = k0 - w0 + 1, k1 - w1 + 1, k2 - w2 + 1
    a = np.empty((r0, k1, k2))
    for i in range(r0):
        for j in range(k1):
            for k in range(k2):
                m = -np.inf
                for t in range(w0):
                    v = values[i + t, j, k]
                    if v != v:
                        v = np.inf
                    if v > m:
                        m = v
                a[i, j, k] = m
    out = np.empty((r0, r1, r2))
    for i in range(r0):
        for j in range(r1):
            for k in range(r2):
                m = -np.inf
                for t in range(w1):
                    for u in range(w2):
                        if a[i, j + t, k + u] > m:
                            m = a[i, j + t, k + u]
                out[i, j, k] = m
    return out
