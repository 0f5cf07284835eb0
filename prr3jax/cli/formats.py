"""Motion files for ``prr3jax simulate --motion FILE.csv``, and the ``run.json`` record of a run.

A motion file is a CSV table with a header row. Required columns ``t, x, y, phi`` (s, m, m, rad);
optional groups, each all or none: ``vx, vy, vphi`` (m/s, rad/s) and ``ax, ay, aphi`` (m/s^2,
rad/s^2), used as given, and ``Fx, Fy, Mz`` (N, N m), an external wrench on the platform at G in
base-frame components per sample. Rates not given come from
:func:`prr3jax.motion_from_samples`. Blank lines and lines starting with ``#`` are skipped.
"""

from __future__ import annotations

import csv
import difflib
import hashlib
import math
import os
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .files import UserError

__all__ = [
    "MotionFileError",
    "MotionFile",
    "MOTION_COLUMNS",
    "MOTION_GROUPS",
    "read_motion_csv",
    "sha256_of",
    "PARAM_UNITS",
    "params_record",
]

#: Column -> unit of a motion file.
MOTION_COLUMNS = {
    "t": "s",
    "x": "m",
    "y": "m",
    "phi": "rad",
    "vx": "m/s",
    "vy": "m/s",
    "vphi": "rad/s",
    "ax": "m/s^2",
    "ay": "m/s^2",
    "aphi": "rad/s^2",
    "Fx": "N",
    "Fy": "N",
    "Mz": "N m",
}
#: Column groups: required ``pose``, optional ``vel``, ``acc`` and ``wrench`` (all or none).
MOTION_GROUPS = {
    "time": ("t",),
    "pose": ("x", "y", "phi"),
    "vel": ("vx", "vy", "vphi"),
    "acc": ("ax", "ay", "aphi"),
    "wrench": ("Fx", "Fy", "Mz"),
}


class MotionFileError(UserError):
    """A motion file that cannot be read; the message names the file, and the row (line number
    in the file) and column where it can."""


class MotionFile(NamedTuple):
    """A motion file's contents: ``t`` (N,), ``pose`` (N, 3), ``vel``/``acc``/``wrench`` (N, 3)
    or None, ``lines`` (N,) the line number of each sample in the file, ``columns`` as in the
    header, ``sha256`` of the file's bytes."""

    path: Path
    t: np.ndarray
    pose: np.ndarray
    vel: np.ndarray | None
    acc: np.ndarray | None
    wrench: np.ndarray | None
    lines: np.ndarray
    columns: tuple[str, ...]
    sha256: str


def sha256_of(path: str | os.PathLike) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def read_motion_csv(path: str | os.PathLike) -> MotionFile:
    """Read and check a motion file (module docstring); :class:`MotionFileError` names the file,
    row and column of the first problem: an unknown, repeated or missing column, a group given in
    part, a cell that is not a number, NaN or infinite, a short or long row, times not strictly
    increasing, fewer than two samples."""
    path = Path(path)
    try:
        raw = path.read_bytes()
        text = raw.decode("utf-8-sig")
    except OSError as exc:
        raise MotionFileError(f"cannot read motion file {path}: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        raise MotionFileError(f"{path}: not a text (UTF-8) CSV file: {exc.reason}") from exc
    rows = [
        (number, cells)
        for number, cells in enumerate(csv.reader(text.splitlines()), start=1)
        if cells and any(c.strip() for c in cells) and not cells[0].lstrip().startswith("#")
    ]
    if not rows:
        raise MotionFileError(f"{path}: empty motion file; expected a header row 't, x, y, phi'")
    header_line, header = rows[0]
    columns = tuple(c.strip() for c in header)
    for j, name in enumerate(columns):
        if name not in MOTION_COLUMNS:
            close = difflib.get_close_matches(name, MOTION_COLUMNS, n=1, cutoff=0.5)
            hint = f"did you mean {close[0]!r}?" if close else f"known columns: {', '.join(MOTION_COLUMNS)}"
            raise MotionFileError(
                f"{path}: row {header_line}, column {j + 1}: unknown column {name!r}; {hint}"
            )
        if name in columns[:j]:
            raise MotionFileError(f"{path}: row {header_line}, column {j + 1}: column {name!r} repeated")
    for group, names in MOTION_GROUPS.items():
        present = [n for n in names if n in columns]
        required = group in ("time", "pose")
        if (required or present) and len(present) != len(names):
            missing = [n for n in names if n not in columns]
            what = "required" if required else f"{group} columns come as a group {', '.join(names)}:"
            raise MotionFileError(f"{path}: row {header_line}: missing column {', '.join(missing)} ({what})")
    data, lines = [], []
    for number, cells in rows[1:]:
        if len(cells) != len(columns):
            raise MotionFileError(
                f"{path}: row {number}: {len(cells)} values for {len(columns)} columns ({', '.join(columns)})"
            )
        values = []
        for name, cell in zip(columns, cells, strict=True):
            try:
                value = float(cell)
            except ValueError:
                raise MotionFileError(
                    f"{path}: row {number}, column {name!r}: not a number: {cell.strip()!r}"
                ) from None
            if not math.isfinite(value):
                raise MotionFileError(f"{path}: row {number}, column {name!r}: {cell.strip()} is not finite")
            values.append(value)
        data.append(values)
        lines.append(number)
    if len(data) < 2:
        raise MotionFileError(f"{path}: {len(data)} data rows; a motion needs at least 2 samples")
    table = np.asarray(data, dtype=float)
    lines = np.asarray(lines)

    def group(name):
        names = MOTION_GROUPS[name]
        if names[0] not in columns:
            return None
        return table[:, [columns.index(n) for n in names]]

    t = group("time")[:, 0]
    step = np.flatnonzero(np.diff(t) <= 0)
    if step.size:
        k = int(step[0]) + 1
        raise MotionFileError(
            f"{path}: row {lines[k]}, column 't': time {t[k]:.9g} s is not after the previous row's "
            f"{t[k - 1]:.9g} s (times must be strictly increasing)"
        )
    return MotionFile(
        path,
        t,
        group("pose"),
        group("vel"),
        group("acc"),
        group("wrench"),
        lines,
        columns,
        hashlib.sha256(raw).hexdigest(),
    )


#: Unit of every :class:`~prr3jax.RobotParams` field.
PARAM_UNITS = {
    "base_radius": "m",
    "base_angles": "rad",
    "guide_angles": "rad",
    "platform_radius": "m",
    "platform_angles": "rad",
    "slider_length": "m",
    "rod_length": "m",
    "slider_mass": "kg",
    "slider_com": "m",
    "rod_mass": "kg",
    "rod_com": "m",
    "rod_inertia": "kg m^2",
    "platform_mass": "kg",
    "platform_inertia": "kg m^2",
    "gravity": "m/s^2",
    # added by issue 15 (model): listed here so run.json gives their units once they exist
    "platform_com": "m",
    "working_modes": "1",
}


def params_record(params) -> dict:
    """Every :class:`~prr3jax.RobotParams` field as ``{"value": ..., "unit": ...}`` (JSON-ready)."""
    record = {}
    for name, value in params.as_dict().items():
        value = np.asarray(value)
        record[name] = {"value": value.tolist(), "unit": PARAM_UNITS.get(name, "unknown")}
    return record
