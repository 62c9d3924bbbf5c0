"""A Dask worker preload of the local cluster: the worker process ignores SIGINT.

A Ctrl-C at the terminal goes to the whole process group; redkin (the client) closes the cluster on
it, so a worker has nothing to do with it but print a traceback.
"""

import signal
import threading


def dask_setup(worker=None) -> None:
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
