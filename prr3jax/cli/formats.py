"""Every file format of the commands, read and written in one place.

- Parameters files (``--params FILE.toml``): :func:`load_params`, ``paper_params()`` with the
  fields a TOML file names replaced.
- Motion files (``simulate --motion FILE.csv``): a CSV table with a header row. Required columns
  ``t, x, y, phi`` (s, m, m, rad); optional groups, each all or none: ``vx, vy, vphi`` (m/s,
  rad/s) and ``ax, ay, aphi`` (m/s^2, rad/s^2), used as given, and ``Fx, Fy, Mz`` (N, N m), an
  external wrench on the platform at G in base-frame components per sample. Rates not given
  come from :func:`prr3jax.motion_from_samples`. Blank lines and lines starting with ``#`` are
  skipped. :func:`read_motion_csv`.
- Tables: ``loads.csv`` / ``loads.npz`` (:func:`write_table`) and any CSV table of columns
  (:func:`write_csv_table`: ``tracking.csv``).
- Records: ``run.json``, what produced an output folder (:func:`run_record`,
  :func:`write_run_json`),.

The commands write these files inside their staging folder (:func:`prr3jax.cli.files.write_atomically`).
"""

from __future__ import annotations

import csv
import datetime
import difflib
import hashlib
import json
import math
import os
import shlex
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import jax
import numpy as np

from .. import __version__
from ..core.model import PARAM_FIELDS, STATIC_FIELDS, RobotParams, paper_params
from ..core.motion import PAPER_EXAMPLES
from .files import UserError, read_toml

__all__ = [
    "ParamsError",
    "DerivedFieldsNote",
    "DERIVED_FIELDS",
    "load_params",
    "MotionFileError",
    "MotionFile",
    "MOTION_COLUMNS",
    "MOTION_GROUPS",
    "read_motion_csv",
    "sha256_of",
    "DATA_FORMATS",
    "write_table",
    "write_csv_table",
    "PARAM_UNITS",
    "params_record",
    "example_record",
    "run_record",
    "write_run_json",
]

# -- parameters files (--params FILE.toml) ---------------------------------------------------------


class ParamsError(UserError):
    """A parameters file that cannot be read or holds invalid values."""


class DerivedFieldsNote(UserWarning):
    """:func:`load_params` re-derived fields that a parameters file did not give (a note: the
    command line prints it as one line)."""


#: Fields derived from others in the paper's defaults: name -> (inputs, formula text, formula).
DERIVED_FIELDS = {
    "slider_com": (("slider_length",), "slider_length / 2", lambda v: v["slider_length"] / 2),
    "rod_com": (("rod_length",), "rod_length / 2", lambda v: v["rod_length"] / 2),
    "rod_inertia": (
        ("rod_mass", "rod_length"),
        "rod_mass rod_length^2 / 12",
        lambda v: v["rod_mass"] * v["rod_length"] ** 2 / 12,
    ),
    "platform_inertia": (
        ("platform_mass", "platform_radius"),
        "platform_mass platform_radius^2 / 4",
        lambda v: v["platform_mass"] * v["platform_radius"] ** 2 / 4,
    ),
}


def _toml_static(path: Path, name: str, value):
    """``working_modes`` (3 ints in {+1, -1}) or ``allow_outside_com`` (true/false) from a file."""
    if name == "allow_outside_com":
        if not isinstance(value, bool):
            raise ParamsError(f"{path}: field 'allow_outside_com': expected true or false, got {value!r}")
        return value
    if not (
        isinstance(value, list)
        and len(value) == 3
        and all(isinstance(v, int) and not isinstance(v, bool) and v in (1, -1) for v in value)
    ):
        raise ParamsError(
            f"{path}: field 'working_modes': expected 3 integers, each 1 or -1 (legs A, B, C), got {value!r}"
        )
    return tuple(value)


