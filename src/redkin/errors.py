"""Errors that redkin raises, and the memory guard (imports nothing of redkin).

Every class is a ``ValueError`` (or ``RuntimeError``) subclass, so callers that catch the
built-in types keep working. Messages are one line, name the field or option in the user's
terms (legs counted from 1) and say what form was expected.

The command line maps them to exit codes: :class:`InputError` (and every other
``ValueError``) -> 2, :class:`NoUsableDataError` -> 1.
"""

from __future__ import annotations

import os


class InputError(ValueError):
    """Bad input: the message names the field and the expected form."""


class ResourceLimitError(InputError):
    """A request that would need more memory than allowed; says the estimate and the override."""


class NoUsableDataError(RuntimeError):
    """A run that produced nothing valid (every pose unreachable, every design infeasible, ...)."""


MEMORY_ENV = "REDKIN_MAX_MEMORY"
MEMORY_OPTION = "--max-memory"


def parse_size(text: str, field: str = MEMORY_OPTION) -> int:
    """'512M', '4G', '2.5GB', '1000000' -> bytes (binary prefixes: K = 1024)."""
    s = str(text).strip().upper().removesuffix("B").removesuffix("I")
    scale = 1
    if s and s[-1] in "KMGT":
        scale = 1024 ** ("KMGT".index(s[-1]) + 1)
        s = s[:-1]
    try:
        value = float(s) * scale
    except ValueError:
        raise InputError(f"{field}: expected a size such as 512M or 4G, got {text!r}") from None
    if not (value > 0 and value < float("inf")):
        raise InputError(f"{field}: expected a positive size such as 512M or 4G, got {text!r}")
    return int(value)


def _total_memory() -> int:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        return 8 * 1024**3


def memory_limit(override: int | str | None = None) -> int:
    """The memory a single request may use [bytes].

    ``override`` (bytes or a size string), else ``$REDKIN_MAX_MEMORY``, else half of the
    machine's physical memory.
    """
    if override is not None:
        return override if isinstance(override, int) else parse_size(override)
    env = os.environ.get(MEMORY_ENV)
    if env:
        return parse_size(env, MEMORY_ENV)
    return _total_memory() // 2


def format_bytes(n: float) -> str:
    for unit, scale in (("TiB", 1024**4), ("GiB", 1024**3), ("MiB", 1024**2), ("KiB", 1024)):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{int(n)} B"


def require_memory(nbytes: float, what: str, limit: int | str | None = None,
                   hint: str = "a coarser step or fewer samples", plural: bool = False) -> None:
    """Raise :class:`ResourceLimitError` when ``what`` needs more than :func:`memory_limit`; the message
    says "use <hint>" (the caller's own way to ask for less) and "need" for a ``plural`` ``what``."""
    allowed = memory_limit(limit)
    if not nbytes <= allowed:
        raise ResourceLimitError(
            f"{what} need{'' if plural else 's'} about {format_bytes(nbytes)} of memory, more than the "
            f"{format_bytes(allowed)} allowed; use {hint}, or raise the limit with {MEMORY_OPTION} SIZE "
            f"(or ${MEMORY_ENV})"
        )
