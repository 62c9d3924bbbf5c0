"""What a command costs from a fresh process, as a new user meets it (issue 23, "instant start").

Run:  python benchmarks/bench_startup.py [--baseline OTHER/src] [--runs 5] [--cold-runs 1]
Each command runs as ``python -m redkin ...`` in a new process on this checkout's ``src`` (and, with
``--baseline``, on another checkout's, e.g. the main branch's, in turn: A B A B ...), and prints the
median wall [s] and CPU [s] (user + system of the process and its children, from the OS) and, beside a
baseline, the median of the pair-by-pair ratios (the machine is shared: pairing keeps the ratio
meaningful when its load drifts; quote CPU beside wall).
- warm: numba's on-disk cache holds the kernels (one run fills a private cache first);
- cold: a new, empty NUMBA_CACHE_DIR for every run: the first command after ``pip install``.
Targets: ``--help`` <= 0.3 s, ``info`` and ``lfni`` <= 1 s warm; the first command <= 10 s.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SRC = str(Path(__file__).resolve().parents[1] / "src")

COMMANDS = (
    ("--help",),
    ("info", "A"),
    ("info", "3-PRS-UPS"),
    ("info", "6-UPS"),
    ("lfni", "A", "--pose", "0.6,0.01,-0.1"),
    ("lfni", "4-RRR", "--pose", "0.02,-0.01,0.1"),
    ("lfni", "6-UPS", "--pose", "0.01,0.02,0.16,0.01,0.02,0.03"),
    ("gfni", "B"),
    ("gfni", "6-UPS+1"),
    ("gfni", "6-UPS+2"),
    ("workspace", "hexa8"),
)

#: the commands also timed cold (each cold run compiles what it needs: seconds to a minute)
COLD = (("info", "A"), ("lfni", "A", "--pose", "0.6,0.01,-0.1"), ("info", "3-PRS-UPS"), ("gfni", "B"), ("gfni", "3-PRS-UPS"),
        ("gfni", "6-UPS"), ("gfni", "6-UPS+1"), ("gfni", "6-UPS+2"), ("gfni", "hexa8"), ("workspace", "6-UPS+2"),
        ("workspace", "hexa8"))


def run(src: str, argv, cache: str) -> tuple[float, float]:
    """Wall [s] and CPU [s] of ``python -m redkin argv`` on ``src`` with numba's cache in ``cache``."""
    env = dict(os.environ, PYTHONPATH=src, NUMBA_CACHE_DIR=cache)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "redkin", *argv], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   check=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def measure(srcs: dict, argv, runs: int, cold: bool, caches: dict) -> dict:
    """{label: (runs, 2) wall and CPU} of ``argv``, the sources in turn."""
    out = {label: [] for label in srcs}
    for _ in range(runs):
        for label, src in srcs.items():
            if cold:
                with tempfile.TemporaryDirectory(prefix="redkin-cold-") as cache:
                    out[label].append(run(src, argv, cache))
            else:
                out[label].append(run(src, argv, caches[label]))
    return {label: np.array(v) for label, v in out.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", help="another checkout's src directory to compare with (e.g. the main branch's)")
    ap.add_argument("--runs", type=int, default=5, help="warm runs of each command (default 5)")
    ap.add_argument("--cold-runs", type=int, default=1, help="cold runs of each command (default 1; 0: none)")
    args = ap.parse_args()
    srcs = {"this": SRC} | ({"baseline": args.baseline} if args.baseline else {})
    with tempfile.TemporaryDirectory(prefix="redkin-warm-") as root:
        caches = {label: os.path.join(root, label) for label in srcs}
        for argv in COMMANDS:  # fill each warm cache
            for label, src in srcs.items():
                run(src, argv, caches[label])
        plan = [(argv, False, args.runs) for argv in COMMANDS] + [(argv, True, args.cold_runs) for argv in COLD]
        for argv, cold, runs in plan:
            if runs <= 0:
                continue
            got = measure(srcs, argv, runs, cold, caches)
            this = got["this"]
            line = (f"{'cold' if cold else 'warm'}  redkin {' '.join(argv):52s} wall {np.median(this[:, 0]):6.2f} s  "
                    f"CPU {np.median(this[:, 1]):6.2f} s")
            if "baseline" in got:
                base = got["baseline"]
                ratio = np.median(this / base, axis=0)
                line += (f"   baseline wall {np.median(base[:, 0]):6.2f} s  CPU {np.median(base[:, 1]):6.2f} s"
                         f"   ratio wall {ratio[0]:5.2f}  CPU {ratio[1]:5.2f}")
            print(line, flush=True)


if __name__ == "__main__":
    main()
