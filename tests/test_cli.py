"""The command line, end to end through main()."""

import json

import numpy as np
import pytest

from redkin.cli import main
from redkin.analysis.kinematics import inverse_kinematics, tcp_position


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def fd_jacobians(model, p, h=1e-6):
    """J_b (..., m, n) and J_t (..., 3, n) by central differences of the leg lengths and the TCP
    (independent of the analytic Jacobians and of the indices module)."""
    p = np.asarray(p, float)
    E = np.eye(model.n)
    J_b = np.stack([(inverse_kinematics(model, p + h * e)[0] - inverse_kinematics(model, p - h * e)[0]) / (2 * h)
                    for e in E], axis=-1)
    J_t = np.stack([(tcp_position(model, p + h * e) - tcp_position(model, p - h * e)) / (2 * h) for e in E], axis=-1)
    return J_b, J_t


def fd_gains(model, p, legs):
    """G = J_t J_b(S)^-1 Theta_S (Eq. 25) at poses p (..., n) from finite-difference Jacobians."""
    J_b, J_t = fd_jacobians(model, p)
    legs = list(legs)
    return J_t @ np.linalg.inv(J_b[..., legs, :]) * model.theta[legs]


def test_lfni_json(capsys, B):
    code, out, _ = run(capsys, "lfni", "B", "--pose", "0.6,0.02,-0.15", "--json")
    assert code == 0
    doc = json.loads(out)
    subsets = [[1, 2, 3], [1, 2, 4], [1, 3, 4], [2, 3, 4]]
    assert [e["legs"] for e in doc["E"]] == subsets
    G = [fd_gains(B, [0.6, 0.02, -0.15], [i - 1 for i in legs]) for legs in subsets]
    E = [np.linalg.norm(g) for g in G]  # Frobenius norm, Eq. (25)
    assert [e["value"] for e in doc["E"]] == pytest.approx(E, rel=1e-7)
    for e, g in zip(doc["E"], G):
        assert [e["EX"], e["EY"], e["EZ"]] == pytest.approx(np.linalg.norm(g, axis=1), rel=1e-7)
    assert doc["lfni"] == pytest.approx(min(E), rel=1e-7)  # Eq. (26)
    assert doc["argmin"] == subsets[int(np.argmin(E))] and doc["reachable"] is True


def test_info_reports_three_dof(capsys):
    code, out, _ = run(capsys, "info", "A", "--json")
    assert code == 0 and json.loads(out)["mobility"]["dof"] == 3
    code, out, _ = run(capsys, "info", "B")
    assert "3 DOF" in out and "480.0 .. 800.0" in out


def test_ik_then_fk(capsys, A):
    code, out, _ = run(capsys, "ik", "A", "--pose", "0.62,0.04,-0.11", "--json")
    q = np.array(json.loads(out)["q_m"])
    # independent (paper Eqs. 5-7): r = Rx(beta) (0, 0, z), R = Rx(beta) Ry(gamma), q_i = |r + R A_i - B_i|
    z, b, g = 0.62, 0.04, -0.11
    Rx = np.array([[1, 0, 0], [0, np.cos(b), -np.sin(b)], [0, np.sin(b), np.cos(b)]])
    Ry = np.array([[np.cos(g), 0, np.sin(g)], [0, 1, 0], [-np.sin(g), 0, np.cos(g)]])
    r = Rx @ [0, 0, z]
    expected = [np.linalg.norm(r + Rx @ Ry @ a - bb) for a, bb in zip(A.platform_points, A.base_points)]
    np.testing.assert_allclose(q, expected, atol=1e-12)
    for legs in ("2,3,4", "4,3,2", "3,1,4", "1,2,3,4", "4,2,1,3"):  # any order, and least squares
        used = [int(i) - 1 for i in legs.split(",")]
        lengths = ",".join(repr(float(x)) for x in q[used])
        code, out, _ = run(capsys, "fk", "A", "--lengths", lengths, "--legs", legs, "--json")
        doc = json.loads(out)
        assert code == 0 and doc["success"] and doc["status"] == "converged", (legs, doc)
        assert doc["legs"] == [i + 1 for i in used]
        np.testing.assert_allclose(doc["pose"], [0.62, 0.04, -0.11], atol=1e-9)
        back = inverse_kinematics(A, np.array(doc["pose"]))[0][used]  # fk checked by ik of its result
        np.testing.assert_allclose(back, q[used], atol=1e-12)


