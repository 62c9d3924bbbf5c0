"""Mutation testing of redkin's computing modules (issues 9 and 20, "Tests that can fail").

Run (from the repository root, one core, ~20-30 min for --sample 500 over the older modules):

    nice -n 10 python benchmarks/mutation.py --modules older --sample 500 --seed 1
    python benchmarks/mutation.py --list --modules newer    # the mutants, no run
    python benchmarks/mutation.py --modules indices,control --sample 80 --json out/mut.json
    python benchmarks/mutation.py --rerun out/mut.json       # only the survivors of an earlier run
    python benchmarks/mutation.py --modules kernels.small3 --only "small3.py:40:"   # chosen mutants

The blind sample over the newer modules (issue 20: chains/, kernels/, explore/, design, control,
io, the simulations; ``--modules newer``, 24 targets, ~8000 sites). Freeze the tests first, then pick
the seed (e.g. from the clock, ``date +%s``) so that nobody could have tuned tests to it, and
write it down with the result:

    SEED=$(date +%s); echo "seed $SEED"
    nice -n 10 python benchmarks/mutation.py --modules newer --sample 60 --seed $SEED --json out/mut-newer.json
    python benchmarks/mutation.py --rerun out/mut-newer.json   # after declaring equivalents

--sample 60 draws at least one mutant per target (stratified by site count: most come from the
big kernels/ and chains/ modules). Judge every survivor: a real gap gets a test, an equivalent
mutant gets a declaration with its reason (below); the score to report is killed / non-equivalent.
Measured on the shared 2-core machine (--modules chains.joints,kernels.lfni --sample 8 --seed 20:
9 mutants, 10.5 min): baseline 225 s (8 test files, every kernel compiled cold), then 45 s per
mutant on average: 12-90 s for a killed kernel mutant (its module recompiles), 50-130 s for a
kernel survivor (every test file), 14 s for a pure-Python survivor. The baseline of
``--modules newer`` runs the union of the 24 targets' test files (~30-40 min); budget ~2 h for 60.

What it does. Every target module (``TARGETS``: kinematics, forward, indices, workspace, the simulations,
control, the physics verdict, the model I/O, and the newer chains/, kernels/, explore/ modules
and design; ``GROUPS`` names the older and newer sets) is parsed, and each mutation site becomes
one mutant: an arithmetic operator swapped (+ -, * /, ** *), a comparison loosened or
flipped (< <=, > >=, == !=, is / is not, in / not in), and / or swapped, a unary - or
``not`` dropped, True / False swapped, an int n -> n + 1, a float x -> 2 x (a threshold
|x| < 1e-3 -> 1e4 x, 0.0 -> 1.0). Docstrings, strings, annotations and ``raise`` statements
(error messages) and decorators are not mutated. Each mutant is the whole module re-emitted with
``ast.unparse``, written into a private copy of ``src/`` that goes first on PYTHONPATH (the
working tree is never modified, so an interrupted run leaves nothing behind), and the
module's test files run with ``pytest -x -q`` under a timeout (a mutant that hangs counts
as killed, reported as a timeout). Test files: the fixed list in ``TARGETS`` plus every
other tests/test_*.py that imports the module (test_cli.py and test_reproduce.py only with
--with-cli: they are slow subprocess tests). The first file runs alone, the rest only if it
passes, so a mutant killed early costs one small collection. Each killed mutant takes ~2-4 s,
each survivor ~10-20 s on a loaded 2-core machine: --sample 250 takes ~15-25 min.

Numba kernels. A mutant of a module with ``njit`` kernels recompiles them. Every test run uses
the run's own NUMBA_CACHE_DIR inside the temporary copy (the user's caches never see a mutated
kernel; the baseline fills it cold), with REDKIN_BACKEND unset (the compiled path is the one
tested). Numba checks only the cached function's own source file (its mtime and size), so a
mutant of a module that kernels see (:func:`numba_dependents`: the module itself if it has
kernels, and every kernel module importing it, e.g. small3 -> fk_newton, fk_zbg, fk, lfni, lfni_zbg, motion) runs on
a private hard-linked copy of the run's cache without those modules' entries, discarded after;
the unmutated text is put back with its original stamp, so the baseline's kernels stay valid
for every other mutant. Such a mutant's timeout gets --compile-allowance (300 s) on top. The
timeout is --timeout-factor x the baseline, capped at --max-timeout (1800 s): with many targets
the baseline is the union of their test files, far more than one mutant runs.

Score = killed / (mutants run - equivalent). Equivalent mutants (no test can tell them from
the original: e.g. ``<`` vs ``<=`` on a value that is never equal) are declared by a human in
benchmarks/mutation_equivalent.toml, keyed by file, the stripped source line and the
mutation text, with a reason; the key survives line shifts from unrelated edits.

Before the mutants run, the unmutated (re-emitted) modules are run against their tests: a
target whose tests fail unmutated is reported and skipped, so that no mutant counts as
"killed" by a test that fails anyway.
"""

