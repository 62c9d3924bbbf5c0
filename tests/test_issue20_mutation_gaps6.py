"""Issue 20: the numba-kernel survivors of a self-chosen mutation sample (benchmarks/mutation.py, seed 11).

Each test reaches a branch the shipped models leave untested: a 2 x 2 Newton solve in kernels.fk_newton,
hinges with a vertical component (rail-link legs whose hinge is twisted about a tilted rail) in
kernels.motion, and a weighted Theta (Eq. 23) in the z-beta-gamma LFNI map of kernels.lfni_zbg. The
compiled kernels are compared with the NumPy path bit for bit (where the project promises it) or
with numpy.linalg.
"""

import numpy as np
import pytest

import redkin
import redkin.kernels.fk_newton as kfkn
import redkin.kernels.lfni as klfni
import redkin.kernels.lfni_zbg as kzbg
import redkin.kernels.motion as km
from conftest import on_backend
from redkin.analysis import workspace
from redkin.chains.closed_forms import rail_link_leg
from redkin.chains.motion import DerivedMotion, XYZRxRyRz, actuation_T
from redkin.chains.solve import CONVERGED
from test_issue20_mutation_gaps4 import SHIFT, check_motion

pytest.importorskip("numba")

X, Y, Z = np.eye(3)


# ---------------------------------------------------------------- kernels/fk_newton.py: solve, n = 2


def test_two_by_two_newton_step_is_numpys_solve():
    """fk_newton.solve (the Newton step of a 2-DOF pose) for non-symmetric M with det != 1: step = -M^-1 rhs
    (numpy.linalg.solve) within round-off, and a singular M flagged."""
    rng = np.random.default_rng(5)
    step, work = np.empty(2), np.empty((2, 3))
    for _ in range(20):
        M = rng.uniform(-2.0, 2.0, (2, 2)) + np.diag([3.0, -2.5])
        rhs = rng.uniform(-1.0, 1.0, 2)
        assert abs(np.linalg.det(M) - 1.0) > 0.1
        assert not kfkn.solve(M, rhs, step, work, 1e-12)
        np.testing.assert_allclose(step, -np.linalg.solve(M, rhs), rtol=1e-12, atol=1e-15)
    assert kfkn.solve(np.array([[1.0, 2.0], [2.0, 4.0]]), np.ones(2), step, work, 1e-12)


# ---------------------------------------------------------------- kernels/motion.py: hinges off the horizontal


def twisted_motion(twist=np.radians(25.0), tilt=np.radians(20.0), z0=0.45, lift=(0.03, -0.02, 0.01)):
    """gaps4's tilted 3-PRS (legs at 90, 200, 335 deg, base shifted, rails tilted outward by ``tilt``), its
    hinges turned by ``twist`` about the rail: still normal to the rail, now with a z component (the
    shipped and gaps4 machines have t_z = 0, where (R A x t) and t . c lose their t_z terms); each platform
    point moved along its hinge into the hinge plane of the reference pose."""
    home_r = SHIFT + z0 * Z
    legs = []
    for i, deg in enumerate((90.0, 200.0, 335.0)):
        phi = np.radians(deg)
        radial, tangent = np.array([np.cos(phi), np.sin(phi), 0.0]), np.array([-np.sin(phi), np.cos(phi), 0.0])
        rail = np.cos(tilt) * Z + np.sin(tilt) * radial
        hinge = np.cos(twist) * tangent + np.sin(twist) * np.cross(rail, tangent)
        base, A = SHIFT + 0.3 * radial, 0.15 * radial + lift[i] * Z
        A = A - ((home_r + A - base) @ hinge) * hinge  # the spherical centre into the hinge plane at the reference
        legs.append(rail_link_leg(f"PRS {i + 1}", base, rail, hinge, 0.4, A, np.eye(3), home_r, mode=-1.0))
    return DerivedMotion(XYZRxRyRz(), ("z", "alpha", "beta"), tuple(legs), tuple(home_r) + (0.0, 0.0, 0.0))


