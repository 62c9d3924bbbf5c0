"""Physics-engine check of redkin's predictions (optional extra ``redkin[sim]``: MuJoCo).

Importing this package needs ``mujoco``; without it an ImportError says so, and the
report's physics section says plainly that it was not run.
"""

import mujoco  # noqa: F401  (the optional dependency: fail here, loudly, if it is missing)

from .engine import PhysicsModel  # noqa: E402,F401
from .experiments import physics_check_model  # noqa: E402,F401
from .mjcf import ExportSettings, to_mjcf  # noqa: E402,F401


def summary_rows(rep) -> list[list]:
    """Rows (label, value, bound) of the agreement figures of one PhysicsReport."""
    k, h = rep.kinematics, rep.hybrid
    rows = [
        ["free DOF in the engine / by the screw check", f"{rep.mobility['engine_dof']} / {rep.mobility['redkin_dof']}", "equal"],
        ["same twist system", "yes" if rep.mobility["same_twist_system"] else "NO", "yes"],
        ["gravity off: max platform position error [m]", f"{k['gravity_off']['max_position_error_m']:.2e}", "<= 1e-9"],
        ["gravity off: max platform rotation error [rad]", f"{k['gravity_off']['max_rotation_error_rad']:.2e}", "<= 1e-9"],
        ["gravity on: max |IK(simulated pose) - simulated lengths| [m]", f"{k['gravity_on']['max_ik_length_error_m']:.2e}", "<= 1e-6"],
        ["gravity on: platform sag under its weight [m]", f"{k['gravity_on']['max_position_error_m']:.2e}", "(servo compliance)"],
        ["settle time mean / max [ms]", f"{k['gravity_off']['settle_ms_mean']:.1f} / {k['gravity_off']['settle_ms_max']:.1f}", "<= 20"],
    ]
    for chain, c in h["chains"].items():
        rows.append([f"hybrid, {chain} in force control: max rel. |e_sim - e_exact FK|",
                     f"{c['max_rel_error_vs_exact_fk']:.1e}", "<= 1e-6"])
        rows.append([f"hybrid, {chain}: max rel. |e_sim - J_t J_be^-1 dq| (Eq. 25)",
                     f"{c['max_rel_error_vs_linear']:.1e}", "(linearisation)"])
        rows.append([f"hybrid, {chain}: simulated rms |e| / LFNI-predicted E(h) e/sqrt(3)",
                     f"{c['rms_length_m'] * 1e6:.1f} um / {c['lfni_predicted_rms_length_m'] * 1e6:.1f} um "
                     f"= {c['simulated_over_predicted']:.3f} +- {c['sampling_rel_se']:.3f} (1 s.e.)", "1 within ~2 s.e."])
    a = h["all_position"]
    rows += [
        ["all chains in position control: rms |e| [um]", f"{a['rms_length_m'] * 1e6:.1f}", ""],
        ["all chains: max rel. |e_sim - J_t J_b^+ dq|", f"{a['max_rel_error_vs_least_squares']:.1e}", "(closure compliance)"],
        ["all chains: internal force rms / max [N]", f"{a['internal_force_rms_N']:.2f} / {a['internal_force_max_N']:.2f}", ""],
        ["best force chain: simulated / by LFNI", f"{h['best_hybrid_chain_simulated']} / {h['best_hybrid_chain_by_lfni']}", ""],
        ["mode with the smaller TCP error", h["winner"], ""],
    ]
    return rows


def physics_check(study, step):
    """The report's "Physics check" section for models A and B."""
    from .. import tables

    out = {}
    quick = study.quick
    for name, model in study.models.items():
        rep = physics_check_model(model, seed=study.seed, kin_poses=20, hybrid_poses=3 if quick else 10,
                                  draws=3 if quick else 12)
        out[name] = {"mobility": rep.mobility, "kinematics": rep.kinematics, "hybrid": rep.hybrid, "seconds": rep.seconds}
        step.tables.append(tables.Table(f"{name}: MuJoCo against redkin", ["check", "value", "bound"], summary_rows(rep)))
        h = rep.hybrid
        worst = max(h["chains"].values(), key=lambda c: abs(c["simulated_over_predicted"] - 1))
        lin = max(c["max_rel_error_vs_linear"] for c in h["chains"].values())
        step.text.append(
            f"{name}: the linear error map behind LFNI (Eq. 25) predicted every simulated TCP error to "
            f"{lin:.1e} relative. E(h) (Eq. 34) predicted the simulated rms TCP error of every hybrid mode to within "
            f"{100 * abs(worst['simulated_over_predicted'] - 1):.0f} % (one standard error of the estimate: "
            f"{100 * worst['sampling_rel_se']:.0f} %; {h['poses']} poses x {h['draws']} draws per mode). Lowest "
            f"simulated error among the hybrid modes: {h['best_hybrid_chain_simulated']} in force control; LFNI "
            f"recommends {h['best_hybrid_chain_by_lfni']}. Smaller TCP error overall: {h['winner']}, at the price of "
            f"internal forces of {h['all_position']['internal_force_rms_N']:.1f} N rms "
            f"(max {h['all_position']['internal_force_max_N']:.1f} N) when every chain is servoed.")
    return out
