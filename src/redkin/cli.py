"""The ``redkin`` command line (an outer shell: nothing in the package imports it).

Every value is validated before any work, and every output path before any computation.
Errors are one line on stderr, ``redkin COMMAND: error: ...``, naming the option in the
user's terms (legs counted from 1). Exit status:

    0    ok
    1    a check failed, a solve did not converge, the run produced no usable data, or the
         system refused (out of memory, a file could not be written: the path is named)
    2    bad input (any ValueError / TypeError from validation; argparse errors)
    3    an unexpected internal error (one line; ``REDKIN_DEBUG=1`` shows the traceback)
    130  interrupted (Ctrl-C), 143 terminated (SIGTERM): one line, no traceback

Files are written atomically (:mod:`redkin.outputs`): an existing file, or a non-empty
directory that redkin did not write, is refused unless ``--overwrite``; an interrupted run
leaves the old result or nothing.
"""

from __future__ import annotations

import signal
import sys

from .interrupts import defer_while_loading, record_only

defer_while_loading()  # run as the program: a signal while NumPy and the rest load ends the run in main()

import argparse  # noqa: E402
import atexit  # noqa: E402
import contextlib  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import os  # noqa: E402

import numpy as np  # noqa: E402

from . import __version__, validate  # noqa: E402
from .errors import MEMORY_ENV, InputError, NoUsableDataError, parse_size  # noqa: E402
from .outputs import (  # noqa: E402
    OVERWRITE_OPTION,
    Terminated,
    atomic_directory,
    check_directory,
    check_file,
    interrupt_in,
    on_signal,
    raise_if_interrupted,
    received_signal,
    reset_signals,
    safe_component,
    show,
    write_text,
)


# top-level packages of the optional extras (pyproject): a missing one is a one-line hint, not a bug
OPTIONAL_EXTRAS = {"dask": "explore", "distributed": "explore", "zarr": "explore", "pymoo": "explore",
                   "mujoco": "sim"}


#: The exit status an interrupted run of the program must end with (set by main(), argv None).
_INTERRUPTED_EXIT: list[int] = []


def _exit_as_interrupted() -> None:
    """At exit, after the other exit handlers (registered first, so it runs last): an interrupted run
    ends with 130 / 143 even where the interpreter would not. A KeyboardInterrupt that passed through
    C code running Python source (pybind11's exec during MuJoCo's import) makes CPython end the process
    by SIGINT (-2) whatever main() returned."""
    if _INTERRUPTED_EXIT:
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            sys.stderr.flush()
        os._exit(_INTERRUPTED_EXIT[0])


atexit.register(_exit_as_interrupted)


class CLIError(InputError):
    """Bad command-line input: printed as one line, exit status 2."""


#: Upper bounds of the count options (a typo such as --poses 100000000 is refused at once).
MAX_POSES = 10_000_000
MAX_DRAWS = 1_000_000
MAX_RUNS = 100_000
MAX_SAMPLES = 1_000_000
#: The FK verification: the lengths of the solution must match the given ones within this [m].
FK_CHECK_TOL = 1e-9

# ----------------------------------------------------------------- helpers


def _floats(text: str, field: str, count: int | None = None, hint: str = "") -> np.ndarray:
    if not isinstance(text, str):
        raise CLIError(f"{field}: expected comma-separated numbers{hint}, got {text!r}")
    try:
        parts = text.replace(" ", "").split(",")
        if len(parts) > 1 and "" in parts:  # '0.6,,0' or a trailing comma: a value is missing
            raise ValueError
        values = np.array([float(x) for x in parts if x != ""], dtype=float)
    except ValueError:
        raise CLIError(f"{field}: expected comma-separated numbers{hint}, got {text!r}") from None
    if values.size == 0:
        raise CLIError(f"{field}: expected {count or 'one or more'} comma-separated numbers{hint}, got {text!r}")
    if count is not None and values.size != count:
        raise CLIError(f"{field}: expected {count} comma-separated numbers{hint}, got {values.size}")
    if not np.isfinite(values).all():
        raise CLIError(f"{field}: every value must be finite, got {text!r}")
    return values


def _legs(text: str | None, m: int, field: str = "--legs") -> tuple[int, ...] | None:
    """1-based leg numbers in the caller's order -> 0-based indices (same order)."""
    if text is None:
        return None
    legs = _floats(text, field, hint=" (leg numbers counted from 1)")
    if (legs != np.round(legs)).any() or (legs < 1).any() or (legs > m).any():
        raise CLIError(f"{field}: expected leg numbers in 1..{m}, got {text!r}")
    one_based = [int(i) for i in legs]
    dup = next((i for k, i in enumerate(one_based) if i in one_based[:k]), None)
    if dup is not None:
        raise CLIError(f"{field}: leg {dup} appears twice in {text!r}")
    return tuple(i - 1 for i in one_based)


def shadow_note(name: str) -> None:
    """A shipped model's name wins over a file of that name in the working directory (a command
    line means the same everywhere); say so on stderr when such a file exists."""
    from .io import shipped_models

    if name not in shipped_models():
        return
    for file in (name, f"{name}.toml"):  # 'A' names the shipped A even beside your own A or A.toml
        if os.path.lexists(file):
            print(f"redkin: note: {name!r} is the shipped model {name}, not the file {file!r} in this directory "
                  f"(write ./{file} for the file)", file=sys.stderr)
            return


def _model(name: str):
    from .io import load_model

    if not isinstance(name, str) or not name.strip():
        raise CLIError("MODEL: expected a shipped model name (see redkin models) or a TOML model file, got an empty string")
    shadow_note(name)
    try:
        return load_model(name)
    except UnicodeDecodeError:
        raise CLIError(f"MODEL: {name!r} is not a text (TOML) model file") from None
    except IsADirectoryError:
        raise CLIError(f"MODEL: {name!r} is a directory; expected a TOML model file") from None
    except OSError as exc:
        raise CLIError(f"MODEL: cannot read {show(name)}: {exc.strerror or exc}") from None


def _models(names) -> list:
    models, seen = [], set()
    for name in names:
        model = _model(name)
        if model.name in seen:
            raise CLIError(f"MODEL: model {model.name!r} is given twice")
        seen.add(model.name)
        models.append(model)
    return models


def _pose(model, text: str, field: str = "--pose") -> np.ndarray:
    p = model.parameterisation
    return _floats(text, field, p.n, f" ({p.describe()})")


def _finite_or_none(x):
    """A float or float list for JSON, +inf (unreachable, singular) as null."""
    from .io import jsonable

    return jsonable(np.asarray(x, dtype=float))


def _json(payload: dict) -> str:
    from .io import jsonable

    return json.dumps(jsonable(payload), indent=2)


def _emit(args, payload: dict, text: str) -> None:
    print(_json(payload) if getattr(args, "json", False) else text)


def _fmt(x: float, digits: int = 6) -> str:
    return "inf" if not math.isfinite(x) else f"{x:.{digits}f}"


def _with_memory(fn, args, **kwargs):
    """Pass ``max_memory`` (from --max-memory) to ``fn`` when it accepts it. The limit also
    holds through $REDKIN_MAX_MEMORY, which main() sets for the command's duration."""
    import inspect

    try:
        accepts = "max_memory" in inspect.signature(fn).parameters
    except (TypeError, ValueError):  # pragma: no cover
        accepts = False
    if accepts and getattr(args, "max_memory", None) is not None:
        kwargs["max_memory"] = args.max_memory
    return kwargs


def _out_file(args, suffixes) -> str | None:
    """Check --out (a file) before any work."""
    if getattr(args, "out", None) is None:
        return None
    return str(check_file(args.out, "--out", suffixes, getattr(args, "overwrite", False)))


def _out_dir(args) -> str | None:
    """Check --out (a directory) before any work."""
    if getattr(args, "out", None) is None:
        return None
    return str(check_directory(args.out, "--out", getattr(args, "overwrite", False), _command(args)))


def _reachability(model, pose):
    """(reachable, reason text, stroke-violating legs 1-based) at one pose (workspace's rules:
    stroke, passive-joint cone limits, every counterpart singular)."""
    from .analysis.workspace import REASONS, evaluate_poses

    ev = evaluate_poses(model, pose)
    bits = int(ev.reason)
    legs = [i + 1 for i in np.flatnonzero(ev.stroke_violated)]
    reasons = []
    for bit, text in REASONS.items():
        if bits & bit:
            reasons.append(f"{text} (leg{'s' if len(legs) > 1 else ''} {', '.join(map(str, legs))})"
                           if text.startswith("stroke") and legs else text)
    return bool(ev.reachable), "; ".join(reasons), legs


# ----------------------------------------------------------------- commands


def _legs_without_ranges(model) -> list:
    """The model's legs as its file writes them (actuated then passive), actuator ranges left out."""
    from .io import model_to_dict

    return [{k: v for k, v in leg.items() if k != "range"} for leg in model_to_dict(model)["legs"]]


def _extends(model, others) -> tuple:
    """(name, extra legs 1-based) of the non-redundant model (m = n) among ``others`` that ``model`` is
    with extra legs: the same motion, tool and passive legs, and every one of its legs (joints and
    geometry, ranges aside) a leg of ``model``; (None, ()) when there is none."""
    from .io import model_to_dict

    legs = _legs_without_ranges(model)
    motion = model_to_dict(model).get("motion")
    for other in others:
        if other.name == model.name or other.m != other.n or other.n != model.n or other.m >= model.m:
            continue
        if model_to_dict(other).get("motion") != motion or not np.array_equal(other.tool, model.tool):
            continue
        small = _legs_without_ranges(other)
        if all(leg in legs for leg in small):
            return other.name, tuple(i + 1 for i, leg in enumerate(legs) if leg not in small)
    return None, ()


def cmd_models(args) -> int:
    from .io import load_model, shipped_models

    models = [load_model(name) for name in shipped_models()]
    rows = []
    for m in models:
        extends, extra = _extends(m, models)
        rows.append({"name": m.name, "n": m.n, "m": m.m, "actuators": list(m.actuator_kinds),
                     "passive_legs": len(m.passive_legs), "motion": m.motion_name, "extends": extends,
                     "extra_legs": list(extra), "source": m.source})
    kinds = lambda r: "".join(sorted(set(r["actuators"])))  # noqa: E731
    ext = lambda r: "" if r["extends"] is None else f"{r['extends']} +{','.join(map(str, r['extra_legs']))}"  # noqa: E731
    lines = [f"{'name':13s} {'n':>2s} {'m':>2s}  {'act.':4s}  {'motion':50s}  {'extends (+legs)':15s}  source"]
    for r in rows:
        lines.append(f"{r['name']:13s} {r['n']:2d} {r['m']:2d}  {kinds(r):4s}  {r['motion']:50s}  {ext(r):15s}  {r['source']}")
    _emit(args, {"models": rows}, "\n".join(lines))
    return 0


def _joint_text(joint, values) -> str:
    """One joint's values for people, each with its unit: "P 0.25 m", "S 0.1, 0, 0 rad", "C 0.1 rad, 0.2 m"."""
    from .chains.joints import Prismatic

    units = ["m" if isinstance(prim, Prismatic) else "rad" for prim in joint.primitives]
    shown = [_fmt(v, 6) if np.isfinite(v) else "nan" for v in values]
    if len(set(units)) == 1:
        return f"{joint.letter} {', '.join(shown)} {units[0]}"
    return f"{joint.letter} " + ", ".join(f"{v} {u}" for v, u in zip(shown, units))


