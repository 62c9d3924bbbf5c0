"""LFNI of 3-PRS-UPS over its workspace grid with the derived motion (issue 10 speed target).

Run:  python benchmarks/bench_derived_motion.py [--grid 41] [--naive 1000]
Machine 3-PRS-UPS of docs/reference-machines.md: p = (z, alpha, beta), x, y, gamma parasitic (three
PRS legs), leg 4 UPS, tool t = (0, 0, 0.1), Theta = 1, LFNI = min over the 3-subsets S of the 4
actuated legs of ||J_t J_bS^-1||_F. Grid: z in [0.35, 0.55] m, alpha, beta in [-0.25, 0.25] rad,
``--grid`` samples per axis (41: 68,921 poses).

redkin: ``DerivedMotion.solve_T`` (pose-last Newton on the three hinge-plane closures, implicit
J_r, J_w) -> ``chains.motion.actuation_T`` per leg (closed-form J_b rows) -> J_t ->
``indices.counterpart_errors_T``. Naive, in the same run: per pose, ``scipy.optimize.fsolve``
on the same three closures (with their analytic Jacobian), then J_r, J_w, J_b, J_t and the four
inverses in plain NumPy, written from docs/reference-machines.md (no redkin code); its LFNI checks redkin's.
Also printed: the derived motion alone, and the general closure solve (every joint) on a subsample.

Model level, same grid: ``redkin.analysis.workspace.evaluate_workspace(load_model("3-PRS-UPS"), grid)`` and
``redkin.local_indices(model, p)`` (kinematics.general_state_T takes its pose-last fast path: the same
solve_T, closed-form actuator rows, blocks of 4096), each beside the same per-pose scipy loop; and the
general model path (every joint value, ``fast_model`` off) for the before/after figure. ``--models``
adds the workspace grids of tricept-4UPS (closed-form U-P motion) and 4-RRR (closed-form rows).
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np
from scipy.optimize import fsolve

from _common import best_time, report
from redkin.analysis import kinematics
from redkin import load_model, local_indices
from redkin.chains import examples
from redkin.chains.motion import actuation_T
from redkin.core.rotations import cross, rot_x, rot_y, rot_z
from redkin.analysis.indices import counterpart_errors_T, counterpart_subsets
from redkin.analysis.workspace import PoseGrid, evaluate_workspace, workspace_grid

TOOL = np.array([0.0, 0.0, 0.1])
PHI = np.radians([90.0, 210.0, 330.0])
U = np.stack((np.cos(PHI), np.sin(PHI), np.zeros(3)), -1)  # radial unit vectors of the PRS legs
T = np.stack((-np.sin(PHI), np.cos(PHI), np.zeros(3)), -1)  # hinge axes
B_PRS, A_PRS, L, Z = 0.3 * U, 0.15 * U, 0.4, np.array([0.0, 0.0, 1.0])
B_UPS, A_UPS = np.array([0.0, -0.4, 0.0]), np.array([0.0, -0.12, 0.0])


def grid(k: int) -> np.ndarray:
    """(3, k^3) pose-last grid of the docs/reference-machines.md workspace box."""
    axes = [np.linspace(lo, hi, k) for lo, hi in ((0.35, 0.55), (-0.25, 0.25), (-0.25, 0.25))]
    return np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")])


def lfni_redkin(motion, legs, p_T, subsets, block=4096):
    """LFNI (N,) over pose-last p_T (3, N), in blocks of ``block`` poses (cache-sized working set)."""
    return np.concatenate([lfni_block(motion, legs, p_T[:, i : i + block], subsets) for i in range(0, p_T.shape[1], block)])


def lfni_block(motion, legs, p_T, subsets):
    """LFNI (N,) of one block; +inf where a pose is not converged or an actuator row fails."""
    st = motion.solve_T(p_T)
    rows = [actuation_T(leg, st.r, st.R, st.J_r, st.J_w) for leg in legs]
    J_b = np.stack([row for _, row, _ in rows])  # (4, 3, N)
    ok = st.success & np.all([status == 0 for _, _, status in rows], axis=0)
    t = st.R[:, 0] * TOOL[0] + st.R[:, 1] * TOOL[1] + st.R[:, 2] * TOOL[2]
    J_t = st.J_r - cross(t[:, None], st.J_w, axis=0)
    E, _ = counterpart_errors_T({"J_b": J_b, "J_t": J_t}, np.ones(4), subsets)
    return np.where(ok, E.min(axis=0), np.inf)


def skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def naive_frames(p, y):
    """r, R, J_r6, J_w6 of x = (x, y, z, alpha, beta, gamma), R = Rx Ry Rz, for one pose."""
    (z, a, b), (x, yy, g) = p, y
    Ra, Rb = rot_x(a), rot_y(b)
    R = Ra @ Rb @ rot_z(g)
    J_r6 = np.hstack((np.eye(3), np.zeros((3, 3))))
    J_w6 = np.zeros((3, 6))
    J_w6[:, 3], J_w6[:, 4], J_w6[:, 5] = (1.0, 0.0, 0.0), Ra[:, 1], (Ra @ Rb)[:, 2]
    return np.array([x, yy, z]), R, J_r6, J_w6


def naive_closures(y, p):
    """The three hinge-plane closures t_i . (r + R A_i - B_i) [m] and their Jacobian in y = (x, y, gamma)."""
    r, R, J_r6, J_w6 = naive_frames(p, y)
    G, dG = np.empty(3), np.empty((3, 6))
    for i in range(3):
        RA = R @ A_PRS[i]
        G[i] = T[i] @ (r + RA - B_PRS[i])
        dG[i] = T[i] @ J_r6 + np.cross(RA, T[i]) @ J_w6
    return G, dG


def naive_lfni(p, subsets):
    """One pose: fsolve on the closures, implicit J_r/J_w, closed-form J_b rows, LFNI by inverses."""
    y = fsolve(lambda y: naive_closures(y, p)[0], np.zeros(3), fprime=lambda y: naive_closures(y, p)[1][:, [0, 1, 5]], xtol=1e-13)
    G, dG = naive_closures(y, p)
    if not np.max(np.abs(G)) <= 1e-12:  # fsolve's own flag also fails when xtol is met to rounding only
        return np.inf
    dx_dp = np.zeros((6, 3))
    dx_dp[[2, 3, 4], [0, 1, 2]] = 1.0
    dx_dp[[0, 1, 5]] = -np.linalg.solve(dG[:, [0, 1, 5]], dG[:, [2, 3, 4]])
    r, R, J_r6, J_w6 = naive_frames(p, y)
    J_r, J_w = J_r6 @ dx_dp, J_w6 @ dx_dp
    rows = []
    for i in range(3):  # slider: force along the link, s' = l . c' / (l . e)
        RA = R @ A_PRS[i]
        c = r + RA - B_PRS[i]
        h = c[2]
        s = h - np.sqrt(L * L - c[:2] @ c[:2])  # slider below the spherical joint
        link = c - s * Z
        rows.append(link @ (J_r - skew(RA) @ J_w) / link[2])
    RA = R @ A_UPS
    c = r + RA - B_UPS
    rows.append(c / np.linalg.norm(c) @ (J_r - skew(RA) @ J_w))
    J_b = np.array(rows)
    J_t = J_r - skew(R @ TOOL) @ J_w
    best = np.inf
    for legs in subsets:
        J_be = J_b[list(legs)]
        if abs(np.linalg.det(J_be)) > 1e-12:
            best = min(best, np.linalg.norm(J_t @ np.linalg.inv(J_be), "fro"))
    return best


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", type=int, default=41, help="samples per axis of the workspace box")
    ap.add_argument("--naive", type=int, default=1_000, help="poses in the per-pose scipy loop")
    ap.add_argument("--models", action="store_true", help="also time tricept-4UPS and 4-RRR through the model path")
    args = ap.parse_args()
    motion, legs = examples.prs_ups()
    subsets = counterpart_subsets(4, 3)
    p_T = grid(args.grid)
    N = p_T.shape[1]
    print(f"3-PRS-UPS, {N:,} poses on a {args.grid}^3 grid of the workspace box, derived motion (x, y, gamma parasitic)")
    assert motion.fast, "3-PRS-UPS should take the pose-last fast path"

    lfni = lfni_redkin(motion, legs, p_T, subsets)
    step = max(1, N // args.naive)
    sample = p_T[:, ::step][:, : args.naive]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        check = np.array([naive_lfni(x, subsets) for x in sample[:, :200].T])
    assert np.isfinite(lfni).all(), "a grid pose failed"
    assert np.allclose(lfni[::step][:200], check, rtol=1e-9, atol=0), "LFNI disagrees with the per-pose scipy loop"
    print(f"  LFNI over the grid: min {lfni.min():.6f}, max {lfni.max():.6f}; equals the per-pose scipy loop to 1e-9 (200 poses)")

    fast = best_time(lambda: lfni_redkin(motion, legs, p_T, subsets))
    with warnings.catch_warnings():  # fsolve's "not making good progress" once it sits at rounding level
        warnings.simplefilter("ignore", RuntimeWarning)
        naive = best_time(lambda: [naive_lfni(x, subsets) for x in sample.T], repeat=1)
    report("LFNI (derived motion)", N, fast, naive, sample.shape[1], target=1e5)
    model_level(args.grid, lfni, naive, sample.shape[1])

    motion_only = best_time(lambda: motion.solve_T(p_T))
    general_p = p_T[:, :: max(1, N // 2000)]
    general = best_time(lambda: motion.solve(general_p.T, method="general", joint_rates=False), repeat=1)
    print(f"  derived motion alone (solve_T): {N / motion_only:12,.0f} poses/s;"
          f" general closure solve (every joint, solve(method='general')): {general_p.shape[1] / general:10,.0f} poses/s")

    if args.models:
        for name in ("tricept-4UPS", "4-RRR"):
            other_model(name, 3)


def model_grid(model, k: int) -> PoseGrid:
    """The model's workspace box with k samples per axis."""
    ws = model.workspace
    return PoseGrid(ws.lower, ws.upper, (ws.upper - ws.lower) / (k - 1))


