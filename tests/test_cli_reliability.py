"""The command line's front door: every bad input is one line and exit 2, before any work;
outputs are refused, never clobbered; runs without usable data exit 1.

The battery walks every command with bad numbers, NaN / inf, wrong and zero counts, bad
paths, unknown models and bad legs, in-process (fast) and, for one case per command, as a
real subprocess (exit status and stderr as a user sees them).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from redkin import cli
from redkin.cli import machine as cli_machine
from redkin.cli import options
from redkin.cli import values as cli_values
from redkin.cli import main
from redkin.outputs import MARKER, OutputPathError, atomic_directory, check_directory, check_file

HYPO = settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])


def run(capsys, argv):
    """main(argv) -> (exit code, stdout, stderr); argparse's SystemExit counted as its code."""
    try:
        code = main(list(argv))
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def assert_one_line_error(code, err, expected_code=2, match=None):
    assert code == expected_code, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert lines[0].startswith("redkin "), lines[0]
    if match is not None:
        assert match in lines[0], lines[0]


# ----------------------------------------------------------------- the battery

BAD_NUMBERS = ["x", "nan", "inf", "-inf", "1e999", "", ",,,", "0.6;0;0", "0x10,1,2"]
BAD_COUNTS = ["0", "-1", "1.5", "abc", "", "100000000000", "1e3"]
BAD_LEGS = ["0", "5", "1.5", "2,2,3", "-1,2,3", "a,b,c", ""]
BAD_MODELS = ["Z", "", "/nonexistent/model.toml", "."]


