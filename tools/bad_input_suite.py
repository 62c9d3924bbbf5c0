"""Run the command line the way a careless (or hostile) user would, and classify every outcome.

    python tools/bad_input_suite.py [--jobs 2] [--timeout 60] [--filter TEXT] [--surface TEXT]
                                    [--src DIR] [--report FILE] [--list]

The redkin under test is the one ``python -m redkin.cli`` imports with this environment: set PYTHONPATH
(e.g. ``PYTHONPATH=/work/wt/base/src``) or pass ``--src DIR`` (prepended to PYTHONPATH); the first line
printed names it. Each case is one ``redkin ...`` invocation in a fresh temporary directory (inside one
directory of this script's, removed at the end; TMPDIR and Dask's scratch space point into it), in a
session of its own, with a timeout of its own, and the outcome it deserves: ``error`` (bad input: exit 2,
exactly one line on stderr), ``fail`` (ran, but nothing usable or not converged: exit 1), ``ok`` (exit 0),
``flag`` (exit 0 or 1, and stdout -- or stderr, or both, as the case says -- must match a pattern such as
"unreachable"); ``a|b`` accepts either. An outcome is classified as one of

    as-expected | traceback | internal-error (exit 3, or a Python exception named in a study step) |
    wrong-exit | multi-line-error | unclear-error (np.float64(...), a temp name, no row for a CSV row) |
    hang (timeout: the whole process group is killed) | over-memory (RSS of the group over 2 GB: killed) |
    crash (killed by a signal) | orphan (a process of the run outlived it by 5 s) | file-lost |
    link-replaced (an --out symlink replaced instead of written through) | missing-flag |
    unescaped (raw markup from a model file in an HTML page) | corrupted (a store or atlas page that
    holds, or counts as ok, a design without its values) | wrong-result (fk: another pose or other legs) |
    missing-output | setup-failed | check-failed

and the script prints the cases that did not behave, the counts per surface and per class, and exits 1
when any case misbehaves. The surfaces: 'basic' (the original 337 cases over the basic commands) and
those of issue 20 (model files with chains, report HTML, model-file bounds, R range in degrees, study
without [workspace], a shadowing file name, trajectory CSVs, the pose limit flag, sweep stores, --out
through a symlink, --max-memory, optimize's long name, fk --legs). Store cases copy a template store of
8 designs of B (built once per run, about 15 s). Nothing here is imported by redkin; it is a tool for
the developers (and the counts quoted in closing notes).
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

BAD_NUMBERS = ["", "abc", "nan", "inf", "-inf", "1,,x", "1e400", "-", "0x10", "1;2", " ", "1,2",
               "1,2,3,4,5,6,7", "\u2603", "None", "[0.6,0,-0.1]", "True,False,True"]
BAD_LEGS = ["0", "5", "1,1,2", "a", "1.5", "-1", "", "1,2", "1,2,3,4,5", "nan", "2,3,4,4"]
BAD_COUNTS = ["0", "-1", "abc", "1.5", "", "1e12", "100000000000", "nan"]
BAD_STEPS = ["0", "-0.01", "1e-15", "abc", "0.03", "1,2", "nan", "inf", "0.1,0.1"]
BAD_ERRORS = ["gauss:1e-4", "uniform:-1", "uniform:abc", "uniform:nan", "uniform:0", "normal:inf", ":", ""]
BAD_MODEL_TEXT = {
    "garbage.toml": "this is = = not toml",
    "empty.toml": "",
    "bools.toml": None,        # A with base = [false, true, false]
    "lohi.toml": None,         # A with workspace lower > upper
    "name.toml": None,         # A with name = "../../x"
    "strings.toml": None,      # A with tool = ["zero", "0", "0.2"] (quoted numbers are expressions)
    "step.toml": None,         # A with a step that does not divide the span
    "legs.toml": None,         # A with two legs only
}


@dataclass
class Case:
    args: list[str]
    expect: str                      # error | fail | ok | flag
    flag: str = ""                   # for expect == "flag": a word stdout must contain
    setup: str = ""                  # name of a setup step (see SETUPS)
    files: list[str] = field(default_factory=list)  # files that must survive unchanged
    check: str = ""                  # name of a post-run check (see CHECKS): the outcome it finds, if any
    timeout: float | None = None     # seconds before a hang (default: --timeout)
    flag_in: str = "stdout"          # where the flag must appear: stdout | stderr | both
    surface: str = "basic"           # the surface the case probes (counts per surface)
    meta: dict = field(default_factory=dict)  # data for the setup or the check


def _shipped_text(name: str) -> str:
    """A shipped model's text in the three-letter leg form (A and B ship as joint chains)."""
    from redkin.io import load_model, model_to_toml

    try:
        return model_to_toml(load_model(name), legs_as="distance")
    except TypeError:  # redkin before the joint-chain files: distance legs are its only form
        return model_to_toml(load_model(name))


def _model_files(d: Path) -> None:
    a = _shipped_text("A")
    texts = dict(BAD_MODEL_TEXT)
    texts["bools.toml"] = a.replace("base = [", "base = [false, true, false] #", 1)
    texts["lohi.toml"] = _swap_workspace(a)
    texts["name.toml"] = a.replace('name = "A"', 'name = "../../x"', 1)
    texts["strings.toml"] = a.replace("tool = [", 'tool = ["zero", "0", "0.2"] #', 1)
    texts["step.toml"] = _bad_step(a)
    texts["legs.toml"] = a[: a.index("[[legs]]", a.index("[[legs]]") + 1)]  # only the first leg kept
    texts["legs.toml"] = texts["legs.toml"] if "[[legs]]" in texts["legs.toml"] else a
    for name, text in texts.items():
        (d / name).write_text(text, encoding="utf-8")


def _swap_workspace(text: str) -> str:
    lines = text.splitlines()
    lo = next(i for i, s in enumerate(lines) if s.strip().startswith("lower"))
    hi = next(i for i, s in enumerate(lines) if s.strip().startswith("upper"))
    lines[lo], lines[hi] = lines[hi].replace("upper", "lower", 1), lines[lo].replace("lower", "upper", 1)
    return "\n".join(lines) + "\n"


def _bad_step(text: str) -> str:
    lines = text.splitlines()
    i = next(i for i, s in enumerate(lines) if s.strip().startswith("step"))
    lines[i] = "step = [0.03, 0.03, 0.03]"
    return "\n".join(lines) + "\n"


def _foreign_dir(d: Path) -> None:
    out = d / "out"
    out.mkdir()
    (out / "thesis.tex").write_text("my thesis\n", encoding="utf-8")


def _foreign_file(d: Path) -> None:
    (d / "lfni.png").write_text("not a png, but mine\n", encoding="utf-8")
    (d / "b.npz").write_text("mine\n", encoding="utf-8")


