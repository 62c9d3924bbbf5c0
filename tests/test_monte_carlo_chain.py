"""The Monte Carlo's exact-FK stage of chain models (issue 23: every model first-class).

``monte_carlo._solved_pose_outputs`` gives the IK check, TCP and rotation of every accepted solve from one
solve of the derived motion (the state the FK iterates on) instead of three full solves with every leg's
joints; these tests hold it equal to the reference calls (``inverse_kinematics``, ``tcp_position``,
``parameterisation.rotation``): bit for bit where the state's motion is the same Newton (3-PRS, rail-link
legs) or the model is explicit, to rounding where the state takes the motion's closed form (a tricept's
central U-P leg, a planar motion) and the reference the general closure solve.
"""

import numpy as np
import pytest

from redkin.analysis.kinematics import inverse_kinematics, kinematic_state, tcp_position
from redkin.analysis.monte_carlo import _solved_pose_outputs, perturbed_tcp_solves
from redkin.io import load_model

SAME_NEWTON = ("B", "3-PRS-UPS", "4-RRR")
CLOSED_FORM = ("tricept-4UPS", "xy-3RR")


def _poses(model, count=40, seed=3):
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(model.workspace.lower), np.asarray(model.workspace.upper)
    p = lo + (hi - lo) * rng.random((20 * count, model.n))
    return p[np.isfinite(kinematic_state(model, p).q).all(axis=1)][:count]


@pytest.mark.parametrize("name", SAME_NEWTON + CLOSED_FORM)
def test_one_state_gives_the_reference_ik_tcp_and_rotation(name):
    m = load_model(name)
    p = _poses(m)
    assert len(p) == 40
    legs = list(range(m.m))
    q, tcp, R = _solved_pose_outputs(m, p, legs)
    want = inverse_kinematics(m, p)[0][:, legs], tcp_position(m, p), m.parameterisation.rotation(p)
    for got, ref in zip((q, tcp, R), want):
        assert got.shape == ref.shape
        if name in SAME_NEWTON:
            np.testing.assert_array_equal(got, ref)
        else:
            np.testing.assert_allclose(got, ref, rtol=0, atol=1e-14)
    if name in CLOSED_FORM:  # the reference's Gauss-Newton stops within its 1e-13 tolerance, not on the closed form
        assert not all(np.array_equal(g, r) for g, r in zip((q, tcp, R), want))


@pytest.mark.parametrize("name", SAME_NEWTON + CLOSED_FORM)
def test_unperturbed_lengths_give_zero_tcp_and_rotation_error(name):
    """dq = 0: every FK stops at its start p, and the solved pose's TCP and rotation are the nominal's to the bit
    (the nominal state and the solved one come from the same path)."""
    m = load_model(name)
    p = _poses(m, 12)
    out = perturbed_tcp_solves(m, p, list(range(m.n)), np.zeros((len(p), 3, m.n)))
    assert (out.code == 0).all()
    assert (out.e == 0).all() and (out.rotation == 0).all() and out.fk_residual_max == 0.0


def test_the_table_of_one_model_has_no_note_about_a_second():
    """A fresh-eyes trial: `simulate workspace` of one model ended its table with the note that reads a
    reduction of the second model against the first."""
    from redkin.render.tables import workspace_table

    stats = {s: {a: 1e-6 for a in ("x", "y", "z", "length")} for s in ("min", "mean", "max")}
    one, two = workspace_table({"A": {"per_pose_rms": stats}}), workspace_table({"A": {"per_pose_rms": stats}, "B": {"per_pose_rms": stats}})
    assert "second model" not in one.note and not any("reduction" in str(r[1]) for r in one.rows)
    assert "second model" in two.note and any("reduction" in str(r[1]) for r in two.rows)
