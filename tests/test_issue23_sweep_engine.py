"""Issue 23, the right engine for the machine: `sweep` and `pareto` run in this process unless asked
for a cluster, with the same store, resume and lock semantics; on a cluster the workers write their
batches' chunks and the client records completion; worst_best of a batch of maps is compiled.

Golden values come from outside the code under test: NumPy's own mean / argwhere / max on the same
fields, a local cluster of 2 worker processes (the engine of issue 13) for the in-process store, and
workspace.gfni of each built design.
"""

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed")
pytest.importorskip("zarr")

from redkin.design import design_problem  # noqa: E402
from redkin.explore import open_sweep, pareto_front, run_sweep  # noqa: E402
from redkin.explore import store as st  # noqa: E402
from redkin.explore.objectives import PENDING  # noqa: E402

D, BATCH = 12, 3
OBJ = ("gfni", "reach", "mean_lfni", "max_lfni")


def no_cluster(monkeypatch):
    """Any Dask client or cluster made from now on fails the test."""
    import distributed

    def refuse(*a, **k):
        pytest.fail("a Dask client or cluster was created")

    monkeypatch.setattr("redkin.explore.sweep.dask_client", refuse)
    monkeypatch.setattr("redkin.explore.pareto.dask_client", refuse)
    monkeypatch.setattr(distributed, "Client", refuse)
    monkeypatch.setattr(distributed, "LocalCluster", refuse)


def arrays(path) -> dict:
    """{name: array} of every per-design array of a store and its designs x."""
    group = st.open_store(path)
    return {n: group[n][:] for n in ["x"] + st.per_design_arrays(group)}


# ---------------------------------------------------------------- the compiled worst-best


def reference(L, grid_shape, w, tie_atol):
    """best, chosen corner (or None), finite count, mean, largest of one map by NumPy alone."""
    from numpy.lib.stride_tricks import sliding_window_view

    V = np.where(np.isnan(L), np.inf, L).reshape(grid_shape)
    for ax, k in enumerate(w):
        V = sliding_window_view(V, k, axis=ax).max(axis=-1)
    best = V.min()
    corner = tuple(np.argwhere(V <= best + tie_atol)[0]) if np.isfinite(best) else None
    f = L[np.isfinite(L)]
    return best, corner, f.size, (f.mean() if f.size else np.inf), (f.max() if f.size else np.inf)


def test_compiled_worst_best_equals_numpy_on_random_fields_with_nan_inf_and_ties():
    from redkin.kernels.worst_best import worst_best_summary_3d

    rng = np.random.default_rng(23)
    shape, w = (7, 6, 5), (3, 2, 4)
    maps = rng.random((60,) + shape) * rng.choice([1e-3, 1.0, 1e3], (60,) + shape)
    maps[10:20] = rng.integers(1, 4, (10,) + shape)  # many exact ties: the first in C order is chosen
    maps[20:25] = np.round(maps[20:25], 1) + rng.choice([0.0, 5e-10, 2e-9], (5,) + shape)  # near ties
    holes = rng.random(maps.shape)
    maps[holes < 0.15] = np.inf
    maps[(holes > 0.15) & (holes < 0.25)] = np.nan
    maps[25] = np.inf  # nothing reachable
    maps[26] = np.nan
    maps[27, :, :, :] = 2.0  # every window the same
    best, corner, count, mean, largest = worst_best_summary_3d(maps, *w, 1e-9)
    for d in range(maps.shape[0]):
        rb, rc, rn, rm, rl = reference(maps[d].ravel(), shape, w, 1e-9)
        got = (best[d], tuple(corner[d]) if corner[d, 0] >= 0 else None, count[d], mean[d], largest[d])
        assert got[0] == rb and got[1] == rc and got[2] == rn, d
        assert np.array_equal([got[3], got[4]], [rm, rl]), (d, got[3] - rm)


