"""Wall and CPU time of `redkin study 4-RRR 3-PRS-UPS tricept-4UPS --quick` (issue #11: <= 60 s),
beside `redkin reproduce --quick` measured in the same run as the baseline (a study of two models
that the test suite already runs end to end). Prints the figures, the ratio and the target.

    .venv/bin/python benchmarks/bench_study.py
"""

from __future__ import annotations

import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_S = 60.0


def run(argv) -> tuple[float, float]:
    """(wall [s], CPU of the child [s]) of one redkin command."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "redkin.cli", *argv], check=True, capture_output=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        base_wall, base_cpu = run(["reproduce", "--quick", "--out", str(Path(tmp) / "reproduce")])
        wall, cpu = run(["study", "4-RRR", "3-PRS-UPS", "tricept-4UPS", "--quick", "--out", str(Path(tmp) / "study")])
    load = open("/proc/loadavg").read().split()[0] if Path("/proc/loadavg").exists() else "?"
    print(f"reproduce --quick (baseline)        wall {base_wall:6.1f} s   cpu {base_cpu:6.1f} s")
    print(f"study 4-RRR 3-PRS-UPS tricept-4UPS  wall {wall:6.1f} s   cpu {cpu:6.1f} s   "
          f"ratio to the baseline {wall / base_wall:4.2f}x (wall), {cpu / base_cpu:4.2f}x (cpu)")
    print(f"target wall <= {TARGET_S:.0f} s: {'met' if wall <= TARGET_S else 'NOT met'} (load average {load})")


if __name__ == "__main__":
    main()