def cmd_pose(args) -> int:
    """Every joint value of every leg at a pose; a pose the machine cannot take (an actuator beyond its
    range, a passive-joint limit, every counterpart singular: lfni's rules, :func:`_reachability`) is
    flagged with lfni's words and exits 1, as a leg that does not close does."""
    from .chains.ik import leg_ik
    from .analysis.kinematics import kinematic_state
    from .analysis.workspace import REASONS, STROKE

    model = _model(args.model)
    pose = _pose(model, args.pose)
    st = kinematic_state(model, pose)
    closed = bool(np.isfinite(st.r).all())
    reachable, reason, over = _reachability(model, pose)  # over: the stroke-violating legs, counted from 1
    legs, texts = [], []
    for i, chain in enumerate(model.chains()):
        ik = leg_ik(chain, st.R, st.r) if closed else None
        ok = closed and bool(ik.success)
        values = chain.values(ik.theta) if ok else np.full(chain.n_coords, np.nan)
        joints, shown, k = [], [], 0
        for joint in chain.joints:
            if joint.n_coords:
                joints.append({"type": joint.letter, "values": values[k : k + joint.n_coords].tolist()})
                shown.append(_joint_text(joint, values[k : k + joint.n_coords]))
            k += joint.n_coords
        status = "converged" if ok else ("motion did not close" if not closed else str(ik.reason))
        if ok and i + 1 in over:  # the leg closes, but its actuator would be beyond its range
            lo, hi = model.strokes[i]
            unit = model.actuator_units[i]
            status = f"{REASONS[STROKE]}: actuator {_fmt(float(st.q[i]), 6)} {unit} outside [{lo:g}, {hi:g}] {unit}"
        legs.append({"name": chain.name, "actuated": chain.actuated is not None, "status": status, "joints": joints})
        texts.append("  ".join(shown))
    payload = {"model": model.name, "pose": pose.tolist(), "coordinates": list(model.parameterisation.coordinates),
               "motion": model.motion_name, "r": st.r.tolist(), "R": st.R.tolist(), "legs": legs,
               "reachable": bool(closed and reachable), "unreachable_reason": reason or None}
    if not closed:
        payload["reason"] = "the motion does not close at this pose (off the motion manifold or singular)"
    lines = [f"pose       {model.parameterisation.describe()} = {pose.tolist()}  ({model.motion_name})"]
    if closed:
        lines.append(f"r [m]      {np.round(st.r, 9).tolist()}")
        lines += [f"R          {np.round(row, 9).tolist()}" for row in st.R]
    else:
        lines.append("r, R       undefined: the motion does not close at this pose")
    for leg, vals in zip(legs, texts):
        lines.append(f"leg {leg['name']!r}{' (passive)' if not leg['actuated'] else ''}: {vals}" + ("" if leg["status"] == "converged" else f"  [{leg['status']}]"))
    if closed and not reachable:
        lines.append(f"UNREACHABLE: {reason}")
    _emit(args, payload, "\n".join(lines))
    return 0 if closed and reachable and all(leg["status"] == "converged" for leg in legs) else 1


def cmd_draw(args) -> int:
    from .render.drawings import save_drawing

    out = _out_file(args, (".png", ".pdf", ".svg"))  # checked before any work
    model = _model(args.model)
    pose = model.nominal_pose() if args.pose is None else _pose(model, args.pose)
    path = save_drawing(model, pose, out, overwrite=True)  # unreachable: NoUsableDataError, exit 1 (as `pose`)
    print(f"{model.name} at {pose.tolist()} ({model.parameterisation.describe()}): {show(path)}")
    return 0


def cmd_info(args) -> int:
    from .analysis.mobility import describe_twist, mobility

    model = _model(args.model)
    pose = model.nominal_pose() if args.pose is None else _pose(model, args.pose)
    lines = [
        f"model      {model.name}: {model.topology}",
        f"           {model.description}" if model.description else "",
        f"source     {model.source}" if model.source else "",
        f"pose       {model.parameterisation.name}: {model.parameterisation.describe()}",
        f"tool       {np.round(model.tool * 1e3, 3).tolist()} mm (platform frame)",
        "legs       #  joints  base B_i [mm]                platform A_i [mm]            stroke [mm]",
    ]
    from .model import ChainLeg

    if not model.is_explicit_distance:
        lines[0] = f"model      {model.name}: {model.topology}" + (f" + passive {'-'.join(l.label or l.joints for l in model.passive_legs)}" if model.passive_legs else "")
        lines[3] = f"motion     {model.motion_name}: {model.parameterisation.describe()}"
        lines[5] = "legs       #  joints  actuator                     range"
    for i, leg in enumerate(model.legs):
        if isinstance(leg, ChainLeg):
            unit = leg.actuator_unit
            scale, shown = (1e3, "mm") if unit == "m" else (1.0, "rad")
            lines.append(
                f"           {i + 1}  {leg.label or leg.joints:6s}  {leg.actuator_kind} joint {leg.chain.actuated + 1} of {leg.joints:14s} "
                f"{leg.range[0] * scale:.4g} .. {leg.range[1] * scale:.4g} {shown}" + (f"  mode: {leg.mode}" if leg.mode else "")
            )
            continue
        lines.append(
            f"           {i + 1}  {leg.label or leg.joints:6s}  "
            f"{str(np.round(leg.base_point * 1e3, 2).tolist()):28s} "
            f"{str(np.round(leg.platform_point * 1e3, 2).tolist()):28s} "
            f"{leg.stroke[0] * 1e3:.1f} .. {leg.stroke[1] * 1e3:.1f}"
        )
    for leg in model.passive_legs:
        lines.append(f"           -  {leg.label or leg.joints:6s}  passive (constrains the platform)")
    reachable, reason, _ = _reachability(model, pose)
    payload = {
        "name": model.name,
        "topology": model.topology,
        "m": model.m,
        "n": model.n,
        "parameterisation": model.parameterisation.name,
        "coordinates": list(model.parameterisation.coordinates),
        "range": model.strokes.tolist(),  # per actuator, in its unit (actuator_units)
        "motion": model.motion_name,
        "actuator_kinds": list(model.actuator_kinds),
        "actuator_units": list(model.actuator_units),
        "passive_legs": [leg.name for leg in model.passive_legs],
        "source": model.source,
        "pose": pose.tolist(),
        "pose_reachable": reachable,
        "pose_unreachable_reason": reason or None,
    }
    if all(u == "m" for u in model.actuator_units):
        payload["stroke_m"] = model.strokes.tolist()
    if not reachable:
        lines.append(f"pose       {pose.tolist()} is UNREACHABLE: {reason}")
    if not model.is_explicit_distance or all(leg.has_axes for leg in model.kernel_legs):  # a chain leg: its distance form
        res = mobility(model, pose)
        rate_twists = res.pose_velocity_twists(model)
        lines.append(f"mobility   {res.dof} DOF at pose {pose.tolist()} (screw check, Eqs. 1-4)")
        if res.dof != model.n:
            lines.append(
                f"           {res.dof} != {model.n} pose coordinates: a constraint singularity at this pose"
            )
        for name, tw in zip(model.parameterisation.coordinates, rate_twists):
            lines.append(f"           {name}': {describe_twist(tw)}")
        spans = res.spans(rate_twists)
        lines.append(f"           twist system spanned by the pose rates: {'yes' if spans else 'NO'}")
        payload["mobility"] = {
            "pose": pose.tolist(),
            "dof": res.dof,
            "twist_basis": res.twists.tolist(),
            "pose_rate_twists": rate_twists.tolist(),
            "spanned_by_pose_rates": bool(spans),
        }
    else:
        lines.append("mobility   not checked: some legs have no joint axes in the model file")
    _emit(args, payload, "\n".join(line for line in lines if line))
    return 0


def cmd_ik(args) -> int:
    from .analysis.kinematics import kinematic_state

    model = _model(args.model)
    pose = _pose(model, args.pose)
    st = kinematic_state(model, pose)
    within = (st.q >= model.strokes[:, 0]) & (st.q <= model.strokes[:, 1])
    reachable, reason, _ = _reachability(model, pose)
    units = model.actuator_units
    if all(u == "m" for u in units):
        lines = [f"pose {st.p.tolist()}  TCP {np.round(st.tcp * 1e3, 6).tolist()} mm", "leg  q [mm]        stroke [mm]"]
    else:  # R actuators: joint angles in rad, lengths in mm, each row says its unit
        lines = [f"pose {st.p.tolist()}  TCP {np.round(st.tcp * 1e3, 6).tolist()} mm", "leg  q             range"]
    for i in range(model.m):
        scale, shown = (1e3, "mm") if units[i] == "m" else (1.0, "rad")
        lo, hi = model.strokes[i] * scale
        tail = "" if all(u == "m" for u in units) else f" {shown}"
        lines.append(f"{i + 1:3d}  {st.q[i] * scale:12.6f}  {lo:.{1 if scale > 1 else 4}f} .. {hi:.{1 if scale > 1 else 4}f}{tail}  {'ok' if within[i] else 'VIOLATED'}")
    lines.append("reachable" if reachable else f"UNREACHABLE: {reason}")
    payload = {"pose": st.p, "q": st.q, "actuator_units": list(units), "w": st.w, "within_stroke": within, "reachable": reachable,
               "unreachable_reason": reason or None, "tcp_m": st.tcp, "J_b": st.J_b, "J_t": st.J_t}
    if all(u == "m" for u in units):
        payload["q_m"] = st.q
    _emit(args, payload, "\n".join(lines))
    return 0 if reachable else 1  # the lengths of a pose the machine cannot take are flagged, as lfni and pose do


def _fk_status(sol, model, q, legs, tol=FK_CHECK_TOL):
    """Status of a solve, checked independently: the lengths of the solution (inverse
    kinematics) must equal ``q`` within ``tol`` (FK_CHECK_TOL), whatever the solver said."""
    from .analysis.kinematics import FK_STATUS, inverse_kinematics

    reason = str(sol.reason)
    p = np.asarray(sol.p, dtype=float)
    if not np.isfinite(p).all():
        return False, "non_finite", float("inf")
    back = inverse_kinematics(model, p)[0][list(legs)]
    residual = float(np.max(np.abs(back - q)))
    ok = residual <= tol and (bool(sol.success) or str(sol.reason) in ("unreachable", "max_iterations"))
    if ok:
        reason = "converged"
    if bool(sol.success) and not ok:  # the solver called it converged; the lengths say otherwise
        reason = "unreachable" if "unreachable" in FK_STATUS else "not converged"
    return ok, reason, residual


def cmd_fk(args) -> int:
    from .analysis.kinematics import forward_kinematics

    model = _model(args.model)
    legs = _legs(args.legs, model.m)
    k = model.m if legs is None else len(legs)
    if k < model.n:
        raise CLIError(f"--legs: {k} legs cannot fix the {model.n} pose coordinates; give at least {model.n}")
    used_ = list(range(model.m)) if legs is None else list(legs)
    units = [model.actuator_units[i] for i in used_]
    q = _floats(args.lengths, "--lengths", k, " [m], one per leg used" if set(units) == {"m"} else
                f" [{', '.join(units)}], one actuator value per leg used")
    distance = np.array([not hasattr(model.kernel_legs[i], "chain") for i in used_])
    if (q[distance] <= 0).any():
        raise CLIError(f"--lengths: every length of a distance leg must be > 0 [m], got {args.lengths!r}")
    start = None if args.start is None else _pose(model, args.start, "--start")
    used = list(range(model.m)) if legs is None else list(legs)
    order = np.argsort(used)  # the solver gets legs and lengths sorted together
    sol = forward_kinematics(model, q[order], legs=tuple(np.asarray(used)[order]), start=start)
    ok, reason, residual = _fk_status(sol, model, q[order], np.asarray(used)[order], args.tol)
    shown = [i + 1 for i in used]
    pose = np.asarray(sol.p, dtype=float)
    text = (
        f"legs {shown}  pose {np.round(pose, 12).tolist()}  ({model.parameterisation.describe()})\n"
        f"{reason}{'' if ok else ' (NOT converged: the pose above does not meet the lengths)'} after "
        f"{int(sol.iterations)} iteration(s), residual max |q_i(p) - q_i| = {residual:.3e} {_value_unit(units)}"
    )
    if not ok and reason == "unreachable" and residual < 1e-4:
        text += f"\n(lengths inconsistent by {residual:.1e}: rounded input? --tol sets the tolerance)"
    # The equations may be met by a pose the machine cannot take (another assembly mode, beyond
    # an actuator's range or a joint limit): a solution is right only if the machine can be there.
    machine_ok, machine_why = True, ""
    if ok:
        reachable, why, _ = _reachability(model, pose)
        ws = model.workspace
        inside = ws is None or bool(np.all((pose >= ws.lower - 1e-9) & (pose <= ws.upper + 1e-9)))
        machine_ok = reachable and inside
        machine_why = "; ".join(x for x in (why, "" if inside else "outside the model's workspace box "
                                            "(another assembly mode? try --start)") if x)
        if not machine_ok:
            text += f"\nUNREACHABLE for the machine: {machine_why}"
    payload = {
        "legs": shown,
        "pose": pose,
        "success": ok,
        "status": reason,
        "reason": reason,
        "iterations": int(sol.iterations),
        "residual_m": residual,
        "residual": residual, "residual_unit": _value_unit(units), "actuator_units": units,
        "reachable": bool(ok and machine_ok), "unreachable_reason": machine_why or None,
    }
    _emit(args, payload, text)
    return 0 if ok and machine_ok else 1


def _length(text):
    """--length: a characteristic length > 0 [m], or None (the model's default)."""
    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (math.isfinite(value) and value > 0):
        raise CLIError(f"--length: expected a characteristic length > 0 [m], got {text!r}")
    return value