def test_3prs_with_twisted_hinges_equals_the_numpy_path_and_central_differences():
    """The 3-PRS motion kernel with t_z != 0 (hinge-plane rows W = R A x t, kernels.motion._leg_rows):
    bit for bit with the NumPy path, the frames in every hinge plane, J_r, J_w central differences."""
    mo = twisted_motion()
    assert all(abs(leg.closed_form.hinge[2]) > 0.1 for leg in mo.chains)
    P = np.random.default_rng(6).uniform([0.3, -0.6, -0.6], [0.7, 0.6, 0.6], (2 * km.BLOCK + 37, 3))  # three blocks, the last partial
    check_motion(mo, P)


def test_slider_rows_with_twisted_hinges_equal_the_numpy_path():
    """rail_link_actuation with t_z != 0 and c_z != 0 (the off-plane test t . c of
    kernels.rail_link.rail_link_actuation_pose and its array form): bit for bit with RailLinkIK.actuation_T,
    every pose in its hinge plane (status 0)."""
    mo = twisted_motion()
    P = np.random.default_rng(7).uniform([0.4, -0.3, -0.3], [0.55, 0.3, 0.3], (200, 3))
    m = on_backend("numba", lambda: mo.solve_T(P.T))
    assert (m.status == CONVERGED).all()
    for chain in mo.chains:
        value, row, status = on_backend("numba", lambda: actuation_T(chain, m.r, m.R, m.J_r, m.J_w))
        ref = chain.closed_form.actuation_T(chain, m.r, m.R, m.J_r, m.J_w)
        for got, want in zip((value, row, status), ref):
            np.testing.assert_array_equal(got, want)
        assert (status == CONVERGED).all()



def test_fk_of_a_twisted_prs_ups_model_equals_the_numpy_path():
    """kernels.motion.newton_prs3 (FK on the 3-PRS motion, whose slider closed form tests the spherical centre
    against the hinge plane, |t . c| <= tol, in rail_link_actuation_pose) on the twisted machine with a UPS
    leg: every solve converges, p, status and iterations bit for bit with the NumPy path, and the solved
    poses reproduce the lengths."""
    from redkin.analysis.forward import compiled_prs3_plan, forward_kinematics
    from redkin.analysis.kinematics import inverse_kinematics
    from redkin.chains.closed_forms import distance_leg
    from redkin.model import WorkspaceSettings, from_chains

    mo = twisted_motion()
    home_r = SHIFT + 0.45 * Z
    ups = distance_leg("UPS 4", "U", SHIFT + (0.0, -0.4, 0.0), (X, Y), "S", (0.0, -0.12, 0.0), (), np.eye(3), home_r)
    box = WorkspaceSettings([0.35, -0.25, -0.25], [0.55, 0.25, 0.25], [0.05, 0.05, 0.05], [0.1, 0.1, 0.1])
    model = from_chains("twisted-3-PRS-UPS", mo.chains + (ups,), mo, [[-0.5, 0.8]] * 3 + [[0.1, 1.2]], tool=[0.03, -0.02, 0.1],
                        workspace=box)
    assert on_backend("numba", lambda: compiled_prs3_plan(model, (0, 1, 2))) is not None
    rng = np.random.default_rng(9)
    P = rng.uniform([0.4, -0.25, -0.25], [0.5, 0.25, 0.25], (300, 3))
    q0 = inverse_kinematics(model, P)[0]
    q = q0 * rng.uniform(0.995, 1.005, q0.shape)
    a, b = (on_backend(k, lambda: forward_kinematics(model, q[:, :3], legs=(0, 1, 2), start=P)) for k in ("numpy", "numba"))
    assert a.success.all()
    for f in ("p", "status", "iterations"):
        np.testing.assert_array_equal(getattr(b, f), getattr(a, f), err_msg=f)
    np.testing.assert_allclose(inverse_kinematics(model, b.p)[0][:, :3], q[:, :3], rtol=0, atol=1e-9)


# ---------------------------------------------------------------- kernels/lfni_zbg.py: weighted Theta


