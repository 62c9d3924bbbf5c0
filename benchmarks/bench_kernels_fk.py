"""Compiled FK / Monte Carlo / derived-motion kernels against the NumPy reference (issue 12 goals).

Run:  python benchmarks/bench_kernels_fk.py [--solves 200000] [--cold] [--fk [MODEL ...]]

Every figure is measured beside the plain batched NumPy implementation (today's code, REDKIN_BACKEND=numpy)
in the same run, and printed with the ratio; both give the same results (tests/test_kernels_fk.py).
1. FK solves/s of B (legs 2, 3, 4, lengths of random poses of the paper window + 0.1 mm) and of chain
   models (6-UPS: x-y-z-Rx-Ry-Rz, 6 UPS legs; 3-PRS-UPS: the derived motion, each of its four counterparts, its
   outer Newton compiled in lockstep: kernels.motion.newton_prs3), one thread and every thread, with the CPU
   time per solve (goal >= 10 M/s on B, >= 2 M/s on 2 threads for each 3-PRS-UPS counterpart); ``--fk``
   runs this figure alone (for runs paired against another worktree: it uses only the public API);
2. 10^6 exact FK Monte Carlo: simulate_workspace(B, paper window, 10^4 poses x 100 draws) (goal <= 0.3 s);
3. derived-motion poses/s: DerivedMotion.solve_T of 3-PRS-UPS and 3-PRS (hinge-plane Newton) on the
   docs/reference-machines.md box, and the model-level state kinematics.general_state_T of 3-PRS-UPS;
4. compile time: cold (``--cold``: a fresh NUMBA_CACHE_DIR in a subprocess) and warm (cache loaded);
0. first, B's FK kernel alone (the lockstep Newton, static and dynamic prange schedule) beside the per-pose
   scalar Newton of round 4, the vector instructions the lockstep compiled to (inspect_asm), and a roofline:
   the solve's trig alone (scalar sincos calls: 4 trig per pass) and its sqrt/div alone in SIMD (3 sqrt and
   9 div per decision pass and per step pass), as many passes as the solves take: the bound of the exact
   algebra on this machine in the same run.
The machine is shared (2 cores, other jobs running): read the ratios, not the absolute rates.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
from numba import njit, prange

from _common import best_time
from redkin import load_model
from redkin.kernels import set_backend, set_threads, threads
from redkin.kernels.fk_zbg import newton_zbg3
from redkin.analysis.forward import forward_kinematics
from redkin.analysis.kinematics import general_state_T, inverse_kinematics
from redkin.analysis.monte_carlo import simulate_workspace


def line(label, unit, count, t_fast, t_ref, goal=None, cpu_us=None):
    """One figure: the compiled rate, the NumPy path's of the same run, the ratio, the compiled CPU time per item
    [us] (every thread) when given, and the goal (a rate) met or not."""
    verdict = "" if goal is None else f"(goal >= {goal / 1e6:g} M: {'met' if count / t_fast >= goal else 'NOT met'})"
    cpu = "" if cpu_us is None else f"cpu {cpu_us:6.3f} us   "
    print(f"{label:44s} compiled {count / t_fast:14,.0f} {unit}   numpy {count / t_ref:12,.0f} {unit}   "
          f"ratio {t_ref / t_fast:6.1f}x   {cpu}{verdict}", flush=True)


REPEAT = 5  #: best of this many calls per figure (--repeat)


def timed(backend, fn, repeat=None, thread_count=None):
    set_backend(backend)
    set_threads(thread_count)
    fn()  # warm (loads or compiles the kernels)
    return best_time(fn, REPEAT if repeat is None else repeat)


@njit(parallel=True, error_model="numpy", cache=True)
def _roofline_trig(x, passes):
    """The trig of the B solve alone, in the lockstep's form (a loop over 128 lanes): per solve ``passes``
    passes of cos/sin of two angles (LLVM pairs them into two sincos calls; without a vector math library
    they stay scalar calls), each pass depending on the last. (N,) out."""
    N = x.shape[0]
    out = np.empty(N)
    for b in prange((N + 127) // 128):
        be, ga = np.empty(128), np.empty(128)
        for s in range(128):
            be[s] = x[min(N - 1, b * 128 + s)]
            ga[s] = 0.5 * be[s]
        for _ in range(passes):
            for s in range(128):
                cb, sb, cg, sg = math.cos(be[s]), math.sin(be[s]), math.cos(ga[s]), math.sin(ga[s])
                be[s], ga[s] = be[s] + 1e-9 * (cb + sb), ga[s] + 1e-9 * (cg + sg)
        for s in range(128):
            if b * 128 + s < N:
                out[b * 128 + s] = be[s] + ga[s]
    return out


@njit(parallel=True, error_model="numpy", cache=True)
def _roofline_simd(x, units):
    """The square roots and divisions of the B solve alone, in the lockstep's form (a straight-line loop over
    128 lanes, SIMD): per solve ``units`` times 3 sqrt and 9 divisions (a decision pass of
    kernels.fk_zbg._zbg3_lockstep is one unit, a step pass another), each depending on the last. (N,) out."""
    N = x.shape[0]
    out = np.empty(N)
    for b in prange((N + 127) // 128):
        z = np.empty(128)
        for s in range(128):
            z[s] = x[min(N - 1, b * 128 + s)]
        for _ in range(units):
            for s in range(128):
                v = z[s]
                q0, q1, q2 = math.sqrt(1.0 + v), math.sqrt(2.0 + v), math.sqrt(3.0 + v)
                w = (1.0 / q0 + 2.0 / q0 + 3.0 / q0) + (1.0 / q1 + 2.0 / q1 + 3.0 / q1) + (1.0 / q2 + 2.0 / q2 + 3.0 / q2)
                z[s] = v + 1e-9 * w
        for s in range(128):
            if b * 128 + s < N:
                out[b * 128 + s] = z[s]
    return out


def roofline_figures(N, passes):
    """The bound of exact-algebra B FK on this machine (same run): the solve's trig (scalar sincos calls) and
    its sqrt/div (SIMD, as the lockstep runs them: ``passes`` decision passes and passes - 1 step passes),
    each alone; the bound is the rate of their sum."""
    import numba

    x = np.random.default_rng(1).uniform(0.5, 1.0, N)
    units = 2 * passes - 1
    for th in sorted({1, threads()}):
        numba.set_num_threads(th)
        _roofline_trig(x, passes)
        _roofline_simd(x, units)
        t_trig = best_time(lambda: _roofline_trig(x, passes), REPEAT)
        t_simd = best_time(lambda: _roofline_simd(x, units), REPEAT)
        print(f"{'roofline, ' + str(th) + ' thr: trig | sqrt+div | both':44s} {N / t_trig:14,.0f} | {N / t_simd:12,.0f} | "
              f"{N / (t_trig + t_simd):12,.0f} solves/s ({passes} x 4 trig, {units} x (3 sqrt, 9 div))", flush=True)


def vectorised():
    """Which vector instructions the lockstep Newton compiled to (numba's inspect_asm of the FK kernel)."""
    import re

    from redkin.kernels import fk_zbg

    W, A = np.zeros(fk_zbg.ROWS * fk_zbg.LANES), np.zeros((3, 3))
    fresh = njit(error_model="numpy")(fk_zbg._zbg3_lockstep.py_func)  # numba does not inspect cached code: compile a copy
    fresh(W, A, A.copy(), 1e-12, 30, 1e-10, 0)
    asm = "".join(fresh.inspect_asm().values())
    count = {k: len(re.findall(k, asm)) for k in (r"vsqrtpd\s+%ymm", r"vsqrtpd\s+%zmm", r"vdivpd\s+%ymm", r"vdivpd\s+%zmm",
                                                  r"vsqrtsd", r"vdivsd", r"sincos")}
    print("lockstep asm: " + ", ".join(f"{k.replace(chr(92) + 's+', ' ')} {v}" for k, v in count.items()), flush=True)


@njit(parallel=True, error_model="numpy", cache=True)
def _scalar_fk(A, B, target, P, tol, max_iter, bound, rtol):
    """The per-pose scalar Newton (kernels.fk_zbg.newton_zbg3, round 4's kernel) over the batch: the lockstep's
    baseline in the same run. Returns the iterations (N,)."""
    N = P.shape[0]
    it = np.empty(N, np.int32)
    for s in prange(N):
        st, it[s], rs, P[s, 0], P[s, 1], P[s, 2] = newton_zbg3(A, B, target[s, 0], target[s, 1], target[s, 2], P[s, 0], P[s, 1],
                                                                P[s, 2], tol, max_iter, bound[s], False, rtol)
    return it


def fk_kernel_figures(N):
    """B FK: the kernel alone (kernels.fk.newton_distance, the lockstep Newton) beside the per-pose scalar
    Newton of round 4 (same run), 1 and 2 threads, numba's static schedule and a dynamic one (4 blocks)."""
    import numba

    from redkin.core.linalg import SINGULAR_RTOL
    from redkin.kernels import fk
    from redkin.analysis.forward import DIVERGE_FACTOR, compiled_fk_plan, divergence_size

    B = load_model("B")
    rng = np.random.default_rng(0)
    P = rng.uniform(*B.windows["paper"], size=(N, 3))
    q = inverse_kinematics(B, P)[0][:, 1:] + rng.uniform(-1e-4, 1e-4, (N, 3))
    set_backend("numba")
    code, A, Bp, zr, zw = compiled_fk_plan(B, (1, 2, 3))
    size, absolute = divergence_size(B, (1, 2, 3))
    impossible = np.zeros(N, bool)
    bound = DIVERGE_FACTOR * (size + q.max(axis=1))
    kernel = lambda: fk.newton_distance(code, A, Bp, zr, zw, q, P.copy(), 1e-12, 30, False, size, absolute, DIVERGE_FACTOR, impossible, SINGULAR_RTOL)  # noqa: E731
    scalar = lambda: _scalar_fk(A, Bp, q, P.copy(), 1e-12, 30, bound, SINGULAR_RTOL)  # noqa: E731
    st, it, _ = kernel()
    assert np.array_equal(it, scalar())
    passes = float(np.mean(it)) + 1.0
    print(f"B FK: {passes:.2f} Newton passes per solve (mean iterations + 1), {np.mean(st == 0):.4f} converged; "
          f"memory traffic ~{(8 * 3 * 3 + 8 + 4 + 1)} B/solve", flush=True)
    for th in sorted({1, threads()}):
        numba.set_num_threads(th)
        scalar()
        t_s = best_time(scalar, REPEAT)
        for chunk in (0, 4):
            numba.set_num_threads(th)
            numba.set_parallel_chunksize(chunk)
            kernel()
            t_k = best_time(kernel, REPEAT)
            numba.set_parallel_chunksize(0)
            label = f"FK B kernel only, {th} thr, {'static' if not chunk else 'dynamic 4 blocks'}"
            print(f"{label:44s} lockstep {N / t_k:14,.0f} solves/s   scalar {N / t_s:12,.0f} solves/s   ratio {t_s / t_k:5.2f}x",
                  flush=True)
    return passes


def timed_cpu(backend, fn, thread_count=None):
    """(best wall time [s], CPU time [s] per call over the timed calls: every thread of the process) of ``fn``."""
    set_backend(backend)
    set_threads(thread_count)
    fn()
    c0 = time.process_time()
    t = best_time(fn, REPEAT)
    return t, (time.process_time() - c0) / REPEAT


#: The counterparts of 3-PRS-UPS (every set of three of its four legs, 0-based): the FK goal holds for each.
PRS3_COUNTERPARTS = ((1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2))


def fk_figures(N, models=("B", "6-UPS", "3-PRS-UPS")):
    """FK solves/s through forward_kinematics, compiled on 1 and every thread beside the NumPy path of the same
    run; 3-PRS-UPS (its compiled outer Newton: kernels.motion.newton_prs3) for each counterpart, with the CPU
    time per solve (goal >= 2 M/s on 2 threads)."""
    rng = np.random.default_rng(0)
    for name in models:
        m = load_model(name)
        if name == "B":
            P = rng.uniform(*m.windows["paper"], size=(N, m.n))
        elif name == "3-PRS-UPS":  # the compiled outer Newton around the motion's and the sliders' kernels
            P = rng.uniform(m.workspace.lower, m.workspace.upper, (N, m.n))
        else:
            P = m.nominal_pose() + rng.uniform(-0.02, 0.02, (N, m.n))
        q_all = inverse_kinematics(m, P)[0]
        for legs in PRS3_COUNTERPARTS if name == "3-PRS-UPS" else ({"B": (1, 2, 3), "6-UPS": tuple(range(6))}[name],):
            q = q_all[:, list(legs)] + rng.uniform(-1e-4, 1e-4, (N, len(legs)))
            solve = lambda: forward_kinematics(m, q, legs=legs, start=P)  # noqa: E731
            t_ref = timed("numpy", solve, repeat=2 if name != "B" else None)
            for th in sorted({1, threads()}):
                t_fast, cpu = timed_cpu("numba", solve, thread_count=th)
                goal = 10e6 if name == "B" else (2e6 if name == "3-PRS-UPS" and th == 2 else None)
                line(f"FK {name}, legs {','.join(str(i + 1) for i in legs)}, {th} thread(s)", "solves/s", N, t_fast, t_ref, goal,
                     cpu_us=1e6 * cpu / N)


def monte_carlo_figures():
    B = load_model("B")
    run = lambda: simulate_workspace(B, B.windows["paper"], 10_000, 100, seed=0)  # noqa: E731
    t_ref = timed("numpy", run, repeat=2)
    for th in sorted({1, threads()}):
        t_fast = timed("numba", run, thread_count=th)
        print(f"{'10^6 exact FK Monte Carlo (B), ' + str(th) + ' thread(s)':44s} compiled {t_fast:10.3f} s   numpy {t_ref:8.3f} s   "
              f"ratio {t_ref / t_fast:6.1f}x (goal <= 0.3 s: {'met' if t_fast <= 0.3 else 'NOT met'})", flush=True)


def derived_motion_figures(k=41):
    axes = [np.linspace(lo, hi, k) for lo, hi in ((0.35, 0.55), (-0.25, 0.25), (-0.25, 0.25))]
    p_T = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")])
    for name in ("3-PRS-UPS", "3-PRS"):
        m = load_model(name)
        motion = m.parameterisation.motion
        solve = lambda: motion.solve_T(p_T)  # noqa: E731
        t_ref = timed("numpy", solve)
        for th in sorted({1, threads()}):
            line(f"derived motion {name}, {th} thread(s)", "poses/s", p_T.shape[1], timed("numba", solve, thread_count=th), t_ref)
    m = load_model("3-PRS-UPS")
    state = lambda: general_state_T(m, p_T, joints=False)  # noqa: E731
    t_ref = timed("numpy", state)
    line(f"state 3-PRS-UPS (motion + rows), {threads()} thr", "poses/s", p_T.shape[1], timed("numba", state), t_ref)


COMPILE = """
import time
t = time.perf_counter()
import numpy as np
from redkin import load_model
from redkin.analysis.forward import forward_kinematics
from redkin.analysis.kinematics import inverse_kinematics
from redkin.analysis.monte_carlo import simulate_workspace
B = load_model("B"); q = inverse_kinematics(B, B.nominal_pose())[0][1:] + 1e-5
forward_kinematics(B, q, legs=(1, 2, 3))
simulate_workspace(B, B.windows["paper"], 5, 2, seed=0)
M = load_model("3-PRS-UPS"); M.parameterisation.motion.solve_T(M.nominal_pose()[:, None])
print(time.perf_counter() - t)
"""


def compile_figures(cold: bool):
    def once(cache_dir):
        env = dict(os.environ, REDKIN_BACKEND="numba")
        if cache_dir is not None:
            env["NUMBA_CACHE_DIR"] = cache_dir
        out = subprocess.run([sys.executable, "-c", COMPILE], env=env, capture_output=True, text=True, check=True)
        return float(out.stdout.split()[-1])

    env = dict(os.environ, REDKIN_BACKEND="numpy")
    ref = float(subprocess.run([sys.executable, "-c", COMPILE], env=env, capture_output=True, text=True, check=True).stdout.split()[-1])
    if cold:
        with tempfile.TemporaryDirectory() as tmp:
            c = once(tmp)
            w = once(tmp)
        print(f"compile + first calls (FK, MC, motion): cold {c:6.1f} s   warm {w:5.1f} s   numpy path {ref:5.1f} s", flush=True)
    else:
        print(f"first calls (FK, MC, motion), warm cache: {once(None):5.1f} s   numpy path {ref:5.1f} s", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--solves", type=int, default=200_000, help="FK solves per timing (default 200000)")
    ap.add_argument("--cold", action="store_true", help="also measure the cold compile (a fresh numba cache, slow)")
    ap.add_argument("--repeat", type=int, default=5, help="best of this many calls per figure (default 5)")
    ap.add_argument("--fk", nargs="*", metavar="MODEL", help="only the FK solves/s (figure 1) of these models (default: all three)")
    args = ap.parse_args()
    global REPEAT
    REPEAT = max(1, args.repeat)
    print(f"threads available: {threads()}; the machine is shared: ratios are within one run", flush=True)
    print(f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}", flush=True)
    if args.fk is not None:
        fk_figures(args.solves, tuple(args.fk) or ("B", "6-UPS", "3-PRS-UPS"))
        print(f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}", flush=True)
        return
    passes = fk_kernel_figures(args.solves)
    vectorised()
    roofline_figures(args.solves, max(1, round(passes)))
    fk_figures(args.solves)
    monte_carlo_figures()
    derived_motion_figures()
    compile_figures(args.cold)
    print(f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}", flush=True)


if __name__ == "__main__":
    main()
