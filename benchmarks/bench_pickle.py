"""Pickle round trip of a model (issue 21): what every Dask or process-pool worker pays to receive one.

Run:  python benchmarks/bench_pickle.py [--repeat 15] [--models 3-PRS-UPS B ...]

Per model: ``pickle.dumps`` then ``pickle.loads`` (protocol 5, the default of ``multiprocessing``
and Dask), timed separately and together, as process CPU time (``time.process_time``) and wall time
(``time.perf_counter``); the median of ``--repeat`` round trips after one warm-up (the machine is
shared: the median is robust to a neighbour's burst). Also printed: the pickle's size and the time
to build the model from its file (``load_model``), the cost a round trip is compared with.
"""

from __future__ import annotations

import argparse
import pickle
import time

import numpy as np

from redkin import load_model


def timed(fn) -> tuple[float, float]:
    """(CPU [s], wall [s]) of one call of ``fn``."""
    c0, w0 = time.process_time(), time.perf_counter()
    fn()
    return time.process_time() - c0, time.perf_counter() - w0


def measure(model, repeat: int) -> dict:
    """Medians [s] of dumps, loads and the round trip (CPU and wall) over ``repeat`` runs, and the size [B]."""
    blob = pickle.dumps(model, protocol=5)
    pickle.loads(blob)  # warm-up: imports, numba dispatchers, caches
    rows = {"dumps": [], "loads": [], "round trip": []}
    for _ in range(repeat):
        held = {}
        cd, wd = timed(lambda: held.setdefault("b", pickle.dumps(model, protocol=5)))
        cl, wl = timed(lambda: pickle.loads(held["b"]))
        rows["dumps"].append((cd, wd))
        rows["loads"].append((cl, wl))
        rows["round trip"].append((cd + cl, wd + wl))
    out = {k: np.median(np.array(v), axis=0) for k, v in rows.items()}
    out["bytes"] = len(blob)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--models", nargs="+", default=["3-PRS-UPS", "B"])
    args = ap.parse_args()
    print(f"pickle round trip (protocol 5), median of {args.repeat}; CPU / wall [ms]")
    for name in args.models:
        build = [timed(lambda: load_model(name)) for _ in range(max(3, args.repeat // 3))]
        bc, bw = np.median(np.array(build), axis=0)
        res = measure(load_model(name), args.repeat)
        parts = "   ".join(f"{k} {res[k][0] * 1e3:8.3f} / {res[k][1] * 1e3:8.3f}" for k in ("dumps", "loads", "round trip"))
        print(f"{name:12s} {parts}   size {res['bytes']:7,d} B   load_model {bc * 1e3:8.2f} / {bw * 1e3:8.2f}", flush=True)


if __name__ == "__main__":
    main()
