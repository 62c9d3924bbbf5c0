"""A study step computed in worker processes beside the other steps (the 2-core machine of the
paper's study: the MuJoCo physics check of ``redkin reproduce``, ~60 % of its warm run time,
overlaps the kernels and the figures of the other steps; :class:`BackgroundMap` runs the check of
each model in a worker of its own).

The worker is a fresh interpreter (``spawn``: nothing inherited from the threads of the compiled
kernels), runs on the caller's kernel backend and thread count, ignores Ctrl-C (the caller ends
it) and sends back (value or exception, wall time, CPU time). It imports the caller's redkin
(:func:`worker_path`) and keeps its own numba cache
(:func:`worker_cache_dir`): numba's cache index is not safe for two processes compiling different
signatures of one kernel at once (both may name the same data file), and on a first run both
compile. The caller still decides what the
step is: :meth:`Background.result` is called inside the step, so an exception of the worker is
that step's failure (failures as data) and a step that does not run never waits for it. The
numbers are the same as computed in process: the same functions on the same inputs.
"""

from __future__ import annotations

import os
import sys
import time

#: ``REDKIN_STUDY_WORKERS=0`` runs every step in the calling process (the serial baseline of
#: benchmarks/bench_reproduce.py), ``1`` starts the background step; unset: :func:`parallel_default`.
ENV = "REDKIN_STUDY_WORKERS"


def parallel_default() -> bool:
    """Whether a study starts background steps: $REDKIN_STUDY_WORKERS (0 or 1) if set, else when
    2 or more cores are available and about one of them is idle (1-minute load average below
    cores - 0.5). On a saturated machine a worker only adds its start-up (~1.5 s CPU) and, on a
    first run, its own compile: measured 34 s against 29 s serial at load 3-4 on 2 cores."""
    from ..errors import InputError
    from ..kernels.backend import available_cores

    text = os.environ.get(ENV, "").strip()
    if text:
        if text not in ("0", "1"):
            raise InputError(f"{ENV}: expected 0 (every step in process) or 1 (worker processes), got {text!r}")
        return text == "1"
    cores = available_cores()
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):  # no load average (Windows): the cores decide
        load = 0.0
    return cores > 1 and load < cores - 0.5


def worker_cache_dir(slot: int = 0) -> str:
    """The numba cache of a study's worker process number ``slot``:
    ``$NUMBA_CACHE_DIR/redkin-study-worker``, else ``$XDG_CACHE_HOME/redkin/numba-study-worker``
    (default ``~/.cache``), with ``-{slot}`` appended for slot > 0 (each worker its own: see the
    module docstring). Filled on the first run (its compile overlaps the caller's), reused after."""
    suffix = f"-{slot}" if slot else ""
    base = os.environ.get("NUMBA_CACHE_DIR", "").strip()
    if base:
        return os.path.join(base, "redkin-study-worker" + suffix)
    cache = os.environ.get("XDG_CACHE_HOME", "").strip() or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(cache, "redkin", "numba-study-worker" + suffix)


def install_cache(slot: int) -> str:
    """This install's part of worker ``slot``'s numba cache: numba keeps one subdirectory per directory of
    compiled sources (here ``redkin/kernels`` of this install), named by its own rule (the directory's
    name and the SHA-1 of its path), so other installs' parts never count."""
    from numba.core.caching import _CacheLocator

    from .. import kernels

    return os.path.join(worker_cache_dir(slot), _CacheLocator.get_suitable_cache_subpath(kernels.__file__))


def _indices(path: str) -> dict:
    """name -> bytes of the numba index files (``*.nbi``) in ``path`` ({} if none or unreadable)."""
    try:
        names = [name for name in os.listdir(path) if name.endswith(".nbi")]
        out = {}
        for name in names:
            with open(os.path.join(path, name), "rb") as f:
                out[name] = f.read()
        return out
    except OSError:
        return {}


def caches_agree(slot: int) -> bool:
    """Whether worker ``slot``'s cache of this install holds worker 0's index files, byte for byte (seeded
    from it, nothing compiled or upgraded since): then both workers load their kernels and neither
    compiles. False while worker 0's is empty."""
    first = _indices(install_cache(0))
    return bool(first) and _indices(install_cache(slot)) == first


def seed_cache(slot: int) -> bool:
    """Copy worker 0's cache of this install (no process writing it) over worker ``slot``'s: a copy in a
    temporary sibling swapped into place, other installs' parts untouched. Returns whether the two
    agree now (False on any OSError: the next run again uses one worker and seeds)."""
    import shutil
    import tempfile

    source, target = install_cache(0), install_cache(slot)
    try:
        parent = os.path.dirname(target)
        os.makedirs(parent, exist_ok=True)
        tmp = tempfile.mkdtemp(prefix=".seeding-", dir=parent)
        old = tmp + "-old"
        try:
            shutil.copytree(source, tmp, dirs_exist_ok=True)
            if os.path.isdir(target):
                os.rename(target, old)
            os.rename(tmp, target)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
            shutil.rmtree(old, ignore_errors=True)
    except OSError:
        return False
    return caches_agree(slot)


