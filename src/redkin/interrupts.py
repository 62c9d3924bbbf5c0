"""The record of SIGINT / SIGTERM (stdlib only, nothing else: the command line installs
:func:`on_signal` before NumPy and the rest of redkin load). :mod:`redkin.outputs` re-exports it."""

from __future__ import annotations

import contextlib
import os
import signal
import threading


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread like Ctrl-C so that every cleanup runs."""


#: The signals received by :func:`on_signal` in this process since :func:`reset_signals`, in order.
_RECEIVED: list[int] = []


def on_signal(signum, frame) -> None:
    """The handler of SIGINT / SIGTERM: record the signal, then raise KeyboardInterrupt / :class:`Terminated`.
    The record survives where the exception may not (see :func:`redkin.outputs.raise_if_interrupted`)."""
    _RECEIVED.append(int(signum))
    raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def reset_signals() -> None:
    """Forget the signals received so far (a new command starts)."""
    _RECEIVED.clear()


def received_signal() -> int | None:
    """The first signal :func:`on_signal` received (it ended the run), or None."""
    return _RECEIVED[0] if _RECEIVED else None


def record_only(signum, frame) -> None:
    """The handler while the command line loads (:func:`defer_while_loading`): record, raise nothing
    (an exception inside runpy or an import is a traceback); main() ends the run with it."""
    _RECEIVED.append(int(signum))


def is_program(argv0: str, orig_argv: list[str]) -> bool:
    """Whether this process is the redkin program: ``python [options] -m redkin.cli ...``,
    ``python -m redkin ...`` or the ``redkin`` script (not a test or a library that imports redkin)."""
    if os.path.basename(argv0) == "redkin":
        return True
    args = list(orig_argv[1:])
    return any((a == "-m" and args[i + 1:i + 2] in (["redkin.cli"], ["redkin"])) or a in ("-mredkin.cli", "-mredkin")
               for i, a in enumerate(args))


def defer_while_loading() -> None:
    """In the program's main thread: record SIGINT / SIGTERM from now on, before NumPy and the rest
    of redkin load, so that a signal then ends the run with one line and 130 / 143 (not a traceback)."""
    import sys
    import threading

    if is_program(sys.argv[0] if sys.argv else "", getattr(sys, "orig_argv", [])) \
            and threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            if signal.getsignal(sig) is not on_signal:
                signal.signal(sig, record_only)


@contextlib.contextmanager
def signals_deferred():
    """SIGINT / SIGTERM that arrive inside the block are handled when it ends (its handler, :func:`on_signal`
    or Python's default KeyboardInterrupt, then runs): for work that must not be cut in two, such as a zarr
    call whose writes run on zarr's IO thread (an interrupt in the caller would leave them writing).

    A Python-level handler, not a signal mask: a process-directed signal blocked in the main thread is
    delivered to another thread (numba's, zarr's), whose handler flag makes the main thread raise anyway.
    Outside the main thread (no handler can be set there) the block runs as it is."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    swapped = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        handler = signal.getsignal(sig)
        if handler is on_signal or handler is signal.default_int_handler:
            swapped[sig] = signal.signal(sig, lambda signum, frame: caught.append(int(signum)))
    try:
        yield
    finally:
        for sig, handler in swapped.items():
            signal.signal(sig, handler)
        if caught:
            swapped[caught[0]](caught[0], None)
