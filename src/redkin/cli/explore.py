"""The design-space commands (issue 13): ``sweep`` into a zarr store, ``pareto`` (NSGA-II) and
``atlas`` (figures of a store); the work is :mod:`redkin.explore`, in this process unless asked for
a Dask cluster (--workers, --scheduler; issue 23)."""

from __future__ import annotations

import json
import math
import sys

import numpy as np

from ..explore.objectives import OBJECTIVES
from ..explore.samplers import SAMPLERS
from ..formatting import significant
from ..outputs import atomic_directory, write_text
from .common import CLIError, command_name, emit, out_dir, read_model, to_json
from .options import DESIGN_MODEL_HELP, add_command, count_type, json_option, model_argument, overwrite_option, seed_option

OBJECTIVE_HELP = (f"comma-separated objectives from {', '.join(OBJECTIVES)}, or 'all' "
                  "(every [design.constraints] value is stored as well)")


def add_commands(sub) -> None:
    p = add_command(sub, "sweep", cmd_sweep, "evaluate designs of MODEL's [design] variables into a zarr store, in this "
                    "process or on Dask (GFNI, reach, mean LFNI, all-position estimate, constraints)")
    model_argument(p, DESIGN_MODEL_HELP)
    p.add_argument("--out", required=True, metavar="STORE", help="the zarr store (a directory) for the results")
    p.add_argument("--designs", type=count_type("--designs", 10**8), metavar="N",
                   help="number of sampled designs (default 256; sobol or random sampler)")
    p.add_argument("--grid", metavar="SPEC", help="a full-factorial grid instead: values per variable, e.g. 5, "
                   "5,5,3,3 or lambda1=9,lambda3=9 (the others at their defaults)")
    p.add_argument("--sampler", choices=SAMPLERS, default=None,
                   help="how designs are drawn within the bounds (default sobol; grid with --grid)")
    seed_option(p, "seed of the sampler (default 0), stored in the store")
    p.add_argument("--objectives", default="gfni,reach", help=OBJECTIVE_HELP + " (default gfni,reach)")
    _engine_options(p)
    p.add_argument("--resume", action="store_true",
                   help="continue STORE: evaluate only the batches it does not hold finished (same model and settings)")
    overwrite_option(p)
    json_option(p, "print the summary as JSON")

    p = add_command(sub, "pareto", cmd_pareto, "multi-objective design of MODEL's [design] variables: NSGA-II (pymoo) "
                    "evaluated in this process or on Dask; the front as a table and a plot")
    model_argument(p, DESIGN_MODEL_HELP)
    p.add_argument("--objectives", default="gfni,reach", help=OBJECTIVE_HELP + ", two or more (default gfni,reach)")
    p.add_argument("--out", default="redkin-pareto", help="directory for front.csv/.md/.png, pareto.json, evaluated.csv")
    p.add_argument("--population", type=count_type("--population", 100_000), default=40,
                   help="individuals per generation (default 40)")
    p.add_argument("--generations", type=count_type("--generations", 100_000), default=30,
                   help="NSGA-II generations (default 30)")
    seed_option(p, "seed of the start population and of NSGA-II (default 0)")
    p.add_argument("--no-initial", action="store_true",
                   help="do not inject the model's own design (its [design.variables] defaults) into the first population")
    _engine_options(p)
    overwrite_option(p)
    json_option(p, "print the front as JSON")

    p = add_command(sub, "atlas", cmd_atlas, "PNGs of every objective over the design variables, the front, and an HTML "
                    "page, from a sweep store")
    p.add_argument("store", metavar="STORE", help="a store written by redkin sweep")
    p.add_argument("--out", default="redkin-atlas", help="output directory (default redkin-atlas)")
    overwrite_option(p)
    json_option(p, "print the written files as JSON")


def _engine_options(p) -> None:
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on an existing Dask cluster, e.g. tcp://host:8786 (default: in this process, "
                        "batched and compiled on every core: on one machine faster than a local cluster, "
                        "docs/sweeps.md, Speed)")
    p.add_argument("--workers", type=count_type("--workers", 4096), metavar="K",
                   help="start a local Dask cluster of K worker processes instead (not with --scheduler)")
    p.add_argument("--batch", type=count_type("--batch", 100_000), metavar="B",
                   help="designs per batch (a Dask task on a cluster; for a sweep, a chunk of the store)")
    p.add_argument("--worker-timeout", metavar="SECONDS", default=None,
                   help="stop (exit 1, finished batches kept) when the cluster has had no worker for this "
                        "long (default $REDKIN_WORKER_TIMEOUT, else 60)")


