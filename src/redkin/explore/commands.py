"""The ``redkin sweep``, ``redkin pareto`` and ``redkin atlas`` commands (an outer shell of
:mod:`redkin.explore`; :func:`add_explore_commands` is called once by :func:`redkin.cli.build_parser`)."""

from __future__ import annotations

import math
import sys

import numpy as np

from .objectives import OBJECTIVES
from .samplers import SAMPLERS

OBJECTIVE_HELP = (f"comma-separated objectives from {', '.join(OBJECTIVES)}, or 'all' "
                  "(every [design.constraints] value is stored as well)")


def _fmt(v: float) -> str:
    return "inf" if not math.isfinite(v) else f"{v:.6g}"


def _named(names, x) -> str:
    return ", ".join(f"{n} = {v:.6g}" for n, v in zip(names, x))


def cmd_sweep(args) -> int:
    from ..cli import CLIError, _emit, _model
    from .sweep import require_feasible, run_sweep

    if args.designs is not None and args.grid is not None:
        raise CLIError("--designs/--grid: give one of them (a count of sampled designs, or a grid SPEC)")
    model = _model(args.model)
    sampler = "grid" if args.grid is not None and args.sampler is None else (args.sampler or "sobol")
    res = run_sweep(model, args.out, designs=args.designs, grid=args.grid, sampler=sampler, seed=args.seed,
                    objectives=args.objectives, scheduler=args.scheduler, batch=args.batch, resume=args.resume,
                    progress=True, workers=args.workers, overwrite=args.overwrite,
                    max_memory=getattr(args, "max_memory", None), worker_timeout=args.worker_timeout)
    counts = res.counts()
    payload = {"model": model.name, "store": str(res.store), "designs": int(res.status.size), "counts": counts,
               "evaluated_this_run": res.evaluations, "batches_this_run": res.batches,
               "seconds": res.wall_seconds, "settings": res.settings}
    lines = [f"model      {model.name}: {res.status.size} designs of {', '.join(res.names)} "
             f"({res.settings['sampler']}, seed {res.settings['seed']})",
             f"status     {counts['ok']} ok, {counts['infeasible']} infeasible, {counts['failed']} failed"
             + (f", {counts['pending']} pending" if counts["pending"] else ""),
             f"this run   {res.evaluations} design{'' if res.evaluations == 1 else 's'} evaluated in {res.batches} "
             f"batch{'' if res.batches == 1 else 'es'}, {res.wall_seconds:.1f} s"]
    ok = res.feasible
    for name, values in res.objectives.items():
        v = np.where(ok, values, np.inf if OBJECTIVES[name].sense == "min" else -np.inf)
        if ok.any():
            i = int(np.argmin(v) if OBJECTIVES[name].sense == "min" else np.argmax(v))
            payload.setdefault("best", {})[name] = {"design": dict(zip(res.names, res.designs[i].tolist())),
                                                    "value": float(values[i])}
            lines.append(f"best {name:<6} {_fmt(values[i])} at {_named(res.names, res.designs[i])}")
    lines.append(f"wrote      {res.store}")
    _emit(args, payload, "\n".join(lines))
    require_feasible(res)
    return 0


def cmd_pareto(args) -> int:
    import json

    from ..cli import _command, _emit, _json, _model, _out_dir
    from ..outputs import atomic_directory, write_text
    from .atlas import front_figure, front_table
    from .pareto import pareto_front

    out = _out_dir(args)
    model = _model(args.model)
    from tqdm import tqdm

    with tqdm(total=args.generations, desc=f"pareto {model.name}", unit="gen", disable=None, file=sys.stderr) as bar:
        res = pareto_front(model, args.objectives, seed=args.seed, scheduler=args.scheduler,
                           population=args.population, generations=args.generations,
                           initial=None if args.no_initial else "default", workers=args.workers, batch=args.batch,
                           progress=lambda gen, evals, front: (bar.update(1), bar.set_postfix(front=front)),
                           max_memory=getattr(args, "max_memory", None), worker_timeout=args.worker_timeout)
    table = front_table(res.names, res.objectives, res.designs, res.values,
                        f"Pareto front of {model.name} ({len(res.designs)} designs, NSGA-II, seed {res.seed})")
    ok = res.evaluated_status == 0
    V = res.evaluated_values
    front = np.zeros(len(V), bool)
    for x in res.designs:
        front |= (res.evaluated == x).all(axis=1)
    payload = {
        "model": model.name, "objectives": {o: OBJECTIVES[o].sense for o in res.objectives},
        "front": [{**dict(zip(res.names, x.tolist())), **dict(zip(res.objectives, f.tolist()))}
                  for x, f in zip(res.designs, res.values)],
        "population": res.population, "generations": res.generations, "seed": res.seed,
        "evaluations": res.evaluations, "seconds": res.seconds,
        "initial": [dict(zip(res.names, x.tolist())) for x in res.initial], "settings": res.settings,
    }
    with atomic_directory(out, "--out", args.overwrite, _command(args)) as tmp:
        write_text(tmp / "front.csv", front_table(res.names, res.objectives, res.designs, res.values, table.title, True).csv())
        write_text(tmp / "front.md", table.markdown())
        write_text(tmp / "pareto.json", _json(payload))
        rows = ["status," + ",".join(res.names) + "," + ",".join(res.objectives)]
        rows += [f"{s}," + ",".join(repr(float(v)) for v in x) + "," + ",".join(repr(float(v)) for v in f)
                 for s, x, f in zip(res.evaluated_status, res.evaluated, V)]
        write_text(tmp / "evaluated.csv", "\n".join(rows) + "\n")
        if len(res.objectives) >= 2:
            front_figure(res.objectives[:2], V[:, :2], ok & np.isfinite(V[:, :2]).all(axis=1), front,
                         tmp / "front.png", f"{model.name}: NSGA-II front, {res.evaluations} evaluations, seed {res.seed}")
    injected = (f"; the first population held {len(res.initial)} injected design(s) (the model's defaults)"
                if len(res.initial) else "")
    text = "\n".join([
        f"model      {model.name}: NSGA-II over {', '.join(res.names)}, population {res.population}, "
        f"{res.generations} generations (seed {res.seed}){injected}",
        f"objectives " + ", ".join(f"{o} ({OBJECTIVES[o].sense})" for o in res.objectives),
        f"evaluated  {res.evaluations} designs in {res.seconds:.1f} s; front: {len(res.designs)} designs",
        *[f"best {o:<6} {_fmt(res.best(o)[1][j])} at {_named(res.names, res.best(o)[0])}"
          for j, o in enumerate(res.objectives)],
        f"wrote      {out}/front.csv, front.md, front.png, pareto.json, evaluated.csv",
    ])
    _emit(args, json.loads(_json(payload)), text)
    return 0