def cmd_lfni(args) -> int:
    from .analysis.indices import (
        all_position_indices, classical_indices, error_directions, force_legs, homogenised_indices, local_indices,
        nothing_to_choose, orientation_indices,
    )

    model = _model(args.model)
    pose = _pose(model, args.pose)
    length = _length(getattr(args, "length", None))
    li = local_indices(model, pose)
    ci = classical_indices(model, pose)
    oi = orientation_indices(model, pose, length)
    ap = all_position_indices(model, pose)
    hi = homogenised_indices(model, pose, oi.length)
    dirs = error_directions(model)
    reachable, reason, _ = _reachability(model, pose)
    if hasattr(li, "reachable"):  # the indices' own verdict, where they give one
        reachable = reachable and bool(np.all(li.reachable))
        reason = reason or str(getattr(li, "reason", "") or "")
    forced = force_legs(li.subsets, model.m)
    shown = [k for k in range(3) if dirs.translational[k]]  # EZ of a planar machine is omitted
    rows = []
    head = ["E(S)"] + ["E" + "XYZ"[k] for k in shown] + ["E_R(S)", "E_L(S)"]
    lines = ["counterpart legs   force legs   " + "  ".join(f"{h:10s}" for h in head)]
    for j, legs in enumerate(li.subsets):
        value = float(li.E[j])
        row = {"legs": [i + 1 for i in legs], "force_legs": [i + 1 for i in forced[j]], "value": _finite_or_none(value)}
        for k in shown:
            row["E" + "XYZ"[k]] = _finite_or_none(li.E_dir[j, k])
        row["E_R"] = _finite_or_none(oi.E_R[j])
        row["combined"] = _finite_or_none(oi.combined[j])
        rows.append(row)
        values = (value, *(li.E_dir[j, k] for k in shown), oi.E_R[j], oi.combined[j])
        lines.append(f"{str([i + 1 for i in legs]):18s} {str([i + 1 for i in forced[j]]):12s} "
                     + "  ".join(f"{_fmt(float(v)):10s}" for v in values))
    if dirs.note():
        lines.append(dirs.note())
    from .render.tables import unit_error_note

    per_unit = unit_error_note(model.actuator_units)
    lines.append(f"E(S), E_X.. [m] and E_R(S) [rad] per unit actuator error: {per_unit[len('a unit actuator error is '):]} "
                 "(theta weights dimensionless)")
    value = float(li.lfni) if reachable else float("inf")  # an unreachable pose has no LFNI
    best_legs = li.argmin_legs() if reachable else None  # 0-based; shown counted from 1
    argmin = [i + 1 for i in best_legs] if best_legs is not None else None
    legs_of = lambda k: [i + 1 for i in li.subsets[int(k)]] if reachable and int(k) >= 0 else None  # noqa: E731
    if reachable:
        best = str(argmin) if argmin else "none (every counterpart is singular)"
        lines.append(f"LFNI = {_fmt(value)}  (Eq. 26), best counterpart legs {best}")
        lines.append(f"orientation: min E_R = {_fmt(float(oi.min_E_R))} rad per unit actuator error (legs "
                     f"{legs_of(oi.argmin_E_R)}); combined min sqrt(E^2 + (L E_R)^2) = {_fmt(float(oi.min_combined))} "
                     f"(legs {legs_of(oi.argmin_combined)}), L = {oi.length:g} m ({oi.length_source})")
        if ap.redundant:
            lines.append(f"all actuators in position control (least squares, J_b^+): ||J_t J_b^+ Theta||_F = "
                         f"{_fmt(float(ap.all_position))}, ||J_w J_b^+ Theta||_F = {_fmt(float(ap.all_position_R))} rad; "
                         f"LFNI / all-position = {_fmt(float(ap.gain), 3)}")
        else:
            lines.append(nothing_to_choose(model))
    else:
        lines.append(f"LFNI = inf: the pose is UNREACHABLE ({reason}); the E(S) above are not attainable")
    lines.append(
        f"classical: cond(J_b) = {_fmt(float(ci.condition), 4)}, manipulability = {_fmt(float(ci.manipulability), 6)}, "
        f"sigma_min = {_fmt(float(ci.sigma_min), 6)}; all legs in position control ||J_t J_b^+||_F = {_fmt(float(ci.all_position))}"
    )
    if hi.mixed_units:
        lines.append(f"unit-consistent (angles as arcs at L = {hi.length:g} m): cond(J_h) = {_fmt(float(hi.condition), 4)}, "
                     f"manipulability = {_fmt(float(hi.manipulability), 6)}, sigma_min = {_fmt(float(hi.sigma_min), 6)}")
    payload = {
        "model": model.name,
        "pose": pose,
        "reachable": reachable,
        "unreachable_reason": reason or None,
        "lfni": _finite_or_none(value),
        "argmin": argmin,
        "actuator_units": list(model.actuator_units),
        "unit_actuator_error": per_unit,
        "E": rows,
        "directions": {"translational": ["xyz"[k] for k in range(3) if dirs.translational[k]],
                       "rotational": ["xyz"[k] for k in range(3) if dirs.rotational[k]],
                       "omitted": list(dirs.omitted), "how": dirs.how},
        "orientation": {
            "min_E_R": _finite_or_none(oi.min_E_R if reachable else np.inf),
            "argmin_E_R": legs_of(oi.argmin_E_R),
            "min_combined": _finite_or_none(oi.min_combined if reachable else np.inf),
            "argmin_combined": legs_of(oi.argmin_combined),
            "length_m": oi.length, "length_source": oi.length_source,
        },
        "all_position": {
            "tcp": _finite_or_none(ap.all_position if reachable else np.inf),
            "rotation": _finite_or_none(ap.all_position_R if reachable else np.inf),
            "lfni_over_all_position": _finite_or_none(ap.gain if reachable else np.inf),
            "redundant": ap.redundant,
            "note": nothing_to_choose(model) or None,
        },
        "classical": {
            "condition": _finite_or_none(ci.condition),
            "manipulability": _finite_or_none(ci.manipulability),
            "sigma_min": _finite_or_none(ci.sigma_min),
            "all_position": _finite_or_none(ci.all_position),
        },
        "homogenised": {
            "condition": _finite_or_none(hi.condition),
            "manipulability": _finite_or_none(hi.manipulability),
            "sigma_min": _finite_or_none(hi.sigma_min),
            "length_m": hi.length, "mixed_units": hi.mixed_units,
        },
    }
    _emit(args, payload, "\n".join(lines))
    return 0 if reachable else 1  # an unreachable pose has no usable LFNI (the flag above says why)


def _grid(model, step_text, args=None, streamed: bool = False):
    from .errors import require_memory
    from .analysis.workspace import PoseGrid

    if model.workspace is None:
        raise CLIError(f"model {model.name!r} has no [workspace] settings (pose box, step, window)")
    ws = model.workspace
    step = ws.step
    if step_text is not None:
        step = _floats(step_text, "--step", hint=" (pose units)")
        step = np.full(model.n, step[0]) if step.size == 1 else step
        if step.size != model.n:
            raise CLIError(f"--step: expected 1 or {model.n} values")
        if (step <= 0).any():
            raise CLIError(f"--step: every step must be > 0, got {step_text!r}")
    if step_text is not None:
        spans = np.asarray(ws.upper) - np.asarray(ws.lower)
        with np.errstate(over="ignore"):  # a count beyond float range is +inf: refused below
            per_axis = np.floor(spans / step + 0.5) + 1.0
            samples = float(np.prod(per_axis))
        # a lower bound of what any grid analysis allocates: the sample coordinates alone (a streamed
        # analysis holds one plane of them along the first axis, with its LFNI values)
        need = samples * 8 * (model.n + 1) if not streamed else samples / per_axis[0] * 8 * (model.n + 2)
        require_memory(need, f"the grid of {samples:.3g} samples (--step)", getattr(args, "max_memory", None))
    try:
        return PoseGrid(ws.lower, ws.upper, step)
    except ValueError as exc:
        raise CLIError(f"--step: {exc}") from None


def _grid_and_window(model, args, streamed: bool = False):
    """The grid (--step) and the GFNI window size (--window) of workspace / gfni / plot-lfni."""
    grid = _grid(model, args.step, args, streamed)
    window = model.workspace.window if args.window is None else _floats(args.window, "--window", model.n, " (pose units)")
    try:
        grid.window_samples(window)
    except ValueError as exc:
        raise CLIError(f"--window: {exc}") from None
    return grid, window


def _window_json(lower, upper):
    return {"lower": _finite_or_none(lower), "upper": _finite_or_none(upper)}


def _gfni_payload(res):
    return {
        "gfni": _finite_or_none(res.value),
        "window": _window_json(res.lower, res.upper) if res.finite else None,
        "ties": [_window_json(lo, hi) for lo, hi in res.ties],
        "window_samples": res.window_samples,
    }


def _window_text(model, lower, upper):
    units = model.parameterisation.units
    return ", ".join(
        f"{c} in [{lo:.4g}, {hi:.4g}] {u}" for c, lo, hi, u in zip(model.parameterisation.coordinates, lower, upper, units)
    )


def cmd_workspace(args) -> int:
    from .io import WORKSPACE_SUFFIXES, save_workspace
    from .analysis.workspace import evaluate_workspace, worst_best

    out = _out_file(args, WORKSPACE_SUFFIXES)
    model = _model(args.model)
    grid, window = _grid_and_window(model, args)
    wmap = evaluate_workspace(model, grid, **_with_memory(evaluate_workspace, args))
    res = worst_best(wmap.lfni, grid, grid.window_samples(window))
    L = wmap.lfni[wmap.reachable & np.isfinite(wmap.lfni)]
    stats = {"min": float(L.min()), "mean": float(L.mean()), "max": float(L.max())} if L.size else None
    payload = {
        "model": model.name,
        "grid": {"lower": grid.lower, "upper": grid.upper, "step": grid.step, "shape": list(grid.shape)},
        "samples": int(np.prod(grid.shape)),
        "reachable_fraction": wmap.reachable_fraction,
        "unreachable_reasons": wmap.reason_counts(),
        "lfni": stats,
        "mean_lfni_eq27": _finite_or_none(wmap.mean_lfni()),
        **_gfni_payload(res),
    }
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
        f"GFNI       {_fmt(res.value, 4)}"
        + (f"  window {_window_text(model, res.lower, res.upper)}  ({len(res.ties)} tied)" if res.finite else "  (no window is fully reachable)")
    )
    if not np.asarray(wmap.reachable).any():
        _emit(args, payload, "\n".join(lines))
        raise NoUsableDataError(_nothing_reachable(model, wmap) + ("; nothing written" if out else ""))
    if out:
        lines.append(f"wrote      {save_workspace(wmap, out, overwrite=args.overwrite, coordinates=model.parameterisation.coordinates)}")
    _emit(args, payload, "\n".join(lines))
    return 0


def _nothing_reachable(model, wmap) -> str:
    reasons = ", ".join(f"{v} {k}" for k, v in wmap.reason_counts().items() if v)
    return f"no sample of the grid of {model.name!r} is reachable ({reasons})"


def cmd_gfni(args) -> int:
    from tqdm import tqdm

    from .analysis.workspace import gfni_streaming

    model = _model(args.model)
    grid, window = _grid_and_window(model, args, streamed=True)
    with tqdm(total=grid.size, desc=f"gfni {model.name}", unit="pose", unit_scale=True, delay=2, disable=None,
              file=sys.stderr) as bar:  # shown only when the run exceeds 2 s
        stream = gfni_streaming(model, grid, window, progress=bar.update, **_with_memory(gfni_streaming, args))
    res = stream.result
    payload = {"model": model.name, **_gfni_payload(res)}
    if res.finite:
        text = f"GFNI({model.name}) = {res.value:.4f}  window {_window_text(model, res.lower, res.upper)}"
        text += "".join(f"\n  tied: {_window_text(model, lo, hi)}" for lo, hi in res.ties[1:])
    else:
        text = f"GFNI({model.name}) = inf: every window holds an unreachable sample"
    _emit(args, payload, text)
    if not stream.reachable:
        from .analysis.workspace import reason_counts_streaming

        reasons = ", ".join(f"{v} {k}" for k, v in reason_counts_streaming(model, grid).items() if v)
        raise NoUsableDataError(f"no sample of the grid of {model.name!r} is reachable ({reasons})")
    return 0


def _ranges(text: str, field: str, count: int, example: str) -> tuple[np.ndarray, np.ndarray]:
    """'lo:hi,lo:hi,...' with ``count`` pairs -> (lo (count,), hi (count,))."""
    parts = text.split(",")
    if len(parts) != count or any(p.count(":") != 1 for p in parts):
        raise CLIError(f"{field}: expected {count} lo:hi ranges, e.g. {example}, got {text!r}")
    lo = _floats(",".join(p.split(":")[0] for p in parts), f"{field} (lower)", count)
    hi = _floats(",".join(p.split(":")[1] for p in parts), f"{field} (upper)", count)
    return lo, hi


#: Generations of differential evolution for `redkin optimize MODEL --method global` unless --maxiter.
MODEL_GLOBAL_GENERATIONS = 30


