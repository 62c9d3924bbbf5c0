"""The ``redkin`` command line (the outermost shell: nothing in the package imports it).

Every value is validated before any work, and every output path before any computation.
Errors are one line on stderr, ``redkin COMMAND: error: ...``, naming the option in the
user's terms (legs counted from 1). Exit status:

    0    ok
    1    a check failed, a solve did not converge, the run produced no usable data, or the
         system refused (out of memory, a file could not be written: the path is named)
    2    bad input (any ValueError / TypeError from validation; argparse errors)
    3    an unexpected internal error (one line; ``REDKIN_DEBUG=1`` shows the traceback)
    130  interrupted (Ctrl-C), 143 terminated (SIGTERM): one line, no traceback

Files are written atomically (:mod:`redkin.outputs`): an existing file, or a non-empty
directory that redkin did not write, is refused unless ``--overwrite``; an interrupted run
leaves the old result or nothing.

Layout: this module holds :func:`main`, the command registry (:data:`COMMAND_MODULES`) and the
error and signal handling; :mod:`.options` declares the options (each help text once),
:mod:`.values` reads their text, :mod:`.common` loads models and emits results; each command
module registers its commands (``add_commands``) and holds their ``cmd_*`` functions, which
parse, call the library once for a result, and format it.
"""

from __future__ import annotations

import signal
import sys

from ..interrupts import defer_while_loading, record_only

defer_while_loading()  # run as the program: a signal while NumPy and the rest load ends the run in main()

import atexit  # noqa: E402
import contextlib  # noqa: E402
import os  # noqa: E402

from .. import __version__  # noqa: E402
from ..errors import MEMORY_ENV, NoUsableDataError  # noqa: E402
from ..outputs import (  # noqa: E402
    OVERWRITE_OPTION, Terminated, interrupt_in, on_signal, raise_if_interrupted, received_signal, reset_signals, show,
)
from . import control, design, explore, indices, kinematics, machine, simulate, stiffness, study  # noqa: E402
from .common import CLIError, command_name  # noqa: E402
from .options import Parser, add_global_options  # noqa: E402

#: The command modules, in the order their commands appear in ``redkin --help``.
COMMAND_MODULES = (machine, kinematics, indices, stiffness, design, study, simulate, control, explore)

# top-level packages of the optional extras (pyproject): a missing one is a one-line hint, not a bug
OPTIONAL_EXTRAS = {"dask": "explore", "distributed": "explore", "zarr": "explore", "pymoo": "explore",
                   "mujoco": "sim"}

#: The exit status an interrupted run of the program must end with (set by main(), argv None).
_INTERRUPTED_EXIT: list[int] = []
#: True once main() has run as the program (argv None).
_PROGRAM: list[bool] = []


def _exit_as_interrupted() -> None:
    """At exit, after the other exit handlers (registered first, so it runs last): an interrupted run
    ends with 130 / 143 even where the interpreter would not. A KeyboardInterrupt that passed through
    C code running Python source (pybind11's exec during MuJoCo's import) makes CPython end the process
    by SIGINT (-2) whatever main() returned."""
    if _INTERRUPTED_EXIT:
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            sys.stderr.flush()
        os._exit(_INTERRUPTED_EXIT[0])
    if _PROGRAM:  # the run is over: a signal now would meet the default handler that the interpreter's teardown
        for sig in (signal.SIGINT, signal.SIGTERM):  # restores and end the process by it (-2), not with the run's status
            signal.signal(sig, signal.SIG_IGN)


atexit.register(_exit_as_interrupted)


def build_parser() -> Parser:
    parser = Parser(
        prog="redkin",
        description="Kinematic performance evaluation of redundantly actuated parallel manipulators. "
        "MODEL is a shipped name (redkin models lists them) or a TOML model file. Poses are comma-separated "
        "in SI units and radians; write --pose=-0.1,... when the first value is negative. "
        f"Existing output files, and non-empty directories that redkin did not write, are refused "
        f"unless {OVERWRITE_OPTION}.",
    )
    parser.add_argument("--version", action="version", version=f"redkin {__version__}")
    add_global_options(parser)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=Parser)
    for module in COMMAND_MODULES:
        module.add_commands(sub)
    return parser


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    text = text or type(exc).__name__
    return text if len(text) <= 600 else text[:597] + "..."


