"""LFNI full output of the general models (issue 23): numba on 1 and 2 threads beside the NumPy path.

Run:  python benchmarks/bench_general_kernels.py [--poses LOG2] [--numpy-poses LOG2] [MODEL ...]
      (default: 2^20 poses for numba, 2^16 for the NumPy path; 6-UPS+1 hexa8)

Per model: ``redkin.local_indices(load_model(name), P)``, P uniform in model.workspace.lower/upper
(seed 0), best of ``--repeat`` calls: poses/s wall and poses per CPU-second (process time: the
machine is shared, so CPU time is the steadier figure), then the ratio to the NumPy path measured in
the same run (its rate per pose; a smaller N, as that path is slow). Goals: 6-UPS+1 >= 1 M poses/s on 2
threads at 2^20, delta-4 and orthoglide-3PRPaR >= 5 M poses/s (their arms have a closed form and run in the
fused chain kernel: benchmarks/bench_chain_kernels.py measures them with its arithmetic counts; they may
still be named here).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import redkin
from redkin.kernels import set_backend, set_threads

GOALS = {"6-UPS+1": 1e6, "delta-4": 5e6, "orthoglide-3PRPaR": 5e6}


def timed(fn, repeat: int) -> tuple[float, float]:
    """(best wall [s], CPU time of that call [s]) of ``repeat`` calls."""
    best = (np.inf, np.inf)
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        best = min(best, (wall, cpu))
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs="*", default=["6-UPS+1", "hexa8"])
    ap.add_argument("--poses", type=int, default=20, help="log2 of the poses of the numba runs (default 20)")
    ap.add_argument("--numpy-poses", type=int, default=16, help="log2 of the poses of the NumPy runs (default 16)")
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    for name in args.models:
        model = redkin.load_model(name)
        rng = np.random.default_rng(0)
        P = rng.uniform(model.workspace.lower, model.workspace.upper, size=(1 << args.poses, model.n))
        Pn = P[: 1 << args.numpy_poses]
        set_backend("numpy")
        wall, cpu = timed(lambda: redkin.local_indices(model, Pn), 1)
        ref = len(Pn) / wall
        print(f"{name:10s} numpy          N=2^{args.numpy_poses}: {ref / 1e6:7.3f} M poses/s  "
              f"{len(Pn) / cpu / 1e6:7.3f} M poses/CPU-s", flush=True)
        set_backend("numba")
        for threads in (1, 2):
            set_threads(threads)
            redkin.local_indices(model, P[: 1 << 16])  # load / compile outside the timing
            wall, cpu = timed(lambda: redkin.local_indices(model, P), args.repeat)
            rate = len(P) / wall
            goal = GOALS.get(name)
            note = f"  goal >= {goal / 1e6:g} M/s: {'met' if rate >= goal else 'NOT met'}" if goal and threads == 2 else ""
            print(f"{name:10s} numba {threads} thread{'s' if threads > 1 else ' '} N=2^{args.poses}: {rate / 1e6:7.3f} M poses/s  "
                  f"{len(P) / cpu / 1e6:7.3f} M poses/CPU-s  {rate / ref:6.1f}x numpy{note}", flush=True)
        set_threads(None)
        set_backend(None)


if __name__ == "__main__":
    main()