def test_fk_inconsistent_lengths_is_not_converged(capsys, A):
    code, out, _ = run(capsys, "fk", "A", "--lengths", "0.6,0.6,0.6,0.9", "--json")
    doc = json.loads(out)
    assert code == 1 and doc["success"] is False and doc["status"] != "converged"
    back = inverse_kinematics(A, np.array(doc["pose"]))[0]
    residual = float(np.max(np.abs(back - [0.6, 0.6, 0.6, 0.9])))
    assert residual > 1e-3 and doc["residual_m"] == pytest.approx(residual, rel=1e-9)
    code, out, _ = run(capsys, "fk", "A", "--lengths", "0.6,0.6,0.6,0.9")
    assert code == 1 and "NOT converged" in out


@pytest.mark.parametrize(
    "argv, match",
    [
        (["lfni", "A", "--pose", "0.6,0"], "--pose: expected 3"),
        (["lfni", "A", "--pose", "0.6,x,0"], "--pose: expected comma-separated numbers"),
        (["lfni", "A", "--pose", "0.6,nan,0"], "finite"),
        (["lfni", "Z", "--pose", "0.6,0,0"], "neither a shipped model"),
        (["fk", "A", "--lengths", "0.6,0.6", "--legs", "2,3,4"], "--lengths: expected 3"),
        (["fk", "A", "--lengths", "0.6,0.6,0.6", "--legs", "2,3,9"], "--legs: expected leg numbers in 1..4"),
    ],
)
def test_bad_input_is_one_clear_line(capsys, argv, match):
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert match in err and "Traceback" not in err