def _optimize_model(args, out) -> int:
    """`redkin optimize MODEL`: GFNI over the variables of the model's [design] table (issue #11)."""
    from tqdm import tqdm

    from .design import derived_name, optimize_design
    from .io import design_problem, save_model

    model = _model(args.model)
    if args.start is not None or args.bounds is not None:
        raise CLIError("--start/--bounds: only for the lambda family (no MODEL); a model's start and bounds "
                       "are the default/lower/upper of its [design.variables]")
    if not model.design.get("variables"):
        raise CLIError(f"MODEL: {model.name!r} has no [design.variables] table: nothing to optimise "
                       "(docs/model-files.md, section [design])")
    problem = design_problem(model, max_memory=getattr(args, "max_memory", None))
    maxiter = args.maxiter if args.maxiter is not None else (MODEL_GLOBAL_GENERATIONS if args.method == "global" else None)
    with tqdm(desc=f"optimize {model.name} ({args.method})", unit="eval", disable=None, file=sys.stderr) as bar:
        res = optimize_design(problem, args.method, seed=args.seed, maxiter=maxiter,
                              progress=lambda k, best: (bar.update(k), bar.set_postfix(gfni=f"{best:.5f}")))
    if not np.isfinite(res.gfni):
        raise NoUsableDataError(f"no design with a finite GFNI was found ({res.evaluations} evaluations); nothing written")
    optimum = problem.model(res.lam, name=derived_name(model.name, "-optimum"))  # valid whatever the name's length
    _, report = problem.evaluate(res.lam)
    active = problem.active_bounds(res.lam)
    binding = problem.active_constraints(res.lam)  # constraints a small step would break
    named = lambda x: {n: float(v) for n, v in zip(problem.names, x)}  # noqa: E731
    payload = {
        "model": model.name, "variables": named(res.lam), "gfni": _finite_or_none(res.gfni),
        "window": _window_json(res.lower, res.upper), "start": named(res.start),
        "start_gfni": _finite_or_none(res.start_gfni), "active_bounds": active, "active_constraints": binding,
        "bounds": {"lower": named(problem.lower), "upper": named(problem.upper)},
        "constraints": problem.constraints, "constraint_values": report,
        "evaluations": res.evaluations, "seconds": res.seconds, "method": res.method,
        "seed": args.seed if res.method == "global" else None, "message": res.message,
        "history": res.history, "model_file": str(out / "optimum.toml"),
    }
    from .render import plots

    with atomic_directory(out, "--out", args.overwrite, _command(args)) as tmp:
        save_model(optimum, tmp / "optimum.toml",
                   header=f"GFNI-optimal design of {model.name} found by redkin optimize --method {args.method} "
                          f"(seed {args.seed})\nGFNI = {res.gfni:.6f}")
        write_text(tmp / "optimize.json", _json(payload))
        plots.convergence({args.method: res}, tmp / "convergence.png")
    fmt = lambda x: ", ".join(f"{n} = {v:.4g}" for n, v in zip(problem.names, x))  # noqa: E731
    limits = ", ".join(f"{k} >= {v:g}" if k.startswith("min") else f"{k} <= {v:g}" for k, v in problem.constraints.items())
    text = "\n".join([
        f"model      {model.name}: {len(problem.names)} design variables ({', '.join(problem.names)})",
        f"method     {res.method}" + (f" (seed {args.seed})" if res.method == "global" else "")
        + f", {res.evaluations} GFNI evaluations in {res.seconds:.2f} s",
        f"start      {fmt(res.start)}  GFNI {_fmt(res.start_gfni, 5)}",
        f"optimum    {fmt(res.lam)}  GFNI {_fmt(res.gfni, 5)}",
        "window     " + _window_text(optimum, res.lower, res.upper),
        "active     " + ("; ".join(active + binding) if active or binding else "no bound or constraint active"),
        "constraints " + (f"{limits}: reachable fraction {report.get('reachable', float('nan')):.3f}"
                          + (f", travel {report['travel']:.4g}" if "travel" in report else "")
                          + (f", max LFNI {report['max_lfni']:.4g}" if "max_lfni" in report else "") if limits else "none"),
        f"wrote      {out / 'optimize.json'}, {out / 'optimum.toml'}, {out / 'convergence.png'}",
    ])
    _emit(args, payload, text)
    return 0


def cmd_optimize(args) -> int:
    from pathlib import Path

    from tqdm import tqdm

    from .design import LAMBDA0, LAMBDA_PAPER, DesignProblem, flatness, optimize_design
    from .io import save_model

    out = Path(_out_dir(args))
    if args.model is not None:
        return _optimize_model(args, out)
    lam0 = LAMBDA0 if args.start is None else _floats(args.start, "--start", 4, " (lambda)")
    if (lam0 <= 0).any():
        raise CLIError(f"--start: every lambda entry must be > 0, got {args.start!r}")
    lo, hi = _ranges(args.bounds, "--bounds", 4, "0.3:0.9,0.2:0.6,0.6:1.8,0.35:1.05") if args.bounds is not None else (None, None)
    if lo is not None and (lo <= 0).any():
        raise CLIError(f"--bounds: every lower bound must be > 0, got {args.bounds!r}")
    problem = DesignProblem(lambda0=lam0, lower=lo, upper=hi)
    with tqdm(desc=f"optimize ({args.method})", unit="eval", disable=None, file=sys.stderr) as bar:
        res = optimize_design(problem, args.method, seed=args.seed, maxiter=args.maxiter,
                              progress=lambda k, best: (bar.update(k), bar.set_postfix(gfni=f"{best:.5f}")),
                              **_with_memory(optimize_design, args))
    if not np.isfinite(res.gfni):
        raise NoUsableDataError(f"no design with a finite GFNI was found ({res.evaluations} evaluations from "
                                f"lambda0 = {np.round(res.start, 4).tolist()}); nothing written")
    paper = problem.gfni(LAMBDA_PAPER)
    flat = flatness(problem, res.lam, seed=args.seed)
    model = problem.model(res.lam, name="optimum")
    payload = {
        "lambda": res.lam,
        "gfni": _finite_or_none(res.gfni),
        "window": _window_json(res.lower, res.upper),
        "ties": [_window_json(a, b) for a, b in res.ties],
        "evaluations": res.evaluations,
        "seconds": res.seconds,
        "method": res.method,
        "seed": args.seed,
        "message": res.message,
        "start": res.start,
        "start_gfni": _finite_or_none(res.start_gfni),
        "bounds": {"lower": problem.lower, "upper": problem.upper},
        "paper_lambda": LAMBDA_PAPER,
        "paper_lambda_gfni": _finite_or_none(paper.value),
        "flatness": flat,
        "history": res.history,
        "model_file": str(out / "optimum.toml"),
    }
    from .render import plots

    with atomic_directory(out, "--out", args.overwrite, _command(args)) as tmp:
        save_model(model, tmp / "optimum.toml",
                   header=f"GFNI-optimal design found by redkin optimize --method {args.method} (seed {args.seed})\nGFNI = {res.gfni:.6f}")
        write_text(tmp / "optimize.json", _json(payload))
        plots.convergence({args.method: res}, tmp / "convergence.png", reference=paper.value)
    text = "\n".join([
        f"method     {res.method} (seed {args.seed}), {res.evaluations} GFNI evaluations in {res.seconds:.2f} s",
        f"start      lambda0 = {np.round(res.start, 4).tolist()}  GFNI {_fmt(res.start_gfni, 5)}",
        f"optimum    lambda* = {np.round(res.lam, 4).tolist()}  GFNI {_fmt(res.gfni, 5)}",
        "window     " + (_window_text(problem.model(res.lam), res.lower, res.upper) if np.isfinite(res.gfni) else "none"),
        f"paper      lambda* = {LAMBDA_PAPER.tolist()}  GFNI (this code) {_fmt(paper.value, 5)}",
        f"flatness   GFNI within +-{100 * flat['radius']:.0f} % of lambda*: {flat['min']:.5f} .. {flat['max']:.5f}",
        f"wrote      {out / 'optimize.json'}, {out / 'optimum.toml'}, {out / 'convergence.png'}",
    ])
    _emit(args, payload, text)
    return 0


PLOT_SUFFIXES = (".png", ".pdf", ".svg")


def cmd_plot_lfni(args) -> int:
    from .render import plots
    from .analysis.workspace import gfni

    out = _out_file(args, PLOT_SUFFIXES)
    maps = {}
    models = _models(args.models)
    for model in models:
        if model.n < 2:
            raise CLIError(f"plot-lfni: model {model.name!r} has {model.n} pose coordinate; the maps need at least 2")
    plans = [(model, *_grid_and_window(model, args)) for model in models]  # every model's options checked first
    for model, grid, window in plans:
        res, wmap = gfni(model, grid, window, **_with_memory(gfni, args))
        maps[model.name] = (wmap, res, model)  # the model names the axes
    if not any(np.asarray(wmap.reachable).any() for wmap, _, _ in maps.values()):
        raise NoUsableDataError(f"no model has a reachable sample on its grid ({', '.join(maps)}); nothing plotted")
    print(f"wrote {plots.lfni_slices(maps, out)}")
    return 0


def _window(model, text):
    """--window: None -> the model's GFNI-optimal window; a name -> model.windows[name];
    'zmin:zmax,bmin:bmax,...' -> explicit ranges."""
    if text is None:
        from .analysis.workspace import gfni

        if model.workspace is None:
            raise CLIError(f"--window: model {model.name!r} has no [workspace] settings to find its GFNI window; "
                           "give --window explicitly")
        res, _ = gfni(model)
        if not res.finite:
            raise CLIError(f"--window: model {model.name!r} has no reachable GFNI window; give --window explicitly")
        return res.lower, res.upper, "GFNI-optimal window"
    if text in model.windows:
        lo, hi = model.windows[text]
        return lo, hi, f"window {text!r} of the model file"
    names = ",".join(f"{c}min:{c}max" for c in model.parameterisation.coordinates)
    named = f" or one of the model's windows {sorted(model.windows)}" if model.windows else ""
    lo, hi = _ranges(text, "--window", model.n, names + named)
    if (lo > hi).any():
        raise CLIError(f"--window: lower > upper in {text!r}")
    return lo, hi, "window from --window"


def _errors(text, models=()):
    """--errors -> JointErrorModel (default uniform:1e-4, a length bound [m]), checked against every
    model's actuator units (an R actuator needs an angle bound: no length is taken for an angle)."""
    from .analysis.simulation import JointErrorModel

    if text is not None and not text.strip():
        raise CLIError("--errors: expected uniform:E or normal:SIGMA with units, e.g. uniform:1e-4 (all P actuators) "
                       "or uniform:1e-4m,2e-4rad; got an empty value")
    try:
        errors = JointErrorModel.parse(text or "uniform:1e-4")
        for model in models:
            errors.actuator_scales(model)
    except (ValueError, TypeError) as exc:
        message = str(exc)
        message = message[len("errors: "):] if message.startswith("errors: ") else message
        default = "" if text is not None else " (no --errors given: the default uniform:1e-4 is a length bound [m])"
        raise CLIError(f"--errors: {message}{default}") from None
    return errors


def _value_unit(units) -> str:
    """The unit of a quantity per actuator (a residual, a bound): m, rad, or both named."""
    kinds = set(units)
    return "m" if kinds == {"m"} else "rad" if kinds == {"rad"} else "(m for P, rad for R actuators)"


def _um(d: dict) -> dict:
    return {f"{k}_um": v * 1e6 for k, v in d.items()}


def _write_tables(out, stem, tabs) -> list[str]:
    from .render.tables import write_tables

    return [str(p) for p in write_tables(tabs, out, stem)]


def _excluded(model, sim) -> tuple[int, dict]:
    """(valid poses, {reason: count}) of a workspace simulation: the simulation's own count
    where it gives one, else reachability at its poses and the failed solves."""
    if hasattr(sim, "excluded") and hasattr(sim, "n_valid"):
        return int(sim.n_valid), {str(k): int(v) for k, v in dict(sim.excluded).items() if v}
    from .analysis.workspace import REASONS, evaluate_poses

    ev = evaluate_poses(model, sim.poses)
    counts = {text: int(np.count_nonzero(ev.reason & bit)) for bit, text in REASONS.items()}
    failed = ev.reachable & ~np.isfinite(sim.rms).all(axis=-1)
    counts["every forward-kinematics solve failed"] = int(np.count_nonzero(failed))
    valid = int(np.count_nonzero(ev.reachable & ~failed))
    return valid, {k: v for k, v in counts.items() if v}


def _rotation_stats(sim) -> dict:
    """rms over the valid poses of the per-pose rms rotation angle and of its linear prediction [urad]."""
    rms = lambda x: float(np.sqrt(np.mean(np.asarray(x) ** 2))) * 1e6 if x is not None and np.size(x) else float("nan")  # noqa: E731
    return {"rms": rms(sim.rotation_rms), "predicted": rms(sim.predicted_rotation)}


