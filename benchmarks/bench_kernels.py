"""Compiled LFNI / GFNI kernels (issue 12) beside the plain batched NumPy path, measured in the same run.

Run:  python benchmarks/bench_kernels.py [--quick] [--threads N [N ...]]
Every figure is printed beside the NumPy reference path of redkin (the batched implementation the
kernels replace, REDKIN_BACKEND=numpy) measured in this run, with the ratio and the issue's goal:

  LFNI full output (E, EX/EY/EZ, argmin)        >= 15 M poses/s
  LFNI value only (GFNI, design search)         >= 50 M poses/s
  GFNI paper grid / dense grid (step 0.01)      <= 0.3 ms / <= 10 ms
  global optimisation (paper)                   <= 1 s
  peak memory, gfni B --step 0.0025 (7.3 M)     <= 400 MB   (subprocess, VmHWM: its peak RSS)
  peak memory, GFNI of a 10^9-pose grid         <= 2 GB     (the largest grid run here, and the projection)
  compile: cold (empty NUMBA_CACHE_DIR) and warm first call of `redkin gfni B`

The machine is shared: best of a few repeats; only the ratios within one run mean much.
--quick skips the global optimisation's NumPy baseline and the big-grid runs.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from _common import best_time, wall_times

from redkin import load_model
from redkin.analysis import fused
from redkin.analysis.indices import counterpart_subsets, local_indices
from redkin.kernels.tables import kernel_tables
from redkin.kernels import set_backend, set_threads
from redkin.kernels.backend import threads
from redkin.analysis.workspace import (PoseGrid, distance_lfni_values_T, gfni, gfni_stream_bytes, gfni_streaming, lfni_grid_T,
                              lfni_values_T)


def line(label, value, unit, baseline, goal=None, higher_is_better=True):
    ratio = value / baseline if higher_is_better else baseline / value
    text = f"{label:44s} {value:12.4g} {unit:9s} numpy {baseline:12.4g} {unit:9s} ratio {ratio:7.1f}x"
    if goal is not None:
        met = value >= goal if higher_is_better else value <= goal
        text += f"   goal {'>=' if higher_is_better else '<='} {goal:g}: {'met' if met else 'NOT met'}"
    print(text, flush=True)


def on(backend, fn):
    set_backend(backend)
    try:
        return fn()
    finally:
        set_backend(None)


def rates(model, N, rng):
    P = rng.uniform(model.workspace.lower, model.workspace.upper, size=(N, model.n))
    pT = np.ascontiguousarray(P.T)
    tables = kernel_tables(model.theta, counterpart_subsets(model.m, model.n))
    on("numba", lambda: (local_indices(model, P[:1000]), lfni_values_T(model, pT[:, :1000])))  # compile / load
    calls = on("numba", lambda: wall_times(lambda: local_indices(model, P), 9))
    full = N / calls.min()
    full_np = N / on("numpy", lambda: best_time(lambda: local_indices(model, P), 1))
    line(f"{model.name}: LFNI full output, {N:.0e} poses", full / 1e6, "M/s", full_np / 1e6, 15)
    print(f"{'':44s} the 9 calls (fresh outputs each): median {N / np.median(calls) / 1e6:.3g}, "
          f"slowest {N / calls.max() / 1e6:.3g} M/s", flush=True)
    if fused.fused_frames(model):  # where the time goes: the kernel alone, outputs allocated and touched before
        from redkin.core.linalg import SINGULAR_RTOL
        from redkin.kernels.lfni_zbg import zbg_indices_T
        from redkin.analysis.workspace import _distance_consts

        s = tables[-1].shape[0]
        outs = (np.zeros((N, s)), np.zeros((N, s, 3)), np.zeros(N), np.zeros(N, np.intp), np.zeros(N, np.int8))
        kernel = lambda: zbg_indices_T(pT[0], pT[1], pT[1], pT[2], pT[2], False, *_distance_consts(model), *tables,  # noqa: E731
                                       SINGULAR_RTOL, *outs)
        k = N / on("numba", lambda: best_time(kernel, 3))
        print(f"{'':44s} of which the kernel alone (outputs touched before): {k / 1e6:.3g} M/s", flush=True)
    value = N / on("numba", lambda: best_time(lambda: lfni_values_T(model, pT), 3))
    value_np = N / on("numpy", lambda: best_time(lambda: lfni_values_T(model, pT), 1))
    line(f"{model.name}: LFNI value only (exact), random poses", value / 1e6, "M/s", value_np / 1e6, 50)
    if model.is_explicit_distance and model.n == 3:
        A, B = model.platform_points[None], model.base_points[None]
        on("numba", lambda: distance_lfni_values_T(model, pT[:, :1000], A, B, tables, lean=True))
        lean = N / on("numba", lambda: best_time(lambda: distance_lfni_values_T(model, pT, A, B, tables, lean=True), 3))
        line(f"{model.name}: LFNI value only (lean), random poses", lean / 1e6, "M/s", value_np / 1e6, 50)
        grid = PoseGrid(model.workspace.lower, model.workspace.upper, [0.002, 0.01, 0.01])  # 0.6 M samples
        on("numba", lambda: lfni_grid_T(model, grid.axes))
        g = grid.size / on("numba", lambda: best_time(lambda: lfni_grid_T(model, grid.axes), 3))
        line(f"{model.name}: LFNI value, grid axes ({grid.size:.2g}; GFNI)", g / 1e6, "M/s", value_np / 1e6, 50)
    if model.name == "B":  # the design search: many designs on the paper grid, one call
        from redkin.design import DesignProblem

        problem = DesignProblem()
        lams = rng.uniform(problem.lower, problem.upper, size=(256, 4))
        samples = lams.shape[0] * problem.grid.size
        on("numba", lambda: problem.lfni_maps(lams[:2]))
        d = samples / on("numba", lambda: best_time(lambda: problem.lfni_maps(lams), 3))
        d_np = 16 * problem.grid.size / on("numpy", lambda: best_time(lambda: problem.lfni_maps(lams[:16]), 1))
        line(f"design search: 256 designs x {problem.grid.size} samples", d / 1e6, "M/s", d_np / 1e6, 50)


def gfni_times(model, step, goal_ms):
    grid = PoseGrid(model.workspace.lower, model.workspace.upper, [step] * model.n)
    on("numba", lambda: gfni_streaming(model, grid))
    fast = on("numba", lambda: best_time(lambda: gfni_streaming(model, grid), 7))
    slow = on("numpy", lambda: best_time(lambda: gfni(model, grid), 3))
    line(f"{model.name}: GFNI, step {step} ({grid.size} samples)", 1e3 * fast, "ms", 1e3 * slow, goal_ms, False)


def optimisation(quick):
    from redkin.design import DesignProblem, optimize_design

    problem = DesignProblem()
    run = lambda: optimize_design(problem, method="global", seed=0)  # noqa: E731
    on("numba", lambda: problem.gfni_values(problem.lambda0[None]))
    res = on("numba", run)
    fast = on("numba", lambda: best_time(run, 3))
    if quick:
        print(f"{'global optimisation (paper), seed 0':44s} {fast:12.4g} s   (numpy baseline skipped: --quick)  "
              f"lambda* {np.round(res.lam, 4).tolist()} GFNI {res.gfni:.6f}", flush=True)
        return
    t0 = time.perf_counter()
    ref = on("numpy", run)
    slow = time.perf_counter() - t0
    line("global optimisation (paper), seed 0", fast, "s", slow, 1.0, False)
    same = np.array_equal(res.lam, ref.lam) and res.gfni == ref.gfni
    print(f"{'':44s} lambda* {np.round(res.lam, 4).tolist()} GFNI {res.gfni:.6f}; the same optimum on both: {same}",
          flush=True)


PEAK = r"""
import json, time
from redkin.cli import main
from redkin.analysis.workspace import gfni, PoseGrid
from redkin import load_model
mode, model, step, backend = {mode!r}, {model!r}, {step!r}, {backend!r}
t0 = time.perf_counter()
if mode == "cli":
    import io, contextlib
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["--backend", backend, "gfni", model, "--step", str(step), "--json", "--max-memory", "16G"])
    value = json.loads(out.getvalue())["gfni"]
