"""The command line, end to end through main()."""

import json

import numpy as np
import pytest

from redkin.cli import main
from redkin.indices import local_indices


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_lfni_json(capsys, B):
    code, out, _ = run(capsys, "lfni", "B", "--pose", "0.6,0.02,-0.15", "--json")
    assert code == 0
    doc = json.loads(out)
    li = local_indices(B, [0.6, 0.02, -0.15])
    assert doc["lfni"] == pytest.approx(li.lfni)
    assert doc["argmin"] == [i + 1 for i in li.subsets[li.argmin]]
    assert [e["legs"] for e in doc["E"]] == [[1, 2, 3], [1, 2, 4], [1, 3, 4], [2, 3, 4]]
    assert [e["value"] for e in doc["E"]] == pytest.approx(li.E.tolist())


def test_info_reports_three_dof(capsys):
    code, out, _ = run(capsys, "info", "A", "--json")
    assert code == 0 and json.loads(out)["mobility"]["dof"] == 3
    code, out, _ = run(capsys, "info", "B")
    assert "3 DOF" in out and "480.0 .. 800.0" in out


def test_ik_then_fk(capsys):
    code, out, _ = run(capsys, "ik", "A", "--pose", "0.62,0.04,-0.11", "--json")
    q = json.loads(out)["q_m"]
    lengths = ",".join(repr(x) for x in q[1:])
    code, out, _ = run(capsys, "fk", "A", "--lengths", lengths, "--legs", "2,3,4", "--json")
    doc = json.loads(out)
    assert code == 0 and doc["success"]
    np.testing.assert_allclose(doc["pose"], [0.62, 0.04, -0.11], atol=1e-10)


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


def test_gfni_json(capsys):
    code, out, _ = run(capsys, "gfni", "B", "--json")
    doc = json.loads(out)
    assert code == 0 and abs(doc["gfni"] / 1.4103 - 1) < 0.01
    assert doc["window"] == {"lower": [0.55, -0.05, -0.2], "upper": [0.65, 0.05, -0.1]}
    assert doc["ties"][0] == doc["window"] and len(doc["ties"]) == 2


def test_gfni_unreachable_is_null(capsys, tmp_path, A):
    from redkin.io import save_model
    from redkin.model import Leg

    legs = tuple(Leg(l.name, l.joints, l.base_point, l.platform_point, [0.01, 0.02], l.base_axes, l.platform_axes, l.label) for l in A.legs)
    path = save_model(A.replace(legs=legs, name="short"), tmp_path / "short.toml")
    code, out, _ = run(capsys, "gfni", str(path), "--json")
    assert code == 0 and json.loads(out)["gfni"] is None and json.loads(out)["window"] is None
    code, out, _ = run(capsys, "gfni", str(path))
    assert "inf" in out


def test_workspace_writes_grid(capsys, tmp_path):
    code, out, _ = run(capsys, "workspace", "A", "--out", str(tmp_path / "a.npz"), "--json")
    doc = json.loads(out)
    data = np.load(tmp_path / "a.npz")
    assert data["lfni"].shape == (15, 9, 9)
    assert doc["reachable_fraction"] == pytest.approx(data["reachable"].mean())
    code, out, _ = run(capsys, "workspace", "A", "--out", str(tmp_path / "a.csv"))
    assert (tmp_path / "a.csv").read_text().count("\n") == 15 * 9 * 9 + 1


def test_optimize_json_and_model_file(capsys, tmp_path):
    code, out, _ = run(capsys, "optimize", "--out", str(tmp_path), "--json")
    doc = json.loads(out)
    assert code == 0
    assert {"lambda", "gfni", "window", "evaluations", "seconds"} <= set(doc)
    assert doc["gfni"] <= doc["paper_lambda_gfni"] + 1e-12
    from redkin.io import load_model

    model = load_model(tmp_path / "optimum.toml")
    from redkin.workspace import gfni

    assert gfni(model)[0].value == pytest.approx(doc["gfni"], rel=1e-12)
    assert (tmp_path / "convergence.png").stat().st_size > 1000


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


def test_simulate_workspace_json(capsys, tmp_path):
    code, out, _ = run(capsys, "simulate", "workspace", "B", "--poses", "200", "--draws", "20", "--seed", "3",
                       "--json", "--out", str(tmp_path))
    doc = json.loads(out)
    assert code == 0 and doc["failed_solves"] == 0 and doc["seed"] == 3
    for key in ("summary", "samples"):
        assert set(doc[key]) == {"min", "mean", "max"}
        assert set(doc[key]["mean"]) == {"x_um", "y_um", "z_um", "length_um"}
    assert doc["window"]["lower"] == [0.55, -0.05, -0.2]  # default: the GFNI-optimal window
    assert (tmp_path / "error_histograms.png").exists() and (tmp_path / "workspace_errors_1.md").exists()


def test_simulate_trajectory_json(capsys):
    code, out, _ = run(capsys, "simulate", "trajectory", "A", "--runs", "3", "--window", "paper", "--json")
    doc = json.loads(out)
    assert code == 0
    assert [r["strategy"] for r in doc["rows"]] == ["chain 1", "chain 2", "chain 3", "chain 4",
                                                   "argmin E", "argmin EX", "argmin EY", "argmin EZ"]
    assert {"rms_x_um", "rms_y_um", "rms_z_um", "mean_length_um", "rms_length_um"} <= set(doc["rows"][0])
    assert doc["window"]["lower"] == [0.5, -0.1, -0.15]


def test_control_mode_json(capsys):
    code, out, _ = run(capsys, "control-mode", "A", "--json")
    doc = json.loads(out)
    assert code == 0 and set(doc["criteria"]) == {"E", "EX", "EY", "EZ"}
    assert doc["criteria"]["E"]["recommended"]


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
    doc = json.loads(out)
    assert code == 0 and doc["lfni"] is None and doc["argmin"] is None