def _window_worst_lfni(model, lower, upper, step):
    """max LFNI over the grid samples of a window, from finite-difference gains (Eqs. 25-28)."""
    axes = [np.round(np.arange(lo, hi + step / 2, step), 12) for lo, hi in zip(lower, upper)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    from itertools import combinations

    E = np.stack([np.linalg.norm(fd_gains(model, pts, s), axis=(-2, -1)) for s in combinations(range(model.m), 3)])
    return float(E.min(axis=0).max())


def test_gfni_json(capsys, B):
    code, out, _ = run(capsys, "gfni", "B", "--json")
    doc = json.loads(out)
    assert code == 0 and abs(doc["gfni"] / 1.4103 - 1) < 0.01  # the paper's value (Sec. 3.2)
    assert doc["window"] == {"lower": [0.55, -0.05, -0.2], "upper": [0.65, 0.05, -0.1]}
    assert doc["ties"][0] == doc["window"]
    # B is symmetric under gamma -> -gamma (its base and platform points mirror in y): the mirror image
    # of the optimal window is optimal too, and the windows really have the reported worst LFNI
    mirror = {"lower": [0.55, -0.05, 0.1], "upper": [0.65, 0.05, 0.2]}
    assert mirror in doc["ties"]
    for w in doc["ties"]:
        assert _window_worst_lfni(B, w["lower"], w["upper"], 0.05) == pytest.approx(doc["gfni"], rel=1e-7)


def test_gfni_unreachable_is_null(capsys, tmp_path, A):
    from redkin.io import save_model
    from redkin.model import Leg

    legs = tuple(Leg(l.name, l.joints, l.base_point, l.platform_point, [0.01, 0.02], l.base_axes, l.platform_axes, l.label) for l in A.distance_legs)
    path = save_model(A.replace(legs=legs, name="short"), tmp_path / "short.toml")
    code, out, err = run(capsys, "gfni", str(path), "--json")  # the result, and exit 1: nothing is reachable
    assert code == 1 and json.loads(out)["gfni"] is None and json.loads(out)["window"] is None
    assert err.strip().splitlines() == [f"redkin gfni: no usable data: no sample of the grid of 'short' is reachable "
                                        f"({15 * 9 * 9} stroke limit violated)"]
    code, out, _ = run(capsys, "gfni", str(path))
    assert "inf" in out
    code, out, err = run(capsys, "workspace", str(path), "--out", str(tmp_path / "w.npz"))
    assert code == 1 and "reachable  0.0 %" in out and "nothing written" in err
    assert not (tmp_path / "w.npz").exists()


def _grid_within_stroke(model):
    """The model's grid built here with arange, and the samples whose every leg is within its stroke
    (A and B have no passive-joint limits)."""
    ws = model.workspace
    axes = [np.round(np.arange(lo, hi + st / 2, st), 12) for lo, hi, st in zip(ws.lower, ws.upper, ws.step)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    q = inverse_kinematics(model, pts)[0]
    return pts, ((q >= model.strokes[:, 0]) & (q <= model.strokes[:, 1])).all(axis=-1)


def test_workspace_writes_grid(capsys, tmp_path, A):
    code, out, _ = run(capsys, "workspace", "A", "--out", str(tmp_path / "a.npz"), "--json")
    doc = json.loads(out)
    data = np.load(tmp_path / "a.npz")
    pts, within = _grid_within_stroke(A)
    assert data["lfni"].shape == within.shape == (15, 9, 9)
    np.testing.assert_allclose(data["points"], pts, atol=1e-12)
    assert (data["reachable"] == within).all()  # independent stroke check
    assert doc["reachable_fraction"] == pytest.approx(within.mean())
    assert np.isinf(data["lfni"][~within]).all()
    code, out, _ = run(capsys, "workspace", "A", "--out", str(tmp_path / "a.csv"))
    rows = (tmp_path / "a.csv").read_text().splitlines()
    assert len(rows) == 15 * 9 * 9 + 1
    from itertools import combinations

    rng = np.random.default_rng(5)
    for k in rng.choice(np.flatnonzero(within.ravel()), 4, replace=False):
        cells = rows[1 + k].split(",")
        p = np.array([float(x) for x in cells[:3]])
        E = [np.linalg.norm(fd_gains(A, p, s)) for s in combinations(range(4), 3)]
        assert float(cells[3]) == pytest.approx(min(E), rel=1e-6) and cells[4] == "1"


def test_optimize_json_and_model_file(capsys, tmp_path):
    code, out, _ = run(capsys, "optimize", "--out", str(tmp_path), "--json")
    doc = json.loads(out)
    assert code == 0
    assert {"lambda", "gfni", "window", "evaluations", "seconds"} <= set(doc)
    assert doc["gfni"] <= doc["paper_lambda_gfni"] + 1e-12
    from redkin.io import load_model

    model = load_model(tmp_path / "optimum.toml")
    from redkin.analysis.workspace import gfni

    assert gfni(model)[0].value == pytest.approx(doc["gfni"], rel=1e-12)
    assert (tmp_path / "convergence.png").stat().st_size > 1000


def test_lfni_names_the_counterparts_tied_with_the_best(capsys):
    """delta-4 on its axis: the four arms at 90 deg make the four counterparts equal (a quarter turn maps
    one onto the next), so the best one is named with the three it ties; B off its symmetry plane has
    distinct E(S) (relative gaps far above TIE_RTOL: checked) and names no tie."""
    code, out, _ = run(capsys, "lfni", "delta-4", "--pose", "0,0,-0.4")
    assert code == 0
    line = next(t for t in out.splitlines() if t.startswith("LFNI ="))
    assert "tied within 1e-12 relative with" in line and line.count("[") == 4
    code, out, _ = run(capsys, "lfni", "delta-4", "--pose", "0,0,-0.4", "--json")
    doc = json.loads(out)
    assert sorted([doc["argmin"], *doc["tied_with_argmin"]]) == [[1, 2, 3], [1, 2, 4], [1, 3, 4], [2, 3, 4]]
    code, out, _ = run(capsys, "lfni", "B", "--pose", "0.6,0.02,-0.15", "--json")
    doc = json.loads(out)
    E = sorted(e["value"] for e in doc["E"])
    assert (E[1] - E[0]) / E[0] > 1e-6 and doc["tied_with_argmin"] == []


def test_plot_lfni(capsys, tmp_path):
    code, out, _ = run(capsys, "plot-lfni", "A", "B", "--out", str(tmp_path / "f.png"))
    assert code == 0 and (tmp_path / "f.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    "argv, match",
    [
        (["gfni", "A", "--window", "0.1,0.1,0.9"], "larger than the box"),
        (["gfni", "A", "--step", "0.03"], "does not divide"),
        (["optimize", "--bounds", "1:0.5,0.2:0.6,0.6:1.8,0.35:1.05"], "lower > upper"),
        (["optimize", "--bounds", "1,2"], "--bounds: expected 4 lo:hi ranges"),
    ],
)
def test_bad_design_input(capsys, argv, match):
    code, _, err = run(capsys, *argv)
    assert code == 2 and match in err and "Traceback" not in err


def test_simulate_workspace_json(capsys, tmp_path, B):
    code, out, _ = run(capsys, "simulate", "workspace", "B", "--poses", "200", "--draws", "20", "--seed", "3",
                       "--json", "--out", str(tmp_path))
    doc = json.loads(out)
    assert code == 0 and doc["failed_solves"] == 0 and doc["seed"] == 3
    for key in ("summary", "samples"):
        assert set(doc[key]) == {"min", "mean", "max"}
        assert set(doc[key]["mean"]) == {"x_um", "y_um", "z_um", "length_um"}
    assert doc["window"]["lower"] == [0.55, -0.05, -0.2]  # default: the GFNI-optimal window
    assert (tmp_path / "error_histograms.png").exists() and (tmp_path / "workspace_errors_1.md").exists()
    # the Monte Carlo against the linear prediction (Eq. 25) at the same poses, from finite-difference
    # Jacobians: uniform errors on [-0.1, 0.1] mm have the standard deviation 0.1 / sqrt(3) mm
    poses = np.load(tmp_path / "workspace_sim_B.npz")["poses"]
    assert poses.shape == (200, 3)
    assert ((poses >= [0.55, -0.05, -0.2]) & (poses <= [0.65, 0.05, -0.1])).all()
    G = fd_gains(B, poses, [1, 2, 3])  # chain 1 in force control
    rms = np.sqrt(np.sum(G * G, axis=-1)) * 1e-4 / np.sqrt(3)  # (200, 3) [m]
    for k, axis in enumerate("xyz"):
        assert doc["summary"]["mean"][f"{axis}_um"] == pytest.approx(rms[:, k].mean() * 1e6, rel=0.05)


def test_simulate_trajectory_json(capsys, A):
    code, out, _ = run(capsys, "simulate", "trajectory", "A", "--runs", "3", "--window", "paper", "--json")
    doc = json.loads(out)
    assert code == 0
    assert [r["strategy"] for r in doc["rows"]] == ["chain 1", "chain 2", "chain 3", "chain 4",
                                                   "argmin E", "argmin EX", "argmin EY", "argmin EZ"]
    assert {"rms_x_um", "rms_y_um", "rms_z_um", "mean_length_um", "rms_length_um"} <= set(doc["rows"][0])
    assert doc["window"]["lower"] == [0.5, -0.1, -0.15]
    # Eq. (33) written out here, in the paper window: z = z_min + 0.025 t, beta / gamma = window centre
    # + 0.05 sin / cos(pi t), t in [0, 4] s; the rms over time of a fixed chain's TCP error against the
    # linear prediction (finite-difference Jacobians, uniform errors of std 0.1 / sqrt(3) mm)
    t = np.linspace(0, 4, 401)
    poses = np.stack((0.5 + 0.025 * t, -0.05 + 0.05 * np.sin(np.pi * t), -0.1 + 0.05 * np.cos(np.pi * t)), axis=-1)
    for row in doc["rows"][:4]:
        force = int(row["strategy"].split()[-1]) - 1
        G = fd_gains(A, poses, [i for i in range(4) if i != force])
        var = np.sum(G * G, axis=-1) * (1e-4 / np.sqrt(3)) ** 2  # (T, 3) [m^2]
        for k, axis in enumerate("xyz"):
            assert row[f"rms_{axis}_um"] == pytest.approx(np.sqrt(var[:, k].mean()) * 1e6, rel=0.06), (row, axis)


def test_control_mode_json(capsys, A):
    code, out, _ = run(capsys, "control-mode", "A", "--json")
    doc = json.loads(out)
    assert code == 0 and set(doc["criteria"]) == {"E", "EX", "EY", "EZ"}
    _, within = _grid_within_stroke(A)
    assert doc["samples"] == int(within.sum())  # every reachable sample counted, no other
    for c in ("E", "EX", "EY", "EZ"):
        freq = doc["criteria"][c]["frequency"]
        assert sum(freq.values()) >= doc["samples"]  # every sample has a minimiser (ties count for each)
        best = max(freq.values())
        assert doc["criteria"][c]["recommended"] == [[int(x) for x in k.split(",")] for k, v in freq.items() if v == best]


@pytest.mark.parametrize(
    "argv, match",
    [
        (["simulate", "workspace", "A", "--window", "0.5:0.6,0:0.1"], "--window: expected"),
        (["simulate", "workspace", "A", "--window", "0.6:0.5,0:0.1,0:0.1"], "lower > upper"),
        (["simulate", "workspace", "A", "--errors", "cauchy:1e-4"], "--errors"),
        (["simulate", "trajectory", "hexa8"], "Eq. (33)"),
    ],
)
def test_bad_simulation_cli_input(capsys, argv, match):
    code, _, err = run(capsys, *argv)
    assert code == 2 and match in err and "Traceback" not in err


def test_control_mode_named_window_and_lfni_with_no_counterpart(capsys):
    code, out, _ = run(capsys, "control-mode", "A", "--window", "paper", "--json")
    assert code == 0 and json.loads(out)["window"]["lower"] == [0.5, -0.1, -0.15]
    code, out, _ = run(capsys, "lfni", "A", "--pose", "0,0,0", "--json")
    doc = json.loads(out)  # no usable LFNI at an unreachable pose: flagged, exit 1
    assert code == 1 and doc["lfni"] is None and doc["argmin"] is None and doc["reachable"] is False


def test_an_unreachable_pose_names_the_legs_that_do_not_close(capsys):
    """4-RRR at x = 0.9 m: a leg closes iff its platform pin is within l1 + l2 of its base pin (the
    triangle inequality, computed here from the legs' geometry); `lfni` and `info` name exactly the legs
    that cannot, counted from 1, with their names."""
    from redkin import load_model

    model = load_model("4-RRR")
    pose = np.array([0.9, 0.0, 0.0])
    far = []
    for i, leg in enumerate(model.legs):
        rr = leg.chain.closed_form
        c, s = np.cos(pose[2]), np.sin(pose[2])
        pin = pose[:2] + np.array([[c, -s], [s, c]]) @ rr.platform_point[:2]
        if np.linalg.norm(pin - rr.base_point[:2]) > rr.l1 + rr.l2:
            far.append(i)
    assert far and len(far) < model.m  # some legs close, some do not: the message must tell which
    said = "legs " + ", ".join(str(i + 1) for i in far) + " do not close (" + ", ".join(model.legs[i].name for i in far)
    code, out, _ = run(capsys, "lfni", "4-RRR", "--pose", "0.9,0,0")
    assert code == 1 and said in out
    code, out, _ = run(capsys, "info", "4-RRR", "--pose", "0.9,0,0", "--json")
    assert code == 0 and said in json.loads(out)["pose_unreachable_reason"]


def test_info_where_the_motion_does_not_close_says_so_instead_of_failing(capsys):
    """3-PRS at alpha = 2.7 rad, beta = -2.14 rad: its derived motion has no solution (the motion's own
    status says so); `info` names the motion, flags the screw check as not run and exits 0 (it used to
    stop on "SVD did not converge")."""
    from redkin import load_model
    from redkin.analysis.kinematics import kinematic_state

    pose = "0.07,2.7,-2.14"
    state = kinematic_state(load_model("3-PRS"), np.array([0.07, 2.7, -2.14]))
    assert state.motion_status != 0
    code, out, err = run(capsys, "info", "3-PRS", "--pose", pose)
    assert code == 0 and err == ""
    assert "the motion does not close" in out and "mobility   not checked" in out
    code, out, _ = run(capsys, "info", "3-PRS", "--pose", pose, "--json")
    assert json.loads(out)["mobility"]["dof"] is None


def test_a_translational_machine_prints_no_orientation_columns(capsys):
    """delta-4's platform only translates: J_w = 0 at sampled poses (checked here), so `lfni` prints no
    E_R(S) / E_L(S) columns and says why; its JSON keeps E_R = 0 per counterpart. 3-PRS's platform
    turns (J_w != 0), and keeps both columns."""
    from redkin import load_model
    from redkin.analysis.kinematics import kinematic_state

    for name, pose, turns in (("delta-4", "0,0,-0.4", False), ("3-PRS", "0.5,0,0", True)):
        model = load_model(name)
        J_w = kinematic_state(model, np.array([float(v) for v in pose.split(",")])).J_w
        assert (np.abs(J_w).max() > 1e-9) == turns
        code, out, _ = run(capsys, "lfni", name, "--pose", pose)
        head = out.splitlines()[0]
        assert code == 0 and ("E_R(S)" in head) == turns and ("E_L(S)" in head) == turns
        assert ("only translates" in out) != turns
        code, out, _ = run(capsys, "lfni", name, "--pose", pose, "--json")
        rows = json.loads(out)["E"]
        assert all(("E_R" in row) for row in rows)
        if not turns:
            assert all(row["E_R"] == 0.0 for row in rows)


def test_info_where_a_legs_chain_does_not_close_flags_the_screw_check(capsys):
    """6-UPS far outside its box: every closed-form length exists (a stroke violation), but the joint
    chain of UPS 4 has no inverse kinematics there (`pose_joints`, the chains' own solver, says so); the
    screw check is then undefined: `info` says which leg and exits 0 instead of stopping."""
    from redkin import load_model
    from redkin.analysis.single_pose import pose_joints

    pose = [-2.772, 2.257, -0.194, 0.286, -1.067, 1.508]
    legs = pose_joints(load_model("6-UPS"), np.array(pose)).legs
    open_legs = [leg.name for leg in legs if leg.status != "converged" and not leg.status.startswith("stroke")]
    assert open_legs == ["UPS 4"]
    code, out, err = run(capsys, "info", "6-UPS", "--pose=" + ",".join(map(str, pose)), "--json")
    doc = json.loads(out)
    assert code == 0 and err == "" and doc["mobility"]["dof"] is None and "leg UPS 4 " in doc["mobility"]["reason"]
