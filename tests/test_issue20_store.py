"""Issue 20, sweep stores: an exclusive lock under races, damaged or edited stores, a dead cluster,
a full disk, output paths and signals, the memory bound of a sweep, the optimum's name.

Sweeps are a few designs of B on the in-process engine (a distributed Client with processes=False)
or a local cluster of one worker; the golden values come from outside the code under test (a count
of grants, a serial gfni, the file system).
"""

import json
import multiprocessing
import re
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

import redkin  # noqa: E402

#: The redkin these tests import (a subprocess runs the same one).
SRC = Path(redkin.__file__).resolve().parents[1]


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


# ---------------------------------------------------------------- sweeps on an in-process engine

import logging  # noqa: E402

from redkin import __version__  # noqa: E402
from redkin.cli import main  # noqa: E402
from redkin.explore import open_sweep, run_sweep  # noqa: E402
from redkin.errors import NoUsableDataError  # noqa: E402
from redkin.explore.objectives import OK, PENDING, evaluate_batch  # noqa: E402
from redkin.design import design_problem  # noqa: E402
from redkin.analysis.workspace import gfni  # noqa: E402

D, BATCH = 6, 2
OBJ = ("gfni", "reach")


@pytest.fixture(scope="module")
def engine():
    """An in-process cluster (one worker thread): its address serves the CLI, its Client the API."""
    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None,
                           scheduler_kwargs={"dashboard_address": ":0"}, silence_logs=logging.CRITICAL)
    client = Client(cluster)
    yield client
    client.close()
    cluster.close()


def serial_gfni(B, X):
    """GFNI of each design, from workspace.gfni on the design's model (outside the sweep's code)."""
    problem = design_problem(B)
    return np.array([gfni(problem.model(x))[0].value for x in X])


def sweep(B, engine, path, **kw):
    kw = {"designs": D, "batch": BATCH, "objectives": OBJ, "scheduler": engine, "progress": False, **kw}
    return run_sweep(B, path, **kw)


def cli_sweep(engine, path, *extra):
    return main(["sweep", "B", "--out", str(path), "--designs", str(D), "--batch", str(BATCH), "--objectives",
                 ",".join(OBJ), "--scheduler", engine.scheduler.address, *extra])


def one_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


@pytest.fixture(scope="module")
def golden(B, engine, tmp_path_factory):
    res = sweep(B, engine, tmp_path_factory.mktemp("golden") / "g.zarr")
    assert res.complete
    return res


def edit_attrs(path, change):
    meta = json.loads((Path(path) / "zarr.json").read_text())
    change(meta["attributes"])
    (Path(path) / "zarr.json").write_text(json.dumps(meta))


# ---------------------------------------------------------------- case 2: a deleted chunk


def test_a_deleted_values_chunk_is_pending_again_on_resume_and_refused_by_atlas(B, engine, golden, tmp_path, capsys):
    path = tmp_path / "d.zarr"
    sweep(B, engine, path)
    (path / "values" / "gfni" / "c" / "1").unlink()
    with pytest.raises(st.StoreError, match=r"chunk values/gfni/c/1 \(designs 3-4\) is missing"):
        open_sweep(path)
    rc = main(["atlas", str(path), "--out", str(tmp_path / "atlas")])
    err = one_line(capsys)
    assert rc == 2 and "values/gfni/c/1" in err and str(path) in err and not (tmp_path / "atlas").exists()
    res = sweep(B, engine, path, resume=True)
    assert res.batches == 1 and res.evaluations == BATCH  # that batch only, evaluated again
    assert (res.run[2:4] == 2).all() and (np.delete(res.run, [2, 3]) == 1).all()
    assert np.array_equal(res.objectives["gfni"], serial_gfni(B, res.designs))
    assert np.isfinite(res.objectives["gfni"][res.status == OK]).all()


def test_a_deleted_status_or_design_chunk_makes_its_batch_pending(B, engine, golden, tmp_path):
    path = tmp_path / "s.zarr"
    sweep(B, engine, path)
    (path / "status" / "c" / "2").unlink()
    part = open_sweep(path)  # a batch without status is pending (an interrupted run looks so)
    assert (part.status[4:] == PENDING).all() and (part.status[:4] != PENDING).all()
    (path / "x" / "c" / "0" / "0").unlink()
    with pytest.raises(st.StoreError, match=r"chunk x/c/0/0 \(designs 1-2\) is missing"):
        open_sweep(path)
    res = sweep(B, engine, path, resume=True)
    assert res.batches == 2 and res.complete
    assert np.array_equal(res.designs, golden.designs)  # the designs of the settings, written again
    assert np.array_equal(res.objectives["gfni"], golden.objectives["gfni"])


