"""Design-space sweeps (issue 13, engines of issue 23): every design of a model's [design] variables,
evaluated on its workspace grid, stored batch by batch in a zarr store that a later run resumes.

    result = run_sweep(load_model("B"), "B.zarr", designs=4096, seed=0)          # in this process
    result = run_sweep(load_model("B"), "B.zarr", designs=4096, workers=2)       # a local Dask cluster
    again = open_sweep("B.zarr")            # the same SweepResult from the store

By default the batches are evaluated in this process (:func:`redkin.explore.objectives.evaluate_batch`)
and each is written as it completes. On a cluster each batch is one Dask task
(:func:`evaluate_and_store`): a worker that sees the store writes its batch's chunks, and the client,
which holds the store's lock, writes the batch's ``status`` last (the record that it is finished).
The stored values are the same whatever the engine. ``resume=True`` evaluates only the batches the
store does not hold finished, after checking that the store belongs to the same model and settings.
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import __version__
from ..errors import InputError, NoUsableDataError
from ..kernels.backend import backend
from ..model import Manipulator
from ..outputs import raise_if_interrupted
from ..validate import count, seed_value
from . import store as st
from .engine import checked_workers, dask_client, in_process, total_threads
from .objectives import DEFAULT_OBJECTIVES, FAILED, INFEASIBLE, OK, PENDING, STATUS_NAMES, checked_objectives, value_names
from .samplers import MAX_DESIGNS, SAMPLERS, grid_counts, grid_designs, sample_designs

#: Designs of a sweep when neither designs nor grid is given.
DEFAULT_DESIGNS = 256
#: Largest default batch: the client writes ~20-55 ms per batch (8 chunks) whatever its size, so a
#: single writer keeps up with about DEFAULT_MAX_BATCH / 40 ms designs/s (benchmarks/bench_sweep.py);
#: a batch of 256 designs of B takes ~0.15-0.35 s on a worker (explore.batched), the write ~10-20 % of it.
DEFAULT_MAX_BATCH = 256
#: Largest default batch when a worker evaluates a batch in one kernel call (explore.batched): 1024
#: designs of B take ~0.6-1.4 s, the write ~5 % of it (10^5 designs: 42 s against 53 s with 256).
DEFAULT_MAX_BATCH_BATCHED = 1024
#: Largest batch (designs per task and per chunk).
MAX_BATCH = 100_000


class SweepStopped(NoUsableDataError):
    """The cluster could not evaluate a batch; the finished batches stay in the store (exit 1)."""


@dataclass(frozen=True, eq=False)
class SweepResult:
    """A sweep as stored.

    designs : (D, k) design values, in the order of ``names`` (the model's [design.variables]);
    objectives : {name: (D,)} every requested objective (+inf where none: see ``status``);
    constraints : {name: (D,)} the constrained values of [design.constraints] not among the objectives;
    window_lower, window_upper : (D, n) the GFNI window of each design (NaN where none);
    status : (D,) int8, objectives.STATUS_NAMES (-1 pending: not evaluated yet); reasons : (D,) str;
    run : (D,) which run evaluated each design; seconds : (D,) evaluation time per design [s];
    settings : dict (model identity, grid, window, objectives, sampler, seed, ...); store : the path;
    evaluations : designs evaluated by this run (0 for :func:`open_sweep`).
    """

    designs: np.ndarray
    names: tuple
    objectives: dict
    constraints: dict
    window_lower: np.ndarray
    window_upper: np.ndarray
    status: np.ndarray
    reasons: np.ndarray
    run: np.ndarray
    seconds: np.ndarray
    settings: dict
    store: Path | None = None
    evaluations: int = 0
    batches: int = 0
    wall_seconds: float = field(default=float("nan"))

    @property
    def feasible(self) -> np.ndarray:
        return self.status == OK

    @property
    def complete(self) -> bool:
        return bool((self.status != PENDING).all())

    def counts(self) -> dict:
        """{status name: number of designs}."""
        return {name: int(np.count_nonzero(self.status == code)) for code, name in STATUS_NAMES.items()}


def sweep_bytes(D: int, k: int, n: int, values: int, batch: int = 1) -> float:
    """Bytes the client of a sweep of D designs holds at most [B]: the designs (D, k) twice (drawn and
    the batches sent), and every per-design array of the store twice (as read and in the SweepResult:
    ``values`` values, the window (2 n), status, reason, run, seconds), plus a task's bookkeeping per batch."""
    per_design = 2 * 8 * k + 2 * (8 * values + 16 * n + 1 + 16 + 2 + 8)
    return float(D) * per_design + 20_000.0 * math.ceil(D / max(1, batch))


def _designs(problem, designs, grid, sampler, seed, check=lambda D: None):
    """(X (D, k), sampler name, description of the design set for the settings); ``check(D)`` is called
    before any design is drawn (the memory bound)."""
    if grid is not None:
        if designs is not None:
            raise InputError("designs/grid: give one of them (a count of sampled designs, or a grid SPEC)")
        if sampler not in (None, "grid"):
            raise InputError(f"sampler: a grid SPEC is the grid sampler, got sampler {sampler!r}")
        counts = grid_counts(grid, problem.names)
        check(math.prod(counts))
        X = grid_designs(problem.lower, problem.upper, problem.lambda0, counts)
        return X, "grid", {"grid": list(counts)}
    if sampler == "grid":
        raise InputError("sampler: the grid sampler needs a grid SPEC (--grid 5 or --grid 5,5,3,3)")
    if designs is not None and not isinstance(designs, (int, np.integer, float)):
        X = np.atleast_2d(np.asarray(designs, float))
        if X.ndim != 2 or X.shape[1] != problem.lambda0.size or not np.isfinite(X).all() or not 1 <= X.shape[0] <= MAX_DESIGNS:
            raise InputError(f"designs: expected a count or a finite ({'D'}, {problem.lambda0.size}) array of "
                             f"{', '.join(problem.names)}, got shape {np.shape(designs)}")
        check(X.shape[0])
        return X, "given", {"designs_sha256": hashlib.sha256(X.tobytes()).hexdigest()}
    sampler = "sobol" if sampler is None else sampler
    if sampler not in SAMPLERS:
        raise InputError(f"sampler: expected one of {', '.join(SAMPLERS)}, got {sampler!r}")
    D = count(DEFAULT_DESIGNS if designs is None else designs, "designs", 1, MAX_DESIGNS)
    check(D)
    return sample_designs(sampler, D, problem.lower, problem.upper, seed), sampler, {"designs": D}


def sweep_settings(model: Manipulator, problem, objectives, sampler: str, seed: int, design_set: dict, D: int) -> dict:
    """Everything that decides the stored values (its hash is the store's fingerprint)."""
    ws = model.workspace
    return {
        "model": model.name, "model_hash": st.document_hash(model),
        "variables": {n: [float(lo), float(hi), float(d)] for n, lo, hi, d in
                      zip(problem.names, problem.lower, problem.upper, problem.lambda0)},
        "constraints": dict(problem.constraints),
        "grid": {"lower": ws.lower.tolist(), "upper": ws.upper.tolist(), "step": ws.step.tolist()},
        "window": ws.window.tolist(), "objectives": list(objectives), "sampler": sampler, "seed": int(seed),
        "count": int(D), **design_set,
    }


def _bar(progress, total: int, done: int, desc: str):
    if progress is True:
        from tqdm import tqdm

        return tqdm(total=total, initial=done, desc=desc, unit="design", disable=None, file=sys.stderr)
    return None


def run_sweep(model: Manipulator, store, designs=None, grid=None, sampler="sobol", seed: int = 0,
              objectives=DEFAULT_OBJECTIVES, scheduler=None, batch: int | None = None, resume: bool = False,
              progress=True, workers: int | None = None, overwrite: bool = False, max_memory=None,
              connect_timeout: float | None = None, worker_timeout: float | None = None) -> SweepResult:
    """Evaluate designs of ``model``'s [design] variables and store them (see the module docstring).

    designs : a count of sampled designs (default 256), or an explicit (D, k) array; grid : a grid SPEC
        (:func:`redkin.explore.samplers.grid_counts`) instead; sampler : 'sobol' | 'random' | 'grid'; seed.
    objectives : names of :data:`redkin.explore.objectives.OBJECTIVES` (a tuple or 'gfni,reach').
    scheduler, workers : both None (the default): in this process; ``workers`` K: a LocalCluster of K
        processes; scheduler: an address tcp://host:port, or a distributed.Client. batch : designs per
        task and per chunk (default about D / (4 x worker threads; in this process and for a local
        cluster: the available cores), at most DEFAULT_MAX_BATCH, or DEFAULT_MAX_BATCH_BATCHED where
        a batch is one kernel call: explore.batched). resume : continue ``store`` (a store of
        other settings is refused), evaluating no finished batch (a missing store is started). progress :
        True (a bar on a terminal), False, or a callable (designs stored, total) called after each stored
        batch. overwrite : replace an existing store. worker_timeout : seconds to wait while the cluster
        has no worker before the run stops (SweepStopped, the finished batches kept; default
        ``$REDKIN_WORKER_TIMEOUT``, else :data:`redkin.explore.engine.WORKER_TIMEOUT`).
    Returns the :class:`SweepResult` of the store; ``evaluations`` counts the designs this run evaluated.
    """
    from ..design import design_problem

    t0 = time.perf_counter()
    if not isinstance(model, Manipulator):
        raise InputError(f"model: expected a Manipulator, got {type(model).__name__}")
    if not model.design.get("variables"):
        raise InputError(f"MODEL: {model.name!r} has no [design.variables] table: nothing to sweep "
                         "(docs/model-files.md, section [design])")
    problem = design_problem(model, max_memory=max_memory)
    seed = seed_value(seed)
    objectives = checked_objectives(objectives)
    names = value_names(objectives, problem.constraints)
    if batch is not None:
        batch = count(batch, "batch", 1, MAX_BATCH)
    if connect_timeout is None:
        from .engine import CONNECT_TIMEOUT as connect_timeout
    from .engine import worker_timeout as checked_timeout

    timeout = checked_timeout(worker_timeout)
    from ..analysis.workspace import GFNI_BYTES_PER_SAMPLE, workspace_bytes

    problem.grid.require_memory(workspace_bytes(model, problem.grid, GFNI_BYTES_PER_SAMPLE) / problem.grid.size,
                                "one design's workspace grid", max_memory)  # before any cluster starts
    from ..errors import require_memory

    def check(D):  # before a design is drawn: the client's memory grows with the designs
        b = batch or DEFAULT_MAX_BATCH
        require_memory(sweep_bytes(D, problem.lambda0.size, problem.grid.n, len(names), b),
                       f"a sweep of {D} designs (the designs and their stored values on this machine)", max_memory)

    X, sampler, design_set = _designs(problem, designs, grid, sampler, seed, check)
    D = X.shape[0]
    settings = sweep_settings(model, problem, objectives, sampler, seed, design_set, D)
    path = Path(store)
    resuming = resume and st.is_store(path)
    if resume and not resuming and path.is_dir() and any(path.iterdir()):
        raise st.StoreError(f"STORE: {st.show(path)} is not a readable redkin sweep store: "
                            f"{st.unreadable_store(path)}; --resume continues only a store redkin sweep wrote "
                            f"(start a new --out, or {st.OVERWRITE_OPTION})")
    lock = None
    if resuming:
        group = st.open_store(path, "r+", check=True)
        st.check_settings(group, settings, path)
        if batch is not None and batch != int(group.attrs["batch"]):
            raise InputError(f"batch: the store holds batches of {group.attrs['batch']} designs; resume with "
                             f"--batch {group.attrs['batch']} or without --batch")
        lock = st.acquire_lock(path)
    else:
        st.check_new_store(path, overwrite)
    local = in_process(scheduler, workers)
    try:
        if not resuming and scheduler is None:  # the store exists before a local cluster starts
            # in this process the batches run one after another (the kernels use the threads): a
            # quarter of the designs each, not a share per worker (each batch costs a store write)
            batch = _default_batch(batch, problem, names, D, 1 if local else checked_workers(workers))
            lock = st.create_store(path, settings, X, batch, names, problem.grid.n, overwrite)
            group = st.open_store(path, "r+")
        with contextlib.nullcontext() if local else dask_client(scheduler, workers, connect_timeout) as client:
            if not resuming and lock is None:  # an existing cluster: its threads decide the batch
                batch = _default_batch(batch, problem, names, D, total_threads(client))
                lock = st.create_store(path, settings, X, batch, names, problem.grid.n, overwrite)
                group = st.open_store(path, "r+")
            batch = int(group.attrs["batch"])
            if resuming:
                _restore_designs(group, path, X, batch)
            run = int(group.attrs.get("runs", 0)) + 1
            group.attrs["runs"] = run
            group.attrs["redkin"] = __version__
            Xs = X  # the store's designs (checked against them on resume)
            todo = [b for b, done in enumerate(st.finished_batches(group, path)) if not done]
            evaluations = _evaluate(client, group, path, model, settings, objectives, names, Xs, todo, batch, run,
                                    progress, D, timeout)
    finally:
        if lock is not None:
            st.release_lock(lock)
    result = open_sweep(path)
    return _with(result, evaluations=evaluations, batches=len(todo), wall_seconds=time.perf_counter() - t0)


def _default_batch(batch, problem, names, D: int, threads: int) -> int:
    """``batch``, or about D / (4 x threads), at most DEFAULT_MAX_BATCH(_BATCHED); threads: the cluster's
    worker threads, 1 in this process."""
    if batch is not None:
        return batch
    from ..design.evaluators import BatchEvaluator

    cap = DEFAULT_MAX_BATCH if BatchEvaluator.of(problem, names) is None else DEFAULT_MAX_BATCH_BATCHED
    return max(1, min(cap, math.ceil(D / (4 * threads))))


def _restore_designs(group, path: Path, X: np.ndarray, batch: int) -> None:
    """Check the store's designs ``x`` against those of its settings, X (D, k): a chunk that is missing or
    unreadable is written again from X (its batch is then evaluated again: its results are not trusted);
    a readable chunk that differs is refused (the store was edited: its results are not of these designs)."""
    stored, bad = st.read_rows(group, path, "x", range(-(-X.shape[0] // batch)))
    rows = np.zeros(X.shape[0], bool)
    for b in bad:
        rows[b * batch:(b + 1) * batch] = True
    differ = np.flatnonzero(~rows & ~(stored == X).all(axis=1))
    if differ.size:
        b = int(differ[0]) // batch
        raise st.StoreError(f"STORE: {st.show(path)}: chunk x/c/{b}/0 does not hold the designs of the store's "
                            f"settings (design {int(differ[0]) + 1} differs); the store was edited or damaged "
                            f"after redkin wrote it (start a new --out, or --overwrite)")
    for b in bad:
        lo = b * batch
        st.write_x(group, lo, X[lo:lo + batch])
        st.write_pending(group, b)


def _with(result: SweepResult, **changes) -> SweepResult:
    from dataclasses import replace

    return replace(result, **changes)


#: Workers that see the store (a shared filesystem, always so on a local cluster) write their batches'
#: chunks themselves and the client records completion only; False: the client writes every chunk
#: (the path of issue 13, kept for benchmarks/bench_sweep.py and for workers without the store).
WORKERS_WRITE = True


def _evaluate(client, group, path, model, settings, objectives, names, X, todo, batch, run, progress, D,
              timeout) -> int:
    """Evaluate every batch of ``todo`` and store each as it completes; return the designs evaluated.

    client None: in this process, batch after batch (:func:`redkin.explore.objectives.evaluate_batch`,
    batched where the model allows), each stored by :func:`redkin.explore.store.write_batch`. A client:
    one task per batch (:func:`evaluate_and_store`); a worker that sees the store writes the batch's
    chunks itself and returns its status, which the client, the holder of the lock, writes last.
    """
    from .engine import NoWorkers, completed
    from .objectives import evaluate_batch

    key = st.fingerprint(settings)
    nb = -(-D // batch)
    done_designs = D - sum(min(batch, D - b * batch) for b in todo)
    bar = _bar(progress, D, done_designs, f"sweep {model.name}")
    futures = {}
    evaluations = 0

    def stored(b, result):
        nonlocal evaluations, done_designs
        if result.get("written"):
            st.write_status(group, b, result["status"])
        else:
            st.write_batch(group, b, result, run)
        evaluations += int(result["evaluations"])
        done_designs += result["status"].size
        if bar is not None:
            bar.update(result["status"].size)
        elif callable(progress):
            progress(done_designs, D)

    try:
        if client is None:
            for b in todo:
                stored(b, evaluate_batch(key, model, X[b * batch:(b + 1) * batch], objectives, names))
                # a signal whose KeyboardInterrupt a C extension swallowed (a Cython noexcept function:
                # numcodecs while a batch is written) still ends the run after the batch it landed in
                raise_if_interrupted()
            return evaluations
        holder = st.lock_text(path) if WORKERS_WRITE else None
        where = str(Path(path).resolve())
        for b in todo:
            f = client.submit(evaluate_and_store, where, holder, key, model, X[b * batch:(b + 1) * batch], objectives,
                              names, b, run, backend=backend(), key=f"redkin-sweep-{key[:16]}-r{run}-b{b}of{nb}",
                              pure=False)
            futures[f] = b
        try:
            for f, result, error in completed(client, list(futures), timeout):
                b = futures.pop(f)
                if error is not None:  # the cluster gave up on a batch (e.g. its workers kept dying)
                    exc = error
                    raise SweepStopped(
                        f"sweep stopped: batch {b + 1} of {nb} failed on the cluster ({type(exc).__name__}: "
                        f"{' '.join(str(exc).split())[:200]}); the store keeps every finished batch: run again with "
                        "--resume") from exc
                stored(b, result)
        except NoWorkers as exc:
            kept = nb - len(futures)
            raise SweepStopped(f"sweep stopped: {exc}; the store keeps every finished batch ({kept} of {nb}): "
                               "run again with --resume") from None
    finally:
        if futures:
            with contextlib.suppress(Exception):
                client.cancel(list(futures))
        if bar is not None:
            bar.close()
    return evaluations


_GROUPS: dict = {}


def evaluate_and_store(store: str, holder, key: str, model, X, objectives, names, b: int, run: int,
                       backend: str | None = None) -> dict:
    """The task of batch ``b`` on a cluster: evaluate designs X (B, k) (objectives.evaluate_batch) and,
    when this worker sees ``store`` held by the client (its lock holds ``holder``, the text of the
    client's lock: the same filesystem), write the batch's chunks but ``status``
    (:func:`redkin.explore.store.write_results`).

    Returns {"status" (B,), "evaluations", "written": True}, or the whole result with "written": False
    (the store not visible here, another holder, or ``holder`` None): the client then writes every
    chunk. Either way the batch is finished only once the client has written its status; a task of
    a run that has ended (its lock released) writes nothing.
    """
    from .objectives import evaluate_batch

    result = evaluate_batch(key, model, X, objectives, names, backend=backend)
    if holder is None or st.lock_text(store) != holder:
        return {**result, "written": False}
    group = _GROUPS.get((store, key))
    if group is None:  # one open group per worker process and store (kept by value: threads share it)
        group = st.open_store(store, "r+")
        _GROUPS.clear()
        _GROUPS[store, key] = group
    st.write_results(group, b, result, run)
    return {"status": result["status"], "evaluations": result["evaluations"], "written": True}


def open_sweep(store) -> SweepResult:
    """The :class:`SweepResult` held by a sweep store (also one that an interrupted run left).

    StoreError (one line naming the store and the chunk) when a finished batch has a chunk that is
    missing or unreadable: its values are not results (``redkin sweep --resume`` evaluates it again).
    """
    path = Path(store)
    group = st.open_store(path, "r", check=True)
    data, damaged = st.read_store(group, path)
    if damaged:
        b, why = next(iter(damaged.items()))
        more = f" (and {len(damaged) - 1} more batch{'es' if len(damaged) > 2 else ''})" if len(damaged) > 1 else ""
        raise st.StoreError(f"STORE: {st.show(path)}: {why}{more}; its batch holds no results: run the same "
                            "redkin sweep with --resume to evaluate it again")
    settings = dict(group.attrs["settings"])
    names = list(group.attrs["value_names"])
    values = {n: data[f"values/{n}"] for n in names}
    objectives = {n: values[n] for n in settings["objectives"]}
    constraints = {n: values[n] for n in names if n not in objectives}
    return SweepResult(
        designs=data["x"], names=tuple(settings["variables"]), objectives=objectives, constraints=constraints,
        window_lower=data["window_lower"], window_upper=data["window_upper"], status=data["status"],
        reasons=data["reason"], run=data["run"], seconds=data["seconds"], settings=settings, store=path,
    )


def require_feasible(result: SweepResult, what: str = "sweep") -> None:
    """NoUsableDataError (exit 1, one line) when no design of ``result`` is ok."""
    if result.feasible.any():
        return
    c = result.counts()
    reasons = [r for r in result.reasons[result.status != OK] if r][:1]
    raise NoUsableDataError(
        f"{what}: no feasible design among {result.status.size} ({c['infeasible']} infeasible, {c['failed']} failed"
        + (f", {c['pending']} not evaluated" if c["pending"] else "") + ")"
        + (f"; e.g. {reasons[0]}" if reasons else "") + (f"; the store {result.store} keeps every value" if result.store else ""))


__all__ = ["SweepResult", "run_sweep", "open_sweep", "require_feasible", "FAILED", "INFEASIBLE", "OK", "PENDING"]
