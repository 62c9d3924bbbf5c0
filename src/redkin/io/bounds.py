"""The bounds on the work a model file can cause, checked before that work (docs/model-files.md,
"Limits"), and the bounded read of a model file's bytes."""

from __future__ import annotations

import math
import os
import re
import stat

from ..model import show
from .files import ModelFileError, file_kind

#: Bounds on the work a model file can cause, checked before the work (docs/model-files.md, "Limits"):
#: the file's size (before reading it), the parts of one dotted key (before parsing: tomllib's time
#: grows with the square of a key's parts, 43 s for one key of 40 000), then on the parsed tables the
#: keys, the nesting, the legs and the joints of a leg (a shipped model: <= 8 KB, 166 keys, depth 7,
#: 8 legs, 3 joints per leg).
MAX_FILE_BYTES = 1024**2
MAX_KEY_PARTS = 8
MAX_KEYS = 10_000
MAX_DEPTH = 16
MAX_LEGS = 64
MAX_JOINTS = 32
#: C(m, n) counterparts of m actuated legs and n coordinates (64 legs, n = 3: 41 664, a GFNI in
#: seconds; 64 legs, n = 6: 75 million, an LFNI at one pose did not end in minutes).
MAX_COUNTERPARTS = 100_000
_BARE_OR_QUOTED = r"""(?:[A-Za-z0-9_-]++|"[^"\n]*+"|'[^'\n]*+')"""  # possessive: linear time
_TABLE_HEADER = re.compile(rf"^[ \t]*+\[\[?+[ \t]*+{_BARE_OR_QUOTED}(?:[ \t]*+\.[ \t]*+{_BARE_OR_QUOTED})*+[ \t]*+\]", re.M)
#: a key of more than MAX_KEY_PARTS parts where TOML reads a key: before '=' at a line's start or after
#: '{' / ',' of an inline table, or in a table header (searched in the text with strings and comments masked)
_LONG_DOTTED_KEY = re.compile(
    rf"(?:^|[{{,])[ \t]*+(?P<key>{_BARE_OR_QUOTED}(?:[ \t]*+\.[ \t]*+{_BARE_OR_QUOTED}){{{MAX_KEY_PARTS},}}+)(?=[ \t]*+=)"
    rf"|^[ \t]*+\[\[?+[ \t]*+(?P<header>{_BARE_OR_QUOTED}(?:[ \t]*+\.[ \t]*+{_BARE_OR_QUOTED}){{{MAX_KEY_PARTS},}}+)", re.M)
#: a string or a comment; every alternative ends without failing (an unclosed string runs to the end of
#: its line, a multi-line one to the end of the text), so that one pass is linear in the text's length
_STRING_OR_COMMENT = re.compile(
    r'"""(?:[^"\\]|\\(?s:.)?|"(?!""))*+(?:"""|\Z)'
    r"|'''(?:[^']|'(?!''))*+(?:'''|\Z)"
    r'|"(?:[^"\\\n]|\\.)*+"?'
    r"|'[^'\n]*+'?"
    r"|#[^\n]*+")
_NOT_NEWLINE = re.compile(r"[^\n]")


def _mask_token(match) -> str:
    """A string or a comment with its contents replaced by '_' (its quotes and newlines kept)."""
    t = match.group()
    if t[0] == "#":
        return "#" + "_" * (len(t) - 1)
    q = 3 if t.startswith(('"""', "'''")) else 1
    close = q if len(t) >= 2 * q and t.endswith(t[:q]) else 0
    inner = t[q:len(t) - close]
    return t[:q] + (_NOT_NEWLINE.sub("_", inner) if q == 3 else "_" * len(inner)) + t[len(t) - close:]


def _masked(text: str) -> str:
    """``text`` of the same length with the contents of its strings and comments replaced by '_'
    (newlines kept): a key pattern then sees only keys, a quoted key stays one quoted part.
    One linear pass (an unclosed multi-line string masks the rest of the text; tomllib refuses it)."""
    return _STRING_OR_COMMENT.sub(_mask_token, text)