# ---------------------------------------------------------------- case 3: truncated chunks, edited settings


def test_a_truncated_chunk_is_one_line_and_pending_again_on_resume(B, engine, golden, tmp_path, capsys):
    path = tmp_path / "t.zarr"
    sweep(B, engine, path)
    chunk = path / "values" / "reach" / "c" / "2"
    chunk.write_bytes(chunk.read_bytes()[:7])
    with pytest.raises(st.StoreError, match=r"chunk values/reach/c/2 \(designs 5-6\) is unreadable"):
        open_sweep(path)
    rc = main(["atlas", str(path), "--out", str(tmp_path / "atlas")])
    err = one_line(capsys)
    assert rc == 2 and "values/reach/c/2" in err and "internal error" not in err
    status = path / "status" / "c" / "0"
    status.write_bytes(status.read_bytes()[:5])
    rc = cli_sweep(engine, path, "--resume")
    capsys.readouterr()
    assert rc == 0
    res = open_sweep(path)
    assert (res.run[:2] == 2).all() and (res.run[4:] == 2).all() and (res.run[2:4] == 1).all()
    assert np.array_equal(res.objectives["reach"], golden.objectives["reach"])


def test_edited_settings_are_one_line_naming_the_field(B, engine, tmp_path, capsys):
    path = tmp_path / "e.zarr"
    sweep(B, engine, path)
    edit_attrs(path, lambda a: a["settings"].update(objectives=["gfni", "bogus"]))
    rc = main(["atlas", str(path), "--out", str(tmp_path / "atlas")])
    err = one_line(capsys)
    assert rc == 2 and "settings field objectives" in err and str(path) in err
    edit_attrs(path, lambda a: a["settings"].update(objectives=list(OBJ), seed=7))  # only the seed edited
    assert cli_sweep(engine, path, "--resume") == 2
    assert "settings field seed" in one_line(capsys)
    with pytest.raises(st.StoreError, match="settings field seed"):
        open_sweep(path)

    def reseal(a):  # the seed edited and the fingerprints computed again: the designs still tell
        a["fingerprint"] = st.fingerprint(a["settings"])
        a["field_fingerprints"] = st.field_fingerprints(a["settings"])

    edit_attrs(path, reseal)
    assert cli_sweep(engine, path, "--resume", "--seed", "7") == 2
    assert "x/c/0/0 does not hold the designs" in one_line(capsys)
    edit_attrs(path, lambda a: a.update(batch="two"))
    with pytest.raises(st.StoreError, match="attribute batch"):
        open_sweep(path)


def test_edited_value_names_are_refused_each_way(B, engine, tmp_path):
    """Any one of the three faults is enough (blind sample seed 1798089889: 'or' -> 'and' survived)."""
    path = tmp_path / "n.zarr"
    sweep(B, engine, path)
    meta = json.loads((path / "zarr.json").read_text())
    names = meta["attributes"]["value_names"]
    for bad in ("gfni", [*names, "bogus"], list(reversed(names))):  # not a list; an unknown name; out of order
        edit_attrs(path, lambda a, bad=bad: a.update(value_names=bad))
        with pytest.raises(st.StoreError, match="attribute value_names is"):
            open_sweep(path)
    edit_attrs(path, lambda a: a.update(value_names=names))
    assert open_sweep(path) is not None


def test_default_batch_of_a_batched_model_is_capped_at_1024(B, engine, tmp_path):
    """docs/sweeps.md: about D / (4 x worker threads), at most 1024 where a batch is one kernel call
    (B's gfni and reach are). One thread and D = 4097: D / 4 = 1024.25 -> 1025, capped to 1024."""
    from redkin.explore.sweep import DEFAULT_MAX_BATCH_BATCHED

    path = tmp_path / "cap.zarr"
    res = run_sweep(B, path, designs=4097, objectives=OBJ, scheduler=engine, progress=False)
    assert DEFAULT_MAX_BATCH_BATCHED == 1024 and st.open_store(path).attrs["batch"] == 1024
    assert res.batches == 5 and res.complete  # 4 x 1024 + 1


