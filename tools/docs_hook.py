"""MkDocs hook (mkdocs.yml ``hooks:``): the pages that come from code, generated at build time.

Nothing generated here is committed: ``mkdocs build --strict`` (tests/test_docs.py, hence .ci/run)
writes every one of these pages afresh.

- ``tutorials/<stem>.md`` from each ``docs/tutorials/<stem>.py``: the script is run in a fresh
  temporary directory (a subprocess of this Python); the page shows its text cells (the comment
  lines after a ``# %%`` marker), its code cells, what each cell printed and the figures (PNG, SVG)
  each cell wrote, copied into the site. A script whose first lines say ``# requires: MODULE[, ...]``
  is skipped, with a visible note on its page, when a module is missing (set
  ``REDKIN_DOCS_REQUIRE_ALL=1`` to make that an error instead); a script that fails stops the build.
- ``gallery.md``: every library model (``redkin.io.shipped_models``) drawn at its nominal pose
  (``redkin.render.drawings``), with its source, DOF (screw check), actuators, GFNI and window, model file.
- ``cli.md``: ``--help`` of every command and subcommand of ``redkin.cli.build_parser``.
"""

from __future__ import annotations

import ast
import contextlib
import html
import importlib.util
import io
import json
import logging
import os
import re
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from mkdocs.exceptions import PluginError
from mkdocs.structure.files import File

log = logging.getLogger("mkdocs.hooks.redkin")

REQUIRE_ALL_ENV = "REDKIN_DOCS_REQUIRE_ALL"
#: Budget of all tutorials together [s of CPU time] (issue 14: every tutorial runs in CI, total <= 3 min);
#: a build over it fails, naming each tutorial's time. CPU time (user + system of the tutorial
#: processes and the workers they wait for), not wall time: a build on a loaded machine (other jobs
#: sharing the cores) took 204 s of wall time for ~80 s of CPU and must not fail for that.
TUTORIAL_BUDGET = 180.0
#: Wall-time cap of one tutorial [s] (a hung script stops the build instead of CI).
TUTORIAL_TIMEOUT = 170
FIGURE_SUFFIXES = (".png", ".svg")
CELL_MARK = re.compile(r"^# %%(.*)$")
NOQA = re.compile(r"\s+# noqa(: [A-Z0-9, ]+)?$")  # linters' marks, not for the reader
_SENTINEL = "\x1eredkin-docs-cell"


# ----------------------------------------------------------------------------- tutorials


@dataclass
class Cell:
    """One cell of a tutorial script: Markdown text, code, what it printed, files it wrote."""

    text: str
    code: str
    output: str = ""
    figures: list = field(default_factory=list)
    files: list = field(default_factory=list)


def requirements(source: str) -> list[str]:
    """Modules named on the script's ``# requires: a, b`` lines."""
    names = []
    for line in source.splitlines():
        m = re.match(r"#\s*requires:\s*(.+)$", line.strip())
        if m:
            names += [x.strip() for x in m.group(1).split(",") if x.strip()]
    return names


def missing_modules(names) -> list[str]:
    missing = []
    for name in names:
        try:
            found = importlib.util.find_spec(name) is not None
        except (ImportError, ValueError):
            found = False
        if not found:
            missing.append(name)
    return missing


def split_cells(source: str) -> tuple[str, list[Cell]]:
    """(title and intro Markdown from the module docstring, cells). A cell starts at ``# %%``; its
    leading comment lines are its Markdown text (``# `` stripped), the rest its code."""
    tree = ast.parse(source)
    doc = ast.get_docstring(tree) or ""
    lines = source.splitlines()
    start = 0
    if doc and tree.body and isinstance(tree.body[0], ast.Expr):
        start = tree.body[0].end_lineno
    chunks, current = [], []
    for line in lines[start:]:
        if CELL_MARK.match(line):
            chunks.append(current)
            current = []
        else:
            current.append(line)
    chunks.append(current)
    cells = []
    for k, chunk in enumerate(chunks):
        text = []
        if k > 0:  # the chunk before the first marker is code only (imports)
            while chunk and (chunk[0].startswith("# ") or chunk[0].strip() == "#"):
                text.append(chunk.pop(0)[2:])
        code = "\n".join(NOQA.sub("", line) for line in chunk if not re.match(r"#\s*requires:", line)).strip("\n")
        if text or code.strip():
            cells.append(Cell("\n".join(text).strip(), code))
    return doc, cells