def worker_path() -> list[str] | None:
    """The sys.path a spawned worker should start with, or None for the caller's as it is. spawn hands the
    caller's sys.path to the worker, which imports redkin by it before anything of redkin runs there;
    where another copy of redkin would be found first (a directory put ahead of this one after redkin's
    import, as a script that inserts a relative ``src`` does), the worker would run that copy (and compile
    its kernels into a cache part of their own): then the directory of the caller's redkin goes first."""
    import importlib.machinery

    import redkin

    mine = os.path.abspath(redkin.__file__)
    spec = importlib.machinery.PathFinder.find_spec("redkin", sys.path)
    if spec is not None and spec.origin is not None and os.path.abspath(spec.origin) == mine:
        return None
    return [os.path.dirname(os.path.dirname(mine)), *sys.path]


def _work(conn, fn, args, backend: str, threads: int) -> None:  # pragma: no cover (runs in the worker)
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the caller handles Ctrl-C and ends this process
    from ..kernels import set_backend, set_threads

    set_backend(backend)
    set_threads(threads)
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        out = (True, fn(*args))
    except Exception as exc:  # sent back: the caller's step fails with it
        out = (False, exc)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    try:
        conn.send((*out, wall, cpu))
    except Exception as exc:  # an unpicklable value or exception: its text
        conn.send((False, RuntimeError(f"{type(exc).__name__} sending the worker's result: {exc}"), wall, cpu))
    conn.close()


class Background:
    """``fn(*args)`` started in a worker process; :meth:`result` waits for it (its exception
    re-raised), :meth:`close` ends the worker if it still runs. ``fn`` and ``args`` must pickle
    (a module-level function; models are plain data). ``slot``: which worker cache
    (:func:`worker_cache_dir`). OSError when the worker's numba cache cannot be made (the caller
    then computes in process)."""

    def __init__(self, fn, *args, slot: int = 0):
        import multiprocessing

        from ..kernels.backend import backend, threads

        ctx = multiprocessing.get_context("spawn")
        self._conn, send = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(target=_work, args=(send, fn, args, backend(), threads()), daemon=True,
                                 name="redkin-study-worker")
        cache = worker_cache_dir(slot)
        os.makedirs(cache, exist_ok=True)
        if not os.access(cache, os.W_OK):
            raise PermissionError(f"the worker's numba cache {cache} is not writable")
        previous, path = os.environ.get("NUMBA_CACHE_DIR"), list(sys.path)
        os.environ["NUMBA_CACHE_DIR"] = cache  # read by the worker's numba at its import
        sys.path[:] = worker_path() or path  # read by spawn at start: the worker imports this redkin
        try:
            self._proc.start()
        finally:
            sys.path[:] = path
            if previous is None:
                del os.environ["NUMBA_CACHE_DIR"]
            else:
                os.environ["NUMBA_CACHE_DIR"] = previous
        send.close()
        self._reply = None
        self.seconds = self.cpu_seconds = 0.0  # the worker's wall and CPU time of fn

    def result(self):
        if self._reply is None:
            while not self._conn.poll(0.05):
                if not self._proc.is_alive() and not self._conn.poll(0):
                    self._proc.join()
                    raise RuntimeError(f"the worker process ended without a result (exit code {self._proc.exitcode})")
            try:
                self._reply = self._conn.recv()
            except EOFError:
                raise RuntimeError("the worker process ended without a result") from None
            self._proc.join(5.0)  # it exits after sending: reaped here, not left a zombie until close()
        ok, value, self.seconds, self.cpu_seconds = self._reply
        if not ok:
            raise value
        return value

    def close(self) -> None:
        if self._proc.is_alive():
            self._proc.terminate()
        self._proc.join()
        self._conn.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class BackgroundMap:
    """``fn(items, *args)`` (``items`` a dict, ``fn`` returning a dict by the same keys) in worker
    processes: one per item (:class:`Background`, slot k for the k-th), so that independent parts
    of a step (the physics check of each model) run beside one another and beside the caller.
    :meth:`result` merges the workers' dicts in the order of ``items``; ``seconds`` is the longest
    worker's wall time, ``cpu_seconds`` the workers' total.

    A run whose worker caches do not agree (:func:`caches_agree`: the first run of an install, or one
    after an upgrade) runs one worker for every item: several workers would each compile the same
    kernels, and on 2 cores that extra compile slowed the caller's own (`reproduce` 71 s against 54 s
    with one worker). Its cache then seeds the others (:func:`seed_cache`), so the next run runs one
    worker per item (`reproduce` warm 12.4-13.0 s against 14.9-15.1 s with one worker, the same
    machine and load)."""

    def __init__(self, fn, items: dict, *args):
        self._seeds = [k for k in range(1, len(items)) if not caches_agree(k)]
        groups = [dict(items)] if self._seeds else [{key: item} for key, item in items.items()]
        self._jobs = []
        try:
            for slot, group in enumerate(groups):
                self._jobs.append(Background(fn, group, *args, slot=slot))
        except BaseException:
            self.close()
            raise
        self.seconds = self.cpu_seconds = 0.0

    @property
    def workers(self) -> int:
        return len(self._jobs)

    def result(self) -> dict:
        out = {}
        for job in self._jobs:
            out.update(job.result())
        self.seconds = max(job.seconds for job in self._jobs)
        self.cpu_seconds = sum(job.cpu_seconds for job in self._jobs)
        for slot in self._seeds:  # the one worker has ended: its cache is complete
            seed_cache(slot)
        self._seeds = []
        return out

    def close(self) -> None:
        for job in self._jobs:
            job.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