def test_resume_progress_counts_a_pending_partial_last_batch_by_its_own_size(B, engine, tmp_path):
    """explore/sweep.py:292 ('-' -> '+' survived): 5 designs in batches of 2 (2, 2, 1); with only the last,
    one-design batch pending, the resumed run starts at 4 stored and ends at 5 of 5."""
    path = tmp_path / "p.zarr"
    sweep(B, engine, path, designs=5, batch=2)
    (path / "values" / "gfni" / "c" / "2").unlink()
    calls = []
    res = sweep(B, engine, path, designs=5, batch=2, resume=True, progress=lambda done, total: calls.append((done, total)))
    assert res.batches == 1 and res.complete
    assert calls[-1] == (5, 5) and all(total == 5 for _, total in calls)


def test_a_missing_designs_chunk_past_the_first_is_rewritten_and_evaluated_again(B, engine, tmp_path):
    """Batch 1 of (2, 2, 1) loses its designs chunk (write_pending past the first batch, seed 1798093577): a
    resume writes it back, marks it pending, evaluates it again, and the values equal the first run's. The
    run's wall time is its own (sweep.py:246: '-' -> '+' survived)."""
    import time

    path = tmp_path / "x.zarr"
    first = sweep(B, engine, path, designs=5, batch=2)
    (path / "x" / "c" / "1" / "0").unlink()
    t0 = time.perf_counter()
    again = sweep(B, engine, path, designs=5, batch=2, resume=True)
    elapsed = time.perf_counter() - t0
    assert again.batches == 1 and again.complete
    np.testing.assert_array_equal(again.objectives["gfni"], first.objectives["gfni"])
    np.testing.assert_array_equal(again.designs, first.designs)
    assert 0.0 <= again.wall_seconds <= elapsed


def test_the_store_names_the_redkin_that_wrote_it_and_a_newer_one_is_refused(B, engine, golden, tmp_path, capsys):
    assert st.open_store(golden.store).attrs["redkin"] == __version__
    path = tmp_path / "v.zarr"
    sweep(B, engine, path)
    edit_attrs(path, lambda a: a.update(redkin="0.0.1"))  # an older redkin: read, and named anew by a run
    assert sweep(B, engine, path, resume=True).batches == 0
    assert st.open_store(path).attrs["redkin"] == __version__
    edit_attrs(path, lambda a: a.update(redkin="99.0.0"))
    rc = main(["atlas", str(path), "--out", str(tmp_path / "atlas")])
    assert rc == 2 and "written by redkin '99.0.0'" in one_line(capsys)
    with pytest.raises(st.StoreError, match="written by redkin '99.0.0'"):
        sweep(B, engine, path, resume=True)


# ---------------------------------------------------------------- case 9: the designs= array, seconds


def test_an_explicit_designs_array_is_swept_as_given(B, engine, tmp_path):
    problem = design_problem(B)
    X = np.array([problem.lambda0, problem.lower + 0.25 * (problem.upper - problem.lower),
                  problem.lower + 0.75 * (problem.upper - problem.lower)])
    res = sweep(B, engine, tmp_path / "x.zarr", designs=X)
    assert np.array_equal(res.designs, X) and res.settings["sampler"] == "given" and res.settings["count"] == 3
    assert np.array_equal(res.objectives["gfni"], serial_gfni(B, X))
    again = sweep(B, engine, tmp_path / "x.zarr", designs=X, resume=True)
    assert again.batches == 0
    with pytest.raises(st.StoreError, match="belongs to another sweep"):
        sweep(B, engine, tmp_path / "x.zarr", designs=X[::-1], resume=True)
    for bad in (X[:, :3], np.vstack([X, [np.nan] * 4])):
        with pytest.raises(ValueError, match=r"designs: expected a count or a finite \(D, 4\) array"):
            sweep(B, engine, tmp_path / "bad.zarr", designs=bad)


