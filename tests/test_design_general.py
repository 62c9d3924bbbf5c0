"""Issue #11: design variables from the model file ([design.variables], [design.constraints]) and
`redkin optimize MODEL`."""

import json
import subprocess
import sys

import numpy as np
import pytest

from redkin.design import DesignProblem, ModelDesignProblem, optimize_design
from redkin.io import ModelFileError, design_problem, load_model, model_from_toml, model_to_toml
from redkin.cases.paper import family_points
from redkin.analysis.workspace import evaluate_workspace


@pytest.fixture(scope="module")
def problem_A():
    return design_problem(load_model("A"))


def test_paper_family_variables_build_the_family_geometry(problem_A):
    """lambda through the [design] table moves the joint centres to the closed-form family (Eq. 30)."""
    lam = np.array([0.75, 0.33, 1.4, 0.5])
    m = problem_A.model(lam)
    A, B = family_points(lam, 0.5)
    np.testing.assert_allclose(m.platform_points, A, atol=1e-12)
    np.testing.assert_allclose(m.base_points, B, atol=1e-12)
    assert problem_A.names == ("lambda1", "lambda2", "lambda3", "lambda4")
    np.testing.assert_allclose(problem_A.lower, 0.5 * problem_A.lambda0)
    np.testing.assert_allclose(problem_A.upper, 1.5 * problem_A.lambda0)


def test_paper_family_gfni_equals_the_batched_design_problem(problem_A):
    """GFNI via the edited model file = DesignProblem's batched per-sample joint centres (two code paths)."""
    X = np.random.default_rng(3).uniform(problem_A.lower, problem_A.upper, (6, 4))
    ref = DesignProblem().gfni_values(X)
    got = problem_A.gfni_values(X)
    assert np.isfinite(ref).sum() >= 3
    np.testing.assert_allclose(got, ref, rtol=1e-12)


def test_paper_family_optimum_equals_todays_optimize(problem_A):
    a = optimize_design(problem_A, "local", maxiter=40)
    b = optimize_design(DesignProblem(), "local", maxiter=40)
    np.testing.assert_allclose(a.lam, b.lam, rtol=1e-10)
    assert a.gfni == pytest.approx(b.gfni, rel=1e-12)
    assert a.gfni < a.start_gfni


@pytest.mark.parametrize("name", ["4-RRR", "3-PRS-UPS"])
def test_chain_models_local_and_global_no_worse_than_start(name):
    P = design_problem(load_model(name))
    assert np.isfinite(P.gfni_values(P.lambda0[None])[0])
    local = optimize_design(P, "local", maxiter=8)
    glob = optimize_design(P, "global", maxiter=1, seed=1, polish=3)
    for res in (local, glob):
        assert res.gfni <= res.start_gfni + 1e-12
        assert ((res.lam >= P.lower) & (res.lam <= P.upper)).all()
        # the reported GFNI is the model's own GFNI at the written optimum (independent evaluation)
        from redkin.analysis.workspace import gfni
        assert gfni(P.model(res.lam))[0].value == pytest.approx(res.gfni, rel=1e-12)
    assert local.gfni < local.start_gfni  # the start is not optimal for either machine


#: Coarser grid steps for the optimiser tests of the tables below (the window keeps >= 2 samples a side).
COARSE = {"4-RPR": [0.1, 0.1, 0.1], "tricept-4UPS": [0.1, 0.1, 0.1], "6-UPS+1": [0.02, 0.02, 0.02, 0.1, 0.1, 0.1]}


@pytest.mark.parametrize("name", sorted(COARSE))
def test_more_design_tables_local_and_global_no_worse_than_start(name):
    """The [design] tables of 4-RPR, tricept-4UPS and 6-UPS+1 (scale and rotate variables), on a coarser
    grid to stay fast: both methods (6-UPS+1: the local one) end inside the bounds no worse than the
    start, and the reported GFNI is the written optimum's own."""
    from redkin.model import WorkspaceSettings
    from redkin.analysis.workspace import gfni

    m = load_model(name)
    ws = m.workspace
    P = design_problem(m.replace(workspace=WorkspaceSettings(lower=ws.lower, upper=ws.upper, step=COARSE[name], window=ws.window)))
    assert np.isfinite(P.gfni_values(P.lambda0[None])[0])
    runs = [optimize_design(P, "local", maxiter=2)]
    if m.n <= 3:  # one DE generation of 6-UPS+1 (45 designs of 6-D grids) is too slow for a unit test
        runs.append(optimize_design(P, "global", maxiter=1, seed=1, polish=1))
    for res in runs:
        assert res.gfni <= res.start_gfni + 1e-12
        assert ((res.lam >= P.lower) & (res.lam <= P.upper)).all()
        assert gfni(P.model(res.lam))[0].value == pytest.approx(res.gfni, rel=1e-12)


