"""Issue #20, area "api": one leg numbering in the Python API (0-based) and `pose` flagging a stroke
limit as `lfni` does."""

from __future__ import annotations

import json

import numpy as np
import pytest

import redkin
from redkin.cli import main
from redkin.errors import InputError
from redkin.analysis.indices import local_indices
from redkin.analysis.forward import forward_kinematics
from redkin.analysis.kinematics import kinematic_state

TRUE_POSE = np.array([0.6, 0.0, -0.15])  # z [m], beta, gamma [rad]: inside B's workspace


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


# ------------------------------------------------------------------ case 1: one numbering


def test_argmin_legs_round_trip_through_forward_kinematics_returns_the_pose(B):
    """argmin_legs() -> forward_kinematics(legs=...) at the true pose gives the true pose back
    (golden: the input pose). With the old 1-based argmin_legs the lengths of legs 1, 2, 3 were
    read as those of legs 2, 3, 4 and another pose came back with success True."""
    q = kinematic_state(B, TRUE_POSE).q  # (4,) [m]
    li = local_indices(B, TRUE_POSE)
    S = li.subsets[int(np.argmin(li.E))]  # the counterpart attaining LFNI, found without argmin_legs
    q_S = q[list(S)]  # the lengths of its legs
    best = li.argmin_legs()
    sol = forward_kinematics(B, q_S, legs=best)
    assert bool(sol.success)
    np.testing.assert_allclose(sol.p, TRUE_POSE, atol=1e-9)


def test_argmin_legs_batch_and_none_where_unreachable(B):
    p = np.array([TRUE_POSE, [5.0, 0.0, 0.0]])  # the second far beyond every stroke
    li = local_indices(B, p)
    legs = li.argmin_legs()
    assert legs[0] == list(li.subsets[int(li.argmin[0])]) and legs[1] is None
    assert local_indices(B, p[1]).argmin_legs() is None
    st = kinematic_state(B, p[:1])
    sol = forward_kinematics(B, st.q[:, legs[0]], legs=legs[0])
    np.testing.assert_allclose(sol.p, p[:1], atol=1e-9)


def test_control_schedule_legs_are_zero_based():
    model = redkin.load_model("4-RRR")
    from redkin.analysis.control import trajectory_schedule

    t = np.linspace(0.0, 1.0, 9)
    poses = np.zeros((9, 3))
    sched = trajectory_schedule(model, t, poses)
    legs = sched.chosen_legs()
    k = int(sched.choice[0])
    assert legs[0] == list(sched.force[k]) and min(min(f) for f in sched.force) == 0
    assert sched.summary()["fixed_chain"] == [i + 1 for i in sched.force[sched.fixed()]]  # people: from 1


BAD_LEGS = [
    ((1, 2, 4), "got (1, 2, 4): 4 is out of range"),
    ((1.5, 1, 2), "1.5 (float) is not an integer"),
    ((1.0, 2, 3), "1.0 (float) is not an integer"),
    ((np.float64(1.0), 2, 3), "1.0 (float64) is not an integer"),
    ((True, 1, 2), "True (bool) is not an integer"),
    (("1", 2, 3), "'1' (str) is not an integer"),
    ("123", "(a list or tuple of integers), got '123'"),
    (2, "(a list or tuple of integers), got 2"),
    ((0, 0, 2), "got (0, 0, 2): 0 appears twice"),
    ((-1, 1, 2), "-1 is out of range"),
    (range(10 ** 12), "more than 4 legs"),
]


@pytest.mark.parametrize("legs, what", BAD_LEGS, ids=[str(i) for i in range(len(BAD_LEGS))])
def test_forward_kinematics_refuses_bad_legs_naming_the_parameter(B, legs, what):
    q = kinematic_state(B, TRUE_POSE).q[:3]
    with pytest.raises(InputError) as e:
        forward_kinematics(B, q, legs=legs)
    message = str(e.value)
    assert message.startswith("legs: expected distinct 0-based leg indices in 0..3") and "\n" not in message
    assert what in message


@pytest.mark.parametrize("call, field", [
    (lambda B: local_indices(B, TRUE_POSE, subsets=[(1, 2, 4)]), "subsets[0]"),
    (lambda B: redkin.analysis.workspace.evaluate_poses(B, TRUE_POSE, subsets=[(0, 1, 2), (1, 2, 4)]), "subsets[1]"),
    (lambda B: redkin.analysis.monte_carlo.simulate_workspace(B, B.windows["paper"], n_poses=2, n_draws=2, force_legs=(4,)), "force_legs"),
    (lambda B: redkin.analysis.monte_carlo.linear_rms(B, TRUE_POSE, (1, 2, 4), redkin.analysis.joint_errors.JointErrorModel()), "legs"),
    (lambda B: redkin.analysis.monte_carlo.perturbed_tcp_errors(B, TRUE_POSE[None], (1, 2, 4), np.zeros((1, 1, 3))), "legs"),
])
def test_every_leg_parameter_uses_the_one_validator(B, call, field):
    import redkin.analysis.joint_errors  # noqa: F401
    import redkin.analysis.monte_carlo  # noqa: F401
    import redkin.analysis.workspace  # noqa: F401

    with pytest.raises(InputError) as e:
        call(B)
    assert str(e.value) == f"{field}: expected distinct 0-based leg indices in 0..3, got (1, 2, 4): 4 is out of range" or \
        str(e.value) == f"{field}: expected distinct 0-based leg indices in 0..3, got (4,): 4 is out of range"