from __future__ import annotations

import argparse
import ast
import functools
import hashlib
import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    tomllib = None

ROOT = Path(__file__).resolve().parent.parent
SRC = ROOT / "src"
TESTS = ROOT / "tests"
EQUIVALENT_FILE = ROOT / "benchmarks" / "mutation_equivalent.toml"
SLOW_TESTS = ("test_cli.py", "test_reproduce.py")

#: target name -> (source file relative to the repository, import names that mark a test as
#: relevant, test files always run for it; the first is the primary file, run alone first: the
#: fastest file that exercises the module most directly).
TARGETS = {
    "kinematics": ("src/redkin/analysis/kinematics.py", ("redkin.analysis.kinematics",),
                   ("test_kinematics.py", "test_indices.py", "test_workspace.py", "test_simulation.py",
                    "test_mobility.py")),
    "forward": ("src/redkin/analysis/forward.py", ("redkin.analysis.forward",),
                ("test_kinematics.py", "test_solvers_reliability.py", "test_independent_kinematics.py", "test_simulation.py")),
    "indices": ("src/redkin/analysis/indices.py", ("redkin.analysis.indices",),
                ("test_indices.py", "test_workspace.py", "test_simulation.py", "test_design.py")),
    "workspace": ("src/redkin/analysis/workspace.py", ("redkin.analysis.workspace",),
                  ("test_workspace.py", "test_indices.py", "test_simulation.py", "test_design.py")),
    "joint_errors": ("src/redkin/analysis/joint_errors.py", ("redkin.analysis.joint_errors",),
                     ("test_simulation.py", "test_actuator_units.py", "test_independent_simulation.py")),
    "monte_carlo": ("src/redkin/analysis/monte_carlo.py", ("redkin.analysis.monte_carlo",),
                    ("test_simulation.py", "test_independent_simulation.py", "test_trajectories.py")),
    "trajectory": ("src/redkin/analysis/trajectory.py", ("redkin.analysis.trajectory",),
                   ("test_trajectories.py", "test_simulation.py", "test_independent_simulation.py")),
    "mode_comparison": ("src/redkin/analysis/mode_comparison.py", ("redkin.analysis.mode_comparison",),
                        ("test_indices_user.py", "test_actuator_units.py", "test_kernels_fk.py")),
    "control": ("src/redkin/analysis/control.py", ("redkin.analysis.control",),
                ("test_simulation.py", "test_control_schedule.py", "test_issue20_mutation_gaps.py")),
    "physics": ("src/redkin/physics/experiments.py", ("redkin.physics",), ("test_physics.py",)),
    "io.toml_read": ("src/redkin/io/toml_read.py", ("redkin.io",),
                     ("test_model_io.py", "test_model_io_reliability.py", "test_design_general.py", "test_issue20_mutation_gaps.py")),
    "io.toml_write": ("src/redkin/io/toml_write.py", ("redkin.io",), ("test_model_io.py", "test_model_io_reliability.py")),
    "io.bounds": ("src/redkin/io/bounds.py", ("redkin.io",), ("test_issue20_modelfiles.py", "test_model_io_reliability.py")),
    "io.trajectory_csv": ("src/redkin/io/trajectory_csv.py", ("redkin.io",), ("test_issue20_csv.py", "test_trajectories.py")),
    # ---- the newer modules (issue 20): chains/, kernels/, explore/, design
    "chains.joints": ("src/redkin/chains/joints.py", ("redkin.chains.joints",),
                      ("test_chains_joints.py", "test_issue20_mutation_gaps.py", "test_chains_recognise.py",
                       "test_chains_ik.py")),
    "chains.chain": ("src/redkin/chains/chain.py", ("redkin.chains.chain",),
                     ("test_chains_joints.py", "test_chains_recognise.py", "test_chains_ik.py", "test_chains_actuation.py")),
    "chains.ik": ("src/redkin/chains/ik.py", ("redkin.chains.ik",),
                  ("test_chains_ik.py", "test_chains_properties.py", "test_chains_gallery.py", "test_general_model.py")),
    "chains.motion": ("src/redkin/chains/motion.py", ("redkin.chains.motion",),
                      ("test_chains_motion.py", "test_chains_speed.py", "test_chains_gallery.py", "test_kernels_fk.py", "test_issue20_blind5_gaps.py")),
    "chains.closed_forms": ("src/redkin/chains/closed_forms.py", ("redkin.chains.closed_forms",),
                            ("test_chains_recognise.py", "test_chains_ik.py", "test_issue20_mutation_gaps.py",
                             "test_actuator_units.py", "test_chains_speed.py", "test_chains_motion.py")),
    "chains.actuation": ("src/redkin/chains/actuation.py", ("redkin.chains.actuation",),
                         ("test_chains_actuation.py", "test_general_model.py", "test_model_speed_paths.py")),
    "chains.mobility": ("src/redkin/chains/mobility.py", ("redkin.chains.mobility",),
                        ("test_chains_mobility.py", "test_mobility.py", "test_chains_gallery.py")),
    "chains.solve": ("src/redkin/chains/solve.py", ("redkin.chains.solve",),
                     ("test_chains_ik.py", "test_solvers_reliability.py", "test_chains_motion.py")),
    "kernels.lfni": ("src/redkin/kernels/lfni.py", ("redkin.kernels.lfni",),
                     ("test_kernels_lfni.py", "test_issue20_mutation_gaps.py", "test_indices.py", "test_workspace.py")),
    "kernels.lfni_zbg": ("src/redkin/kernels/lfni_zbg.py", ("redkin.kernels.lfni_zbg",),
                         ("test_kernels_lfni.py", "test_issue20_mutation_gaps.py", "test_workspace.py", "test_design.py")),
    "kernels.fk": ("src/redkin/kernels/fk.py", ("redkin.kernels.fk",),
                   ("test_kernels_fk.py", "test_kinematics.py", "test_simulation.py")),
    "kernels.fk_newton": ("src/redkin/kernels/fk_newton.py", ("redkin.kernels.fk_newton",),
                          ("test_kernels_fk.py", "test_issue20_mutation_gaps.py", "test_issue20_mutation_gaps3.py",
                           "test_issue20_mutation_gaps6.py", "test_kinematics.py", "test_simulation.py")),
    "kernels.fk_zbg": ("src/redkin/kernels/fk_zbg.py", ("redkin.kernels.fk_zbg",),
                       ("test_kernels_fk.py", "test_kinematics.py", "test_simulation.py")),
    "kernels.motion": ("src/redkin/kernels/motion.py", ("redkin.kernels.motion",),
                       ("test_kernels_fk.py", "test_chains_speed.py", "test_chains_motion.py")),
    "kernels.motion_prs3": ("src/redkin/kernels/motion_prs3.py", ("redkin.kernels.motion_prs3",),  # gaps4: tilted hinges (t_z != 0)
                            ("test_kernels_lfni_chain.py", "test_kernels_fk.py", "test_chains_motion.py",
                             "test_issue20_mutation_gaps4.py")),
    "kernels.rail_link": ("src/redkin/kernels/rail_link.py", ("redkin.kernels.rail_link",),
                          ("test_kernels_fk.py", "test_chains_speed.py", "test_chains_motion.py")),
    "kernels.lfni_chain": ("src/redkin/kernels/lfni_chain.py", ("redkin.kernels.lfni_chain",),
                           ("test_kernels_lfni_chain.py", "test_chain_design_form.py", "test_kernels_arm_parallelogram.py")),
    "kernels.crossing": ("src/redkin/kernels/crossing.py", ("redkin.kernels.crossing",),
                         ("test_issue22_crossing.py", "test_first_run.py")),
    "analysis.single_pose": ("src/redkin/analysis/single_pose.py", ("redkin.analysis.single_pose",),
                             ("test_single_pose.py",)),
    "kernels.gfni": ("src/redkin/kernels/gfni.py", ("redkin.kernels.gfni",), ("test_kernels_lfni.py", "test_workspace.py")),
    "kernels.gfni_compiled": ("src/redkin/kernels/gfni_compiled.py", ("redkin.kernels.gfni_compiled",),
                              ("test_kernels_lfni.py", "test_workspace.py")),
    "kernels.small3": ("src/redkin/kernels/small3.py", ("redkin.kernels.small3",),
                       ("test_kernels_lfni.py", "test_kernels_fk.py", "test_chains_speed.py")),
    "explore.store": ("src/redkin/explore/store.py", ("redkin.explore.store",), ("test_explore.py", "test_study.py")),
    "explore.sweep": ("src/redkin/explore/sweep.py", ("redkin.explore.sweep",), ("test_explore.py",)),
    "explore.objectives": ("src/redkin/explore/objectives.py", ("redkin.explore.objectives",), ("test_explore.py",)),
    "explore.batched": ("src/redkin/explore/batched.py", ("redkin.explore.batched",), ("test_issue23_sweep_engine.py", "test_explore.py")),
    "design.evaluators": ("src/redkin/design/evaluators.py", ("redkin.design.evaluators",),
                          ("test_explore.py", "test_issue20_blind_gaps2.py", "test_chain_design_form.py", "test_design_batched.py")),
    "explore.samplers": ("src/redkin/explore/samplers.py", ("redkin.explore.samplers",), ("test_explore.py",)),
    "design": ("src/redkin/design/problem.py", ("redkin.design",),
               ("test_design.py", "test_design_general.py", "test_design_rotate.py", "test_issue20_mutation_gaps.py")),
    "design.variables": ("src/redkin/design/variables.py", ("redkin.design",),
                         ("test_design_variables.py", "test_design_rotate.py", "test_design_general.py", "test_explore.py")),
}

