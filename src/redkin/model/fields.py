"""Field checks of the model's data: every number, name and text a model holds passes one of these.

A violation raises :class:`ModelError` (an :class:`~redkin.errors.InputError`, hence a
``ValueError``) whose ``field`` is the path of the offending field (``"theta"``,
``"workspace.step"``, ``"windows.paper.lower"``, ``"legs[2].name"``; legs and list entries counted
from 1) and whose ``detail`` says the rule and the value given (:func:`show` writes it as a model
file would). Numbers must be real numbers: booleans, strings and None are refused, never coerced.

A model's objects are checked once, by their constructors, and stored normalised (read-only arrays
and mappings, tuples): no other path makes one. A copy for another process restores that checked
state without checking again (:class:`redkin.core.frozen.Frozen`, the base of every model dataclass).
"""

from __future__ import annotations

import re
from numbers import Real
from typing import Mapping

import numpy as np

from ..errors import InputError

#: Model, pose and window names: used in output file names and on the command line.
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+-]{0,63}")
NAME_RULE = "1-64 characters from A-Z a-z 0-9 . _ + -, starting with a letter or digit"
#: No coordinate, length or weight of a model may exceed this in magnitude (SI units): larger
#: values overflow the kernels' squares and products into inf/NaN.
MAX_MAGNITUDE = 1e6


class ModelError(InputError):
    """A model field that breaks an invariant.

    ``field``: its path (``"theta"``, ``"workspace.step"``, ``"base"`` within a leg), ``detail``:
    the rule and the value given, ``owner``: who holds the field (``"leg 'chain 1'"``) or "".
    """

    def __init__(self, field: str, detail: str, owner: str = ""):
        self.field, self.detail, self.owner = field, detail, owner
        super().__init__(f"{owner}: {field}: {detail}" if owner else f"{field}: {detail}")

    def __reduce__(self):  # picklable across processes despite the custom signature
        return type(self), (self.field, self.detail, self.owner)


_PLAIN_KEY = re.compile(r"[A-Za-z0-9_.+-]{1,64}")


#: The largest actuator range a model file may state, per unit: a revolute actuator's angles [rad]
#: within one turn either way (a range in degrees, [-90, 90], is refused, not read as 90 rad), a
#: prismatic actuator's positions or lengths [m] within 100 m (a range in millimetres is refused).
PLAUSIBLE_RANGE = {"rad": (2 * np.pi, "radians within [-2 pi, 2 pi] (revolute actuator)", "degrees?"),
                   "m": (100.0, "metres within [-100, 100] (prismatic actuator)", "millimetres?"),
                   # a lead screw turns many times: its range is bounded in turns, not in one turn
                   "helical": (2e4 * np.pi, "radians within [-2 pi 10^4, 2 pi 10^4] (helical actuator: 10^4 turns)", "degrees?")}


def implausible_range(rng, unit: str, given, field: str, where: str) -> None:
    """ModelError when the actuator range ``rng`` (2,) [unit] leaves :data:`PLAUSIBLE_RANGE`."""
    bound, expected, hint = PLAUSIBLE_RANGE[unit]
    if np.max(np.abs(rng)) > bound:
        raise ModelError(field, f"expected {expected}, got {show(given)}: {hint}", where)