def _paths(d: Path) -> None:
    # A read-only place even for root (CI runs as root): /proc.
    (d / "afile").write_text("x\n", encoding="utf-8")


SETUPS = {"foreign_dir": _foreign_dir, "foreign_file": _foreign_file, "paths": _paths}


def cases() -> list[Case]:
    c: list[Case] = []
    for cmd in ("info", "ik", "lfni"):
        for v in BAD_NUMBERS:
            c.append(Case([cmd, "A", f"--pose={v}"], "error"))
    c.append(Case(["ik", "A", "--pose=5,0,-0.1"], "flag", "VIOLATED"))
    c.append(Case(["lfni", "A", "--pose=5,0,-0.1"], "flag", "unreachable"))
    c.append(Case(["lfni", "B", "--pose=0.6,0,-0.1", "--json"], "ok"))
    for v in BAD_NUMBERS:
        c.append(Case(["fk", "A", f"--lengths={v}"], "error"))
        c.append(Case(["fk", "A", "--lengths=0.6,0.6,0.6", "--legs=2,3,4", f"--start={v}"], "error"))
    for v in BAD_LEGS:
        c.append(Case(["fk", "A", "--lengths=0.6,0.6,0.6", f"--legs={v}"], "error"))
    c.append(Case(["fk", "A", "--lengths=0.6,0.6,0.6,0.9"], "fail"))
    c.append(Case(["fk", "A", "--lengths=0.6,0.6,0.6,0.9", "--json"], "fail"))
    c.append(Case(["fk", "A", "--lengths=0.1,0.1,0.1", "--legs=2,3,4"], "fail"))
    c.append(Case(["fk", "A", "--lengths=0,0,0", "--legs=2,3,4"], "error"))
    c.append(Case(["fk", "A", "--lengths=-0.6,0.6,0.6", "--legs=2,3,4"], "error"))
    for model in ("Z", "", "../../x", ".", "/dev/null", "models/garbage.toml", "models/empty.toml",
                  "models/bools.toml", "models/lohi.toml", "models/name.toml", "models/strings.toml",
                  "models/step.toml", "models/legs.toml"):
        for cmd in (["info"], ["gfni"], ["workspace"], ["control-mode"], ["ik", "--pose=0.6,0,-0.1"]):
            c.append(Case([cmd[0], model, *cmd[1:]], "error", setup="models"))
    for cmd in ("workspace", "gfni", "control-mode"):
        for v in BAD_STEPS:
            c.append(Case([cmd, "A", f"--step={v}"], "error"))
    c.append(Case(["gfni", "A", "--window=0,0,0"], "ok"))  # a one-sample window: the best single LFNI
    for v in ("-1,0.1,0.1", "abc", "100,100,100", "0.1,0.1", "nan,0.1,0.1"):
        c.append(Case(["gfni", "A", f"--window={v}"], "error"))
    c.append(Case(["workspace", "A", "--step=0.001"], "error"))
    c.append(Case(["gfni", "B", "--step=0.0001"], "error"))
    sim = ["simulate", "workspace", "A", "--poses", "50", "--draws", "3"]
    for v in BAD_COUNTS:
        c.append(Case(["simulate", "workspace", "A", f"--poses={v}", "--draws=3"], "error"))
        c.append(Case(["simulate", "workspace", "A", "--poses=50", f"--draws={v}"], "error"))
        c.append(Case(["simulate", "trajectory", "A", f"--runs={v}", "--samples=11"], "error"))
        c.append(Case(["physics", "B", f"--poses={v}"], "error"))
        c.append(Case(["physics", "B", f"--hybrid-poses={v}"], "error"))
        c.append(Case(["physics", "B", f"--draws={v}"], "error"))
    for v in ("0", "1", "-3", "abc"):
        c.append(Case(["simulate", "trajectory", "A", "--runs=2", f"--samples={v}"], "error"))
    for v in BAD_LEGS:
        c.append(Case([*sim, f"--force={v}"], "error"))
    for v in BAD_ERRORS:
        c.append(Case([*sim, f"--errors={v}"], "error"))
    for v in ("1.5:1.6,0:0.1,-0.15:-0.05",):
        c.append(Case([*sim, f"--window={v}"], "fail"))
        c.append(Case(["simulate", "trajectory", "A", "--runs=2", "--samples=11", f"--window={v}"], "fail"))
        c.append(Case(["control-mode", "A", f"--window={v}"], "error"))
    for v in ("0.6:0.5,0:0.1,-0.15:-0.05", "a:b,c:d,e:f", "0.5:0.6", "nopenamed", "0.5:0.6,0:0.1,-0.15:-0.05,1:2"):
        c.append(Case([*sim, f"--window={v}"], "error"))
    for v in BAD_NUMBERS[:10]:
        c.append(Case(["optimize", f"--start={v}"], "error"))
        c.append(Case(["optimize", f"--bounds={v}"], "error"))
    c.append(Case(["optimize", "--start=3,3,0.1,0.1"], "error"))  # GFNI +inf there: no local search
    for v in ("", "nodir/sub/out", "afile", "/proc/redkin-out"):
        c.append(Case(["optimize", f"--out={v}"], "error", setup="paths"))
        c.append(Case([*sim, f"--out={v}"], "error", setup="paths"))
        c.append(Case(["control-mode", "A", f"--out={v}"], "error", setup="paths"))
        c.append(Case(["reproduce", "--quick", f"--out={v}"], "error", setup="paths"))
    for v in ("", "nodir/x.png", "/proc/redkin-x.png", "afile/x.png"):
        c.append(Case(["plot-lfni", "A", f"--out={v}"], "error", setup="paths"))
        c.append(Case(["workspace", "A", f"--out={v}"], "error", setup="paths"))
    for cmd in (["optimize"], [*sim], ["control-mode", "A"], ["reproduce", "--quick"]):
        c.append(Case([*cmd, "--out=out"], "error", setup="foreign_dir", files=["out/thesis.tex"]))
    c.append(Case(["plot-lfni", "A", "--out=lfni.png"], "error", setup="foreign_file", files=["lfni.png"]))
    c.append(Case(["workspace", "B", "--out=b.npz"], "error", setup="foreign_file", files=["b.npz"]))
    c.append(Case(["nosuchcommand"], "error"))
    c.append(Case(["simulate"], "error"))
    c.append(Case(["info"], "error"))
    return c + issue20_cases()


# ---------------------------------------------------------------- issue 20: the newer surfaces
# Model files with chains, report HTML, bounded model files, trajectory CSVs, the pose limit flag,
# sweep stores (local cluster of one worker), memory limits, optimize's own name, fk's leg numbering.