def _battery(tmp):
    """(argv, text the one line must contain) for every command."""
    cases = []
    for v in BAD_NUMBERS:
        cases += [(["ik", "A", f"--pose={v}"], "--pose"), (["lfni", "B", f"--pose={v}"], "--pose"),
                  (["info", "A", f"--pose={v}"], "--pose"),
                  (["fk", "A", f"--lengths={v}", "--legs", "2,3,4"], "--lengths"),
                  (["fk", "A", "--lengths=0.6,0.6,0.6", "--legs", "2,3,4", f"--start={v}"], "--start"),
                  (["gfni", "A", f"--step={v}"], "--step"), (["workspace", "A", f"--window={v}"], "--window"),
                  (["optimize", f"--start={v}"], "--start"),
                  (["simulate", "workspace", "A", f"--window={v}"], "--window")]
    cases += [(["ik", "A", "--pose", "0.6,0"], "--pose: expected 3"),
              (["fk", "A", "--lengths", "0.6,0.6", "--legs", "2,3,4"], "--lengths: expected 3"),
              (["fk", "A", "--lengths", "0.6,-0.6,0.6", "--legs", "2,3,4"], "--lengths"),
              (["fk", "A", "--lengths", "0.6,0", "--legs", "2,3"], "--legs"),
              (["gfni", "A", "--step", "0"], "--step"), (["gfni", "A", "--step", "-0.01"], "--step"),
              (["gfni", "A", "--step", "0.03"], "does not divide"),
              (["gfni", "A", "--step", "1e-15"], "--max-memory"),
              (["workspace", "A", "--step", "1e-300"], "memory"),
              (["gfni", "A", "--window", "0.1,0.1,0.9"], "larger than the box"),
              (["gfni", "A", "--window", "-0.1,0.1,0.1"], "--window"),
              (["gfni", "A", "--max-memory", "lots"], "--max-memory"),
              (["gfni", "A", "--max-memory", "-1G"], "--max-memory"),
              (["optimize", "--bounds", "1:0.5,0.2:0.6,0.6:1.8,0.35:1.05"], "lower > upper"),
              (["optimize", "--bounds", "1,2"], "--bounds"), (["optimize", "--seed", "-3"], "--seed"),
              (["optimize", "--method", "best"], "--method"),
              (["simulate", "workspace", "A", "--errors", "cauchy:1e-4"], "--errors"),
              (["simulate", "workspace", "A", "--errors", "uniform:nan"], "--errors"),
              (["simulate", "workspace", "A", "--errors", "uniform:-1"], "--errors"),
              (["simulate", "workspace", "A", "--window", "0.6:0.5,0:0.1,0:0.1"], "lower > upper"),
              (["simulate", "workspace", "A", "--force", "1,2"], "--force"),
              (["simulate", "workspace", "A", "A", "--poses", "5"], "twice"),
              (["simulate", "trajectory", "hexa8"], "Eq. (33)"),
              (["control-mode", "A", "--step", "0.03"], "--step"),
              (["control-mode", "A", "--window", "1:0,0:1,0:1"], "--window"),
              # plot-lfni hexa8 is valid since issue #11 (slices of any n >= 2, axes named by the model)
              (["simulate", "workspace", "A", "--mode", "all-position", "--force", "2"], "--force"),
              (["lfni", "A", "--pose", "0.6,0,0", "--length", "-1"], "--length"),
              (["reproduce", "--seed", "x"], "--seed"), (["physics", "A", "--seed", "x"], "--seed")]
    for v in BAD_COUNTS:
        cases += [(["simulate", "workspace", "A", "--poses", v], "--poses"),
                  (["simulate", "workspace", "A", "--draws", v], "--draws"),
                  (["simulate", "trajectory", "A", "--runs", v], "--runs"),
                  (["simulate", "trajectory", "A", "--samples", v], "--samples")]
    for v in BAD_LEGS:
        cases += [(["fk", "A", "--lengths", "0.6,0.6,0.6", f"--legs={v}"], "--legs"),
                  (["simulate", "workspace", "A", f"--force={v}"], "--force")]
    for v in BAD_MODELS:
        for argv in (["info", v], ["ik", v, "--pose", "0.6,0,0"], ["lfni", v, "--pose", "0.6,0,0"],
                     ["fk", v, "--lengths", "0.6,0.6,0.6,0.6"], ["workspace", v], ["gfni", v], ["plot-lfni", v],
                     ["simulate", "workspace", v], ["simulate", "trajectory", v], ["control-mode", v], ["physics", v]):
            cases.append((argv, "MODEL" if v in ("", ".") else "model"))
    # output paths, all checked before any computation
    (tmp / "file.txt").write_text("user data")
    (tmp / "user").mkdir()
    (tmp / "user" / "notes.txt").write_text("user data")
    ro_file = str(tmp / "file.txt" / "x.npz")
    dir_commands = [["optimize"], ["reproduce", "--quick"], ["simulate", "workspace", "A", "--poses", "5"],
                    ["simulate", "trajectory", "A", "--runs", "2"], ["control-mode", "A"]]
    for base in dir_commands:
        cases += [(base + ["--out", ""], "--out: expected a path"),
                  (base + ["--out", str(tmp / "missing" / "d")], "does not exist"),
                  (base + ["--out", str(tmp / "file.txt")], "is a file"),
                  (base + ["--out", str(tmp / "user")], "--overwrite"),
                  (base + ["--out", str(tmp / "file.txt" / "d")], "not a directory")]
    for base, good in ((["workspace", "A"], "a.npz"), (["plot-lfni", "A"], "a.png")):
        cases += [(base + ["--out", ""], "--out: expected a path"),
                  (base + ["--out", str(tmp / "missing" / good)], "does not exist"),
                  (base + ["--out", str(tmp / "user")], "is a directory"),
                  (base + ["--out", str(tmp / "file.txt")], "--out: expected a file name ending in"),
                  (base + ["--out", ro_file.replace("x.npz", good)], "not a directory")]
    long = str(tmp / ("a" * 5000))
    cases += [(["workspace", "A", "--out", long + ".npz"], "--out"), (["optimize", "--out", long], "--out"),
              (["info", "a" * 5000], "MODEL"), (["optimize", "--out", "."], "current directory"),
              (["reproduce", "--out", str(tmp)], "current directory"), (["info", str(tmp / "file.txt")], "TOML")]
    (tmp / "exists.npz").write_bytes(b"user data")
    (tmp / "exists.png").write_bytes(b"user data")
    cases += [(["workspace", "A", "--out", str(tmp / "exists.npz")], "--overwrite"),
              (["plot-lfni", "A", "--out", str(tmp / "exists.png")], "--overwrite")]
    return cases


