"""Issue #10, per-actuator units: an R actuator's error is an angle [rad], a P actuator's a length [m].

The Monte Carlo draws every actuator's error in its own unit and must agree with the linear map
J_t J_be^-1 dq built here from central differences of the IK and the TCP (not from redkin's
Jacobians or its error-model code), on 4-RRR (R actuators only) and on a mixed model built in the
test (three RRR legs of 4-RRR and one RPR leg with a length actuator). The bounds differ by a factor
20 between the units, so a unit mix-up (a length bound taken as an angle, or the other way) is far
outside the sampling error. The CLI refuses a length bound for R actuators with one line.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from redkin import load_model
from redkin.cli import main
from redkin.errors import InputError
from redkin.analysis.kinematics import inverse_kinematics, tcp_position
from redkin.analysis.joint_errors import JointErrorModel
from redkin.analysis.mode_comparison import compare_modes
from redkin.analysis.monte_carlo import linear_rms, simulate_workspace
from redkin.render.tables import gain_units, redundancy_table, unit_error_note

ANGLE, LENGTH = 2e-3, 1e-4  # [rad], [m]: a factor 20 apart, so a mix-up cannot hide in the noise


def mixed_model():
    """Three RRR legs of 4-RRR (R actuators, rad) and an RPR leg from B_4 to A_4 (P actuator, m)."""
    from redkin.chains import examples
    from redkin.chains.closed_forms import distance_leg
    from redkin.model import WorkspaceSettings, from_chains
    from redkin.model.pose import XYPhi

    _, chains = examples.rrr4()
    Z = np.array([0.0, 0.0, 1.0])
    B4 = np.array([0.5, -0.5, 0.0])
    leg = distance_leg("RPR 4", "R", B4, (Z,), "R", 0.1 * B4 / np.linalg.norm(B4), (Z,))
    ranges = [[float(c.home_values[0]) - 2.5, float(c.home_values[0]) + 2.5] for c in chains[:3]] + [[0.2, 1.0]]
    return from_chains("mixed-3RRR-RPR", chains[:3] + (leg,), XYPhi(), ranges, reference=[0.0, 0.0, 0.0],
                       theta=[1.0, 0.5, 1.0, 2.0],
                       workspace=WorkspaceSettings(lower=[-0.1, -0.1, -0.2], upper=[0.1, 0.1, 0.2],
                                                   step=[0.05, 0.05, 0.1], window=[0.1, 0.1, 0.2]))


@pytest.fixture(scope="module")
def rrr4():
    return load_model("4-RRR")


@pytest.fixture(scope="module")
def mixed():
    return mixed_model()


def fd_maps(model, p, h=1e-6):
    """(J_q (m, n), J_tcp (3, n)) by central differences of the IK and the TCP at pose p (n,)."""
    n = p.size
    Jq, Jt = np.zeros((model.m, n)), np.zeros((3, n))
    for k in range(n):
        d = np.zeros(n)
        d[k] = h
        q = [inverse_kinematics(model, (p + s * d)[None])[0][0] for s in (1, -1)]
        t = [tcp_position(model, (p + s * d)[None])[0] for s in (1, -1)]
        Jq[:, k], Jt[:, k] = (q[0] - q[1]) / (2 * h), (t[0] - t[1]) / (2 * h)
    return Jq, Jt


def predicted(model, p, legs, std):
    """Independent linear prediction: rms of e_x, e_y, e_z and of dphi (the x-y-phi rotation) for
    position legs ``legs`` with per-actuator standard deviations std (m,) [m or rad]."""
    Jq, Jt = fd_maps(model, p)
    inv = np.linalg.inv(Jq[list(legs)])  # dp = J_be^-1 dq (n = 3 legs)
    w = np.asarray(model.theta)[list(legs)] * std[list(legs)]
    G = Jt @ inv * w
    return np.sqrt(np.sum(G * G, axis=1)), float(np.sqrt(np.sum((inv[2] * w) ** 2)))


def check_monte_carlo(model, errors, std):
    """Pooled over poses: the mean square of every TCP axis and of the rotation agree with the
    independent prediction within 5 standard errors of the sampling (and within 8 %)."""
    window = ([-0.04, -0.04, -0.1], [0.04, 0.04, 0.1])
    sim = simulate_workspace(model, window, n_poses=12, n_draws=400, force_legs=(0,), errors=errors, seed=7)
    assert sim.n_valid == 12 and sim.failed_solves == 0
    legs = sim.position_legs
    pred = [predicted(model, p, legs, std) for p in sim.poses]
    lin = np.array([a for a, _ in pred])
    rot = np.array([b for _, b in pred])
    for k in range(2):  # x, y (z is identically 0 for the planar machine)
        sq = sim.errors[..., k] ** 2
        se = np.std(sq) / np.sqrt(sq.size)
        mean_sq, want = float(np.mean(sq)), float(np.mean(lin[:, k] ** 2))
        assert abs(mean_sq - want) < max(5 * se, 1e-3 * want) and abs(mean_sq / want - 1) < 0.08, (k, mean_sq, want)
    rot_sq = float(np.mean(sim.rotation_rms ** 2))
    assert rot_sq == pytest.approx(float(np.mean(rot ** 2)), rel=0.08)
    return sim


def test_monte_carlo_with_angle_errors_on_4rrr_matches_the_linear_map(rrr4):
    assert rrr4.actuator_units == ("rad",) * 4
    errors = JointErrorModel("uniform", None, ANGLE)
    check_monte_carlo(rrr4, errors, np.full(4, ANGLE / np.sqrt(3)))


def test_monte_carlo_on_a_mixed_model_draws_each_actuator_in_its_unit(mixed):
    assert mixed.actuator_units == ("rad", "rad", "rad", "m")
    std = np.array([ANGLE] * 3 + [LENGTH]) / np.sqrt(3)
    errors = JointErrorModel.parse(f"uniform:{LENGTH}m,{ANGLE}rad")
    per_actuator = JointErrorModel.parse(f"uniform:{ANGLE * 1e3}mrad,{ANGLE}rad,{ANGLE}rad,{LENGTH * 1e3}mm")
    for e in (errors, per_actuator):  # both forms give the same bounds, each in its actuator's unit
        np.testing.assert_allclose(e.actuator_scales(mixed), [ANGLE] * 3 + [LENGTH], rtol=1e-15)
    check_monte_carlo(mixed, errors, std)
    normal = JointErrorModel.parse(f"normal:{LENGTH}m,{ANGLE}rad")  # sigma = bound, no 1/sqrt(3)
    check_monte_carlo(mixed, normal, std * np.sqrt(3))


def test_linear_prediction_uses_each_actuators_std(mixed):
    """redkin's linear_rms against the finite-difference map with per-unit standard deviations."""
    errors = JointErrorModel("uniform", LENGTH, ANGLE)
    std = np.array([ANGLE] * 3 + [LENGTH]) / np.sqrt(3)
    p = np.array([0.02, -0.01, 0.05])
    for legs in ((1, 2, 3), (0, 1, 3), (0, 1, 2)):
        want, _ = predicted(mixed, p, legs, std)
        np.testing.assert_allclose(linear_rms(mixed, p[None], legs, errors)[0], want, rtol=1e-6, atol=1e-12)


