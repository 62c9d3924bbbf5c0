"""One check per kind of input, with one meaning everywhere (issue 21).

Every check raises :class:`redkin.errors.InputError` (a ``ValueError``) with one line that
names the field, says what form was expected and shows what was given. The Python API, the model
files and the command line use the same checks, so a value gets the same answer on every path:

- a **count** (:func:`count`: poses, draws, runs, samples, iterations, designs, workers, threads)
  and a **seed** (:func:`seed_value`) are integers: a Python ``int`` or a NumPy integer. A float is
  refused even when integral (``3.0``, as ``range`` and NumPy's shapes refuse it), and so are a
  bool, a string (``"3"``) and None. Text (a command-line option, an environment variable, a
  grid SPEC) is read by :func:`count_text` / :func:`seed_text`: the digits of an integer, then
  the same bounds, so ``--poses 3.0`` is refused as ``count=3.0`` and ``samples = 3.0`` are.
- a **real number** (:func:`positive_number`, :func:`number_text`), a **vector** (:func:`vector3`,
  :func:`direction`), **poses** (:func:`poses`), an **interval** (:func:`interval`) and arrays
  (:func:`finite_array`): finite floats of the stated shape; strings, booleans and complex
  numbers are refused.
- **leg indices** (:func:`legs_subset`): the Python API counts legs and actuators from 0, and its
  messages show the caller's 0-based indices as given; the command line and model files count
  from 1.

Output paths are checked by :func:`redkin.outputs.check_file` and
:func:`redkin.outputs.check_directory` (they look at the file system). Model files name their
fields with the file and the field path (:class:`redkin.model.ModelError`), from the same rules.
"""

from __future__ import annotations

from collections import abc
import itertools
import numbers
import re

import numpy as np

from .errors import InputError