#: Strings a hostile model file carries; none may reach an HTML page raw.
HOSTILE = {
    "source": "<script>alert('source')</script>",
    "description": "<script>alert('description')</script>",
    "label": "<img src=x onerror=alert('label')>",
    "leg": "<svg onload=alert('leg')>",
}
#: A file name that is itself markup (legal on POSIX), for the path shown in a report.
HOSTILE_FILE = "<svg onload=alert(1)>.toml"
RAW_MARKUP = ("<script>alert(", "<img src=x onerror", "<svg onload")
LONG_NAME = "L" * 64                       # the longest name a model file may carry
SWEEP = ["sweep", "B", "--designs", "8", "--batch", "4", "--workers", "1", "--out", "s.zarr"]
TRUE_POSE_A = (0.6, 0.0, -0.15)            # the issue's true pose for fk on A


def _raw(name: str) -> str:
    """A shipped model file's own text (joint chains and all)."""
    from importlib import resources

    return (resources.files("redkin.models") / f"{name}.toml").read_text(encoding="utf-8")


def _insert_after(text: str, marker: str, line: str, start: str = "[[legs]]") -> str:
    """``line`` inserted after the first line containing ``marker`` past ``start`` (the first leg)."""
    i = text.index(marker, text.index(start))
    j = text.index("\n", i) + 1
    return text[:j] + line + "\n" + text[j:]


def _drop_tables(text: str, *tables: str) -> str:
    """The text without the named top-level tables ([workspace], [windows], ...)."""
    out, skip = [], False
    for s in text.splitlines():
        if s.startswith("["):
            skip = s.strip() in {f"[{t}]" for t in tables}
        if not skip:
            out.append(s)
    return "\n".join(out) + "\n"


def _many_legs(text: str, legs: int) -> str:
    """A model of ``legs`` legs: the file's legs repeated (named apart), one theta weight each."""
    head, *blocks = text.split("[[legs]]")
    head = re.sub(r"(?m)^theta = \[.*\]$", "theta = [" + ", ".join(["1.0"] * legs) + "]", head)
    body = []
    for i in range(legs):
        b = blocks[i % len(blocks)]
        body.append("[[legs]]" + b.replace('name = "', f'name = "{i + 1} ', 1))
    return head + "".join(body)


def _hostile(text: str) -> str:
    """The model with markup in its source, every description and label, and the first leg's name."""
    lines = []
    for s in text.splitlines():
        if s.startswith("source = "):
            s = f'source = "{HOSTILE["source"]}"'
        elif s.startswith("description = "):
            s = f'description = "{HOSTILE["description"]}"'
        elif s.startswith("label = "):
            s = f'label = "{HOSTILE["label"]}"'
        elif s.startswith('name = "chain 1"'):
            s = f'name = "{HOSTILE["leg"]}"'
        lines.append(s)
    return "\n".join(lines) + "\n"


def _degrees(text: str) -> str:
    """4-RRR with its first R actuator's range written in degrees."""
    lines = text.splitlines()
    i = next(i for i, s in enumerate(lines) if s.startswith("range = "))
    lines[i] = "range = [-230.66, 55.82]"
    return "\n".join(lines) + "\n"


MODELS20 = {  # file name -> builder of its text (written on demand: the big ones are megabytes)
    "rrr_rigid_first.toml": lambda: _raw("4-RRR").replace("joints = [\n", 'joints = [\n  { type = "rigid" },\n', 1),
    "rrr_rigid_after.toml": lambda: _insert_after(_raw("4-RRR"), "actuated = true", '  { type = "rigid" },'),
    "A_rigid_first.toml": lambda: _raw("A").replace("joints = [\n", 'joints = [\n  { type = "rigid" },\n', 1),
    "A_rigid_after.toml": lambda: _insert_after(_raw("A"), "actuated = true", '  { type = "rigid" },'),
    "A_rigid_last.toml": lambda: _insert_after(_raw("A"), 'type = "U", point = [0.0, 0.3, 0.6]', '  { type = "rigid" },'),
    "A_mode.toml": lambda: _insert_after(_raw("A"), 'label = "RPU"', 'mode = "as drawn"'),
    "A_limits.toml": lambda: _raw("A").replace("axis = [1.0, 0.0, 0.0], value = 0.0 }",
                                                "axis = [1.0, 0.0, 0.0], value = 0.0, limits = [-1.0, 1.0] }", 1),
    "hostile.toml": lambda: _hostile(_raw("A")),
    HOSTILE_FILE: lambda: _raw("A"),
    "hostileB.toml": lambda: _hostile(_raw("B")),
    "dotted.toml": lambda: "a" + ".a" * 40000 + " = 1\n",                      # 80 KB, one dotted key
    "nested.toml": lambda: _raw("A") + "deep = " + "[" * 20000 + "]" * 20000 + "\n",
    "manykeys.toml": lambda: _raw("A") + "[junk]\n" + "".join(f"k{i} = {i}\n" for i in range(200000)),
    "legs400.toml": lambda: _many_legs(_raw("A"), 400),
    "legs24k.toml": lambda: _many_legs(_raw("A"), 24000),                      # about 10 MB
    "joints400.toml": lambda: _raw("A").replace("joints = [\n", "joints = [\n" + '  { type = "rigid" },\n' * 400, 1),
    "rrr_degrees.toml": lambda: _degrees(_raw("4-RRR")),
    "A_nows.toml": lambda: _drop_tables(_raw("A"), "workspace", "windows", "trajectories"),
    "rrr_nows.toml": lambda: _drop_tables(_raw("4-RRR"), "workspace"),
    "long.toml": lambda: _raw("B").replace('name = "B"', f'name = "{LONG_NAME}"', 1),
    "A.toml": lambda: _raw("A").replace("description = ", 'description = "MY OWN COPY" # ', 1),
}

_TRAJ_ROWS = ["0,0.5,-0.05,-0.1", "1,0.525,-0.05,-0.1", "2,0.55,-0.05,-0.1", "3,0.575,-0.05,-0.1", "4,0.6,-0.05,-0.1"]
_TRAJ = "t,z,beta,gamma\n" + "\n".join(_TRAJ_ROWS) + "\n"


def _rows(*rows: str) -> str:
    return "t,z,beta,gamma\n" + "\n".join(rows) + "\n"


