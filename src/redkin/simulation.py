"""Monte Carlo TCP-error simulation (paper Sec. 3.2, 3.3, 4.2; Algorithms 1-3).

Joint errors act on the position-controlled chains only; the force-controlled
chain contributes none. The perturbed pose is the EXACT forward kinematics of
the perturbed lengths of the position-controlled chains (Algorithm 1, line 8),
solved by batched Newton and checked per solve; the TCP error is
e = TCP(p) - TCP(p_r) [m] in the base frame. The linear map of Eq. (25)
gives the prediction the simulation is compared with:

    rms(e_k) ~= sqrt(sum_j (Lambda_k J_t J_be^-1)_kj^2 s_j^2),   s_j = std of leg j's error.

Statistics follow conventions.md ("Error simulations").
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import checks
from .indices import counterpart_subsets, first_minimiser, force_label, force_legs, tcp_error_gains
from .kinematics import forward_kinematics, inverse_kinematics, kinematic_state, tcp_position
from .model import Manipulator
from .workspace import evaluate_poses

# ---------------------------------------------------------------- joint errors


@dataclass(frozen=True)
class JointErrorModel:
    """Independent joint errors of the position-controlled chains.

    kind : "uniform" (on [-scale, scale]) or "normal" (sigma = scale).
    scale : [m], 1e-4 m (0.1 mm) by default, the paper's bound (Sec. 3.2).
    The error of leg i is additionally scaled by the model's Theta weight theta_i (Eq. 23).
    """

    kind: str = "uniform"
    scale: float = 1e-4

    def __post_init__(self):
        if self.kind not in ("uniform", "normal"):
            raise ValueError(f"errors: kind must be 'uniform' or 'normal', got {self.kind!r}")
        if not (np.isfinite(self.scale) and self.scale > 0):
            raise ValueError(f"errors: scale must be a positive length [m], got {self.scale!r}")

    @property
    def unit_std(self) -> float:
        """Standard deviation [m] of a leg with theta = 1: e / sqrt(3) (uniform) or sigma."""
        return self.scale / np.sqrt(3.0) if self.kind == "uniform" else self.scale

    def sample(self, rng: np.random.Generator, shape: tuple, theta) -> np.ndarray:
        """Errors (*shape, m) [m] for legs weighted by theta (m,)."""
        theta = np.asarray(theta, float)
        if self.kind == "uniform":
            unit = rng.uniform(-1.0, 1.0, size=tuple(shape) + theta.shape)
        else:
            unit = rng.standard_normal(size=tuple(shape) + theta.shape)
        return self.scale * theta * unit

    def describe(self) -> str:
        return (f"uniform on [-{self.scale * 1e3:g}, {self.scale * 1e3:g}] mm" if self.kind == "uniform"
                else f"normal, sigma {self.scale * 1e3:g} mm")


def _position_legs(m: int, force_legs) -> tuple[int, ...]:
    force = set(checks.legs_subset(force_legs, m, "force legs")) if len(force_legs) else set()
    return tuple(i for i in range(m) if i not in force)


def linear_rms(model: Manipulator, p, legs, errors: JointErrorModel) -> np.ndarray:
    """Predicted rms (..., 3) [m] of e_x, e_y, e_z from the linear map (Eq. 25) for the
    counterpart ``legs`` (n legs; with more, the least-squares map J_t (J_S^T J_S)^-1 J_S^T)."""
    st = kinematic_state(model, p)
    legs = list(legs)
    if len(legs) == model.n:
        G, _ = tcp_error_gains(st.J_b, st.J_t, model.theta, (tuple(legs),))
        G = G[..., 0, :, :]
    else:
        J = st.J_b[..., legs, :]
        G = st.J_t @ np.linalg.pinv(J) * model.theta[legs]
    return np.sqrt(np.sum(G * G, axis=-1)) * errors.unit_std


# ---------------------------------------------------------------- Algorithm 1: workspace


@dataclass(frozen=True, eq=False)
class WorkspaceSimulation:
    """Algorithm 1 output.

    poses (N_c, n); errors (N_c, N_t, 3) [m] TCP errors (NaN where the solve failed);
    rms (N_c, 4) [m] per-pose rms of e_x, e_y, e_z and of |e| over the draws;
    predicted (N_c, 4) [m] the linear prediction of the same; failed_solves int;
    fk_residual_max [m] the largest |IK(p_r) - q_r| over the converged solves.
    """

    model: str
    poses: np.ndarray
    errors: np.ndarray
    rms: np.ndarray
    predicted: np.ndarray
    failed_solves: int
    fk_residual_max: float
    position_legs: tuple[int, ...]
    window: tuple[np.ndarray, np.ndarray]
    error_model: JointErrorModel
    seed: int

    def summary(self) -> dict:
        """Table 3 form [m]: statistics of the per-pose rms values, and of the raw samples |e_k|, |e|."""
        keys = ("x", "y", "z", "length")
        raw = np.concatenate((np.abs(self.errors), np.linalg.norm(self.errors, axis=-1)[..., None]), axis=-1)
        raw = raw.reshape(-1, 4)
        raw = raw[np.isfinite(raw).all(axis=1)]
        return {
            "per_pose_rms": {s: dict(zip(keys, map(float, f(self.rms, axis=0)))) for s, f in
                             (("min", np.nanmin), ("mean", np.nanmean), ("max", np.nanmax))},
            "raw_samples": {s: dict(zip(keys, map(float, f(raw, axis=0)))) for s, f in
                            (("min", np.min), ("mean", np.mean), ("max", np.max))},
            "predicted_rms": {s: dict(zip(keys, map(float, f(self.predicted, axis=0)))) for s, f in
                              (("min", np.min), ("mean", np.mean), ("max", np.max))},
        }


def perturbed_tcp_errors(model, poses, legs, dq, chunk: int = 100_000, progress=None):
    """Exact FK of the lengths q(p)[legs] + dq for every draw (Algorithm 1, lines 6-9).

    poses (N, n), dq (N, D, k) [m]. Returns e (N, D, 3) [m] (NaN where a solve failed),
    the number of failed solves, and the largest |IK(p_r)[legs] - q_r| over the converged
    ones (an independent check of every solve). Solves ``chunk`` at a time from p itself.
    """
    nominal = kinematic_state(model, poses)
    tcp, q = nominal.tcp, nominal.q[:, list(legs)]
    N, D = dq.shape[:2]
    e = np.full((N, D, 3), np.nan)
    failures, worst = 0, 0.0
    per = max(1, chunk // D)
    for lo in range(0, N, per):
        sl = slice(lo, lo + per)
        q_r = q[sl, None, :] + dq[sl]
        start = np.broadcast_to(poses[sl, None, :], q_r.shape[:2] + (model.n,))
        sol = forward_kinematics(model, q_r, legs=legs, start=start)
        ok = sol.success
        failures += int(ok.size - np.count_nonzero(ok))
        if ok.any():  # a failed solve may hold NaN: only converged poses go further
            p_r = sol.p[ok]
            back = inverse_kinematics(model, p_r)[0][:, list(legs)]  # independent check of every solve
            worst = max(worst, float(np.max(np.abs(back - q_r[ok]))))
            block = np.full(q_r.shape[:2] + (3,), np.nan)
            block[ok] = np.broadcast_to(tcp[sl, None, :], block.shape)[ok] - tcp_position(model, p_r)
            e[sl] = block
        if progress is not None:
            progress(min(lo + per, N))
    return e, failures, worst


def _rms(e: np.ndarray, axis: int) -> np.ndarray:
    """rms of e_x, e_y, e_z and |e| along ``axis`` ignoring failed (NaN) draws -> (..., 4)."""
    sq = np.concatenate((e * e, np.sum(e * e, axis=-1, keepdims=True)), axis=-1)
    return np.sqrt(np.nanmean(sq, axis=axis))


def simulate_workspace(
    model: Manipulator,
    window,
    n_poses: int = 10_000,
    n_draws: int = 100,
    force_legs=(0,),
    errors: JointErrorModel = JointErrorModel(),
    seed: int = 0,
    chunk: int = 100_000,
    progress=None,
) -> WorkspaceSimulation:
    """Algorithm 1: TCP errors at n_poses poses drawn uniformly in ``window`` = (lower, upper).

    force_legs : 0-based legs in force control (default chain 1); the others get errors.
    progress : optional callable(poses_done).
    """
    lower, upper = (checks.poses(w, model.parameterisation, "window") for w in window)
    if (lower > upper).any():
        raise ValueError(f"window: lower > upper ({lower.tolist()} > {upper.tolist()})")
    if n_poses < 1 or n_draws < 1:
        raise ValueError("n_poses and n_draws must be >= 1")
    legs = _position_legs(model.m, force_legs)
    if len(legs) < model.n:
        raise ValueError(f"force legs: {len(legs)} position-controlled legs cannot fix {model.n} DOF")
    rng = np.random.default_rng(seed)
    poses = rng.uniform(lower, upper, size=(n_poses, model.n))  # Algorithm 1, P
    dq = errors.sample(rng, (n_poses, n_draws), model.theta)[..., legs]  # line 7
    e, failures, worst = perturbed_tcp_errors(model, poses, legs, dq, chunk, progress)
    rms = _rms(e, axis=1)
    lin = linear_rms(model, poses, legs, errors)
    predicted = np.concatenate((lin, np.linalg.norm(lin, axis=-1, keepdims=True)), axis=-1)
    return WorkspaceSimulation(model.name, poses, e, rms, predicted, failures, worst, legs, (lower, upper), errors, seed)


# ---------------------------------------------------------------- Eq. (33): trajectory


def paper_trajectory(window, samples: int = 401, duration: float = 4.0) -> tuple[np.ndarray, np.ndarray]:
    """The trajectory of Eq. (33) in the window (lower, upper) of (z, beta, gamma).

    z = z_min + 0.025 t, beta = mean(beta) + 0.05 sin(pi t), gamma = mean(gamma) + 0.05 cos(pi t),
    t in [0, duration] s, ``samples`` uniform samples. Returns t (T,) [s], poses (T, 3).
    """
    lower, upper = (checks.finite_array(w, "window", 3, "(3,) (z, beta, gamma)") for w in window)
    if samples < 2:
        raise ValueError(f"samples: expected >= 2 time samples, got {samples}")
    t = np.linspace(0.0, duration, samples)
    p = np.stack(
        (
            lower[0] + 0.025 * t,
            0.5 * (lower[1] + upper[1]) + 0.05 * np.sin(np.pi * t),
            0.5 * (lower[2] + upper[2]) + 0.05 * np.cos(np.pi * t),
        ),
        axis=-1,
    )
    return t, p


@dataclass(frozen=True)
class Strategy:
    """Which counterpart runs in position control at each time sample (Sec. 4.1).

    name : row label. subset : fixed 0-based position legs, or None to switch per sample to
    the counterpart minimising E(S) (direction None) or EX / EY / EZ (direction 0 / 1 / 2).
    """

    name: str
    subset: tuple[int, ...] | None = None
    direction: int | None = None

    def choose(self, indices) -> np.ndarray:
        """Subset index (T,) into indices.subsets at every time sample; exact ties (the
        mirror-symmetric designs tie chains 1 and 3 in EX) go to the lowest force chain."""
        if self.subset is not None:
            return np.full(indices.E.shape[0], indices.subsets.index(tuple(self.subset)))
        V = indices.E if self.direction is None else indices.E_dir[..., self.direction]
        force = force_legs(indices.subsets, indices.m)
        return first_minimiser(V, sorted(range(len(force)), key=lambda k: force[k]))


def paper_strategies(model: Manipulator) -> list[Strategy]:
    """Table 5 rows: every fixed force chain (m - n = 1) or fixed counterpart, then the
    switching strategies argmin E, EX, EY, EZ."""
    subsets = counterpart_subsets(model.m, model.n)
    force = force_legs(subsets, model.m)
    rows = []
    for k in sorted(range(len(subsets)), key=lambda k: force[k]):  # chain 1 first
        name = force_label(force[k]) if len(force[k]) == 1 else "legs " + ",".join(str(i + 1) for i in subsets[k])
        rows.append(Strategy(name, subsets[k]))
    rows.append(Strategy("argmin E"))
    return rows + [Strategy(f"argmin E{axis}", direction=k) for k, axis in enumerate("XYZ")]


@dataclass(frozen=True, eq=False)
class TrajectorySimulation:
    """Algorithms 2-3 output.

    t (T,) [s]; poses (T, n); strategies; choice (S, T) subset index per strategy and time
    (-1 at unreachable samples); errors (S, R, T, 3) [m] TCP errors of every run (NaN where a
    sample is unreachable or its solve failed); unreachable_samples: how many samples violate
    a stroke or joint limit or have no regular counterpart (left out of the statistics).
    """

    model: str
    t: np.ndarray
    poses: np.ndarray
    strategies: tuple[Strategy, ...]
    subsets: tuple[tuple[int, ...], ...]
    choice: np.ndarray
    errors: np.ndarray
    failed_solves: int
    fk_residual_max: float
    error_model: JointErrorModel
    seed: int
    runs: int
    unreachable_samples: int = 0
    tcp: np.ndarray | None = None  # (T, 3) [m] the nominal TCP path

    def table(self) -> list[dict]:
        """Per strategy [m]: E(rms e_x), E(rms e_y), E(rms e_z) (mean over runs of the rms over time),
        mean |e| over all samples, E(rms |e|); and the standard errors over runs."""
        rows = []
        for k, strat in enumerate(self.strategies):
            e = self.errors[k]  # (R, T, 3)
            per_run = _rms(e, axis=1)  # (R, 4)
            length = np.linalg.norm(e, axis=-1)
            rows.append({
                "strategy": strat.name,
                "rms_x": float(np.nanmean(per_run[:, 0])),
                "rms_y": float(np.nanmean(per_run[:, 1])),
                "rms_z": float(np.nanmean(per_run[:, 2])),
                "mean_length": float(np.nanmean(length)),
                "rms_length": float(np.nanmean(per_run[:, 3])),
                "se_rms_length": float(np.nanstd(per_run[:, 3], ddof=1) / np.sqrt(len(per_run))) if len(per_run) > 1 else float("nan"),
            })
        return rows


def simulate_trajectory(
    model: Manipulator,
    poses,
    t=None,
    strategies=None,
    runs: int = 100,
    errors: JointErrorModel = JointErrorModel(),
    seed: int = 0,
    progress=None,
) -> TrajectorySimulation:
    """Tracking errors along ``poses`` (T, n) for every strategy, ``runs`` runs with fresh errors
    at every time sample (Algorithms 2 and 3).

    Common random numbers: one error draw per (run, time, leg) serves every strategy (a leg in
    force control simply ignores its draw), so rows differ by the strategy, not by the luck
    of the draw. progress : optional callable(strategies_done).
    """
    poses = checks.poses(poses, model.parameterisation, "trajectory")
    if poses.ndim != 2:
        raise ValueError(f"trajectory: expected (T, {model.n}) poses, got shape {poses.shape}")
    if runs < 1:
        raise ValueError(f"runs: expected >= 1, got {runs}")
    strategies = tuple(paper_strategies(model) if strategies is None else strategies)
    T = poses.shape[0]
    t = np.arange(T, dtype=float) if t is None else np.asarray(t, float)
    ev = evaluate_poses(model, poses)  # an unreachable sample is data: NaN errors, counted
    li = ev.indices
    rng = np.random.default_rng(seed)
    dq = errors.sample(rng, (runs, T), model.theta)  # (R, T, m)
    choice = np.stack([s.choose(li) for s in strategies])  # (S, T)
    choice[:, ~ev.reachable] = -1
    out = np.full((len(strategies), runs, T, 3), np.nan)
    failures, worst = 0, 0.0
    for k in range(len(strategies)):
        for j in np.unique(choice[k][choice[k] >= 0]):  # one batched exact-FK call per counterpart used
            legs = li.subsets[j]
            at = np.flatnonzero(choice[k] == j)
            e, f, w = perturbed_tcp_errors(model, poses[at], legs, np.swapaxes(dq[:, at][..., list(legs)], 0, 1))
            out[k][:, at] = np.swapaxes(e, 0, 1)
            failures, worst = failures + f, max(worst, w)
        if progress is not None:
            progress(k + 1)
    return TrajectorySimulation(model.name, t, poses, strategies, li.subsets, choice, out, failures, worst, errors, seed,
                                runs, int(np.count_nonzero(~ev.reachable)), kinematic_state(model, poses).tcp)