#: --modules shortcuts: the modules of issue 9 and the newer ones of issue 20 (with control, io and the simulations).
GROUPS = {
    "all": tuple(TARGETS),
    "older": ("kinematics", "forward", "indices", "workspace", "joint_errors", "monte_carlo", "trajectory", "mode_comparison", "control", "physics",
              "io.toml_read", "io.toml_write", "io.bounds", "io.trajectory_csv"),
    "newer": tuple(t for t in TARGETS if "." in t) + ("design", "control", "joint_errors", "monte_carlo", "trajectory", "mode_comparison"),
}

BINOP = {ast.Add: ast.Sub, ast.Sub: ast.Add, ast.Mult: ast.Div, ast.Div: ast.Mult, ast.FloorDiv: ast.Div,
         ast.Pow: ast.Mult, ast.Mod: ast.FloorDiv, ast.BitAnd: ast.BitOr, ast.BitOr: ast.BitAnd}
CMPOP = {ast.Lt: ast.LtE, ast.LtE: ast.Lt, ast.Gt: ast.GtE, ast.GtE: ast.Gt, ast.Eq: ast.NotEq,
         ast.NotEq: ast.Eq, ast.Is: ast.IsNot, ast.IsNot: ast.Is, ast.In: ast.NotIn, ast.NotIn: ast.In}
