"""The commands about a machine itself: ``info`` (its legs, ranges and the screw-theory DOF at a pose),
``models`` (the shipped models, and which one each extends by extra legs) and ``export`` (the model
as a MuJoCo MJCF file or as a redkin model file)."""

from __future__ import annotations

import sys

import numpy as np

from ..formatting import rounded
from .common import CLIError, emit, out_file, read_model
from .options import add_command, json_option, model_argument, overwrite_option
from .values import parse_pose


def add_commands(sub) -> None:
    p = add_command(sub, "info", cmd_info, "legs, stroke and the screw-theory DOF of a model")
    model_argument(p)
    p.add_argument("--pose", help="pose for the screw check (default: the model's nominal pose)")
    json_option(p)

    p = add_command(sub, "models", cmd_models, "the shipped models: name, n, m, actuator kinds, motion, source")
    json_option(p)

    p = add_command(sub, "export", cmd_export, "write a model as MuJoCo MJCF (extra redkin[sim]; every leg as its "
                    "joint chain, what redkin physics simulates) or as a redkin model file (TOML)")
    model_argument(p)
    p.add_argument("--format", choices=EXPORT_FORMATS, required=True,
                   help="mjcf: MuJoCo XML built at --pose (servo{k} and force{k} drive actuator k + 1, site tcp the "
                        "tool); toml: the model file redkin reads back to the same model")
    p.add_argument("--pose", help="the pose the MJCF is built at (default: the model's nominal pose)")
    p.add_argument("--out", help="output file (default: standard output)")
    overwrite_option(p)


# ----------------------------------------------------------------- models


def cmd_models(args) -> int:
    from ..io import load_model, shipped_models
    from ..io.library import extends

    models = [load_model(name) for name in shipped_models()]
    rows = []
    for m in models:
        extends_name, extra = extends(m, models)
        rows.append({"name": m.name, "n": m.n, "m": m.m, "actuators": list(m.actuator_kinds),
                     "passive_legs": len(m.passive_legs), "motion": m.motion_name, "extends": extends_name,
                     "extra_legs": list(extra), "source": m.source})
    kinds = lambda r: "".join(sorted(set(r["actuators"])))  # noqa: E731
    ext = lambda r: "" if r["extends"] is None else f"{r['extends']} +{','.join(map(str, r['extra_legs']))}"  # noqa: E731
    lines = [f"{'name':13s} {'n':>2s} {'m':>2s}  {'act.':4s}  {'motion':50s}  {'extends (+legs)':15s}  source"]
    for r in rows:
        lines.append(f"{r['name']:13s} {r['n']:2d} {r['m']:2d}  {kinds(r):4s}  {r['motion']:50s}  {ext(r):15s}  {r['source']}")
    emit(args, {"models": rows}, "\n".join(lines))
    return 0


# ----------------------------------------------------------------- export

#: ``redkin export --format`` choices and the file suffix each writes.
EXPORT_FORMATS = {"mjcf": (".xml", ".mjcf"), "toml": (".toml",)}


def cmd_export(args) -> int:
    from ..outputs import write_text

    if args.format == "toml" and args.pose is not None:
        raise CLIError("--pose: only --format mjcf is built at a pose")
    path = out_file(args, EXPORT_FORMATS[args.format])  # checked before any work
    model = read_model(args.model)
    if args.format == "toml":
        from ..io import model_to_toml

        text = model_to_toml(model, header=f"redkin model file: SI units (m), angles in rad.\nWritten by redkin export from {args.model}.")
    else:
        try:
            from ..physics import to_mjcf
        except ImportError as exc:
            from ..report.study import sim_extra_missing

            if not sim_extra_missing(exc):
                raise
            raise CLIError(f"--format mjcf needs MuJoCo: pip install 'redkin[sim]' ({exc})") from None
        text = to_mjcf(model, None if args.pose is None else parse_pose(model, args.pose))
    text = text if text.endswith("\n") else text + "\n"
    if path is None:
        sys.stdout.write(text)
    else:
        write_text(path, text, overwrite=args.overwrite)
        print(f"wrote {path} ({args.format}, model {model.name})", file=sys.stderr)
    return 0


# ----------------------------------------------------------------- info


def cmd_info(args) -> int:
    from ..analysis.single_pose import pose_reachability
    from ..analysis.mobility import mobility

    model = read_model(args.model)
    pose = model.nominal_pose() if args.pose is None else parse_pose(model, args.pose)
    reach = pose_reachability(model, pose)
    emit(args, *info_output(model, pose, reach, mobility(model, pose)))
    return 0


