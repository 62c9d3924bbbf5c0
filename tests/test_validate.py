"""One validator per kind of input, used everywhere (issue 21): a value gets the same answer through
the command line, a model file and the Python API.

The rule (:mod:`redkin.validate`): a count or a seed is an integer (``int`` or a NumPy integer).
``3.0``, ``"3"``, ``True`` and ``None`` are refused by the API and in a model file; the command line
reads its text with the same rule (``--poses 3.0`` and ``--poses 1e3`` are refused, ``--poses 3``
is 3). A refusal names the field in the caller's terms and the expected form; an acceptance gives
the same result on every path.
"""

from __future__ import annotations

import json
from importlib.resources import files

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from redkin import cli, validate
from redkin.analysis.monte_carlo import simulate_workspace
from redkin.cases import trajectory_samples
from redkin.cases.paper import paper_trajectory
from redkin.errors import InputError
from redkin.io import ModelFileError, load_model

EXPECTED = "expected an integer in"


def run(capsys, argv):
    """cli.main(argv) -> (exit code, stdout, stderr); argparse's SystemExit counted as its code."""
    try:
        code = cli.main(list(argv))
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def refused_on_one_line(capsys, argv, option):
    code, _, err = run(capsys, argv)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, err
    assert option in lines[0] and EXPECTED in lines[0], lines[0]
    return lines[0]


def model_file(tmp_path, samples: str):
    """Model A with its trajectory 'paper' sampled ``samples`` times (the text as written in the file)."""
    text = (files("redkin.models") / "A.toml").read_text()
    assert text.count("samples = 401") == 1
    path = tmp_path / "A3.toml"
    path.write_text(text.replace("samples = 401", f"samples = {samples}"))
    return path


# ----------------------------------------------------------------- the same value on every path


@pytest.mark.parametrize("written", ["3.0", '"3"'])
def test_trajectory_samples_3_0_and_the_string_3_are_refused_on_every_path(A, tmp_path, capsys, written):
    """samples: a count of time samples. A model file's ``samples = 3.0`` / ``"3"``, the API's
    samples=3.0 / "3" and the command line's --samples 3.0 are each refused, naming the field (on the
    command line every value is text: --samples 3 is the integer 3, the next test)."""
    with pytest.raises(ModelFileError, match=rf"^.*A3\.toml: trajectories\.paper\.samples: {EXPECTED} 2\.\."):
        load_model(model_file(tmp_path, written))
    value = 3.0 if written == "3.0" else "3"
    spec = A.trajectories["paper"]
    with pytest.raises(InputError, match=rf"^samples: {EXPECTED} 2\.\."):
        trajectory_samples(A, spec, value)
    with pytest.raises(InputError, match=rf"^samples: {EXPECTED} 2\.\."):
        paper_trajectory(A.windows["paper"], value)
    if written == "3.0":
        refused_on_one_line(capsys, ["control-mode", "A", "--trajectory", "paper", "--samples", "3.0"], "--samples")


def test_trajectory_samples_3_is_the_same_3_samples_on_every_path(A, tmp_path, capsys):
    from_file = load_model(model_file(tmp_path, "3"))
    assert from_file.trajectories["paper"].samples == 3
    t_file, p_file = trajectory_samples(from_file, from_file.trajectories["paper"])
    t_api, p_api = trajectory_samples(A, A.trajectories["paper"], 3)
    t_np, _ = trajectory_samples(A, A.trajectories["paper"], np.int64(3))
    code, out, err = run(capsys, ["control-mode", "A", "--trajectory", "paper", "--samples", "3", "--json"])
    assert code == 0, err
    t_cli = json.loads(out)["t"]
    np.testing.assert_array_equal(t_file, [0.0, 2.0, 4.0])  # 3 uniform samples of Eq. (33)'s t in [0, 4] s
    for t in (t_api, t_np, t_cli):
        np.testing.assert_array_equal(t, t_file)
    np.testing.assert_array_equal(p_api, p_file)


def test_poses_3_0_is_refused_by_the_cli_and_the_api(A, capsys):
    window = A.windows["paper"]
    for value in (3.0, np.float64(3.0), "3", True):
        with pytest.raises(InputError, match=rf"^n_poses \(poses\): {EXPECTED} 1\.\."):
            simulate_workspace(A, window, n_poses=value, n_draws=2)
    for text in ("3.0", "1e3", "three", ""):
        refused_on_one_line(capsys, ["simulate", "workspace", "A", "--poses", text], "--poses")


def test_poses_3_is_the_same_simulation_through_the_cli_and_the_api(A, capsys):
    code, out, err = run(capsys, ["simulate", "workspace", "A", "--poses", "3", "--draws", "2", "--seed", "1", "--json"])
    assert code == 0, err
    res = json.loads(out)
    lo, hi = res["window"]["lower"], res["window"]["upper"]
    for n in (3, np.int32(3)):
        s = simulate_workspace(A, (lo, hi), n_poses=n, n_draws=2, seed=1).summary()
        assert res["poses"] == 3 and res["valid_poses"] == 3
        assert res["summary"]["mean"]["length_um"] == pytest.approx(s["per_pose_rms"]["mean"]["length"] * 1e6, rel=1e-12)


