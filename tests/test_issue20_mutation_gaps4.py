"""Issue #20, survivors of the blind mutation sample in kernels.motion, kernels.gfni, kernels.gfni_compiled
and explore.objectives: branches the shipped models never reach.

Every shipped rail-link (PRS) machine has vertical rails through base points on a circle about the
origin, three legs and p = (z, alpha, beta): a component of the rail along x or y is 0, so a swapped
index or sign on it changes nothing, and the motion kernel's 1 x 1 and 2 x 2 solves never run. The
machines here tilt the rails outward (20 deg), shift the base and the reference off the z axis, lift
the platform points off the platform plane and solve 1, 2 or 3 dependent coordinates, each on more
than two blocks of poses (kernels.motion.BLOCK) with a partial last one; the compiled kernels are
compared with the NumPy reference bit for bit (the kernels' claim) and with independent formulas (the
link's reach |c - (c . e) e| <= L, the hinge-plane constraints, central differences, numpy.linalg).
The GFNI kernels: the parallel sliding maximum (used only for maps of >= 2^20 values, so no test
ran it) and the streaming accumulator's memory estimate; explore: a batch's time shared among its
designs, under a fake clock.
"""

import numpy as np
import pytest

import redkin.kernels.motion as km
import redkin.kernels.rail_link as krl
from redkin.kernels.backend import readonly
from conftest import on_backend
from redkin.chains.closed_forms import distance_leg, rail_link_leg
from redkin.chains.motion import DerivedMotion, XYZRxRyRz, actuation_T
from redkin.chains.solve import CONVERGED, RANK_RTOL, UNREACHABLE

X, Y, Z = np.eye(3)
#: The base and the reference pose shifted off the z axis [m].
SHIFT = np.array([0.07, -0.04, 0.02])
#: Poses of a batch: more than two of the motion kernels' blocks, the last one partial.
N_POSES = 2 * km.BLOCK + 37
FIELDS = ("x", "r", "R", "J_r", "J_w", "status", "iterations", "residual")


def tilted_legs(angles, tilt=np.radians(20.0), z0=0.45, lift=(0.03, -0.02, 0.01)):
    """Rail-link legs at the angles [deg] about the shifted centre: base points at 0.3 m, rails tilted
    outward by ``tilt`` from the vertical, hinges tangential (normal to the rail), links of 0.4 m,
    platform points at 0.15 m lifted by ``lift`` [m] off the platform plane; reference r = SHIFT + z0 Z."""
    home_r = SHIFT + z0 * Z
    legs = []
    for i, deg in enumerate(angles):
        phi = np.radians(deg)
        radial, tangent = np.array([np.cos(phi), np.sin(phi), 0.0]), np.array([-np.sin(phi), np.cos(phi), 0.0])
        rail = np.cos(tilt) * Z + np.sin(tilt) * radial
        legs.append(rail_link_leg(f"PRS {i + 1}", SHIFT + 0.3 * radial, rail, tangent, 0.4, 0.15 * radial + lift[i] * Z,
                                  np.eye(3), home_r, mode=-1.0))
    return tuple(legs), home_r


def tilted_prs_ups(name="tilted-3-PRS-UPS", ups_base=(0.0, -0.4, 0.0), ups_platform=(0.0, -0.12, 0.0)):
    """The tilted, shifted 3-PRS motion of :func:`tilted_legs` with a UPS leg 4 (base point SHIFT + ups_base,
    platform point ups_platform [m]), the box z in [0.35, 0.55] m, alpha, beta in [-0.25, 0.25] rad and a
    sideways tool."""
    from redkin.model import WorkspaceSettings, from_chains

    legs, home_r = tilted_legs((90.0, 200.0, 335.0))
    mo = DerivedMotion(XYZRxRyRz(), ("z", "alpha", "beta"), legs, tuple(home_r) + (0.0, 0.0, 0.0))
    ups = distance_leg("UPS 4", "U", SHIFT + ups_base, (X, Y), "S", ups_platform, (), np.eye(3), home_r)
    box = WorkspaceSettings([0.35, -0.25, -0.25], [0.55, 0.25, 0.25], [0.05, 0.05, 0.05], [0.1, 0.1, 0.1])
    return from_chains(name, legs + (ups,), mo, [[-0.5, 0.8]] * 3 + [[0.1, 1.2]], tool=[0.03, -0.02, 0.1], workspace=box)