def _fmt(v: float) -> str:
    """An objective's value for the summary: 6 significant digits (trailing zeros kept), "inf"."""
    return "inf" if not math.isfinite(v) else significant(v, 6)


def _aligned(lines) -> str:
    """(label, text) pairs as lines whose texts start in one column (the longest label's, at least 10 wide)."""
    width = max([10] + [len(label) for label, _ in lines])
    return "\n".join(f"{label:<{width}} {text}" for label, text in lines)


def _named(names, x) -> str:
    return ", ".join(f"{n} = {significant(v, 6)}" for n, v in zip(names, x))


def cmd_sweep(args) -> int:
    from ..explore.sweep import require_feasible, run_sweep

    if args.designs is not None and args.grid is not None:
        raise CLIError("--designs/--grid: give one of them (a count of sampled designs, or a grid SPEC)")
    model = read_model(args.model)
    sampler = "grid" if args.grid is not None and args.sampler is None else (args.sampler or "sobol")
    res = run_sweep(model, args.out, designs=args.designs, grid=args.grid, sampler=sampler, seed=args.seed,
                    objectives=args.objectives, scheduler=args.scheduler, batch=args.batch, resume=args.resume,
                    progress=True, workers=args.workers, overwrite=args.overwrite,
                    max_memory=args.max_memory, worker_timeout=args.worker_timeout)
    emit(args, *sweep_output(model, res))
    require_feasible(res)
    return 0


def sweep_output(model, res) -> tuple[dict, str]:
    """(payload, text) of `redkin sweep` from a :class:`redkin.explore.SweepResult`: counts and the best design per objective."""
    counts = res.counts()
    payload = {"model": model.name, "store": str(res.store), "designs": int(res.status.size), "counts": counts,
               "evaluated_this_run": res.evaluations, "batches_this_run": res.batches,
               "seconds": res.wall_seconds, "settings": res.settings}
    lines = [("model", f"{model.name}: {res.status.size} designs of {', '.join(res.names)} "
                       f"({res.settings['sampler']}, seed {res.settings['seed']})"),
             ("status", f"{counts['ok']} ok, {counts['infeasible']} infeasible, {counts['failed']} failed"
                        + (f", {counts['pending']} pending" if counts["pending"] else "")),
             *design_variable_lines(model, res.names),
             ("this run", f"{res.evaluations} design{'' if res.evaluations == 1 else 's'} evaluated in {res.batches} "
                          f"batch{'' if res.batches == 1 else 'es'}, {res.wall_seconds:.1f} s")]
    ok = res.feasible
    for name, values in res.objectives.items():
        v = np.where(ok, values, np.inf if OBJECTIVES[name].sense == "min" else -np.inf)
        if ok.any():
            i = int(np.argmin(v) if OBJECTIVES[name].sense == "min" else np.argmax(v))
            payload.setdefault("best", {})[name] = {"design": dict(zip(res.names, res.designs[i].tolist())),
                                                    "value": float(values[i])}
            lines.append((f"best {name}", f"{_fmt(values[i])} at {_named(res.names, res.designs[i])}"))
    lines.append(("wrote", str(res.store)))
    return payload, _aligned(lines)


def design_variable_lines(model, names) -> list[tuple[str, str]]:
    """One (label, text) per design variable: what its value is (a scale factor, an angle [rad], ...),
    its bounds and the model file's description, so that "x = 1.12" can be read."""
    from ..design.variables import variable_meaning

    variables = model.design.get("variables") or {}
    rows = []
    for name in names:
        var = variables.get(name, {})
        bounds = f", {float(var['lower']):g} .. {float(var['upper']):g}" if "lower" in var and "upper" in var else ""
        about = f": {var['description']}" if var.get("description") else ""
        rows.append(("variable" if not rows else "", f"{name}: {variable_meaning(var)}{bounds}{about}"))
    return rows


