"""Result files: plain JSON types of numpy results, and a workspace map as ``.npz`` (arrays on the grid)
or ``.csv`` (one row per sample), written atomically."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..outputs import atomic_file, check_file


def jsonable(x):
    """Plain JSON types from numpy results: arrays -> lists, numpy scalars -> Python, and +-inf /
    NaN (unreachable, singular) -> None, since JSON has no infinity."""
    if isinstance(x, dict):
        return {k: jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (np.integer, int)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        return float(x) if np.isfinite(x) else None
    return x


WORKSPACE_SUFFIXES = (".npz", ".csv")


def save_workspace(wmap, path: str | Path, overwrite: bool = True, option: str = "--out", coordinates=None) -> Path:
    """Write a WorkspaceMap: ``.npz`` (arrays on the grid) or ``.csv`` (one row per sample, the
    pose columns named ``coordinates``, e.g. the model's ``z, beta, gamma``; default p0, p1, ...),
    atomically (a temporary file beside ``path``, renamed into place when complete)."""
    path = check_file(path, option, WORKSPACE_SUFFIXES, overwrite)
    with atomic_file(path, option, WORKSPACE_SUFFIXES, overwrite) as tmp:
        _write_workspace(wmap, tmp, coordinates)
    return path


def _write_workspace(wmap, path: Path, coordinates=None) -> None:
    pts = wmap.grid.points().reshape(-1, wmap.grid.n)
    ev = wmap.evaluation
    s = len(ev.subsets)
    suffix = path.suffix.lower()
    if suffix == ".npz":
        with open(path, "wb") as f:  # a file object: savez would append ".npz" to a name ending in ".NPZ"
            np.savez_compressed(
                f, points=wmap.grid.points(), lfni=ev.lfni, E=ev.E, E_dir=ev.E_dir, argmin=ev.argmin,
                reachable=ev.reachable, reason=ev.reason, stroke_violated=ev.stroke_violated, q=ev.q,
                subsets=np.array(ev.subsets) + 1, lower=wmap.grid.lower, upper=wmap.grid.upper, step=wmap.grid.step,
            )
    elif suffix == ".csv":
        names = list(coordinates) if coordinates is not None else [f"p{k}" for k in range(wmap.grid.n)]
        E = ev.E.reshape(-1, s)
        header = names + ["lfni", "reachable", "reason", "best_legs"] + [
            "E_" + "".join(str(i + 1) for i in legs) for legs in ev.subsets
        ]
        legs = np.array(["".join(str(i + 1) for i in sub) for sub in ev.subsets] + [""])
        rows = [header]
        for k in range(pts.shape[0]):
            rows.append(
                [f"{x:.10g}" for x in pts[k]]
                + [f"{ev.lfni.flat[k]:.10g}", str(int(ev.reachable.flat[k])), str(int(ev.reason.flat[k])), legs[ev.argmin.flat[k]]]
                + [f"{x:.10g}" for x in E[k]]
            )
        path.write_text("\n".join(",".join(r) for r in rows) + "\n", encoding="utf-8")
    else:  # pragma: no cover - check_file accepted only WORKSPACE_SUFFIXES
        raise ValueError(f"--out: expected a .npz or .csv file name, got {str(path)!r}")
