"""Independent physics checks of redkin's predictions in MuJoCo.

1. mobility: free DOF = nv - rank(constraint Jacobian) and their platform twists, against
   redkin's screw check;
2. kinematic agreement: leg lengths from redkin's IK, simulated to rest; gravity off: the
   simulated platform frame against redkin's r(p), R(p); gravity on: redkin's IK of the
   simulated frame against the simulated leg lengths;
3. hybrid control: chain h in force mode, the others servoed with the paper's joint errors;
   the simulated TCP error against redkin's exact FK of that counterpart and the linear
   prediction (Eq. 25); and all legs servoed (they fight), against J_t J_b^+ dq.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..indices import force_label, force_legs, local_indices
from ..kinematics import forward_kinematics, kinematic_state, legs_T, platform_points_in_base_T
from ..mobility import mobility
from ..model import Manipulator
from ..simulation import JointErrorModel
from .engine import PhysicsModel


def rotation_error(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle [rad] of R_a R_b^T, from its skew part (accurate for small angles)."""
    D = R_a @ R_b.T
    return float(np.linalg.norm([D[2, 1] - D[1, 2], D[0, 2] - D[2, 0], D[1, 0] - D[0, 1]]) / 2)


def ik_of_frame(model: Manipulator, r: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Leg lengths (m,) [m] of a platform frame (r, R) given directly (no pose coordinates)."""
    a = platform_points_in_base_T(R[:, :, None], model.platform_points)
    q, _ = legs_T(r[:, None], a, model.base_points)
    return q[:, 0]


def sample_poses(model: Manipulator, count: int, seed: int, gamma_margin: float = 0.03) -> np.ndarray:
    """Reachable poses spread over the workspace box (stroke respected), away from the gamma = 0
    constraint singularity of the RPU-UPR-2UPU joint assignment."""
    rng = np.random.default_rng(seed)
    ws = model.workspace
    out = []
    while len(out) < count:
        p = rng.uniform(ws.lower, ws.upper, size=(4096, model.n))
        li = local_indices(model, p)
        q = kinematic_state(model, p).q
        ok = np.all((q >= model.strokes[:, 0]) & (q <= model.strokes[:, 1]), axis=1) & np.isfinite(li.lfni)
        if model.parameterisation.name == "z-beta-gamma":
            ok &= np.abs(p[:, 2]) > gamma_margin
        out += list(p[ok])
    out = np.array(out[:count])
    if model.parameterisation.name == "z-beta-gamma":  # one sign of gamma: no path crosses gamma = 0
        out[:, 2] = -np.abs(out[:, 2])
    return out[np.lexsort(out.T[::-1])]  # a short tour: sorted by z, then beta, gamma


@dataclass
class PhysicsReport:
    """Figures of the three checks (SI units); see :func:`physics_check_model`."""

    model: str
    seed: int
    mobility: dict = field(default_factory=dict)
    kinematics: dict = field(default_factory=dict)
    hybrid: dict = field(default_factory=dict)
    seconds: float = 0.0


def check_mobility(model: Manipulator, pm: PhysicsModel | None = None) -> dict:
    pm = pm or PhysicsModel(model)
    pm.reset()
    dof, twists = pm.mobility()
    res = mobility(model)
    return {"engine_dof": dof, "redkin_dof": res.dof, "same_twist_system": bool(res.spans(twists)),
            "nv": int(pm.mj.nv)}


def go_to(pm: PhysicsModel, model: Manipulator, start, target, samples: int = 60) -> None:
    """Servo the legs along the straight pose path start -> target (redkin IK of each sample)."""
    path = np.linspace(start, target, samples)
    pm.move(kinematic_state(model, path).q)


def check_kinematics(model: Manipulator, poses: np.ndarray, pm: PhysicsModel | None = None) -> dict:
    """Gravity off: frame errors; gravity on: |IK(simulated frame) - simulated lengths|.

    The platform travels from pose to pose along straight pose paths; each pose is then
    settled to rest (the timed part).
    """
    pm = pm or PhysicsModel(model)
    out = {}
    for gravity in (False, True):
        pm.reset()
        pm.gravity(gravity)
        pos, rot, lengths, settle_s, rest = [], [], [], [], []
        current = model.nominal_pose()
        for p in poses:
            st = kinematic_state(model, p)
            go_to(pm, model, current, p)
            current = p
            pm.command(st.q)
            s = pm.settle()
            r, R = pm.platform_frame()
            settle_s.append(s.seconds)
            rest.append(s.at_rest)
            pos.append(np.max(np.abs(r - st.r)))
            rot.append(rotation_error(R, st.R))
            lengths.append(np.max(np.abs(ik_of_frame(model, r, R) - pm.lengths())))
        key = "gravity_on" if gravity else "gravity_off"
        out[key] = {"poses": len(poses), "max_position_error_m": float(max(pos)), "max_rotation_error_rad": float(max(rot)),
                    "max_ik_length_error_m": float(max(lengths)), "all_at_rest": bool(all(rest)),
                    "settle_ms_mean": 1e3 * float(np.mean(settle_s)), "settle_ms_max": 1e3 * float(np.max(settle_s))}
    pm.gravity(False)
    return out


def hybrid_experiment(model: Manipulator, poses: np.ndarray, draws: int, seed: int,
                      errors: JointErrorModel = JointErrorModel(), force_N: float = 0.0,
                      pm: PhysicsModel | None = None) -> dict:
    """Every non-redundant counterpart S servoed to q + dq with the chains outside S in force mode
    (constant ``force`` [N]; for m - n = 1 this is "chain h in force control"); and all servoed.

    Gravity off, so the exact FK of the counterpart is the reference the simulated error must meet.
    """
    pm = pm or PhysicsModel(model)
    pm.reset()
    pm.gravity(False)
    rng = np.random.default_rng(seed)
    m = model.m
    li = local_indices(model, poses)
    current = model.nominal_pose()
    force = force_legs(li.subsets, m)
    order = sorted(range(len(li.subsets)), key=lambda j: force[j])  # chain 1 in force control first
    fk_failures = 0
    by_h = {j: {"sim": [], "fk": [], "lin": [], "E": []} for j in order}
    allpos = {"sim": [], "lsq": [], "force_rms": [], "force_max": []}
    for k, p in enumerate(poses):
        st = kinematic_state(model, p)
        pm.set_modes(["position"] * m)
        go_to(pm, model, current, p)
        current = p
        dq_all = errors.sample(rng, (draws,), model.theta)  # (draws, m)
        for j in order:
            legs = li.subsets[j]
            in_force = np.isin(np.arange(m), force[j])
            G = st.J_t @ np.linalg.inv(st.J_b[list(legs)])
            modes = ["force" if f else "position" for f in in_force]
            for dq in dq_all:
                pm.set_modes(["position"] * m)
                pm.command(st.q)
                pm.settle()
                cmd = st.q + np.where(in_force, 0.0, dq)
                pm.set_modes(modes, forces=np.where(in_force, force_N, 0.0))
                pm.command(cmd)
                pm.settle()
                fk = forward_kinematics(model, cmd[list(legs)], legs=legs, start=p)
                if not fk.success:  # no reference to compare with: count it, never average it in
                    fk_failures += 1
                    continue
                by_h[j]["sim"].append(pm.tcp() - st.tcp)
                by_h[j]["fk"].append(kinematic_state(model, fk.p).tcp - st.tcp)
                by_h[j]["lin"].append(G @ dq[list(legs)])
                by_h[j]["E"].append(li.E[k, j])
        pinv = st.J_t @ np.linalg.pinv(st.J_b)
        for dq in dq_all:  # every chain servoed, errors on all: the legs fight
            pm.set_modes(["position"] * m)
            pm.command(st.q + dq)
            pm.settle()
            allpos["sim"].append(pm.tcp() - st.tcp)
            allpos["lsq"].append(pinv @ dq)
            f = pm.actuator_forces()
            allpos["force_rms"].append(float(np.sqrt(np.mean(f**2))))
            allpos["force_max"].append(float(np.max(np.abs(f))))
        pm.set_modes(["position"] * m)
    std = errors.unit_std
    chains = {}
    for j, d in by_h.items():
        sim, fk, lin = (np.array(d[x]) for x in ("sim", "fk", "lin"))
        rel_fk = np.linalg.norm(sim - fk, axis=1) / np.linalg.norm(fk, axis=1)
        rel_lin = np.linalg.norm(sim - lin, axis=1) / np.linalg.norm(lin, axis=1)
        sq = np.sum(sim**2, axis=1)
        rms = float(np.sqrt(np.mean(sq)))
        predicted = float(np.sqrt(np.mean(np.array(d["E"]) ** 2)) * std)
        # standard error of rms / rms: sd(|e|^2) / (2 mean(|e|^2) sqrt(N)) (delta method)
        rel_se = float(np.std(sq, ddof=1) / (2 * np.mean(sq) * np.sqrt(len(sq)))) if len(sq) > 1 else float("nan")
        chains[force_label(force[j])] = {
            "samples": len(sim), "max_rel_error_vs_exact_fk": float(rel_fk.max()),
            "max_rel_error_vs_linear": float(rel_lin.max()), "rms_length_m": rms,
            "lfni_predicted_rms_length_m": predicted, "simulated_over_predicted": rms / predicted,
            "sampling_rel_se": rel_se,
        }
    sim, lsq = np.array(allpos["sim"]), np.array(allpos["lsq"])
    all_rms = float(np.sqrt(np.mean(np.sum(sim**2, axis=1))))
    best = min(chains, key=lambda c: chains[c]["rms_length_m"])
    lfni_choice = min(chains, key=lambda c: chains[c]["lfni_predicted_rms_length_m"])
    return {
        "poses": len(poses), "draws": draws, "seed": seed, "force_N": force_N, "errors": errors.describe(),
        "fk_failures": fk_failures,
        "chains": chains,
        "all_position": {
            "samples": len(sim), "rms_length_m": all_rms,
            "max_rel_error_vs_least_squares": float(np.max(np.linalg.norm(sim - lsq, axis=1) / np.linalg.norm(lsq, axis=1))),
            "internal_force_rms_N": float(np.mean(allpos["force_rms"])), "internal_force_max_N": float(np.max(allpos["force_max"])),
        },
        "best_hybrid_chain_simulated": best, "best_hybrid_chain_by_lfni": lfni_choice,
        "winner": "all chains in position control" if all_rms < chains[best]["rms_length_m"] else f"hybrid, {best} in force control",
    }


def physics_check_model(model: Manipulator, seed: int = 0, kin_poses: int = 20, hybrid_poses: int = 8,
                        draws: int = 8) -> PhysicsReport:
    t0 = time.perf_counter()
    pm = PhysicsModel(model)
    rep = PhysicsReport(model.name, seed)
    rep.mobility = check_mobility(model, pm)
    rep.kinematics = check_kinematics(model, sample_poses(model, kin_poses, seed), pm)
    rep.hybrid = hybrid_experiment(model, sample_poses(model, hybrid_poses, seed + 1), draws, seed, pm=pm)
    rep.seconds = time.perf_counter() - t0
    return rep
