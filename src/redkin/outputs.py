"""Output files and directories: checked before any work, written atomically, never clobbered.

An outer shell (stdlib only, plus :mod:`redkin.errors`), used by the command line, the model
and workspace writers and the report.

Rules
-----
* A path is checked *before* the computation (:func:`check_file`, :func:`check_directory`):
  empty, missing parent, a file where a directory is expected (or the reverse), a read-only
  location, a wrong extension -> :class:`OutputPathError` (an ``InputError``, exit 2) naming
  the option.
* An existing file is refused unless ``overwrite``; an existing directory is refused when it
  is neither empty nor marked as redkin's own (a :data:`MARKER` file that every directory
  written here carries) unless ``overwrite``.
* A file is written to a temporary file in the same directory and renamed over the target
  (:func:`atomic_file`); a directory is written as a temporary sibling and swapped in at the
  end (:func:`atomic_directory`): the old result is moved aside and removed only once the new
  one is in place, with SIGINT / SIGTERM held back during the two renames. An interrupted or
  failed run therefore leaves the old result or nothing, and no temporary behind.
* A signal is an interrupt wherever it lands (:func:`on_signal`): it is recorded before its
  exception is raised, so that an exception raised while it was pending (an import failing with
  ``ImportError: initialization failed``) or one that Python swallowed (in an import's
  finaliser) still ends the run: :func:`raise_if_interrupted` raises it again, and no result is
  swapped in once a signal was received.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import tempfile
from pathlib import Path

from .errors import InputError
from .interrupts import Terminated, on_signal, received_signal, reset_signals, signals_deferred  # noqa: F401 (re-exported)

#: The file that marks a directory as written by redkin (so a later run may replace it).
MARKER = ".redkin-output"
OVERWRITE_OPTION = "--overwrite"
_TMP_TAG = ".redkin-tmp"


def interrupt_in(exc: BaseException | None) -> KeyboardInterrupt | None:
    """The Ctrl-C / SIGTERM (KeyboardInterrupt, :class:`Terminated`) behind ``exc`` (itself, its cause
    or its context), or None. A signal whose handler raises while a numba kernel runs comes back as
    ``SystemError: CPUDispatcher(...) returned a result with an exception set``, the interrupt as its cause."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def raise_if_interrupted(exc: BaseException | None = None) -> None:
    """Raise the interrupt again when a signal was received, or when ``exc`` was caused by one.

    Call it where an exception is taken for data (a failed step, a missing optional extra): an
    exception raised while an interrupt was pending is the interrupt, not a result."""
    sig = received_signal()
    if sig is None and interrupt_in(exc) is None:
        return
    raise (Terminated() if sig == signal.SIGTERM else KeyboardInterrupt()) from exc


class OutputPathError(InputError):
    """An output path that cannot or may not be written; the message names the option."""


def safe_component(name: str) -> str:
    """``name`` as a single, harmless file-name component (model names end up in file names)."""
    s = re.sub(r"[^A-Za-z0-9._+-]", "_", str(name)).lstrip(".")
    return s[:100] or "unnamed"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _writable_directory(d: Path, option: str, what: str) -> None:
    if not d.exists():
        raise OutputPathError(f"{option}: the parent directory {show(d)} of {what} does not exist; create it first")
    if not d.is_dir():
        raise OutputPathError(f"{option}: {show(d)} is not a directory, so it cannot hold {what}")
    if not os.access(d, os.W_OK | os.X_OK) or _read_only_mount(d) or _no_write_bits(d):
        raise OutputPathError(f"{option}: cannot write to {show(d)} (permission denied or read-only)")


def _no_write_bits(d: Path) -> bool:
    """A directory with no write permission bit at all (``chmod a-w``) counts as read-only even
    for root, who could write there anyway: the owner has said not to."""
    import stat

    return not (d.stat().st_mode & (stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH))


def _read_only_mount(d: Path) -> bool:
    try:
        return bool(os.statvfs(d).f_flag & os.ST_RDONLY)
    except (OSError, AttributeError):  # pragma: no cover - non-POSIX
        return False


def _nonempty_text(path, option: str) -> Path:
    if path is None or not isinstance(path, (str, os.PathLike)):
        raise OutputPathError(f"{option}: expected a path, got {path!r}")
    text = os.fspath(path)
    if not str(text).strip():
        raise OutputPathError(f"{option}: expected a path, got an empty string")
    if "\0" in str(text):
        raise OutputPathError(f"{option}: the path contains a NUL character")
    return Path(text)


def _marker_text(kind: str) -> str:
    return (f"written by redkin {kind}; the next run of redkin {kind} with the same output directory "
            "replaces this directory as a whole\n")


def is_redkin_directory(path: Path, kind: str | None = None) -> bool:
    """``path`` holds redkin's :data:`MARKER`; with ``kind``, written by that command (a directory of
    another command's results is the user's data too: it is not replaced without the override)."""
    marker = Path(path) / MARKER
    if not marker.is_file():
        return False
    if kind is None:
        return True
    try:
        first = marker.read_text(encoding="utf-8", errors="replace").splitlines()[:1]
    except OSError:
        return False
    return bool(first) and first[0].startswith(f"written by redkin {kind};")


def show(path) -> str:
    """A path for a one-line message (quoted, shortened in the middle when very long)."""
    text = os.fspath(path) if isinstance(path, (str, os.PathLike)) else str(path)
    return repr(text if len(text) <= 160 else text[:70] + "..." + text[-70:])