def tilted_motion(independent, angles):
    legs, home_r = tilted_legs(angles)
    return DerivedMotion(XYZRxRyRz(), independent, legs, tuple(home_r) + (0.0, 0.0, 0.0))


def both_backends(call):
    return on_backend("numpy", call), on_backend("numba", call)


def assert_same_motion(a, b):
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


def reaches(legs, r, R):
    """(N,) bool: every link reaches its rail, from the solved frames r (3, N), R (3, 3, N): with
    c = r + R A - B, the distance of the spherical centre from the rail |c - (c . e) e| <= L."""
    ok = np.ones(r.shape[1], bool)
    for leg in legs:
        cf = leg.closed_form
        c = r + np.einsum("ijn,j->in", R, cf.platform_point) - cf.base_point[:, None]
        u = c - np.outer(cf.rail, cf.rail @ c)
        ok &= np.linalg.norm(u, axis=0) <= cf.length
    return ok


def hinge_planes(legs, r, R):
    """(L, N) t . (r + R A - B) [m] of each leg: 0 where its hinge plane holds the spherical centre."""
    return np.array([leg.closed_form.hinge @ (r + np.einsum("ijn,j->in", R, leg.closed_form.platform_point)
                                              - leg.closed_form.base_point[:, None]) for leg in legs])


def check_motion(mo, P, h=1e-6):
    """The compiled motion of ``mo`` at poses P (N, n) against the NumPy path (bit for bit), the reach and
    the hinge planes from the solved frames, and J_r, J_w against central differences of r and R."""
    with np.errstate(invalid="ignore"):
        a, b = both_backends(lambda: mo.solve_T(P.T))
    assert_same_motion(a, b)
    closed = np.abs(hinge_planes(mo.chains, b.r, b.R)).max(axis=0) <= 1e-12  # NaN frames: False
    assert closed[b.status == CONVERGED].all()
    solved = closed & ((b.status == CONVERGED) | (b.status == UNREACHABLE))  # unreachable: also no hinge-plane solution
    reach = reaches(mo.chains, b.r, b.R)
    assert (b.status[solved] == np.where(reach, CONVERGED, UNREACHABLE)[solved]).all()
    assert (reach & solved).sum() >= 50 and (~reach & solved).sum() >= 50  # both sides of the reach test
    at = np.flatnonzero(b.status == CONVERGED)[:6]
    n = mo.n
    step = h * np.eye(n)
    stack = np.concatenate([P[at] + s for s in step] + [P[at] - s for s in step])
    d = on_backend("numba", lambda: mo.solve_T(stack.T))
    assert (d.status == CONVERGED).all()
    k = at.size
    for j in range(n):
        up, down = slice(j * k, (j + 1) * k), slice((n + j) * k, (n + j + 1) * k)
        np.testing.assert_allclose(b.J_r[:, j, at], (d.r[:, up] - d.r[:, down]) / (2 * h), rtol=0, atol=1e-8)
        dR = np.einsum("ijn,kjn->ikn", (d.R[..., up] - d.R[..., down]) / (2 * h), b.R[..., at])  # [omega x]
        omega = np.array([dR[2, 1], dR[0, 2], dR[1, 0]])
        np.testing.assert_allclose(b.J_w[:, j, at], omega, rtol=0, atol=1e-8)
    return b


# ---------------------------------------------------------------- kernels/motion.py: _inverse (d = 1, 2, 3)