def test_compare_modes_predictions_carry_the_units(mixed):
    """The mode comparison's linear prediction equals the Monte Carlo within sampling error on the mixed model."""
    c = compare_modes(mixed, ([-0.04, -0.04, -0.1], [0.04, 0.04, 0.1]), n_poses=10, n_draws=200,
                      errors=JointErrorModel("uniform", LENGTH, ANGLE), seed=3)
    for row in c.rows.values():
        assert row["rms_length"] == pytest.approx(row["predicted_length"], rel=0.08)
        assert row["rms_rotation"] == pytest.approx(row["predicted_rotation"], rel=0.08)


def test_the_length_bound_is_never_taken_for_an_angle(rrr4, mixed):
    for model in (rrr4, mixed):
        with pytest.raises(InputError, match=r"errors: no bound in rad .*actuator units \[rad, rad, rad"):
            JointErrorModel().actuator_scales(model)
        with pytest.raises(InputError, match="no bound in rad"):
            simulate_workspace(model, ([-0.01] * 3, [0.01] * 3), n_poses=2, n_draws=2)
    with pytest.raises(InputError, match="no bound in m for legs 4"):
        JointErrorModel("uniform", None, ANGLE).actuator_scales(mixed)
    with pytest.raises(InputError, match="actuator 4 is in rad"):  # per actuator: units must match
        JointErrorModel.parse("uniform:1e-3rad,1e-3rad,1e-3rad,1e-3rad").actuator_scales(mixed)
    with pytest.raises(InputError, match="actuator 1 is in m"):  # a bare number is a length
        JointErrorModel.parse("uniform:1e-3,1e-3rad,1e-3rad,1e-4").actuator_scales(mixed)
    with pytest.raises(InputError, match="3 per-actuator bounds"):
        JointErrorModel.parse("uniform:1e-3rad,1e-3rad,1e-4").actuator_scales(mixed)