def _os_checked(fn):
    """An OSError while merely looking at a path (name too long, loop of links, ...) is bad input."""
    import functools

    @functools.wraps(fn)
    def wrapper(path, option, *args, **kwargs):
        try:
            return fn(path, option, *args, **kwargs)
        except OSError as exc:
            raise OutputPathError(f"{option}: cannot use {show(path)}: {exc.strerror or exc}") from None

    return wrapper


@_os_checked
def check_file(path, option: str, suffixes=None, overwrite: bool = False) -> Path:
    """Check that ``path`` may be written as a file; returns it as a Path.

    suffixes : allowed extensions (``(".npz", ".csv")``), compared case-insensitively.
    """
    p = _nonempty_text(path, option)
    if p.is_dir() or str(path).endswith(("/", os.sep)):
        raise OutputPathError(f"{option}: {show(path)} is a directory; expected a file name")
    if suffixes is not None and p.suffix.lower() not in suffixes:
        raise OutputPathError(f"{option}: expected a file name ending in {' or '.join(suffixes)}, got {show(p)}")
    if (p.exists() or p.is_symlink()) and not overwrite:
        raise OutputPathError(f"{option}: {show(p)} exists; use {OVERWRITE_OPTION} to replace it")
    _writable_directory(p.parent if str(p.parent) else Path("."), option, repr(p.name))
    return p


@_os_checked
def check_directory(path, option: str, overwrite: bool = False, kind: str = "output") -> Path:
    """Check that ``path`` may be (re)written as a whole directory; returns it as a Path.

    Accepted: a path that does not exist (its parent must), an empty directory, a directory
    the same redkin command (``kind``) wrote before (it holds :data:`MARKER` naming it), or any
    directory with ``overwrite``. The current directory and its parents are never replaced.
    """
    p = _nonempty_text(path, option)
    if p.is_symlink() and not p.exists():  # replacing the link would lose where it points
        raise OutputPathError(f"{option}: {show(p)} is a symbolic link to {show(os.readlink(p))}, which does not "
                              "exist (or loops); give a new directory, or the directory it should point to")
    if p.exists() and not p.is_dir():
        raise OutputPathError(f"{option}: {show(p)} is a file; expected a directory")
    if p.exists():
        here, target = Path.cwd().resolve(), p.resolve()
        if target == here or target in here.parents:
            raise OutputPathError(f"{option}: {show(p)} is the current directory or one of its parents; "
                                  "give a new directory")
        if any(p.iterdir()) and not is_redkin_directory(p, kind) and not overwrite:
            by = ("holds the results of another redkin command" if is_redkin_directory(p)
                  else "is not empty and was not written by redkin")
            raise OutputPathError(f"{option}: {show(p)} {by}; give a new directory or use "
                                  f"{OVERWRITE_OPTION} to replace it (everything in it is deleted)")
    parent = p.resolve().parent if p.exists() else (p.parent if str(p.parent) else Path("."))
    _writable_directory(parent, option, repr(p.name))
    return p


@contextlib.contextmanager
def atomic_file(path, option: str = "--out", suffixes=None, overwrite: bool = True):
    """Yield a temporary path beside ``path`` (same extension); renamed onto ``path`` on success,
    removed on any failure or interrupt."""
    p = check_file(path, option, suffixes, overwrite)
    parent = p.parent if str(p.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{safe_component(p.stem)}.", suffix=f"{_TMP_TAG}{p.suffix}", dir=parent)
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_umask())
        raise_if_interrupted()  # a signal whose exception was swallowed: the old file stays
        os.replace(tmp, p)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def write_text(path, text: str, option: str = "--out", overwrite: bool = True) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_file(path, option, overwrite=overwrite) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


@contextlib.contextmanager
def atomic_directory(path, option: str = "--out", overwrite: bool = False, kind: str = "output"):
    """Yield a temporary sibling directory of ``path``; on success it is marked as redkin's and
    swapped in for ``path`` (the old directory, if any, removed after the swap). On any failure
    or interrupt the temporary is removed and ``path`` is left as it was."""
    p = check_directory(path, option, overwrite, kind)
    if p.is_symlink() and p.exists():  # a link to a directory: replace the directory, keep the link
        p = p.resolve()
    parent = p.resolve().parent if p.exists() else (p.parent if str(p.parent) else Path("."))
    tmp = Path(tempfile.mkdtemp(prefix=f".{safe_component(p.name)}.", suffix=_TMP_TAG, dir=parent))
    old = None
    try:
        yield tmp
        (tmp / MARKER).write_text(_marker_text(kind), encoding="utf-8")
        os.chmod(tmp, 0o777 & ~_umask())
        check_directory(p, option, overwrite, kind)  # nothing foreign appeared meanwhile
        raise_if_interrupted()  # a signal whose exception was swallowed: the old result stays
        with signals_deferred():  # the swap's renames are never cut in two
            if p.exists() or p.is_symlink():
                old = Path(tempfile.mkdtemp(prefix=f".{safe_component(p.name)}.", suffix=".redkin-old", dir=parent))
                os.rmdir(old)
                os.rename(p, old)
                try:
                    os.rename(tmp, p)
                except BaseException:
                    os.rename(old, p)
                    old = None
                    raise
            else:
                os.rename(tmp, p)
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