def test_scale_variable_moves_exactly_the_named_numbers():
    m = load_model("4-RRR")
    P = design_problem(m)
    x = P.lambda0.copy()
    x[0] = 1.2  # base_radius
    built = P.model(x)
    for old, new in zip(m.chains(), built.chains()):
        np.testing.assert_allclose(new.joints[0].point[:2], 1.2 * old.joints[0].point[:2], atol=1e-12)
        np.testing.assert_allclose(new.joints[1].point, old.joints[1].point, atol=1e-12)
    back = P.model(P.lambda0)
    for old, new in zip(m.chains(), back.chains()):
        np.testing.assert_allclose(new.joints[0].point, old.joints[0].point, atol=1e-12)


def test_min_reachable_constraint_makes_a_design_infeasible():
    m = load_model("4-RRR")
    x = np.array([0.7, 1.12, 1.5])  # small base, large platform: part of the box is out of reach
    frac = evaluate_workspace(design_problem(m).model(x)).reachable_fraction
    assert 0.5 < frac < 0.95
    for limit, feasible in ((frac - 0.01, True), (frac + 0.01, False)):
        P = design_problem(m.replace(design={**m.design, "constraints": {"min_reachable": limit}}))
        lfni, report = P.evaluate(x)
        assert report["reachable"] == pytest.approx(frac) and report["feasible"] is feasible
        assert bool(np.isfinite(P.gfni_values(x[None])[0])) is feasible


def test_max_travel_constraint():
    m = load_model("3-PRS-UPS")
    ev = evaluate_workspace(m)
    q = ev.q[ev.reachable]
    travel = float((q.max(axis=0) - q.min(axis=0)).max())
    loose = design_problem(m.replace(design={**m.design, "constraints": {"max_travel": travel * 1.01}}))
    tight = design_problem(m.replace(design={**m.design, "constraints": {"max_travel": travel * 0.99}}))
    assert loose.evaluate(loose.lambda0)[1]["travel"] == pytest.approx(travel)
    assert np.isfinite(loose.gfni_values(loose.lambda0[None])[0])
    assert tight.gfni_values(tight.lambda0[None])[0] == np.inf


def test_infeasible_start_names_the_violated_constraint_not_unreachable_windows():
    """A model whose defaults break max_travel (every sample reachable): the local method's refusal
    names max_travel and its value and the model file's defaults, not --start (refused with MODEL)
    and not 'every window holds an unreachable sample'."""
    from redkin.errors import InputError

    m = load_model("3-PRS-UPS")
    ev = evaluate_workspace(m)
    q = ev.q[ev.reachable]
    travel = float((q.max(axis=0) - q.min(axis=0)).max())
    tight = design_problem(m.replace(design={**m.design, "constraints": {"max_travel": travel * 0.9}}))
    with pytest.raises(InputError, match="defaults") as err:
        optimize_design(tight, "local", maxiter=2)
    text = str(err.value)
    assert f"max_travel = {travel * 0.9:g} violated (travel {travel:.4g})" in text
    assert "--start" not in text and "unreachable sample" not in text


def test_global_without_a_feasible_design_names_the_constraint():
    """max_travel below any design's travel: the global method finds nothing feasible and says that
    a constraint can be the cause (with the value at the defaults), not only unreachable windows."""
    from redkin.errors import NoUsableDataError

    m = load_model("3-PRS-UPS")
    P = design_problem(m.replace(design={**m.design, "constraints": {"max_travel": 1e-6}}))
    with pytest.raises(NoUsableDataError, match="no feasible design") as err:
        optimize_design(P, "global", maxiter=1, popsize=1, polish=1)
    assert "max_travel = 1e-06 violated (travel" in str(err.value)


def test_max_lfni_constraint_distance_to_singularity():
    m = load_model("4-RRR")
    worst = float(np.max(evaluate_workspace(m).lfni))  # every sample of 4-RRR's box is reachable
    assert np.isfinite(worst)
    for limit, feasible in ((worst * 1.001, True), (worst * 0.999, False)):
        P = design_problem(m.replace(design={**m.design, "constraints": {"max_lfni": limit}}))
        _, report = P.evaluate(P.lambda0)
        assert report["max_lfni"] == pytest.approx(worst) and report["feasible"] is feasible
    with pytest.raises(ValueError, match="max_lfni"):
        m.replace(design={**m.design, "constraints": {"max_lfni": -1.0}})