def test_parse_forms_and_refusals():
    assert JointErrorModel.parse("uniform:1e-4") == JointErrorModel("uniform", 1e-4)
    e = JointErrorModel.parse("normal:0.1mm,1deg")
    assert e.kind == "normal" and e.scale == pytest.approx(1e-4) and e.angle_scale == pytest.approx(np.pi / 180)
    assert JointErrorModel.parse("uniform:2urad").angle_scale == pytest.approx(2e-6) and JointErrorModel.parse("uniform:2urad").scale is None
    for bad in ("uniform", "uniform:", "gauss:1e-4", "uniform:1e-4furlong", "uniform:abc", "uniform:-1e-4",
                "uniform:0rad", "uniform:nan", "uniform:1e-4,,1e-4"):
        with pytest.raises(InputError, match="errors"):
            JointErrorModel.parse(bad)


def test_describe_names_units_and_legs(rrr4, mixed):
    assert JointErrorModel().describe() == "uniform on [-0.1, 0.1] mm"  # the paper's default, unchanged
    e = JointErrorModel("uniform", LENGTH, ANGLE)
    assert e.describe(rrr4) == "uniform on [-2, 2] mrad (R actuators)"
    assert e.describe(mixed) == ("uniform on [-0.1, 0.1] mm (P actuators, legs 4); "
                                 "uniform on [-2, 2] mrad (R actuators, legs 1,2,3)")


def test_tables_state_what_a_unit_actuator_error_is(rrr4, mixed):
    assert unit_error_note(rrr4.actuator_units) == "a unit actuator error is 1 rad for the R actuators (legs 1,2,3,4)"
    assert "1 m for the P actuators (legs 4) and 1 rad for the R actuators (legs 1,2,3)" in unit_error_note(mixed.actuator_units)
    assert gain_units([("m",) * 4]) == ("-", "rad/m") and gain_units([("rad",) * 4]) == ("m/rad", "-")
    s = {k: {"mean": 1.0, "min": 1.0, "max": 1.0, "samples": 3} for k in ("lfni", "all_position", "gain", "all_position_rotation")}
    tab = redundancy_table({"4-RRR": {**s, "redundant": True}}, {"4-RRR": rrr4.actuator_units})
    assert "LFNI [m/rad]" in tab.headers and "1 rad for the R actuators" in tab.note


def run(capsys, *argv):
    try:
        code = main(list(argv))
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_refuses_a_length_bound_on_revolute_actuators(capsys):
    for argv in ((), ("--errors", "uniform:1e-4")):
        code, out, err = run(capsys, "simulate", "workspace", "4-RRR", "--poses", "3", "--draws", "2", *argv)
        assert code == 2 and out == ""
        line = err.strip()
        assert "\n" not in line and "--errors" in line and "[rad, rad, rad, rad]" in line


def test_cli_simulates_4rrr_with_an_angle_bound_and_says_so(capsys):
    code, out, err = run(capsys, "simulate", "workspace", "4-RRR", "--poses", "4", "--draws", "3", "--seed", "5",
                         "--errors", "uniform:1e-3rad", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["seed"] == 5 and data["actuator_units"] == ["rad"] * 4
    assert data["errors"] == "uniform on [-1, 1] mrad (R actuators)" and data["actuator_error_bounds"] == [1e-3] * 4
    code, out, _ = run(capsys, "simulate", "workspace", "4-RRR", "--poses", "4", "--draws", "3", "--errors", "uniform:1mrad")
    assert code == 0 and "errors uniform on [-1, 1] mrad (R actuators); seed 0" in out and "max |IK(p_r) - q_r|" in out


def test_cli_mixed_model_file_and_lfni_units(capsys, tmp_path, mixed):
    from redkin.io import save_model

    path = tmp_path / "mixed.toml"
    save_model(mixed, path)
    code, _, err = run(capsys, "simulate", "workspace", str(path), "--poses", "3", "--draws", "2", "--errors", "uniform:1e-3rad")
    assert code == 2 and "no bound in m for legs 4" in err and "[rad, rad, rad, m]" in err
    code, out, err = run(capsys, "simulate", "workspace", str(path), "--poses", "3", "--draws", "2",
                         "--errors", "uniform:1e-4m,1e-3rad")
    assert code == 0, err
    assert "(P actuators, legs 4); uniform on [-1, 1] mrad (R actuators, legs 1,2,3)" in out
    code, out, _ = run(capsys, "lfni", "4-RRR", "--pose", "0,0,0")
    assert code == 0 and "per unit actuator error: 1 rad for the R actuators (legs 1,2,3,4)" in out
    code, out, _ = run(capsys, "lfni", str(path), "--pose", "0,0,0", "--json")
    assert json.loads(out)["actuator_units"] == ["rad", "rad", "rad", "m"]