def cmd_pareto(args) -> int:
    from tqdm import tqdm

    from ..explore.pareto import pareto_front, require_pareto_memory

    model = read_model(args.model)
    # before the model's cluster starts: pymoo asks for its distance matrices only after it did
    require_pareto_memory(model, args.population, args.generations, args.max_memory)
    out = out_dir(args)
    with tqdm(total=args.generations, desc=f"pareto {model.name}", unit="gen", disable=None, file=sys.stderr) as bar:
        res = pareto_front(model, args.objectives, seed=args.seed, scheduler=args.scheduler,
                           population=args.population, generations=args.generations,
                           initial=None if args.no_initial else "default", workers=args.workers, batch=args.batch,
                           progress=lambda gen, evals, front: (bar.update(1), bar.set_postfix(front=front)),
                           max_memory=args.max_memory, worker_timeout=args.worker_timeout)
    payload = {
        "model": model.name, "objectives": {o: OBJECTIVES[o].sense for o in res.objectives},
        "front": [{**dict(zip(res.names, x.tolist())), **dict(zip(res.objectives, f.tolist()))}
                  for x, f in zip(res.designs, res.values)],
        "population": res.population, "generations": res.generations, "seed": res.seed,
        "evaluations": res.evaluations, "seconds": res.seconds,
        "initial": [dict(zip(res.names, x.tolist())) for x in res.initial], "settings": res.settings,
    }
    _write_front(args, out, model, res, payload)
    injected = (f"; the first population held {len(res.initial)} injected design(s) (the model's defaults)"
                if len(res.initial) else "")
    text = _aligned([
        ("model", f"{model.name}: NSGA-II over {', '.join(res.names)}, population {res.population}, "
                  f"{res.generations} generations (seed {res.seed}){injected}"),
        *design_variable_lines(model, res.names),
        ("objectives", ", ".join(f"{o} ({OBJECTIVES[o].sense})" for o in res.objectives)),
        ("evaluated", f"{res.evaluations} designs in {res.seconds:.1f} s; front: {len(res.designs)} designs"),
        *[(f"best {o}", f"{_fmt(res.best(o)[1][j])} at {_named(res.names, res.best(o)[0])}")
          for j, o in enumerate(res.objectives)],
        ("wrote", f"{out}/front.csv, front.md, front.png, pareto.json, evaluated.csv"),
    ])
    emit(args, json.loads(to_json(payload)), text)
    return 0


def _write_front(args, out, model, res, payload) -> None:
    """front.csv/.md/.png, pareto.json and evaluated.csv (every design of the run) into --out (all or nothing)."""
    from ..explore.atlas import front_figure, front_table

    table = front_table(res.names, res.objectives, res.designs, res.values,
                        f"Pareto front of {model.name} ({len(res.designs)} designs, NSGA-II, seed {res.seed})")
    V = res.evaluated_values
    ok = res.evaluated_status == 0
    front = np.zeros(len(V), bool)
    for x in res.designs:
        front |= (res.evaluated == x).all(axis=1)
    with atomic_directory(out, "--out", args.overwrite, command_name(args)) as tmp:
        write_text(tmp / "front.csv", front_table(res.names, res.objectives, res.designs, res.values, table.title, True).csv())
        write_text(tmp / "front.md", table.markdown())
        write_text(tmp / "pareto.json", to_json(payload))
        rows = ["status," + ",".join(res.names) + "," + ",".join(res.objectives)]
        rows += [f"{s}," + ",".join(repr(float(v)) for v in x) + "," + ",".join(repr(float(v)) for v in f)
                 for s, x, f in zip(res.evaluated_status, res.evaluated, V)]
        write_text(tmp / "evaluated.csv", "\n".join(rows) + "\n")
        if len(res.objectives) >= 2:
            front_figure(res.objectives[:2], V[:, :2], ok & np.isfinite(V[:, :2]).all(axis=1), front,
                         tmp / "front.png", f"{model.name}: NSGA-II front, {res.evaluations} evaluations, seed {res.seed}")


def cmd_atlas(args) -> int:
    from ..explore.atlas import write_atlas

    out = out_dir(args)
    written = write_atlas(args.store, out, overwrite=args.overwrite, max_memory=args.max_memory)
    emit(args, {"store": args.store, "written": [str(p) for p in written]},
         f"wrote      {len(written)} files into {out}: " + ", ".join(p.name for p in written))
    return 0