@pytest.mark.parametrize("n", [1, 7, 8, 9, 127, 128, 129, 136, 255, 256, 1000, 1215, 5003, 70001])
def test_compiled_mean_is_numpys_pairwise_sum_bit_for_bit(n):
    """The mean of the reachable samples: NumPy's pairwise order (a plain running sum differs)."""
    from redkin.kernels.worst_best import worst_best_summary_3d

    rng = np.random.default_rng(n)
    L = rng.random(n) * rng.choice([1e-3, 1.0, 1e3], n)
    _, _, count, mean, _ = worst_best_summary_3d(L.reshape(1, n, 1, 1), 1, 1, 1, 1e-9)
    assert count[0] == n and mean[0] == L.mean()


def test_batched_values_of_the_sweep_equal_the_per_design_reference(B):
    """batch_map_values (compiled) against map_values (workspace.worst_best, NumPy statistics) design by
    design, values, windows, status and reasons, with constraints that make some designs infeasible."""
    from redkin.design.evaluators import BatchEvaluator
    from redkin.explore.batched import batch_map_values, map_values
    from redkin.explore.objectives import value_names

    model = B.replace(design={**B.design, "constraints": {"min_reachable": 0.2, "max_lfni": 40.0}})
    problem = design_problem(model)
    names = value_names(OBJ, problem.constraints)
    rng = np.random.default_rng(7)
    X = problem.lower + rng.random((48, 4)) * (problem.upper - problem.lower)
    L = BatchEvaluator.of(problem, names).maps(X)
    L[5] = np.inf  # nothing reachable
    values, lower, upper, status, reason = batch_map_values(problem, L, names)
    assert len(set(status.tolist())) == 2  # ok and infeasible both present
    for i in range(len(X)):
        v, lo, hi, s, r = map_values(problem, L[i], names)
        assert np.array_equal(values[i], [v[k] for k in names]) and s == status[i] and r == reason[i], i
        assert np.array_equal(lower[i], lo, equal_nan=True) and np.array_equal(upper[i], hi, equal_nan=True), i


# ---------------------------------------------------------------- the engine


def test_sweep_and_pareto_run_in_this_process_without_options(B, tmp_path, monkeypatch):
    no_cluster(monkeypatch)
    res = run_sweep(B, tmp_path / "s.zarr", designs=D, batch=BATCH, objectives=OBJ, progress=False)
    assert res.complete and res.evaluations == D and (res.run == 1).all()
    front = pareto_front(B, ("gfni", "reach"), seed=0, population=6, generations=2)
    assert front.evaluations == 12 and len(front.designs) >= 1


