"""The index commands: ``lfni`` at one pose, and over the workspace grid ``workspace``, ``gfni`` and
``plot-lfni`` (paper Sec. 2.3, Eqs. 24-29)."""

from __future__ import annotations

import sys

import numpy as np

from ..errors import NoUsableDataError
from .common import CLIError, emit, finite_or_none, fmt, out_file, read_model, read_models, window_json, window_text, with_memory
from .options import PLOT_HELP, POSE_HELP, add_command, grid_options, json_option, model_argument, models_argument, overwrite_option
from .values import parse_grid_and_window, parse_length, parse_pose

PLOT_SUFFIXES = (".png", ".pdf", ".svg")


def add_commands(sub) -> None:
    p = add_command(sub, "lfni", cmd_lfni, "E(S) of every non-redundant counterpart, LFNI and classical indices at a pose")
    model_argument(p)
    p.add_argument("--pose", required=True, help=POSE_HELP)
    p.add_argument("--length", help="characteristic length L [m] of the combined and unit-consistent indices "
                                    "(default: the platform radius max |A_i|)")
    json_option(p)

    p = add_command(sub, "workspace", cmd_workspace, "grid summary: reachability, LFNI statistics, GFNI and its window")
    model_argument(p)
    grid_options(p)
    p.add_argument("--out", help="write the grid to FILE.npz or FILE.csv")
    overwrite_option(p)
    json_option(p)

    p = add_command(sub, "gfni", cmd_gfni, "GFNI by worst-best subsampling (Eq. 29) and the optimal window")
    model_argument(p)
    grid_options(p)
    json_option(p)

    p = add_command(sub, "plot-lfni", cmd_plot_lfni, "LFNI slices of one or more models side by side with their GFNI "
                    "windows (Fig. 5)")
    models_argument(p)
    grid_options(p)
    p.add_argument("--out", default="lfni.png", help=PLOT_HELP.format("lfni.png"))
    overwrite_option(p)


# ----------------------------------------------------------------- lfni


def cmd_lfni(args) -> int:
    from ..analysis.single_pose import pose_indices

    model = read_model(args.model)
    pose = parse_pose(model, args.pose)
    res = pose_indices(model, pose, parse_length(args.length))
    emit(args, *lfni_output(model, pose, res))
    return 0 if res.reachable else 1  # an unreachable pose has no usable LFNI (the output says why)