def test_every_command_bad_input_is_one_line_exit_2(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cases = _battery(tmp_path)
    failures = []
    for argv, match in cases:
        code, _, err = run(capsys, argv)
        lines = err.strip().splitlines()
        if code != 2 or len(lines) != 1 or "Traceback" in err or match.lower() not in err.lower():
            failures.append((argv, code, err.strip()[:300]))
    assert not failures, f"{len(failures)} of {len(cases)} cases:\n" + "\n".join(map(str, failures))
    # nothing of the user's was touched
    assert (tmp_path / "file.txt").read_text() == "user data"
    assert (tmp_path / "user" / "notes.txt").read_text() == "user data"
    assert (tmp_path / "exists.npz").read_bytes() == b"user data"
    assert not [p for p in tmp_path.iterdir() if "redkin-tmp" in p.name]


SUBPROCESS_CASES = [  # one per command and kind (the in-process battery above has the rest)
    ["info", "Z"], ["fk", "A", "--lengths", "0.6,0.6,0.6", "--legs", "2,2,3"], ["lfni", "A", "--pose", "0.6,nan,0"],
    ["gfni", "A", "--step", "1e-15"], ["plot-lfni", "A", "--out", "/nonexistent/f.png"],
    ["optimize", "--out", "/nonexistent/d"], ["reproduce", "--out", ""], ["simulate", "workspace", "A", "--poses", "0"],
    ["control-mode", "A", "--step", "0"], ["fk", "A"],
]


def test_subprocess_bad_input_exit_2_one_line(tmp_path):
    """As the user sees it: a real process per command, exit 2 and exactly one line on stderr."""
    env = {**os.environ, "PYTHONWARNINGS": "default"}
    procs = []
    for argv in SUBPROCESS_CASES:
        procs.append((argv, subprocess.Popen([sys.executable, "-m", "redkin.cli", *argv], cwd=tmp_path, env=env,
                                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)))
    bad = []
    for argv, proc in procs:
        out, err = proc.communicate(timeout=120)
        if proc.returncode != 2 or len(err.strip().splitlines()) != 1 or "Traceback" in err:
            bad.append((argv, proc.returncode, err))
    assert not bad, bad
    assert list(tmp_path.iterdir()) == []


def test_messages_name_the_right_option_and_count_legs_from_1(capsys):
    code, _, err = run(capsys, ["simulate", "workspace", "A", "--force", "0"])
    assert_one_line_error(code, err, match="--force")
    assert "--legs" not in err
    code, _, err = run(capsys, ["fk", "A", "--lengths", "0.6,0.6,0.6", "--legs", "2,2,3"])
    assert_one_line_error(code, err, match="leg 2 appears twice")
    code, _, err = run(capsys, ["fk", "A", "--lengths", "0.6,0.6,0.6", "--legs", "1,4,4"])
    assert_one_line_error(code, err, match="leg 4 appears twice")


# ----------------------------------------------------------------- parsers (hypothesis)

text = st.text(alphabet=st.characters(blacklist_categories=("Cs",)), max_size=40)
numberish = st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.integers().map(str),
                               st.sampled_from(["", "nan", "inf", "1e999", "-0", "x", " ", ":"])), max_size=6).map(",".join)


@HYPO
@given(s=st.one_of(text, numberish), count=st.one_of(st.none(), st.integers(1, 6)))
def test_floats_parser_only_raises_cli_error(s, count):
    try:
        values = cli_values.parse_floats(s, "--pose", count)
    except cli.CLIError as exc:
        assert "--pose" in str(exc) and "\n" not in str(exc)
        return
    assert np.isfinite(values).all() and values.size >= 1 and (count is None or values.size == count)


@HYPO
@given(s=st.one_of(text, numberish), m=st.integers(1, 8))
def test_legs_parser(s, m):
    try:
        legs = cli_values.parse_legs(s, m, "--force")
    except cli.CLIError as exc:
        assert str(exc).startswith("--force:")
        return
    assert len(set(legs)) == len(legs) and all(0 <= i < m for i in legs)
    assert [i + 1 for i in legs] == [int(float(x)) for x in s.replace(" ", "").split(",") if x != ""]


@HYPO
@given(s=st.one_of(text, st.lists(st.tuples(numberish, numberish), max_size=4).map(
    lambda ps: ",".join(f"{a}:{b}" for a, b in ps))))