def instrumented(cells: list[Cell]) -> str:
    """The script with a marker printed before each cell and at the end: the marker carries the
    files present in the working directory, so each cell's output and new files can be told apart."""
    prologue = (
        "import json as _j, os as _o, sys as _s\n"
        "def _redkin_docs_cell(k):\n"
        "    _s.stdout.flush()\n"
        "    files = sorted(_o.path.relpath(_o.path.join(d, f)) for d, _, fs in _o.walk('.') for f in fs)\n"
        f"    print({_SENTINEL!r}, k, _j.dumps(files), flush=True)\n"
    )
    body = []
    for k, cell in enumerate(cells):
        body.append(f"_redkin_docs_cell({k})\n{cell.code}\n")
    body.append(f"_redkin_docs_cell({len(cells)})\n")
    return prologue + "\n".join(body)


def run_tutorial(script: Path, workdir: Path) -> tuple[str, list[Cell], float]:
    """Run ``script`` in ``workdir``; (intro, cells with their outputs and new files, seconds)."""
    doc, cells = split_cells(script.read_text())
    runner = workdir / f"_{script.stem}_instrumented.py"
    runner.write_text(instrumented(cells))
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONUNBUFFERED="1", NO_MKDOCS_2_WARNING="1")
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, runner.name], cwd=workdir, env=env, capture_output=True,
                              text=True, timeout=TUTORIAL_TIMEOUT, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        raise PluginError(f"tutorial {script.name} did not finish in {TUTORIAL_TIMEOUT} s") from None
    seconds = time.perf_counter() - t0
    runner.unlink()
    if proc.returncode != 0:
        tail = "\n".join((proc.stderr or proc.stdout).strip().splitlines()[-25:])
        raise PluginError(f"tutorial {script.name} failed (exit {proc.returncode}):\n{tail}")
    parts = proc.stdout.split(_SENTINEL + " ")
    seen = None
    for part in parts[1:]:
        head, _, rest = part.partition("\n")
        k_text, _, listing = head.partition(" ")
        k = int(k_text)
        present = [f for f in json.loads(listing) if not f.startswith(f"_{script.stem}_instrumented")
                   and not any(part.startswith(".") or part == "__pycache__" for part in Path(f).parts)]  # bookkeeping
        if seen is not None and k > 0:
            new = [f for f in present if f not in seen]
            cells[k - 1].figures = [f for f in new if f.endswith(FIGURE_SUFFIXES)]
            cells[k - 1].files = [f for f in new if not f.endswith(FIGURE_SUFFIXES)]
        seen = set(present)
        if k < len(cells):
            cells[k].output = rest.rstrip("\n")
    return doc, cells, seconds


def fence(text: str, lang: str = "") -> str:
    ticks = "````" if "```" in text else "```"
    return f"{ticks}{lang}\n{text}\n{ticks}\n"


def tutorial_page(script: Path, doc: str, cells: list[Cell], note: str = "") -> str:
    """The Markdown page of a tutorial: intro, then per cell its text, code, output and figures."""
    title, _, intro = doc.partition("\n")
    out = [f"# {title.strip() or script.stem}\n", intro.strip() + "\n" if intro.strip() else ""]
    out.append(f"The script: [`{script.name}`]({script.name}) (run it with `python {script.name}` in an "
               "empty directory). The outputs and figures below are the ones it produced when this site was built.\n")
    if note:
        out.append(note + "\n")
    for cell in cells:
        if cell.text:
            out.append(cell.text + "\n")
        if cell.code.strip():
            out.append(fence(cell.code, "python"))
        if cell.output.strip():
            out.append('<div class="redkin-output" markdown>\n\n' + fence(cell.output, "text") + "\n</div>\n")
        if cell.files:
            out.append("Files written: " + ", ".join(f"`{f}`" for f in cell.files) + ".\n")
        for fig in cell.figures:
            out.append(f"![{fig}]({script.stem}/{fig})\n")
    return "\n".join(out)


