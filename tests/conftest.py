import os
import tracemalloc

import numpy as np
import pytest

from redkin.io import load_model


@pytest.hookimpl(optionalhook=True)  # a hook of pytest-xdist: without it (`-o addopts=`) not an error
def pytest_xdist_auto_num_workers(config):
    """`-n auto` (pyproject's addopts): one worker per core this process may run on, at most 4 (more
    would each compile the same kernels and start the same clusters); none (in process) on one core or
    when only test files are named (a few files: the workers' start would cost more than they give)."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    named = config.args_source == pytest.Config.ArgsSource.ARGS and config.args
    if named and all(os.path.isfile(arg.split("::")[0]) for arg in config.args):
        return 0
    return 0 if cores < 2 else min(cores, 4)


def _compile_once_across_workers():
    """Under pytest-xdist: a worker compiling a cached kernel holds a lock (one per cache index file, in
    the temporary directory) that another worker about to compile the same kernel waits for, and then
    loads what the first one saved instead of compiling it again (two workers started on one cold cache
    otherwise compile the shared kernels twice at once). numba's own lock first, so that one thread of a
    worker compiles at a time; kernels call kernels without cycles, so nested locks are taken in one
    order and cannot deadlock."""
    import fcntl
    import hashlib
    import tempfile

    try:
        from numba.core.caching import Cache
        from numba.core.compiler_lock import global_compiler_lock
        from numba.core.dispatcher import Dispatcher
    except ImportError:  # no numba: nothing compiles
        return
    locks = os.path.join(tempfile.gettempdir(), f"redkin-pytest-compile-{os.getuid()}")
    os.makedirs(locks, exist_ok=True)
    held = set()  # this process's locks: a kernel's compile that reaches the same kernel does not wait for itself
    plain = Dispatcher.compile

    def compile(self, sig):
        index = getattr(getattr(getattr(self, "_cache", None), "_cache_file", None), "_index_path", None)
        if not isinstance(self._cache, Cache) or index is None or index in held:
            return plain(self, sig)
        with global_compiler_lock, open(os.path.join(locks, hashlib.sha1(index.encode()).hexdigest() + ".lock"), "w") as f:
            fcntl.flock(f, fcntl.LOCK_EX)
            held.add(index)
            try:
                return plain(self, sig)
            finally:
                held.discard(index)

    Dispatcher.compile = compile


if os.environ.get("PYTEST_XDIST_WORKER") and os.name == "posix":
    _compile_once_across_workers()


@pytest.fixture(autouse=True)
def _backend_of_the_environment_after_each_test():
    """Every test ends with the backend of the environment (set_backend(None)): a test that selected one and
    put back "numba" instead made a later test's REDKIN_BACKEND=numpy void in the same process (the
    trajectory test of failed solves then saw the fused kernel and no FK call: a mutation baseline's
    file order found it; a worker of the suite could run the two files in that order too)."""
    yield
    from redkin.kernels.backend import set_backend

    set_backend(None)


@pytest.fixture(scope="session")
def A():
    return load_model("A")


@pytest.fixture(scope="session")
def B():
    return load_model("B")


@pytest.fixture(scope="session")
def hexa8():
    return load_model("hexa8")


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)


def random_poses(model, rng, count):
    """Uniform poses in the model's workspace box."""
    ws = model.workspace
    return rng.uniform(ws.lower, ws.upper, size=(count, model.n))


def on_backend(backend, fn):
    """fn() with the kernels of ``backend`` ("numpy" or "numba", asserted in effect), then the default again."""
    from redkin.kernels.backend import compiled, set_backend

    set_backend(backend)
    try:
        if backend == "numba":
            assert compiled(), "numba backend not in effect"
        return fn()
    finally:
        set_backend(None)


def tracemalloc_peak(fn) -> int:
    """The tracemalloc peak [bytes] of fn() (what the memory estimates are held against)."""
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
