"""Workspace export and model-file structure checks against explicit values (gaps found by
benchmarks/mutation.py)."""

import csv

import numpy as np
import pytest

from redkin.io import model_from_dict, model_to_dict, save_workspace
from redkin.analysis.workspace import PoseGrid, evaluate_workspace


def test_workspace_csv_rows_are_the_evaluation(A, tmp_path):
    """One row per grid sample: the pose, LFNI, reachable, reason, the best counterpart's legs 1-based
    ('' where none) and E of every counterpart under columns E_123, E_124, ... (legs 1-based)."""
    grid = PoseGrid([0.3, -0.05, -0.05], [0.6, 0.05, 0.05], [0.05] * 3)  # z = 0.3 m: unreachable samples
    wmap = evaluate_workspace(A, grid)
    path = save_workspace(wmap, tmp_path / "ws.csv")
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["p0", "p1", "p2", "lfni", "reachable", "reason", "best_legs", "E_123", "E_124", "E_134", "E_234"]
    body = rows[1:]
    pts = grid.points().reshape(-1, 3)
    ev = wmap.evaluation
    assert len(body) == len(pts) == 7 * 3 * 3
    for k, row in enumerate(body):
        np.testing.assert_allclose([float(x) for x in row[:3]], pts[k], atol=1e-9)
        assert float(row[3]) == pytest.approx(ev.lfni.flat[k], rel=1e-9) or (np.isinf(ev.lfni.flat[k]) and row[3] == "inf")
        assert row[4] == str(int(ev.reachable.flat[k])) and row[5] == str(int(ev.reason.flat[k]))
        best = ev.argmin.flat[k]
        assert row[6] == ("" if best < 0 else "".join(str(i + 1) for i in ev.subsets[best]))
        E = ev.E.reshape(-1, 4)[k]
        for x, e in zip(row[7:], E):
            assert (x == "inf" and np.isinf(e)) or float(x) == pytest.approx(e, rel=1e-9)
    assert any(r[4] == "0" for r in body) and any(r[4] == "1" for r in body)


@pytest.mark.parametrize("mutate, match", [
    (lambda d: d.update(legs=[]), "legs: expected one or more"),
    (lambda d: d.update(legs="chain"), "legs: expected one or more"),
    (lambda d: d["legs"][0].update(base_axes=["x"]), "base_axes"),
    (lambda d: d["legs"][0].update(base_axes=[{"frame": "base"}]), "base_axes"),
])
def test_model_structure_errors_name_the_field(A, mutate, match):
    doc = model_to_dict(A)
    mutate(doc)
    with pytest.raises(ValueError, match=match):
        model_from_dict(doc)