@pytest.mark.parametrize("d", [1, 2, 3])
def test_motion_inverse_kernel_is_numpys_inverse_and_flags_a_vanishing_determinant(d):
    """kernels.motion._inverse against numpy.linalg.inv on non-symmetric matrices (a swapped index or sign
    changes the result), and its singular flag against numpy's determinant: singular where
    |det| <= rtol prod_i |row_i| (core.linalg's Hadamard rule), with wide margins either side."""
    rng = np.random.default_rng(20 + d)
    inv = np.empty((d, d))
    for _ in range(20):
        M = rng.uniform(-2.0, 2.0, (d, d)) + np.diag(rng.choice([-3.0, 3.0], d))
        M[0, -1] += 1.5  # non-symmetric for d > 1
        assert not km._inverse(M, inv, 1e-10)
        np.testing.assert_allclose(inv, np.linalg.inv(M), rtol=1e-13, atol=1e-14)
    rows = rng.uniform(-2.0, 2.0, (d, d))
    hadamard = lambda M: np.prod(np.linalg.norm(M, axis=1))  # noqa: E731
    for eps in (1e-2, 1e-9):  # det(M) = eps det(rows) as the last row shrinks towards the plane of the others
        M = rows.copy()
        M[-1] = eps * rows[-1] + (rows[:-1].sum(axis=0) if d > 1 else 0.0)
        ratio = abs(np.linalg.det(M)) / hadamard(M)  # 1 for d = 1: one non-zero entry is regular
        assert ratio > 1e-5 if d == 1 or eps == 1e-2 else ratio < 1e-7  # far from the threshold used
        assert km._inverse(M, inv, 1e-6) == (not ratio > 1e-6)
    exact = {1: [[0.0]], 2: [[1.5, -2.0], [3.0, -4.0]], 3: [[1.0, 2.0, -1.0], [0.5, -3.0, 2.0], [1.5, -1.0, 1.0]]}[d]
    assert km._inverse(np.array(exact), inv, 1e-10)  # rows exactly dependent: det 0 in floating point


# ---------------------------------------------------------------- kernels/motion.py: rail_link_motion


def test_two_dependent_coordinates_with_tilted_rails_equal_the_numpy_path():
    """p = (x, z, alpha, beta), y and gamma solved from two rail-link legs (a 2 x 2, non-symmetric G_y:
    rows (t_y, (R A x t)_z) of legs at 30 and 160 deg), on three blocks of poses."""
    mo = tilted_motion(("x", "z", "alpha", "beta"), (30.0, 160.0))
    assert mo.fast and mo.index_dependent == [1, 5]
    P = np.random.default_rng(1).uniform([-0.1, 0.3, -0.6, -0.6], [0.2, 0.7, 0.6, 0.6], (N_POSES, 4))
    check_motion(mo, P)


def test_one_dependent_coordinate_with_a_tilted_rail_equals_the_numpy_path():
    """p = (x, y, z, alpha, beta), gamma solved from one rail-link leg (the 1 x 1 solve)."""
    mo = tilted_motion(("x", "y", "z", "alpha", "beta"), (40.0,))
    assert mo.fast and mo.index_dependent == [5]
    P = np.random.default_rng(2).uniform([-0.1, -0.15, 0.3, -0.6, -0.6], [0.2, 0.1, 0.7, 0.6, 0.6], (N_POSES, 5))
    check_motion(mo, P)


@pytest.mark.parametrize("independent", [("z", "alpha", "beta"), ("beta", "z", "alpha")])
def test_3prs_family_with_tilted_rails_and_a_shifted_base_equals_the_numpy_path(independent):
    """Three rail-link legs, x, y, gamma solved: the scalar 3-PRS kernel (p = (z, alpha, beta)) and the
    array kernel (the same motion, its coordinates named in another order). With the rails tilted, the
    reach test's u = c - (c . e) e has x and y components: a flipped sign there flips the flag."""
    mo = tilted_motion(independent, (90.0, 200.0, 335.0))
    lo, hi = {"z": 0.3, "alpha": -0.6, "beta": -0.6}, {"z": 0.7, "alpha": 0.6, "beta": 0.6}
    P = np.random.default_rng(3).uniform([lo[c] for c in independent], [hi[c] for c in independent], (N_POSES, 3))
    check_motion(mo, P)


def test_3prs_family_with_hinges_out_of_the_base_plane_equals_the_numpy_path():
    """The tilted machine turned 0.15 rad about x as a whole (base points, rails, hinges and the platform's home
    frame): the hinge normals now have z components, so z enters the hinge-plane constraints and the z column
    of G_p (dx/dz) is t_z, not 0. The scalar 3-PRS kernel against the NumPy path bit for bit and its J_r, J_w
    against central differences (a sign flipped on t_z's term of dG/dx survived with level hinges)."""
    c, s = np.cos(0.15), np.sin(0.15)
    Q = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    legs, home_r = tilted_legs((90.0, 200.0, 335.0))
    turned = []
    for leg in legs:
        cf = leg.closed_form
        turned.append(rail_link_leg(leg.name, Q @ cf.base_point, Q @ cf.rail, Q @ cf.hinge, cf.length, cf.platform_point,
                                    Q, Q @ home_r, mode=cf.mode))
    assert sum(abs(leg.closed_form.hinge[2]) > 0.05 for leg in turned) == 2  # leg 1's hinge is along x
    mo = DerivedMotion(XYZRxRyRz(), ("z", "alpha", "beta"), tuple(turned), tuple(Q @ home_r) + (0.15, 0.0, 0.0))
    P = np.random.default_rng(8).uniform([0.2, -0.5, -0.7], [0.8, 0.8, 0.7], (N_POSES, 3))
    check_motion(mo, P)