def test_strategy_subset_refused_in_0_based_terms(B):
    from redkin.analysis.trajectory import Strategy, simulate_trajectory

    t = np.linspace(0, 1, 3)
    p = np.tile(TRUE_POSE, (3, 1))
    with pytest.raises(InputError, match=r"strategy 'x' subset: expected distinct 0-based leg indices in 0..3, got \(1.5, 2, 3\)"):
        simulate_trajectory(B, p, t, strategies=[Strategy("x", (1.5, 2, 3))], runs=2)


def test_cli_legs_stay_counted_from_one(capsys, B):
    """The CLI converts at the edge: --legs 2,3,4 are the lengths of legs 2, 3, 4 (0-based 1, 2, 3)."""
    q = kinematic_state(B, TRUE_POSE).q
    lengths = ",".join(repr(float(x)) for x in q[1:])
    code, out, err = run(capsys, "fk", "B", "--lengths", lengths, "--legs", "2,3,4", "--json")
    assert code == 0, err
    payload = json.loads(out)
    assert payload["legs"] == [2, 3, 4] and payload["success"]
    np.testing.assert_allclose(payload["pose"], TRUE_POSE, atol=1e-9)
    code, out, err = run(capsys, "lfni", "B", "--pose", "0.6,0,-0.15", "--json")
    payload = json.loads(out)
    li = local_indices(B, TRUE_POSE)
    assert payload["argmin"] == [i + 1 for i in li.argmin_legs()] == [i + 1 for i in li.subsets[int(li.argmin)]]


# ------------------------------------------------------------------ case 2: `pose` beyond a range


def test_pose_beyond_the_stroke_is_flagged_as_lfni_flags_it(capsys):
    """3-PRS-UPS at z = 10 m: the sliders would be at 9.63 m, range [-0.3, 0.5] m. `pose` exits 1 and
    says what lfni says (once exit 0 with every leg "converged")."""
    model = redkin.load_model("3-PRS-UPS")
    code, out, err = run(capsys, "pose", "3-PRS-UPS", "--pose", "10,0,0", "--json")
    assert code == 1, err
    doc = json.loads(out)
    lfni_code, lfni_out, _ = run(capsys, "lfni", "3-PRS-UPS", "--pose", "10,0,0", "--json")
    lfni = json.loads(lfni_out)
    assert lfni_code == 1 and not lfni["reachable"]
    assert doc["reachable"] is False and doc["unreachable_reason"] == lfni["unreachable_reason"]
    assert doc["unreachable_reason"].startswith("stroke limit violated (legs 1, 2, 3, 4)")
    for i, (leg, chain) in enumerate(zip(doc["legs"][: model.m], model.chains())):  # each actuator against its range
        actuated = np.concatenate([j["values"] for j in leg["joints"]])[chain.actuated]  # its actuated coordinate
        lo, hi = model.strokes[i]
        assert not lo <= actuated <= hi
        assert leg["status"].startswith("stroke limit violated")
    code, text, _ = run(capsys, "pose", "3-PRS-UPS", "--pose", "10,0,0")
    assert code == 1 and "UNREACHABLE: stroke limit violated (legs 1, 2, 3, 4)" in text
    assert "converged" not in text and text.count("[stroke limit violated") == 4


def test_pose_inside_the_ranges_exits_0_with_units(capsys):
    code, out, err = run(capsys, "pose", "3-PRS-UPS", "--pose", "0.45,0.1,-0.05", "--json")
    doc = json.loads(out)
    assert code == 0 and doc["reachable"] is True and doc["unreachable_reason"] is None
    assert all(leg["status"] == "converged" for leg in doc["legs"])
    code, text, _ = run(capsys, "pose", "3-PRS-UPS", "--pose", "0.45,0.1,-0.05")
    assert code == 0 and "UNREACHABLE" not in text
    line = next(x for x in text.splitlines() if x.startswith("leg 'PRS 1'"))
    import re

    assert re.fullmatch(r"leg 'PRS 1': P -?\d\.\d{6} m  R -?\d\.\d{6} rad  S (-?\d\.\d{6}, ){2}-?\d\.\d{6} rad", line), line
    line = next(x for x in text.splitlines() if x.startswith("leg 'UPS 4'"))
    assert " m  S " in line and line.startswith("leg 'UPS 4': U ") and " rad  P " in line


def test_pose_of_a_revolute_actuator_beyond_its_range(capsys):
    """4-RRR: the actuators are R [rad]; a pose lfni flags for the stroke exits 1 and says rad."""
    code, out, _ = run(capsys, "lfni", "4-RRR", "--pose", "0.9,0.9,0", "--json")
    lfni = json.loads(out)
    code, out, _ = run(capsys, "pose", "4-RRR", "--pose", "0.9,0.9,0", "--json")
    doc = json.loads(out)
    assert code == 1 and doc["unreachable_reason"] == lfni["unreachable_reason"]
    assert doc["legs"][0]["status"].startswith("stroke limit violated: actuator") and doc["legs"][0]["status"].endswith("rad")
