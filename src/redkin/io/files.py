"""Bounded reading of input files: a regular file of at most a given size, refused before any byte is
read when it is not (a FIFO, a device, a directory), and :class:`ModelFileError`, the one error of a
file redkin cannot read (its message names the file and the field)."""

from __future__ import annotations

import os
import stat
from pathlib import Path

from ..errors import InputError


class ModelFileError(InputError):
    """A model file that cannot be read; the message names the file and the field."""


def file_kind(mode: int) -> str:
    """What a file of ``os.stat`` mode ``mode`` is, when it is not a regular file ("a directory", ...)."""
    for test, kind in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return kind
    return "a special file"


def read_input_text(path: str | os.PathLike, what: str, max_bytes: int, error=None) -> str:
    """The UTF-8 text (a byte-order mark is dropped) of an input file that must be a regular file of at
    most ``max_bytes``: a FIFO, a device (/dev/zero) or a directory is refused before anything is read,
    so nothing blocks and nothing reads without end. Any file name is accepted. Raises ``error``
    (default :class:`ModelFileError`) naming the file: one line."""
    error = error or ModelFileError
    path = Path(path)
    origin = path.name or str(path)
    try:  # O_NONBLOCK: opening a FIFO with no writer returns at once (then refused below)
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except (OSError, ValueError) as exc:
        raise error(f"{origin}: cannot read the {what}: {getattr(exc, 'strerror', None) or exc}") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode) or st.st_size > max_bytes:
        os.close(fd)
        if not stat.S_ISREG(st.st_mode):
            raise error(f"{origin}: {file_kind(st.st_mode)}, not a regular file; expected a {what}")
        raise error(f"{origin}: {st.st_size} bytes is too large for a {what} (at most {max_bytes} bytes)")
    with os.fdopen(fd, "rb") as fh:
        try:
            data = fh.read(max_bytes + 1)
        except OSError as exc:
            raise error(f"{origin}: cannot read the {what}: {exc.strerror or exc}") from None
    if len(data) > max_bytes:  # it grew while being read
        raise error(f"{origin}: more than {max_bytes} bytes is too large for a {what}")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error(f"{origin}: not a UTF-8 text file (byte {exc.start}); expected a {what}") from None