def test_stored_seconds_are_positive_and_add_up_to_at_most_the_wall_time(B, golden):
    assert (golden.seconds > 0).all() and golden.seconds.sum() <= golden.wall_seconds
    problem = design_problem(B)
    X = problem.lower + np.linspace(0.2, 0.8, 6)[:, None] * (problem.upper - problem.lower)
    for batched in (True, False):
        evaluate_batch("seconds-test", B, X[:1], OBJ, OBJ, batched=batched)  # the problem built once, kernels warm
        t0 = time.perf_counter()
        out = evaluate_batch("seconds-test", B, X, OBJ, OBJ, batched=batched)
        wall = time.perf_counter() - t0
        assert (out["seconds"] > 0).all() and out["seconds"].sum() <= wall


# ---------------------------------------------------------------- case 4: every worker of a cluster died


def test_a_cluster_whose_workers_died_stops_within_the_worker_timeout(B, tmp_path, capsys, monkeypatch):
    import signal

    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=0, processes=False, host="127.0.0.1", protocol="tcp", dashboard_address=None,
                           scheduler_kwargs={"dashboard_address": ":0"}, silence_logs=logging.CRITICAL)
    address = cluster.scheduler_address
    assert address.startswith("tcp://127.0.0.1:")
    worker = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--no-nanny",
                               "--nthreads", "1", "--host", "127.0.0.1", "--no-dashboard"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        with Client(address, timeout=30) as client:
            client.wait_for_workers(1, timeout=60)

            def kill_the_worker(done, total):  # after the first stored batch
                if worker.poll() is None:
                    os.kill(worker.pid, signal.SIGKILL)
                    worker.wait()

            path = tmp_path / "dead.zarr"
            t0 = time.perf_counter()
            with pytest.raises(NoUsableDataError, match=r"no worker for 2 s .*keeps every finished batch") as info:
                sweep(B, client, path, progress=kill_the_worker, worker_timeout=2)
            assert time.perf_counter() - t0 < 45
        kept = int(re.search(r"\((\d) of 3\)", str(info.value)).group(1))
        part = open_sweep(path)
        assert 1 <= kept < 3 and (part.status != PENDING).sum() == kept * BATCH  # the finished batches kept
        assert not (path / st.LOCK).exists()
        monkeypatch.setenv("REDKIN_WORKER_TIMEOUT", "1.5")
        t0 = time.perf_counter()
        rc = main(["sweep", "B", "--out", str(path), "--designs", str(D), "--batch", str(BATCH), "--objectives",
                   ",".join(OBJ), "--scheduler", address, "--resume"])
        err = one_line(capsys)
        assert rc == 1 and "no worker for 1.5 s" in err and f"({kept} of 3)" in err and time.perf_counter() - t0 < 30
        assert main(["sweep", "B", "--out", str(path), "--designs", str(D), "--scheduler", address, "--resume",
                     "--worker-timeout", "-1"]) == 2
        assert "--worker-timeout: expected seconds" in one_line(capsys)
    finally:
        if worker.poll() is None:
            worker.kill()
            worker.wait()
        cluster.close()


# ---------------------------------------------------------------- case 5: a full disk while the store is created


def test_a_full_disk_while_creating_the_store_is_one_line_and_leaves_nothing(B, tmp_path, capsys, monkeypatch):
    import errno

    import zarr.storage._local as local

    put, calls = local._put, []

    def full_disk(path, value, exclusive=False):  # the 5th write finds the disk full, the others are slow
        calls.append(path)
        if len(calls) == 5:
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        time.sleep(0.05)
        return put(path, value, exclusive)

    monkeypatch.setattr(local, "_put", full_disk)
    monkeypatch.setattr("redkin.explore.sweep.dask_client", lambda *a, **k: pytest.fail("a cluster started"))
    out = tmp_path / "full.zarr"
    rc = main(["sweep", "B", "--out", str(out), "--designs", "400", "--batch", "2"])
    err = one_line(capsys)
    assert rc == 1 and "No space left on device" in err and str(out) in err
    time.sleep(0.5)  # writes that were in flight have ended
    assert not list(tmp_path.iterdir())  # no store, no temporary


# ---------------------------------------------------------------- case 6: output paths first, Ctrl-C


def test_out_through_a_symlink_is_checked_before_any_cluster(B, engine, tmp_path, capsys, monkeypatch):
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "link").symlink_to(real)
    assert cli_sweep(engine, tmp_path / "link") == 0
    capsys.readouterr()
    assert st.is_store(real) and open_sweep(tmp_path / "link").complete
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    monkeypatch.setattr("redkin.explore.sweep.dask_client", lambda *a, **k: pytest.fail("a cluster started"))
    assert main(["sweep", "B", "--out", str(tmp_path / "dangling"), "--designs", "4"]) == 2
    assert "symbolic link" in one_line(capsys)