def cmd_atlas(args) -> int:
    from ..cli import _emit, _out_dir
    from .atlas import write_atlas

    out = _out_dir(args)
    written = write_atlas(args.store, out, overwrite=args.overwrite, max_memory=getattr(args, "max_memory", None))
    _emit(args, {"store": args.store, "written": [str(p) for p in written]},
          f"wrote      {len(written)} files into {out}: " + ", ".join(p.name for p in written))
    return 0


def add_explore_commands(add, overwrite_option, memory_option, seed_type, count_type) -> None:
    """The parsers of sweep, pareto and atlas (``add(name, func, help)`` makes a subparser)."""

    def engine_options(p):
        p.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on an existing Dask cluster, e.g. tcp://host:8786 (default: a local cluster on "
                            "this machine's cores, closed at the end)")
        p.add_argument("--workers", type=count_type("--workers", 4096), metavar="K",
                       help="worker processes of the local cluster (default: the available cores; not with --scheduler)")
        p.add_argument("--batch", type=count_type("--batch", 100_000), metavar="B",
                       help="designs per Dask task (and, for a sweep, per chunk of the store)")
        p.add_argument("--worker-timeout", metavar="SECONDS", default=None,
                       help="stop (exit 1, finished batches kept) when the cluster has had no worker for this "
                            "long (default $REDKIN_WORKER_TIMEOUT, else 60)")

    p = add("sweep", cmd_sweep, "evaluate designs of MODEL's [design] variables on Dask into a zarr store "
            "(GFNI, reach, mean LFNI, all-position estimate, constraints)")
    p.add_argument("model", help="a model with a [design.variables] table (e.g. B)")
    p.add_argument("--out", required=True, metavar="STORE", help="the zarr store (a directory) for the results")
    p.add_argument("--designs", type=count_type("--designs", 10**8), metavar="N",
                   help="number of sampled designs (default 256; sobol or random sampler)")
    p.add_argument("--grid", metavar="SPEC", help="a full-factorial grid instead: values per variable, e.g. 5, "
                   "5,5,3,3 or lambda1=9,lambda3=9 (the others at their defaults)")
    p.add_argument("--sampler", choices=SAMPLERS, default=None,
                   help="how designs are drawn within the bounds (default sobol; grid with --grid)")
    p.add_argument("--seed", type=seed_type, default=0, help="seed of the sampler (default 0), stored in the store")
    p.add_argument("--objectives", default="gfni,reach", help=OBJECTIVE_HELP + " (default gfni,reach)")
    engine_options(p)
    p.add_argument("--resume", action="store_true",
                   help="continue STORE: evaluate only the batches it does not hold finished (same model and settings)")
    overwrite_option(p)
    memory_option(p)
    p.add_argument("--json", action="store_true", help="print the summary as JSON")

    p = add("pareto", cmd_pareto, "multi-objective design of MODEL's [design] variables: NSGA-II (pymoo) "
            "evaluated on Dask; the front as a table and a plot")
    p.add_argument("model", help="a model with a [design.variables] table (e.g. B)")
    p.add_argument("--objectives", default="gfni,reach", help=OBJECTIVE_HELP + ", two or more (default gfni,reach)")
    p.add_argument("--out", default="redkin-pareto", help="directory for front.csv/.md/.png, pareto.json, evaluated.csv")
    p.add_argument("--population", type=count_type("--population", 100_000), default=40,
                   help="individuals per generation (default 40)")
    p.add_argument("--generations", type=count_type("--generations", 100_000), default=30,
                   help="NSGA-II generations (default 30)")
    p.add_argument("--seed", type=seed_type, default=0, help="seed of the start population and of NSGA-II (default 0)")
    p.add_argument("--no-initial", action="store_true",
                   help="do not inject the model's own design (its [design.variables] defaults) into the first population")
    engine_options(p)
    overwrite_option(p)
    memory_option(p)
    p.add_argument("--json", action="store_true", help="print the front as JSON")

    p = add("atlas", cmd_atlas, "PNGs of every objective over the design variables, the front, and an HTML page, "
            "from a sweep store")
    p.add_argument("store", metavar="STORE", help="a store written by redkin sweep")
    p.add_argument("--out", default="redkin-atlas", help="output directory (default redkin-atlas)")
    overwrite_option(p)
    memory_option(p)
    p.add_argument("--json", action="store_true", help="print the written files as JSON")