def load_params(path: str | os.PathLike) -> RobotParams:
    """``paper_params()`` with the fields named in a TOML file replaced.

    Keys are :data:`~prr3jax.PARAM_FIELDS`, ``working_modes`` (``[1, -1, 1]``) and
    ``allow_outside_com`` (``true`` to accept a centre of mass outside its body); a per-leg field
    takes a list of 3 numbers or one number for all legs, ``gravity`` a list ``[gx, gy]``,
    ``platform_com`` a list ``[cx, cy]`` (m, platform frame, from G), the others one number.

    Derived fields (rule): the fields the paper's defaults derive from others
    (:data:`DERIVED_FIELDS`: ``slider_com = slider_length / 2``, ``rod_com = rod_length / 2``,
    ``rod_inertia = rod_mass rod_length^2 / 12``, ``platform_inertia = platform_mass
    platform_radius^2 / 4``) are re-derived from the file's values when the file sets one of their
    inputs but not the field itself; a :class:`DerivedFieldsNote` warning says which. A field
    given in the file is used as given. Raises :class:`ParamsError` naming the file, the field
    and the reason.
    """
    path = Path(path)
    table = read_toml(path, ParamsError, "parameters file")
    defaults = paper_params()
    known = PARAM_FIELDS + STATIC_FIELDS
    changes = {}
    for name, value in table.items():
        if name not in known:
            close = difflib.get_close_matches(name, known, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else f"; known fields: {', '.join(known)}"
            raise ParamsError(f"{path}: unknown field {name!r}{hint}")
        if name in STATIC_FIELDS:
            changes[name] = _toml_static(path, name, value)
            continue
        default_shape = np.shape(getattr(defaults, name))
        allowed = {default_shape, ()} if default_shape == (3,) else {default_shape}
        numbers = value if isinstance(value, list) else [value]
        if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in numbers):
            raise ParamsError(f"{path}: field {name!r}: expected numbers, got {value!r}")
        if np.shape(value) not in allowed:
            want = {(): "one number", (3,): "3 numbers (legs A, B, C) or one number"}
            want[(2,)] = "a list [cx, cy]" if name == "platform_com" else "a list [gx, gy]"
            raise ParamsError(f"{path}: field {name!r}: expected {want[default_shape]}, got {value!r}")
        changes[name] = np.asarray(value, dtype=float)
    values = {**defaults.as_dict(), **changes}
    derived = []
    for name, (inputs, text, formula) in DERIVED_FIELDS.items():
        if name not in table and any(k in table for k in inputs):
            changes[name] = np.asarray(formula(values), dtype=float)
            derived.append(f"{name} = {text} = {np.array2string(changes[name], precision=6)}")
    try:
        params = defaults.replace(**changes)
    except (ValueError, TypeError) as exc:
        raise ParamsError(f"{path}: {exc}") from exc
    if derived:
        warnings.warn(
            f"{path}: derived from the file's values (not given in it): {'; '.join(derived)}",
            DerivedFieldsNote,
            stacklevel=2,
        )
    return params


# -- motion files (simulate --motion FILE.csv) -----------------------------------------------------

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


# -- tables: loads.csv / loads.npz, tracking.csv ---------------------------------------------------

DATA_FORMATS = ("csv", "npz")


def write_csv_table(columns: dict[str, np.ndarray], path: Path) -> Path:
    """A CSV table of ``columns`` (equal lengths): a header row of their names, then one row per
    sample, comma-separated, in round-trip precision."""
    data = np.column_stack(list(columns.values()))
    np.savetxt(path, data, fmt="%.17g", delimiter=",", header=",".join(columns), comments="")
    return path


def write_table(columns: dict[str, np.ndarray], directory: Path, data_format: str) -> Path:
    """``loads.csv`` (:func:`write_csv_table`) or ``loads.npz`` in ``directory``."""
    path = directory / f"loads.{data_format}"
    if data_format == "csv":
        write_csv_table(columns, path)
    elif data_format == "npz":
        np.savez(path, **columns)
    else:
        raise UserError(f"unknown data format {data_format!r}; expected one of {DATA_FORMATS}")
    return path


# -- records: run.json -----------------------------------------------------------------------------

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


def example_record(example: str, samples: int, duration: float = 3.0, scale: float = 1.0) -> dict:
    """``run.json``'s motion entry for a paper example (eq. 3) over ``duration`` s with its
    amplitudes multiplied by ``scale``."""
    values = [scale * a for a in PAPER_EXAMPLES[example]]
    amplitudes = {"x*": values[0], "y*": values[1], "phi*": values[2]}
    return {
        "kind": "paper example",
        "example": example,
        "law": "x/x* = y/y* = phi/phi* = 1 - cos(pi t / T) (eq. 3)",
        "amplitudes": amplitudes,
        "amplitude_units": {"x*": "m", "y*": "m", "phi*": "rad"},
        "duration_s": duration,
        "scale": scale,
        "samples": samples,
    }


def run_record(command: Sequence[str], params: RobotParams, motion: dict | None, columns: dict, **extra):
    """The contents of ``run.json``: what produced an output folder. ``command`` is the command
    line (argv), ``motion`` the motion source, ``columns`` the unit of every table column;
    ``payload`` and ``wrench`` default to None (not applied)."""
    record = {
        "prr3jax_version": __version__,
        "command": shlex.join(["prr3jax", *command]),
        "argv": list(command),
        "created_utc": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "precision": "float64" if jax.config.jax_enable_x64 else "float32",
        "params": params_record(params),
        "motion": motion,
        "payload": None,  # hook: the payload options (issue 15, model) record mass, com and inertia here
        "wrench": None,
        "columns": columns,
    }
    record.update(extra)
    return record


def write_run_json(record: dict, directory: Path) -> Path:
    """``run.json`` of ``record`` (:func:`run_record`) in ``directory``."""
    path = Path(directory) / "run.json"
    path.write_text(json.dumps(record, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    return path
