"""LFNI full output of the chain models (issue 23, "every model first-class") beside the NumPy path, same run.

Run:  python benchmarks/bench_chain_kernels.py [--models M [M ...]] [--poses K] [--threads N [N ...]] [--repeat R]

For each model: ``redkin.local_indices(model, P)`` (E, EX/EY/EZ, LFNI, argmin, reason codes) at 2^K poses
uniform in the model's workspace box, on the compiled backend with 1 and 2 threads and on the NumPy
reference path (REDKIN_BACKEND=numpy) in this run: poses/s (best of R calls, wall),
CPU ns per pose (process CPU time over all threads, best call), the ratio to NumPy and the goal of
issue 23 (>= 5 M poses/s on 2 threads at 2^20 poses). Then the arithmetic per pose of the fused
kernel (kernels/lfni_chain.py; counted from its structure, the 3-PRS Newton's mean iterations measured)
and the fraction of the machine's bound it reaches (bound / measured cycles per pose on one thread, at
the clock read from /proc/cpuinfo). The bound is a throughput model, a lower bound on the cycles: every
operation vectorised on 4 lanes (AVX2) except libm's, whose bits the reference fixes: per element sqrt
2.2, div 1.3, other flops 0.25 cycles; libm sin/cos 40 and hypot 30 cycles, scalar; NumPy's SIMD
arctan2/arccos 5 cycles. The motion's Newton and the chain legs' closed forms run pose by pose in the
kernel, so their share of the bound is the further gain SIMD would bring there.

The machine is shared (two cores, other processes): wall rates on 2 threads reach 2x only when the
other core is idle; CPU ns per pose is the steadier figure.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import redkin
from redkin.kernels import set_backend, set_threads

GOAL = 5e6  # poses/s, full output, 2 threads, 2^20 poses (issue 23)
MODELS = ("tricept-4UPS", "3-PRS-UPS", "4-RRR", "delta-4", "orthoglide-3PRPaR", "3-RPR", "4-RPR", "xy-2RR", "xy-3RR")
CYCLES = {"sqrt": 2.2, "div": 1.3, "trig": 40.0, "hypot": 30.0, "simd": 5.0, "flop": 0.25}


def cpu_clock_hz() -> float:
    """The clock [Hz] /proc/cpuinfo reports (the first core), 2.5 GHz when it says none."""
    try:
        with open("/proc/cpuinfo") as f:
            for text in f:
                if text.startswith("cpu MHz"):
                    return float(text.split(":")[1]) * 1e6
    except OSError:
        pass
    return 2.5e9


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for text in f:
                if text.startswith("model name"):
                    return text.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown CPU"


def timed(fn, repeat: int) -> tuple[float, float]:
    """(best wall [s], CPU [s] of that call) over ``repeat`` calls."""
    best = (np.inf, np.inf)
    for _ in range(repeat):
        w, c = time.perf_counter(), time.process_time()
        fn()
        best = min(best, (time.perf_counter() - w, time.process_time() - c))
    return best


def operations(model, P) -> dict | None:
    """Counts per pose of the fused kernel's sqrt, div, trig (libm cos/sin), hypot, SIMD arctan2/arccos and
    other flops (adds, multiplies, fmas), from its structure; None where the kernel does not serve the model."""
    try:
        from redkin.analysis.fused import chain_plan
        from redkin.kernels.lfni_chain import ARM_PARALLELOGRAM, CENTRAL_UP, DISTANCE, PLANAR_RR, PRS3, RAIL_LINK, XY_PHI, XYZ
    except ImportError:  # the code before the fused kernel (or before its parallelogram arms)
        return None
    plan = chain_plan(model)
    if plan is None:
        return planar_operations(model)
    ops = dict.fromkeys(CYCLES, 0.0)
    motion = plan["motion"][0]
    if motion == CENTRAL_UP:
        ops["trig"] += 4
        ops["flop"] += 20
    elif motion == XY_PHI:
        ops["trig"] += 4  # cos, sin of phi: in the kernel and in the planar legs' arguments
    elif motion == PRS3:  # per Newton pass: cos, sin gamma, three hinge-plane rows, the adjugate solve
        it = float(np.mean(model.parameterisation.motion.solve_T(P.T[:, :4096]).iterations)) + 1.0
        ops["trig"] += 4 + 2 * it
        ops["div"] += 9 * it
        ops["flop"] += 170 * it + 80
    elif motion == XYZ:  # r = p, R = I: copies only
        pass
    kinds = plan["kind"]
    for i, k in enumerate(kinds):
        if k == DISTANCE:  # R A, d, q, w, a x w, the row (Eq. 14)
            ops["sqrt"] += 1
            ops["div"] += 3
            ops["flop"] += 70
        elif k == RAIL_LINK:
            ops["sqrt"] += 1
            ops["div"] += 3
            ops["flop"] += 65
        elif k == PLANAR_RR:  # arguments (hypot, cos_in), arctan2 + arccos, wrap, Rodrigues, the row
            ops["hypot"] += 1
            ops["simd"] += 2
            ops["div"] += 5
            ops["trig"] += 2
            ops["flop"] += 95
        elif k == ARM_PARALLELOGRAM:  # R A, w, the shoulder's equation (cos t, sin t or the slider), d, E_t, the
            # closure test, d x R A, the row, the stroke's arc test (no libm call: SIMD over the block)
            slider = plan["pa_f"][i, 0] != 0.0
            ops["sqrt"] += 1
            ops["div"] += 3 if slider else 5
            ops["flop"] += 117 if slider else 153
    subsets = redkin.analysis.indices.counterpart_subsets(model.m, model.n)
    m, s = len(kinds), len(subsets)
    pairs = len({p for i, j, k in subsets for p in ((j, k), (i, k), (i, j))})
    ops["sqrt"] += m + 4 * s  # row norms; E, EX, EY, EZ per counterpart
    ops["div"] += s  # 1 / |det|
    ops["flop"] += 30 + 2 * m * 3 + pairs * 27 + s * 24  # J_t, norms, pair crosses and J_t products, dets and sums
    return ops


def planar_operations(model) -> dict | None:
    """:func:`operations` of the x-y machines' kernel (kernels/lfni_planar.py), None where it does not serve the model."""
    try:
        from redkin.analysis.fused_planar import planar_plan
        from redkin.kernels.lfni_planar import ARM
    except ImportError:  # the code before the planar kernel
        return None
    plan = planar_plan(model)
    if plan is None:
        return None
    ops = dict.fromkeys(CYCLES, 0.0)
    reach = int(np.sum(plan["reach"][:, 9] < 0))  # an R-R-R chain that is no leg: its reach test of its own
    ops["sqrt"] += 3  # the arm's |c|, sin_in, the distal vector's norm
    ops["div"] += 8
    ops["hypot"] += reach
    ops["flop"] += 45 + 20 * reach
    for k in plan["kind"]:
        ops["simd"] += 1  # arctan2
        if k == ARM:  # c, |c|, wrap, the row
            ops["sqrt"] += 1
            ops["div"] += 2
            ops["flop"] += 40
        else:  # arguments (hypot, cos_in), arccos, wrap, Rodrigues, the row
            ops["hypot"] += 1
            ops["simd"] += 1
            ops["div"] += 3
            ops["trig"] += 2
            ops["flop"] += 70
    s = len(redkin.analysis.indices.counterpart_subsets(model.m, model.n))
    ops["sqrt"] += 6 * s  # row norms, E, EX, EY, EZ per counterpart
    ops["div"] += 4 * s  # the adjugate over det
    ops["flop"] += 20 + 30 * s  # J_t, det, the gains and their squares
    return ops


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", nargs="+", default=list(MODELS))
    ap.add_argument("--poses", type=int, default=20, help="log2 of the pose count (default 20)")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    N = 1 << args.poses
    hz = cpu_clock_hz()
    print(f"{cpu_name()}, {os.cpu_count()} CPUs, clock {hz / 1e9:.2f} GHz; N = 2^{args.poses} = {N} poses; "
          f"load average {os.getloadavg()[0]:.1f}", flush=True)
    rng = np.random.default_rng(0)
    for name in args.models:
        model = redkin.load_model(name)
        P = rng.uniform(model.workspace.lower, model.workspace.upper, size=(N, model.n))
        set_backend("numpy")
        w_np, c_np = timed(lambda: redkin.local_indices(model, P), 1)
        set_backend("numba")
        redkin.local_indices(model, P)  # load the kernels, touch the allocator
        for k in args.threads:
            set_threads(k)
            w, c = timed(lambda: redkin.local_indices(model, P), args.repeat)
            rate = N / w
            goal = f"   goal >= {GOAL / 1e6:g} M/s: {'met' if rate >= GOAL else 'NOT met'}" if k == 2 else ""
            print(f"{name:14s} {k} thread{'s' if k > 1 else ' '}  numba {rate / 1e6:7.2f} M/s  {c * 1e9 / N:6.0f} CPU-ns/pose"
                  f"   numpy {N / w_np / 1e6:6.2f} M/s {c_np * 1e9 / N:6.0f} CPU-ns/pose   ratio {w_np / w:6.1f}x{goal}",
                  flush=True)
        set_threads(None)
        ops = operations(model, P)
        if ops is not None:
            bound = sum(CYCLES[k] * v for k, v in ops.items())
            set_threads(1)
            w1, c1 = timed(lambda: redkin.local_indices(model, P), args.repeat)
            set_threads(None)
            cycles = c1 * hz / N
            text = ", ".join(f"{v:.0f} {k}" for k, v in ops.items() if v)
            print(f"{'':14s} per pose: {text}; bound {bound:.0f} cycles, measured {cycles:.0f} cycles/pose "
                  f"(1 thread): {bound / cycles:.0%} of the bound", flush=True)
    set_backend(None)


if __name__ == "__main__":
    main()
