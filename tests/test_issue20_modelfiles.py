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
    t0 = time.perf_counter()
    with pytest.raises(ModelFileError, match=rf"many.toml: legs: 400 legs: at most {io.MAX_LEGS} in a model file"):
        load_model(path)
    assert time.perf_counter() - t0 < 1.0


def test_a_10_MB_file_of_24k_legs_is_refused_in_well_under_a_second(tmp_path):
    path = tmp_path / "huge.toml"
    block = legs_model(4).partition("[[legs]]")[2]
    text = legs_model(0) + ("[[legs]]" + block) * 6100  # 24 400 legs
    path.write_text(text)
    assert path.stat().st_size > 10_000_000
    t0 = time.perf_counter()
    with pytest.raises(ModelFileError, match=rf"huge.toml: {path.stat().st_size} bytes: a model file is at most 1048576"):
        load_model(path)
    assert time.perf_counter() - t0 < 0.3


def test_a_long_dotted_key_is_refused_before_parsing(tmp_path):
    """80 KB: one key of 40 000 parts (tomllib: ~40 s, the square of the parts)."""
    path = tmp_path / "dots.toml"
    path.write_text('name = "x"\n' + "a" + ".a" * 40_000 + " = 1\n")
    t0 = time.perf_counter()
    with pytest.raises(ModelFileError, match=rf"dots.toml: line 2: a dotted key of more than {io.MAX_KEY_PARTS} parts"):
        load_model(path)
    assert time.perf_counter() - t0 < 0.3


def test_many_table_headers_and_keys_are_refused_fast():
    headers = 'name = "x"\n' + "".join(f"[t{i}.a.a.a.a.a.a.a]\n" for i in range(40_000))
    keys = 'name = "x"\n' + "".join(f"k{i} = 1\n" for i in range(io.MAX_KEYS + 1))
    t0 = time.perf_counter()
    with pytest.raises(ModelFileError, match=rf"h.toml: 40000 table headers: at most {io.MAX_KEYS}"):
        model_from_toml(headers, "h.toml")
    with pytest.raises(ModelFileError, match=rf"k.toml: more than {io.MAX_KEYS} keys: at most {io.MAX_KEYS}"):
        model_from_toml(keys, "k.toml")
    assert time.perf_counter() - t0 < 1.5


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
