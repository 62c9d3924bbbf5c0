"""Trajectory CSV files: waypoints (a header ``t`` then the model's coordinate names, one row per time)
read into a :class:`redkin.model.TrajectorySpec`, bounded before any work, and written back exactly."""

from __future__ import annotations

import csv
import os
import re
from io import StringIO
from pathlib import Path

import numpy as np

from ..model import Manipulator, ModelError, trajectory_spec
from ..outputs import write_text
from .files import ModelFileError, read_input_text

#: At most this many waypoints (rows after the header) in a trajectory CSV.
MAX_TRAJECTORY_ROWS = 100_000
#: A trajectory CSV larger than this [bytes] (64 MiB) is refused before it is read.
MAX_TRAJECTORY_BYTES = 64 * 1024**2
#: The longest field of a trajectory CSV [characters] (the csv module's default limit).
MAX_CSV_FIELD = 131_072


def _csv_rows(text: str, origin: str) -> list[tuple[int, list[str]]]:
    """(line in the file counted from 1, cells) of every non-blank CSV row, at most
    MAX_TRAJECTORY_ROWS + 2 of them (enough to tell that there are too many)."""
    reader = csv.reader(StringIO(text, newline=""))
    rows = []
    line = 1
    try:
        for row in reader:
            if any(c.strip() for c in row):
                rows.append((line, row))
                if len(rows) > MAX_TRAJECTORY_ROWS + 1:
                    break
            line = reader.line_num + 1
    except csv.Error as exc:  # the longest field the csv module takes (csv.field_size_limit), or a stray NUL
        what = (f"a field longer than {csv.field_size_limit()} characters" if "field limit" in str(exc)
                else f"not a CSV row ({exc})")
        raise ModelFileError(f"{origin}: row {reader.line_num}: {what}; expected comma-separated numbers") from None
    return rows


def read_trajectory_csv(path: str | os.PathLike, model: Manipulator, samples: int = 401):
    """A CSV of waypoints (header ``t`` then the model's coordinate names, e.g. ``t,x,y,phi``; one row per
    time [s], strictly increasing, every entry finite) -> a piecewise linear :class:`TrajectorySpec` named
    after the file (any file name: its letters, digits and . _ + - make the trajectory's name).
    Waypoints outside the workspace box are counted in ``spec.outside`` (flagged).

    Bounded before any work: a regular file (not a FIFO, a device, a directory) of at most
    :data:`MAX_TRAJECTORY_BYTES`, at most :data:`MAX_TRAJECTORY_ROWS` waypoints, fields of at most
    :data:`MAX_CSV_FIELD` characters; UTF-8 with or without a byte-order mark.
    Raises ModelFileError naming the file, the row (its line in the file, counted from 1: the
    header is row 1) and the column; values as written in the file.
    """
    path = Path(path)
    origin = path.name or str(path)
    text = read_input_text(path, "trajectory CSV file", MAX_TRAJECTORY_BYTES)
    rows = _csv_rows(text, origin)
    expected = ["t", *model.parameterisation.coordinates]
    if not rows or [c.strip() for c in rows[0][1]] != expected:
        got = ",".join(c.strip() for c in rows[0][1])[:200] if rows else "an empty file"
        raise ModelFileError(f"{origin}: header: expected the columns {','.join(expected)} (time [s], then the "
                             f"coordinates of model {model.name!r}), got {got}")
    if len(rows) > MAX_TRAJECTORY_ROWS + 1:
        raise ModelFileError(f"{origin}: expected at most {MAX_TRAJECTORY_ROWS} waypoints")
    if len(rows) < 3:
        raise ModelFileError(f"{origin}: expected at least 2 waypoints (rows after the header), got {len(rows) - 1}")
    data = np.empty((len(rows) - 1, len(expected)))
    for k, (i, row) in enumerate(rows[1:]):
        if len(row) != len(expected):
            raise ModelFileError(f"{origin}: row {i}: expected {len(expected)} values ({','.join(expected)}), got {len(row)}")
        for j, cell in enumerate(row):
            if len(cell) > MAX_CSV_FIELD:
                raise ModelFileError(f"{origin}: row {i}, column {expected[j]}: a field of {len(cell)} characters; "
                                     f"expected a number (at most {MAX_CSV_FIELD} characters)")
            try:
                value = float(cell)
            except ValueError:
                value = float("nan")
            if not np.isfinite(value):
                raise ModelFileError(f"{origin}: row {i}, column {expected[j]}: expected a finite number, got {cell.strip()[:80]!r}")
            data[k, j] = value
        if k and not data[k, 0] > data[k - 1, 0]:
            raise ModelFileError(f"{origin}: column t: expected strictly increasing times [s], got "
                                 f"{rows[k][1][0].strip()} in row {rows[k][0]} then {row[0].strip()} in row {i}")
    stem = re.sub(r"[^A-Za-z0-9_.+-]", "_", path.stem)
    name = re.sub(r"^[^A-Za-z0-9]+", "", stem)[:64] or "trajectory"  # the name rule of names redkin writes
    try:
        return trajectory_spec(name, {"t": data[:, 0].tolist(), "poses": data[:, 1:].tolist(), "samples": samples},
                               model.parameterisation, model.windows, model.workspace)
    except ModelError as exc:
        field = {"t": "column t"}.get(exc.field.rsplit(".", 1)[-1], exc.field)
        raise ModelFileError(f"{origin}: {field}: {exc.detail}") from None


def write_trajectory_csv(path: str | os.PathLike, model: Manipulator, t, poses, overwrite: bool = True) -> Path:
    """Times (T,) [s] and poses (T, n) as the CSV :func:`read_trajectory_csv` reads (exact floats)."""
    t, poses = np.asarray(t, dtype=float), np.asarray(poses, dtype=float)
    lines = [",".join(["t", *model.parameterisation.coordinates])]
    lines += [",".join(repr(float(x)) for x in (ti, *p)) for ti, p in zip(t, poses)]
    return write_text(path, "\n".join(lines) + "\n", option="path", overwrite=overwrite)