def _simulate_compare(args, models, errors, out) -> int:
    """simulate workspace --mode compare: the best hybrid mode against all-position control (Monte Carlo)."""
    from .render import tables
    from .analysis.simulation import compare_modes

    if args.force is not None:
        raise CLIError("--force: --mode compare chooses the counterpart per pose (LFNI); drop --force")
    from .analysis.indices import nothing_to_choose

    comparisons, payload, lines = {}, {}, []
    for model in models:
        if model.m == model.n:  # one counterpart: the two modes are the same machine, said in one line
            lines.append(nothing_to_choose(model))
            payload[model.name] = {"note": nothing_to_choose(model)}
            continue
        lo, hi, origin = _window(model, args.window)
        c = compare_modes(model, (lo, hi), args.poses, args.draws, errors, args.seed, **_with_memory(compare_modes, args))
        comparisons[model.name] = c
        payload[model.name] = {"window": {"lower": lo, "upper": hi, "origin": origin}, "valid_poses": int(c.poses.shape[0]),
                               "excluded_poses": c.excluded, "rows": c.rows, "reduction_pct": c.reduction_pct,
                               "note": c.note or None, "seed": args.seed, "errors": errors.describe(model),
                               "actuator_units": list(model.actuator_units)}
    if not comparisons:
        _emit(args, payload if len(payload) > 1 else next(iter(payload.values())), "\n".join(lines))
        return 0
    tab = tables.mode_comparison_table(comparisons)
    lines.insert(0, tab.text())
    for name, c in comparisons.items():
        red = c.reduction_pct["rms_length"]
        lines.append(c.note or f"{name}: all-position control {'reduces' if red > 0 else 'increases'} the rms TCP error "
                               f"of the best hybrid mode by {abs(red):.1f} % ({c.poses.shape[0]} poses x {args.draws} draws, "
                               f"errors {payload[name]['errors']}, seed {args.seed})")
    if out:
        with atomic_directory(out, "--out", args.overwrite, _command(args)) as tmp:
            _write_tables(tmp, "mode_comparison", [tab])
        lines.append(f"wrote {out}: mode_comparison.csv, .md")
    _emit(args, payload if len(payload) > 1 else next(iter(payload.values())), "\n".join(lines))
    return 0


def cmd_simulate_workspace(args) -> int:
    from tqdm import tqdm

    from .render import tables
    from .errors import require_memory
    from .analysis.simulation import simulate_workspace

    out = _out_dir(args)
    models = _models(args.models)
    errors = _errors(args.errors, models)
    mode = getattr(args, "mode", None) or "hybrid"
    if mode == "compare":
        return _simulate_compare(args, models, errors, out)
    plans = []
    for model in models:  # every option checked for every model before any work
        if mode == "all-position":
            if args.force is not None:
                raise CLIError("--force: every actuator is in position control with --mode all-position; drop --force")
            plans.append((model, ()))
            require_memory(8.0 * args.poses * args.draws * (model.m + 3),
                           f"{args.poses} poses x {args.draws} draws (--poses, --draws)", args.max_memory)
            continue
        force = _legs(args.force, model.m, "--force") or (0,)
        if model.m - len(force) < model.n:
            raise CLIError(f"--force: with leg(s) {[i + 1 for i in force]} in force control only {model.m - len(force)} "
                           f"leg(s) of {model.name!r} stay in position control; {model.n} are needed")
        plans.append((model, force))
        # a lower bound of the Monte Carlo's memory: the joint errors and the TCP errors of every draw
        require_memory(8.0 * args.poses * args.draws * (model.m + 3),
                       f"{args.poses} poses x {args.draws} draws (--poses, --draws)", args.max_memory)
    results, summaries, redundancy = {}, {}, {}
    for model, force in plans:
        lo, hi, origin = _window(model, args.window)
        with tqdm(total=args.poses, desc=f"simulate workspace {model.name}", unit="pose", disable=None, delay=2, file=sys.stderr) as bar:
            sim = simulate_workspace(model, (lo, hi), args.poses, args.draws, force, errors, args.seed,
                                     progress=lambda done: bar.update(done - bar.n),
                                     **_with_memory(simulate_workspace, args), mode=mode)
        valid, excluded = _excluded(model, sim)
        if valid == 0:
            raise NoUsableDataError(
                f"none of the {args.poses} poses drawn in the window of {model.name!r} is usable ("
                + ", ".join(f"{v} {k}" for k, v in excluded.items()) + "); choose a window inside the reachable workspace")
        s = sim.summary()
        summaries[model.name] = s
        results[model.name] = {
            "model": model.name,
            "window": {"lower": lo, "upper": hi, "origin": origin},
            "position_legs": [i + 1 for i in sim.position_legs],
            "poses": args.poses, "draws": args.draws, "errors": errors.describe(model), "seed": args.seed,
            "actuator_units": list(model.actuator_units), "actuator_error_bounds": errors.actuator_scales(model).tolist(),
            "valid_poses": valid, "excluded_poses": excluded,
            "summary": {k: _um(v) for k, v in s["per_pose_rms"].items()},
            "samples": {k: _um(v) for k, v in s["raw_samples"].items()},
            "predicted": {k: _um(v) for k, v in s["predicted_rms"].items()},
            "failed_solves": sim.failed_solves,
            "fk_residual_max_m": sim.fk_residual_max,
            "mode": sim.mode,
            "rotation_rms_urad": _rotation_stats(sim),
            "_sim": sim,
        }
        if mode == "all-position":
            from .analysis.indices import redundancy_summary

            redundancy[model.name] = redundancy_summary(model, sim.poses)
            results[model.name]["redundancy"] = redundancy[model.name]
    tabs = [tables.workspace_table(summaries, k) for k in ("per_pose_rms", "raw_samples", "predicted_rms")]
    if any(r["redundant"] for r in redundancy.values()):
        tabs.append(tables.redundancy_table(redundancy, {m.name: m.actuator_units for m, _ in plans}))
    lines = [t.text() + "\n" for t in tabs]
    if redundancy and not any(r["redundant"] for r in redundancy.values()):
        lines += [r["note"] for r in redundancy.values()]  # m = n: one line (else in the table's note)
    for name, r in results.items():
        lines.append(f"{name}: {r['window']['origin']} {np.round(r['window']['lower'], 4).tolist()} .. "
                     f"{np.round(r['window']['upper'], 4).tolist()}; legs {r['position_legs']} in position control; "
                     f"{r['valid_poses']} of {args.poses} poses used; rms rotation error "
                     f"{r['rotation_rms_urad']['rms']:.1f} urad (predicted {r['rotation_rms_urad']['predicted']:.1f})"
                     + (" (excluded: " + ", ".join(f"{v} {k}" for k, v in r["excluded_poses"].items()) + ")"
                        if r["excluded_poses"] else "")
                     + f"; {r['failed_solves']} failed FK solves; max |IK(p_r) - q_r| {r['fk_residual_max_m']:.1e} "
                       f"{_value_unit(r['actuator_units'])}; errors {r['errors']}; seed {args.seed}")
    if out:
        from .render import plots

        with atomic_directory(out, "--out", args.overwrite, _command(args)) as tmp:
            _write_tables(tmp, "workspace_errors", tabs)
            plots.error_histograms({n: r["_sim"] for n, r in results.items()}, tmp / "error_histograms.png")
            for n, r in results.items():
                sim = r["_sim"]
                extra = {k: getattr(sim, k) for k in ("drawn", "exclusion") if getattr(sim, k, None) is not None}
                np.savez_compressed(tmp / f"workspace_sim_{safe_component(n)}.npz", poses=sim.poses, rms=sim.rms,
                                    predicted=sim.predicted, seed=args.seed, **extra)
        lines.append(f"wrote {out}: tables (CSV, Markdown), error_histograms.png, workspace_sim_*.npz")
    for r in results.values():
        r.pop("_sim")
    if len(results) == 1:
        payload = next(iter(results.values()))
    else:
        names = list(results)
        payload = {"models": results}
        if len(names) == 2:
            a, b = (summaries[n]["per_pose_rms"]["mean"] for n in names)
            payload["reduction_pct"] = {k: tables.reduction(a[k], b[k]) for k in tables.AXES}
    _emit(args, payload, "\n".join(lines))
    return 0 if all(r["failed_solves"] == 0 for r in results.values()) else 1


def _row_json(r):
    row = {"strategy": r["strategy"], "rms_x_um": r["rms_x"] * 1e6, "rms_y_um": r["rms_y"] * 1e6,
           "rms_z_um": r["rms_z"] * 1e6, "mean_length_um": r["mean_length"] * 1e6,
           "rms_length_um": r["rms_length"] * 1e6, "se_rms_length_um": r["se_rms_length"] * 1e6}
    if "valid_samples" in r:  # the samples that entered this strategy's statistics
        row["valid_samples"] = int(r["valid_samples"])
    return row


def _trajectory(model, args):
    """--trajectory NAME|FILE.csv (default: Eq. (33) in --window, a z-beta-gamma model only) ->
    (t, poses, window dict, trajectory dict or None for the default)."""
    from .io import read_trajectory_csv
    from .cases import trajectory_samples
    from .cases.paper import paper_trajectory

    text = args.trajectory
    if text is None:
        if model.parameterisation.name != "z-beta-gamma":
            named = f"; its file names {sorted(model.trajectories)}" if model.trajectories else ""
            raise CLIError(f"simulate trajectory: the default Eq. (33) is a (z, beta, gamma) trajectory; model {model.name!r} uses "
                           f"{model.parameterisation.name}: give --trajectory NAME (a [trajectories] entry) or FILE.csv{named}")
        lo, hi, origin = _window(model, args.window)
        t, poses = paper_trajectory((lo, hi), args.samples or 401)
        return t, poses, {"lower": lo, "upper": hi, "origin": origin}, None
    if text in model.trajectories:
        spec, source = model.trajectories[text], f"[trajectories] {text} of the model file"
    elif text.lower().endswith(".csv") or os.path.lexists(text):  # any existing path: a FIFO or device is refused by name
        spec, source = read_trajectory_csv(text, model), f"CSV file {os.path.basename(text)}"
    else:
        raise CLIError(f"--trajectory: expected a name of model {model.name!r}'s [trajectories] "
                       f"{sorted(model.trajectories)} or a CSV file of t,{','.join(model.parameterisation.coordinates)}; got {text!r}")
    if spec.generator is not None:
        if args.window is None and spec.window is None:
            raise CLIError(f"--trajectory {text}: generator {spec.generator} has no window in the model file; give --window")
        lo, hi, origin = _window(model, args.window) if args.window is not None else (
            *model.windows[spec.window], f"window {spec.window!r} of the model file")
        t, poses = trajectory_samples(model, spec, args.samples, (lo, hi))
        kind = f"generator {spec.generator}"
    else:
        t, poses = trajectory_samples(model, spec, args.samples)
        lo, hi, origin = poses.min(axis=0), poses.max(axis=0), "bounding box of the trajectory"
        kind = f"{spec.t.size} waypoints, {'piecewise linear' if spec.interpolation == 'linear' else 'natural cubic spline'} in the model's coordinates"
    info = {"name": spec.name, "source": source, "kind": kind, "waypoints_outside_box": spec.outside}
    return t, poses, {"lower": lo, "upper": hi, "origin": origin}, info