SYMBOL = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.FloorDiv: "//", ast.Pow: "**",
          ast.Mod: "%", ast.BitAnd: "&", ast.BitOr: "|", ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">",
          ast.GtE: ">=", ast.Eq: "==", ast.NotEq: "!=", ast.Is: "is", ast.IsNot: "is not", ast.In: "in",
          ast.NotIn: "not in", ast.And: "and", ast.Or: "or", ast.USub: "-", ast.Not: "not ", ast.Invert: "~"}


@dataclass
class Mutant:
    target: str
    file: str
    index: int  # site number in the file (stable for one version of the file)
    line: int
    code: str  # the stripped original source line
    mutation: str  # e.g. "'<' -> '<='"
    occurrence: int = 0  # how many earlier sites on the same line carry the same mutation text
    status: str = "pending"  # killed | survived | timeout | equivalent | error
    seconds: float = 0.0
    reason: str = ""


def _mutated_constant(value):
    """The replacement of a constant, or None to leave it alone."""
    if isinstance(value, bool):
        return not value
    if isinstance(value, int):
        return value + 1
    if isinstance(value, float):
        if value == 0.0:
            return 1.0
        return value * 1e4 if abs(value) < 1e-3 else value * 2.0
    return None


class Sites(ast.NodeTransformer):
    """Walks a module in a fixed order; numbers every mutation site; applies site ``apply``.

    With apply = None it only collects (line, description) of every site.
    """

    def __init__(self, apply: int | None = None):
        self.apply = apply
        self.count = 0
        self.found: list[tuple[int, str]] = []

    def _site(self, node, description) -> bool:
        """Register a site; True when it is the one to apply."""
        k = self.count
        self.count += 1
        self.found.append((getattr(node, "lineno", 0), description))
        return k == self.apply

    # ---- what is never mutated
    def visit_Raise(self, node):  # error messages and their formatting
        return node

    def visit_JoinedStr(self, node):
        return node

    def visit_Expr(self, node):  # docstrings and bare strings
        if isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
            return node
        return self.generic_visit(node)

    def visit_FunctionDef(self, node):  # decorators and annotations are not mutated
        args = node.args
        args.defaults = [self.visit(d) for d in args.defaults]
        args.kw_defaults = [self.visit(d) if d is not None else None for d in args.kw_defaults]
        node.body = [self.visit(s) for s in node.body]
        return node  # annotations (args, returns) are not visited

    visit_AsyncFunctionDef = visit_FunctionDef

    def visit_AnnAssign(self, node):
        if node.value is not None:
            node.value = self.visit(node.value)
        return node

    def visit_ClassDef(self, node):  # e.g. @dataclass(frozen=True): not a behaviour the tests could see
        node.body = [self.visit(s) for s in node.body]
        return node

    # ---- the mutations
    def visit_BinOp(self, node):
        self.generic_visit(node)
        new = BINOP.get(type(node.op))
        if new is not None and self._site(node, f"'{SYMBOL[type(node.op)]}' -> '{SYMBOL[new]}'"):
            node.op = new()
        return node

    def visit_AugAssign(self, node):
        self.generic_visit(node)
        new = BINOP.get(type(node.op))
        if new is not None and self._site(node, f"'{SYMBOL[type(node.op)]}=' -> '{SYMBOL[new]}='"):
            node.op = new()
        return node

    def visit_Compare(self, node):
        self.generic_visit(node)
        for k, op in enumerate(node.ops):
            new = CMPOP.get(type(op))
            if new is not None and self._site(node, f"'{SYMBOL[type(op)]}' -> '{SYMBOL[new]}'"):
                node.ops[k] = new()
        return node

    def visit_BoolOp(self, node):
        self.generic_visit(node)
        new = ast.Or if isinstance(node.op, ast.And) else ast.And
        if self._site(node, f"'{SYMBOL[type(node.op)]}' -> '{SYMBOL[new]}'"):
            node.op = new()
        return node

    def visit_UnaryOp(self, node):
        self.generic_visit(node)
        if isinstance(node.op, (ast.USub, ast.Not, ast.Invert)):
            if self._site(node, f"drop unary '{SYMBOL[type(node.op)].strip()}'"):
                return node.operand
        return node

    def visit_Constant(self, node):
        new = _mutated_constant(node.value)
        if new is not None and self._site(node, f"{node.value!r} -> {new!r}"):
            return ast.copy_location(ast.Constant(new), node)
        return node