def lfni_output(model, pose, res) -> tuple[dict, str]:
    """(payload, text) of `redkin lfni` from :func:`redkin.analysis.single_pose.pose_indices`."""
    from ..analysis.indices import TIE_RTOL, attains_minimum, nothing_to_choose
    from ..render.tables import actuator_legend, unit_error_note

    li, ci, oi, ap, hi, dirs = res.local, res.classical, res.orientation, res.all_position, res.homogenised, res.directions
    legs_of = lambda k: None if res.counterpart(k) is None else [i + 1 for i in res.counterpart(k)]  # noqa: E731
    shown = [k for k in range(3) if dirs.translational[k]]  # EZ of a planar machine is omitted
    turns = any(dirs.rotational)  # a translational machine has E_R = 0 and E_L = E(S): not shown
    rows = []
    head = ["E(S)"] + ["E" + "XYZ"[k] for k in shown] + (["E_R(S)", "E_L(S)"] if turns else [])
    # a leg with several actuators: the subsets are of actuators, and the header says so
    single = model.one_actuator_per_leg  # the numbers count legs, else actuators
    who = "counterpart legs   force legs   " if single else "counterpart act.   force act.   "
    legs_word = "legs" if single else "actuators"
    lines = [who + "  ".join(f"{h:10s}" for h in head)]
    for j, legs in enumerate(li.subsets):
        value = float(li.E[j])
        row = {"legs": [i + 1 for i in legs], "force_legs": [i + 1 for i in res.force[j]], "value": finite_or_none(value)}
        for k in shown:
            row["E" + "XYZ"[k]] = finite_or_none(li.E_dir[j, k])
        row["E_R"] = finite_or_none(oi.E_R[j])
        row["combined"] = finite_or_none(oi.combined[j])
        rows.append(row)
        values = (value, *(li.E_dir[j, k] for k in shown), *((oi.E_R[j], oi.combined[j]) if turns else ()))
        lines.append(f"{str([i + 1 for i in legs]):18s} {str([i + 1 for i in res.force[j]]):12s} "
                     + "  ".join(f"{fmt(float(v)):10s}" for v in values))
    if dirs.note():
        lines.append(dirs.note())
    if actuator_legend(model):
        lines.append(actuator_legend(model) + " (the numbers above count actuators)")
    per_unit = unit_error_note(model.actuator_units, kinds=model.actuator_kinds, word=legs_word)
    lines.append(f"E(S), E_X.. [m]{' and E_R(S) [rad]' if turns else ''} per unit actuator error: "
                 f"{per_unit[len('a unit actuator error is '):]} (theta weights dimensionless)")
    argmin = None if res.best_legs is None else [i + 1 for i in res.best_legs]
    tied = [[i + 1 for i in li.subsets[j]] for j in np.flatnonzero(attains_minimum(np.asarray(li.E, float)))]
    if res.reachable:
        best = str(argmin) if argmin else "none (every counterpart is singular)"
        if argmin and len(tied) > 1:  # equal to the rounding (a symmetric machine): the first is not better
            best += f" (tied within {TIE_RTOL:g} relative with {', '.join(str(t) for t in tied if t != argmin)})"
        lines.append(f"LFNI = {fmt(res.lfni)}  (Eq. 26), best counterpart {legs_word} {best}")
        if turns:
            lines.append(f"orientation: min E_R = {fmt(float(oi.min_E_R))} rad per unit actuator error ({legs_word} "
                         f"{legs_of(oi.argmin_E_R)}); combined min sqrt(E^2 + (L E_R)^2) = {fmt(float(oi.min_combined))} "
                         f"({legs_word} {legs_of(oi.argmin_combined)}), L = {oi.length:g} m ({oi.length_source})")
        else:
            lines.append(f"orientation: none, the platform only translates (J_w identically zero, {dirs.how}): "
                         "E_R(S) = 0 and the combined index equals E(S)")
        if ap.redundant:
            lines.append(f"all actuators in position control (least squares, J_b^+): ||J_t J_b^+ Theta||_F = "
                         f"{fmt(float(ap.all_position))}"
                         + (f", ||J_w J_b^+ Theta||_F = {fmt(float(ap.all_position_R))} rad" if turns else "") + "; "
                         f"LFNI / all-position = {fmt(float(ap.gain), 3)}")
        else:
            lines.append(nothing_to_choose(model))
    else:
        lines.append(f"LFNI = inf: the pose is UNREACHABLE ({res.reason}); the E(S) above are not attainable")
    lines.append(
        f"classical: cond(J_b) = {fmt(float(ci.condition), 4)}, manipulability = {fmt(float(ci.manipulability), 6)}, "
        f"sigma_min = {fmt(float(ci.sigma_min), 6)}; all {legs_word} in position control ||J_t J_b^+||_F = {fmt(float(ci.all_position))}"
    )
    if hi.mixed_units:
        lines.append(f"unit-consistent (angles as arcs at L = {hi.length:g} m): cond(J_h) = {fmt(float(hi.condition), 4)}, "
                     f"manipulability = {fmt(float(hi.manipulability), 6)}, sigma_min = {fmt(float(hi.sigma_min), 6)}")
    classical = {k: finite_or_none(getattr(ci, k)) for k in ("condition", "manipulability", "sigma_min", "all_position")}
    payload = {
        "model": model.name,
        "pose": pose,
        "reachable": res.reachable,
        "unreachable_reason": res.reason or None,
        "lfni": finite_or_none(res.lfni),
        "argmin": argmin,
        "tied_with_argmin": [t for t in tied if t != argmin] if res.reachable and argmin else [],  # within TIE_RTOL
        "actuator_units": list(model.actuator_units),
        "actuator_names": list(model.actuator_names),
        "unit_actuator_error": per_unit,
        "E": rows,
        "directions": {"translational": ["xyz"[k] for k in range(3) if dirs.translational[k]],
                       "rotational": ["xyz"[k] for k in range(3) if dirs.rotational[k]],
                       "omitted": list(dirs.omitted), "how": dirs.how},
        "orientation": {
            "min_E_R": finite_or_none(res.attainable(oi.min_E_R)),
            "argmin_E_R": legs_of(oi.argmin_E_R),
            "min_combined": finite_or_none(res.attainable(oi.min_combined)),
            "argmin_combined": legs_of(oi.argmin_combined),
            "length_m": oi.length, "length_source": oi.length_source,
        },
        "all_position": {
            "tcp": finite_or_none(res.attainable(ap.all_position)),
            "rotation": finite_or_none(res.attainable(ap.all_position_R)),
            "lfni_over_all_position": finite_or_none(res.attainable(ap.gain)),
            "redundant": ap.redundant,
            "note": nothing_to_choose(model) or None,
        },
        "classical": classical,
        "homogenised": {
            **{k: finite_or_none(getattr(hi, k)) for k in ("condition", "manipulability", "sigma_min")},
            "length_m": hi.length, "mixed_units": hi.mixed_units,
        },
    }
    return payload, "\n".join(lines)