@contextlib.contextmanager
def _signals():
    """Ctrl-C -> KeyboardInterrupt (also when started with SIGINT ignored), SIGTERM -> Terminated,
    both recorded (:func:`redkin.outputs.on_signal`) so that the run ends with them even where
    Python swallowed the exception (it says "Exception ignored in ..." for an import's finaliser:
    not shown, the signal is the one line); the previous handlers come back afterwards (main()
    may run inside a test process)."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    old_hook, old_excepthook = sys.unraisablehook, sys.excepthook

    def unraisable(info):
        if received_signal() is not None:  # our own signal, recorded: the run ends with it, and what a
            return  # finaliser or a library's gc callback raised after it (distributed's) is its echo
        old_hook(info)

    def excepthook(kind, value, tb):
        # Cython prints an exception its noexcept function cannot raise (scipy's Sobol tables
        # loading when the signal lands) through sys.excepthook before the unraisable hook
        if received_signal() is not None and issubclass(kind, KeyboardInterrupt):
            return
        old_excepthook(kind, value, tb)

    old = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    if old[signal.SIGINT] is not record_only:  # else the program's own record since it started loading
        reset_signals()
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    sys.unraisablehook, sys.excepthook = unraisable, excepthook
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)
        sys.unraisablehook, sys.excepthook = old_hook, old_excepthook
        reset_signals()  # the next command (main() in a test process, the API after it) starts afresh


@contextlib.contextmanager
def _memory_env(limit):
    """--max-memory also as $REDKIN_MAX_MEMORY while the command runs (every memory guard reads it)."""
    if limit is None:
        yield
        return
    old = os.environ.get(MEMORY_ENV)
    os.environ[MEMORY_ENV] = str(int(limit))
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(MEMORY_ENV, None)
        else:
            os.environ[MEMORY_ENV] = old


def _run(args) -> int:
    import numpy as np
    import warnings

    with _memory_env(args.max_memory), warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)  # NaN / inf are data here, reported as such
        try:
            code = int(args.func(args) or 0)
        except Exception as exc:
            signalled = interrupt_in(exc)
            if signalled is not None:  # Ctrl-C / SIGTERM inside a compiled call (SystemError from it): the interrupt
                raise signalled from None
            raise
        sys.stdout.flush()  # a closed pipe shows here, inside the handlers, not at exit
        return code


#: The global options that take a value (``--threads N``): their value is not the command.
_VALUED_GLOBALS = ("--threads", "--backend", "--max-memory")


def typed_command(argv) -> str:
    """The command words as typed ("sweep", "simulate workspace"), read from ``argv`` before it is parsed:
    a signal while the parser and the commands load is still reported as that command's."""
    words, skip = [], False
    for token in argv:
        if skip or token in _VALUED_GLOBALS:
            skip = not skip
            continue
        if token.startswith("-") or not token.replace("-", "").isalnum():
            continue
        words.append(token)
        if len(words) == (2 if words[0] == "simulate" else 1):
            break
    return " ".join(words)


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (default ``sys.argv[1:]``); returns the exit status."""
    name = typed_command(sys.argv[1:] if argv is None else argv)
    debug = os.environ.get("REDKIN_DEBUG", "") not in ("", "0")

    def fail(kind: str, message: str, code: int) -> int:
        print(f"redkin {name}: {kind}{message}".replace("redkin : ", "redkin: "), file=sys.stderr)
        return code

    with _signals():  # from the start: a signal during the first imports is an interrupt too
        code, sig = None, None
        try:
            early = received_signal()  # the program: a signal while it loaded (kept by _signals)
            if early is not None:
                raise Terminated() if early == signal.SIGTERM else KeyboardInterrupt()
            args = build_parser().parse_args(argv)
            from ..kernels import set_backend, set_threads
            from ..kernels.backend import announce_compiles

            set_backend(args.backend)  # None: $REDKIN_BACKEND, else numba
            set_threads(args.threads)  # None: $REDKIN_THREADS, else every core
            announce_compiles(sys.stderr if sys.stderr.isatty() else None)  # a person waits: say why
            name = command_name(args)
            code = _handled(args, fail, debug)
        except KeyboardInterrupt as exc:  # before the command ran, or while a handler below was reporting
            sig = signal.SIGTERM if isinstance(exc, Terminated) else signal.SIGINT
        sig = received_signal() or sig
        if sig is not None and code != 128 + sig:  # an interrupt ends the run with its code, whatever was swallowed
            code = fail("", "terminated" if sig == signal.SIGTERM else "interrupted", 128 + sig)
        if argv is None:
            _PROGRAM[:] = [True]
        if sig is not None and argv is None:  # the program itself (not main() called in-process): its exit status
            _INTERRUPTED_EXIT[:] = [code]
        return code


def _handled(args, fail, debug: bool) -> int:
    """Run the command; every exception -> one line on stderr and the exit status (module docstring)."""
    try:
        try:
            code = _run(args)
        except Exception as exc:
            raise_if_interrupted(exc)  # an error raised while a signal was pending is the interrupt
            raise
        raise_if_interrupted()  # a signal whose exception Python swallowed still ends the run
        return code
    except Terminated:
        return fail("", "terminated", 143)
    except KeyboardInterrupt:
        return fail("", "interrupted", 130)
    except BrokenPipeError:  # output piped into head & co.: stop quietly, as Unix tools do
        with contextlib.suppress(OSError, ValueError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except CLIError as exc:
        return fail("error: ", _one_line(exc), 2)
    except NoUsableDataError as exc:
        if debug:
            raise
        return fail("no usable data: ", _one_line(exc), 1)
    except (ValueError, TypeError) as exc:  # model-file and input errors name their field
        if debug:
            raise
        return fail("error: ", _one_line(exc), 2)
    except MemoryError:
        if debug:
            raise
        return fail("error: ", "out of memory; use a coarser --step, fewer --poses / --draws / --runs, "
                    "or a smaller --max-memory so that the request is refused before it starts", 1)
    except OSError as exc:
        if debug:
            raise
        where = " ".join(show(f) for f in (exc.filename, getattr(exc, "filename2", None)) if f)
        return fail("error: ", f"{exc.strerror or _one_line(exc)}" + (f": {where}" if where else ""), 1)
    except Exception as exc:  # a bug: one line, the traceback on request
        extra = OPTIONAL_EXTRAS.get((getattr(exc, "name", None) or "").split(".")[0])
        if isinstance(exc, ModuleNotFoundError) and extra:  # an optional extra not installed
            return fail("error: ", f"this command needs {exc.name.split('.')[0]}, in the optional extra "
                                   f"'{extra}': pip install 'redkin[{extra}]'", 2)
        if debug:
            raise
        return fail("internal error: ", f"{type(exc).__name__}: {_one_line(exc)} "
                    "(set REDKIN_DEBUG=1 for the traceback)", 3)
