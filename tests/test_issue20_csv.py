"""Issue 20, trajectory CSV files: bounded input (no FIFO, device or endless line; size, rows and
field length bounded before the work), a UTF-8 byte-order mark accepted, any file name accepted,
and waypoint errors that name the row of the file and the values as written."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

import redkin.io.trajectory_csv as rio  # the module that reads the bounds (monkeypatched below)
from redkin.io import ModelFileError, load_model, model_from_toml, model_to_toml, read_trajectory_csv

GOOD = "t,x,y,gamma\n0,0,0,0\n1,0.01,0,0\n"


@pytest.fixture(scope="module")
def rpr():
    return load_model("4-RPR")


def _error(path, model) -> str:
    with pytest.raises(ModelFileError) as info:
        read_trajectory_csv(path, model)
    msg = str(info.value)
    assert "\n" not in msg and "np.float64" not in msg
    return msg


def _cli(tmp_path, *argv, timeout=30):
    return subprocess.run([sys.executable, "-m", "redkin.cli", *argv], cwd=tmp_path, capture_output=True, text=True,
                          timeout=timeout)


# ----------------------------------------------------------------- unbounded input


def _read_in_child(tmp_path, path) -> str:
    """read_trajectory_csv(path, 4-RPR) in a child process bounded to 1 GiB and 20 s (before the fix a
    FIFO blocks and /dev/zero is read without end): its one-line error, or why it did not end."""
    import resource

    code = ("import sys\nfrom redkin.io import ModelFileError, load_model, read_trajectory_csv\n"
            "try:\n    read_trajectory_csv(sys.argv[1], load_model('4-RPR'))\nexcept ModelFileError as e:\n    print(e)")
    limit = lambda: resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30))  # noqa: E731
    try:
        r = subprocess.run([sys.executable, "-c", code, str(path)], cwd=tmp_path, capture_output=True, text=True,
                           timeout=20, preexec_fn=limit)
    except subprocess.TimeoutExpired:
        return "did not end within 20 s"
    return r.stdout.strip() or r.stderr.strip().splitlines()[-1]


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="POSIX FIFOs")
def test_a_fifo_without_a_writer_is_refused_at_once(tmp_path):
    fifo = tmp_path / "path.csv"
    os.mkfifo(fifo)
    assert _read_in_child(tmp_path, fifo) == ("path.csv: a FIFO (named pipe), not a regular file; "
                                              "expected a trajectory CSV file")


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="needs /dev/zero")
def test_dev_zero_is_refused_before_reading(tmp_path):
    link = tmp_path / "zero.csv"
    link.symlink_to("/dev/zero")
    assert _read_in_child(tmp_path, link) == ("zero.csv: a character device, not a regular file; "
                                              "expected a trajectory CSV file")
    assert _read_in_child(tmp_path, "/dev/zero").startswith("zero: a character device, not a regular file")


def test_a_directory_is_refused(tmp_path, rpr):
    d = tmp_path / "dir.csv"
    d.mkdir()
    assert _error(d, rpr).startswith("dir.csv: a directory, not a regular file")


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="needs /dev/zero")
def test_cli_trajectory_dev_zero_and_fifo_one_line_exit_2(tmp_path):
    os.mkfifo(tmp_path / "fifo.csv")
    for arg, what in (("/dev/zero", "zero: a character device"), ("fifo.csv", "fifo.csv: a FIFO (named pipe)")):
        r = _cli(tmp_path, "simulate", "trajectory", "4-RPR", "--trajectory", arg)
        assert r.returncode == 2, r.stderr
        assert r.stderr.strip().splitlines() == [
            f"redkin simulate trajectory: error: {what}, not a regular file; expected a trajectory CSV file"]


def test_file_size_is_bounded_before_reading(tmp_path, rpr, monkeypatch):
    path = tmp_path / "big.csv"
    path.write_text(GOOD)
    monkeypatch.setattr(rio, "MAX_TRAJECTORY_BYTES", len(GOOD) - 1)
    assert _error(path, rpr) == (f"big.csv: {len(GOOD)} bytes is too large for a trajectory CSV file "
                                 f"(at most {len(GOOD) - 1} bytes)")
    monkeypatch.setattr(rio, "MAX_TRAJECTORY_BYTES", len(GOOD))
    assert read_trajectory_csv(path, rpr).t.size == 2


def test_the_stated_bounds():
    assert rio.MAX_TRAJECTORY_BYTES == 64 * 1024**2 and rio.MAX_TRAJECTORY_ROWS == 100_000


def test_row_count_is_bounded(tmp_path, rpr, monkeypatch):
    monkeypatch.setattr(rio, "MAX_TRAJECTORY_ROWS", 3)
    path = tmp_path / "many.csv"
    path.write_text("t,x,y,gamma\n" + "".join(f"{k},0,0,0\n" for k in range(4)))
    assert _error(path, rpr) == "many.csv: expected at most 3 waypoints"
    path.write_text("t,x,y,gamma\n" + "".join(f"{k},0,0,0\n" for k in range(3)))
    assert read_trajectory_csv(path, rpr).t.size == 3


def test_a_field_over_the_csv_limit_is_one_line_naming_file_and_row(tmp_path, rpr):
    path = tmp_path / "long.csv"
    path.write_text("t,x,y,gamma\n0,0,0,0\n1," + "1" * 200_000 + ",0,0\n")
    assert _error(path, rpr) == ("long.csv: row 3: a field longer than 131072 characters; "
                                 "expected comma-separated numbers")
    r = _cli(tmp_path, "simulate", "trajectory", "4-RPR", "--trajectory", "long.csv")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "long.csv: row 3" in r.stderr, r.stderr


# ----------------------------------------------------------------- unclear errors


def test_a_utf8_byte_order_mark_is_accepted(tmp_path, rpr):
    path = tmp_path / "bom.csv"
    path.write_bytes(b"\xef\xbb\xbf" + GOOD.encode())
    spec = read_trajectory_csv(path, rpr)
    assert spec.t.tolist() == [0.0, 1.0] and spec.poses[1].tolist() == [0.01, 0.0, 0.0]


@pytest.mark.parametrize("name", ["_run.csv", "(1).csv", "-x.csv", ".hidden.csv", "my path (copy).csv", "___.csv"])
def test_any_file_name_is_accepted(tmp_path, rpr, name):
    path = tmp_path / name
    path.write_text(GOOD)
    spec = read_trajectory_csv(path, rpr)
    assert spec.t.tolist() == [0.0, 1.0]
    assert spec.name[0].isalnum() and len(spec.name) <= 64


def test_non_increasing_times_name_the_rows_of_the_file_and_the_values_as_written(tmp_path, rpr):
    path = tmp_path / "dup.csv"
    path.write_text("t,x,y,gamma\n0,0,0,0\n\n0.5,0,0,0\n0.50,0.01,0,0\n")  # a blank line 3: rows are lines
    assert _error(path, rpr) == ("dup.csv: column t: expected strictly increasing times [s], got 0.5 in row 4 "
                                 "then 0.50 in row 5")


def test_errors_after_a_blank_line_name_the_line_in_the_file(tmp_path, rpr):
    path = tmp_path / "gap.csv"
    path.write_text("t,x,y,gamma\n\n0,0,0,0\n\n1,0,abc,0\n")
    assert _error(path, rpr) == "gap.csv: row 5, column y: expected a finite number, got 'abc'"
    path.write_text("t,x,y,gamma\n0,0,0,0\n\n\n1,0,0\n")
    assert _error(path, rpr) == "gap.csv: row 5: expected 4 values (t,x,y,gamma), got 3"


def test_model_file_waypoint_errors_print_plain_numbers():
    text = model_to_toml(load_model("4-RPR"))
    text += "\n[trajectories.back]\nt = [0.0, 0.5, 0.25]\nposes = [[0, 0, 0], [0.01, 0, 0], [0, 0, 0]]\n"
    with pytest.raises(ModelFileError) as info:
        model_from_toml(text, origin="m.toml")
    msg = str(info.value)
    assert "np.float64" not in msg and "t[2] = 0.5 then t[3] = 0.25" in msg, msg