# ----------------------------------------------------------------- the grid commands


def gfni_payload(res, cut_edges=None) -> dict:
    """The JSON of a :class:`redkin.analysis.workspace.GFNIResult`: value, window, tied windows, window
    samples, and where the machine crosses a singularity between grid neighbours (``cut_edges`` > 0,
    analysis.crossing) those edges and the windows left out; a grid without one keeps today's keys,
    bit for bit (issue 22)."""
    out = {
        "gfni": finite_or_none(res.value),
        "window": window_json(res.lower, res.upper) if res.finite else None,
        "ties": [window_json(lo, hi) for lo, hi in res.ties],
        "window_samples": res.window_samples,
    }
    if cut_edges:
        out["singularity_cut_edges"] = int(cut_edges)
        out["straddling_windows_left_out"] = int(res.straddling or 0)
    return out


def crossing_text(cut_edges, straddling) -> str:
    """One line: the grid edges across which the machine crosses a singularity, the windows left out."""
    if cut_edges is None:
        return "crossing   not checked"
    if not cut_edges:
        return "crossing   no grid edge crosses a singularity of the machine (no GFNI window left out)"
    return (f"crossing   {cut_edges} grid edges cross a singularity of the machine (sign change of every "
            f"counterpart's det J_be): {straddling or 0} GFNI windows straddling one left out")


def counterpart_crossing_text(model, crossing) -> list[str]:
    """Lines: samples not connected to the nominal pose, for the machine and per counterpart."""
    from ..analysis.indices import force_label, force_legs

    if crossing.nominal_index is None:
        return [f"connected  not judged: the nominal pose {np.asarray(crossing.nominal).tolist()} is outside the box"]
    lines = [f"connected  {crossing.disconnected} samples not connected to the nominal pose without crossing a "
             "singularity of the machine"]
    out = [(f"{force_label(f, model.one_actuator_per_leg)} in force control" if f else "every actuator in position control", int(e), int(d))
           for f, e, d in zip(force_legs(crossing.subsets, model.m), crossing.counterpart_cut_edges,
                              crossing.counterpart_disconnected) if e]
    if out:
        lines.append(f"           per counterpart (its own FK's assembly mode), {len(out)} of {len(crossing.subsets)} change "
                     "sign in the box: " + ", ".join(f"{lab}: {d} samples out ({e} edges)" for lab, e, d in out))
    return lines


def _nothing_reachable(model, reason_counts) -> str:
    reasons = ", ".join(f"{v} {k}" for k, v in reason_counts.items() if v)
    return f"no sample of the grid of {model.name!r} is reachable ({reasons})"


def cmd_workspace(args) -> int:
    from ..io import WORKSPACE_SUFFIXES, save_workspace
    from ..analysis.workspace import evaluate_workspace, worst_best

    out = out_file(args, WORKSPACE_SUFFIXES)
    model = read_model(args.model)
    grid, window = parse_grid_and_window(model, args)
    wmap = evaluate_workspace(model, grid, **with_memory(evaluate_workspace, args))
    w = grid.window_samples(window)
    res = worst_best(wmap.lfni, grid, w, wmap.crossing.straddling(w))
    payload, text = workspace_output(model, grid, wmap, res)
    if not np.asarray(wmap.reachable).any():
        emit(args, payload, text)
        raise NoUsableDataError(_nothing_reachable(model, wmap.reason_counts()) + ("; nothing written" if out else ""))
    if out:
        text += ("\nwrote      "
                 f"{save_workspace(wmap, out, overwrite=args.overwrite, coordinates=model.parameterisation.coordinates)}")
    emit(args, payload, text)
    return 0


