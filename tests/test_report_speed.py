"""The speed paths of `redkin reproduce` give the same numbers: the settle's screened rest test
stops at the very step of the plain per-step test, and a step computed in a worker process
(report/background.py) returns what the same call returns in process."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

pytest.importorskip("mujoco")

from redkin.kernels import fk  # noqa: E402  numba with it, before a test sets NUMBA_CACHE_DIR: numba reads it once
from redkin.io import load_model  # noqa: E402
from redkin.physics.engine import PhysicsModel, rest_screen, resting  # noqa: E402
from redkin.report.background import Background, BackgroundMap, seed_cache, worker_cache_dir  # noqa: E402


def test_rest_screen_never_skips_a_vector_at_rest():
    """Every component just below the bound: |v|_2 = tol sqrt(n) (1 - 1e-12); the screen must let
    the exact test see it (a bound without sqrt(n), or without margin, skips it)."""
    import mujoco

    tol = 1e-13
    for n in (1, 2, 7, 15, 40):
        v = np.full(n, tol * (1 - 1e-12))
        v[::2] *= -1
        assert resting(v, tol)
        assert not mujoco.mju_norm(v) > rest_screen(tol, n)
        w = v.copy()
        w[-1] = 1.0000001 * tol  # one component at the bound: not at rest, whatever the screen says
        assert not resting(w, tol)
    assert not resting(np.array([0.0, np.nan]), tol) and not resting(np.array([np.inf]), tol)


def _plain_settle(pm, max_steps, vel_tol, min_steps):
    """The settle as first written: one mj_step, then max |qvel| < vel_tol from step min_steps on."""
    import mujoco

    for k in range(1, max_steps + 1):
        mujoco.mj_step(pm.mj, pm.data)
        if k >= min_steps and np.max(np.abs(pm.data.qvel)) < vel_tol:
            break
    mujoco.mj_forward(pm.mj, pm.data)
    return k


@pytest.mark.parametrize("vel_tol", [1e-13, 1e-9])
def test_settle_stops_at_the_step_of_the_plain_test(vel_tol):
    model = load_model("B")
    twins = [PhysicsModel(model), PhysicsModel(model)]
    st_q = twins[0].actuated_values() + np.array([2e-4, -1e-4, 1.5e-4, 0.0])
    for pm in twins:
        pm.command(st_q)
    s = twins[0].settle(vel_tol=vel_tol)
    k = _plain_settle(twins[1], 20_000, vel_tol, 20)
    assert s.at_rest and s.steps == k > 20
    assert np.array_equal(twins[0].data.qpos, twins[1].data.qpos)
    assert np.array_equal(twins[0].data.qvel, twins[1].data.qvel)


def _double(x):
    return 2 * x


def _boom(message):
    raise ValueError(message)


def _environment(name):
    import os

    return os.environ.get(name)


def _sleep(seconds):
    time.sleep(seconds)
    return seconds


def test_background_returns_the_value_and_re_raises_the_error():
    with Background(_double, np.arange(3)) as job:
        assert np.array_equal(job.result(), [0, 2, 4]) and job.seconds >= 0
    with Background(_boom, "from the worker") as job, pytest.raises(ValueError, match="from the worker"):
        job.result()


def test_background_close_ends_a_running_worker():
    job = Background(_sleep, 60)
    t0 = time.perf_counter()
    job.close()
    assert time.perf_counter() - t0 < 10 and not job._proc.is_alive()


def test_the_worker_keeps_its_own_numba_cache(monkeypatch, tmp_path):
    """Two processes compiling signatures of one kernel into one numba cache may name the same data
    file: the worker's cache is its own, and the caller's environment is left as it was."""
    import os

    from redkin.report.background import worker_cache_dir

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    with Background(_environment, "NUMBA_CACHE_DIR") as job:
        assert job.result() == worker_cache_dir() == str(tmp_path / "redkin-study-worker")
    assert os.environ["NUMBA_CACHE_DIR"] == str(tmp_path)


def _redkin_file():
    import redkin

    return redkin.__file__


def test_the_worker_imports_the_callers_redkin_whatever_its_sys_path(monkeypatch, tmp_path):
    """Another package named redkin put first on sys.path after redkin's import (as a script that inserts a
    relative "src" does): spawn hands the caller's sys.path to the worker, which would import that copy (here
    one that cannot be imported); the worker imports the caller's redkin, and the caller's sys.path stays."""
    import sys

    import redkin

    (tmp_path / "redkin").mkdir()
    (tmp_path / "redkin" / "__init__.py").write_text("raise ImportError('another copy of redkin')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    path = list(sys.path)
    with Background(_redkin_file) as job:
        assert job.result() == redkin.__file__
    assert sys.path == path


def _pids(items):
    import os

    return {key: os.getpid() for key in items}


def test_background_map_runs_one_worker_per_item_once_their_caches_agree(monkeypatch, tmp_path):
    """A run whose worker caches of this install disagree (first run, upgrade) takes one worker for both
    items, whose cache then seeds worker 1's; the next run a worker per item; after worker 0's index
    changes (a recompile), one worker again. Other installs' parts of the caches never count. The merged
    result keeps the items' order either way."""
    from redkin.report.background import caches_agree, install_cache

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert worker_cache_dir(1) == str(tmp_path / "redkin-study-worker-1")
    part = os.path.basename(install_cache(0))
    assert part.startswith("kernels_") and install_cache(1) == os.path.join(worker_cache_dir(1), part)
    os.makedirs(install_cache(0))
    with open(os.path.join(install_cache(0), "f.nbi"), "wb") as f:
        f.write(b"index")
    other = os.path.join(worker_cache_dir(1), "kernels_0000")  # another install's part: no say
    os.makedirs(other)
    with open(os.path.join(other, "f.nbi"), "wb") as f:
        f.write(b"index")
    assert not caches_agree(1)

    def run():
        with BackgroundMap(_pids, {"A": 1, "B": 2}) as job:
            pids = job.result()
        assert list(pids) == ["A", "B"]
        return job.workers, len(set(pids.values()))

    assert run() == (1, 1) and caches_agree(1)
    with open(os.path.join(install_cache(1), "f.nbi"), "rb") as f:
        assert f.read() == b"index"
    assert run() == (2, 2)
    with open(os.path.join(install_cache(0), "f.nbi"), "wb") as f:  # worker 0 recompiled (an upgrade)
        f.write(b"index 2")
    assert not caches_agree(1) and run() == (1, 1) and caches_agree(1)
    assert os.path.isdir(other) and [p for p in os.listdir(worker_cache_dir(1)) if p.startswith(".")] == []


