"""``redkin optimize``: the GFNI-optimal design, over the variables of a model's [design] table or (no
MODEL) over the design vector lambda of the paper's RPU-UPR-2UPU family (Eq. 30)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ..errors import NoUsableDataError
from ..formatting import rounded
from ..outputs import atomic_directory, write_text
from .common import CLIError, command_name, emit, finite_or_none, fmt, out_dir, read_model, to_json, window_json, window_text, with_memory
from .options import add_command, count_type, json_option, overwrite_option, seed_option
from .values import parse_floats, parse_ranges

#: Generations of differential evolution for `redkin optimize MODEL --method global` unless --maxiter.
MODEL_GLOBAL_GENERATIONS = 30


def add_commands(sub) -> None:
    p = add_command(sub, "optimize", cmd_optimize, "GFNI-optimal design: the variables of MODEL's [design] table, or "
                    "(no MODEL) the design vector lambda of the RPU-UPR-2UPU family (Eq. 30)")
    p.add_argument("model", nargs="?", default=None, help="a model with a [design] table (default: the lambda family)")
    p.add_argument("--maxiter", type=count_type("--maxiter"), default=None,
                   help="Nelder-Mead iterations per restart (local: up to 6 restarts from the best point, so the "
                        f"evaluations exceed it) or generations (global; with MODEL default {MODEL_GLOBAL_GENERATIONS})")
    p.add_argument("--start", help="lambda0 (default 0.6,0.4,1.2,0.7)")
    p.add_argument("--bounds", help="lo:hi per lambda entry (default 0.5 and 1.5 x lambda0)")
    p.add_argument("--method", choices=["local", "global"], default="local",
                   help="local: Nelder-Mead from the start within the bounds; global: differential evolution with a "
                        "Nelder-Mead polish (default local)")
    seed_option(p, "random seed of the global optimiser and the flatness check, a whole number >= 0 (default 0)")
    p.add_argument("--out", default="redkin-optimize", help="directory for optimize.json and optimum.toml")
    overwrite_option(p)
    json_option(p)


def _progress(desc: str):
    """A progress bar on stderr (shown only on a terminal) and the optimiser's callback(k, best GFNI)."""
    from tqdm import tqdm

    bar = tqdm(desc=desc, unit="eval", disable=None, file=sys.stderr)
    return bar, lambda k, best: (bar.update(k), bar.set_postfix(gfni=f"{best:.5f}"))


def _write(args, out, model, header: str, payload: dict, res, reference=None) -> None:
    """optimum.toml, optimize.json and convergence.png into --out (all or nothing)."""
    from ..render import plots
    from ..io import save_model

    with atomic_directory(out, "--out", args.overwrite, command_name(args)) as tmp:
        save_model(model, tmp / "optimum.toml", header=header)
        write_text(tmp / "optimize.json", to_json(payload))
        plots.convergence({args.method: res}, tmp / "convergence.png", **({} if reference is None else {"reference": reference}))


def cmd_optimize(args) -> int:
    out = Path(out_dir(args))
    if args.model is not None:
        return _optimize_model(args, out)
    from ..design import LAMBDA0, LAMBDA_PAPER, DesignProblem, flatness, optimize_design

    lam0 = LAMBDA0 if args.start is None else parse_floats(args.start, "--start", 4, " (lambda)")
    if (lam0 <= 0).any():
        raise CLIError(f"--start: every lambda entry must be > 0, got {args.start!r}")
    lo, hi = parse_ranges(args.bounds, "--bounds", 4, "0.3:0.9,0.2:0.6,0.6:1.8,0.35:1.05") if args.bounds is not None else (None, None)
    if lo is not None and (lo <= 0).any():
        raise CLIError(f"--bounds: every lower bound must be > 0, got {args.bounds!r}")
    problem = DesignProblem(lambda0=lam0, lower=lo, upper=hi)
    bar, progress = _progress(f"optimize ({args.method})")
    with bar:
        res = optimize_design(problem, args.method, seed=args.seed, maxiter=args.maxiter, progress=progress,
                              **with_memory(optimize_design, args))
    if not np.isfinite(res.gfni):
        raise NoUsableDataError(f"no design with a finite GFNI was found ({res.evaluations} evaluations from "
                                f"lambda0 = {rounded(res.start, 4)}); nothing written")
    paper = problem.gfni(LAMBDA_PAPER)
    flat = flatness(problem, res.lam, seed=args.seed)
    payload = {
        "lambda": res.lam, "gfni": finite_or_none(res.gfni), "window": window_json(res.lower, res.upper),
        "ties": [window_json(a, b) for a, b in res.ties], "evaluations": res.evaluations, "seconds": res.seconds,
        "method": res.method, "seed": args.seed, "message": res.message, "start": res.start,
        "start_gfni": finite_or_none(res.start_gfni), "bounds": {"lower": problem.lower, "upper": problem.upper},
        "paper_lambda": LAMBDA_PAPER, "paper_lambda_gfni": finite_or_none(paper.value), "flatness": flat,
        "history": res.history, "model_file": str(out / "optimum.toml"),
    }
    _write(args, out, problem.model(res.lam, name="optimum"),
           f"GFNI-optimal design found by redkin optimize --method {args.method} (seed {args.seed})\nGFNI = {res.gfni:.6f}",
           payload, res, reference=paper.value)
    text = "\n".join([
        f"method     {res.method} (seed {args.seed}), {res.evaluations} GFNI evaluations in {res.seconds:.2f} s",
        f"start      lambda0 = {rounded(res.start, 4)}  GFNI {fmt(res.start_gfni, 5)}",
        f"optimum    lambda* = {rounded(res.lam, 4)}  GFNI {fmt(res.gfni, 5)}",
        "window     " + (window_text(problem.model(res.lam), res.lower, res.upper) if np.isfinite(res.gfni) else "none"),
        f"paper      lambda* = {LAMBDA_PAPER.tolist()}  GFNI (this code) {fmt(paper.value, 5)}",
        f"flatness   GFNI within +-{100 * flat['radius']:.0f} % of lambda*: {flat['min']:.5f} .. {flat['max']:.5f}",
        f"wrote      {out / 'optimize.json'}, {out / 'optimum.toml'}, {out / 'convergence.png'}",
    ])
    emit(args, payload, text)
    return 0


