"""Issue 20, report area: the work a model file can cause is bounded before the work, and model
files that crashed with an internal error are refused (or work) with one line naming the field."""

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

import redkin
from redkin import io
from redkin.io import ModelFileError, load_model, model_from_toml

SHIPPED = Path(redkin.__file__).parent / "models"


def cli(*args, cwd=None, timeout=120):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    return subprocess.run([sys.executable, "-m", "redkin.cli", *args], capture_output=True, text=True, timeout=timeout,
                          cwd=cwd, env=env)


def legs_model(count: int) -> str:
    """Shipped model A without its [design] (it names legs 1-4), its four legs repeated to ``count``."""
    text = (SHIPPED / "A.toml").read_text()
    head, _, legs = text.partition("[[legs]]")
    head = re.sub(r"\[design[^\n]*\n(?:[^\[\n][^\n]*\n|\n)*", "", head)
    head = re.sub(r"theta = [^\n]*\n", "", head)  # one weight per leg
    blocks = ["[[legs]]" + b for b in legs.split("[[legs]]")]
    out = [head]
    for k in range(count):
        out.append(re.sub(r'name = "chain (\d)"', f'name = "leg {k + 1}"', blocks[k % 4]))
    return "".join(out)


# ---------------------------------------------------------------- bounds before the work


def test_the_repeated_leg_model_loads_at_the_limit():
    """The generator is sound: 8 and MAX_LEGS legs load (so a refusal above is the bound, not the file)."""
    assert load_model_text(legs_model(8)).m == 8
    assert load_model_text(legs_model(io.MAX_LEGS)).m == io.MAX_LEGS


def load_model_text(text):
    return model_from_toml(text, origin="many.toml")


def test_400_legs_are_refused_up_front_with_the_limit(tmp_path):
    path = tmp_path / "many.toml"
    path.write_text(legs_model(400))
    t0 = time.thread_time()  # this thread's CPU: not the wall clock of a loaded machine, nor threads left running
    with pytest.raises(ModelFileError, match=rf"many.toml: legs: 400 legs: at most {io.MAX_LEGS} in a model file"):
        load_model(path)
    assert time.thread_time() - t0 < 1.0


def test_a_10_MB_file_of_24k_legs_is_refused_in_well_under_a_second(tmp_path):
    path = tmp_path / "huge.toml"
    block = legs_model(4).partition("[[legs]]")[2]
    text = legs_model(0) + ("[[legs]]" + block) * 6100  # 24 400 legs
    path.write_text(text)
    assert path.stat().st_size > 10_000_000
    t0 = time.thread_time()  # this thread's CPU: not the wall clock of a loaded machine, nor threads left running
    with pytest.raises(ModelFileError, match=rf"huge.toml: {path.stat().st_size} bytes: a model file is at most 1048576"):
        load_model(path)
    assert time.thread_time() - t0 < 0.3


def hexa_legs_model(count: int) -> str:
    """hexa8 (6 DOF) without its theta, its eight legs repeated to ``count``."""
    head, _, legs = (SHIPPED / "hexa8.toml").read_text().partition("[[legs]]")
    head = re.sub(r"theta = [^\n]*\n", "", head)
    blocks = ["[[legs]]" + b for b in legs.split("[[legs]]")]
    return head + "".join(re.sub(r'name = "leg \d"', f'name = "L{k + 1}"', blocks[k % 8]) for k in range(count))


def test_too_many_counterparts_are_refused_up_front():
    """64 legs of a 6-DOF machine: C(64, 6) = 74 974 368 counterparts (an LFNI at one pose ran for minutes)."""
    t0 = time.thread_time()  # this thread's CPU: not the wall clock of a loaded machine, nor threads left running
    with pytest.raises(ModelFileError, match=r"^h.toml: legs: 64 actuated legs for n = 6 pose coordinates give 74974368 "
                                             rf"counterparts \(n-leg subsets, Eq. 26\): at most {io.MAX_COUNTERPARTS} in a model file$"):
        model_from_toml(hexa_legs_model(64), "h.toml")
    assert time.thread_time() - t0 < 1.0
    assert model_from_toml(hexa_legs_model(20), "h.toml").m == 20  # C(20, 6) = 38 760