def _leg_lines(first: int, leg, form) -> list[str]:
    """The info table's rows of one leg, one per actuator numbered from ``first`` (0-based): its joints and
    actuators, or, with ``form`` (the distance Leg it was given as), its joint centres and stroke."""
    if form is None:
        rows = []
        for k, (j, kind, unit, rng) in enumerate(zip(leg.actuated_joints, leg.actuator_kinds, leg.actuator_units, leg.ranges)):
            scale, shown = (1e3, "mm") if unit == "m" else (1.0, "rad")
            rows.append(f"           {first + k + 1}  {leg.label or leg.joints:6s}  {kind} joint {j + 1} of "
                        f"{leg.joints:14s} {rng[0] * scale:.4g} .. {rng[1] * scale:.4g} {shown}"
                        + (f"  mode: {leg.working_mode}" if leg.working_mode and k == 0 else "")
                        + (f"  ({leg.name} / joint {j + 1})" if len(leg.ranges) > 1 else ""))
        return rows
    return [f"           {first + 1}  {leg.label or leg.joints:6s}  "
            f"{str(rounded(form.base_point * 1e3, 2)):28s} "
            f"{str(rounded(form.platform_point * 1e3, 2)):28s} "
            f"{form.stroke[0] * 1e3:.1f} .. {form.stroke[1] * 1e3:.1f}"]


def info_output(model, pose, reach, mob) -> tuple[dict, str]:
    """(payload, text) of `redkin info`; ``mob`` the screw check's result, None where it cannot run."""
    from ..analysis.mobility import describe_twist

    par = model.parameterisation
    if model.is_explicit_distance:
        lines = [f"model      {model.name}: {model.topology}",
                 f"           {model.description}" if model.description else "",
                 f"source     {model.source}" if model.source else "",
                 f"pose       {par.name}: {par.describe()}",
                 f"tool       {rounded(model.tool * 1e3, 3)} mm (platform frame)"]
    else:
        passive = f" + passive {'-'.join(leg.label or leg.joints for leg in model.passive_legs)}" if model.passive_legs else ""
        lines = [f"model      {model.name}: {model.topology}" + passive,
                 f"           {model.description}" if model.description else "",
                 f"source     {model.source}" if model.source else "",
                 f"motion     {model.motion_name}: {par.describe()}",
                 f"tool       {rounded(model.tool * 1e3, 3)} mm (platform frame)"]
    # the header of the columns _leg_line writes: a model file's chain legs name their actuated joint
    # legs given as distance legs (a Leg, a model file's X-P-Y chain read as one) show their joint centres and stroke
    distance = all(leg.distance is not None for leg in model.legs)
    lines.append("legs       #  joints  base B_i [mm]                platform A_i [mm]            stroke [mm]" if distance
                 else ("legs       #" if model.one_actuator_per_leg else "actuators  #") + "  joints  actuator                     range")
    lines += [row for leg, own in zip(model.legs, model.leg_actuators)
              for row in _leg_lines(own[0], leg, leg.distance if distance else None)]
    lines += [f"           -  {leg.label or leg.joints:6s}  passive (constrains the platform)" for leg in model.passive_legs]
    payload = {
        "name": model.name,
        "topology": model.topology,
        "m": model.m,
        "n": model.n,
        "parameterisation": par.name,
        "coordinates": list(par.coordinates),
        "range": model.strokes.tolist(),  # per actuator, in its unit (actuator_units)
        "motion": model.motion_name,
        "actuator_kinds": list(model.actuator_kinds),
        "actuator_units": list(model.actuator_units),
        "actuator_names": list(model.actuator_names),
        "passive_legs": [leg.name for leg in model.passive_legs],
        "source": model.source,
        "pose": pose.tolist(),
        "pose_reachable": reach.reachable,
        "pose_unreachable_reason": reach.reason or None,
    }
    if all(u == "m" for u in model.actuator_units):
        payload["stroke_m"] = model.strokes.tolist()
    if not reach.reachable:
        lines.append(f"pose       {pose.tolist()} is UNREACHABLE: {reach.reason}")
    if mob is None:
        lines.append("mobility   not checked: some legs have no joint axes in the model file")
    elif mob.dof < 0:  # flagged, not raised: the pose's frame or a leg's screws are undefined
        lines.append(f"mobility   not checked at pose {pose.tolist()}: {mob.reason}")
        payload["mobility"] = {"pose": pose.tolist(), "dof": None, "reason": mob.reason}
    else:
        rate_twists = mob.pose_velocity_twists(model)
        lines.append(f"mobility   {mob.dof} DOF at pose {pose.tolist()} (screw check, Eqs. 1-4)")
        if mob.dof != model.n:
            lines.append(f"           {mob.dof} != {model.n} pose coordinates: a constraint singularity at this pose")
        for name, tw in zip(par.coordinates, rate_twists):
            lines.append(f"           {name}': {describe_twist(tw)}")
        spans = mob.spans(rate_twists)
        lines.append(f"           twist system spanned by the pose rates: {'yes' if spans else 'NO'}")
        payload["mobility"] = {"pose": pose.tolist(), "dof": mob.dof, "twist_basis": mob.twists.tolist(),
                               "pose_rate_twists": rate_twists.tolist(), "spanned_by_pose_rates": bool(spans)}
    return payload, "\n".join(line for line in lines if line)