def test_ctrl_c_of_a_sweep_is_one_line(tmp_path):
    import signal

    out = tmp_path / "c.zarr"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")])}
    p = subprocess.Popen([sys.executable, "-m", "redkin.cli", "sweep", "B", "--out", str(out), "--designs", "4000",
                          "--batch", "4", "--workers", "2"], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, start_new_session=True)
    try:
        # the cluster is up, its workers busy with the first batches: 6 s in and two batches on disk (on a
        # loaded machine, or beside another test worker, 6 s alone can still be the workers' imports)
        t0, chunks = time.monotonic(), out / "status" / "c"
        while p.poll() is None and time.monotonic() - t0 < 120 and not (
                time.monotonic() - t0 >= 6.0 and chunks.is_dir() and len(list(chunks.iterdir())) >= 2):
            time.sleep(0.05)
        assert p.poll() is None, p.communicate()
        os.killpg(p.pid, signal.SIGINT)  # as a terminal does: the whole process group
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert p.returncode == 130 and err.strip() == "redkin sweep: interrupted", err[-2000:]


# ---------------------------------------------------------------- case 8: the name optimize builds


def test_optimize_of_a_model_with_a_64_character_name_writes_a_valid_optimum(B, tmp_path, capsys):
    from redkin.design import derived_name
    from redkin.io import load_model, save_model
    from redkin.model import NAME_PATTERN

    long = "B" + "x" * 63
    assert derived_name("B", "-optimum") == "B-optimum"
    for name in (long, long[:-1] + "y", "B" * 56, "B" * 57):
        d = derived_name(name, "-optimum")
        assert NAME_PATTERN.fullmatch(d) and len(d) <= 64 and d.endswith("-optimum")
    assert derived_name(long, "-optimum") != derived_name(long[:-1] + "y", "-optimum")  # kept apart
    assert derived_name("B" * 56, "-optimum") == "B" * 56 + "-optimum"
    path = tmp_path / "long.toml"
    save_model(B.replace(name=long), path)
    rc = main(["optimize", str(path), "--maxiter", "2", "--out", str(tmp_path / "opt")])
    capsys.readouterr()
    assert rc == 0
    optimum = load_model(tmp_path / "opt" / "optimum.toml")
    assert optimum.name == derived_name(long, "-optimum") and optimum.name.startswith("B" + "x" * 46)


# ---------------------------------------------------------------- case 7: --max-memory and SIGTERM of a big sweep


def _cli(args, **kw):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")])}
    return subprocess.Popen([sys.executable, "-m", "redkin.cli", *args], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def _wait_with_peak_rss(p, timeout: float) -> tuple[str, int]:
    """(stderr, peak RSS [B]) of the CLI process p once it has ended, within ``timeout`` s (then killed).
    os.wait4 gives that child's own rusage: RUSAGE_CHILDREN is the largest of every child this test process
    ever waited for (a docs build or a physics worker earlier in the same pytest worker)."""
    deadline = time.monotonic() + timeout
    try:
        while time.monotonic() < deadline:
            pid, status, usage = os.wait4(p.pid, os.WNOHANG)
            if pid:
                p.returncode = os.waitstatus_to_exitcode(status)
                return p.stderr.read(), usage.ru_maxrss * 1024  # Linux: KiB
            time.sleep(0.05)
        raise AssertionError(f"the CLI did not end within {timeout} s")
    finally:
        if p.returncode is None:  # today's main: it draws 10^8 designs (9.5 GB) instead
            p.kill()
            p.wait()


def test_a_sweep_over_max_memory_is_refused_before_any_design_is_drawn(tmp_path):
    t0 = time.perf_counter()
    p = _cli(["sweep", "B", "--out", str(tmp_path / "big.zarr"), "--designs", "100000000", "--max-memory", "500M"])
    err, rss = _wait_with_peak_rss(p, 60)
    assert p.returncode == 2 and len(err.strip().splitlines()) == 1, err
    assert "a sweep of 100000000 designs (the designs and their stored values on this machine) needs about" in err
    assert "500.0 MiB allowed" in err
    assert rss < 1.5e9 and time.perf_counter() - t0 < 60 and not (tmp_path / "big.zarr").exists()
    from redkin.explore.sweep import sweep_bytes

    # the estimate: 10^8 designs of 4 variables hold at least the designs themselves (3.2 GB) twice
    assert sweep_bytes(10**8, 4, 3, 2) >= 2 * 10**8 * 4 * 8


def test_sigterm_ends_a_big_sweep_within_seconds(tmp_path):
    import signal

    p = _cli(["sweep", "B", "--out", str(tmp_path / "big.zarr"), "--designs", "20000000", "--max-memory", "8G",
              "--workers", "1"])
    try:
        time.sleep(4.0)  # drawing the designs, writing the store or starting the cluster
        t0 = time.perf_counter()
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=30)
        took = time.perf_counter() - t0
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == 143 and err.strip().endswith("redkin sweep: terminated"), err[-2000:]
    assert took < 10


