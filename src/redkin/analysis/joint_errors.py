"""Actuator errors of the position-controlled chains (paper Sec. 3.2, Eq. 23).

Every actuator's error is drawn in its own unit (issue #10): a length [m] for a P actuator, an
angle [rad] for an R one (model.actuator_units); JointErrorModel holds a bound per unit (or per
actuator) and refuses a model whose units it has no bound for, so a length bound is never taken for
an angle. Theta (Eq. 23) stays a dimensionless relative weight: s_j = theta_j bound_j / sqrt(3)
(uniform) or theta_j sigma_j (normal), in actuator j's unit. :class:`StreamedErrors` draws them a
block of poses at a time for the Monte Carlo runs (:mod:`redkin.analysis.monte_carlo`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError


#: Units an actuator error may be written in: suffix -> (SI unit of the actuator, factor to SI).
#: A P actuator's value is a length [m]; an R actuator's an angle [rad] (model.actuator_units).
ERROR_UNITS = {"m": ("m", 1.0), "mm": ("m", 1e-3), "um": ("m", 1e-6),
               "rad": ("rad", 1.0), "mrad": ("rad", 1e-3), "urad": ("rad", 1e-6), "deg": ("rad", np.pi / 180.0)}
#: How people read each SI actuator unit in tables and lines: (unit shown, factor from SI).
SHOWN_UNIT = {"m": ("mm", 1e3), "rad": ("mrad", 1e3)}
ERRORS_FORM = ("KIND:SPEC with KIND uniform (bound) or normal (sigma); SPEC a length bound in m for "
               "models whose actuators are all lengths (uniform:1e-4), one bound per unit "
               "(uniform:1e-4m,2e-4rad), or one per actuator (uniform:1e-4,1e-4,2e-4rad; a bare number is in m); "
               "units m, mm, um, rad, mrad, urad, deg")


def _positive(value, what: str) -> float:
    try:
        ok = not isinstance(value, (bool, np.bool_)) and bool(np.isfinite(value) and value > 0)
    except TypeError:
        ok = False
    if not ok:
        raise InputError(f"errors: {what} must be a positive finite number, got {value!r}")
    return float(value)


def _legs_text(legs) -> str:
    return ",".join(str(i + 1) for i in legs)


@dataclass(frozen=True)
class JointErrorModel:
    """Independent actuator errors of the position-controlled chains, each in its actuator's unit.

    kind : "uniform" (on [-bound, bound]) or "normal" (sigma = bound).
    scale : [m] the bound of a length (P) actuator, 1e-4 m (0.1 mm) by default, the paper's (Sec. 3.2);
        None: not given (then the model must have no P actuator).
    angle_scale : [rad] the bound of an angle (R) actuator; None (default): not given, and a model
        with an R actuator is refused (:meth:`actuator_scales`) rather than given a length as an angle.
    per_actuator : optional ((value, unit), ...), one per actuator in leg order, value in SI of its
        unit ("m" or "rad"); overrides scale and angle_scale and must match the model's actuator units.
    The error of actuator i is bound_i * theta_i * u, u uniform on [-1, 1] or standard normal: the
    Theta weights (Eq. 23) are dimensionless relative weights, the bound carries the unit.
    """

    kind: str = "uniform"
    scale: float | None = 1e-4
    angle_scale: float | None = None
    per_actuator: tuple | None = None

    def __post_init__(self):
        if not isinstance(self.kind, str) or self.kind not in ("uniform", "normal"):
            raise InputError(f"errors: kind must be 'uniform' or 'normal', got {self.kind!r}")
        if self.scale is not None:
            try:
                ok = not isinstance(self.scale, (bool, np.bool_)) and bool(np.isfinite(self.scale) and self.scale > 0)
            except TypeError:
                ok = False
            if not ok:
                raise InputError(f"errors: scale must be a positive finite length [m], got {self.scale!r}")
        if self.angle_scale is not None:
            _positive(self.angle_scale, "angle_scale (an angle [rad])")
        if self.per_actuator is not None:
            try:
                pairs = tuple((_positive(v, f"the bound of actuator {i + 1}"), u)
                              for i, (v, u) in enumerate(self.per_actuator))
            except (TypeError, ValueError) as exc:
                if isinstance(exc, InputError):
                    raise
                raise InputError(f"errors: per_actuator must be ((value, 'm' or 'rad'), ...), got {self.per_actuator!r}") from None
            if not pairs or any(u not in ("m", "rad") for _, u in pairs):
                raise InputError(f"errors: per_actuator must be ((value, 'm' or 'rad'), ...), got {self.per_actuator!r}")
            object.__setattr__(self, "per_actuator", pairs)
        elif self.scale is None and self.angle_scale is None:
            raise InputError("errors: give a length bound (scale [m]), an angle bound (angle_scale [rad]) or per_actuator")

    @classmethod
    def parse(cls, text: str) -> "JointErrorModel":
        """The error model of ``text`` (the CLI's --errors form, :data:`ERRORS_FORM`), InputError otherwise.

        uniform:1e-4 -> scale 1e-4 m; uniform:1e-4m,2e-4rad (or 0.1mm,0.2mrad) -> a bound per unit;
        uniform:1e-4,1e-4,2e-4rad -> a bound per actuator (a bare number is a length in m)."""
        if not isinstance(text, str) or not text.strip():
            raise InputError(f"errors: expected {ERRORS_FORM}, got {text!r}")
        kind, colon, spec = text.strip().partition(":")
        if not colon or not spec.strip():
            raise InputError(f"errors: expected {ERRORS_FORM}, got {text!r}")
        items = []
        for item in spec.split(","):
            item = item.strip().lower()
            number = item.rstrip("abcdefghijklmnopqrstuvwxyz")
            suffix = item[len(number):]
            if suffix and suffix not in ERROR_UNITS:
                raise InputError(f"errors: unknown unit {suffix!r} in {text!r}; expected {ERRORS_FORM}")
            try:
                value = float(number)
            except ValueError:
                raise InputError(f"errors: {item!r} is not a number with an optional unit; expected {ERRORS_FORM}") from None
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"errors: every bound must be a finite number > 0, got {item!r} in {text!r}")
            unit, factor = ERROR_UNITS[suffix or "m"]
            items.append((value * factor, unit, bool(suffix)))
        units = [u for _, u, _ in items]
        if len(items) == 1 and not items[0][2]:
            return cls(kind, items[0][0])  # a bare number: the length bound [m]
        if all(tagged for *_, tagged in items) and len(set(units)) == len(units):  # one bound per unit
            by = {u: v for v, u, _ in items}
            return cls(kind, by.get("m"), by.get("rad"))
        return cls(kind, None, None, tuple((v, u) for v, u, _ in items))

    def actuator_scales(self, model) -> np.ndarray:
        """(m,) the bound (uniform) or sigma (normal) of every actuator of ``model``, each in its unit
        (model.actuator_units: m or rad). InputError (naming errors and the model's units) when a
        unit has no bound or a per-actuator list does not match."""
        units = tuple(getattr(model, "actuator_units", ("m",) * model.m))
        shown = f"model {model.name!r} has actuator units [{', '.join(units)}] (legs 1..{len(units)})"
        if self.per_actuator is not None:
            if len(self.per_actuator) != len(units):
                raise InputError(f"errors: {len(self.per_actuator)} per-actuator bounds given; {shown}, one bound each")
            wrong = [i for i, ((_, u), mu) in enumerate(zip(self.per_actuator, units)) if u != mu]
            if wrong:
                i = wrong[0]
                raise InputError(f"errors: the bound of actuator {i + 1} is in {self.per_actuator[i][1]} but {shown} "
                                 f"(a bare number is in m; write e.g. 2e-4rad for an angle)")
            return np.array([v for v, _ in self.per_actuator])
        by = {"m": self.scale, "rad": self.angle_scale}
        missing = sorted({u for u in units if by.get(u) is None})
        if missing:
            legs = [i for i, u in enumerate(units) if u in missing]
            what = {"rad": "an angle bound (e.g. uniform:1e-4m,2e-4rad or uniform:2e-4rad)",
                    "m": "a length bound (e.g. uniform:1e-4m,2e-4rad)"}
            raise InputError(f"errors: no bound in {' or '.join(missing)} for legs {_legs_text(legs)}: {shown}; give "
                             + " and ".join(what[u] for u in missing))
        return np.array([by[u] for u in units], float)

    def actuator_std(self, model) -> np.ndarray:
        """(m,) standard deviation of every actuator's error with theta = 1, in its unit [m or rad]."""
        s = self.actuator_scales(model)
        return s / np.sqrt(3.0) if self.kind == "uniform" else s

    @property
    def unit_std(self) -> float:
        """Standard deviation [m] of a length (P) actuator with theta = 1: bound / sqrt(3) (uniform) or sigma."""
        if self.scale is None:
            raise InputError("errors: no length bound [m] given (this error model has angle bounds only)")
        return self.scale / np.sqrt(3.0) if self.kind == "uniform" else self.scale

    def sample(self, rng: np.random.Generator, shape: tuple, theta, scales=None) -> np.ndarray:
        """Errors (*shape, m) for actuators weighted by theta (m,), each scaled by its bound
        ``scales`` (m,) in its unit [m or rad] (None: the length bound for every actuator)."""
        theta = np.asarray(theta, float)
        if scales is None:
            self.unit_std  # noqa: B018 (InputError when there is no length bound)
            scales = self.scale
        scales = np.asarray(scales, float)
        if self.kind == "uniform":
            unit = rng.uniform(-1.0, 1.0, size=tuple(shape) + theta.shape)
        else:
            unit = rng.standard_normal(size=tuple(shape) + theta.shape)
        return scales * theta * unit

    def draw(self, model, rng: np.random.Generator, shape: tuple) -> np.ndarray:
        """Errors (*shape, m) of ``model``'s actuators, each in its unit [m or rad] (theta-weighted)."""
        return self.sample(rng, shape, model.theta, self.actuator_scales(model))

    @staticmethod
    def _one(kind: str, value: float, unit: str) -> str:
        name, factor = SHOWN_UNIT[unit]
        v = value * factor
        return f"uniform on [-{v:g}, {v:g}] {name}" if kind == "uniform" else f"normal, sigma {v:g} {name}"

    def describe(self, model=None) -> str:
        """One line: the distribution and its bound per unit (or per actuator); with ``model``, the
        legs each bound applies to. ``uniform on [-0.1, 0.1] mm`` for the paper's default."""
        if self.per_actuator is not None:
            return f"{self.kind}, per actuator: " + ", ".join(
                f"leg {i + 1} " + self._one(self.kind, v, u).split(" on ")[-1].split(", ")[-1]
                for i, (v, u) in enumerate(self.per_actuator))
        parts = [(u, s) for u, s in (("m", self.scale), ("rad", self.angle_scale)) if s is not None]
        units = tuple(getattr(model, "actuator_units", ("m",) * model.m)) if model is not None else ()
        used = [(u, s) for u, s in parts if u in units]
        if used:  # with a model: the bounds it uses, and the legs they apply to
            if len(used) == 1 and len(set(units)) == 1:
                return self._one(self.kind, used[0][1], used[0][0]) + f" ({'P' if used[0][0] == 'm' else 'R'} actuators)"
            return "; ".join(self._one(self.kind, s, u) + f" ({'P' if u == 'm' else 'R'} actuators, legs "
                             f"{_legs_text(i for i, x in enumerate(units) if x == u)})" for u, s in used)
        if parts == [("m", self.scale)]:
            return self._one(self.kind, self.scale, "m")
        return "; ".join(self._one(self.kind, s, u) + (" (P actuators)" if u == "m" else " (R actuators)") for u, s in parts)


class StreamedErrors:
    """Joint errors of the poses ``at`` (sorted indices into n_poses drawn poses) drawn on demand, in pose
    order, from ``rng``: ``errors.draw(model, rng, (n_poses, n_draws))[at][..., legs]`` number for number (a
    Generator fills a request in C order, so consecutive requests continue one stream), without holding
    the (n_poses, n_draws, m) array. shape (len(at), n_draws, len(legs)); :meth:`rows` in increasing order."""

    def __init__(self, errors, model, rng, n_poses: int, n_draws: int, at, legs):
        self.errors, self.model, self.rng, self.at, self.legs = errors, model, rng, np.asarray(at), list(legs)
        self.shape = (self.at.size, int(n_draws), len(self.legs))
        self.done = 0  # poses whose errors have been drawn

    def rows(self, lo: int, hi: int) -> np.ndarray:
        """(hi - lo, n_draws, k) errors of the poses at[lo:hi] (after those of at[:lo])."""
        upto = int(self.at[hi - 1]) + 1 if hi > lo else self.done
        block = self.errors.draw(self.model, self.rng, (upto - self.done, self.shape[1]))
        out = block[self.at[lo:hi] - self.done][..., self.legs]
        self.done = upto
        return out
