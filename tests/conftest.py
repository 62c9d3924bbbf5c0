import tracemalloc

import numpy as np
import pytest

from redkin.io import load_model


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
