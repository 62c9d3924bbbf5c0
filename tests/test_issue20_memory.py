"""Issue #20: every command honours --max-memory (a request over it is refused up front, one line,
exit 2) and ends on SIGTERM within seconds (exit 143, one line, no partial output); `ik` of a pose
beyond a range exits 1 as `lfni` and `pose` do."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

import redkin
from redkin.cli import main

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")

#: the child runs the redkin this test imported (a worktree first on the path, or the installed one)
ENV = {**os.environ, "REDKIN_DEBUG": "",
       "PYTHONPATH": os.pathsep.join([os.path.dirname(os.path.dirname(redkin.__file__)), os.environ.get("PYTHONPATH", "")])}


def _cli(argv, cwd, timeout=30.0):
    """(exit code, stdout, stderr, seconds) of `python -m redkin.cli ARGV`."""
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-m", "redkin.cli", *argv], cwd=cwd, capture_output=True, text=True,
                       timeout=timeout, env=ENV)
    return p.returncode, p.stdout, p.stderr, time.monotonic() - t0


def _refused(argv, cwd, what):
    code, out, err, seconds = _cli(argv, cwd, timeout=20.0)
    lines = err.strip().splitlines()
    assert code == 2, (code, err[-2000:])
    assert len(lines) == 1 and "more than the 500.0 MiB allowed" in lines[0] and what in lines[0], lines
    assert "needs about" in lines[0] and "--max-memory" in lines[0]
    assert seconds < 15, seconds  # refused before the work, not after it
    return lines[0]


# ----------------------------------------------------------------- ik exit status


def test_ik_of_a_pose_beyond_a_range_exits_1(capsys):
    code = main(["ik", "B", "--pose", "10,0,0"])
    out = capsys.readouterr().out
    assert code == 1 and "UNREACHABLE: stroke limit violated" in out
    code = main(["ik", "B", "--pose", "10,0,0", "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert code == 1 and doc["reachable"] is False and "stroke" in doc["unreachable_reason"]
    code = main(["ik", "B", "--pose", "0.6,0,-0.1"])
    assert code == 0 and capsys.readouterr().out.strip().endswith("reachable")


# ----------------------------------------------------------------- --max-memory refusals


def test_control_mode_schedule_over_the_limit_is_refused(tmp_path):
    # on main: no estimate, 1.7 GB of RSS and 45 s for 10^6 samples under --max-memory 500M
    line = _refused(["control-mode", "B", "--trajectory", "paper", "--samples", "1000000", "--max-memory", "500M"],
                    tmp_path, "control-mode schedule of 1000000 time samples")
    assert line.startswith("redkin control-mode: error: ")