# ---------------------------------------------------------------- fresh-eyes cases 3-6, b: edited attributes


def golden_copy(golden, tmp_path, name="c.zarr"):
    """A copy of the golden store (no lock: the golden sweep released it)."""
    import shutil

    path = tmp_path / name
    shutil.copytree(golden.store, path)
    return path


def test_null_attributes_are_one_line_naming_the_store(golden, engine, tmp_path, capsys):
    path = golden_copy(golden, tmp_path)
    meta = json.loads((path / "zarr.json").read_text())
    meta["attributes"] = None
    (path / "zarr.json").write_text(json.dumps(meta))
    assert main(["atlas", str(path), "--out", str(tmp_path / "a")]) == 2
    err = one_line(capsys)
    assert str(path) in err and "not a readable redkin sweep store" in err and "attribute table" in err
    assert not (tmp_path / "a").exists()
    assert cli_sweep(engine, path, "--resume") == 2
    err = one_line(capsys)
    assert str(path) in err and "attribute table" in err and "is not empty" not in err


@pytest.mark.parametrize("key, value", [("runs", "x"), ("runs", -1), ("runs", 1.5), ("every_chunk", False),
                                        ("every_chunk", "yes"), ("field_fingerprints", [])])
def test_every_store_attribute_is_validated_on_open(golden, engine, tmp_path, capsys, key, value):
    path = golden_copy(golden, tmp_path)
    edit_attrs(path, lambda a: a.update({key: value}))
    assert main(["atlas", str(path), "--out", str(tmp_path / "a")]) == 2
    err = one_line(capsys)
    assert str(path) in err and f"attribute {key} is {value!r}" in err and not (tmp_path / "a").exists()
    assert cli_sweep(engine, path, "--resume") == 2
    err = one_line(capsys)
    assert str(path) in err and f"attribute {key}" in err


def test_an_ok_design_without_a_value_is_damage_never_a_result(B, golden, engine, tmp_path, capsys):
    path = golden_copy(golden, tmp_path)
    assert (golden.status[2:4] == OK).all()  # the batch whose chunk is lost
    edit_attrs(path, lambda a: a.pop("every_chunk"))  # as an earlier redkin wrote it: a missing chunk is allowed
    (path / "values" / "gfni" / "c" / "1").unlink()  # read as NaN, its status still ok
    rc = main(["atlas", str(path), "--out", str(tmp_path / "a")])
    err = one_line(capsys)
    assert rc == 2 and "values/gfni of designs 3-4 is not finite although their status is ok" in err
    assert not (tmp_path / "a").exists()
    res = sweep(B, engine, path, resume=True)
    assert res.batches == 1 and res.evaluations == BATCH  # that batch is pending again
    assert np.array_equal(res.objectives["gfni"], serial_gfni(B, res.designs))


@pytest.mark.parametrize("text, why", [("{not json", "zarr.json cannot be read"),
                                       (None, "format is 'redkin-sweep/9'")])
def test_resume_of_an_unreadable_store_says_why(golden, engine, tmp_path, capsys, text, why):
    path = golden_copy(golden, tmp_path)
    if text is None:
        edit_attrs(path, lambda a: a.update(format="redkin-sweep/9"))
    else:
        (path / "zarr.json").write_text(text)
    assert cli_sweep(engine, path, "--resume") == 2
    err = one_line(capsys)
    assert str(path) in err and "not a readable redkin sweep store" in err and why in err
    assert "use --resume" not in err