def read_model_bytes(text: str, choices: str = "") -> bytes:
    """The bytes of the model file at path ``text``: a regular file of at most :data:`MAX_FILE_BYTES`.

    Anything else (missing, a directory, a FIFO, a device such as /dev/zero, too large) is refused
    with one ModelFileError line before any byte is read; the file is opened without blocking (a
    FIFO with no writer) and checked again on the open descriptor (a file swapped after the check)."""
    def refuse_kind(mode):
        kind = file_kind(mode)
        raise ModelFileError(f"model: {text!r} is {kind}, not a model file")

    try:
        st = os.stat(text)
    except (OSError, ValueError):  # missing, embedded NUL, name too long, ...
        raise ModelFileError(f"model: {text!r} is neither a shipped model ({choices}) nor a file") from None
    if not stat.S_ISREG(st.st_mode):
        refuse_kind(st.st_mode)
    try:
        fd = os.open(text, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise ModelFileError(f"{text}: cannot read the model file: {exc.strerror or exc}") from None
    with os.fdopen(fd, "rb") as fh:
        st = os.fstat(fh.fileno())
        if not stat.S_ISREG(st.st_mode):
            refuse_kind(st.st_mode)
        if st.st_size > MAX_FILE_BYTES:
            raise ModelFileError(f"{text}: {st.st_size} bytes: a model file is at most {MAX_FILE_BYTES} bytes (1 MiB)")
        try:
            data = fh.read(MAX_FILE_BYTES + 1)
        except OSError as exc:
            raise ModelFileError(f"{text}: cannot read the model file: {exc.strerror or exc}") from None
    if len(data) > MAX_FILE_BYTES:  # grew after the check
        raise ModelFileError(f"{text}: more than {MAX_FILE_BYTES} bytes: a model file is at most {MAX_FILE_BYTES} bytes (1 MiB)")
    return data


def check_text_bounds(text: str, origin: str) -> None:
    """Refuse, before parsing, a text longer than :data:`MAX_FILE_BYTES` characters, with a dotted
    key of more than :data:`MAX_KEY_PARTS` parts (a quoted part is one part; strings and comments
    are masked first) or more than :data:`MAX_KEYS` table headers. Linear time (possessive patterns)."""
    if len(text) > MAX_FILE_BYTES:
        raise ModelFileError(f"{origin}: {len(text)} characters: a model file is at most {MAX_FILE_BYTES} (1 MiB)")
    masked = _masked(text)
    match = _LONG_DOTTED_KEY.search(masked)
    if match is not None:
        start, end = match.span(match.lastgroup)
        line = text.count("\n", 0, start) + 1
        raise ModelFileError(f"{origin}: line {line}: a dotted key of more than {MAX_KEY_PARTS} parts "
                             f"({show(text[start:end], 40)}): at most {MAX_KEY_PARTS} in a model file")
    headers = sum(1 for _ in _TABLE_HEADER.finditer(masked))  # tomllib spends ~70 us on each (8 parts)
    if headers > MAX_KEYS:
        raise ModelFileError(f"{origin}: {headers} table headers: at most {MAX_KEYS} in a model file")


def check_document_bounds(doc: dict, origin: str) -> None:
    """Refuse a parsed model file with more than :data:`MAX_KEYS` table keys, nested deeper than
    :data:`MAX_DEPTH` tables and arrays, more than :data:`MAX_LEGS` legs or a leg of more than
    :data:`MAX_JOINTS` joints: one line naming the limit, before any leg is built."""
    keys, stack = 0, [(doc, 1)]
    while stack:  # iterative: a deep document must not exhaust the recursion limit
        value, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise ModelFileError(f"{origin}: tables and arrays nested more than {MAX_DEPTH} deep: at most {MAX_DEPTH} in a model file")
        if isinstance(value, dict):
            keys += len(value)
            if keys > MAX_KEYS:
                raise ModelFileError(f"{origin}: more than {MAX_KEYS} keys: at most {MAX_KEYS} in a model file")
            stack.extend((v, depth + 1) for v in value.values() if isinstance(v, (dict, list)))
        else:
            stack.extend((v, depth + 1) for v in value if isinstance(v, (dict, list)))
    legs = doc.get("legs")
    if isinstance(legs, list):
        if len(legs) > MAX_LEGS:
            raise ModelFileError(f"{origin}: legs: {len(legs)} legs: at most {MAX_LEGS} in a model file")
        for i, leg in enumerate(legs, start=1):
            joints = leg.get("joints") if isinstance(leg, dict) else None
            if isinstance(joints, (list, str)) and len(joints) > MAX_JOINTS:
                raise ModelFileError(f"{origin}: legs[{i}].joints: {len(joints)} joints: at most {MAX_JOINTS} in a leg")


def check_counterparts(m: int, n: int, origin: str) -> None:
    """Refuse m actuated legs whose C(m, n) counterparts (the n-leg subsets LFNI minimises over, Eq. 26)
    exceed :data:`MAX_COUNTERPARTS`: every index at every pose visits each one."""
    count = math.comb(m, n) if 0 <= n <= m else 0
    if count > MAX_COUNTERPARTS:
        raise ModelFileError(f"{origin}: legs: {m} actuated legs for n = {n} pose coordinates give {count} counterparts "
                             f"(n-leg subsets, Eq. 26): at most {MAX_COUNTERPARTS} in a model file")