def _short(value, limit: int = 60) -> str:
    """``repr(value)`` cut to ``limit`` characters (a huge array never floods a message)."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _is_real_number(x) -> bool:
    """A real number that is not a bool (``True`` is not 1.0 here) and not a string."""
    return isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_))


def float_array(value, field: str, shape_hint: str) -> np.ndarray:
    """``value`` as a float array, or InputError naming ``field``.

    Accepted: real numbers, (nested) lists/tuples of them and numeric arrays. Refused:
    strings (also "1.5"), booleans, complex numbers, None, ragged nesting and other objects.
    """
    if isinstance(value, (str, bytes)):
        raise InputError(f"{field}: expected numbers of shape {shape_hint}, got the string {_short(value)}")
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):  # ragged nesting, objects NumPy cannot hold
        raise InputError(f"{field}: expected numbers of shape {shape_hint}, got {_short(value)}") from None
    kind = raw.dtype.kind
    if kind in "iuf":
        return raw.astype(float, copy=False)
    if kind == "O" and all(_is_real_number(x) for x in raw.flat):
        try:
            return raw.astype(float)
        except (OverflowError, ValueError, TypeError):  # e.g. an integer beyond the float range
            raise InputError(f"{field}: expected finite numbers of shape {shape_hint}, got {_short(value)}") from None
    what = {"b": "booleans", "U": "strings", "S": "strings", "c": "complex numbers"}.get(kind, _short(value))
    raise InputError(f"{field}: expected real numbers of shape {shape_hint}, got {what}")


def finite_array(value, field: str, last: int | None, shape_hint: str, min_ndim: int = 1) -> np.ndarray:
    """A finite float array whose last axis has length ``last`` (if given)."""
    arr = float_array(value, field, shape_hint)
    if arr.ndim < min_ndim or (last is not None and arr.shape[-1] != last):
        raise InputError(f"{field}: expected shape {shape_hint}, got shape {arr.shape}")
    with np.errstate(over="ignore", invalid="ignore"):
        total = np.sum(arr)
    if np.isfinite(total):  # one pass, no temporary: a NaN or inf entry makes the sum NaN or inf
        return arr
    bad = ~np.isfinite(arr)  # the sum may also overflow: look at the entries
    if bad.any():
        where = tuple(int(i) for i in np.argwhere(bad)[0])
        raise InputError(
            f"{field}: {int(bad.sum())} non-finite value(s) (NaN or inf), first at index {where}; "
            "every entry must be a finite number"
        )
    return arr


def poses(p, parameterisation, field: str = "pose") -> np.ndarray:
    """Validate poses (..., n) for a parameterisation; names the coordinates in the error."""
    hint = f"(..., {parameterisation.n}) [{parameterisation.describe()}]"
    return finite_array(p, field, parameterisation.n, hint)


def vector3(value, field: str, unit: str = "m") -> np.ndarray:
    """A 3-vector (3,) of finite numbers [unit], as a new read-only array (the caller's is never frozen)."""
    arr = finite_array(value, field, 3, f"(3,) [{unit}]")
    if arr.shape != (3,):
        raise InputError(f"{field}: expected shape (3,) [{unit}], got shape {arr.shape}")
    arr = np.array(arr)
    arr.setflags(write=False)
    return arr


def direction(value, field: str) -> np.ndarray:
    """A direction: a non-zero 3-vector, returned as a new read-only unit vector (3,) [-]."""
    v = vector3(value, field, "-")
    norm = float(np.linalg.norm(v))
    if norm == 0.0:
        raise InputError(f"{field}: expected a non-zero direction, got {_short(value)}")
    v = v / norm
    v.setflags(write=False)
    return v


def interval(value, field: str, unit: str) -> np.ndarray:
    """A (2,) [lo, hi] with lo < hi."""
    arr = finite_array(value, field, 2, f"[lo, hi] [{unit}]")
    if arr.shape != (2,):
        raise InputError(f"{field}: expected [lo, hi] [{unit}], got shape {arr.shape}")
    if not arr[0] < arr[1]:
        raise InputError(f"{field}: expected lo < hi, got [{arr[0]}, {arr[1]}] [{unit}]")
    return arr


def positive_number(value, field: str, unit: str = "", upper: float | None = None) -> float:
    """A finite real number > 0 and <= ``upper`` if given (not a bool, not a string): a tolerance,
    a step, a time. Text goes through :func:`number_text` first."""
    if not _is_real_number(value) or not (np.isfinite(value) and value > 0 and (upper is None or value <= upper)):
        span = "> 0" if upper is None else f"in (0, {upper:g}]"
        raise InputError(f"{field}: expected a finite number {span}{f' [{unit}]' if unit else ''}, got {_short(value)}")
    return float(value)


def number_text(text: str, field: str, unit: str = "") -> float:
    """A real number written as text (``0.5``, ``1e-9``, as Python's ``float`` reads it); the range is
    the caller's check (:func:`positive_number`, ...). NaN and infinities are refused here."""
    try:
        value = float(text)
    except (TypeError, ValueError):
        value = float("nan")
    if not np.isfinite(value):
        raise InputError(f"{field}: expected a finite number{f' [{unit}]' if unit else ''}, got {_short(text)}")
    return value


#: The largest count accepted unless the caller bounds it otherwise: beyond 10**9 of anything (poses,
#: draws, samples, designs) no run finishes, and the index tables of the kernels would overflow.
MAX_COUNT = 10**9
#: Seeds of NumPy's Generator are read as 64-bit signed integers here: 0..2**63 - 1.
MAX_SEED = 2**63 - 1

_INTEGER_TEXT = re.compile(r"[+-]?[0-9]+(?:_[0-9]+)*", re.ASCII)


def _bound(n: int) -> str:
    """An integer bound as a message shows it: 10**9 and 2**63-1 by their form, others in digits."""
    if n == MAX_SEED:
        return "2**63-1"
    k = len(str(n)) - 1
    return f"10**{k}" if k >= 6 and n == 10**k else str(n)


def _expected_integer(field: str, lower: int, upper: int | None, got: str) -> InputError:
    span = f">= {lower}" if upper is None else f"in {lower}..{_bound(upper)}"
    return InputError(f"{field}: expected an integer {span}, got {got}")


def is_integer(value) -> bool:
    """True for an integer value: a Python ``int`` or a NumPy integer scalar; never a bool, a float
    (not even 3.0: a count is written as an integer, as ``range`` and NumPy's shapes want it), a
    string or an array."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def count(value, field: str, lower: int = 1, upper: int | None = MAX_COUNT) -> int:
    """``value`` as an ``int`` in [lower, upper] (upper None: no bound), or InputError naming ``field``.

    The one rule for every count of the Python API and the model files (poses, draws, runs, samples,
    iterations, designs, workers, threads, ...): :func:`is_integer` (so ``3`` and ``np.int64(3)``
    pass; ``3.0``, ``"3"``, ``True`` and ``None`` are refused), within the bounds. Text from a
    command line or the environment goes through :func:`count_text`, which applies the same rule.
    """
    if not is_integer(value) or value < lower or (upper is not None and value > upper):
        raise _expected_integer(field, lower, upper, _short(value))
    return int(value)


def seed_value(value, field: str = "seed") -> int:
    """A seed of NumPy's random Generator: a :func:`count` in 0..2**63-1."""
    return count(value, field, 0, MAX_SEED)


def count_text(text: str, field: str, lower: int = 1, upper: int | None = MAX_COUNT) -> int:
    """A count written as text (a command-line option, an environment variable, a grid SPEC): the
    digits of an integer (a sign, surrounding blanks and Python's ``_`` digit separators allowed),
    then :func:`count`'s bounds. ``"3.0"`` and ``"1e3"`` are refused, as 3.0 and 1000.0 are by
    :func:`count`: the command line and the API give every value the same answer."""
    if not isinstance(text, str) or not _INTEGER_TEXT.fullmatch(text.strip()):
        raise _expected_integer(field, lower, upper, _short(text))
    value = int(text.strip())
    if value < lower or (upper is not None and value > upper):
        raise _expected_integer(field, lower, upper, _short(text))
    return value


def seed_text(text: str, field: str = "--seed") -> int:
    """A seed written as text: :func:`count_text` in 0..2**63-1."""
    return count_text(text, field, 0, MAX_SEED)


def _shown_legs(items: list, more: bool = False) -> str:
    """The caller's leg indices as a short tuple text, ``(1, 2, 4)``, whatever they are (``more``: the
    caller gave further ones, shown as ``...``)."""
    text = "(" + ", ".join(map(_shown_leg, items)) + (", ..." if more else "," if len(items) == 1 else "") + ")"
    return text if len(text) <= 60 else text[:57] + "..."


def _shown_leg(i) -> str:
    """One leg index as the caller wrote it (a NumPy scalar without its ``np.float64(...)`` wrapper)."""
    return repr(i.item()) if isinstance(i, np.generic) else _short(i, 20)


def a_or_an(word) -> str:
    """``word`` with its indefinite article as spoken: 'a 3-DOF', 'a 6-DOF', 'an 8-DOF', 'an 11-DOF'."""
    text = str(word)
    spoken_vowel = re.match(r"8|1[18](?!\d)|[aeiouAEIOU]", text) is not None
    return f"{'an' if spoken_vowel else 'a'} {text}"


def legs_subset(legs, m: int, field: str = "legs", ordered: bool = True) -> tuple[int, ...]:
    """Validate 0-based leg indices (integers, distinct, in 0..m-1), returned in the caller's order.

    The one leg/actuator validator of the Python API (legs, force legs, counterpart subsets, strategy
    subsets): every public function takes and returns legs as 0-based indices, as NumPy and
    :attr:`redkin.analysis.indices.LocalIndices.subsets` count them. Refused with one
    line naming ``field`` and the expected form, then what is wrong, e.g.
    ``legs: expected distinct 0-based leg indices in 0..3, got (1, 2, 4): 4 is out of range``:
    a float (also 1.0 and NumPy floats), a bool, a string, None, a duplicate, a negative index or
    one >= m. Integers and NumPy integers are accepted. The order matters: lengths given with
    these legs are read in the same order, so a set, frozenset or dict (no order of its own; a set
    of small integers iterates sorted) is refused, unless ``ordered=False`` (a set of legs where
    the order means nothing, e.g. force legs).
    """
    expected = f"{field}: expected distinct 0-based leg indices in 0..{m - 1}"
    if isinstance(legs, (str, bytes)) or not np.iterable(legs):
        raise InputError(f"{expected} (a list or tuple of integers), got {_short(legs)}")
    if isinstance(legs, (abc.Set, abc.Mapping, abc.ValuesView)):  # no order of its own (a set iterates sorted)
        if ordered or not isinstance(legs, abc.Set):
            raise InputError(f"{expected} (a list or tuple of integers, in the order of the values given with them), "
                             f"got a {type(legs).__name__}, which has no order")
        legs = list(legs)
    if isinstance(legs, np.ndarray) and legs.ndim != 1:
        raise InputError(f"{expected} (a flat list), got an array of shape {legs.shape}")
    items = list(itertools.islice(legs, m + 1))  # more than m can never be distinct legs (a huge range is not listed)
    got = f"{expected}, got {_shown_legs(items[:m], len(items) > m)}"
    if len(items) > m:
        raise InputError(f"{got}: more than {m} legs")
    for i in items:
        if not isinstance(i, (int, np.integer)) or isinstance(i, (bool, np.bool_)):
            raise InputError(f"{got}: {_shown_leg(i)} ({type(i).__name__}) is not an integer")
    idx = tuple(int(i) for i in items)
    for i in idx:
        if not 0 <= i < m:
            raise InputError(f"{got}: {i} is out of range{' (negative)' if i < 0 else ''}")
    seen = set()
    for i in idx:
        if i in seen:
            raise InputError(f"{got}: {i} appears twice")
        seen.add(i)
    return idx