def build_tutorials(config, files) -> None:
    docs = Path(config["docs_dir"])
    scripts = sorted((docs / "tutorials").glob("[0-9]*.py"))
    total, times, cpu = 0.0, {}, {}
    for script in scripts:
        source = script.read_text()
        missing = missing_modules(requirements(source))
        if missing:
            if os.environ.get(REQUIRE_ALL_ENV, "") not in ("", "0"):
                raise PluginError(f"tutorial {script.name} needs {', '.join(missing)}, not importable here ({REQUIRE_ALL_ENV} is set)")
            doc, cells = split_cells(source)
            note = ('!!! warning "Not run in this build"\n    This tutorial needs '
                    + ", ".join(f"`{m}`" for m in missing)
                    + ", which this build could not import, so the code below is shown without its output.")
            log.info("tutorial %s skipped: %s not importable", script.name, ", ".join(missing))
            page = tutorial_page(script, doc, cells, note)
        else:
            with tempfile.TemporaryDirectory(prefix=f"redkin-docs-{script.stem}-") as tmp:
                cpu0 = _children_cpu()
                doc, cells, seconds = run_tutorial(script, Path(tmp))
                cpu[script.name] = _children_cpu() - cpu0
                total += seconds
                times[script.name] = seconds
                for cell in cells:
                    for fig in cell.figures:
                        files.append(File.generated(config, f"tutorials/{script.stem}/{fig}",
                                                    content=(Path(tmp) / fig).read_bytes()))
            note = f"<small>Ran in {seconds:.1f} s when the site was built.</small>"
            log.info("tutorial %s ran in %.1f s", script.name, seconds)
            page = tutorial_page(script, doc, cells, note)
        files.append(File.generated(config, f"tutorials/{script.stem}.md", content=page))
    log.info("tutorials: %d scripts, %.1f s (CPU %.1f s)", len(scripts), total, sum(cpu.values()))
    message = budget_error(times, cpu)
    if message:
        raise PluginError(message)


def _children_cpu() -> float:
    """User + system CPU time [s] of this process's finished (waited-for) child processes."""
    t = os.times()
    return t.children_user + t.children_system


def budget_error(wall: dict, cpu: dict, budget: float = TUTORIAL_BUDGET) -> str | None:
    """The build error when the tutorials' CPU time together exceeds ``budget`` [s], else None.
    wall, cpu : {script name: seconds}. Wall time alone never fails the build (a loaded machine)."""
    total = sum(cpu.values())
    if total <= budget:
        return None
    return (f"the tutorials took {total:.0f} s of CPU time together, over the budget of {budget:.0f} s: "
            + ", ".join(f"{name} {cpu[name]:.0f} s CPU ({wall.get(name, float('nan')):.0f} s wall)" for name in cpu))


# ----------------------------------------------------------------------------- gallery


def _fmt(values, digits: int = 3) -> str:
    return "[" + ", ".join(f"{float(v):.{digits}g}" for v in values) + "]"


