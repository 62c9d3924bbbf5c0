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