def test_store_messages_agree_in_number(golden, engine, tmp_path, capsys):
    path = golden_copy(golden, tmp_path)
    edit_attrs(path, lambda a: a["settings"].update(seed=7))
    assert cli_sweep(engine, path, "--resume") == 2
    assert "settings field seed no longer matches the fingerprint" in one_line(capsys)
    edit_attrs(path, lambda a: a["settings"].update(seed=0))
    (path / "values" / "gfni" / "c" / "1").unlink()
    assert cli_sweep(engine, path, "--resume") == 0
    out = capsys.readouterr().out
    assert f"{BATCH} designs evaluated in 1 batch," in out


# ---------------------------------------------------------------- fresh-eyes case 11: Ctrl-C while the store is created


def test_an_interrupt_while_the_store_is_created_leaves_no_temporary(B, tmp_path, monkeypatch):
    import threading

    import zarr.storage._local as local

    put, write_x, calls = local._put, st.write_x, []

    def slow_put(path, value, exclusive=False):
        time.sleep(0.01)
        return put(path, value, exclusive)

    def interrupted_write_x(group, lo, X):  # the 2nd block: Ctrl-C while its chunk writes are in flight
        calls.append(lo)
        if len(calls) < 2:
            return write_x(group, lo, X)
        threading.Thread(target=write_x, args=(group, lo, X), daemon=True).start()
        time.sleep(0.02)
        raise KeyboardInterrupt

    monkeypatch.setattr(local, "_put", slow_put)
    monkeypatch.setattr(st, "write_x", interrupted_write_x)
    X = np.random.default_rng(0).random((2 * st.X_BLOCK * 2, 4))
    settings = {"model": "B", "objectives": ["gfni"], "count": X.shape[0]}
    with pytest.raises(KeyboardInterrupt):
        st.create_store(tmp_path / "k.zarr", settings, X, 2, ["gfni"], 3)
    time.sleep(1.5)  # every write that was in flight has ended
    assert not list(tmp_path.iterdir())  # no store, no temporary


# ---------------------------------------------------------------- fresh-eyes case 7: the memory of an atlas


def test_the_2d_front_is_the_brute_force_one_also_with_ties():
    from redkin.explore.pareto import non_dominated_2d

    rng = np.random.default_rng(3)
    for N in (0, 1, 2, 7, 60, 300):
        F = rng.integers(0, 6, size=(N, 2)).astype(float)  # many ties and duplicates
        want = np.array([not any((F[i] <= F[j]).all() and (F[i] < F[j]).any() for i in range(N))
                         for j in range(N)], bool).reshape(N)
        assert np.array_equal(non_dominated_2d(F), want), F


def test_an_atlas_over_max_memory_is_refused_before_the_store_is_read(golden, tmp_path, capsys, monkeypatch):
    from redkin.explore import atlas

    monkeypatch.setattr(st, "read_store", lambda *a: pytest.fail("the store was read"))
    assert main(["atlas", str(golden.store), "--out", str(tmp_path / "a"), "--max-memory", "1M"]) == 2
    err = one_line(capsys)
    assert f"the atlas of {D} designs ('{golden.store}') needs about" in err and "1.0 MiB allowed" in err
    monkeypatch.setenv("REDKIN_MAX_MEMORY", "2M")  # the default limit applies as well
    assert main(["atlas", str(golden.store), "--out", str(tmp_path / "a")]) == 2
    assert "2.0 MiB allowed" in one_line(capsys) and not (tmp_path / "a").exists()
    # the estimate grows with the designs: 300000 designs of 4 variables hold at least their x and values
    assert atlas.atlas_bytes(300_000, 4, 3, 2) >= 300_000 * (4 + 2 + 6) * 8 + atlas.FIGURE_BYTES


def test_an_atlas_above_plot_points_draws_a_sample_and_keeps_the_whole_front(golden, tmp_path, monkeypatch):
    from redkin.explore import atlas

    full = atlas.write_atlas(golden.store, tmp_path / "full")
    monkeypatch.setattr(atlas, "PLOT_POINTS", 3)
    idx = atlas.plot_sample(D)
    assert idx.size == 3 and np.array_equal(idx, np.unique(idx)) and idx.max() < D
    sampled = atlas.write_atlas(golden.store, tmp_path / "sampled")
    assert [p.name for p in sampled] == [p.name for p in full]
    assert (tmp_path / "sampled" / "front.csv").read_text() == (tmp_path / "full" / "front.csv").read_text()