def test_cli_sweep_without_options_creates_no_dask_client(tmp_path, monkeypatch, capsys):
    from redkin.cli import main

    no_cluster(monkeypatch)
    assert main(["sweep", "B", "--out", str(tmp_path / "c.zarr"), "--designs", "8", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["counts"]["pending"] == 0


@pytest.fixture(scope="module")
def cluster_run(B, tmp_path_factory):
    """The same sweep on a local cluster of 2 worker processes (``workers=2``): (its store, the names of
    the arrays the client wrote in this process, store._put and store._put_many)."""
    path = tmp_path_factory.mktemp("cluster") / "k.zarr"
    written, put, many = [], st._put, st._put_many
    st._put = lambda group, name, b, value: (written.append(name), put(group, name, b, value))
    st._put_many = lambda group, b, items: (written.extend(n for n, _ in items), many(group, b, items))
    try:
        res = run_sweep(B, path, designs=D, batch=BATCH, objectives=OBJ, workers=2, progress=False)
    finally:
        st._put, st._put_many = put, many
    assert res.complete
    return path, written


@pytest.fixture(scope="module")
def cluster_store(cluster_run):
    return cluster_run[0]


def test_in_process_and_cluster_stores_are_identical(B, cluster_store, tmp_path, monkeypatch):
    """Every stored array but the timings equal, bit for bit; the chunk files of the values too; and
    GFNI of each design is workspace.gfni of the built design."""
    from redkin.analysis.workspace import gfni

    no_cluster(monkeypatch)
    path = tmp_path / "p.zarr"
    run_sweep(B, path, designs=D, batch=BATCH, objectives=OBJ, progress=False)
    a, b = arrays(path), arrays(cluster_store)
    assert a.keys() == b.keys()
    for name in a:
        if name != "seconds":
            assert np.array_equal(a[name], b[name], equal_nan=a[name].dtype.kind == "f"), name
    for f in sorted((path / "values").rglob("c/*")):  # the chunk files themselves
        assert f.read_bytes() == (cluster_store / f.relative_to(path)).read_bytes(), f
    assert (a["seconds"] > 0).all() and (b["seconds"] > 0).all()
    problem = design_problem(B)
    for i in (0, 7):
        assert a["values/gfni"][i] == gfni(problem.model(a["x"][i]))[0].value


def test_on_a_cluster_the_workers_write_the_chunks_and_the_client_only_the_status(cluster_run):
    """The client's store writes are the status chunks alone (the local cluster's workers see the store
    and write every other chunk: the store is complete, tested above)."""
    path, written = cluster_run
    assert written == ["status"] * (D // BATCH)
    assert not (arrays(path)["status"] == PENDING).any()


def test_a_task_of_an_ended_run_writes_nothing(B, tmp_path):
    """A worker writes only while the client holds the lock it was given: after the lock is released (or
    held by another run) the task returns the whole result and the store is untouched."""
    from redkin.explore.objectives import value_names
    from redkin.explore.sweep import evaluate_and_store

    path = tmp_path / "e.zarr"
    problem = design_problem(B)
    names = value_names(OBJ, problem.constraints)
    X = problem.lambda0[None].repeat(4, axis=0)
    lock = st.create_store(path, {"t": 1}, X, 2, names, 3)
    holder = st.lock_text(path)
    before = sorted(p.name for p in (path / "seconds").rglob("*"))
    st.release_lock(lock)
    out = evaluate_and_store(str(path), holder, "t", B, X[:2], OBJ, names, 0, 1)
    assert out["written"] is False and out["values"].shape == (2, len(names))
    lock = st.acquire_lock(path)  # a second run of the same process: the first one's task writes nothing
    out = evaluate_and_store(str(path), holder, "t", B, X[:2], OBJ, names, 0, 1)
    assert out["written"] is False and sorted(p.name for p in (path / "seconds").rglob("*")) == before
    out = evaluate_and_store(str(path), st.lock_text(path), "t", B, X[:2], OBJ, names, 1, 1)
    assert out["written"] is True and set(out) == {"status", "evaluations", "written"}
    assert np.isfinite(st.open_store(path)["seconds"][2:4]).all() and np.isnan(st.open_store(path)["seconds"][:2]).all()
    assert (st.open_store(path)["status"][:] == PENDING).all()  # not finished until the client says so
    st.release_lock(lock)


def test_resume_after_an_interrupted_in_process_run(B, cluster_store, tmp_path, monkeypatch):
    """Ctrl-C after the second stored batch: the store keeps the finished batches, the lock is released,
    and --resume evaluates only the others, to the cluster's values."""
    no_cluster(monkeypatch)
    path = tmp_path / "r.zarr"

    def stop(done, total):
        if done >= 2 * BATCH:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(B, path, designs=D, batch=BATCH, objectives=OBJ, progress=stop)
    assert not (path / st.LOCK).exists()
    kept = open_sweep(path)
    assert (kept.status[:2 * BATCH] != PENDING).all() and (kept.status[2 * BATCH:] == PENDING).all()
    res = run_sweep(B, path, designs=D, batch=BATCH, objectives=OBJ, progress=False, resume=True)
    assert res.evaluations == D - 2 * BATCH and res.complete
    assert (res.run[:2 * BATCH] == 1).all() and (res.run[2 * BATCH:] == 2).all()
    assert np.array_equal(res.objectives["gfni"], arrays(cluster_store)["values/gfni"])


def test_a_signal_whose_interrupt_was_swallowed_ends_the_run_after_its_batch(B, tmp_path, monkeypatch):
    """SIGINT recorded by the command line's handler while its KeyboardInterrupt was lost (a Cython noexcept
    function, numcodecs writing a batch, prints and swallows it): the in-process run stops after that batch,
    the batches before it kept, the lock released (the flake of test_ctrl_c_of_an_in_process_sweep_...)."""
    import signal

    from redkin import interrupts

    no_cluster(monkeypatch)
    path = tmp_path / "s.zarr"

    def swallowed(done, total):
        if done == 2 * BATCH:
            interrupts._RECEIVED.append(int(signal.SIGINT))  # as on_signal records it; the exception lost

    try:
        with pytest.raises(KeyboardInterrupt):
            run_sweep(B, path, designs=D, batch=BATCH, objectives=OBJ, progress=swallowed)
    finally:
        interrupts.reset_signals()
    assert not (path / st.LOCK).exists()
    kept = open_sweep(path)
    assert (kept.status[:2 * BATCH] != PENDING).all() and (kept.status[2 * BATCH:] == PENDING).all()


def test_the_lock_is_refused_to_a_second_in_process_run(B, tmp_path, monkeypatch):
    """While a run holds the store (here: inside its progress callback), a second run of the same store
    is refused, and the first one finishes."""
    no_cluster(monkeypatch)
    path = tmp_path / "l.zarr"
    refused = []

    def second(done, total):
        if not refused:
            with pytest.raises(st.StoreError, match="being written by another sweep"):
                run_sweep(B, path, designs=D, batch=BATCH, objectives=OBJ, progress=False, resume=True)
            refused.append(done)

    res = run_sweep(B, path, designs=D, batch=BATCH, objectives=OBJ, progress=second)
    assert refused == [BATCH] and res.complete and not (path / st.LOCK).exists()


def test_workers_are_refused_with_a_scheduler(B, tmp_path):
    from redkin.errors import InputError

    with pytest.raises(InputError, match="--workers"):
        run_sweep(B, tmp_path / "x.zarr", designs=4, workers=2, scheduler="tcp://127.0.0.1:9", progress=False)


def test_ctrl_c_of_an_in_process_sweep_is_one_line_and_keeps_its_batches(B, tmp_path):
    """The CLI without options, interrupted by SIGINT (to the process group, as a terminal does) once
    batches are stored: exit 130, one line, the lock released, the finished batches kept (resume after an
    interrupt: test_resume_after_an_interrupted_in_process_run)."""
    import signal
    import subprocess
    import sys
    import time

    import redkin

    out = tmp_path / "i.zarr"
    args = ["sweep", "B", "--out", str(out), "--designs", "3000", "--batch", "4"]
    env = {**__import__("os").environ, "PYTHONPATH": str(Path(redkin.__file__).resolve().parents[1])}
    p = subprocess.Popen([sys.executable, "-m", "redkin.cli", *args], env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        t0 = time.monotonic()
        while not (out / "status" / "c" / "1").exists() and p.poll() is None and time.monotonic() - t0 < 120:
            time.sleep(0.05)
        assert p.poll() is None, p.communicate()
        __import__("os").killpg(p.pid, signal.SIGINT)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            __import__("os").killpg(p.pid, signal.SIGKILL)
    assert p.returncode == 130 and err.strip() == "redkin sweep: interrupted", err[-2000:]
    assert not (out / st.LOCK).exists()
    kept = open_sweep(out)
    done = int((kept.status != PENDING).sum())
    assert 8 <= done < 3000 and done % 4 == 0