def gallery_page(config, files) -> str:
    import matplotlib.pyplot as plt
    import numpy as np

    from redkin.render.drawings import draw_machine
    from redkin.io import load_model, model_to_toml, shipped_models
    from redkin.analysis.mobility import mobility
    from redkin.analysis.workspace import gfni

    names = shipped_models()
    out = ["# Model gallery\n",
           f"The {len(names)} models of redkin's library (`redkin models`, `redkin.io.shipped_models()`), each drawn "
           "at its nominal pose by `redkin draw` (actuated joints filled red, passive joints hollow, passive legs "
           "dashed). DOF is the screw check's at the nominal pose (`redkin info`); GFNI is Eq. (29) on the model's "
           "own workspace grid and window (`redkin gfni`), computed when this page was built. Load any of them with "
           "`redkin.load_model(NAME)` or give NAME to any command.\n",
           "| model | n | m | actuators | DOF | GFNI |", "|---|---|---|---|---|---|"]
    sections = []
    for name in names:
        model = load_model(name)
        mob = mobility(model)
        res, _ = gfni(model)
        value = f"{res.value:.4f}" if np.isfinite(res.value) else "+inf (no window fits the reachable space)"
        kinds = "".join(model.actuator_kinds)
        units = ", ".join(sorted(set(model.actuator_units)))
        anchor = re.sub(r"[^a-z0-9]+", "-", name.lower()).strip("-")
        out.append(f"| [{name}](#{anchor}) | {model.n} | {model.m} | {kinds} [{units}] | {mob.dof} | {value} |")
        fig = draw_machine(model)
        buf = io.BytesIO()
        try:
            fig.savefig(buf, format="png", dpi=80, bbox_inches="tight")
        finally:
            plt.close(fig)
        files.append(File.generated(config, f"gallery/{name}.png", content=buf.getvalue()))
        coords = ", ".join(model.parameterisation.coordinates)
        window = (f"{_fmt(res.lower)} to {_fmt(res.upper)}" if np.isfinite(res.value) else "none")
        legs = ", ".join(f"{leg.name} ({getattr(leg, 'label', '') or ''})".replace(" ()", "") for leg in model.legs)
        rows = [
            ("source", html.escape(model.source) or "-"),
            ("description", html.escape(model.description) or "-"),
            ("motion", f"{html.escape(model.motion_name)}; p = ({coords})"),
            ("DOF (screw check at the nominal pose)", f"{mob.dof} (n = {model.n})"),
            ("actuators", f"m = {model.m}: {kinds}, units {', '.join(model.actuator_units)}"),
            ("legs", html.escape(legs) + (f"; {len(model.passive_legs)} passive" if model.passive_legs else "")),
            ("nominal pose", _fmt(model.nominal_pose(), 4)),
            ("GFNI (Eq. 29)", f"{value}, window {window}"),
        ]
        toml = model_to_toml(model)
        sections.append(
            f"## {name} {{#{anchor}}}\n\n![{name} at its nominal pose](gallery/{name}.png)\n\n"
            "| | |\n|---|---|\n" + "\n".join(f"| {k} | {v} |" for k, v in rows) + "\n\n"
            f'??? note "Model file `{name}.toml`"\n\n' + "\n".join("    " + line for line in fence(toml, "toml").splitlines()) + "\n"
        )
    return "\n".join(out) + "\n\n" + "\n".join(sections)


# ----------------------------------------------------------------------------- CLI reference


def _subparsers(parser):
    import argparse

    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action.choices
    return {}


def cli_page() -> str:
    from redkin.cli import build_parser

    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "80"
    try:
        parser = build_parser()
        out = ["# Command-line reference\n",
               "Generated from redkin's argument parser (`redkin.cli.build_parser`) when this site was built: "
               "what `redkin COMMAND --help` prints. Exit status: 0 ok; 1 a check failed, a solve did not "
               "converge or no usable data; 2 bad input; 130 interrupted; 3 an internal error.\n",
               fence(parser.format_help().rstrip(), "text")]

        def walk(p, path):
            for name, sub in _subparsers(p).items():
                here = path + [name]
                out.append(f"## `{' '.join(here)}`\n")
                out.append(fence(sub.format_help().rstrip(), "text"))
                walk(sub, here)

        walk(parser, ["redkin"])
    finally:
        if old is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = old
    return "\n".join(out)


# ----------------------------------------------------------------------------- mkdocs events


def on_files(files, config):
    t0 = time.perf_counter()
    files.append(File.generated(config, "cli.md", content=cli_page()))
    with contextlib.redirect_stdout(io.StringIO()):
        files.append(File.generated(config, "gallery.md", content=gallery_page(config, files)))
    log.info("gallery and CLI reference generated in %.1f s", time.perf_counter() - t0)
    build_tutorials(config, files)
    return files
