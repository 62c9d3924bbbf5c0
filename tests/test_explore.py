"""Issue 13: design-space sweeps, Pareto fronts and atlases on Dask (redkin.explore).

One LocalCluster of 2 worker processes serves the module; sweeps are a dozen designs of B.
Golden values come from a serial loop of redkin.analysis.workspace.gfni over the stored designs (the
analysis API, outside the engine), never from the sweep's own code.
"""

import json
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed")
pytest.importorskip("zarr")

from distributed import Client, LocalCluster  # noqa: E402

from redkin.cli import main  # noqa: E402
from redkin.errors import InputError, NoUsableDataError  # noqa: E402
from redkin.explore import open_sweep, pareto_front, run_sweep, write_atlas  # noqa: E402
from redkin.explore import store as st  # noqa: E402
from redkin.explore.objectives import OK, PENDING  # noqa: E402
from redkin.explore.pareto import non_dominated  # noqa: E402
from redkin.explore.samplers import grid_counts, grid_designs  # noqa: E402
from redkin.io import design_problem  # noqa: E402
from redkin.analysis.workspace import gfni  # noqa: E402

D, BATCH = 12, 2
OBJ = ("gfni", "reach", "mean_lfni")


@pytest.fixture(scope="module")
def cluster():
    c = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                     scheduler_kwargs={"dashboard_address": ":0"}, silence_logs=logging.CRITICAL)
    yield c
    c.close()


@pytest.fixture(scope="module")
def address(cluster):
    return cluster.scheduler_address


def serial(B, X):
    """A serial loop of workspace.gfni over the designs: (gfni, reach, mean LFNI, window lower, upper)."""
    problem = design_problem(B)
    rows = []
    for x in X:
        res, wmap = gfni(problem.model(x))
        rows.append((res.value, wmap.reachable_fraction, wmap.mean_lfni(), res.lower, res.upper))
    return rows