def _optimize_model(args, out) -> int:
    """`redkin optimize MODEL`: GFNI over the variables of the model's [design] table (issue #11)."""
    from ..design import derived_name, optimize_design
    from ..design import design_problem

    model = read_model(args.model)
    if args.start is not None or args.bounds is not None:
        raise CLIError("--start/--bounds: only for the lambda family (no MODEL); a model's start and bounds "
                       "are the default/lower/upper of its [design.variables]")
    if not model.design.get("variables"):
        raise CLIError(f"MODEL: {model.name!r} has no [design.variables] table: nothing to optimise "
                       "(docs/model-files.md, section [design])")
    problem = design_problem(model, max_memory=args.max_memory)
    maxiter = args.maxiter if args.maxiter is not None else (MODEL_GLOBAL_GENERATIONS if args.method == "global" else None)
    bar, progress = _progress(f"optimize {model.name} ({args.method})")
    with bar:
        res = optimize_design(problem, args.method, seed=args.seed, maxiter=maxiter, progress=progress)
    if not np.isfinite(res.gfni):
        raise NoUsableDataError(f"no design with a finite GFNI was found ({res.evaluations} evaluations); nothing written")
    optimum = problem.model(res.lam, name=derived_name(model.name, "-optimum"))  # valid whatever the name's length
    _, report = problem.evaluate(res.lam)
    active = problem.active_bounds(res.lam)
    binding = problem.active_constraints(res.lam)  # constraints a small step would break
    named = lambda x: {n: float(v) for n, v in zip(problem.names, x)}  # noqa: E731
    payload = {
        "model": model.name, "variables": named(res.lam), "gfni": finite_or_none(res.gfni),
        "window": window_json(res.lower, res.upper), "start": named(res.start),
        "start_gfni": finite_or_none(res.start_gfni), "active_bounds": active, "active_constraints": binding,
        "bounds": {"lower": named(problem.lower), "upper": named(problem.upper)},
        "constraints": problem.constraints, "constraint_values": report,
        "evaluations": res.evaluations, "seconds": res.seconds, "method": res.method,
        "seed": args.seed if res.method == "global" else None, "message": res.message,
        "history": res.history, "model_file": str(out / "optimum.toml"),
    }
    seed = f" (seed {args.seed})" if res.method == "global" else ""  # the local method draws nothing
    _write(args, out, optimum, f"GFNI-optimal design of {model.name} found by redkin optimize --method {args.method}"
                               f"{seed}\nGFNI = {res.gfni:.6f}", payload, res)
    values = lambda x: ", ".join(f"{n} = {v:.4g}" for n, v in zip(problem.names, x))  # noqa: E731
    limits = ", ".join(f"{k} >= {v:g}" if k.startswith("min") else f"{k} <= {v:g}" for k, v in problem.constraints.items())
    text = "\n".join([
        f"model      {model.name}: {len(problem.names)} design variables ({', '.join(problem.names)})",
        f"method     {res.method}{seed}, {res.evaluations} GFNI evaluations in {res.seconds:.2f} s",
        f"start      {values(res.start)}  GFNI {fmt(res.start_gfni, 5)}",
        f"optimum    {values(res.lam)}  GFNI {fmt(res.gfni, 5)}",
        "window     " + window_text(optimum, res.lower, res.upper),
        "active     " + ("; ".join(active + binding) if active or binding else "no bound or constraint active"),
        "constraints " + (f"{limits}: reachable fraction {report.get('reachable', float('nan')):.3f}"
                          + (f", travel {report['travel']:.4g}" if "travel" in report else "")
                          + (f", max LFNI {report['max_lfni']:.4g}" if "max_lfni" in report else "") if limits else "none"),
        f"wrote      {out / 'optimize.json'}, {out / 'optimum.toml'}, {out / 'convergence.png'}",
    ])
    emit(args, payload, text)
    return 0