@pytest.mark.parametrize("name", ["A", "B"])
def test_weighted_zbg_lfni_map_equals_the_numpy_path(name, monkeypatch):
    """The z-beta-gamma LFNI map (kernels.lfni_zbg, grid and pose-array forms) with four different
    weights theta_i (w2 = theta^2 per counterpart subset, the weighted sum of _weighted): bit for bit
    with the NumPy reference, and different from the unweighted map."""
    model = redkin.load_model(name)
    weighted = model.replace(theta=np.array([0.5, 1.25, 1.5, 2.0]))
    lo, hi = np.asarray(model.workspace.lower), np.asarray(model.workspace.upper)
    axes = tuple(np.linspace(a, b, k) for a, b, k in zip(lo, hi, (7, 8, 9)))
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=0).reshape(3, -1)
    ref = on_backend("numpy", lambda: workspace.lfni_values_T(weighted, pts))
    calls, kernel = [], kzbg.zbg_lfni_T
    monkeypatch.setattr(kzbg, "zbg_lfni_T", lambda *a: calls.append(1) or kernel(*a))
    grid = on_backend("numba", lambda: workspace.lfni_grid_T(weighted, axes))
    flat = on_backend("numba", lambda: workspace.lfni_values_T(weighted, pts))
    assert len(calls) == 2  # both forms ran the z-beta-gamma kernel
    plain = on_backend("numpy", lambda: workspace.lfni_values_T(model, pts))
    ok = np.isfinite(ref)
    assert ok.sum() > 20
    for got in (grid, flat):
        assert np.array_equal(np.isinf(got), np.isinf(ref))
        np.testing.assert_array_equal(got[ok], ref[ok])
    assert not np.allclose(plain[ok], ref[ok])


# ---------------------------------------------------------------- kernels/lfni.py: frames of a rotation with R_01 != 0


def planar_machine():
    """Four RPR legs in the plane z = 0 with the x-y-phi pose (R = Rz(phi): R_01 = -sin phi, unlike
    z-beta-gamma's R_01 = 0): base points on a circle of 1 m, platform points on 0.3 m."""
    from redkin.model import JointAxis, Leg, Manipulator, WorkspaceSettings
    from redkin.model.pose import XYPhi

    Z_AXES = dict(base_axes=(JointAxis("base", [0, 0, 1]),), platform_axes=(JointAxis("platform", [0, 0, 1]),))  # the plane's normal

    legs = []
    for i in range(4):
        u = 2 * np.pi * i / 4
        v = u + 0.4
        legs.append(Leg(f"leg {i + 1}", "RPR", [np.cos(u), np.sin(u), 0.0], [0.3 * np.cos(v), 0.3 * np.sin(v), 0.0],
                        [0.5, 1.5], **Z_AXES))
    ws = WorkspaceSettings([-0.1, -0.1, -0.2], [0.1, 0.1, 0.2], [0.05, 0.05, 0.1], [0.1, 0.1, 0.2])
    return Manipulator("planar-4", tuple(legs), XYPhi(), tool=[0.05, 0.02, 0.1], workspace=ws, theta=np.array([1.0, 1.5, 0.5, 2.0]))


def test_local_indices_from_planar_frames_equal_the_numpy_path(monkeypatch):
    """kernels.lfni.distance_indices_T (distance legs, n = 3, frames passed in: the x-y-phi pose) on poses
    with phi up to 0.6 rad, some out of stroke: the reason code and argmin equal to the NumPy path's, E,
    E_dir and LFNI within 1e-12 (frames_T and the reference sum R A in other orders: a few ulps apart),
    where R_01 A_y is ~0.1 m of the platform points' R A rows."""
    from redkin.analysis import fused, indices

    model = planar_machine()
    assert model.is_explicit_distance and not fused.fused_frames(model)
    P = np.random.default_rng(8).uniform([-0.3, -0.3, -0.6], [0.3, 0.3, 0.6], (300, 3))
    calls, kernel = [], klfni.distance_indices_T
    monkeypatch.setattr(klfni, "distance_indices_T", lambda *a: calls.append(1) or kernel(*a))
    ref, new = (on_backend(b, lambda: indices.local_indices(model, P)) for b in ("numpy", "numba"))
    assert calls  # the compiled frames kernel ran
    codes = np.asarray(ref.reason_code)
    assert (codes == 0).sum() >= 50 and (codes != 0).sum() >= 20
    for key in ("argmin", "reason_code"):
        np.testing.assert_array_equal(getattr(new, key), getattr(ref, key), err_msg=key)
    for key in ("E", "E_dir", "lfni"):
        got, want = getattr(new, key), getattr(ref, key)
        assert np.array_equal(np.isinf(got), np.isinf(want)), key
        ok = np.isfinite(want)
        np.testing.assert_allclose(got[ok], want[ok], rtol=1e-12, atol=0, err_msg=key)