CSV20 = {  # trajectory CSVs for A (header t,z,beta,gamma) -> text (str) or bytes
    "ok.csv": _TRAJ,
    "bom.csv": "\ufeff" + _TRAJ,
    "_run.csv": _TRAJ,
    "(1).csv": _TRAJ,
    "my traj.csv": _TRAJ,
    ".hidden.csv": _TRAJ,
    "crlf.csv": _TRAJ.replace("\n", "\r\n"),
    "spaces.csv": _TRAJ.replace(",", ", "),
    "field.csv": _rows("0," + "1" * 200_000 + ",0,0", *_TRAJ_ROWS[1:]),       # a field over 131072 bytes
    "longline.csv": _rows(*_TRAJ_ROWS) + "9" * 3_000_000 + "\n",
    "manyrows.csv": _rows(*(f"{i},0.55,-0.05,-0.1" for i in range(120_000))),
    "t_repeat.csv": _rows(*_TRAJ_ROWS[:2], _TRAJ_ROWS[1], *_TRAJ_ROWS[2:]),
    "t_back.csv": _rows(_TRAJ_ROWS[0], _TRAJ_ROWS[2], _TRAJ_ROWS[1], *_TRAJ_ROWS[3:]),
    "nan.csv": _rows(*_TRAJ_ROWS[:2], "2,0.55,nan,-0.1", *_TRAJ_ROWS[3:]),
    "inf.csv": _rows(*_TRAJ_ROWS[:2], "2,inf,-0.05,-0.1", *_TRAJ_ROWS[3:]),
    "text.csv": _rows(*_TRAJ_ROWS[:2], "2,abc,-0.05,-0.1", *_TRAJ_ROWS[3:]),
    "short_row.csv": _rows(*_TRAJ_ROWS[:2], "2,0.55,-0.05", *_TRAJ_ROWS[3:]),
    "one_row.csv": _rows(_TRAJ_ROWS[0]),
    "header_only.csv": "t,z,beta,gamma\n",
    "empty.csv": "",
    "wrong_header.csv": _TRAJ.replace("t,z,beta,gamma", "t,x,y,phi"),
    "semicolon.csv": _TRAJ.replace(",", ";"),
    "latin1.csv": ("t,z,beta,gamma\n" + "# caf\u00e9\n" + "\n".join(_TRAJ_ROWS) + "\n").encode("latin-1"),
    "binary.csv": bytes(range(256)) * 64,
    "outside.csv": _rows("0,0.5,-0.05,-0.1", "1,5.0,-0.05,-0.1", "2,0.55,-0.05,-0.1"),
}


def _m20(d: Path, case: Case) -> None:
    """The model files and CSVs named in the case's arguments (only those: some are megabytes)."""
    names = {Path(v).name for a in case.args for v in (a, a.split("=", 1)[-1]) if v}
    names |= set(case.meta.get("write", ()))
    for name in names:
        if name in MODELS20:
            (d / name).write_text(MODELS20[name](), encoding="utf-8")
        if name in CSV20:
            v = CSV20[name]
            (d / name).write_bytes(v if isinstance(v, bytes) else v.encode("utf-8"))
    if "fifo.csv" in names:
        os.mkfifo(d / "fifo.csv")
    if "zero.csv" in names:
        (d / "zero.csv").symlink_to("/dev/zero")
    if "dir.csv" in names:
        (d / "dir.csv").mkdir()


# -- sweep stores: one template store per run of this script (8 designs of B in 2 batches), copied per case

_TEMPLATES: dict[str, Path | str] = {}
_TEMPLATE_LOCK = threading.Lock()
_ROOT: list[Path] = []                     # the script's own temporary directory (main sets it)


def _template(kind: str) -> Path:
    """The template store ``kind`` ('B' or 'hostile'), built once; raises RuntimeError if the build failed."""
    with _TEMPLATE_LOCK:
        if kind not in _TEMPLATES:
            d = Path(tempfile.mkdtemp(prefix=f"template-{kind}-", dir=_ROOT[0]))
            args = list(SWEEP)
            if kind == "hostile":
                (d / "hostileB.toml").write_text(MODELS20["hostileB.toml"](), encoding="utf-8")
                args[1] = "hostileB.toml"
            p = subprocess.run([sys.executable, "-m", "redkin.cli", *args], cwd=d, env=_env(d),
                               capture_output=True, text=True, timeout=300, stdin=subprocess.DEVNULL,
                               start_new_session=True)
            _TEMPLATES[kind] = d / "s.zarr" if p.returncode == 0 else f"exit {p.returncode}: {p.stderr.strip()[-300:]}"
        t = _TEMPLATES[kind]
    if isinstance(t, str):
        raise RuntimeError(f"template store {kind}: {t}")
    return t


def _edit_settings(store: Path, edit) -> None:
    import json

    meta = json.loads((store / "zarr.json").read_text(encoding="utf-8"))
    edit(meta["attributes"])
    (store / "zarr.json").write_text(json.dumps(meta, indent=2), encoding="utf-8")


STORE_DAMAGE = {  # name -> what it does to the copy s.zarr in the case directory
    "intact": lambda s: None,
    "rm_values_chunk": lambda s: (s / "values/gfni/c/1").unlink(),
    "rm_x_chunk": lambda s: (s / "x/c/1/0").unlink(),
    "rm_status_chunk": lambda s: (s / "status/c/1").unlink(),
    "truncate_values_chunk": lambda s: os.truncate(s / "values/gfni/c/1", 10),
    "garbage_values_chunk": lambda s: (s / "values/gfni/c/1").write_bytes(b"\x28\xb5\x2f\xfd" + b"\x00" * 37),
    "empty_status_chunk": lambda s: os.truncate(s / "status/c/1", 0),
    "rm_zarr_json": lambda s: (s / "zarr.json").unlink(),
    "garbage_zarr_json": lambda s: (s / "zarr.json").write_text("{not json", encoding="utf-8"),
    "rm_values_meta": lambda s: (s / "values/gfni/zarr.json").unlink(),
    "bogus_key": lambda s: _edit_settings(s, lambda a: a["settings"].update(bogus=1)),
    "bogus_objective": lambda s: _edit_settings(s, lambda a: a["settings"].update(objectives=["gfni", "bogus"])),
    "bogus_value_name": lambda s: _edit_settings(s, lambda a: a.update(value_names=["gfni", "bogus"])),
    "edited_seed": lambda s: _edit_settings(s, lambda a: a["settings"].update(seed=5)),
    "edited_count": lambda s: _edit_settings(s, lambda a: a["settings"].update(designs=9)),
    "edited_batch": lambda s: _edit_settings(s, lambda a: a.update(batch=3)),
    "no_settings": lambda s: _edit_settings(s, lambda a: a.pop("settings")),
    "no_marker": lambda s: (s / ".redkin-output").unlink(),
}


def _store(d: Path, case: Case) -> None:
    import shutil

    shutil.copytree(_template(case.meta.get("template", "B")), d / "s.zarr", symlinks=True)
    STORE_DAMAGE[case.meta.get("damage", "intact")](d / "s.zarr")


def _links(d: Path, case: Case) -> None:
    (d / "real").mkdir()
    (d / "emptydir").mkdir()
    (d / "dangling").symlink_to("real/s.zarr")
    (d / "linkdir").symlink_to("real")
    (d / "linkempty").symlink_to("emptydir")
    (d / "linkloop").symlink_to("linkloop")
    (d / "linkfile").symlink_to("/etc/hostname")