# ---------------------------------------------------------------- kernels/rail_link.py: rail_link_actuation


def slider_value(cf, r, R):
    """The slider position s along the rail from B [m] (N,) where |A - (B + s e)| = L, mode -1 the lower
    root: s = c.e - sqrt((c.e)^2 - |c|^2 + L^2) with c = r + R A - B (the quadratic in s, solved anew)."""
    c = r + np.einsum("ijn,j->in", R, cf.platform_point) - cf.base_point[:, None]
    ce = cf.rail @ c
    return ce + cf.mode * np.sqrt(ce**2 - np.sum(c * c, axis=0) + cf.length**2)


def test_slider_rows_on_tilted_rails_equal_the_numpy_path_and_the_derivative_of_the_slider():
    """The compiled slider rows (kernels.rail_link.rail_link_actuation) of the tilted 3-PRS: bit for bit with
    RailLinkIK.actuation_T (NumPy), and the row is the derivative of the slider position along the
    motion (central differences of the quadratic's root): the power l . e divides every row."""
    mo = tilted_motion(("z", "alpha", "beta"), (90.0, 200.0, 335.0))
    P = np.random.default_rng(4).uniform([0.4, -0.3, -0.3], [0.55, 0.3, 0.3], (N_POSES, 3))
    m = on_backend("numba", lambda: mo.solve_T(P.T))
    assert (m.status == CONVERGED).all()
    h = 1e-6
    for chain in mo.chains:
        cf = chain.closed_form
        value, row, status = on_backend("numba", lambda: actuation_T(chain, m.r, m.R, m.J_r, m.J_w))
        ref = cf.actuation_T(chain, m.r, m.R, m.J_r, m.J_w)
        for got, want in zip((value, row, status), ref):
            np.testing.assert_array_equal(got, want)
        assert (status == CONVERGED).all()
        np.testing.assert_allclose(value, chain.home_values[0] + slider_value(cf, m.r, m.R) - cf.slider0, rtol=0, atol=1e-14)
        for j in range(3):
            e = h * np.eye(3)[j]
            up, down = (on_backend("numba", lambda: mo.solve_T((P[:8] + s).T)) for s in (e, -e))
            fd = (slider_value(cf, up.r, up.R) - slider_value(cf, down.r, down.R)) / (2 * h)
            np.testing.assert_allclose(row[j, :8], fd, rtol=0, atol=1e-7)