def test_seed_3_0_is_refused_by_the_cli_and_the_api(A, capsys):
    with pytest.raises(InputError, match=rf"^seed: {EXPECTED} 0\.\.2\*\*63-1, got 3\.0$"):
        simulate_workspace(A, A.windows["paper"], n_poses=2, n_draws=2, seed=3.0)
    refused_on_one_line(capsys, ["simulate", "workspace", "A", "--poses", "2", "--seed", "3.0"], "--seed")


def test_threads_3_0_is_refused_by_the_api_the_environment_and_the_cli(monkeypatch, capsys):
    from redkin.kernels.backend import set_threads, threads

    with pytest.raises(InputError, match=rf"^threads: expected an integer >= 1, got 3\.0$"):
        set_threads(3.0)
    set_threads(np.int64(1))
    try:
        assert threads() == 1
    finally:
        set_threads(None)
    monkeypatch.setenv("REDKIN_THREADS", "3.0")
    with pytest.raises(InputError, match=r"^REDKIN_THREADS: expected an integer >= 1, got '3\.0'$"):
        threads()
    monkeypatch.delenv("REDKIN_THREADS")
    code, _, err = run(capsys, ["--threads", "3.0", "info", "A"])
    assert code == 2 and "--threads: expected an integer >= 1, got '3.0'" in err


def test_a_grid_spec_3_0_is_refused_as_text_and_as_a_number():
    from redkin.explore.samplers import grid_counts

    names = ("a", "b")
    assert grid_counts("3", names) == grid_counts(3, names) == grid_counts([3, 3], names) == (3, 3)
    for spec in ("3.0", 3.0, [3.0, 3], "a=3.0"):
        with pytest.raises(InputError, match=rf"^grid( \(a\))?: {EXPECTED} 1\.\.10\*\*6"):
            grid_counts(spec, names)


def test_physics_counts_3_0_are_refused_by_the_cli_and_the_api(A, capsys):
    pytest.importorskip("mujoco")
    from redkin.physics import run_size

    with pytest.raises(InputError, match=rf"^draws: {EXPECTED} 1\.\.10000, got 3\.0$"):
        run_size(A, 3, 3, 3.0)
    with pytest.raises(InputError, match=rf"^kin_poses: {EXPECTED} 1\.\.10000, got '3'$"):
        run_size(A, "3", 3, 3)
    assert run_size(A, np.int64(3), 3, 3) == (3, 3, 3)
    code, _, err = run(capsys, ["physics", "A", "--poses", "3.0"])
    assert code == 2 and f"--poses: expected an integer >= 1, got '3.0'" in err


# ----------------------------------------------------------------- the rule itself

NOT_INTEGERS = [3.0, np.float64(3.0), 2.5, "3", b"3", True, np.bool_(True), None, [3], np.array(3), 3 + 0j, float("nan")]


@pytest.mark.parametrize("value", NOT_INTEGERS, ids=repr)
def test_count_refuses_every_value_that_is_not_an_integer(value):
    with pytest.raises(InputError, match=rf"^poses: {EXPECTED} 1\.\.10\*\*9, got "):
        validate.count(value, "poses")


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.one_of(st.integers(-10**12, 10**12), st.floats(allow_nan=True, allow_infinity=True)),
       st.integers(-5, 5), st.one_of(st.none(), st.integers(0, 10**6)))
def test_text_and_number_get_the_same_answer(value, lower, upper):
    """count_text(text of x) and count(x): both accept with the same integer, or both refuse with the
    same message apart from the value shown (the text in quotes)."""
    def answer(f, v):
        try:
            return "ok", f(v, "n", lower, upper)
        except InputError as exc:
            return "refused", str(exc).rsplit(", got ", 1)[0]

    number = answer(validate.count, value)
    assert answer(validate.count_text, repr(value)) == number
    assert answer(validate.count_text, f" {value!r}\n") == number  # blanks around the digits are no part of the value
    if number[0] == "ok":
        assert type(value) is int and type(number[1]) is int and number[1] == value
        assert lower <= value and (upper is None or value <= upper)
    else:
        assert type(value) is float or value < lower or (upper is not None and value > upper)


def test_count_text_reads_the_digits_of_an_integer_and_nothing_else():
    assert validate.count_text("+7", "n") == 7 and validate.count_text("1_000", "n") == 1000
    for text in ("3.", "1e3", "0x10", "1__0", "_1", "٣", "3 4", "", "inf"):  # "٣": an Arabic-Indic digit 3
        with pytest.raises(InputError, match=rf"^n: {EXPECTED} 1\.\.10\*\*9, got "):
            validate.count_text(text, "n")


def test_bounds_are_shown_as_written():
    for upper, shown in ((10**6, "10**6"), (10_000, "10000"), (2**63 - 1, "2**63-1"), (123_456_789, "123456789")):
        with pytest.raises(InputError, match=rf"^n: expected an integer in 1\.\.{shown.replace('*', r'[*]')}, got 0$"):
            validate.count(0, "n", 1, upper)