def same(a, b):
    """Bit for bit, with inf == inf and NaN == NaN."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and bool(np.all((a == b) | (np.isnan(a) & np.isnan(b))))


def assert_serial(res, B):
    rows = serial(B, res.designs)
    assert same(res.objectives["gfni"], [r[0] for r in rows])
    assert same(res.objectives["reach"], [r[1] for r in rows])
    assert same(res.objectives["mean_lfni"], [r[2] for r in rows])
    assert same(res.window_lower, [r[3] for r in rows]) and same(res.window_upper, [r[4] for r in rows])
    assert ((res.status == OK) == np.isfinite([r[0] for r in rows])).all()  # B has no constraints


@pytest.fixture(scope="module")
def first(address, B, tmp_path_factory):
    path = tmp_path_factory.mktemp("sweep") / "B.zarr"
    res = run_sweep(B, path, designs=D, batch=BATCH, objectives=OBJ, scheduler=address, progress=False)
    return res


def test_sweep_equals_a_serial_loop_of_gfni(first, B):
    assert first.complete and first.evaluations == D and first.designs.shape == (D, 4)
    problem = design_problem(B)
    assert ((first.designs >= problem.lower) & (first.designs <= problem.upper)).all()
    assert_serial(first, B)
    again = open_sweep(first.store)  # what the store holds is what the run returned
    for k in OBJ:
        assert same(again.objectives[k], first.objectives[k])
    assert again.settings["seed"] == 0 and again.settings["model_hash"] == st.document_hash(B)


def test_killing_a_worker_mid_sweep_gives_identical_results(first, cluster, address, B, tmp_path):
    import threading

    killed, stop = [], threading.Event()
    with Client(address, timeout=10) as spy:
        pids = spy.run(os.getpid)
        scheduler = cluster.scheduler  # in this process: read its state, no Client call off the main thread

        def kill_a_busy_worker():  # SIGKILL the first worker seen running a batch of this sweep
            while not stop.is_set() and not killed:
                busy = [w for w, ws in list(scheduler.workers.items())
                        if any("redkin-sweep" in str(ts.key) for ts in list(ws.processing))]
                if busy:
                    os.kill(pids[busy[0]], signal.SIGKILL)
                    killed.append(pids[busy[0]])
                time.sleep(0.005)

        killer = threading.Thread(target=kill_a_busy_worker)
        killer.start()
        try:
            res = run_sweep(B, tmp_path / "k.zarr", designs=D, batch=BATCH, objectives=OBJ, scheduler=address,
                            progress=False)
        finally:
            stop.set()
            killer.join()
        assert killed and res.complete and res.evaluations >= D
        assert_serial(res, B)
        for k in OBJ:
            assert same(res.objectives[k], first.objectives[k])
        assert same(res.window_lower, first.window_lower)
        spy.wait_for_workers(2, timeout=60)  # the nanny restarts the killed worker for the next tests
        assert killed[0] not in spy.run(os.getpid).values()


def test_interrupt_then_resume_recomputes_no_finished_batch(first, address, B, tmp_path):
    path = tmp_path / "r.zarr"

    def stop(done, total):
        if done >= 2 * BATCH:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(B, path, designs=D, batch=BATCH, objectives=OBJ, scheduler=address, progress=stop)
    assert not (path / st.LOCK).exists()  # the lock goes with the run
    part = open_sweep(path)
    done = part.status != PENDING
    assert 2 * BATCH <= done.sum() < D and not part.complete
    for k in OBJ:  # every finished batch is readable, with its final values
        assert same(part.objectives[k][done], first.objectives[k][done])
    res = run_sweep(B, path, designs=D, batch=BATCH, objectives=OBJ, scheduler=address, progress=False, resume=True)
    assert res.evaluations == int((~done).sum())  # designs evaluated on the workers by this run
    assert (res.run[done] == 1).all() and (res.run[~done] == 2).all()  # finished batches kept, not redone
    assert same(res.seconds[done], part.seconds[done])
    for k in OBJ:
        assert same(res.objectives[k], first.objectives[k])
    res3 = run_sweep(B, path, designs=D, batch=BATCH, objectives=OBJ, scheduler=address, progress=False, resume=True)
    assert res3.evaluations == 0 and res3.batches == 0


def test_a_store_of_other_settings_is_refused(first, B, A, capsys):
    with pytest.raises(st.StoreError, match="belongs to another sweep"):
        run_sweep(B, first.store, designs=D, batch=BATCH, objectives=OBJ, seed=1, resume=True, progress=False)
    with pytest.raises(st.StoreError, match="model: stored 'B'.*this run 'A'"):
        run_sweep(A, first.store, designs=D, batch=BATCH, objectives=OBJ, resume=True, progress=False)
    t0 = time.perf_counter()
    rc = main(["sweep", "B", "--out", str(first.store), "--designs", str(D), "--objectives", "gfni", "--resume"])
    err = capsys.readouterr().err
    assert rc == 2 and "belongs to another sweep" in err and len(err.strip().splitlines()) == 1
    assert main(["sweep", "B", "--out", str(first.store), "--designs", str(D)]) == 2  # neither --resume nor --overwrite
    assert "use --resume" in capsys.readouterr().err
    assert time.perf_counter() - t0 < 30  # refused before any cluster starts


def test_two_sweeps_never_write_one_store(first, B, tmp_path):
    lock = st.acquire_lock(first.store)  # a live sweep (this process) holds the store
    try:
        with pytest.raises(st.StoreError, match="being written by another sweep"):
            st.acquire_lock(first.store)
    finally:
        st.release_lock(lock)
    assert not lock.exists()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    lock.write_text(json.dumps({"pid": dead.pid, "host": __import__("socket").gethostname(), "started": "1"}))
    taken = st.acquire_lock(first.store)  # a stale lock (its process gone) is taken over
    assert json.loads(taken.read_text())["pid"] == os.getpid()
    st.release_lock(taken)


def test_a_store_created_meanwhile_is_never_replaced(tmp_path, monkeypatch):
    path = tmp_path / "race.zarr"
    lock = st.create_store(path, {"a": 1}, np.zeros((4, 2)), 2, ["gfni"], 3)
    st.release_lock(lock)
    monkeypatch.setattr(st, "check_new_store", lambda p, overwrite=False: Path(p))  # as if it appeared after the check
    with pytest.raises(st.StoreError, match="created by another sweep meanwhile"):
        st.create_store(path, {"a": 2}, np.ones((4, 2)), 2, ["gfni"], 3)
    assert st.open_store(path).attrs["settings"] == {"a": 1} and not (path / st.LOCK).exists()
    assert not [q for q in tmp_path.iterdir() if q.name.startswith(".")]  # no temporary left behind


def test_unreachable_scheduler_is_one_line_within_seconds(tmp_path, capsys):
    t0 = time.perf_counter()
    rc = main(["sweep", "B", "--out", str(tmp_path / "u.zarr"), "--designs", "4", "--scheduler", "tcp://127.0.0.1:9"])
    err = capsys.readouterr().err
    assert rc == 2 and "no Dask scheduler answers at tcp://127.0.0.1:9" in err and len(err.strip().splitlines()) == 1
    assert time.perf_counter() - t0 < 20
    assert not (tmp_path / "u.zarr").exists()
    assert main(["sweep", "B", "--out", str(tmp_path / "v.zarr"), "--scheduler", "not an address"]) == 2
    assert main(["sweep", "B", "--out", str(tmp_path / "w.zarr"), "--designs", "4", "--grid", "3"]) == 2


def test_no_feasible_design_is_said_plainly(address, tmp_path, capsys):
    from redkin.models import __file__ as models

    text = Path(models).with_name("B.toml").read_text() + "\n[design.constraints]\nmin_reachable = 1.0\n"
    path = tmp_path / "B-impossible.toml"
    path.write_text(text)
    rc = main(["sweep", str(path), "--out", str(tmp_path / "n.zarr"), "--designs", "4", "--batch", "2",
               "--scheduler", address])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1 and "no feasible design among 4 (4 infeasible, 0 failed)" in err[0]
    res = open_sweep(tmp_path / "n.zarr")  # the values are kept as data
    assert (res.constraints == {}) and (res.status == 1).all() and (res.objectives["reach"] < 1).all()
    assert all("min_reachable" in r for r in res.reasons)
    with pytest.raises(NoUsableDataError):
        write_atlas(res, tmp_path / "atlas")


def test_grid_sampler_spec():
    names = ("a", "b", "c")
    assert grid_counts("3", names) == (3, 3, 3) and grid_counts("b=4", names) == (1, 4, 1)
    assert grid_counts([2, 3, 1], names) == (2, 3, 1)
    X = grid_designs([0, 0, 0], [1, 2, 3], [0.5, 1.0, 1.5], (1, 3, 1))
    assert X.tolist() == [[0.5, 0.0, 1.5], [0.5, 1.0, 1.5], [0.5, 2.0, 1.5]]
    for bad in ("x=3", "2,2", "0", "a=-1"):
        with pytest.raises(InputError):
            grid_counts(bad, names)


def test_non_dominated_against_a_brute_force_loop():
    F = np.random.default_rng(3).integers(0, 6, size=(60, 2)).astype(float)
    expect = [not any((F[i] <= F[j]).all() and (F[i] < F[j]).any() for i in range(len(F))) for j in range(len(F))]
    assert non_dominated(F).tolist() == expect


def test_pareto_front_holds_the_paper_optimum_or_better(address, B):
    """The paper's lambda* = B's [design.variables] defaults, injected into the first population (said so
    in the result): the front (non-dominated over every evaluated design) must hold a design at least as
    good in GFNI at no smaller reach. A small run; the full CLI run is in docs/sweeps.md."""
    problem = design_problem(B)
    ref, wmap = gfni(problem.model(np.array([0.90, 0.60, 1.54, 0.40])))  # Eq. (32)
    res = pareto_front(B, ("gfni", "reach"), seed=0, scheduler=address, population=8, generations=3)
    assert np.allclose(res.initial, [[0.90, 0.60, 1.54, 0.40]])
    assert res.evaluations >= 8 and res.designs.shape[1] == 4
    hit = (res.values[:, 0] <= ref.value) & (res.values[:, 1] >= wmap.reachable_fraction)
    assert hit.any()
    F = np.c_[res.evaluated_values[:, 0], -res.evaluated_values[:, 1]][res.evaluated_status == OK]
    for g, r in res.values:  # no evaluated ok design dominates a front member
        assert not ((F[:, 0] <= g) & (F[:, 1] <= -r) & ((F[:, 0] < g) | (F[:, 1] < -r))).any()


def test_atlas_of_a_sweep(first, tmp_path):
    files = write_atlas(first.store, tmp_path / "atlas")
    names = {p.name for p in files}
    assert {"index.html", "status.png", "gfni.png", "reach.png", "mean_lfni.png", "front.png", "front.csv"} <= names
    page = (tmp_path / "atlas" / "index.html").read_text()
    assert "data:image/png;base64," in page and "http" not in page.replace("http-equiv", "")
    rows = (tmp_path / "atlas" / "front.csv").read_text().strip().splitlines()[1:]
    ok = first.status == OK
    for row in rows:  # every front row is an ok design that no ok design dominates
        g, r = float(row.split(",")[4]), float(row.split(",")[5])
        G, R = first.objectives["gfni"][ok], first.objectives["reach"][ok]
        assert not ((G <= g) & (R >= r) & ((G < g) | (R > r))).any()


def test_all_position_and_constraints_of_one_design(B):
    """design_values against the analysis API: the all-position mean from indices.all_position_indices,
    the feasible verdict from ModelDesignProblem.evaluate (the optimiser's rules), on B with constraints."""
    from redkin.explore.objectives import INFEASIBLE, design_values, value_names
    from redkin.analysis.indices import all_position_indices

    model = B.replace(design={**B.design, "constraints": {"min_reachable": 0.19, "max_travel": 0.3}})
    problem = design_problem(model)
    statuses = []
    objectives = ("gfni", "all_position", "travel")
    names = value_names(objectives, problem.constraints)
    assert names == ("gfni", "all_position", "travel", "reach")
    for x in ([0.9, 0.6, 1.54, 0.4], [0.5, 0.3, 1.0, 0.8]):
        x = np.array(x)
        values, lo, hi, status, reason = design_values(problem, x, objectives, names)
        built = problem.model(x)
        res, wmap = gfni(built)
        ap = all_position_indices(built, wmap.grid.points())
        assert values["all_position"] == pytest.approx(ap.all_position[wmap.reachable].mean(), rel=1e-12)
        q = wmap.q[wmap.reachable]
        assert values["travel"] == pytest.approx((q.max(axis=0) - q.min(axis=0)).max(), rel=1e-12)
        _, report = problem.evaluate(x)
        assert (status == OK) == report["feasible"]
        if status == INFEASIBLE:
            assert "max_travel" in reason
        statuses.append(status)
    assert statuses == [OK, INFEASIBLE]  # lambda* travels 0.298 m, the other design 0.307 m


def test_design_points_equal_the_design_builder():
    """explore.batched.DesignPoints against io.design_builder on random designs of every shipped model
    with a [design] table: the joint centres bit for bit where it applies (A, B), None where it does not."""
    from redkin.explore.batched import DesignPoints
    from redkin.io import load_model, shipped_models

    applied = []
    rng = np.random.default_rng(11)
    for name in shipped_models():
        model = load_model(name)
        if not model.design.get("variables"):
            continue
        points = DesignPoints.of(model)
        if points is None:
            continue
        applied.append(name)
        problem = design_problem(model)
        X = problem.lower + rng.random((16, problem.lower.size)) * (problem.upper - problem.lower)
        X[0] = problem.lambda0
        A, Bp = points(X)
        for x, a, b in zip(X, A, Bp):
            built = problem.build(x)
            assert np.array_equal(a, built.platform_points) and np.array_equal(b, built.base_points), name
    assert applied == ["A", "B"]  # the joint-chain models keep design_builder (rotations, joint points)


def test_a_batched_batch_equals_gfni_design_by_design(B):
    """evaluate_batch's batched path (one kernel call) against workspace.gfni of each built design and the
    per-design path, bit for bit, with constraints, designs outside the bounds (FAILED by the builder)."""
    from redkin.explore.objectives import FAILED, INFEASIBLE, _evaluator, evaluate_batch, value_names

    model = B.replace(design={**B.design, "constraints": {"min_reachable": 0.2, "max_lfni": 40.0}})
    problem = design_problem(model)
    objectives = ("gfni", "reach", "mean_lfni", "max_lfni")
    names = value_names(objectives, problem.constraints)
    rng = np.random.default_rng(5)
    X = problem.lower + rng.random((40, 4)) * (problem.upper - problem.lower)
    X[:4] *= [[1.2], [0.7], [1.0], [1.0]]  # two outside the bounds
    from redkin.kernels.backend import compiled

    assert (_evaluator("t-batched", problem, names) is not None) == compiled()
    fast = evaluate_batch("t-batched", model, X, objectives, names)
    slow = evaluate_batch("t-batched", model, X, objectives, names, batched=False)
    for k in ("values", "lower", "upper", "status", "reason"):
        assert same(fast[k], slow[k]) if k not in ("status", "reason") else (fast[k] == slow[k]).all(), k
    assert fast["evaluations"] == 40 and (fast["status"][:2] == FAILED).all()
    assert {OK, INFEASIBLE} <= set(fast["status"][2:].tolist())
    for i in range(2, 40):  # the analysis API, outside the engine
        res, wmap = gfni(problem.model(X[i]))
        L = wmap.lfni[np.isfinite(wmap.lfni)]
        assert same(fast["values"][i], [res.value, wmap.reachable_fraction, wmap.mean_lfni(), L.max() if L.size else np.inf])
        assert same(fast["lower"][i], res.lower) and same(fast["upper"][i], res.upper)
    assert _evaluator("t-batched", problem, value_names(("gfni", "travel"), {})) is None  # travel needs q


def test_a_task_runs_on_the_backend_the_client_chose(B, monkeypatch):
    """A Dask worker does not see the client's --backend: evaluate_batch applies the one it is given
    for the task, and restores the worker's own afterwards."""
    from redkin.explore import objectives
    from redkin.kernels.backend import backend, set_backend

    seen = []

    class Seen(Exception):
        pass

    def probe(key, model):
        seen.append(backend())
        raise Seen

    monkeypatch.setattr(objectives, "_problem", probe)
    set_backend("numba")
    try:
        with pytest.raises(Seen):
            objectives.evaluate_batch("k", B, [[1.0, 1.0, 1.0, 1.0]], OBJ, OBJ, backend="numpy")
        assert seen == ["numpy"] and backend() == "numba"
    finally:
        set_backend(None)