def test_slider_on_a_tilted_rail_is_singular_where_the_link_is_normal_to_it():
    """rail_link_actuation at frames built for the purpose (R = I): the spherical centre at distance rho
    from a tilted rail, in the hinge plane. The power l . e = -mode sqrt(L^2 - rho^2); singular where
    |l . e| <= RANK_RTOL L, i.e. rho = L to the last bit (the link normal to the rail): status 2 and
    a NaN row; at rho = 0.9 L regular, row = l^T J_r / (l . e) with J_r = I, J_w = 0."""
    e = np.array([0.6, 0.0, 0.8])
    e /= np.linalg.norm(e)
    t = np.array([0.0, 1.0, 0.0])  # hinge normal to the rail
    nrm = np.cross(t, e)  # in the hinge plane, normal to the rail
    B, A, L, mode = np.array([0.05, -0.02, 0.01]), np.array([0.1, 0.0, 0.03]), 0.4, -1.0
    # rho = L within a few ulps, at six heights along the rail (some give L^2 - |u|^2 = 0 exactly), and
    # one regular pose
    rho, along = (np.append(g.ravel(), v) for g, v in zip(np.meshgrid(L * (1.0 + np.arange(-40, 41) * 2.0**-53),
                                                                        np.linspace(0.25, 0.35, 6)), (0.9 * L, 0.3)))
    c = rho * nrm[:, None] + along * e[:, None]
    r = B[:, None] + c - A[:, None]
    N = r.shape[1]
    R = np.repeat(np.eye(3)[:, :, None], N, axis=2)
    J_r, J_w = R.copy(), np.zeros((3, 3, N))
    value, row, status = krl.rail_link_actuation(*readonly(r, R, J_r, J_w, B, e, t, A), L, L * L, mode, 0.0, 0.0, 1e-12, RANK_RTOL)
    # independently: rho2 = L^2 - |u|^2 from the frames as given; closed where rho2 >= 0
    cc = r + A[:, None] - B[:, None]
    h = e[0] * cc[0] + e[1] * cc[1] + e[2] * cc[2]
    u = cc - h * e[:, None]
    rho2 = L * L - (u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
    closed = rho2 >= 0
    power = -mode * np.sqrt(np.where(closed, rho2, np.nan))
    singular = closed & ~(np.abs(power) > RANK_RTOL * L)
    assert singular.sum() >= 1 and (closed & ~singular).sum() >= 2 and (~closed).sum() >= 1
    assert status.tolist() == np.where(closed, np.where(singular, 2, 0), 5).tolist()
    assert np.isnan(row[:, singular]).all() and np.isfinite(row[:, closed & ~singular]).all()
    link = cc[:, -1] - (e @ cc[:, -1] + mode * np.sqrt(rho2[-1])) * e
    np.testing.assert_allclose(row[:, -1], link / (link @ e), rtol=1e-12)


def test_fk_of_a_tilted_prs_ups_model_equals_the_numpy_path():
    """kernels.motion.newton_prs3 (FK of a model on the 3-PRS motion) on the tilted, shifted machine with a
    UPS leg, on three blocks of poses, and the model's state (motion, slider and UPS rows, TCP and J_t
    of a sideways tool): bit for bit with the NumPy path (the UPS leg's platform point has one non-zero
    coordinate: the reference's products are exact)."""
    from redkin.analysis.forward import compiled_prs3_plan, forward_kinematics
    from redkin.analysis.kinematics import general_state_T, inverse_kinematics

    model = tilted_prs_ups()
    assert on_backend("numba", lambda: compiled_prs3_plan(model, (0, 1, 2))) is not None
    rng = np.random.default_rng(5)
    P = rng.uniform([0.35, -0.3, -0.3], [0.55, 0.3, 0.3], (N_POSES, 3))
    q = inverse_kinematics(model, P)[0] * rng.uniform(0.99, 1.01, (N_POSES, 4))
    for legs_used in ((0, 1, 2), (1, 2, 3)):
        a, b = both_backends(lambda: forward_kinematics(model, q[:, list(legs_used)], legs=legs_used, start=P))
        assert a.success.all()
        for f in ("p", "status", "iterations", "residual"):
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    P[:40, 0] += 0.4  # some poses out of the links' reach
    with np.errstate(invalid="ignore"):
        a, b = both_backends(lambda: general_state_T(model, P.T, joints=False))
    assert {0, 5} <= set(a["motion_status"].tolist())
    for k in a:
        if k != "joints":
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)


# ---------------------------------------------------------------- kernels/gfni_compiled.py: the parallel sliding max


def direct_sliding_max(x, w):
    """Sliding max along axis 0 of x (k, C) over w samples, NaN counting as +inf, by direct scan."""
    x = np.where(np.isnan(x), np.inf, x)
    return np.array([x[i:i + w].max(axis=0) for i in range(x.shape[0] - w + 1)])


@pytest.mark.parametrize("columns", [1, 100, 256, 257, 3 * 256 + 1])
def test_parallel_sliding_max_is_the_direct_scan_for_any_column_count(columns):
    """gfni_compiled.sliding_max_axis0 (the parallel kernel, tasks of COLUMNS columns; sliding_max takes it
    only from 2^20 values) against the direct scan: fewer columns than a task, exactly one task, a task
    and one column, several tasks and one column; windows of 1, 3 and the whole axis."""
    from redkin.kernels.gfni_compiled import COLUMNS, sliding_max_axis0, sliding_max_axis0_serial

    assert COLUMNS == 256  # the column counts above straddle its multiples
    rng = np.random.default_rng(columns)
    x = rng.normal(size=(11, columns))
    x[rng.random(x.shape) < 0.1] = np.nan
    x[rng.random(x.shape) < 0.05] = np.inf
    for w in (1, 3, 11):
        want = direct_sliding_max(x, w)
        np.testing.assert_array_equal(sliding_max_axis0(x, w), want)
        np.testing.assert_array_equal(sliding_max_axis0_serial(x, w), want)