def cmd_simulate_trajectory(args) -> int:
    from tqdm import tqdm

    from .render import tables
    from .errors import require_memory
    from .analysis.simulation import simulate_trajectory
    from .cases.paper import paper_strategies

    out = _out_dir(args)
    models = _models(args.models)
    errors = _errors(args.errors, models)
    paths = {}
    for model in models:
        paths[model.name] = _trajectory(model, args)
        samples = len(paths[model.name][0])
        strategies = len(paper_strategies(model))  # a lower bound: the TCP errors of every run and strategy
        require_memory(8.0 * args.runs * samples * (3 * strategies + model.m),
                       f"{args.runs} runs x {samples} samples x {strategies} strategies (--runs, --samples)",
                       args.max_memory)
    results, chain1 = {}, {}
    lines = []
    for model in models:
        t, poses, window, info = paths[model.name]
        lo, hi, origin = window["lower"], window["upper"], window["origin"]
        strategies = paper_strategies(model)
        with tqdm(total=len(strategies), desc=f"simulate trajectory {model.name}", unit="strategy", disable=None, delay=2, file=sys.stderr) as bar:
            sim = simulate_trajectory(model, poses, t, strategies, args.runs, errors, args.seed,
                                      progress=lambda k: bar.update(k - bar.n),
                                      **_with_memory(simulate_trajectory, args))
        if sim.unreachable_samples >= len(t) or not np.isfinite(sim.errors).any():
            raise NoUsableDataError(f"no sample of the trajectory of {model.name!r} is usable "
                                    f"({sim.unreachable_samples} of {len(t)} unreachable, {sim.failed_solves} failed solves); "
                                    "choose a window inside the reachable workspace")
        rows = sim.table()
        chain1[model.name] = next((r for r in rows if r["strategy"] == "chain 1"), rows[0])
        tab = tables.trajectory_table(rows, f"{model.name}: average rms TCP error along the trajectory (Table 5 form), "
                                            f"{args.runs} runs, seed {args.seed}")
        lines.append(tab.text() + "\n")
        excluded = {str(k): int(v) for k, v in dict(getattr(sim, "excluded", {}) or {}).items() if v}
        why = (": " + ", ".join(f"{v} {k}" for k, v in excluded.items())) if excluded else ""
        if info is not None:
            flag = (f"; {info['waypoints_outside_box']} waypoint(s) outside the workspace box (flagged)"
                    if info["waypoints_outside_box"] else "")
            lines.append(f"{model.name}: trajectory {info['name']!r} ({info['kind']}; {info['source']}){flag}")
        lines.append(f"{model.name}: {origin} {np.round(lo, 4).tolist()} .. {np.round(hi, 4).tolist()}; "
                     f"{len(t)} time samples ({sim.unreachable_samples} unreachable, left out{why}); "
                     f"{sim.failed_solves} failed FK solves; errors {errors.describe(model)}; seed {args.seed}\n")
        results[model.name] = {
            "model": model.name, "window": {"lower": lo, "upper": hi, "origin": origin},
            "samples": len(t), "runs": args.runs, "errors": errors.describe(model), "seed": args.seed,
            "actuator_units": list(model.actuator_units), "actuator_error_bounds": errors.actuator_scales(model).tolist(),
            "rows": [_row_json(r) for r in rows], "failed_solves": sim.failed_solves,
            "unreachable_samples": sim.unreachable_samples, "excluded_samples": excluded,
            "_table": tab, "_sim": sim, "_model": model,
        }
        if info is not None:  # the default Eq. (33) output stays as it was
            results[model.name]["trajectory"] = info
    comparison = None
    if len(results) >= 2:
        comparison = tables.comparison_table(chain1, "TCP tracking error with chain 1 in force control (Table 4 form)")
        lines.append(comparison.text())
    if out:
        from .render import plots

        with atomic_directory(out, "--out", args.overwrite, _command(args)) as tmp:
            for n, r in results.items():
                _write_tables(tmp, f"trajectory_{safe_component(n)}", [r["_table"]])
                plots.chain_choice(r["_sim"], tmp / f"chain_choice_{safe_component(n)}.png")
            sims = {n: r["_sim"] for n, r in results.items()}
            plots.trajectories({n: s.tcp for n, s in sims.items()}, tmp / "trajectories.png")
            one_run = {n: (s.t, s.errors[0, 0]) for n, s in sims.items()}  # the first strategy ("chain 1"), run 0
            first = {s.strategies[0].name for s in sims.values()}
            plots.tracking_errors(one_run, tmp / "tracking_errors.png",
                                 "chain 1 in force control" if first == {"chain 1"} else "first strategy: " + ", ".join(sorted(first)))
            for n, r in results.items():
                plots.trajectory_coordinates(r["_sim"].t, r["_sim"].poses, tmp / f"trajectory_pose_{safe_component(n)}.png",
                                            r["_model"], f"{n}: commanded pose along the trajectory")
            if comparison is not None:
                _write_tables(tmp, "trajectory_comparison", [comparison])
        lines.append(f"wrote {out}: tables (CSV, Markdown), chain_choice_*.png, trajectories.png, tracking_errors.png")
    for r in results.values():
        r.pop("_table"), r.pop("_sim"), r.pop("_model")
    payload = next(iter(results.values())) if len(results) == 1 else {"models": results}
    _emit(args, payload, "\n".join(lines))
    return 0 if all(r["failed_solves"] == 0 for r in results.values()) else 1


def cmd_control_mode(args) -> int:
    from .render import tables
    from .analysis.control import control_modes

    out = _out_dir(args)
    model = _model(args.model)
    if args.trajectory is not None:  # the schedule along a trajectory (issue #11)
        if args.step is not None:
            raise CLIError("--step: a grid step; with --trajectory the samples are time samples (--samples)")
        return _control_schedule(args, model, out)
    if args.samples is not None:
        raise CLIError("--samples: only with --trajectory (time samples along the path)")
    if model.m == model.n:  # one counterpart, the machine itself: no chain to put in force control
        from .analysis.indices import nothing_to_choose

        print(nothing_to_choose(model))
        return 0
    window = None
    if args.window is not None:
        lo, hi, _ = _window(model, args.window)
        window = (lo, hi)
    cm = control_modes(model, _grid(model, args.step, args), window=window, **_with_memory(control_modes, args))
    if not np.asarray(cm.region).any():
        raise NoUsableDataError(f"no reachable grid sample of {model.name!r}"
                                + (" inside the window" if window is not None else "") + "; nothing to decide")
    from .analysis.indices import error_directions

    omit = tuple("E" + a.upper() for a in error_directions(model).omitted)  # a direction it cannot err in
    tab = tables.control_table(cm, model.name, omit)
    summary = cm.summary()
    for c in omit:
        summary.pop(c, None)
    payload = {
        "model": model.name,
        "samples": summary.pop("samples"),
        "window": None if window is None else {"lower": window[0], "upper": window[1]},
        "criteria": summary,
    }
    lines = [tab.text()]
    if out:
        from .render import plots

        name = safe_component(model.name)
        z = 0.5 * (window[0][0] + window[1][0]) if window is not None else float(np.median(cm.grid.points()[cm.region][:, 0]))
        with atomic_directory(out, "--out", args.overwrite, _command(args)) as tmp:
            _write_tables(tmp, f"control_mode_{name}", [tab])
            plots.control_mode_maps({model.name: (cm, z, model)}, tmp / f"control_mode_{name}.png")
        lines.append(f"wrote {out}: control_mode_{name}.csv, .md, .png")
    _emit(args, payload, "\n".join(lines))
    return 0


#: Peak memory per time sample of `control-mode --trajectory` beyond the pose evaluation [bytes]: the
#: schedule's arrays and reason strings, the CSV text, the figure or the JSON payload (B: the rise of the
#: peak RSS over the interpreter's was 575 B per sample with --json and 680 with --out at 200000 samples,
#: 928 with --out at 1000000; with the evaluation's 432 B the estimate is 1132 B).
SCHEDULE_BYTES_PER_SAMPLE = 700


def _schedule_bytes(model, samples: int) -> float:
    """Estimated peak memory [bytes] of `control-mode MODEL --trajectory` over ``samples`` time samples."""
    from .analysis.workspace import chunk_bytes, counterpart_subsets, workspace_bytes_per_sample

    per = workspace_bytes_per_sample(model.m, model.n, len(counterpart_subsets(model.m, model.n)))
    return float(samples) * (per + SCHEDULE_BYTES_PER_SAMPLE) + chunk_bytes(samples)


def _control_schedule(args, model, out) -> int:
    """control-mode MODEL --trajectory NAME|FILE.csv: the force chain at each time sample (Eq. 34), the
    switching instants and the best fixed chain against the switching schedule, in the model's coordinates."""
    import csv
    import io
    import itertools
    from types import SimpleNamespace

    from .render import tables
    from .analysis.control import trajectory_schedule
    from .errors import require_memory
    from .analysis.indices import force_label, nothing_to_choose
    from .analysis.simulation import Strategy

    t, poses, window, info = _trajectory(model, args)  # bad name / CSV: one line, exit 2, before any work
    if model.m == model.n:
        print(nothing_to_choose(model))
        return 0
    require_memory(_schedule_bytes(model, t.size), f"the control-mode schedule of {t.size} time samples (--samples)",
                   args.max_memory)
    sched = trajectory_schedule(model, t, poses)
    unit = tables.gain_units([model.actuator_units])[0]
    summary = sched.summary()
    order = sched.chain_order()
    cols = [f"{c} [{u}]" for c, u in zip(sched.coordinates, sched.units)]
    headers = ["t [s]", *cols, "reachable", "force chain", f"LFNI [{unit}]",
               *(f"E({force_label(sched.force[k])}) [{unit}]" for k in order), "reason"]
    num = lambda v: repr(float(v)) if np.isfinite(v) else "inf"  # noqa: E731 (exact floats; inf: singular/unreachable)
    legs = [[i + 1 for i in f] for f in sched.chosen_legs()]  # 0-based -> counted from 1 (text and JSON)
    def csv_text() -> str:  # one row at a time into the text (the reasons hold commas: csv quotes them)
        table = io.StringIO()
        csv.writer(table, lineterminator="\n").writerows(
            itertools.chain([headers], ([num(sched.t[i]), *map(num, sched.poses[i]), str(bool(sched.reachable[i])).lower(),
                                         " ".join(map(str, legs[i])), num(sched.lfni[i]), *(num(sched.E[i, k]) for k in order),
                                         str(sched.reason[i])] for i in range(sched.t.size))))
        return table.getvalue()

    per_chain = tables.Table(
        f"{model.name}: force chain along trajectory {info['name']!r} ({sched.t.size} samples, "
        f"{summary['reachable_samples']} reachable), chosen by LFNI (Eq. 34) at each sample",
        ["force chain", "samples chosen", f"worst E along the path [{unit}]"],
        [[force_label(sched.force[k]), summary["samples_per_chain"][",".join(str(i + 1) for i in sched.force[k])],
          float(sched.fixed_worst()[k])] for k in order],
        note=tables.unit_error_note(model.actuator_units, model.name))
    fixed = summary["fixed_chain"]
    sw = summary["switches"]
    lines = [per_chain.text(), "",
             f"{model.name}: trajectory {info['name']!r} ({info['kind']}; {info['source']}); "
             f"coordinates {', '.join(cols)}; t {t[0]:g} .. {t[-1]:g} s",
             f"switches   {len(sw)}" + (": " + "; ".join(f"t = {s['time']:.4g} s chain {','.join(map(str, s['from']))} -> "
                                                      f"{','.join(map(str, s['to']))}" for s in sw[:8])
                                       + (f"; ... ({len(sw) - 8} more)" if len(sw) > 8 else "") if sw else " (one chain all along)"),
             f"fixed      best fixed chain: {'chain ' + ','.join(map(str, fixed)) if fixed else 'none (each is singular somewhere)'}, "
             f"worst LFNI {_fmt(summary['fixed_chain_worst'], 5)} [{unit}]; switching schedule worst {_fmt(summary['schedule_worst'], 5)} [{unit}]",
             f"unreachable {summary['unreachable_samples']} of {sched.t.size} samples (flagged, no chain chosen)"]
    payload = {**summary, "trajectory": info, "coordinates": list(sched.coordinates), "units": list(sched.units),
               "index_unit": unit, "t": sched.t, "chain": legs, "lfni": sched.lfni, "reachable": sched.reachable}
    if out:
        from .render import plots

        name = safe_component(model.name)
        view = SimpleNamespace(model=model.name, t=sched.t, subsets=sched.subsets, choice=[sched.choice],
                               strategies=[Strategy("argmin E (LFNI, Eq. 34)")])
        with atomic_directory(out, "--out", args.overwrite, _command(args)) as tmp:
            write_text(tmp / f"control_schedule_{name}.csv", csv_text())
            _write_tables(tmp, f"control_schedule_{name}_chains", [per_chain])
            write_text(tmp / f"control_schedule_{name}.json", _json(payload))
            plots.chain_choice(view, tmp / f"control_schedule_{name}.png")
        lines.append(f"wrote {out}: control_schedule_{name}.csv (per sample), _chains.csv/.md, .json, .png")
    _emit(args, payload, "\n".join(lines))
    return 0


def _print_study(study, results, out) -> None:
    """One line per step, and under it the one-line reason of each section that does not apply."""
    for s in study.steps:
        print(f"{s.status:8s} {s.seconds:7.2f} s  {s.title}" + (f"  ({s.error})" if s.error else ""))
        for reason in s.reasons.values():
            print(f"{'':19s}{reason}")
    print(f"total {results['total_seconds']:.1f} s; wrote {out}/report.html, results.json, figures (PNG), tables (CSV, Markdown)")


def cmd_reproduce(args) -> int:
    from .report import run_study

    _out_dir(args)
    study, results, code = run_study(args.out, seed=args.seed, quick=args.quick, overwrite=args.overwrite)
    _print_study(study, results, args.out)
    return code


