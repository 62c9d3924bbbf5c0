"""Design samples within the bounds of a model's [design.variables] (issue 13).

sobol   scrambled Sobol' points (scipy.stats.qmc, seeded), scaled to [lower, upper]
random  uniform draws of numpy's Generator(seed)
grid    the full factorial of ``counts`` values per variable, np.linspace(lower, upper, count)
        (a count of 1 takes the variable's default)
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from ..errors import InputError
from ..validate import count, count_text, is_integer, seed_value

SAMPLERS = ("sobol", "grid", "random")
#: Most designs one sweep may hold (a typo such as --designs 10^12 is refused at once).
MAX_DESIGNS = 10**8


def grid_counts(spec, names) -> tuple[int, ...]:
    """Values per variable from SPEC: one count for every variable ('5'), one per variable ('5,5,3,3'),
    or name=count pairs ('lambda1=5,lambda3=9'; the others take 1: their default)."""
    k = len(names)

    def one(value, field: str) -> int:  # text (the CLI's SPEC) is read by the same rule as a number
        return (count_text if isinstance(value, str) else count)(value, field, 1, 10**6)

    if is_integer(spec):
        parts = [spec]
    elif isinstance(spec, str):
        parts = [p.strip() for p in spec.split(",") if p.strip()]
    else:
        parts = list(spec) if np.iterable(spec) else [spec]
    hint = f"one count, {k} counts ({', '.join(names)}) or name=count pairs, e.g. 5 or {names[0]}=5"
    try:
        if parts and all(isinstance(p, str) and "=" in p for p in parts):
            pairs = dict((a.strip(), b) for a, b in (p.split("=", 1) for p in parts))
            unknown = sorted(set(pairs) - set(names))
            if unknown:
                raise InputError(f"grid: unknown variable(s) {unknown}; the model's: {', '.join(names)}")
            counts = [one(pairs.get(n, "1"), f"grid ({n})") for n in names]
        elif len(parts) in (1, k):
            counts = [one(p, "grid") for p in parts] * (k if len(parts) == 1 else 1)
        else:
            raise ValueError
    except (ValueError, TypeError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f"grid: expected {hint}, got {spec!r}") from None
    if math.prod(counts) > MAX_DESIGNS:
        raise InputError(f"grid: {' x '.join(map(str, counts))} = {math.prod(counts):.3g} designs, more than "
                         f"{MAX_DESIGNS:.0e}; use fewer values per variable")
    return tuple(counts)


def grid_designs(lower, upper, default, counts) -> np.ndarray:
    """Full factorial (prod(counts), k), the last variable fastest."""
    axes = [np.linspace(lo, hi, c) if c > 1 else np.array([d]) for lo, hi, d, c in zip(lower, upper, default, counts)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(axes))


def sample_designs(sampler: str, designs: int, lower, upper, seed: int) -> np.ndarray:
    """``designs`` points (designs, k) of the sobol or random sampler within [lower, upper], seeded."""
    if sampler not in ("sobol", "random"):
        raise InputError(f"sampler: expected one of {', '.join(SAMPLERS)}, got {sampler!r}")
    designs = count(designs, "designs", 1, MAX_DESIGNS)
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    rng = np.random.default_rng(seed_value(seed))
    if sampler == "random":
        u = rng.random((designs, lower.size))
    else:
        from scipy.stats import qmc

        with warnings.catch_warnings():  # a count that is not a power of 2 is fine for a sweep
            warnings.simplefilter("ignore", UserWarning)
            u = qmc.Sobol(lower.size, scramble=True, rng=rng).random(designs)
    return lower + u * (upper - lower)