# -- checks after a run: None (nothing found) or the outcome class

def _store_batches_ok(store: Path) -> tuple[int, list[int]] | None:
    """(batch, ok designs per batch) of a readable store, else None."""
    import json

    import numpy as np
    import zarr

    try:
        batch = json.loads((store / "zarr.json").read_text(encoding="utf-8"))["attributes"]["batch"]
        status = np.asarray(zarr.open_group(str(store), mode="r")["status"][:])
    except Exception:  # noqa: BLE001 - unreadable is an answer here
        return None
    return batch, [int((status[i:i + batch] == 0).sum()) for i in range(0, status.size, batch)]


def _read_store(store: Path) -> dict:
    """status, x and every value array of a store (raises if any cannot be read)."""
    import json

    import numpy as np
    import zarr

    g = zarr.open_group(str(store), mode="r")
    names = json.loads((store / "zarr.json").read_text(encoding="utf-8"))["attributes"]["value_names"]
    out = {"status": np.asarray(g["status"][:]), "x": np.asarray(g["x"][:])}
    out.update({f"values/{k}": np.asarray(g["values"][k][:]) for k in names})
    return out


def check_store_consistent(d: Path, case: Case, p) -> str | None:
    """After a resume: every design the store calls ok has the x and the values of the intact template store
    (the same sampler and seed: the same numbers), never NaN or a fill value; an exit 0 leaves a readable store
    with no pending design."""
    import numpy as np

    try:
        got = _read_store(d / "s.zarr")
    except Exception:  # noqa: BLE001 - an unreadable store is an answer here
        return "corrupted" if p.returncode == 0 else None
    want = _read_store(_template(case.meta.get("template", "B")))
    ok = got["status"] == 0
    if p.returncode == 0 and (got["status"] < 0).any():
        return "corrupted"
    for key, v in got.items():
        if key == "status" or key not in want or v.shape != want[key].shape:
            continue
        a, b = v[ok], want[key][ok]
        if not ((a == b) | np.isclose(a, b, rtol=1e-9, atol=0.0)).all():  # NaN or a fill value for a result
            return "corrupted"
    return None


def check_atlas_consistent(d: Path, case: Case, p) -> str | None:
    """After atlas on a damaged store: if it wrote a page, the page counts no design of the damaged batch
    as ok, and the front holds finite numbers only."""
    import re

    if p.returncode != 0:
        return None
    page = d / "at" / "index.html"
    front = d / "at" / "front.csv"
    if front.exists() and re.search(r"\bnan\b", front.read_text(encoding="utf-8"), re.I):
        return "corrupted"
    if not page.exists() or case.meta.get("damage") not in BATCH_DAMAGE:
        return None
    text = re.sub(r"<[^>]*>", " ", page.read_text(encoding="utf-8"))
    m = re.search(r"\bok\s+(\d+)\b", text)
    counts = _store_batches_ok(_template("B"))
    if m and counts and int(m.group(1)) > sum(counts[1]) - counts[1][BATCH_DAMAGE[case.meta["damage"]]]:
        return "corrupted"
    return None


BATCH_DAMAGE = {"rm_values_chunk": 1, "rm_x_chunk": 1, "truncate_values_chunk": 1, "garbage_values_chunk": 1}


def check_html_escaped(d: Path, case: Case, p) -> str | None:
    """No hostile string reaches an HTML page the command wrote (raw markup that would run)."""
    for page in d.rglob("*.htm*"):
        text = page.read_text(encoding="utf-8", errors="replace")
        if any(m in text for m in RAW_MARKUP):
            return "unescaped"
    if p.returncode == 0 and not list(d.rglob("*.htm*")):
        return "missing-output"
    return check_study_steps(d, case, p) if case.args[0] == "study" else None


#: Python's own exception names in a step of study's output: an internal error, however it is reported.
INTERNAL = re.compile(r"\b(AttributeError|TypeError|KeyError|IndexError|NameError|ZeroDivisionError|SystemError|"
                      r"RuntimeError|UnboundLocalError|AssertionError|RecursionError|MemoryError)\b|object has no attribute")


def check_study_steps(d: Path, case: Case, p) -> str | None:
    """No step of study failed on an internal error (a Python exception name in its output or its report)."""
    texts = [p.stdout] + [q.read_text(encoding="utf-8", errors="replace") for q in d.rglob("report.html")]
    return "internal-error" if any(INTERNAL.search(t) for t in texts) else None


def check_clear_error(d: Path, case: Case, p) -> str | None:
    """An error line a user can act on: no Python reprs (np.float64(...)), no internal temp names or
    exception class names; for a CSV, the row it is about."""
    import re

    err = p.stderr
    if re.search(r"np\.float64|np\.int64|array\(|\.redkin-tmp", err):
        return "unclear-error"
    if case.meta.get("row") and p.returncode == 2 and "row" not in err:
        return "unclear-error"
    if case.meta.get("names") and p.returncode == 2 and case.meta["names"] not in err:
        return "unclear-error"
    return None


def check_optimum_loads(d: Path, case: Case, p) -> str | None:
    """The optimum.toml optimize wrote loads again (redkin info on it exits 0)."""
    if p.returncode != 0:
        return None
    q = _redkin(d, ["info", "o/optimum.toml"], 120)
    return None if q.returncode == 0 else "wrong-exit"


def check_fk_roundtrip(d: Path, case: Case, p) -> str | None:
    """fk from ik's lengths of the legs given returns the true pose, and names those legs."""
    import json

    if p.returncode != 0:
        return None
    try:
        out = json.loads(p.stdout)
    except ValueError:
        return "wrong-result"
    legs = [int(v) for v in case.meta["legs"].split(",")]
    pose = out.get("pose") or []
    if out.get("legs") != legs or len(pose) != 3 or max(abs(a - b) for a, b in zip(pose, TRUE_POSE_A)) > 1e-6:
        return "wrong-result"
    return None


def check_symlink_target(d: Path, case: Case, p) -> str | None:
    """--out through a symlink: an exit 0 wrote through it (the target holds the result, the link is still a
    link); an error is clear (check_clear_error)."""
    if p.returncode == 0:
        out = d / case.meta["out"]
        if not out.is_symlink() and case.meta["out"] in ("dangling", "linkempty"):
            return "link-replaced"
        if not out.exists():
            return "missing-output"
        return None
    return check_clear_error(d, case, p)


CHECKS = {
    "store": check_store_consistent, "atlas": check_atlas_consistent, "html": check_html_escaped,
    "clear": check_clear_error, "study": check_study_steps, "optimum": check_optimum_loads, "fk": check_fk_roundtrip,
    "symlink": check_symlink_target,
}


#: Leg lengths of A at TRUE_POSE_A, legs 1-4 (redkin ik on main; legs 1 and 3 by hand: sqrt(0.3^2 + 0.6^2)).
IK_A = (0.6708203932499369, 0.5900905839744354, 0.6708203932499369, 0.648025617458614)