def cmd_study(args) -> int:
    from .outputs import check_directory
    from .report import STEP_NAMES, run_models_study

    _out_dir(args)
    steps = None
    if args.steps is not None:
        steps = [x.strip() for x in args.steps.split(",") if x.strip()]
        unknown = [x for x in steps if x not in STEP_NAMES]
        if unknown or not steps:
            raise CLIError(f"--steps: expected a comma-separated list of {', '.join(STEP_NAMES)}; got {args.steps!r}")
    models = _models(args.models)  # an unknown model or a file with an error: one line, exit 2, before any work
    if args.errors is None:
        from .report.study import ERRORS_TEXT

        args.errors = ERRORS_TEXT
    check_directory(args.out, "--out", args.overwrite, _command(args))
    errors = _errors(args.errors, models)
    study, results, code = run_models_study(models, args.out, seed=args.seed, quick=args.quick, steps=steps,
                                            overwrite=args.overwrite, kind=_command(args), errors=errors)
    _print_study(study, results, args.out)
    return code


def cmd_physics(args) -> int:
    try:
        from .physics import not_judged, physics_check_model, run_size, summary_rows, verdict
    except ImportError as exc:
        from .report.study import sim_extra_missing

        if not sim_extra_missing(exc):  # MuJoCo failing to initialise is no missing extra; an interrupt is raised again
            raise
        raise CLIError(f"the physics check needs MuJoCo: pip install 'redkin[sim]' ({exc})") from None
    from .render import tables
    from .errors import NoUsableDataError

    from tqdm import tqdm

    seed = validate.seed_text(args.seed, "--seed")  # read here, after the extra's check: one line, exit 2
    model = _model(args.model)
    names = ("--poses", "--hybrid-poses", "--draws")
    counts = (validate.count_text(text, option, 1, None) for text, option in zip((args.poses, args.hybrid_poses, args.draws), names))
    poses, hybrid_poses, draws = run_size(model, *counts, names=names)
    try:
        with tqdm(total=1, desc=f"physics {model.name}", disable=None, file=sys.stderr, bar_format="{desc}: {elapsed}") as bar:
            rep = physics_check_model(model, seed=seed, kin_poses=poses, hybrid_poses=hybrid_poses, draws=draws,
                                      chains=args.chains)
            bar.update(1)
    except NoUsableDataError as exc:
        print(f"redkin physics: no usable data: {exc}", file=sys.stderr)
        return 1
    from .report.study import judged_verdict

    ok, failed = verdict(rep)  # every bound the table prints is one of its checks
    judged = judged_verdict(failed, not_judged(rep))
    payload = {"model": model.name, "seed": seed, "export": getattr(rep, "kind", "distance"), "mobility": rep.mobility, "kinematics": rep.kinematics,
               "hybrid": rep.hybrid, "engine_warnings": rep.engine_warnings, "seconds": rep.seconds,
               "verdict": judged}
    table = tables.Table(f"{model.name}: MuJoCo against redkin (seed {seed}, {rep.seconds:.1f} s)",
                         ["check", "value", "bound"], summary_rows(rep))
    if ok:
        text = f"verdict: {judged['message']}" if "message" in judged else "verdict: every check passed"
    elif judged["ok"] is None:  # the engine did not settle: no pass, no fail
        text = f"verdict: {judged['reason']}\n" + "\n".join(f"  - {f}" for f in failed)
    else:
        text = "verdict: FAILED\n" + "\n".join(f"  - {f}" for f in failed)
    _emit(args, payload, table.text() + "\n" + text)
    return 0 if ok else 1


# ----------------------------------------------------------------- parser


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``redkin fk: error: ... (see redkin fk --help)``), exit 2."""

    def error(self, message):
        message = " ".join(str(message).split())
        if message.endswith("expected one argument"):  # argparse took '-0.1,...' for an option
            message += "; a value that starts with '-' is written with '=', e.g. --pose=-0.1,0,0"
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _argument(parse, option: str):
    """An argparse type from a check of :mod:`redkin.validate`: its InputError as argparse's one line
    (``argument --poses: expected an integer in 1..10**7, got '3.0'``)."""

    def typed(text: str):
        try:
            return parse(text)
        except InputError as exc:
            raise argparse.ArgumentTypeError(str(exc).removeprefix(f"{option}: ")) from None

    typed.__name__ = option
    return typed


#: --tol: a tolerance [m], a finite number in (0, 1e-2].
_tolerance = _argument(lambda text: validate.positive_number(validate.number_text(text, "--tol", "m"), "--tol", "m", 1e-2),
                       "--tol")


def _count(option: str, maximum: int | None = None):
    """An argparse type: a count in 1..maximum for ``option`` (:func:`redkin.validate.count_text`; None:
    the bound is the library's, checked where the value is used)."""
    return _argument(lambda text: validate.count_text(text, option, 1, maximum), option)


#: --seed: a seed in 0..2**63-1 (:func:`redkin.validate.seed_text`).
_seed = _argument(lambda text: validate.seed_text(text, "--seed"), "--seed")


def _size(text: str) -> int:
    try:
        return parse_size(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("--max-memory: ")) from None


#: --threads: a thread count >= 1.
_thread_count = _argument(lambda text: validate.count_text(text, "--threads", 1, None), "--threads")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="redkin",
        description="Kinematic performance evaluation of redundantly actuated parallel manipulators. "
        "MODEL is a shipped name (redkin models lists them) or a TOML model file. Poses are comma-separated "
        "in SI units and radians; write --pose=-0.1,... when the first value is negative. "
        f"Existing output files, and non-empty directories that redkin did not write, are refused "
        f"unless {OVERWRITE_OPTION}.",
    )
    parser.add_argument("--version", action="version", version=f"redkin {__version__}")
    # global options of the compiled hot paths (kernels.backend)
    parser.add_argument("--threads", type=_thread_count, metavar="N",
                        help="worker threads of the compiled kernels (default $REDKIN_THREADS, else every available core)")
    parser.add_argument("--backend", choices=("numba", "numpy"),
                        help="numba: the compiled kernels (default, or $REDKIN_BACKEND); numpy: the NumPy reference path")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)

    def add(name, func, help_text):
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.set_defaults(func=func)
        return p

    def memory_option(p):
        p.add_argument("--max-memory", type=_size, metavar="SIZE",
                       help=f"refuse a request needing more memory than SIZE, e.g. 512M, 4G "
                            f"(default ${MEMORY_ENV}, else half the machine's memory)")

    def overwrite_option(p):
        p.add_argument(OVERWRITE_OPTION, action="store_true",
                       help="replace an existing output file or a non-empty directory that redkin did not write")

    def grid_options(p):
        p.add_argument("--step", help="grid step(s) in pose units (default: the model's)")
        p.add_argument("--window", help="window size per coordinate (default: the model's)")
        memory_option(p)

    p = add("info", cmd_info, "legs, stroke and the screw-theory DOF of a model")
    p.add_argument("model", help="a shipped model name (redkin models lists them) or a TOML model file")
    p.add_argument("--pose", help="pose for the screw check (default: the model's nominal pose)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text (+inf as null)")
    memory_option(p)

    p = add("models", cmd_models, "the shipped models: name, n, m, actuator kinds, motion, source")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text (+inf as null)")

    p = add("pose", cmd_pose, "the full pose (r, R) and every joint value of every leg at a pose (parasitic motion, passive joints)")
    p.add_argument("model", help="a shipped model name (redkin models lists them) or a TOML model file")
    p.add_argument("--pose", required=True, help="the model's independent coordinates, comma-separated (SI units, rad)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text (+inf as null)")
    memory_option(p)

    p = add("draw", cmd_draw, "a 3-D drawing of the machine at a pose: base, legs and joints, platform, tool, TCP")
    p.add_argument("model", help="a shipped model name (redkin models lists them) or a TOML model file")
    p.add_argument("--pose", help="the model's independent coordinates, comma-separated (default: its nominal pose)")
    p.add_argument("--out", default="machine.png", help="PNG (or PDF, SVG) file (default machine.png)")
    overwrite_option(p)
    memory_option(p)

    p = add("ik", cmd_ik, "inverse kinematics: leg lengths at a pose (Eqs. 7-9)")
    p.add_argument("model", help="a shipped model name (redkin models lists them) or a TOML model file")
    p.add_argument("--pose", required=True, help="e.g. 0.6,0.05,-0.1 for (z [m], beta [rad], gamma [rad])")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text (+inf as null)")
    memory_option(p)

    p = add("fk", cmd_fk, "forward kinematics by Newton from actuator values (lengths [m], angles [rad])")
    p.add_argument("model", help="a shipped model name (redkin models lists them) or a TOML model file")
    p.add_argument("--lengths", required=True, help="actuator values of the legs used, comma-separated, each in its "
                                                    "unit: a length [m] for a P actuator, an angle [rad] for an R one")
    p.add_argument("--legs", help="1-based legs the lengths belong to, in the same order (default: all, least squares)")
    p.add_argument("--start", help="start pose (default: the model's nominal pose)")
    p.add_argument("--tol", type=_tolerance, default=FK_CHECK_TOL,
                   help=f"converged when every actuator value is met within TOL, in its unit (default {FK_CHECK_TOL:g})")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text (+inf as null)")
    memory_option(p)

    p = add("lfni", cmd_lfni, "E(S) of every non-redundant counterpart, LFNI and classical indices at a pose")
    p.add_argument("model", help="a shipped model name (redkin models lists them) or a TOML model file")
    p.add_argument("--pose", required=True, help="the model's independent coordinates, comma-separated (SI units, rad)")
    p.add_argument("--length", help="characteristic length L [m] of the combined and unit-consistent indices "
                                    "(default: the platform radius max |A_i|)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text (+inf as null)")
    memory_option(p)
    p = add("workspace", cmd_workspace, "grid summary: reachability, LFNI statistics, GFNI and its window")
    p.add_argument("model", help="a shipped model name (redkin models lists them) or a TOML model file")
    grid_options(p)
    p.add_argument("--out", help="write the grid to FILE.npz or FILE.csv")
    overwrite_option(p)
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text (+inf as null)")

    p = add("gfni", cmd_gfni, "GFNI by worst-best subsampling (Eq. 29) and the optimal window")
    p.add_argument("model", help="a shipped model name (redkin models lists them) or a TOML model file")
    grid_options(p)
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text (+inf as null)")

    p = add("plot-lfni", cmd_plot_lfni, "LFNI slices of one or more models side by side with their GFNI windows (Fig. 5)")
    p.add_argument("models", nargs="+", metavar="MODEL", help="one or more shipped model names or TOML model files")
    grid_options(p)
    p.add_argument("--out", default="lfni.png", help="PNG (or PDF, SVG) file (default lfni.png)")
    overwrite_option(p)

    p = add("optimize", cmd_optimize, "GFNI-optimal design: the variables of MODEL's [design] table, or (no MODEL) "
            "the design vector lambda of the RPU-UPR-2UPU family (Eq. 30)")
    p.add_argument("model", nargs="?", default=None, help="a model with a [design] table (default: the lambda family)")
    p.add_argument("--maxiter", type=_count("--maxiter"), default=None,
                   help="Nelder-Mead iterations per restart (local: up to 6 restarts from the best point, so the "
                        f"evaluations exceed it) or generations (global; with MODEL default {MODEL_GLOBAL_GENERATIONS})")
    p.add_argument("--start", help="lambda0 (default 0.6,0.4,1.2,0.7)")
    p.add_argument("--bounds", help="lo:hi per lambda entry (default 0.5 and 1.5 x lambda0)")
    p.add_argument("--method", choices=["local", "global"], default="local",
                   help="local: Nelder-Mead from the start within the bounds; global: differential evolution with a Nelder-Mead polish (default local)")
    p.add_argument("--seed", type=_seed, default=0, help="random seed of the global optimiser and the flatness check, a whole number >= 0 (default 0)")
    p.add_argument("--out", default="redkin-optimize", help="directory for optimize.json and optimum.toml")
    overwrite_option(p)
    memory_option(p)
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text (+inf as null)")
    p = add("reproduce", cmd_reproduce, "the paper's whole study for A and B (redkin study A B plus the paper's "
            "comparison columns), written as a self-contained report")
    p.add_argument("--out", default="redkin-report", help="output directory (default redkin-report)")
    p.add_argument("--seed", type=_seed, default=0, help="random seed of every Monte Carlo in the report (default 0)")
    overwrite_option(p)
    memory_option(p)
    p.add_argument("--quick", action="store_true", help="smaller Monte Carlo (the test suite's end-to-end run)")

    p = add("study", cmd_study, "the whole study of any models (drawing, screw check, LFNI maps, GFNI, optimisation, "
            "Monte Carlo hybrid and all-position, trajectories, control modes, physics) as a self-contained report")
    p.add_argument("models", nargs="+", metavar="MODEL", help="shipped model names or TOML model files")
    p.add_argument("--out", default="redkin-study", help="output directory (default redkin-study)")
    p.add_argument("--seed", type=_seed, default=0, help="random seed, a whole number >= 0 (default 0)")
    p.add_argument("--quick", action="store_true",
                   help="small Monte Carlo, optimiser and physics runs (settings recorded in the report)")
    p.add_argument("--steps", help="comma-separated steps to run (default all): models, mobility, gfni, optimize, "
                                   "workspace_mc, trajectory, control, physics; the steps they need run too "
                                   "(models; gfni for workspace_mc and control)")
    p.add_argument("--errors", help="actuator errors, e.g. uniform:1e-4m,2e-4rad (the default: 0.1 mm per P actuator, "
                                    "0.2 mrad per R actuator) or normal:SIGMA with units")
    overwrite_option(p)
    memory_option(p)

    p = add("physics", cmd_physics, "independent check in MuJoCo (extra redkin[sim]): mobility, kinematics, hybrid control")
    p.add_argument("model", help="a shipped model name (redkin models lists them) or a TOML model file")
    p.add_argument("--seed", default="0", help="random seed, a whole number >= 0 (default 0)")
    p.add_argument("--poses", default="20", help="poses of the kinematic agreement check, 1..10000 (default 20)")
    p.add_argument("--hybrid-poses", default="8", help="poses of the hybrid-control experiment, 1..10000 (default 8)")
    p.add_argument("--draws", default="8", help="joint-error draws per pose and mode, 1..10000 (default 8)")
    p.add_argument("--chains", action="store_true",
                   help="export the legs as joint chains even for distance legs (chain models always are)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text (+inf as null)")
    memory_option(p)

    sim = sub.add_parser("simulate", help="Monte Carlo TCP-error simulation (Algorithms 1-3)")
    simsub = sim.add_subparsers(dest="what", required=True, metavar="WHAT", parser_class=_Parser)

    def simulation_options(p, out_help):
        p.add_argument("models", nargs="+", metavar="MODEL", help="one or more shipped model names or TOML model files")
        p.add_argument("--window", help="pose ranges zmin:zmax,bmin:bmax,gmin:gmax, or a named window of the model "
                                        "file (e.g. 'paper'); default: the model's GFNI-optimal window")
        p.add_argument("--errors", help="actuator errors KIND:SPEC, KIND uniform (bound) or normal (sigma), each "
                                        "actuator's in its unit (P: length, R: angle; theta weights stay dimensionless): "
                                        "uniform:1e-4 (a length bound in m; only for models whose actuators are all P), "
                                        "uniform:1e-4m,2e-4rad (one bound per unit), uniform:1e-4,1e-4,2e-4rad (one per "
                                        "actuator, a bare number in m); units m, mm, um, rad, mrad, urad, deg. "
                                        "Default uniform:1e-4 (0.1 mm, the paper's); a model with R actuators needs an "
                                        "angle bound")
        p.add_argument("--seed", type=_seed, default=0, help="random seed of the error draws, a whole number >= 0 (default 0)")
        p.add_argument("--out", help=out_help)
        overwrite_option(p)
        memory_option(p)
        p.add_argument("--json", action="store_true", help="print one JSON object instead of text (+inf as null)")

    p = simsub.add_parser("workspace", help="Algorithm 1: errors at random poses of a window (Table 3 form)")
    p.set_defaults(func=cmd_simulate_workspace)
    simulation_options(p, "directory for tables (CSV, Markdown), histograms and arrays")
    p.add_argument("--poses", type=_count("--poses", MAX_POSES), default=10_000, help="N_c, poses drawn in the window (default 10000)")
    p.add_argument("--draws", type=_count("--draws", MAX_DRAWS), default=100, help="N_t, error draws per pose (default 100)")
    p.add_argument("--force", help="1-based chain(s) in force control (default 1; --mode hybrid only)")
    p.add_argument("--mode", choices=("hybrid", "all-position", "compare"), default="hybrid",
                   help="hybrid: --force chains in force control; all-position: every actuator in position control "
                        "(least-squares pose); compare: the best hybrid mode (LFNI counterpart per pose) against "
                        "all-position on common draws")

    p = simsub.add_parser("trajectory", help="Algorithms 2-3: tracking errors along a trajectory (default Eq. (33)) "
                          "for every strategy (Table 5 form)")
    p.set_defaults(func=cmd_simulate_trajectory)
    simulation_options(p, "directory for tables and figures")
    p.add_argument("--runs", type=_count("--runs", MAX_RUNS), default=100,
                   help=f"Monte Carlo runs along the trajectory, 1..{MAX_RUNS} (default 100)")
    p.add_argument("--samples", type=_count("--samples", MAX_SAMPLES), default=None,
                   help="uniform time samples (default: the trajectory's own; 401 on t in [0, 4] s for Eq. (33))")
    p.add_argument("--trajectory", help="NAME of the model's [trajectories] or FILE.csv (header t and the model's "
                   "coordinate names); default Eq. (33) in --window (z-beta-gamma models)")

    p = add("control-mode", cmd_control_mode, "which chain to run in force control: Eq. (35) over the workspace grid, "
            "or along a trajectory (--trajectory)")
    p.add_argument("model", help="a shipped model name (redkin models lists them) or a TOML model file")
    p.add_argument("--window", help="restrict to a window (ranges or a named window); default: every reachable sample; "
                   "with --trajectory: the window of a generator trajectory")
    p.add_argument("--trajectory", help="NAME of the model's [trajectories] or FILE.csv (header t and the model's coordinate "
                   "names): the force chain at each time sample, its switching instants, the best fixed chain")
    p.add_argument("--samples", type=_count("--samples", MAX_SAMPLES), default=None,
                   help="uniform time samples along --trajectory (default: the trajectory's own)")
    p.add_argument("--step", help="grid step(s) in pose units (default: the model's)")
    p.add_argument("--out", help="directory for the table and the map")
    overwrite_option(p)
    memory_option(p)
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text (+inf as null)")

    # issue 13: design-space sweeps, Pareto fronts and atlases on Dask (the commands live in redkin.explore)
    from .explore.commands import add_explore_commands

    add_explore_commands(add, overwrite_option, memory_option, _seed, _count)
    pareto = sub.choices["pareto"]
    pareto.set_defaults(func=_memory_checked(pareto.get_default("func"), _pareto_memory))
    return parser