def test_optimum_round_trips_through_a_model_file(tmp_path):
    P = design_problem(load_model("3-PRS-UPS"))
    x = np.array([1.1, 0.9])
    text = model_to_toml(P.model(x, name="opt"))
    again = model_from_toml(text)
    assert [again.design["variables"][n]["default"] for n in P.names] == pytest.approx(x.tolist())
    # the written file is the design x: its variables start there and mean the same geometry
    assert design_problem(again).gfni_values(x[None])[0] == pytest.approx(P.gfni_values(x[None])[0], rel=1e-12)
    y = np.array([1.2, 1.05])
    assert design_problem(again).gfni_values(y[None])[0] == pytest.approx(P.gfni_values(y[None])[0], rel=1e-12)
    assert load_model("A").design["family"] == "rpu-upr-2upu"  # provenance kept
    assert list(load_model("B").design["lambda"]) == [0.9, 0.6, 1.54, 0.4]


REDKIN = [sys.executable, "-c", "import sys; from redkin.cli import main; sys.exit(main(sys.argv[1:]))"]

BAD = [
    ({"lower": 2.0}, "design.variables.v"),
    ({"scale": []}, "scale = [paths] or offset"),
    ({"colour": 1}, "unknown field"),
    ({"scale": ["legs[9].platform[1]"]}, "index 9 outside 1..4"),
    ({"scale": ["legs[1].nothing"]}, "no field 'nothing'"),
    ({"scale": ["legs[1].platform[7]"]}, "does not name a number"),
]


@pytest.mark.parametrize("change, words", BAD)
def test_bad_design_tables_say_the_field(change, words):
    m = load_model("4-RRR")
    var = {"default": 1.0, "lower": 0.5, "upper": 1.5, "scale": ["legs[1].platform[1]"]} | change
    text = model_to_toml(m).replace("[design.constraints]", "[design.variables.v]\n" + "".join(
        f"{k} = {json.dumps(v)}\n" for k, v in var.items()) + "\n[design.constraints]")
    with pytest.raises(ModelFileError, match=words.replace("[", r"\[").replace(".", r"\.")):
        design_problem(model_from_toml(text))


def test_model_without_variables_is_refused():
    with pytest.raises(ValueError, match="no \\[design.variables\\]"):
        ModelDesignProblem(load_model("hexa8"), lambda x: None)


def test_cli_optimize_model(tmp_path):
    out = tmp_path / "o"
    r = subprocess.run([*REDKIN, "optimize", "4-RRR", "--maxiter", "10", "--out", str(out), "--json"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    payload = json.loads((out / "optimize.json").read_text())
    assert payload["gfni"] <= payload["start_gfni"]
    assert set(payload["variables"]) == {"base_radius", "elbow_radius", "platform_radius"}
    opt = load_model(str(out / "optimum.toml"))
    assert opt.design["variables"]["base_radius"]["default"] == pytest.approx(payload["variables"]["base_radius"])
    r = subprocess.run([*REDKIN, "optimize", "hexa8", "--out", str(tmp_path / "h")],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "no [design.variables]" in r.stderr and "Traceback" not in r.stderr
    for bad in (["--maxiter", "0"], ["--start", "1,1,1"]):
        r = subprocess.run([*REDKIN, "optimize", "4-RRR", *bad, "--out", str(tmp_path / "b")],
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and "Traceback" not in r.stderr and not (tmp_path / "b").exists(), r.stderr


def test_active_constraint_is_the_one_a_small_step_breaks():
    """4-RRR's optimum (base 0.7, platform 1.5 at their bounds) stops at elbow 1.1197 because a
    larger elbow radius leaves less than 90 % of the box reachable (evaluated independently here)."""
    m = load_model("4-RRR")
    P = design_problem(m)
    x = np.array([0.7, 1.119657097093389, 1.5])
    y = x + [0, 0.01 * (P.upper[1] - P.lower[1]), 0]
    assert evaluate_workspace(P.model(x)).reachable_fraction >= 0.9 > evaluate_workspace(P.model(y)).reachable_fraction
    active = P.active_constraints(x)
    assert len(active) == 1 and active[0].startswith("min_reachable") and "elbow_radius +" in active[0]
    assert P.active_constraints(P.lambda0) == []  # the start is well inside
    assert design_problem(m.replace(design={**m.design, "constraints": {}})).active_constraints(x) == []
