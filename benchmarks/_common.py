"""Shared helpers of the benchmark scripts: timing, reporting and the naive per-pose baselines."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np


def run_in_tree(code: str, src: str, *args) -> dict:
    """The JSON on the last stdout line of ``python -c code args`` run on the source tree ``src`` (its
    PYTHONPATH): one side of a tree-against-tree benchmark (``--baseline OTHER/src``)."""
    env = dict(os.environ, PYTHONPATH=src)
    out = subprocess.run([sys.executable, "-c", code, *map(str, args)], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def wall_times(fn, repeat: int = 5) -> np.ndarray:
    """Wall times [s] (repeat,) of ``repeat`` calls, each result dropped before the next call."""
    out = np.empty(repeat)
    for k in range(repeat):
        t0 = time.perf_counter()
        fn()
        out[k] = time.perf_counter() - t0
    return out


def best_time(fn, repeat: int = 5) -> float:
    """Best wall time [s] of ``repeat`` calls (the machine is shared; the minimum is the least noisy)."""
    return float(wall_times(fn, repeat).min())


def report(label, count, fast, naive, naive_count, target=None, unit="poses/s"):
    """Print one line: redkin's rate, the naive rate measured in the same run, their ratio, the target."""
    fast_rate, naive_rate = count / fast, naive_count / naive
    line = (
        f"{label:30s} redkin {fast_rate:12,.0f} {unit}   naive {naive_rate:10,.0f} {unit}"
        f"   ratio {fast_rate / naive_rate:7.1f}x"
    )
    if target is not None:
        line += f"   target >= {target:,.0f}: {'met' if fast_rate >= target else 'NOT met'}"
    print(line, flush=True)
    return fast_rate


def skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def naive_state(model, p):
    """One pose in plain NumPy, straight from Eqs. (5)-(16): q (m,), J_b (m, n), TCP (3,), J_t (3, n)."""
    r, R, J_r, J_w = model.parameterisation.frames(p)
    q, rows = [], []
    for A_i, B_i in zip(model.platform_points, model.base_points):
        a = R @ A_i
        d = r + a - B_i
        q.append(np.linalg.norm(d))
        rows.append(d / q[-1] @ (J_r - skew(a) @ J_w))  # Eq. (14)
    t = R @ model.tool
    return np.array(q), np.array(rows), r + t, J_r - skew(t) @ J_w


def naive_lfni(model, p, subsets):
    """LFNI of one pose with a Python loop over the counterparts (np.linalg.inv each)."""
    _, J_b, _, J_t = naive_state(model, p)
    best = np.inf
    for legs in subsets:
        J_be = J_b[list(legs)]
        if abs(np.linalg.det(J_be)) < 1e-12:
            continue
        best = min(best, np.linalg.norm(J_t @ np.linalg.inv(J_be), "fro"))
    return best


def naive_fk(model, q, legs, start, tol=1e-12, max_iter=30):
    """Newton on one pose with np.linalg.solve: the per-pose reference of the batched solver."""
    p = np.array(start, dtype=float)
    for _ in range(max_iter):
        qp, J_b, _, _ = naive_state(model, p)
        res = qp[list(legs)] - q
        if np.max(np.abs(res)) <= tol:
            return p, True
        p = p - np.linalg.solve(J_b[list(legs)], res)
    return p, False