def _memory_checked(func, estimate):
    """``func`` behind a memory check: ``estimate(args)`` raises ResourceLimitError before any work."""

    def checked(args):
        estimate(args)
        return func(args)

    checked.__name__ = checked.__qualname__ = getattr(func, "__name__", "command")
    checked.__doc__ = func.__doc__
    return checked


#: pymoo's NSGA-II holds two population x population distance matrices of float64 (its duplicate
#: elimination: offspring against themselves and against the population) [bytes per pair]; measured:
#: B, population 6000, 2 generations, 510 MB above the interpreter's RSS (16 B x 6000^2 = 576 MB).
PARETO_BYTES_PER_PAIR = 16.0


def _pareto_memory(args) -> None:
    """`redkin pareto`: the population's distance matrices and every evaluated design (designs, values,
    status: 8 B each) against --max-memory, before the model's cluster starts."""
    from .errors import require_memory

    model = _model(args.model)
    k = len(model.design.get("variables") or ()) or 1
    P, G = int(args.population), int(args.generations)
    need = PARETO_BYTES_PER_PAIR * P * P + 8.0 * P * (G + 1) * (k + 4)
    require_memory(need, f"NSGA-II with a population of {P} over {G} generations (--population, --generations)",
                   getattr(args, "max_memory", None), hint="a smaller --population or fewer --generations")


def _command(args) -> str:
    return " ".join(x for x in (getattr(args, "command", None), getattr(args, "what", None)) if x)


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    text = text or type(exc).__name__
    return text if len(text) <= 600 else text[:597] + "..."


@contextlib.contextmanager
def _signals():
    """Ctrl-C -> KeyboardInterrupt (also when started with SIGINT ignored), SIGTERM -> Terminated,
    both recorded (:func:`redkin.outputs.on_signal`) so that the run ends with them even where
    Python swallowed the exception (it says "Exception ignored in ..." for an import's finaliser:
    not shown, the signal is the one line); the previous handlers come back afterwards (main()
    may run inside a test process)."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    old_hook = sys.unraisablehook

    def unraisable(info):
        if received_signal() is not None:  # our own signal, recorded: the run ends with it, and what a
            return  # finaliser or a library's gc callback raised after it (distributed's) is its echo
        old_hook(info)

    old = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    if old[signal.SIGINT] is not record_only:  # else the program's own record since it started loading
        reset_signals()
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    sys.unraisablehook = unraisable
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)
        sys.unraisablehook = old_hook
        reset_signals()  # the next command (main() in a test process, the API after it) starts afresh


@contextlib.contextmanager
def _memory_env(limit):
    """--max-memory also as $REDKIN_MAX_MEMORY while the command runs (every memory guard reads it)."""
    if limit is None:
        yield
        return
    old = os.environ.get(MEMORY_ENV)
    os.environ[MEMORY_ENV] = str(int(limit))
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(MEMORY_ENV, None)
        else:
            os.environ[MEMORY_ENV] = old


def _run(args) -> int:
    import warnings

    with _memory_env(getattr(args, "max_memory", None)), warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)  # NaN / inf are data here, reported as such
        try:
            code = int(args.func(args) or 0)
        except Exception as exc:
            signalled = interrupt_in(exc)
            if signalled is not None:  # Ctrl-C / SIGTERM inside a compiled call (SystemError from it): the interrupt
                raise signalled from None
            raise
        sys.stdout.flush()  # a closed pipe shows here, inside the handlers, not at exit
        return code


def main(argv: list[str] | None = None) -> int:
    name = ""
    debug = os.environ.get("REDKIN_DEBUG", "") not in ("", "0")

    def fail(kind: str, message: str, code: int) -> int:
        print(f"redkin {name}: {kind}{message}".replace("redkin : ", "redkin: "), file=sys.stderr)
        return code

    with _signals():  # from the start: a signal during the first imports is an interrupt too
        code, sig = None, None
        try:
            early = received_signal()  # the program: a signal while it loaded (kept by _signals)
            if early is not None:
                raise Terminated() if early == signal.SIGTERM else KeyboardInterrupt()
            args = build_parser().parse_args(argv)
            from .kernels import set_backend, set_threads

            set_backend(args.backend)  # None: $REDKIN_BACKEND, else numba
            set_threads(args.threads)  # None: $REDKIN_THREADS, else every core
            name = _command(args)
            code = _handled(args, fail, debug)
        except KeyboardInterrupt as exc:  # before the command ran, or while a handler below was reporting
            sig = signal.SIGTERM if isinstance(exc, Terminated) else signal.SIGINT
        sig = received_signal() or sig
        if sig is not None and code != 128 + sig:  # an interrupt ends the run with its code, whatever was swallowed
            code = fail("", "terminated" if sig == signal.SIGTERM else "interrupted", 128 + sig)
        if sig is not None and argv is None:  # the program itself (not main() called in-process): its exit status
            _INTERRUPTED_EXIT[:] = [code]
        return code


def _handled(args, fail, debug: bool) -> int:
    """Run the command; every exception -> one line on stderr and the exit status (module docstring)."""
    try:
        try:
            code = _run(args)
        except Exception as exc:
            raise_if_interrupted(exc)  # an error raised while a signal was pending is the interrupt
            raise
        raise_if_interrupted()  # a signal whose exception Python swallowed still ends the run
        return code
    except Terminated:
        return fail("", "terminated", 143)
    except KeyboardInterrupt:
        return fail("", "interrupted", 130)
    except BrokenPipeError:  # output piped into head & co.: stop quietly, as Unix tools do
        with contextlib.suppress(OSError, ValueError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except CLIError as exc:
        return fail("error: ", _one_line(exc), 2)
    except NoUsableDataError as exc:
        if debug:
            raise
        return fail("no usable data: ", _one_line(exc), 1)
    except (ValueError, TypeError) as exc:  # model-file and input errors name their field
        if debug:
            raise
        return fail("error: ", _one_line(exc), 2)
    except MemoryError:
        if debug:
            raise
        return fail("error: ", "out of memory; use a coarser --step, fewer --poses / --draws / --runs, "
                    "or a smaller --max-memory so that the request is refused before it starts", 1)
    except OSError as exc:
        if debug:
            raise
        where = " ".join(show(f) for f in (exc.filename, getattr(exc, "filename2", None)) if f)
        return fail("error: ", f"{exc.strerror or _one_line(exc)}" + (f": {where}" if where else ""), 1)
    except Exception as exc:  # a bug: one line, the traceback on request
        extra = OPTIONAL_EXTRAS.get((getattr(exc, "name", None) or "").split(".")[0])
        if isinstance(exc, ModuleNotFoundError) and extra:  # an optional extra not installed
            return fail("error: ", f"this command needs {exc.name.split('.')[0]}, in the optional extra "
                                   f"'{extra}': pip install 'redkin[{extra}]'", 2)
        if debug:
            raise
        return fail("internal error: ", f"{type(exc).__name__}: {_one_line(exc)} "
                    "(set REDKIN_DEBUG=1 for the traceback)", 3)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