def _ik_lengths(legs: str) -> str:
    """The lengths of ``legs`` (1-based, as the CLI counts) at TRUE_POSE_A."""
    return ",".join(repr(IK_A[int(i) - 1]) for i in legs.split(","))


def issue20_cases() -> list[Case]:
    c: list[Case] = []

    def add(surface, args, expect, **kw):
        c.append(Case(list(args), expect, surface=surface, setup=kw.pop("setup", "m20"), **kw))

    # model files with chains: Rigid first / after the actuator / last; explicit pattern + chain legs
    for f in ("rrr_rigid_first.toml", "rrr_rigid_after.toml", "A_rigid_first.toml", "A_rigid_after.toml",
              "A_rigid_last.toml"):
        home = "--pose=0,0,0" if f.startswith("rrr") else "--pose=0.6,0,-0.1"
        for cmd in (["info", f], ["ik", f, home], ["lfni", f, home], ["pose", f, home]):
            add("chains: Rigid joints", cmd, "error|ok")
    for f in ("A_mode.toml", "A_limits.toml"):
        for cmd in (["info", f], ["info", f, "--json"], ["lfni", f, "--pose=0.6,0,-0.1"],
                    ["pose", f, "--pose=0.6,0,-0.1"], ["draw", f, "--out=m.png"]):
            add("chains: explicit pattern, chain legs", cmd, "ok")
    # hostile strings in a model file (and in its file name) -> no raw markup in any HTML page
    for f in ("hostile.toml", HOSTILE_FILE):
        add("report HTML: hostile strings", ["study", f, "--quick", "--steps=models", "--out=o"], "ok", check="html",
            timeout=180)
        add("report HTML: hostile strings", ["info", f], "ok")
    add("report HTML: hostile strings", ["study", "hostile.toml", "--quick", "--steps=models,mobility", "--out=o"],
        "ok", check="html", timeout=240)
    add("report HTML: hostile strings", ["atlas", "s.zarr", "--out=at"], "ok", check="html", setup="store",
        meta={"template": "hostile"}, timeout=120)
    # bounded model files: refuse before the work (a short timeout: a refusal takes a second or two)
    for f in ("dotted.toml", "nested.toml", "manykeys.toml", "legs400.toml", "legs24k.toml", "joints400.toml"):
        add("model-file bounds", ["info", f], "error", timeout=30)
    add("model-file bounds", ["gfni", "legs400.toml"], "error", timeout=30)
    add("model-file bounds", ["study", "legs24k.toml", "--quick", "--steps=models", "--out=o"], "error", timeout=30,
        check="study")
    # an R actuator's range in degrees: refused, or warned on stderr naming the unit
    for cmd in (["info", "rrr_degrees.toml"], ["lfni", "rrr_degrees.toml", "--pose=0,0,0"]):
        add("R range in degrees", cmd, "error|flag", flag=r"\brad|degree|\bdeg\b", flag_in="stderr")
    # study of a model without [workspace]: a clear refusal or the steps it can do, never exit 3
    for f in ("A_nows.toml", "rrr_nows.toml"):
        add("study without [workspace]", ["study", f, "--quick", "--steps=control", "--out=o"], "error|ok|fail",
            check="study", timeout=240)
        add("study without [workspace]", ["gfni", f], "error")
        add("study without [workspace]", ["control-mode", f], "error")
    add("study without [workspace]", ["study", "A_nows.toml", "--quick", "--steps=gfni", "--out=o"],
        "error|ok|fail", check="study", timeout=240)
    # a file named like a shipped model in the working directory: say which one was used
    for cmd in (["info", "A"], ["lfni", "A", "--pose=0.6,0,-0.1"]):
        add("shadowing file name", cmd, "flag", flag=r"shipped|A\.toml", flag_in="both", meta={"write": ["A.toml"]})
    add("shadowing file name", ["info", "A.toml"], "flag", flag="MY OWN COPY", meta={"write": ["A.toml"]})

    # trajectory CSVs, through control-mode and simulate trajectory
    def traj(name, expect, timeout=60, **kw):
        add("trajectory CSV", ["control-mode", "A", f"--trajectory={name}", "--samples=21"], expect, timeout=timeout,
            **kw)
        add("trajectory CSV", ["simulate", "trajectory", "A", f"--trajectory={name}", "--runs=2", "--samples=21",
                               "--out=st"], expect, timeout=timeout, **kw)

    for name in ("ok.csv", "bom.csv", "_run.csv", "(1).csv", "my traj.csv", "crlf.csv", "spaces.csv"):
        traj(name, "ok")
    traj("/dev/zero", "error", check="clear", timeout=20)       # endless input: refused at once
    traj("zero.csv", "error", check="clear", timeout=20, meta={"write": ["zero.csv"]})  # a link to /dev/zero
    traj("fifo.csv", "error", check="clear", timeout=20, meta={"write": ["fifo.csv"]})  # no writer: never blocks
    traj("dir.csv", "error", check="clear", meta={"write": ["dir.csv"]})
    traj("nofile.csv", "error", check="clear")
    for name in ("field.csv", "longline.csv", "manyrows.csv", "one_row.csv", "header_only.csv", "empty.csv",
                 "wrong_header.csv", "semicolon.csv", "latin1.csv", "binary.csv", "short_row.csv"):
        traj(name, "error", check="clear")
    for name in ("t_repeat.csv", "t_back.csv", "nan.csv", "inf.csv", "text.csv"):
        traj(name, "error", check="clear", meta={"row": True})
    add("trajectory CSV", ["control-mode", "A", "--trajectory=outside.csv", "--samples=21"], "flag",
        flag="outside|unreachable", timeout=60)
    # pose: a pose past the stroke must say so
    add("pose limit flag", ["pose", "3-PRS-UPS", "--pose=10,0,0"], "flag", flag="limit")
    add("pose limit flag", ["pose", "A", "--pose=5,0,-0.1"], "flag", flag="limit|unreachable")
    add("pose limit flag", ["pose", "3-PRS-UPS", "--pose=0.45,0,0"], "ok")

    # sweep stores: damaged copies of a small local store, resumed and plotted
    store_cases = [
        ("intact", "ok", "ok"),
        ("rm_values_chunk", "error|ok", "error|ok"), ("rm_x_chunk", "error|ok", "error|ok"),
        ("rm_status_chunk", "ok|error", "ok|error"),
        ("truncate_values_chunk", "error|ok", "error|ok"), ("garbage_values_chunk", "error|ok", "error|ok"),
        ("empty_status_chunk", "error|ok", "error|ok"),
        ("rm_zarr_json", "error", "error"), ("garbage_zarr_json", "error", "error"),
        ("rm_values_meta", "error", "error"),
        ("bogus_key", "error", "error|ok"), ("bogus_objective", "error", "error"),
        ("bogus_value_name", "error", "error"), ("edited_seed", "error", "error|ok"),
        ("edited_count", "error", "error|ok"), ("edited_batch", "error", "error|ok"), ("no_settings", "error", "error"),
        ("no_marker", "error|ok", "error|ok"),
    ]
    for damage, resume, atlas in store_cases:
        meta = {"damage": damage}
        add("sweep store", [*SWEEP, "--resume"], resume, setup="store", meta=meta, check="store", timeout=180)
        add("sweep store", ["atlas", "s.zarr", "--out=at"], atlas, setup="store", meta=meta, check="atlas",
            timeout=120)
    add("sweep store", [*SWEEP[:-1], "s.zarr"], "error", setup="store", meta={"damage": "intact"})  # exists
    add("sweep store", [*SWEEP, "--resume", "--seed=5"], "error", setup="store",
        meta={"damage": "edited_seed", "names": "seed"}, check="store+clear", timeout=180)
    add("sweep store", [*SWEEP, "--resume", "--seed=1"], "error", setup="store",
        meta={"damage": "intact", "names": "seed"}, check="store+clear", timeout=180)
    for v in ("nostore", "/etc", "/dev/null", "", "s.zarr/zarr.json"):
        add("sweep store", ["atlas", v, "--out=at"], "error", setup="store", meta={"damage": "intact"})
    # --out through a symlink (sweep, pareto, atlas): write through it, or refuse clearly before any cluster
    for out in ("dangling", "linkempty", "linkdir/x.zarr", "linkloop", "linkfile"):
        expect = "error" if out in ("linkloop", "linkfile") else "ok|error"
        add("--out through a symlink", [*SWEEP[:-1], out], expect, setup="links", check="symlink",
            meta={"out": out}, timeout=180)
    for out in ("dangling", "linkempty", "linkloop"):
        expect = "error" if out == "linkloop" else "ok|error"
        add("--out through a symlink", ["pareto", "B", "--population=8", "--generations=1", "--workers=1",
                                        f"--out={out}"], expect, setup="links", check="symlink",
            meta={"out": out}, timeout=240)
    # --max-memory: a request far over it is refused before anything is allocated (RSS watched)
    for cmd in ([*SWEEP[:2], "--designs=100000000", "--max-memory=500M", "--out=big.zarr"],
                [*SWEEP[:2], "--designs=100000000", "--batch=100000000", "--max-memory=500M", "--out=big.zarr"],
                [*SWEEP[:2], "--grid=400", "--max-memory=500M", "--out=big.zarr"],
                ["pareto", "B", "--population=100000000", "--max-memory=500M", "--out=p"],
                ["pareto", "B", "--generations=100000000", "--population=100000000", "--max-memory=500M", "--out=p"]):
        add("--max-memory", cmd, "error", setup="", timeout=60)
    add("--max-memory", ["sweep", "B", "--designs=8", "--max-memory=500", "--out=s.zarr"], "error", setup="")
    add("--max-memory", ["sweep", "B", "--designs=8", "--max-memory=-1G", "--out=s.zarr"], "error", setup="")
    # optimize's own name: a 64-character model name gets '-optimum' appended
    add("optimize long name", ["optimize", "long.toml", "--maxiter=1", "--out=o"], "ok", check="optimum", timeout=180)
    # fk --legs: the legs named are the legs used (1-based like the CLI), round trip from ik's lengths
    for legs in ("2,3,4", "1,2,3", "1,3,4", "1,2,4"):
        add("fk --legs numbering", ["fk", "A", f"--lengths={_ik_lengths(legs)}", f"--legs={legs}", "--json"], "ok",
            setup="", check="fk", meta={"legs": legs})
    return c


