"""Sweep speed (issue 13): designs per second for B on its paper grid (15 x 9 x 9 poses per design).

Run:  python benchmarks/bench_sweep.py [--designs 4096] [--large 100000] [--workers 2]
1. serial: objectives.evaluate_batch in this process, no Dask: design by design (batched=False, each design
   built by design.DesignVariables: the baseline) and batched (explore.batched: one kernel call a batch);
2. a LocalCluster of --workers processes (1 thread each): run_sweep into a zarr store, ratio to serial;
3. the scheduling overhead per batch, measured two ways: a no-op task round trip through the scheduler
   (client.map / gather of 400 no-op tasks), and the client's store write of one batch (write_batch);
   plus the sweep's own (wall x workers - sum of the per-design seconds the workers report) / batches;
4. a --large sweep (default 10^5 designs; 0 skips it): its wall time;
5. a projection for 64 and 1024 workers: rate(W) = min(W x r_worker, batch / (t_task + t_write)), r_worker
   the measured per-worker rate, t_task the scheduler round trip, t_write the single writer's cost per batch.
The machine is shared (2 cores, several agents): every figure is a ratio to a baseline of the same run.
"""

from __future__ import annotations

import argparse
import logging
import tempfile
import time
from pathlib import Path

import numpy as np


def noop(i):
    return i


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--designs", type=int, default=4096, help="designs of the serial and local-cluster runs")
    ap.add_argument("--large", type=int, default=100_000, help="designs of the large sweep (0: skip it)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes of the local cluster")
    ap.add_argument("--batch", type=int, default=256, help="designs per task / chunk of the serial and local runs")
    args = ap.parse_args()

    from distributed import Client, LocalCluster

    from redkin.explore import run_sweep
    from redkin.explore import store as st
    from redkin.explore.objectives import evaluate_batch, value_names
    from redkin.explore.samplers import sample_designs
    from redkin.design import design_problem
    from redkin.io import load_model

    B = load_model("B")
    problem = design_problem(B)
    objectives = ("gfni", "reach")
    names = value_names(objectives, problem.constraints)
    X = sample_designs("sobol", args.designs, problem.lower, problem.upper, 0)
    print(f"B: {len(problem.names)} design variables, grid {problem.grid.shape} = {problem.grid.size} poses per design; "
          f"{args.designs} Sobol designs, objectives {','.join(objectives)}; machine shared and loaded", flush=True)

    evaluate_batch("bench", B, X[:4], objectives, names)  # warm-up (imports, caches, compiled kernels)
    evaluate_batch("bench", B, X[:4], objectives, names, batched=False)
    t0 = time.perf_counter()
    Xn = X[:512]  # the baseline: design by design, each built by DesignVariables (512 designs at most)
    for lo in range(0, len(Xn), args.batch):
        evaluate_batch("bench", B, Xn[lo:lo + args.batch], objectives, names, batched=False)
    t_naive = time.perf_counter() - t0
    r_naive = len(Xn) / t_naive
    print(f"serial, design by design (baseline) {r_naive:10.1f} designs/s  ({t_naive:.2f} s, {len(Xn)} designs)", flush=True)
    t0 = time.perf_counter()
    for lo in range(0, len(X), args.batch):
        evaluate_batch("bench", B, X[lo:lo + args.batch], objectives, names)
    t_serial = time.perf_counter() - t0
    r_serial = len(X) / t_serial
    print(f"serial, batched (this process)      {r_serial:10.1f} designs/s  ({t_serial:.2f} s; "
          f"{r_serial / r_naive:.1f}x the baseline)", flush=True)

    tmp = Path(tempfile.mkdtemp(prefix="redkin-bench-sweep-"))
    t0 = time.perf_counter()
    cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True, dashboard_address=None,
                           scheduler_kwargs={"dashboard_address": ":0"}, silence_logs=logging.ERROR,
                           env={"REDKIN_THREADS": "1"})
    client = Client(cluster)
    t_start = time.perf_counter() - t0
    try:
        client.run(lambda: evaluate_batch("bench", B, X[:2], objectives, names))  # warm the workers
        res = run_sweep(B, tmp / "bench.zarr", designs=args.designs, objectives=objectives, scheduler=client,
                        batch=args.batch, progress=False)
        t_local = res.wall_seconds
        r_local = args.designs / t_local
        busy = float(np.nansum(res.seconds))
        r_worker = args.designs / busy
        print(f"local cluster, {args.workers} workers            {r_local:10.1f} designs/s  ({t_local:.2f} s; "
              f"{r_local / r_serial:.2f}x serial; cluster start {t_start:.1f} s, not counted)", flush=True)
        print(f"per-worker rate (sum of design times) {r_worker:10.1f} designs/s", flush=True)
        overhead = (t_local * args.workers - busy) / res.batches
        print(f"overhead per batch, from the sweep   {1e3 * overhead:10.1f} ms  ((wall x workers - busy) / "
              f"{res.batches} batches; includes store creation and idle tails)", flush=True)

        client.gather(client.map(noop, range(20), pure=False))
        t0 = time.perf_counter()
        client.gather(client.map(noop, range(400), pure=False))
        t_task = (time.perf_counter() - t0) / 400
        print(f"scheduler round trip per no-op task  {1e3 * t_task:10.2f} ms", flush=True)
        t_write = {}
        for size in (64, 1024):  # the single writer's cost per batch, on synthetic results of that size
            D = 8 * size
            lock = st.create_store(tmp / f"write{size}.zarr", {"bench": size}, np.zeros((D, 4)), size, names, 3)
            group = st.open_store(tmp / f"write{size}.zarr", "r+")
            one = {"values": np.random.default_rng(0).random((size, len(names))), "lower": np.zeros((size, 3)),
                   "upper": np.ones((size, 3)), "status": np.zeros(size, np.int8), "reason": np.full(size, "", object),
                   "seconds": np.full(size, 0.01)}
            t0 = time.perf_counter()
            for b in range(8):
                st.write_batch(group, b, one, 1)
            t_write[size] = (time.perf_counter() - t0) / 8
            st.release_lock(lock)
            print(f"store write per batch of {size:5d}       {1e3 * t_write[size]:10.2f} ms  (client, 8 arrays)", flush=True)

        if args.large:
            t0 = time.perf_counter()
            big = run_sweep(B, tmp / "large.zarr", designs=args.large, objectives=objectives, scheduler=client,
                            progress=True)  # the default batch (1024 designs for 10^5: sweep.DEFAULT_MAX_BATCH_BATCHED)
            t_big = time.perf_counter() - t0
            c = big.counts()
            print(f"large sweep: {args.large} designs in {t_big:.1f} s = {t_big / 60:.1f} min "
                  f"({args.large / t_big:.1f} designs/s; target 10^5 in <= 10 min: "
                  f"{'met' if args.large >= 100_000 and t_big <= 600 else 'not shown' if args.large < 100_000 else 'NOT met'}); "
                  f"{c['ok']} ok, {c['infeasible']} infeasible, {c['failed']} failed", flush=True)
    finally:
        client.close()
        cluster.close()
    for size in (64, 1024):
        cap = size / (t_task + t_write[size])
        for W in (64, 1024):
            rate = min(W * r_worker, cap)
            print(f"projection {W:5d} workers, batch {size:5d}: min({W} x {r_worker:.1f}, {size} / ({1e3 * t_task:.2f} + "
                  f"{1e3 * t_write[size]:.2f}) ms) = {rate:9.0f} designs/s; 10^6 designs in {1e6 / rate / 60:7.1f} min"
                  + ("  <- the single writer + scheduler" if rate == cap else "  <- the workers"), flush=True)


if __name__ == "__main__":
    main()
