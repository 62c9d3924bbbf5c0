"""Wall and CPU time of `redkin reproduce --out DIR` (issue #12: <= 20 s with a warm numba cache,
<= 60 s on the first run after install) with the physics check in a worker process
(REDKIN_STUDY_WORKERS=1), beside the serial run (every step in one process, REDKIN_STUDY_WORKERS=0)
measured in the same run as the baseline, with the ratio. (Unset, reproduce starts the worker when
about one core is idle: on a machine loaded by others the serial run is the faster.) Warm: best of --repeat after one run that fills the cache;
cold (--cold): an empty NUMBA_CACHE_DIR, so every kernel the command uses compiles. Each run's
results.json is compared with the first one's (every value but the wall/CPU times): the
parallel run must give the serial run's numbers.

    .venv/bin/python benchmarks/bench_reproduce.py [--repeat 2] [--cold] [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

WARM_TARGET_S, COLD_TARGET_S = 20.0, 60.0
#: the last session's figures (round 4 main, load average ~2): warm 31.7 s, cold 68.8 s
OLD = {"warm": 31.7, "cold": 68.8}
TIMES = {"seconds", "cpu_seconds", "total_seconds", "total_cpu_seconds", "settle_ms_mean", "settle_ms_max"}


def load() -> str:
    try:
        return open("/proc/loadavg").read().split()[0]
    except OSError:
        return "?"


def run(out: Path, cache: Path, serial: bool, quick: bool) -> tuple[float, float]:
    """(wall [s], CPU of the command and its worker [s]) of one `redkin reproduce`."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    env["REDKIN_STUDY_WORKERS"] = "0" if serial else "1"  # forced: the default also looks at the load
    argv = [sys.executable, "-m", "redkin.cli", "reproduce", "--out", str(out), "--overwrite"] + (["--quick"] if quick else [])
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(argv, check=True, capture_output=True, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def numbers(path: Path):
    def strip(x):
        if isinstance(x, dict):
            return {k: strip(v) for k, v in x.items() if k not in TIMES}
        if isinstance(x, list):
            return [strip(v) for v in x]
        return x

    doc = json.loads((path / "results.json").read_text())
    for step in doc["steps"].values():  # the physics step's note names the worker's time
        step.pop("seconds", None)
    return json.dumps(strip(doc), sort_keys=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2, help="warm runs of each kind; the best is shown (default 2)")
    ap.add_argument("--cold", action="store_true", help="also time a run with an empty numba cache (each kind once)")
    ap.add_argument("--quick", action="store_true", help="reproduce --quick (a smaller Monte Carlo) instead of the full run")
    args = ap.parse_args()
    rows, reference, same = [], None, True
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        warm_cache = tmp / "numba-warm"
        print(f"filling the numba cache (load average {load()}) ...", flush=True)
        run(tmp / "prime", warm_cache, False, args.quick)
        reference = numbers(tmp / "prime")
        best = {}
        for k in range(args.repeat):
            for serial in (True, False):
                out = tmp / f"warm-{serial}-{k}"
                la = load()
                wall, cpu = run(out, warm_cache, serial, args.quick)
                same &= numbers(out) == reference
                if wall < best.get(serial, (1e9,))[0]:
                    best[serial] = (wall, cpu, la)
        rows.append(("warm", best[True], best[False]))
        if args.cold:
            cold = {}
            for serial in (True, False):
                out = tmp / f"cold-{serial}"
                la = load()
                cold[serial] = (*run(out, tmp / f"numba-cold-{serial}", serial, args.quick), la)
                same &= numbers(out) == reference
            rows.append(("cold", cold[True], cold[False]))
    what = "reproduce --quick" if args.quick else "reproduce"
    for kind, (sw, sc, sl), (pw, pc, pl) in rows:
        target = WARM_TARGET_S if kind == "warm" else COLD_TARGET_S
        print(f"{what} {kind}: serial (baseline) wall {sw:6.1f} s cpu {sc:6.1f} s (load {sl}) | "
              f"worker wall {pw:6.1f} s cpu {pc:6.1f} s (load {pl}) | ratio {sw / pw:4.2f}x | "
              f"target <= {target:.0f} s: {'met' if pw <= target else 'NOT met'}"
              + ("" if args.quick else f" | last session {OLD[kind]:.1f} s"))
    print(f"results.json identical to the first run (but the wall/CPU times): {'yes' if same else 'NO'}; "
          f"load average now {load()} ({os.cpu_count()} cores, shared)")


if __name__ == "__main__":
    main()