SETUPS20 = {"m20": _m20, "store": _store, "links": _links}


@dataclass
class Outcome:
    case: Case
    kind: str
    code: int | None
    stderr: str
    seconds: float


MAX_RSS = 2 * 1024**3  # bytes over every process of a case: more is the class over-memory
_LIVE: set[int] = set()   # process groups of the runs under way (killed if this script is interrupted)
_STOP = threading.Event()


def _env(d: Path) -> dict:
    """The environment of a run: this one (PYTHONPATH chooses the redkin), a headless matplotlib, and every
    temporary file (Dask's scratch space too) inside the case's directory."""
    tmp = d / ".tmp"
    tmp.mkdir(exist_ok=True)
    return dict(os.environ, MPLBACKEND="Agg", TMPDIR=str(tmp), DASK_TEMPORARY_DIRECTORY=str(tmp))


def _group(pgid: int) -> list[tuple[int, int]]:
    """(pid, RSS bytes) of every live process of the process group ``pgid``."""
    out = []
    page = os.sysconf("SC_PAGE_SIZE")
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
            fields = stat[stat.rindex(")") + 2:].split()
            if int(fields[2]) == pgid and fields[0] != "Z":
                out.append((int(entry), int(fields[21]) * page))
        except (OSError, ValueError, IndexError):
            continue
    return out