def test_ranges_and_errors_parsers(s):
    try:
        lo, hi = cli_values.parse_ranges(s, "--bounds", 4, "0.3:0.9,...")
        assert lo.shape == hi.shape == (4,) and np.isfinite(lo).all() and np.isfinite(hi).all()
    except cli.CLIError as exc:
        assert str(exc).startswith("--bounds")
    try:
        model = cli_values.parse_errors(s)
        assert model.scale > 0 and np.isfinite(model.scale)
    except cli.CLIError as exc:
        assert str(exc).startswith("--errors")


@HYPO
@given(s=text)
def test_count_seed_size_parsers(s):
    for parse, name in ((options.count_type("--poses", 1000), "count"), (options.seed_type, "seed"), (options.size_type, "size")):
        try:
            value = parse(s)
        except argparse.ArgumentTypeError as exc:
            assert "\n" not in str(exc)
            continue
        assert isinstance(value, int) and value >= (1 if name != "seed" else 0)


@HYPO
@given(s=text, overwrite=st.booleans())
def test_output_checks_only_raise_output_path_error(s, overwrite, tmp_path):
    for check in (lambda: check_file(s, "--out", (".npz", ".csv"), overwrite), lambda: check_directory(s, "--out", overwrite)):
        try:
            check()
        except OutputPathError as exc:
            assert str(exc).startswith("--out")


@settings(max_examples=25, deadline=None, derandomize=True)
@given(pose=st.one_of(text, numberish), command=st.sampled_from(["ik", "lfni", "info"]))
def test_pose_commands_never_traceback(pose, command):
    """Random --pose text: exit 0 with a result, 1 with a pose flagged unreachable, or 2 with one line; nothing else."""
    import contextlib
    import io

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main([command, "A", f"--pose={pose}"])
        except SystemExit as exc:
            code = exc.code
    assert code in (0, 1, 2), err.getvalue()
    if code == 1:  # ik / lfni of a pose the machine cannot take (issue #20: ik exits 1 as lfni does)
        assert command in ("ik", "lfni") and "UNREACHABLE" in out.getvalue() and not err.getvalue()
    if code == 2:
        assert len(err.getvalue().strip().splitlines()) == 1 and "Traceback" not in err.getvalue()


# ----------------------------------------------------------------- outputs: refuse, replace, check first


def test_existing_file_refused_without_overwrite_and_replaced_with_it(capsys, tmp_path):
    target = tmp_path / "grid.csv"
    target.write_text("user data")
    code, _, err = run(capsys, ["workspace", "A", "--out", str(target)])
    assert_one_line_error(code, err, match="--overwrite")
    assert target.read_text() == "user data"
    code, _, err = run(capsys, ["workspace", "A", "--out", str(target), "--overwrite"])
    assert code == 0, err
    assert target.read_text().startswith("z,beta,gamma,lfni")  # the model's coordinates name the columns
    assert sorted(p.name for p in tmp_path.iterdir()) == ["grid.csv"]  # no temporary left


def test_foreign_directory_refused_redkin_directory_replaced(capsys, tmp_path):
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("user data")
    argv = ["control-mode", "A", "--window", "paper"]
    code, _, err = run(capsys, argv + ["--out", str(foreign)])
    assert_one_line_error(code, err, match="not written by redkin")
    assert [p.name for p in foreign.iterdir()] == ["thesis.tex"]

    out = tmp_path / "cm"
    code, _, err = run(capsys, argv + ["--out", str(out)])
    assert code == 0, err
    first = sorted(p.name for p in out.iterdir())
    assert MARKER in first and "control_mode_A.png" in first
    (out / "stale.txt").write_text("from an older run")
    code, _, err = run(capsys, argv + ["--out", str(out)])  # redkin's own: replaced as a whole, no --overwrite
    assert code == 0, err
    assert sorted(p.name for p in out.iterdir()) == first
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cm", "mine"]  # no temporaries, no old copy

    code, _, err = run(capsys, argv + ["--out", str(foreign), "--overwrite"])
    assert code == 0, err
    assert not (foreign / "thesis.tex").exists() and (foreign / MARKER).exists()