def test_seed_cache_replaces_this_install_part_only(monkeypatch, tmp_path):
    from redkin.report.background import caches_agree, install_cache

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert not seed_cache(1)  # worker 0 has nothing yet: nothing agrees
    os.makedirs(os.path.join(install_cache(0), "sub"))
    with open(os.path.join(install_cache(0), "g.nbi"), "wb") as f:
        f.write(b"new")
    os.makedirs(install_cache(1))
    with open(os.path.join(install_cache(1), "stale.nbc"), "wb") as f:  # an interrupted copy, an old compile
        f.write(b"old")
    assert seed_cache(1) and caches_agree(1)
    assert sorted(os.listdir(install_cache(1))) == ["g.nbi", "sub"]


def test_the_worker_starts_when_a_core_is_idle(monkeypatch):
    import os

    from redkin.errors import InputError
    from redkin.kernels import backend
    from redkin.report import background

    monkeypatch.setattr(backend, "available_cores", lambda: 2)
    monkeypatch.delenv(background.ENV, raising=False)
    for load, expected in ((0.2, True), (1.4, True), (1.6, False), (3.5, False)):
        monkeypatch.setattr(os, "getloadavg", lambda load=load: (load, load, load))
        assert background.parallel_default() is expected, load
    monkeypatch.setattr(backend, "available_cores", lambda: 1)
    monkeypatch.setattr(os, "getloadavg", lambda: (0.0, 0.0, 0.0))
    assert background.parallel_default() is False
    monkeypatch.setenv(background.ENV, "1")
    assert background.parallel_default() is True
    monkeypatch.setenv(background.ENV, "0")
    assert background.parallel_default() is False
    monkeypatch.setenv(background.ENV, "2")
    with pytest.raises(InputError, match="REDKIN_STUDY_WORKERS"):
        background.parallel_default()


def test_reproduce_physics_step_in_a_worker_gives_the_in_process_results(tmp_path, monkeypatch):
    """The physics section of `reproduce --quick` (the step's results and tables) computed in worker
    processes equals the one computed in process; its time is the workers'. A run takes one worker per
    model exactly when the worker caches agree at its start (BackgroundMap; the one-worker-then-seed
    path and the agreeing path are tested on their own above). The workers' caches are the test's:
    what the suite's earlier studies left there decided the worker count before (a CI failure); worker
    0's starts as a copy of this process's, so that the kernels it needs compile at most once a suite."""
    import shutil

    from redkin.report import background, paper

    compiled = fk.newton_distance._cache._cache_path  # this process's numba cache of this install's kernels
    # the workers' caches under tmp_path, without NUMBA_CACHE_DIR in this process's environment: numba's
    # compiler reloads its config at every compile, and kernels loaded after one would cache in tmp_path
    root = tmp_path / "numba"
    monkeypatch.setattr(background, "worker_cache_dir",
                        lambda slot=0: str(root / ("redkin-study-worker" + (f"-{slot}" if slot else ""))))
    runs = {}
    for run, parallel in (("serial", False), ("first", True), ("second", True)):
        if run == "first":  # worker 0 starts from a copy of this process's cache, the physics kernels in
            # it since the serial run (they load instead of compiling again), worker 1 from nothing: the
            # first run takes one worker and seeds, as on a user's first run
            shutil.copytree(compiled, background.install_cache(0),
                            ignore=lambda _, names: [n for n in names if not n.endswith((".nbi", ".nbc"))])
        agree = background.caches_agree(1)
        study, results, code = paper.run_study(tmp_path / run, quick=True, progress=False,
                                               steps={"physics"}, parallel=parallel)
        assert code == 0
        step = next(s for s in study.steps if s.name == "physics")
        assert bool(step.worker) is parallel and step.seconds > 0
        if parallel:
            assert ("2 worker processes (one per model)" in " ".join(step.text)) is agree, (agree, step.text)
        runs[run] = (step, results["steps"]["physics"]["results"])

    def strip(x):
        if isinstance(x, dict):
            return {k: strip(v) for k, v in x.items() if k not in ("seconds", "settle_ms_mean", "settle_ms_max")}
        return [strip(v) for v in x] if isinstance(x, list) else x

    drop = lambda rows: [r for r in rows if "wall time" not in str(r[-1])]  # noqa: E731 (the settle time row)
    for run in ("first", "second"):
        assert strip(runs[run][1]) == strip(runs["serial"][1])
        assert [drop(t.rows) for t in runs[run][0].tables] == [drop(t.rows) for t in runs["serial"][0].tables]
    for slot in (0, 1):  # the workers imported this process's redkin: their caches hold its install's part alone (a
        # relative "src" left on sys.path by a tool the suite imports sent them to the checkout's copy, compiled cold)
        assert os.listdir(background.worker_cache_dir(slot)) == [os.path.basename(background.install_cache(slot))]
