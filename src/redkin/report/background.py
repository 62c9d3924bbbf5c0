"""A study step computed in a worker process beside the other steps (the 2-core machine of the
paper's study: the MuJoCo physics check of ``redkin reproduce``, ~60 % of its warm run time,
overlaps the kernels and the figures of the other steps).

The worker is a fresh interpreter (``spawn``: nothing inherited from the threads of the compiled
kernels), runs on the caller's kernel backend and thread count, ignores Ctrl-C (the caller ends
it) and sends back (value or exception, wall time, CPU time). It keeps its own numba cache
(:func:`worker_cache_dir`): numba's cache index is not safe for two processes compiling different
signatures of one kernel at once (both may name the same data file), and on a first run both
compile. The caller still decides what the
step is: :meth:`Background.result` is called inside the step, so an exception of the worker is
that step's failure (failures as data) and a step that does not run never waits for it. The
numbers are the same as computed in process: the same functions on the same inputs.
"""

from __future__ import annotations

import os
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
            raise InputError(f"{ENV}: expected 0 (every step in process) or 1 (a worker process), got {text!r}")
        return text == "1"
    cores = available_cores()
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):  # no load average (Windows): the cores decide
        load = 0.0
    return cores > 1 and load < cores - 0.5


def worker_cache_dir() -> str:
    """The numba cache of a study's worker process: ``$NUMBA_CACHE_DIR/redkin-study-worker``, else
    ``$XDG_CACHE_HOME/redkin/numba-study-worker`` (default ``~/.cache``). Filled on the first run
    (its compile overlaps the caller's), reused after."""
    base = os.environ.get("NUMBA_CACHE_DIR", "").strip()
    if base:
        return os.path.join(base, "redkin-study-worker")
    cache = os.environ.get("XDG_CACHE_HOME", "").strip() or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(cache, "redkin", "numba-study-worker")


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
    (a module-level function; models are plain data). OSError when the worker's numba cache
    cannot be made (the caller then computes in process)."""

    def __init__(self, fn, *args):
        import multiprocessing

        from ..kernels.backend import backend, threads

        ctx = multiprocessing.get_context("spawn")
        self._conn, send = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(target=_work, args=(send, fn, args, backend(), threads()), daemon=True,
                                 name="redkin-study-worker")
        cache = worker_cache_dir()
        os.makedirs(cache, exist_ok=True)
        if not os.access(cache, os.W_OK):
            raise PermissionError(f"the worker's numba cache {cache} is not writable")
        previous = os.environ.get("NUMBA_CACHE_DIR")
        os.environ["NUMBA_CACHE_DIR"] = cache  # read by the worker's numba at its import
        try:
            self._proc.start()
        finally:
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