def enumerate_mutants(target: str, relpath: str) -> list[Mutant]:
    text = (ROOT / relpath).read_text()
    lines = text.splitlines()
    walker = Sites()
    walker.visit(ast.parse(text))
    out, seen = [], {}
    for k, (line, desc) in enumerate(walker.found):
        code = lines[line - 1].strip() if 0 < line <= len(lines) else ""
        key = (code, desc)
        out.append(Mutant(target, relpath, k, line, code, desc, seen.get(key, 0)))
        seen[key] = seen.get(key, 0) + 1
    return out


def mutant_source(relpath: str, index: int | None) -> str:
    """The module re-emitted with site ``index`` mutated (None: unmutated)."""
    tree = ast.parse((ROOT / relpath).read_text())
    walker = Sites(apply=index)
    tree = walker.visit(tree)
    ast.fix_missing_locations(tree)
    return ast.unparse(tree) + "\n"


def load_equivalent(path: Path) -> list[dict]:
    if not path.exists():
        return []
    if tomllib is None:
        print(f"warning: Python < 3.11, {path.name} ignored", file=sys.stderr)
        return []
    with open(path, "rb") as fh:
        data = tomllib.load(fh)
    return list(data.get("equivalent", []))


def equivalent_reason(m: Mutant, table: list[dict]) -> str | None:
    for e in table:
        if (e.get("file") == m.file and e.get("code", "").strip() == m.code and e.get("mutation") == m.mutation
                and e.get("occurrence", m.occurrence) == m.occurrence):
            return e.get("reason", "declared equivalent")
    return None


def test_files(target: str, with_cli: bool) -> list[str]:
    _, names, fixed = TARGETS[target]
    files = [f for f in fixed if (TESTS / f).exists()]
    pattern = re.compile("|".join(re.escape(n) + r"\b" for n in names) + r"|from redkin(\.\w+)* import")
    for path in sorted(TESTS.glob("test_*.py")):
        if path.name in files or (path.name in SLOW_TESTS and not with_cli):
            continue
        text = path.read_text(errors="replace")
        parent, _, mod = names[0].rpartition(".")
        if pattern.search(text) and (names[0] in text or re.search(rf"from {re.escape(parent)} import [^\n]*\b{mod}\b", text)):
            files.append(path.name)
    return files


def run_pytest(files: list[str], pythonpath: str, timeout: float, numba_cache: str | None = None,
               log: Path | None = None) -> tuple[str, float]:
    """'passed' | 'failed' | 'timeout', and the wall time, of ``pytest -x -q files``.

    log : a file for pytest's output (the baseline's, to name a test that fails unmutated); else none.

    numba_cache : the run's private NUMBA_CACHE_DIR (never the user's: mutated kernels compile
    there). The default numba backend is forced (a REDKIN_BACKEND=numpy of the caller would hide
    every kernel mutant)."""
    env = dict(os.environ, PYTHONPATH=pythonpath + os.pathsep + os.environ.get("PYTHONPATH", ""),
               PYTHONDONTWRITEBYTECODE="1", MPLBACKEND="Agg")
    env.pop("REDKIN_BACKEND", None)
    if numba_cache is not None:
        env["NUMBA_CACHE_DIR"] = numba_cache
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "--no-header",
           "-o", "addopts=", *[str(TESTS / f) for f in files]]
    t0 = time.perf_counter()
    out = open(log, "w") if log is not None else subprocess.DEVNULL
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        rc = proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        _kill_group(proc)  # the whole group: pytest and anything it started
        return "timeout", time.perf_counter() - t0
    except BaseException:  # interrupted: take the child down with us
        _kill_group(proc)
        raise
    finally:
        if log is not None:
            out.close()
    return ("passed" if rc == 0 else "failed"), time.perf_counter() - t0