def test_output_checked_before_any_computation(capsys, tmp_path, monkeypatch):
    import redkin.design
    import redkin.analysis.workspace

    def must_not_run(*a, **k):
        raise AssertionError("the computation ran before the output path was checked")

    monkeypatch.setattr(redkin.design, "optimize_design", must_not_run)
    monkeypatch.setattr(redkin.analysis.workspace, "evaluate_workspace", must_not_run)
    monkeypatch.setattr(redkin.analysis.workspace, "gfni", must_not_run)
    (tmp_path / "f").write_text("x")
    for argv in (["optimize", "--out", str(tmp_path / "f")], ["optimize", "--out", str(tmp_path / "no" / "d")],
                 ["workspace", "A", "--out", str(tmp_path / "g.txt")], ["plot-lfni", "A", "B", "--out", str(tmp_path)]):
        code, _, err = run(capsys, argv)
        assert_one_line_error(code, err, match="--out")


def test_read_only_location_is_refused(capsys, tmp_path, monkeypatch):
    import redkin.outputs

    real = os.access
    monkeypatch.setattr(redkin.outputs.os, "access", lambda p, mode: False if str(p) == str(tmp_path) else real(p, mode))
    for argv in (["optimize", "--out", str(tmp_path / "d")], ["workspace", "A", "--out", str(tmp_path / "a.npz")]):
        code, _, err = run(capsys, argv)
        assert_one_line_error(code, err, match="cannot write")
    assert list(tmp_path.iterdir()) == []


def test_read_only_directory_by_mode_is_refused(capsys, tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        for argv in (["optimize", "--out", str(ro / "d")], ["plot-lfni", "A", "--out", str(ro / "f.png")],
                     ["reproduce", "--out", str(ro / "r")]):
            code, _, err = run(capsys, argv)
            assert_one_line_error(code, err, match="cannot write")
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o755)


def test_atomic_directory_keeps_the_old_result_on_failure(tmp_path):
    out = tmp_path / "res"
    with atomic_directory(out) as d:
        (d / "results.json").write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_directory(out) as d:
            (d / "results.json").write_text("new, half written")
            raise RuntimeError("crash mid-run")
    assert (out / "results.json").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]
    with pytest.raises(KeyboardInterrupt):
        with atomic_directory(tmp_path / "fresh") as d:
            (d / "x").write_text("partial")
            raise KeyboardInterrupt
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


def test_atomic_directory_through_a_symlink_replaces_the_target_and_keeps_the_link(tmp_path):
    real = tmp_path / "data" / "res"
    real.parent.mkdir()
    with atomic_directory(real) as d:
        (d / "a").write_text("old")
    link = tmp_path / "res"
    link.symlink_to(real, target_is_directory=True)
    with atomic_directory(link) as d:
        (d / "a").write_text("new")
    assert link.is_symlink() and (link / "a").read_text() == "new" and (real / "a").read_text() == "new"
    assert sorted(p.name for p in real.parent.iterdir()) == ["res"]


# ----------------------------------------------------------------- failures reach the user as one line


@pytest.mark.parametrize("exc, code, match", [
    (KeyboardInterrupt(), 130, "interrupted"),
    (cli.Terminated(), 143, "terminated"),
    (MemoryError(), 1, "out of memory"),
    (PermissionError(13, "Permission denied", "/some/where.png"), 1, "/some/where.png"),
    (OSError(28, "No space left on device"), 1, "No space left"),
    (ZeroDivisionError("boom"), 3, "REDKIN_DEBUG=1"),
    (ValueError("model.toml: legs[2].base: expected 3 numbers\nsecond line"), 2, "legs[2].base"),
])
def test_every_exception_is_one_line(capsys, monkeypatch, exc, code, match):
    def raiser(args):
        raise exc

    monkeypatch.setattr(cli_machine, "cmd_info", raiser)
    got, _, err = run(capsys, ["info", "A"])
    assert_one_line_error(got, err, expected_code=code, match=match)


def test_debug_shows_the_traceback(monkeypatch):
    monkeypatch.setattr(cli_machine, "cmd_info", lambda args: 1 / 0)
    monkeypatch.setenv("REDKIN_DEBUG", "1")
    with pytest.raises(ZeroDivisionError):
        main(["info", "A"])