else:
    from redkin.kernels import set_backend
    set_backend(backend)
    m = load_model(model)
    res, _ = gfni(m, PoseGrid(m.workspace.lower, m.workspace.upper, [step] * m.n), max_memory="16G")
    value, code = res.value, 0
# VmHWM: this process's peak RSS (ru_maxrss would carry the parent's peak over fork and exec)
hwm = [int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM:")][0]
print(json.dumps({{"code": code, "gfni": value, "seconds": time.perf_counter() - t0, "maxrss_mb": hwm / 1024}}))
"""


def peak_run(mode, model, step, backend, env=None, tty=False):
    """Run PEAK in a subprocess; tty: its stderr on a pseudo-terminal (100 columns), as a user's
    terminal, to see the progress bar: 'bar' holds the number of bar updates and the last one."""
    argv = [sys.executable, "-c", PEAK.format(mode=mode, model=model, step=step, backend=backend)]
    env = env or os.environ.copy()
    if not tty:
        out = subprocess.run(argv, capture_output=True, text=True, env=env)
        if out.returncode != 0:
            raise RuntimeError(out.stderr[-2000:])
        return json.loads(out.stdout.strip().splitlines()[-1])
    import fcntl
    import pty
    import select
    import struct
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=slave, env=env, text=True)
    os.close(slave)
    seen = b""
    while True:  # drain the terminal until the child closes it
        ready, _, _ = select.select([master], [], [], 0.5)
        if ready:
            try:
                seen += os.read(master, 1 << 16)
            except OSError:  # EIO: the child is gone
                break
        elif proc.poll() is not None:
            break
    os.close(master)
    stdout = proc.stdout.read()
    if proc.wait() != 0:
        raise RuntimeError(seen[-2000:].decode(errors="replace"))
    result = json.loads(stdout.strip().splitlines()[-1])
    updates = [u.strip() for u in seen.decode(errors="replace").replace("\r", "\n").split("\n") if "|" in u]
    result["bar"] = f"{len(updates)} updates, last {updates[-1]!r}" if updates else "none"
    return result


def memory(quick):
    base = peak_run("cli", "B", 0.05, "numba")  # the interpreter, numpy, numba and the kernels: the floor
    print(f"{'floor: redkin gfni B (paper grid), RSS':44s} {base['maxrss_mb']:12.1f} MB", flush=True)
    fast = peak_run("cli", "B", 0.0025, "numba")
    ref = peak_run("map", "B", 0.0025, "numpy") if not quick else None
    if ref:
        line("peak RSS, gfni B --step 0.0025 (7.3 M)", fast["maxrss_mb"], "MB", ref["maxrss_mb"], 400, False)
        print(f"{'':44s} streamed {fast['seconds']:.1f} s, in-memory NumPy map {ref['seconds']:.1f} s; "
              f"GFNI {fast['gfni']!r} vs {ref['gfni']!r}", flush=True)
    else:
        print(f"{'peak RSS, gfni B --step 0.0025 (7.3 M)':44s} {fast['maxrss_mb']:12.1f} MB   {fast['seconds']:.1f} s", flush=True)
    B = load_model("B")
    for step in ((0.001,) if not quick else ()):
        big = peak_run("cli", "B", step, "numba")
        g = PoseGrid(B.workspace.lower, B.workspace.upper, [step] * 3)
        print(f"{f'peak RSS, gfni B --step {step} ({g.size / 1e6:.0f} M)':44s} {big['maxrss_mb']:12.1f} MB   "
              f"{big['seconds']:.1f} s ({g.size / big['seconds'] / 1e6:.2f} M poses/s)", flush=True)
    g9 = PoseGrid(B.workspace.lower, B.workspace.upper, [0.0004] * 3)  # 1751 x 1001 x 1001 = 1.75e9 samples
    est = gfni_stream_bytes(B, g9, g9.window_samples(B.workspace.window), False)
    print(f"{f'projection, gfni B --step 0.0004 ({g9.size / 1e9:.2f} G)':44s} {base['maxrss_mb'] + est / 2**20:12.1f} MB"
          f"   (floor + the streaming estimate {est / 2**20:.0f} MiB); goal <= 2048 MB", flush=True)
    if not quick:
        huge = peak_run("cli", "B", 0.0004, "numba", tty=True)
        print(f"{f'peak RSS, gfni B --step 0.0004 ({g9.size / 1e9:.2f} G)':44s} {huge['maxrss_mb']:12.1f} MB   "
              f"{huge['seconds']:.1f} s ({g9.size / huge['seconds'] / 1e6:.1f} M poses/s), GFNI {huge['gfni']!r}; "
              f"progress bar: {huge['bar']}   goal <= 2048 MB", flush=True)
    D = load_model("3-PRS-UPS")
    d_step = 0.01
    derived = peak_run("cli", "3-PRS-UPS", d_step, "numba")
    gd = PoseGrid(D.workspace.lower, D.workspace.upper, [d_step] * 3)
    print(f"{f'peak RSS, gfni 3-PRS-UPS --step {d_step} ({gd.size} samples)':44s} {derived['maxrss_mb']:12.1f} MB   "
          f"{derived['seconds']:.1f} s ({gd.size / derived['seconds'] / 1e6:.2f} M poses/s)", flush=True)


def compile_costs():
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        cold = peak_run("cli", "B", 0.05, "numba", env)
        warm = peak_run("cli", "B", 0.05, "numba", env)
        ref = peak_run("cli", "B", 0.05, "numpy", env)
    print(f"{'redkin gfni B: first run, empty cache':44s} {cold['seconds']:12.2f} s  (compiles the kernels it uses)")
    print(f"{'redkin gfni B: warm cache':44s} {warm['seconds']:12.2f} s  (loads them from the cache)")
    print(f"{'redkin gfni B --backend numpy':44s} {ref['seconds']:12.2f} s  (no kernel)", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the slow NumPy baselines and the big grids")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2],
                    help="worker threads of the compiled kernels, one run of the kernel figures each (default 1 2)")
    args = ap.parse_args()
    print(f"cpus {os.cpu_count()}, load average {os.getloadavg()[0]:.1f} (a loaded machine: compare the ratios)",
          flush=True)
    for count in args.threads:
        set_threads(count)
        print(f"-- threads {threads()}", flush=True)
        rng = np.random.default_rng(0)
        for name in ("B", "3-PRS-UPS"):
            rates(load_model(name), 1 << 20 if name == "B" else 1 << 16, rng)
        B = load_model("B")
        gfni_times(B, 0.05, 0.3)
        gfni_times(B, 0.01, 10)
    set_threads(None)
    optimisation(args.quick)
    compile_costs()
    memory(args.quick)


if __name__ == "__main__":
    main()
