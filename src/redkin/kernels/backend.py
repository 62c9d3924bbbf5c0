"""Backend selection: the compiled kernels (numba) or the NumPy reference path.

``REDKIN_BACKEND=numpy`` (or ``set_backend("numpy")``, or the CLI's ``--backend numpy``) selects the
NumPy reference for every hot path; the default ``numba`` uses the compiled kernels when numba
imports, and falls back to NumPy with one warning when it does not. ``REDKIN_THREADS`` /
``set_threads`` / ``--threads`` set the number of worker threads of the compiled kernels (default:
the cores this process may run on).

Small calls on the paths whose compiled kernels equal the NumPy reference bit for bit (:func:`compiled_for`)
run the reference while numba is not loaded yet: a command over a few poses (``redkin info``, ``redkin
lfni``) then answers without numba's import and first cache load (about 1 CPU-s warm, several seconds
the first time after an install), and its numbers are the same. A whole request whose every step is such
a path (a 6-DOF model's grid, :func:`reference_while_small`) takes the reference throughout below
:data:`SMALL_REQUEST_POSES`, where its kernels would compile for 10-16 s at the first run.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import sys
import warnings

import numpy as np

from .. import validate
from ..errors import InputError

#: What the compiled kernels' threads do between calls, unless the environment says otherwise: set at
#: the import of this module, before numba's (every kernel module imports this package first), for the
#: OpenMP runtime reads it once, when numba's threading layer loads. PASSIVE: a worker sleeps at the
#: end of a parallel call instead of spinning; under OpenMP's default an idle worker spun on after each
#: two-thread call (8.6 ms of CPU in the 50 ms after one, benchmarks/bench_threads.py), CPU that the
#: caller's next calls lack on a loaded two-core machine.
THREADING_DEFAULTS = {"OMP_WAIT_POLICY": "PASSIVE"}
for _name, _value in THREADING_DEFAULTS.items():
    os.environ.setdefault(_name, _value)
del _name, _value

BACKENDS = ("numba", "numpy")
_state = {"backend": None, "threads": None, "warned": False, "small": 0}

#: Poses below which :func:`compiled_for` runs the NumPy reference while numba is not loaded yet. At
#: 4096 poses the reference takes ~10 ms (A, B) to ~60 ms (3-PRS-UPS), numba's import and first
#: cache load ~1 CPU-s.
SMALL_POSES = 4096

#: Poses (each call counted as at least :data:`SMALL_CALL_POSES`, the reference's per-call cost) that
#: small calls may take through the reference in one process before the compiled kernels load anyway:
#: a rent-or-buy bound, so that a process making many small calls pays at most about the load it saved.
SMALL_BUDGET = 1 << 16
SMALL_CALL_POSES = 64

#: Poses below which a whole request of an n >= 4 model takes the reference while numba is not loaded
#: (:func:`reference_while_small`): its kernels compile for 10-16 s at the first run after an install
#: (lfni_value_T, counterpart_signs_T, counterpart_indices_T, distance_legs_T; a warm cache loads in
#: ~1.5 s), the reference evaluates the 15625 poses of a shipped 6-DOF model's grid in 0.3-1.5 s.
SMALL_REQUEST_POSES = 1 << 14

#: True inside :func:`reference_while_small`'s small request: every hot path takes the reference.
_reference = contextvars.ContextVar("redkin_reference", default=False)


def _numba_available() -> bool:
    try:
        import numba  # noqa: F401
    except Exception:  # an absent or broken numba: the reference path still works
        return False
    if _notice["stream"] is not None and not _notice["listening"]:
        _listen_for_compiles()
    return True


#: The line :func:`announce_compiles` prints before numba's first compile in a process.
COMPILE_NOTICE = "redkin: compiling numba kernels (the first run after an install only; up to a minute) ..."
_notice = {"stream": None, "listening": False, "shown": False}


def announce_compiles(stream) -> None:
    """Print :data:`COMPILE_NOTICE` on ``stream`` once, when numba first compiles a kernel in this process:
    numba's ``numba:compile`` event, which fires on a miss of its on-disk cache only (a kernel loaded from the
    cache is silent), so a command that compiles for seconds says why and a warm one prints nothing. None:
    no notice. The command line passes stderr where it is a terminal."""
    _notice["stream"] = stream
    if stream is not None and "numba" in sys.modules and not _notice["listening"]:
        _listen_for_compiles()


def _listen_for_compiles() -> None:
    from numba.core import event

    class FirstCompile(event.Listener):
        def on_start(self, ev):
            if _notice["stream"] is not None and not _notice["shown"]:
                _notice["shown"] = True
                print(COMPILE_NOTICE, file=_notice["stream"], flush=True)

        def on_end(self, ev):
            pass

    event.register("numba:compile", FirstCompile())
    _notice["listening"] = True


def set_backend(name: str | None) -> None:
    """Select the backend for the rest of the process: 'numba', 'numpy', or None (environment)."""
    if name is not None and name not in BACKENDS:
        raise InputError(f"backend: expected one of {', '.join(BACKENDS)}, got {name!r}")
    _state["backend"] = name


def backend() -> str:
    """The backend in effect: the one set, else $REDKIN_BACKEND, else 'numba'."""
    name = _state["backend"] or os.environ.get("REDKIN_BACKEND", "").strip().lower() or "numba"
    if name not in BACKENDS:
        raise InputError(f"REDKIN_BACKEND: expected one of {', '.join(BACKENDS)}, got {name!r}")
    return name


def compiled() -> bool:
    """True when the hot paths should run the compiled kernels."""
    if backend() != "numba" or _reference.get():
        return False
    if _numba_available():
        return True
    if not _state["warned"]:
        warnings.warn("numba is not importable: redkin runs its NumPy reference path", RuntimeWarning, stacklevel=2)
        _state["warned"] = True
    return False


def compiled_for(poses: int, small: int = SMALL_POSES) -> bool:
    """:func:`compiled` for a call over ``poses`` poses on a path whose compiled kernel repeats the NumPy
    reference's operations (equal bit for bit, tested: the caller says so at the call): False below
    ``small`` poses while numba is not imported and the process's :data:`SMALL_BUDGET` lasts (the
    reference is then cheaper than loading numba; the numbers are the same either way)."""
    if backend() != "numba" or _reference.get():
        return False
    if "numba" not in sys.modules and poses < small and _state["small"] < SMALL_BUDGET:
        _state["small"] += max(int(poses), SMALL_CALL_POSES)
        return False
    return compiled()


@contextlib.contextmanager
def reference_while_small(poses: int, small: int = SMALL_REQUEST_POSES):
    """Run a request over ``poses`` poses on the NumPy reference throughout (:func:`compiled` and
    :func:`compiled_for` False inside, in this context and the threads that copy it) where
    :func:`compiled_for` (``poses``, ``small``) says the reference, counted against the budget once;
    else change nothing. Only around a request whose every hot path equals the reference bit for bit
    (the caller says so; the command line's JSON of both backends is compared byte for byte, tested):
    a first command of a 6-DOF model then answers without compiling its kernels."""
    if _reference.get() or compiled_for(poses, small):
        yield
        return
    token = _reference.set(True)
    try:
        yield
    finally:
        _reference.reset(token)


def available_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def set_threads(count: int | None) -> None:
    """Worker threads of the compiled kernels (None: $REDKIN_THREADS, else every available core)."""
    _state["threads"] = None if count is None else validate.count(count, "threads", 1, None)


def threads() -> int:
    """The thread count in effect, at most the cores available."""
    count = _state["threads"]
    if count is None:
        text = os.environ.get("REDKIN_THREADS", "").strip()
        if text:
            count = validate.count_text(text, "REDKIN_THREADS", 1, None)
    return min(count or available_cores(), available_cores())


#: Poses below which a hot path does not bother limiting BLAS (threadpoolctl's own cost, ~0.1 ms).
BLAS_LIMIT_POSES = 1 << 16


#: Poses below which a compiled kernel runs on one thread: waking the workers costs more than the
#: work (on a loaded machine a parallel call of 10^3 poses took 70x longer than a serial one).
PARALLEL_MIN_POSES = 1 << 16


def apply_threads(poses: int | None = None) -> int:
    """Set numba's worker threads for a kernel call over ``poses`` poses: :func:`threads`, or 1 below
    :data:`PARALLEL_MIN_POSES`; returns the count."""
    count = threads()  # validated ($REDKIN_THREADS) even where one thread will do
    count = count if poses is None or poses >= PARALLEL_MIN_POSES else 1
    set_numba_threads(count)
    return count


def set_numba_threads(count: int) -> None:
    """numba's worker threads for the calling thread's next kernel calls: ``count``, at most numba's pool.
    numba keeps the count per thread (a new thread starts at the whole pool): it is read back, not cached."""
    import numba

    count = max(1, min(count, numba.config.NUMBA_NUM_THREADS))
    if numba.get_num_threads() != count:
        numba.set_num_threads(count)


def share_among_threads(work, items, workers: int) -> None:
    """work(it) on ``workers`` Python threads at once, ``it`` one iterator over ``items`` that they share (a
    thread takes the next item when it is free: a core that another process holds takes fewer), each thread
    in a copy of the caller's context (NumPy's errstate) with numba's threads 1 for its own calls; one
    worker: work(iter(items)) here. For passes whose steps release the GIL (NumPy's ufuncs, kernels
    compiled ``nogil``), so that a NumPy part runs on every core beside the compiled one."""
    it = iter(items)
    if workers <= 1:
        work(it)
        return
    from concurrent.futures import ThreadPoolExecutor

    def run():
        if "numba" in sys.modules:
            apply_threads(1)
        work(it)

    with ThreadPoolExecutor(workers) as pool:
        for f in [pool.submit(contextvars.copy_context().run, run) for _ in range(workers)]:
            f.result()


def readonly(*args) -> tuple:
    """The input arguments of a kernel call, each array read-only and C-contiguous (other values as
    they are): numba compiles a kernel once per argument type and types a read-only array apart from
    a writable one and a C- from an F- or A-layout one, so without this the model's read-only
    geometry and a design's or a user's writable arrays, a transposed pose array or a strided slice
    would compile each kernel again (a third of the suite's compiled signatures were such variants).
    A contiguous array is viewed (no copy); a strided one is copied (the same values: no result bit
    changes), except a broadcast one (a zero stride: a copy would multiply its memory, which no
    estimate counts). Never for an array the kernel writes."""
    out = []
    for a in args:
        if isinstance(a, np.ndarray):
            if not a.flags.c_contiguous and 0 not in a.strides:
                a = np.ascontiguousarray(a)
            if a.flags.writeable:
                a = a.view()
                a.flags.writeable = False
        out.append(a)
    return tuple(out)


_controller: list = []


def _blas_controller():
    """threadpoolctl's controller of the BLAS libraries loaded (NumPy's, at its import), made once:
    each new one scans every loaded library (~1 ms). None without threadpoolctl (optional: BLAS
    then keeps its own setting)."""
    if not _controller:
        try:
            from threadpoolctl import ThreadpoolController
        except ImportError:
            _controller.append(None)
        else:
            _controller.append(ThreadpoolController())
    return _controller[0]


class hot_path:
    """Context of a compiled hot path over ``poses`` poses: numba's threads from :func:`threads`,
    and BLAS limited to one thread (threadpoolctl) for large batches, so that no BLAS worker spins
    beside numba's (a small batch skips the limit: its cost would exceed the work)."""

    def __init__(self, poses: int = BLAS_LIMIT_POSES):
        self.poses, self._limit = poses, None

    def __enter__(self):
        # a small batch does not import numba for this: its calls may take the reference (compiled_for)
        if ("numba" in sys.modules or self.poses >= SMALL_POSES) and compiled():
            apply_threads(self.poses)
        if self.poses >= BLAS_LIMIT_POSES:
            controller = _blas_controller()
            if controller is not None:
                self._limit = controller.limit(limits=1, user_api="blas")
        return self

    def __exit__(self, *exc):
        if self._limit is not None:
            self._limit.restore_original_limits()
            self._limit = None
        return False