def test_sliding_max_of_a_map_through_the_parallel_kernel_is_the_direct_scan(monkeypatch):
    """gfni_compiled.sliding_max on a 3-D map with the parallel kernel on every axis (PARALLEL_MIN lowered):
    every window's max, as the NumPy path's sliding_window_view scan."""
    from numpy.lib.stride_tricks import sliding_window_view

    import redkin.kernels.gfni_compiled as gfni_compiled

    monkeypatch.setattr(gfni_compiled, "PARALLEL_MIN", 1)
    rng = np.random.default_rng(7)
    values = rng.normal(size=(9, 30, 23))
    values[rng.random(values.shape) < 0.1] = np.nan
    w = (4, 7, 2)
    want = np.where(np.isnan(values), np.inf, values)
    for ax, k in enumerate(w):
        want = sliding_window_view(want, k, axis=ax).max(axis=-1)
    np.testing.assert_array_equal(gfni_compiled.sliding_max(values, w), want)


# ---------------------------------------------------------------- kernels/gfni.py: the accumulator's memory


@pytest.mark.parametrize("shape,w", [((9, 7, 5), (3, 2, 4)), ((6, 11, 4), (2, 5, 1)), ((5, 4, 8), (5, 1, 3))])
def test_streaming_accumulator_memory_is_its_arrays(shape, w):
    """StreamingWorstBest.bytes against the arrays the accumulator holds, counted after every plane is
    pushed: the ring of w0 reduced planes and the running prefix, one transient reduced plane (the
    plane pushed or the window emitted), plus every window value when kept. Windows differ per axis, so the reduced
    plane (k1 - w1 + 1) (k2 - w2 + 1) is not the same with the axes or windows swapped."""
    from redkin.kernels.gfni import StreamingWorstBest

    values = np.random.default_rng(sum(shape)).random(shape)
    held = {}
    for keep in (False, True):
        acc = StreamingWorstBest(shape, w, 1e-9, keep_windows=keep)
        acc.push(values)
        _, _, windows = acc.result()
        plane = acc.prefix.nbytes
        assert plane == 8 * (shape[1] - w[1] + 1) * (shape[2] - w[2] + 1)
        held[keep] = acc.ring.nbytes + acc.prefix.nbytes + plane + (windows.nbytes if keep else 0)
        assert StreamingWorstBest.bytes(shape, w, keep) == held[keep]
    assert held[True] - held[False] == 8 * (shape[0] - w[0] + 1) * (shape[1] - w[1] + 1) * (shape[2] - w[2] + 1)


# ---------------------------------------------------------------- explore/objectives.py: a batch's time per design


def test_a_batch_with_one_usable_design_reports_the_whole_batch_time(B, monkeypatch):
    """evaluate_batch's batched path shares the batch's wall time evenly among its usable designs; under a
    fake clock (13 s - 10 s for the batch, 0.5 s for the design outside the bounds, which goes design by
    design): one usable design takes all 3 s, three share it, 1 s each."""
    from types import SimpleNamespace

    import redkin.explore.objectives as objectives
    from redkin.design import design_problem

    problem = design_problem(B)
    names = objectives.value_names(("gfni",), problem.constraints)
    inside = problem.lower + 0.5 * (problem.upper - problem.lower)
    outside = 1.2 * problem.upper
    for designs, want in (([inside, outside], [3.0, 0.5]), ([inside, 0.9 * inside, 1.1 * inside], [1.0, 1.0, 1.0])):
        ticks = iter([10.0, 13.0, 20.0, 20.5])
        monkeypatch.setattr(objectives, "time", SimpleNamespace(perf_counter=lambda: next(ticks)))
        out, fast = on_backend("numba", lambda: (objectives.evaluate_batch("t-clock", B, np.array(designs), ("gfni",), names),
                                                 objectives._evaluator("t-clock", problem, tuple(names))))
        assert fast is not None  # the batched path ran
        assert out["seconds"].tolist() == want and out["evaluations"] == len(designs)