def test_a_long_dotted_key_is_refused_before_parsing(tmp_path):
    """80 KB: one key of 40 000 parts (tomllib: ~40 s, the square of the parts)."""
    path = tmp_path / "dots.toml"
    path.write_text('name = "x"\n' + "a" + ".a" * 40_000 + " = 1\n")
    t0 = time.thread_time()  # this thread's CPU: not the wall clock of a loaded machine, nor threads left running
    with pytest.raises(ModelFileError, match=rf"dots.toml: line 2: a dotted key of more than {io.MAX_KEY_PARTS} parts"):
        load_model(path)
    assert time.thread_time() - t0 < 0.3


def test_many_table_headers_and_keys_are_refused_fast():
    headers = 'name = "x"\n' + "".join(f"[t{i}.a.a.a.a.a.a.a]\n" for i in range(40_000))
    keys = 'name = "x"\n' + "".join(f"k{i} = 1\n" for i in range(io.MAX_KEYS + 1))
    t0 = time.thread_time()  # this thread's CPU: not the wall clock of a loaded machine, nor threads left running
    with pytest.raises(ModelFileError, match=rf"h.toml: 40000 table headers: at most {io.MAX_KEYS}"):
        model_from_toml(headers, "h.toml")
    with pytest.raises(ModelFileError, match=rf"k.toml: more than {io.MAX_KEYS} keys: at most {io.MAX_KEYS}"):
        model_from_toml(keys, "k.toml")
    assert time.thread_time() - t0 < 1.5


def test_nesting_and_joints_per_leg_are_bounded():
    deep = 'name = "x"\nx = ' + "[" * 20 + "1" + "]" * 20 + "\n"
    with pytest.raises(ModelFileError, match=rf"d.toml: tables and arrays nested more than {io.MAX_DEPTH} deep"):
        model_from_toml(deep, "d.toml")
    joint = '{ type = "R", point = [0.0, 0.6, 0.0], axis = [1.0, 0.0, 0.0] },\n'
    text = re.sub(r"joints = \[\n", "joints = [\n" + joint * 40, legs_model(4), count=1)
    with pytest.raises(ModelFileError, match=rf"j.toml: legs\[1\].joints: 43 joints: at most {io.MAX_JOINTS} in a leg"):
        model_from_toml(text, "j.toml")


def test_a_dotted_key_at_the_limit_and_shipped_files_load():
    ok = 'name = "x"\n' + "a" + ".a" * (io.MAX_KEY_PARTS - 1) + " = 1\n"
    with pytest.raises(ModelFileError, match="unknown field"):  # parsed: refused for its field, not its key
        model_from_toml(ok, "ok.toml")
    for name in io.shipped_models():
        load_model(SHIPPED / f"{name}.toml")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this platform")
def test_non_regular_files_are_refused_without_reading(tmp_path):
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)  # no writer: reading it would block forever
    t0 = time.perf_counter()
    with pytest.raises(ModelFileError, match=r"'.*pipe.toml' is a FIFO \(named pipe\), not a model file"):
        load_model(fifo)
    with pytest.raises(ModelFileError, match=r"'/dev/zero' is a character device, not a model file"):
        load_model("/dev/zero")
    link = tmp_path / "zero.toml"
    link.symlink_to("/dev/zero")
    with pytest.raises(ModelFileError, match=r"is a character device, not a model file"):
        load_model(link)
    with pytest.raises(ModelFileError, match=r"is a directory, not a model file"):
        load_model(tmp_path)
    assert time.perf_counter() - t0 < 1.0


