"""What redundancy buys (issue #11): the best hybrid mode against every actuator in position control.

One Monte Carlo on common poses and common error draws: at each pose the counterpart attaining
LFNI (Eq. 26) in position control, the others in force control, against the least-squares pose
of all m perturbed lengths; beside both, their linear predictions (Eq. 25, E_R). The perturbed
solves and the exclusion codes are those of :mod:`redkin.analysis.monte_carlo`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import validate
from ..errors import InputError, NoUsableDataError, require_memory
from .joint_errors import JointErrorModel, StreamedErrors
from ..model import Manipulator
from .monte_carlo import (CHUNK, COMPILED_CHUNK, MAX_DRAWS, MAX_POSES, describe_exclusions, exclusion_codes, exclusion_counts,
                          linear_rms, linear_rotation_rms, monte_carlo_bytes, nan_array, perturbed_tcp_solves, window_pair)
from ..validate import count, seed_value
from .workspace import evaluate_poses


BEST_HYBRID = "best hybrid (per pose the LFNI counterpart, m - n chains in force control)"
ALL_POSITION = "all-position (every actuator in position control, least-squares pose)"


@dataclass(frozen=True, eq=False)
class ModeComparison:
    """The best hybrid mode against all-position control on common poses and common error draws.

    rows : mode label -> {"rms_length", "rms_rotation", "predicted_length", "predicted_rotation"}
        [m, rad]: the root mean square over every valid pose and draw of |e| and |dtheta|, and the
        linear predictions (LFNI s and ||J_t J_b^+ Theta||_F s; E_R, ||J_w J_b^+ Theta||_F s).
    reduction_pct : 100 (1 - all-position / best hybrid) of each quantity (> 0: redundancy pays).
    poses : (N_c, n) the valid poses (reachable, both modes solved in every draw); excluded :
        {reason: poses}; n_requested : poses drawn; seed; error_model.
    note : the one line for m = n ("" otherwise).
    """

    model: str
    rows: dict
    reduction_pct: dict
    poses: np.ndarray
    excluded: dict
    n_requested: int
    seed: int
    error_model: JointErrorModel
    note: str = ""


def compare_modes(model: Manipulator, window, n_poses: int = 1000, n_draws: int = 50,
                  errors: JointErrorModel = JointErrorModel(), seed: int = 0, max_memory=None,
                  chunk: int | None = None) -> ModeComparison:
    """Monte Carlo of the best hybrid mode (at each pose the counterpart attaining LFNI, Eq. 26,
    exact forward kinematics of its n perturbed lengths) against every actuator in position
    control (:func:`redkin.analysis.forward.least_squares_pose` of all m perturbed lengths), with one error draw
    per (pose, draw, actuator) serving both modes. A pose is kept only where both modes solve
    every draw. With m = n the two modes coincide and ``note`` says so. chunk : about this many
    solves per batch (None: the solver path's own); the errors are drawn a block of poses at a time,
    the same numbers as one draw, so the results do not depend on it."""
    from .indices import nothing_to_choose
    from ..kernels import compiled

    lower, upper = window_pair(window, f"two poses of {model.n} coordinates")
    lower, upper = (validate.poses(w, model.parameterisation, "window") for w in (lower, upper))
    if lower.shape != (model.n,) or upper.shape != (model.n,) or (lower > upper).any():
        raise InputError(f"window: expected (lower, upper), two poses of {model.n} coordinates with lower <= upper")
    n_poses = count(n_poses, "n_poses (poses)", 1, MAX_POSES)
    n_draws = count(n_draws, "n_draws (draws)", 1, MAX_DRAWS)
    seed = seed_value(seed)
    if not isinstance(errors, JointErrorModel):
        raise InputError(f"errors: expected a JointErrorModel, got {type(errors).__name__}")
    require_memory(2 * monte_carlo_bytes(model, n_poses, n_draws, model.m),
                   f"the mode comparison of {n_poses} poses x {n_draws} draws", limit=max_memory)
    rng = np.random.default_rng(seed)
    drawn = rng.uniform(lower, upper, size=(n_poses, model.n))
    ev = evaluate_poses(model, drawn, max_memory=max_memory)
    code = exclusion_codes(np.asarray(ev.reason), np.zeros(n_poses, bool))
    at = np.flatnonzero(code == 0)
    everyone = tuple(range(model.m))
    # each actuator in its unit [m or rad], drawn a block of poses at a time (StreamedErrors: the numbers of
    # one draw of (n_poses, n_draws, m)); per draw only |e| and |dtheta| of each mode are kept
    dq = StreamedErrors(errors, model, rng, n_poses, n_draws, at, everyone)
    size = {k: nan_array((at.size, n_draws)) for k in ("best", "rot best", "all", "rot all")}
    bad = np.zeros(at.size, np.int8)
    best = np.asarray(ev.indices.argmin)[at]
    per = max(1, (chunk if chunk is not None else COMPILED_CHUNK if compiled() else CHUNK) // n_draws)
    for lo in range(0, at.size, per):
        hi = min(at.size, lo + per)
        dq_c = dq.rows(lo, hi)  # (hi - lo, D, m)
        for j in np.unique(best[lo:hi]):
            legs = ev.indices.subsets[j]
            k = np.flatnonzero(best[lo:hi] == j)
            sol = perturbed_tcp_solves(model, drawn[at[lo + k]], legs, dq_c[k][..., list(legs)])
            size["best"][lo + k], size["rot best"][lo + k] = np.linalg.norm(sol.e, axis=-1), np.linalg.norm(sol.rotation, axis=-1)
            bad[lo + k] = np.where(sol.code.any(axis=1), sol.code.max(axis=1), bad[lo + k])
        sol = perturbed_tcp_solves(model, drawn[at[lo:hi]], everyone, dq_c)
        size["all"][lo:hi], size["rot all"][lo:hi] = np.linalg.norm(sol.e, axis=-1), np.linalg.norm(sol.rotation, axis=-1)
        bad[lo:hi] = np.where((bad[lo:hi] == 0) & sol.code.any(axis=1), sol.code.max(axis=1), bad[lo:hi])
    code[at] = bad
    keep = bad == 0
    if not keep.any():
        raise NoUsableDataError(f"compare modes ({model.name}): none of the {n_poses} poses drawn is usable "
                                f"({describe_exclusions(exclusion_counts(code))})")
    poses = drawn[at[keep]]
    # linear predictions, each actuator's standard deviation in its own unit (m or rad): for the
    # best counterpart sqrt(sum_j (J_t J_be^-1 Theta)_kj^2 s_j^2) (= LFNI s when every s_j = s), for
    # all-position the same with J_b^+
    kept = best[keep]
    pred_len, pred_rot = np.empty(poses.shape[0]), np.empty(poses.shape[0])
    for j in np.unique(kept):
        k = np.flatnonzero(kept == j)
        pred_len[k] = np.linalg.norm(linear_rms(model, poses[k], ev.indices.subsets[j], errors), axis=-1)
        pred_rot[k] = linear_rotation_rms(model, poses[k], ev.indices.subsets[j], errors)
    all_len = np.linalg.norm(linear_rms(model, poses, everyone, errors), axis=-1)
    all_rot = linear_rotation_rms(model, poses, everyone, errors)
    rms = lambda x: float(np.sqrt(np.mean(x * x)))  # noqa: E731
    rows = {
        BEST_HYBRID: {"rms_length": rms(size["best"][keep]),
                      "rms_rotation": rms(size["rot best"][keep]),
                      "predicted_length": rms(pred_len), "predicted_rotation": rms(pred_rot)},
        ALL_POSITION: {"rms_length": rms(size["all"][keep]),
                       "rms_rotation": rms(size["rot all"][keep]),
                       "predicted_length": rms(all_len), "predicted_rotation": rms(all_rot)},
    }
    a, b = rows[BEST_HYBRID], rows[ALL_POSITION]
    reduction = {k: 100.0 * (1.0 - b[k] / a[k]) if a[k] else float("nan") for k in a}
    return ModeComparison(model.name, rows, reduction, poses, exclusion_counts(code), n_poses, seed, errors, nothing_to_choose(model))
