"""Published machines as code, and the trajectories model files name (issue 21).

- :mod:`redkin.cases.paper`: the paper's RPU-UPR-2UPU family (design vector lambda, Eq. 30), its
  constants, the Eq. (33) test trajectory and the strategies of Table 5.
- :data:`GENERATORS` and :func:`trajectory_samples`: a model's named trajectory (a [trajectories.NAME]
  table, :class:`redkin.model.TrajectorySpec`) as times and poses, either its waypoints interpolated or
  a published generator by name. The names a model file may use are
  :data:`redkin.model.TRAJECTORY_GENERATORS` (the model layer checks them when a model is built); a test
  holds the two tables to the same names.

This layer sits above ``analysis`` and ``io`` (it uses the trajectory simulation's strategies,
:mod:`redkin.analysis.trajectory`) and below ``design``, ``report`` and ``cli``, which use it.
"""

from __future__ import annotations

import numpy as np

from ..analysis.trajectory import MAX_SAMPLES, interpolate_waypoints
from ..validate import count
from ..errors import InputError
from ..model import Manipulator, TrajectorySpec
from .paper import paper_trajectory

#: Named trajectory generators: name -> f(window, samples, duration) -> (t (T,), poses (T, n)).
GENERATORS = {"paper-eq33": paper_trajectory}


def trajectory_samples(model: Manipulator, spec, samples: int | None = None, window=None) -> tuple[np.ndarray, np.ndarray]:
    """Times t (T,) [s] and poses (T, n) of a named trajectory (:class:`redkin.model.TrajectorySpec`).

    samples : uniform time samples (default the spec's). window : (lower, upper) for a generator,
    overriding the spec's named window (a generator without one needs it). Waypoints: ``samples``
    uniform times on [t_0, t_K] joined by the waypoints' own times (T >= samples; a grid time within
    1e-9 of the span of a waypoint's is replaced by it), so the sampled path passes every waypoint.
    """
    if not isinstance(spec, TrajectorySpec):
        raise InputError(f"trajectory: expected a TrajectorySpec (one of model.trajectories), got {type(spec).__name__}")
    samples = count(spec.samples if samples is None else samples, "samples", 2, MAX_SAMPLES)
    if spec.generator is not None:
        if window is None:
            if spec.window is None:
                raise InputError(f"trajectory {spec.name!r}: generator {spec.generator} needs a window (give one)")
            window = model.windows[spec.window]
        return GENERATORS[spec.generator](window, samples, spec.duration)
    grid = np.linspace(spec.t[0], spec.t[-1], samples)
    near = np.abs(grid[:, None] - spec.t[None, :]).min(axis=1) <= 1e-9 * (spec.t[-1] - spec.t[0])
    t = np.union1d(grid[~near], spec.t)  # every waypoint is a sample (its exact time)
    return t, interpolate_waypoints(spec.t, spec.poses, t, spec.interpolation)