def _kill_group(proc) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:  # already gone
        pass
    proc.wait()


def run_staged(files: list[str], pythonpath: str, timeout: float, numba_cache: str | None = None) -> tuple[str, float]:
    """The first (primary) test file alone, then the others together only if it passed: a mutant
    that the primary file kills costs one small collection instead of all of them (both stages
    share ``numba_cache``: a mutated kernel compiles once per mutant)."""
    stages = [files[:1], files[1:]] if len(files) > 1 else [files]
    total = 0.0
    for stage in stages:
        status, seconds = run_pytest(stage, pythonpath, max(1.0, timeout - total), numba_cache)
        total += seconds
        if status != "passed":
            return status, total
    return "passed", total


# ---------------------------------------------------------------- numba kernels under mutation


@functools.lru_cache(maxsize=None)
def is_numba_module(relpath: str) -> bool:
    """A module with compiled kernels (``njit``): its mutants recompile, and numba's on-disk cache
    must not hand a test a kernel compiled from another version of the source."""
    return "njit" in (ROOT / relpath).read_text()


@functools.lru_cache(maxsize=None)
def numba_dependents(relpath: str) -> tuple[str, ...]:
    """The numba modules whose cached kernels may hold ``relpath``'s code: itself if it is one, and
    every numba module of src/ importing it, transitively ([] for a module no kernel sees). Numba's
    cache checks only the source file of the cached function itself: a kernel calling
    ``small3.adjugate3`` (or reading a constant of another module: frozen at compile time) keeps
    the old code when only small3.py changes, so those entries must go with it."""
    imports: dict[str, set[str]] = {}
    for path in SRC.rglob("*.py"):
        rel = path.relative_to(ROOT).as_posix()
        if not is_numba_module(rel):
            continue
        package = path.relative_to(SRC).with_suffix("").parts[:-1]
        found = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.ImportFrom) or not (node.level or (node.module or "").startswith("redkin")):
                continue
            base = list(package[: len(package) - node.level + 1]) if node.level else []
            parts = base + (node.module.split(".") if node.module else [])
            found.add("src/" + "/".join(parts) + ".py")
            found.update("src/" + "/".join(parts + [a.name]) + ".py" for a in node.names)  # from . import small3
        imports[rel] = found
    out, todo = ({relpath} if relpath in imports else set()), [relpath]
    while todo:
        done = todo.pop()
        for rel, found in imports.items():
            if done in found and rel not in out:
                out.add(rel)
                todo.append(rel)
    return tuple(sorted(out))


def drop_cache_entries(cache: Path, tmp: str, relpaths) -> int:
    """Delete the numba cache entries (index .nbi and data .nbc) of the shadow copies of ``relpaths``
    anywhere under ``cache`` (also the study workers' sub-caches): numba keeps them in a directory
    '<source dir name>_<sha1 of the source dir>' as '<module>.<function>-<line>.pyXY.nb[ic]'
    (numba.core.caching._CacheLocator.get_suitable_cache_subpath). Returns the count removed."""
    removed = 0
    for rel in relpaths:
        source_dir = os.path.dirname(os.path.abspath(Path(tmp) / rel))
        subdir = f"{os.path.basename(source_dir)}_{hashlib.sha1(source_dir.encode()).hexdigest()}"
        stem = Path(rel).stem + "."
        for d in cache.rglob(subdir):
            for f in d.iterdir():
                if f.name.startswith(stem):
                    f.unlink()
                    removed += 1
    return removed


def mutant_cache(cache: Path, tmp: str, relpath: str) -> Path:
    """A private cache for one mutant of a module kernels see (:func:`numba_dependents`): the run's
    cache hard-linked (numba replaces files atomically, never writes into one, so the run's cache
    is never touched) without the entries of the mutated module and of the numba modules that
    import it."""
    mine = Path(tmp) / "numba-cache-mutant"
    shutil.rmtree(mine, ignore_errors=True)
    if cache.exists():
        shutil.copytree(cache, mine, copy_function=os.link)
    else:
        mine.mkdir()
    drop_cache_entries(mine, tmp, numba_dependents(relpath))
    return mine


def stratified_sample(mutants: list[Mutant], n: int, seed: int) -> list[Mutant]:
    """n mutants, shared among the targets in proportion to their counts (at least one each)."""
    if n >= len(mutants):
        return mutants
    rng = random.Random(seed)
    by = {}
    for m in mutants:
        by.setdefault(m.target, []).append(m)
    total = len(mutants)
    out = []
    for target, ms in by.items():
        k = max(1, round(n * len(ms) / total))
        out += rng.sample(ms, min(k, len(ms)))
    return sorted(out, key=lambda m: (list(TARGETS).index(m.target), m.index))