def model_level(k: int, lfni_chains, naive: float, naive_count: int) -> None:
    """3-PRS-UPS through the model (evaluate_workspace, local_indices) on the k^3 grid, beside the scipy loop."""
    model = load_model("3-PRS-UPS")
    grid = model_grid(model, k)
    p = grid.points().reshape(-1, model.n)
    N = p.shape[0]
    li = local_indices(model, p)
    assert li.reachable.all(), "a grid pose is unreachable through the model"
    assert np.allclose(li.lfni, lfni_chains, rtol=1e-12, atol=0), "the model's LFNI differs from the chains-level LFNI"
    print("  model level: LFNI through local_indices equals the chains-level LFNI to 1e-12")
    fast_ws = best_time(lambda: evaluate_workspace(model, grid))
    report("  evaluate_workspace (model)", N, fast_ws, naive, naive_count, target=1e5)
    fast_li = best_time(lambda: local_indices(model, p))
    report("  local_indices (model)", N, fast_li, naive, naive_count, target=1e5)
    fast_model = kinematics.fast_model
    kinematics.fast_model = lambda m: False  # the general model path (every joint value): the figure before
    try:
        general = best_time(lambda: evaluate_workspace(model, grid), repeat=2)
    finally:
        kinematics.fast_model = fast_model
    report("  evaluate_workspace (general)", N, general, naive, naive_count)
    print(f"  model fast path / general model path: {general / fast_ws:.1f}x")


def other_model(name: str, step_divisor: int) -> None:
    """Poses/s of evaluate_workspace on a model's workspace grid refined ``step_divisor`` times."""
    model = load_model(name)
    g = workspace_grid(model)
    grid = PoseGrid(g.lower, g.upper, g.step / step_divisor)
    t = best_time(lambda: evaluate_workspace(model, grid), repeat=2)
    line = f"  {name}: evaluate_workspace {grid.size:,} poses {grid.size / t:12,.0f} poses/s (fast path: {kinematics.fast_model(model)})"
    if kinematics.fast_model(model):
        fast_model = kinematics.fast_model
        kinematics.fast_model = lambda m: False
        try:
            general = best_time(lambda: evaluate_workspace(model, grid), repeat=1)
        finally:
            kinematics.fast_model = fast_model
        line += f"; general model path {grid.size / general:10,.0f} poses/s"
    print(line)


if __name__ == "__main__":
    main()
