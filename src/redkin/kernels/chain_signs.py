"""LFNI and the counterparts' determinant signs of a chain model in one pass (issue 23: a design of a chain model
evaluated from its arrays, its GFNI windows checked for singularity crossings as ``workspace.gfni`` checks them).

:func:`chain_lfni_signs_T` runs the fused kernel's blocks (``lfni_chain._chain_blocks``, value only) with its
sign output: per pose and counterpart S the sign of det J_be(S) (+1, -1, 0 where |det| <= rtol x Hadamard's
bound or NaN). The kernel's det (row l0 . (row l1 x row l2)) and bound (the row norms' product) are the
operations of ``crossing_compiled.counterpart_signs_T`` (``small3.adjugate3``, ``row_norm_product``) on the
same J_b, so with rtol = SINGULAR_RTOL the signs are those of ``crossing.jacobian_signs_T`` of the reference's
J_b, bit for bit (tests/test_chain_design_form.py). Layout and compilation as :mod:`redkin.kernels.lfni_chain`.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .lfni_chain import BLOCK, _chain_blocks


@njit(cache=True, parallel=True, error_model="numpy")
def chain_lfni_signs_T(pT, motion, mo_k, mo_geo, mo_f, mo_s, kind, A, B, ra_fma, rl_geo, rl_sc, rl_tol, rank_rtol,
                       rr_v, rr_f, theta1, lo, hi, base_cos, platform_cos, tool, w2, unweighted, pairs, columns, legs, rtol):
    """LFNI (N,), reason bits (N,) int8, rest (N,) bool and signs (s, N) int8 of det J_be(S) at poses pT (3, N);
    the arguments as ``lfni_chain.chain_indices_T`` takes them (without ``full``: value only). rtol is both the
    LFNI's singularity tolerance and the signs' (a pose's outputs where ``rest`` are placeholders)."""
    N, s = pT.shape[1], legs.shape[0]
    E, E_dir = np.empty((1, s)), np.empty((1, s, 3))
    lfni, argmin, code = np.empty(N), np.empty(N, np.int64), np.empty(N, np.int8)
    rest, sg = np.empty(N, np.bool_), np.empty((s, N), np.int8)
    mot = (motion, mo_k, mo_geo, mo_f, mo_s)
    geo = (kind, A, B, ra_fma, rl_geo, rl_sc, rl_tol, rank_rtol, rr_v, rr_f, theta1)
    lim = (lo, hi, base_cos, platform_cos, tool)
    tab = (w2, unweighted, pairs, columns, legs, rtol, False)
    blocks = (N + BLOCK - 1) // BLOCK
    per = max(1, min(16, blocks // 8))
    for t in prange((blocks + per - 1) // per):
        _chain_blocks(t * per, min(blocks, (t + 1) * per), N, pT, mot, geo, lim, tab, E, E_dir, lfni, argmin, code, rest, sg)
    return lfni, code, rest, sg