def summarise(mutants: list[Mutant]) -> dict:
    rows = {}
    for m in mutants:
        r = rows.setdefault(m.target, dict(killed=0, timeout=0, survived=0, equivalent=0, error=0))
        r[m.status] = r.get(m.status, 0) + 1
    total = dict(killed=0, timeout=0, survived=0, equivalent=0, error=0)
    for r in rows.values():
        for k in total:
            total[k] += r.get(k, 0)
    for r in list(rows.values()) + [total]:
        caught = r["killed"] + r["timeout"]
        scored = caught + r["survived"]
        r["score"] = caught / scored if scored else float("nan")
    rows["overall"] = total
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--modules", default="all",
                    help=f"comma-separated targets or groups ({', '.join(GROUPS)}; default all): {','.join(TARGETS)}")
    ap.add_argument("--sample", type=int, default=0, help="run N mutants (stratified by module; 0: all)")
    ap.add_argument("--seed", type=int, default=1, help="seed of the sample")
    ap.add_argument("--timeout-factor", type=float, default=5.0, help="per-mutant timeout = factor x baseline (min 20 s)")
    ap.add_argument("--max-timeout", type=float, default=1800.0,
                    help="cap of factor x baseline (the baseline is the union of every target's test files)")
    ap.add_argument("--baseline-timeout", type=float, default=3600.0, help="timeout of the baseline run [s]")
    ap.add_argument("--compile-allowance", type=float, default=300.0,
                    help="seconds added to the timeout of a mutant of a numba module (its kernels recompile)")
    ap.add_argument("--with-cli", action="store_true", help="also run test_cli.py / test_reproduce.py where they import the module")
    ap.add_argument("--rerun", type=Path, help="run only the mutants that survived in this earlier --json result")
    ap.add_argument("--only", action="append", default=[], metavar="TEXT",
                    help="only the mutants whose 'file:line: mutation | code' contains TEXT (repeatable: any)")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--json", type=Path, help="write every mutant's result to this file")
    ap.add_argument("--equivalent", type=Path, default=EQUIVALENT_FILE, help="equivalent-mutant declarations (TOML)")
    args = ap.parse_args(argv)

    targets = list(dict.fromkeys(x for t in args.modules.split(",") if t.strip() for x in GROUPS.get(t.strip(), (t.strip(),))))
    unknown = [t for t in targets if t not in TARGETS]
    if unknown:
        ap.error(f"--modules: unknown {unknown}; expected some of {list(TARGETS)}")
    if args.sample < 0:
        ap.error("--sample: expected N >= 0")
    mutants = [m for t in targets for m in enumerate_mutants(t, TARGETS[t][0])]
    table = load_equivalent(args.equivalent)
    for e in table:  # a stale declaration (its line was edited) is reported, never applied silently
        if not any(equivalent_reason(m, [e]) for m in mutants if m.file == e.get("file")):
            if any(TARGETS[t][0] == e.get("file") for t in targets):
                print(f"note: equivalent declaration matches no mutant: {e.get('file')}: {e.get('mutation')} | {e.get('code')}")
    print(f"{len(mutants)} mutation sites in {len(targets)} modules", flush=True)
    chosen = stratified_sample(mutants, args.sample, args.seed) if args.sample else mutants
    if args.rerun:  # keyed like the equivalence table, so that unrelated line shifts do not matter
        earlier = json.loads(args.rerun.read_text())["mutants"]
        keep = {(m["file"], m["code"], m["mutation"], m["occurrence"]) for m in earlier if m["status"] == "survived"}
        chosen = [m for m in mutants if (m.file, m.code, m.mutation, m.occurrence) in keep]
        print(f"rerunning the {len(chosen)} survivors of {args.rerun}", flush=True)
    if args.only:
        chosen = [m for m in chosen if any(t in f"{m.file}:{m.line}: {m.mutation} | {m.code}" for t in args.only)]
    if args.list:
        for m in chosen:
            occ = f" #{m.occurrence}" if m.occurrence else ""
            eq = " [equivalent]" if equivalent_reason(m, table) else ""
            print(f"{m.file}:{m.line}: {m.mutation + occ:24s} {m.code}{eq}")
        return 0

    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="redkin-mut-") as tmp:
        shadow = Path(tmp) / "src"
        shutil.copytree(SRC, shadow, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "MUJOCO_LOG.TXT"))
        cache = Path(tmp) / "numba-cache"  # the run's own: the user's caches never see a mutated kernel
        cache.mkdir()
        files = {t: test_files(t, args.with_cli) for t in targets}
        # baseline, one run: every target re-emitted unmutated, the union of their test files
        union = sorted({f for t in targets for f in files[t]}, key=lambda f: min(files[t].index(f) for t in targets if f in files[t]))
        # the re-emitted modules stay in the copy between mutants, restored with the same stamp
        # (mtime, size: numba's cache check), so the kernels the baseline compiled stay valid
        unmutated = {}
        for t in targets:
            path = Path(tmp) / TARGETS[t][0]
            path.write_text(mutant_source(TARGETS[t][0], None))
            unmutated[TARGETS[t][0]] = (path.read_text(), path.stat().st_mtime_ns)
        baseline_log = Path(tmp) / "baseline.log"
        status, seconds = run_pytest(union, str(shadow), timeout=args.baseline_timeout, numba_cache=str(cache),
                                     log=baseline_log)
        print(f"baseline (unmutated, re-emitted; numba kernels compiled cold): {status}, {seconds:.1f} s", flush=True)
        for t in targets:
            print(f"  {t:11s} tests: {' '.join(files[t])}", flush=True)
        if status != "passed":
            print("  !! the tests fail without any mutation: fix them first (no mutant could count as killed)")
            for line in baseline_log.read_text(errors="replace").splitlines():
                if line.startswith(("FAILED", "ERROR")):
                    print("    " + line)
            return 1
        base = min(args.max_timeout, max(20.0, args.timeout_factor * seconds))
        timeout = {t: base + (args.compile_allowance if numba_dependents(TARGETS[t][0]) else 0.0) for t in targets}
        skip = set()
        try:
            run_mutants(chosen, table, skip, files, timeout, tmp, shadow, cache, unmutated)
        except KeyboardInterrupt:
            print("interrupted: the summary covers the mutants run so far", flush=True)
    elapsed = time.perf_counter() - t_start
    done = [m for m in chosen if m.status != "pending"]
    if args.rerun:  # the score of the whole earlier sample: its caught mutants plus this rerun
        rerun_keys = {(m.file, m.code, m.mutation, m.occurrence) for m in done}
        earlier = [Mutant(**d) for d in json.loads(args.rerun.read_text())["mutants"]]
        done = [m for m in earlier if (m.file, m.code, m.mutation, m.occurrence) not in rerun_keys] + done
        print(f"combined with the {len(done) - len(rerun_keys)} other mutants of {args.rerun}")
    report(done, elapsed, args)
    return 0