def _kill_group(pgid: int) -> None:
    try:
        os.killpg(pgid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


def _redkin(d: Path, args: list[str], timeout: float, watch: list | None = None):
    """Run ``python -m redkin.cli ARGS`` in ``d`` in a session of its own; on a timeout or over MAX_RSS the
    whole process group is killed (Dask workers too). Returns a CompletedProcess whose returncode is None
    after a kill; ``watch`` (a list) receives 'hang', 'over-memory' or 'orphan'."""
    watch = [] if watch is None else watch
    proc = subprocess.Popen([sys.executable, "-m", "redkin.cli", *args], cwd=d, env=_env(d), text=True,
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)
    _LIVE.add(proc.pid)
    t0 = time.perf_counter()
    while True:
        try:
            out, err = proc.communicate(timeout=0.5)
            break
        except subprocess.TimeoutExpired:
            if _STOP.is_set():
                watch.append("interrupted")
            elif time.perf_counter() - t0 > timeout:
                watch.append("hang")
            elif sum(r for _, r in _group(proc.pid)) > MAX_RSS:
                watch.append("over-memory")
            else:
                continue
            _kill_group(proc.pid)
            out, err = proc.communicate()
            _LIVE.discard(proc.pid)
            return subprocess.CompletedProcess(proc.args, None, out, err)
    for _ in range(25):  # the command ended: its helpers (Dask workers) must end within 5 s too
        if not _group(proc.pid):
            break
        time.sleep(0.2)
    else:
        watch.append("orphan")
        _kill_group(proc.pid)
    _LIVE.discard(proc.pid)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def _meets(expect: str, case: Case, p, err_lines: list[str]) -> bool:
    if expect == "error":
        return p.returncode == 2 and len(err_lines) == 1
    if expect == "fail":
        return p.returncode == 1
    if expect == "ok":
        return p.returncode == 0
    text = {"stdout": p.stdout, "stderr": p.stderr, "both": p.stdout + "\n" + p.stderr}[case.flag_in]
    return p.returncode in (0, 1) and re.search(case.flag, text, re.I) is not None


def classify(case: Case, p, d: Path, before: dict, watch: list) -> str:
    """The outcome class of one run (see the module docstring)."""
    if "Traceback" in p.stderr:
        return "traceback"
    if watch and watch[0] in ("hang", "over-memory"):
        return watch[0]
    if any(not (d / f).exists() or (d / f).read_bytes() != before[f] for f in case.files):
        return "file-lost"
    found = next(filter(None, (CHECKS[k](d, case, p) for k in case.check.split("+") if k)), None)
    if found:
        return found
    if p.returncode is not None and p.returncode < 0:
        return "crash"
    if p.returncode == 3:
        return "internal-error"
    if "orphan" in watch:
        return "orphan"
    err_lines = [s for s in p.stderr.strip().splitlines() if s.strip() and "%|" not in s and "it/s" not in s]
    alts = case.expect.split("|")
    if any(_meets(e, case, p, err_lines) for e in alts):
        return "as-expected"
    if p.returncode == 2 and "error" in alts:
        return "multi-line-error"
    if p.returncode in (0, 1) and "flag" in alts:
        return "missing-flag"
    return "wrong-exit"


def run_case(case: Case, timeout: float, scale: float = 1.0) -> Outcome:
    if _STOP.is_set():
        return Outcome(case, "interrupted", None, "", 0.0)
    with tempfile.TemporaryDirectory(prefix="case-", dir=_ROOT[0] if _ROOT else None) as tmp:
        d = Path(tmp)
        try:
            if case.setup == "models":
                (d / "models").mkdir()
                _model_files(d / "models")
            elif case.setup in SETUPS20:
                SETUPS20[case.setup](d, case)
            elif case.setup:
                SETUPS[case.setup](d)
        except Exception as exc:  # noqa: BLE001 - a setup that cannot be made is reported, not raised
            return Outcome(case, "setup-failed", None, f"{exc.__class__.__name__}: {exc}", 0.0)
        before = {f: (d / f).read_bytes() for f in case.files}
        t0 = time.perf_counter()
        watch: list[str] = []
        p = _redkin(d, case.args, (case.timeout or timeout) * scale, watch)
        dt = time.perf_counter() - t0
        try:
            kind = classify(case, p, d, before, watch)
        except Exception as exc:  # noqa: BLE001
            return Outcome(case, "check-failed", p.returncode, f"{exc.__class__.__name__}: {exc}", dt)
        return Outcome(case, kind, p.returncode, p.stderr.strip(), dt)


def _which_redkin() -> str:
    """The redkin the runs import (``python -c 'import redkin'`` with this environment)."""
    p = subprocess.run([sys.executable, "-c", "import redkin; print(redkin.__file__, redkin.__version__)"],
                       capture_output=True, text=True, env=dict(os.environ), timeout=120)
    return p.stdout.strip() or p.stderr.strip()[-200:]


def _line(o: Outcome) -> str:
    last = o.stderr.strip().splitlines()[-1] if o.stderr.strip() else ""
    store = f"  [store: {o.case.meta['damage']}]" if "damage" in o.case.meta else ""
    return (f"{o.kind:16s} exit {o.code}  {o.seconds:6.1f} s  redkin {' '.join(o.case.args)}{store}  "
            f"(expected {o.case.expect})  {last[:160]}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--timeout", type=float, default=60.0, help="seconds before a case counts as a hang")
    ap.add_argument("--timeout-scale", type=float, default=1.0, help="multiply every timeout (a case's own too) "
                    "by this on a loaded machine")
    ap.add_argument("--filter", default="", help="only cases whose command line contains this text")
    ap.add_argument("--surface", default="", help="only cases whose surface contains this text ('basic': "
                    "the original suite)")
    ap.add_argument("--src", default="", help="a source tree whose redkin to run (prepended to PYTHONPATH); "
                    "default: the redkin this Python imports (PYTHONPATH as set)")
    ap.add_argument("--report", default="", help="also write every case's outcome, one line each, to this file")
    ap.add_argument("--list", action="store_true", help="list the cases and exit")
    args = ap.parse_args()
    if args.src:
        src = str(Path(args.src).resolve())
        os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [src, os.environ.get("PYTHONPATH", "")]))
        sys.path.insert(0, src)
    todo = [c for c in cases() if args.filter in " ".join(c.args) and args.surface in c.surface]
    if args.list:
        for c in todo:
            print(c.expect.ljust(14), f"[{c.surface}]".ljust(40), "redkin", " ".join(c.args))
        print(f"{len(todo)} cases")
        return 0
    print(f"redkin under test: {_which_redkin()}", flush=True)

    def _terminate(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _terminate)
    t0 = time.perf_counter()
    _ROOT.append(Path(tempfile.mkdtemp(prefix="redkin-bad-")))
    pool = ThreadPoolExecutor(args.jobs)
    try:
        outcomes = list(pool.map(lambda c: run_case(c, args.timeout, args.timeout_scale), todo))
    except KeyboardInterrupt:
        _STOP.set()  # the runs are in sessions of their own: Ctrl-C does not reach them, this does
        for pgid in list(_LIVE):
            _kill_group(pgid)
        pool.shutdown(wait=True, cancel_futures=True)
        print("interrupted", file=sys.stderr)
        return 130
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        import shutil

        shutil.rmtree(_ROOT.pop(), ignore_errors=True)
    counts: dict[str, int] = {}
    for o in outcomes:
        counts[o.kind] = counts.get(o.kind, 0) + 1
    bad = [o for o in outcomes if o.kind != "as-expected"]
    for o in bad:
        print(_line(o))
    surfaces: dict[str, dict[str, int]] = {}
    for o in outcomes:
        row = surfaces.setdefault(o.case.surface, {})
        row[o.kind] = row.get(o.kind, 0) + 1
    per = ["per surface:"] + [f"  {name:40s} {sum(row.values()):4d} cases: "
                              + ", ".join(f"{k} {v}" for k, v in sorted(row.items())) for name, row in surfaces.items()]
    wall = time.perf_counter() - t0
    summary = f"{len(outcomes)} cases in {wall:.0f} s: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))
    print("\n" + "\n".join(per) + "\n\n" + summary)
    if args.report:
        with open(args.report, "w", encoding="utf-8") as fh:
            fh.write(f"redkin under test: {_which_redkin()}\n")
            for o in outcomes:
                fh.write(f"[{o.case.surface}] " + _line(o) + "\n")
            fh.write("\n".join(per) + "\n\n" + summary + "\n")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