def show(value, limit: int = 80) -> str:
    """A value as a model file writes it (true/false, quoted strings), cut to ``limit`` characters."""

    def text(v, depth: int = 0) -> str:
        if depth > 4 and isinstance(v, (list, tuple, np.ndarray, Mapping)):
            return "[...]" if not isinstance(v, Mapping) else "{...}"
        if isinstance(v, (bool, np.bool_)):
            return "true" if v else "false"
        if isinstance(v, str):
            return '"' + v.encode("unicode_escape").decode("ascii").replace('"', '\\"') + '"'
        if isinstance(v, np.ndarray):
            return f"<array of shape {v.shape}>" if v.ndim > 1 else text(v.tolist(), depth)
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(text(x, depth + 1) for x in v[:16]) + (", ...]" if len(v) > 16 else "]")
        if isinstance(v, Mapping):
            items = list(v.items())[:8]
            return "{" + ", ".join(f"{k if isinstance(k, str) and _PLAIN_KEY.fullmatch(k) else text(k, depth + 1)} = {text(x, depth + 1)}" for k, x in items) + "}"
        if isinstance(v, (float, np.floating)):
            return repr(float(v))
        if isinstance(v, (int, np.integer)):
            v = int(v)
            return str(v) if abs(v) < 10**30 else f"{'-' if v < 0 else ''}<an integer of about {int(v.bit_length() * 0.30103) + 1} digits>"
        return f"<{type(v).__name__}>" if v is not None else "nothing"

    s = text(value)
    return s if len(s) <= limit else s[: limit - 3] + "..."


def is_number(x) -> bool:
    """A real number that is not a bool (a NumPy float or integer counts)."""
    return isinstance(x, Real) and not isinstance(x, (bool, np.bool_))


def is_numeric_tree(value, depth: int = 0) -> bool:
    """Numbers, or (at most 4 deep) lists of them; never a bool or a string."""
    if isinstance(value, np.ndarray):
        return value.dtype.kind in "iuf"
    if isinstance(value, (list, tuple)):
        return depth < 4 and all(is_numeric_tree(v, depth + 1) for v in value)
    return is_number(value)


def numbers(value, field: str, shape: tuple, expected: str, owner: str = "") -> np.ndarray:
    """``value`` as a finite float array of exactly ``shape``, else :class:`ModelError`.

    ``expected`` says the form in the user's terms (``"3 numbers [m]"``). Booleans, strings,
    None and ragged lists are refused; so are entries above :data:`MAX_MAGNITUDE`.
    """
    def bad():
        return ModelError(field, f"expected {expected}, got {show(value)}", owner)

    if not is_numeric_tree(value):
        raise bad()
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise bad() from None
    if arr.shape != tuple(shape):
        raise bad()
    if not np.isfinite(arr).all():
        raise ModelError(field, f"expected {expected}, all finite, got {show(value)}", owner)
    if (np.abs(arr) > MAX_MAGNITUDE).any():
        raise ModelError(field, f"expected {expected} of magnitude <= {MAX_MAGNITUDE:g}, got {show(value)}", owner)
    return arr


def number(value, field: str, expected: str, owner: str = "") -> float:
    """One finite real number (not a bool or a string)."""
    return float(numbers(value, field, (), expected, owner))


def text(value, field: str, owner: str = "", *, empty: bool = True, one_line: bool = False) -> str:
    """A string (never coerced from a number); ``one_line`` refuses control characters."""
    if not isinstance(value, str):
        raise ModelError(field, f"expected a string, got {show(value)}", owner)
    if not empty and not value.strip():
        raise ModelError(field, "expected a non-empty string", owner)
    if one_line and any(ord(c) < 32 or ord(c) == 127 for c in value):
        raise ModelError(field, f"expected one line of text without control characters, got {show(value)}", owner)
    return value


def safe_name(value, field: str, owner: str = "") -> str:
    """A name that can go into a file name: :data:`NAME_PATTERN` (no path separators, no '..' start)."""
    if not isinstance(value, str) or not NAME_PATTERN.fullmatch(value):
        raise ModelError(field, f"expected a name of {NAME_RULE}, got {show(value)}", owner)
    return value


def frozen_array(a) -> np.ndarray:
    """``a`` as a new read-only float array (a model's arrays are never written after it is built)."""
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def as_table(value, field: str) -> dict:
    """A mapping of name = value as a new dict, else :class:`ModelError` naming ``field``."""
    if not isinstance(value, Mapping):
        raise ModelError(field, f"expected a table of name = value, got {show(value)}")
    return dict(value)