def run_mutants(chosen, table, skip, files, timeout, tmp, shadow, cache, unmutated) -> None:
    """Each mutant written into the copy, its target's tests run, the unmutated text put back with
    its stamp. A mutant of a numba module runs on a private copy of the cache without the entries
    it invalidates (:func:`mutant_cache`); any other mutant on the run's cache."""
    for k, m in enumerate(chosen, 1):
        reason = equivalent_reason(m, table)
        if m.target in skip:
            m.status = "error"
            m.reason = "tests fail unmutated"
            continue
        relpath = m.file
        path = Path(tmp) / relpath
        text, stamp = unmutated[relpath]
        numba_cache = mutant_cache(cache, tmp, relpath) if numba_dependents(relpath) else cache
        path.write_text(mutant_source(relpath, m.index))
        try:
            status, m.seconds = run_staged(files[m.target], str(shadow), timeout[m.target], str(numba_cache))
        finally:
            path.write_text(text)
            os.utime(path, ns=(stamp, stamp))
            if numba_cache != cache:
                shutil.rmtree(numba_cache, ignore_errors=True)
        m.status = {"failed": "killed", "timeout": "timeout", "passed": "survived"}[status]
        if m.status == "survived" and reason is not None:
            m.status, m.reason = "equivalent", reason
        mark = {"killed": ".", "timeout": "T", "survived": "S", "equivalent": "e"}[m.status]
        print(f"[{k:4d}/{len(chosen)}] {mark} {m.file}:{m.line}: {m.mutation}", flush=True)


def report(chosen, elapsed, args) -> None:
    rows = summarise(chosen)
    print(f"\nmutation score (killed incl. timeouts / non-equivalent), {len(chosen)} mutants, {elapsed / 60:.1f} min")
    print(f"{'module':12s} {'killed':>6s} {'timeout':>7s} {'survived':>8s} {'equiv':>5s} {'score':>7s}")
    for name, r in rows.items():
        print(f"{name:12s} {r['killed']:6d} {r['timeout']:7d} {r['survived']:8d} {r['equivalent']:5d} {100 * r['score']:6.1f}%")
    surv = [m for m in chosen if m.status == "survived"]
    if surv:
        print("\nsurvivors (declare equivalent ones in benchmarks/mutation_equivalent.toml):")
        for m in surv:
            occ = f" (occurrence {m.occurrence})" if m.occurrence else ""
            print(f"  {m.file}:{m.line}: {m.mutation}{occ}   | {m.code}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"summary": rows, "minutes": elapsed / 60, "seed": args.seed,
                                         "sample": args.sample, "mutants": [asdict(m) for m in chosen]}, indent=1))


def _terminate(signum, frame):  # kill / SIGTERM: unwind like Ctrl-C so the temporary copy is removed
    raise KeyboardInterrupt


if __name__ == "__main__":
    signal.signal(signal.SIGTERM, _terminate)
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        sys.exit(130)