# ---------------------------------------------------------------- fresh-eyes cases 10, 11: signals while starting


def _signalled_sweeps(tmp_path, designs, offsets, sig, after_creation_starts: bool = False):
    """Start `redkin sweep` once per offset and send ``sig`` (to the process, as `kill` does) that many
    seconds in, or with ``after_creation_starts`` that many seconds after the store's temporary appears
    (whatever the machine's speed, the signal then lands while the store is written, not in the cluster's
    start that follows; at most 60 s of waiting): [(offset, return code, stderr, what is left beside the store)]."""
    runs = []
    for i, offset in enumerate(offsets):
        d = tmp_path / f"run{i}"
        d.mkdir()
        p = _cli(["sweep", "B", "--out", str(d / "s.zarr"), "--designs", str(designs), "--workers", "1",
                  "--max-memory", "2G"])
        try:
            t0 = time.monotonic()
            while after_creation_starts and p.poll() is None and time.monotonic() - t0 < 60 \
                    and not any(d.glob(".s.zarr.*.redkin-tmp")):
                time.sleep(0.005)
            time.sleep(offset)
            p.send_signal(sig)
            _, err = p.communicate(timeout=30)
        finally:
            if p.poll() is None:
                p.kill()
                p.wait()
        time.sleep(0.3)  # a write that was in flight has ended
        runs.append((offset, p.returncode, err, sorted(q.name for q in d.iterdir() if q.name != "s.zarr")))
    return runs


def test_a_signal_while_the_local_cluster_starts_is_one_line(tmp_path):
    import signal

    runs = _signalled_sweeps(tmp_path, 40_000, (0.5, 1.0, 1.5, 2.0, 2.5, 3.0), signal.SIGINT)
    for offset, rc, err, left in runs:
        assert rc == 130 and err.strip() == "redkin sweep: interrupted" and not left, (offset, err[-3000:], left)
    term = tmp_path / "term"
    term.mkdir()
    for offset, rc, err, left in _signalled_sweeps(term, 40_000, (1.5, 2.5), signal.SIGTERM):
        assert rc == 143 and err.strip() == "redkin sweep: terminated" and not left, (offset, err[-3000:], left)


def test_a_signal_while_a_big_store_is_created_leaves_no_temporary(tmp_path):
    import signal

    for offset, rc, err, left in _signalled_sweeps(tmp_path, 300_000, (0.0, 0.05, 0.1, 0.2), signal.SIGINT,
                                                   after_creation_starts=True):
        assert rc == 130 and not left, (offset, err[-3000:], left)


def test_a_signal_during_a_store_write_lands_after_it_and_leaves_no_temporary(tmp_path, monkeypatch):
    """The test above as it failed once in CI (SIGINT 1.3 s in left `.s.zarr.*.redkin-tmp`), made
    deterministic: a zarr call's chunk writes run on zarr's IO thread while the call waits for them. Here
    ``write_x`` stands for such a call: a thread writes a chunk 1 s later, SIGINT arrives meanwhile, the
    call waits for the thread. The interrupt must land after the call (an interrupt inside it ends the
    call early, the temporary is removed, and the late write makes it again)."""
    import signal
    import threading

    from redkin.interrupts import on_signal, reset_signals

    real = st.write_x

    def write_x(group, lo, X):
        tmp = next(tmp_path.glob(".s.zarr.*.redkin-tmp"))

        def late():
            time.sleep(1.0)
            (tmp / "x" / "c").mkdir(parents=True, exist_ok=True)
            (tmp / "x" / "c" / "late").write_bytes(b"chunk")

        writer = threading.Thread(target=late)
        writer.start()
        os.kill(os.getpid(), signal.SIGINT)
        writer.join()
        real(group, lo, X)

    monkeypatch.setattr(st, "write_x", write_x)
    previous = signal.signal(signal.SIGINT, on_signal)
    try:
        with pytest.raises(KeyboardInterrupt):
            st.create_store(tmp_path / "s.zarr", {"a": 1}, np.zeros((4, 2)), 2, ["gfni"], 3)
    finally:
        signal.signal(signal.SIGINT, previous)
        reset_signals()
    time.sleep(1.2)  # a write still in flight would have landed by now
    assert sorted(q.name for q in tmp_path.iterdir()) == []
