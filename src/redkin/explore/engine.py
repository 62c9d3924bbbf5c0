"""The engine: dask.distributed, nothing home-made.

``scheduler=None`` starts a LocalCluster on this machine's cores (worker processes, one thread each,
no dashboard), closed at the end, also on an error or Ctrl-C; ``scheduler="tcp://host:port"``
connects to an existing cluster (an address nobody answers at is refused within CONNECT_TIMEOUT);
a ``distributed.Client`` is used as it is (and left open).
"""

from __future__ import annotations

import contextlib
import logging
import re

from ..errors import InputError
from ..kernels.backend import available_cores

#: Seconds to wait for a scheduler before saying that nobody answers.
CONNECT_TIMEOUT = 5.0
_ADDRESS = re.compile(r"^(tcp|tls|ucx)://[^\s/]+$|^inproc://[^\s]+$|^[A-Za-z0-9_.\-\[\]:]+:[0-9]+$")


def checked_address(address) -> str:
    """A scheduler address: tcp://host:port (tls://, ucx://, inproc:// too) or host:port."""
    if not isinstance(address, str) or not _ADDRESS.match(address.strip()):
        raise InputError(f"--scheduler: expected a Dask scheduler address such as tcp://host:8786, got {address!r}")
    return address.strip()


def checked_workers(workers) -> int:
    from ..workspace import count

    return available_cores() if workers is None else count(workers, "workers", 1, 4096)


@contextlib.contextmanager
def dask_client(scheduler=None, workers=None, timeout: float = CONNECT_TIMEOUT):
    """Yield a ``distributed.Client`` for the sweep (see the module docstring)."""
    from distributed import Client, LocalCluster

    if isinstance(scheduler, Client):
        yield scheduler
        return
    if scheduler is None:
        n = checked_workers(workers)
        cluster = client = None
        try:
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                                   silence_logs=logging.ERROR, env={"REDKIN_THREADS": "1"},
                                   scheduler_kwargs={"dashboard_address": ":0"})  # no fixed port (8787)
            client = Client(cluster, timeout=max(timeout, 30))
            yield client
        finally:
            with contextlib.suppress(Exception):
                if client is not None:
                    client.close()
            with contextlib.suppress(Exception):
                if cluster is not None:
                    cluster.close()
        return
    if workers is not None:
        raise InputError("--workers: only for the local cluster; an existing cluster (--scheduler) has its own workers")
    address = checked_address(scheduler)
    try:
        client = Client(address, timeout=timeout)
    except (OSError, TimeoutError) as exc:
        raise InputError(f"--scheduler: no Dask scheduler answers at {address} within {timeout:g} s "
                         f"({type(exc).__name__}); start one (dask scheduler) or check the address") from None
    try:
        yield client
    finally:
        with contextlib.suppress(Exception):
            client.close()


def total_threads(client) -> int:
    """Worker threads the cluster offers now (at least 1)."""
    with contextlib.suppress(Exception):
        return max(1, sum(client.nthreads().values()))
    return 1