def test_cli_refuses_a_fifo_model_in_one_line(tmp_path):
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    proc = cli("info", str(fifo), timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().count("\n") == 0 and "is a FIFO (named pipe), not a model file" in proc.stderr


# ---------------------------------------------------------------- internal errors that were model-file errors


def _with_rigid(after_actuator: bool) -> str:
    """4-RRR with a rigid link first in leg 1's chain, or right after its actuated base revolute."""
    text = (SHIPPED / "4-RRR.toml").read_text()
    i = text.index("joints = [\n") + len("joints = [\n")
    if after_actuator:
        i = text.index("\n", i) + 1
    return text[:i] + '  { type = "rigid" },\n' + text[i:]


@pytest.mark.parametrize("after_actuator", [False, True], ids=["rigid-first", "rigid-after-actuator"])
def test_a_rigid_link_first_or_after_the_actuator_changes_nothing(after_actuator):
    """A rigid link has no coordinate: the planar RRR closed form skips it (it read the joint's
    axis/point: AttributeError, exit 3), and the GFNI is the shipped 4-RRR's."""
    from redkin.analysis.workspace import gfni

    model = model_from_toml(_with_rigid(after_actuator), "rigid.toml")
    shipped = load_model("4-RRR")
    assert gfni(model)[0].value == pytest.approx(gfni(shipped)[0].value, rel=1e-12)


def test_cli_info_of_a_rigid_link_after_the_actuator(tmp_path):
    path = tmp_path / "rigid.toml"
    path.write_text(_with_rigid(True))
    proc = cli("info", str(path))
    assert proc.returncode == 0, proc.stderr
    assert "mobility   3 DOF" in proc.stdout


def _chain_leg_with_mode() -> str:
    """A with a working-mode name on chain 1: an explicit pattern, the leg kept as a ChainLeg whose
    kernel form is the distance leg."""
    return (SHIPPED / "A.toml").read_text().replace('name = "chain 1"\n', 'name = "chain 1"\nmode = "up"\n', 1)


def test_info_of_a_chain_leg_under_an_explicit_pattern(tmp_path):
    """`'ChainLeg' object has no attribute 'has_axes'` (exit 3): the screw check uses the leg's distance form."""
    path = tmp_path / "mode.toml"
    path.write_text(_chain_leg_with_mode())
    proc = cli("info", str(path))
    assert proc.returncode == 0, proc.stderr
    assert "mobility   3 DOF" in proc.stdout and "twist system spanned by the pose rates: yes" in proc.stdout
    from redkin.report.study import mobility_result

    got, want = (mobility_result(m) for m in (model_from_toml(_chain_leg_with_mode(), "mode.toml"), load_model("A")))
    assert (got["dof"], got["twists"], got["chain_wrenches"]) == (want["dof"], want["twists"], want["chain_wrenches"]) == (
        3, want["twists"], want["chain_wrenches"])


def test_mjcf_export_of_a_chain_leg_under_an_explicit_pattern_and_of_a_chain_model():
    pytest.importorskip("mujoco")
    import mujoco

    from redkin.physics import to_mjcf

    assert to_mjcf(model_from_toml(_chain_leg_with_mode(), "mode.toml")) == to_mjcf(load_model("A"))
    # one exporter for every model (issue 22): chain legs without a distance form are written as their chains
    xml = to_mjcf(load_model("3-PRS"))
    assert mujoco.MjModel.from_xml_string(xml).nu == 2 * load_model("3-PRS").m  # a servo and a motor per actuator


def test_study_of_a_model_without_workspace_says_why_each_section_does_not_apply(tmp_path):
    """'NoneType' object has no attribute 'lower' in the control step: now one line per section."""
    from redkin.report.study import run_models_study

    text = (SHIPPED / "4-RRR.toml").read_text()
    text = text[: text.index("[workspace]")] + text[text.index("[poses]"):]
    model = model_from_toml(text, "nows.toml")
    assert model.workspace is None
    steps = ["gfni", "optimize", "workspace_mc", "control", "physics"]
    study, results, code = run_models_study([model], tmp_path / "o", quick=True, progress=False, steps=steps)
    assert code == 0
    for name in steps:
        step = results["steps"][name]
        if step["status"] == "skipped":  # physics without the sim extra
            continue
        # the physics check draws its poses in the box: without one it is not judged, never "ok" (issue 22)
        assert step["status"] == ("not judged" if name == "physics" else "ok"), (name, step["error"])
        assert "the model file has no [workspace] table" in step["not_applicable"]["4-RRR"], name
    assert "has no [workspace] table" in (tmp_path / "o" / "report.html").read_text()


# ---------------------------------------------------------------- actuator ranges in the wrong unit


def _leg_range(model: str, leg: int, text_range: str) -> str:
    parts = (SHIPPED / f"{model}.toml").read_text().split("[[legs]]")
    parts[leg] = re.sub(r"range = \[[^\]]*\]", f"range = {text_range}", parts[leg], count=1)
    return "[[legs]]".join(parts)


def test_a_revolute_range_in_degrees_is_refused_with_the_unit(tmp_path):
    path = tmp_path / "deg.toml"
    path.write_text(_leg_range("4-RRR", 2, "[-90, 90]"))
    proc = cli("info", str(path))
    assert proc.returncode == 2
    assert proc.stderr.strip() == (f"redkin info: error: {path}: legs[2].range: expected radians within [-2 pi, 2 pi] "
                                   "(revolute actuator), got [-90, 90]: degrees?")


@pytest.mark.parametrize("text_range, ok", [("[-6.283, 6.283]", True), ("[-1.0, 6.2832]", False), ("[-6.2832, 1.0]", False)])
def test_the_revolute_range_bound_is_two_pi(text_range, ok):
    text = _leg_range("4-RRR", 1, text_range)
    if ok:
        assert model_from_toml(text, "r.toml").strokes[0].tolist() == [-6.283, 6.283]
    else:
        with pytest.raises(ModelFileError, match=r"r.toml: legs\[1\].range: expected radians within \[-2 pi, 2 pi\]"):
            model_from_toml(text, "r.toml")


def test_a_prismatic_range_in_millimetres_is_refused_with_the_unit():
    with pytest.raises(ModelFileError, match=r"^p.toml: legs\[1\].range: expected metres within \[-100, 100\] \(prismatic "
                                             r"actuator\), got \[-300, 500\]: millimetres\?$"):
        model_from_toml(_leg_range("3-PRS", 1, "[-300, 500]"), "p.toml")
    with pytest.raises(ModelFileError, match=r"^s.toml: legs\[3\].stroke: expected metres within \[-100, 100\]"):
        io.model_from_dict(_distance_doc(stroke=[480.0, 800.0]), "s.toml")


def _distance_doc(stroke):
    """Model A in the three-letter form (legs with base, platform, stroke), leg 3's stroke replaced."""
    from redkin.io import model_to_dict

    doc = model_to_dict(load_model("A"), legs_as="distance")
    doc["legs"][2]["stroke"] = stroke
    return doc


# ---------------------------------------------------------------- a file named like a shipped model


def test_a_file_named_like_a_shipped_model_is_named_on_stderr(tmp_path):
    (tmp_path / "A").write_text(_leg_range("4-RRR", 2, "[-90, 90]"))  # a different (and bad) model
    shipped = cli("gfni", "A", "--json", cwd=tmp_path)
    assert shipped.returncode == 0, shipped.stderr
    assert shipped.stderr.strip() == ("redkin: note: 'A' is the shipped model A, not the file 'A' in this directory "
                                      "(write ./A for the file)")
    assert '"model": "A"' in shipped.stdout or '"A"' in shipped.stdout
    local = cli("gfni", "./A", cwd=tmp_path)
    assert local.returncode == 2 and "./A: legs[2].range" in local.stderr and "note" not in local.stderr
    alone = cli("gfni", "A", "--json", cwd=tmp_path / "..")  # no such file there: no note
    assert alone.returncode == 0 and "note" not in alone.stderr


# ---------------------------------------------------------------- make_model_files --check and NumPy versions


def _generator():
    import importlib.util

    root = Path(redkin.__file__).resolve().parents[2]  # the checkout of the redkin under test
    if not (root / "tools" / "make_model_files.py").exists():  # a copy of src/ alone (benchmarks/mutation.py)
        root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("make_model_files", root / "tools" / "make_model_files.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_check_tolerates_a_numpy_versions_last_digit_and_nothing_more():
    same_file = _generator().same_file
    line = '{ type = "P", axis = [-0.5144957554275263, 0.8574929257125443, 6.123233995736766e-17], value = 3 }\n'
    assert same_file(line, line.replace("0.8574929257125443", "0.8574929257125444"))  # numpy 2.4
    assert same_file(line, line.replace("6.123233995736766e-17", "0.0"))  # a round-off zero
    assert not same_file(line, line.replace("0.8574929257125443", "0.8574929257135443"))  # the 12th digit
    assert not same_file(line, line.replace("value = 3", "value = 4"))
    assert not same_file(line, line.replace('"P"', '"R"'))
    assert not same_file(line, line.replace("value = 3", "value = 3, limits = [0.0, 1.0]"))
    assert not same_file("# a comment 1.5\n" + line, "# a comment 1.5 m\n" + line)


def test_shipped_files_are_what_the_generator_writes_under_this_numpy():
    gen = _generator()
    t0 = time.perf_counter()
    assert gen.stale_files(gen.files()) == []
    assert time.perf_counter() - t0 < 30