def workspace_output(model, grid, wmap, res) -> tuple[dict, str]:
    """(payload, text) of `redkin workspace` from the workspace map and its GFNI."""
    L = wmap.lfni[wmap.reachable & np.isfinite(wmap.lfni)]
    stats = {"min": float(L.min()), "mean": float(L.mean()), "max": float(L.max())} if L.size else None
    payload = {
        "model": model.name,
        "grid": {"lower": grid.lower, "upper": grid.upper, "step": grid.step, "shape": list(grid.shape)},
        "samples": int(np.prod(grid.shape)),
        "reachable_fraction": wmap.reachable_fraction,
        "unreachable_reasons": wmap.reason_counts(),
        "lfni": stats,
        "mean_lfni_eq27": finite_or_none(wmap.mean_lfni()),
        **gfni_payload(res, wmap.crossing.cut_edges if wmap.crossing is not None else None),
    }
    if wmap.crossing is not None:
        payload["singularity_crossing"] = wmap.crossing.summary()
    lines = [
        f"{model.name}: {np.prod(grid.shape)} samples on a {' x '.join(map(str, grid.shape))} grid, step {grid.step.tolist()}",
        f"reachable  {100 * wmap.reachable_fraction:.1f} %   unreachable: "
        + ", ".join(f"{v} {k}" for k, v in wmap.reason_counts().items()),
    ]
    if stats:
        lines.append(f"LFNI       min {stats['min']:.4f}  mean {stats['mean']:.4f} (Eq. 27)  max {stats['max']:.4f}")
    else:
        lines.append("LFNI       none: no sample of the grid is reachable")
    lines.append(
        f"GFNI       {fmt(res.value, 4)}"
        + (f"  window {window_text(model, res.lower, res.upper)}  ({len(res.ties)} tied)" if res.finite
           else "  (no window is fully reachable)")
    )
    if wmap.crossing is not None:
        lines += [crossing_text(wmap.crossing.cut_edges, res.straddling), *counterpart_crossing_text(model, wmap.crossing)]
    return payload, "\n".join(lines)


def cmd_gfni(args) -> int:
    from tqdm import tqdm

    from ..analysis.workspace import gfni_streaming, reason_counts_streaming

    model = read_model(args.model)
    grid, window = parse_grid_and_window(model, args, streamed=True)
    with tqdm(total=grid.size, desc=f"gfni {model.name}", unit="pose", unit_scale=True, delay=2, disable=None,
              file=sys.stderr) as bar:  # shown only when the run exceeds 2 s
        stream = gfni_streaming(model, grid, window, progress=bar.update, **with_memory(gfni_streaming, args))
    emit(args, *gfni_output(model, stream.result, stream.cut_edges))
    if not stream.reachable:
        raise NoUsableDataError(_nothing_reachable(model, reason_counts_streaming(model, grid)))
    return 0


def gfni_output(model, res, cut_edges=None) -> tuple[dict, str]:
    """(payload, text) of `redkin gfni` from a :class:`redkin.analysis.workspace.GFNIResult` and the
    grid edges across which the machine crosses a singularity (None: not checked)."""
    if res.finite:
        text = f"GFNI({model.name}) = {res.value:.4f}  window {window_text(model, res.lower, res.upper)}"
        text += "".join(f"\n  tied: {window_text(model, lo, hi)}" for lo, hi in res.ties[1:])
    else:
        text = (f"GFNI({model.name}) = inf: every window holds an unreachable sample"
                + (" or straddles a singularity" if res.straddling else ""))
    text += "\n" + crossing_text(cut_edges, res.straddling)
    return {"model": model.name, **gfni_payload(res, cut_edges)}, text


def cmd_plot_lfni(args) -> int:
    from ..render import plots
    from ..analysis.workspace import gfni

    out = out_file(args, PLOT_SUFFIXES)
    maps = {}
    models = read_models(args.models)
    for model in models:
        if model.n < 2:
            raise CLIError(f"plot-lfni: model {model.name!r} has {model.n} pose coordinate; the maps need at least 2")
    plans = [(model, *parse_grid_and_window(model, args)) for model in models]  # every model's options checked first
    for model, grid, window in plans:
        res, wmap = gfni(model, grid, window, **with_memory(gfni, args))
        maps[model.name] = (wmap, res, model)  # the model names the axes
    if not any(np.asarray(wmap.reachable).any() for wmap, _, _ in maps.values()):
        raise NoUsableDataError(f"no model has a reachable sample on its grid ({', '.join(maps)}); nothing plotted")
    print(f"wrote {plots.lfni_slices(maps, out)}")
    return 0
