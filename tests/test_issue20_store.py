"""Issue 20, sweep stores: an exclusive lock under races, damaged or edited stores, a dead cluster,
a full disk, output paths and signals, the memory bound of a sweep, the optimum's name.

Sweeps are a few designs of B on the in-process engine (a distributed Client with processes=False)
or a local cluster of one worker; the golden values come from outside the code under test (a count
of grants, a serial gfni, the file system).
"""

import json
import multiprocessing
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed")
pytest.importorskip("zarr")

from redkin.explore import store as st  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


# ---------------------------------------------------------------- case 1: the lock under a race


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def _contender(rounds, start, end, granted, me):
    """One racing process: in every round, wait for the others, try to take the lock, hold it
    until every contender has tried, release it."""
    for r in range(len(rounds)):
        start.wait()
        lock = None
        try:
            lock = st.acquire_lock(Path(rounds[r]))
            granted[r * 8 + me] = 1
        except st.StoreError:
            pass
        end.wait()
        if lock is not None:
            st.release_lock(lock)


def test_the_lock_is_exclusive_under_200_start_at_once_rounds(tmp_path):
    contenders, rounds = 5, 200
    dead = _dead_pid()
    dirs = []
    for r in range(rounds):
        d = tmp_path / f"s{r}"
        d.mkdir()
        if r % 2:  # every other round starts from a stale lock (its process gone)
            (d / st.LOCK).write_text(json.dumps({"pid": dead, "host": socket.gethostname(), "started": "1"}))
        dirs.append(str(d))
    ctx = multiprocessing.get_context("fork")
    start, end = ctx.Barrier(contenders), ctx.Barrier(contenders)
    granted = ctx.Array("b", rounds * 8, lock=False)
    t0 = time.perf_counter()
    procs = [ctx.Process(target=_contender, args=(dirs, start, end, granted, i)) for i in range(contenders)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(60)
    assert all(p.exitcode == 0 for p in procs)
    grants = np.frombuffer(granted, np.int8).reshape(rounds, 8)[:, :contenders].sum(axis=1)
    assert (grants <= 1).all(), f"{int((grants > 1).sum())} of {rounds} rounds granted the lock twice"
    assert (grants == 1).all()  # one contender always wins, also over a stale lock
    assert time.perf_counter() - t0 < 20
    for d in dirs:  # released, and no temporary or takeover marker left behind
        assert not os.listdir(d)


def test_an_unreadable_lock_is_never_judged_stale_while_young(tmp_path):
    (tmp_path / st.LOCK).write_text("")  # as a lock being written by an older redkin looks
    with pytest.raises(st.StoreError, match="being written by another sweep"):
        st.acquire_lock(tmp_path)
    old = time.time() - 2 * st.UNREADABLE_LOCK_AGE
    os.utime(tmp_path / st.LOCK, (old, old))
    lock = st.acquire_lock(tmp_path)  # left long ago: taken over
    assert json.loads(lock.read_text())["pid"] == os.getpid()
    st.release_lock(lock)
