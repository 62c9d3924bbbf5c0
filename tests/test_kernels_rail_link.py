"""The rail-link slider closure (redkin.kernels.rail_link): its singularity rule at the boundary.

The golden value is the rule itself, as the J_b row's docstring and the reference state it: the row is
singular (NaN) where |l . e| <= rank_rtol L, with the numbers chosen so that both sides are exact.
"""

import numpy as np

from redkin.kernels import rail_link


def test_the_slider_row_is_singular_at_the_threshold_and_regular_just_above():
    """Rail e = x, link l = c - s e with c = (1, 0, 0) and s = 0 (h = 0, rho2 = 0): l . e = 1 exactly;
    L = 2 m, rank_rtol = 0.5: the threshold rank_rtol L is 1 exactly. At it the row is singular (NaN);
    with rank_rtol 1 ulp below 0.5 it is regular, l^T J_r / (l . e) = J_r's first row."""
    Jr = (1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    Jw = (0.0,) * 9
    args = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, True, 1.0, 0.0, 0.0, 2.0, 1.0)
    s, r0, r1, r2, singular = rail_link.slider(*args, 0.5, Jr, Jw)
    assert s == 0.0 and singular and np.isnan([r0, r1, r2]).all()
    s, r0, r1, r2, singular = rail_link.slider(*args, np.nextafter(0.5, 0.0), Jr, Jw)
    assert not singular and (r0, r1, r2) == (1.0, 2.0, 3.0)