def test_signal_handlers_are_restored(capsys):
    import signal

    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    run(capsys, ["info", "A"])
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before


# ----------------------------------------------------------------- unreachable and no usable data


def test_lfni_and_ik_flag_an_unreachable_pose(capsys, A):
    from redkin.analysis.kinematics import kinematic_state

    pose = [5.0, 0.0, -0.1]  # every leg about 5 m long, the stroke ends at 0.8 m
    q = kinematic_state(A, pose).q
    assert (q > A.strokes[:, 1]).all()  # independent: the lengths themselves
    code, out, _ = run(capsys, ["lfni", "A", "--pose", "5,0,-0.1", "--json"])
    import json

    doc = json.loads(out)
    assert code == 1 and doc["reachable"] is False and doc["lfni"] is None and doc["argmin"] is None
    assert "stroke" in doc["unreachable_reason"]
    code, out, _ = run(capsys, ["lfni", "A", "--pose", "5,0,-0.1"])
    assert "UNREACHABLE" in out and "LFNI = inf" in out
    code, out, _ = run(capsys, ["ik", "A", "--pose", "5,0,-0.1", "--json"])
    doc = json.loads(out)
    assert doc["reachable"] is False and doc["within_stroke"] == [False] * 4
    code, out, _ = run(capsys, ["lfni", "A", "--pose", "0.62,0.04,-0.11", "--json"])
    assert json.loads(out)["reachable"] is True and json.loads(out)["lfni"] is not None


def test_simulation_outside_the_reachable_space_is_no_usable_data(capsys, tmp_path):
    out = tmp_path / "sim"
    code, stdout, err = run(capsys, ["simulate", "workspace", "A", "--poses", "50", "--draws", "3",
                                     "--window", "1.5:1.6,0:0.1,-0.15:-0.05", "--out", str(out)])
    assert_one_line_error(code, err, expected_code=1, match="no usable data")
    assert "stroke" in err and stdout == "" and not out.exists()
    code, stdout, err = run(capsys, ["simulate", "trajectory", "A", "--runs", "2", "--samples", "11",
                                     "--window", "1.5:1.6,0:0.1,-0.15:-0.05"])
    assert_one_line_error(code, err, expected_code=1, match="no usable data")


def test_simulation_states_what_was_excluded(capsys, tmp_path, A):
    import json

    from redkin.analysis.kinematics import kinematic_state

    # part of this window lies beyond the stroke (z up to 1.0 m, legs of at most 0.8 m)
    code, out, err = run(capsys, ["simulate", "workspace", "A", "--poses", "60", "--draws", "3", "--seed", "1",
                                  "--window", "0.6:1.0,0:0.05,-0.15:-0.1", "--json", "--out", str(tmp_path / "s")])
    doc = json.loads(out)
    data = np.load(tmp_path / "s" / "workspace_sim_A.npz")
    poses = data["drawn"] if "drawn" in data else data["poses"]  # every drawn pose, valid or not
    q = kinematic_state(A, poses).q  # independent: the lengths against the stroke
    beyond = int(np.count_nonzero(((q < A.strokes[:, 0]) | (q > A.strokes[:, 1])).any(axis=1)))
    assert 0 < beyond < len(poses)
    assert doc["excluded_poses"]["stroke limit violated"] == beyond
    assert doc["valid_poses"] <= 60 - beyond


def test_another_commands_results_are_not_replaced_without_overwrite(tmp_path, monkeypatch):
    """A directory of `simulate workspace` results is the user's data for `control-mode`: refused
    without --overwrite (found by a new-user trial: it used to be replaced silently)."""
    monkeypatch.chdir(tmp_path)
    assert cli.main(["simulate", "workspace", "A", "--poses", "20", "--draws", "2", "--out", "sim"]) == 0
    before = sorted(p.name for p in (tmp_path / "sim").iterdir())
    code = cli.main(["control-mode", "A", "--step", "0.05", "--out", "sim"])
    assert code == 2 and sorted(p.name for p in (tmp_path / "sim").iterdir()) == before
    # the same command may replace its own result
    assert cli.main(["simulate", "workspace", "A", "--poses", "20", "--draws", "2", "--seed", "1", "--out", "sim"]) == 0
