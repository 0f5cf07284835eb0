"""Every file format of the commands, read and written in one place.

- Parameters files (``--params FILE.toml``): :func:`load_params`, ``paper_params()`` with the
  fields a TOML file names replaced.
- Motion files (``simulate --motion FILE.csv``): a CSV table with a header row. Required columns
  ``t, x, y, phi`` (s, m, m, rad); optional groups, each all or none: ``vx, vy, vphi`` (m/s,
  rad/s) and ``ax, ay, aphi`` (m/s^2, rad/s^2), used as given, and ``Fx, Fy, Mz`` (N, N m), an
  external wrench on the platform at G in base-frame components per sample. Rates not given
  come from :func:`prr3jax.motion_from_samples`. Blank lines and lines starting with ``#`` are
  skipped. :func:`read_motion_csv`.
- Measurement files (``identify --data FILE.csv``): :func:`read_measurements`.
- Tables: ``loads.csv`` / ``loads.npz`` (:func:`write_table`) and any CSV table of columns
  (:func:`write_csv_table`: ``tracking.csv``).
- Records: ``run.json``, what produced an output folder (:func:`run_record`,
  :func:`write_run_json`), and ``identified.json`` (:func:`identification_record`).

The commands write these files inside their staging folder (:func:`prr3jax.cli.files.write_atomically`).
"""

from __future__ import annotations

import csv
import dataclasses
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
from typing import TYPE_CHECKING, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .. import __version__
from ..analysis.regressor import INERTIAL_PARAMETER_NAMES, LOAD_NAMES, row_indices
from ..core.checks import WorkspaceError, check_motion
from ..core.errors import UserError
from ..core.kinematics import leg_geometry
from ..core.model import LEG_NAMES, PARAM_FIELDS, STATIC_FIELDS, RobotParams, paper_params
from ..core.motion import PAPER_EXAMPLES, PlatformMotion, motion_from_samples
from .files import read_toml

if TYPE_CHECKING:
    from ..analysis.identification import Identification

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
    "MAX_MOTION_ROWS",
    "MAX_MOTION_BYTES",
    "sha256_of",
    "RATE_COLUMNS",
    "PAPER_LOAD_COLUMNS",
    "Measurements",
    "read_measurements",
    "DATA_FORMATS",
    "write_table",
    "write_csv_table",
    "PARAM_UNITS",
    "params_record",
    "example_record",
    "run_record",
    "write_run_json",
    "identification_record",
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


def _toml_shape(value) -> tuple[int, ...] | None:
    """The shape of a TOML number or (nested) list of numbers; None for a ragged list."""
    try:
        return np.shape(np.asarray(value, dtype=float))
    except (ValueError, TypeError):
        return None


def load_params(path: str | os.PathLike) -> RobotParams:
    """``paper_params()`` with the fields named in a TOML file replaced.

    Keys are :data:`~prr3jax.PARAM_FIELDS`, ``working_modes`` (``[1, -1, 1]``) and
    ``allow_outside_com`` (``true`` to accept a centre of mass outside its body); a per-leg field
    takes a list of 3 numbers or one number for all legs (``rod_com`` also ``[[along, across],
    ...]`` per leg, m, across to the left of the rod), ``gravity`` a list ``[gx, gy]``,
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
        if name == "rod_com":
            allowed.add((3, 2))  # [[along, across], ...] per leg
        numbers = value if isinstance(value, list) else [value]
        if name == "rod_com" and all(isinstance(v, list) for v in numbers):
            numbers = [x for v in numbers for x in v]
        if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in numbers):
            raise ParamsError(f"{path}: field {name!r}: expected numbers, got {value!r}")
        if _toml_shape(value) not in allowed:
            want = {(): "one number", (3,): "3 numbers (legs A, B, C) or one number"}
            want[(2,)] = "a list [cx, cy]" if name == "platform_com" else "a list [gx, gy]"
            if name == "rod_com":
                want[(3,)] += ", or [[along, across], [..], [..]] (m, across = to the left of the rod)"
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


#: Upper limits of a motion file (``simulate --motion``): its samples (as ``simulate --samples``)
#: and its size (a row of all 13 columns at 17 digits is about 300 bytes).
MAX_MOTION_ROWS = 100_000
MAX_MOTION_BYTES = 64 * 2**20


def read_motion_csv(path: str | os.PathLike) -> MotionFile:
    """Read and check a motion file (module docstring); :class:`MotionFileError` names the file,
    row and column of the first problem: an unknown, repeated or missing column, a group given in
    part, a cell that is not a number, NaN or infinite, a short or long row, times not strictly
    increasing, fewer than two samples."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_MOTION_BYTES:
            raise MotionFileError(
                f"{path}: {size / 2**20:.0f} MiB; a motion file may hold at most "
                f"{MAX_MOTION_ROWS:,} samples and {MAX_MOTION_BYTES // 2**20} MiB (as --samples)"
            )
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
    if len(rows) - 1 > MAX_MOTION_ROWS:
        raise MotionFileError(
            f"{path}: {len(rows) - 1:,} data rows; a motion file may hold at most {MAX_MOTION_ROWS:,} "
            "samples (as --samples: memory and time stay bounded)"
        )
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


# -- measurement files (identify --data FILE.csv) --------------------------------------------------

#: Rate columns a data file may carry (all six or none); without them the rates come from
#: :func:`prr3jax.core.motion.motion_from_samples`.
RATE_COLUMNS = ("vx", "vy", "vphi", "ax", "ay", "aphi")
#: The paper-frame load columns of ``loads.csv`` read with ``rows="all"`` (beyond ``f10_L``).
PAPER_LOAD_COLUMNS = ("f10y", "m10", "f21x", "f21y", "f32x", "f32y")


@dataclasses.dataclass(frozen=True)
class Measurements:
    """Samples read by :func:`read_measurements`: times ``t``, the motion, the measured loads of
    ``rows`` in world components ``(T, len(rows))``, and whether the rates came from the file."""

    t: np.ndarray
    motion: PlatformMotion
    measured: np.ndarray
    rows: tuple[int, ...]
    rates_given: bool


def _read_table(path) -> dict[str, np.ndarray]:
    """The columns of a CSV table with a header line, by name; a :class:`UserError` naming the
    file, the line and the column of the first cell that is not a number."""
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:  # a byte-order mark is not a column name
            lines = list(csv.reader(f))
    except OSError as exc:
        raise UserError(f"cannot read data file {path}: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        raise UserError(f"{path}: not a text CSV file ({exc.reason})") from exc
    lines = [row for row in lines if row and any(c.strip() for c in row)]
    if len(lines) < 2:
        raise UserError(f"{path}: expected a header line and at least one data line")
    header = [c.strip() for c in lines[0]]
    dup = sorted({c for c in header if header.count(c) > 1})
    if dup:
        raise UserError(f"{path}: duplicate column(s) {', '.join(dup)}")
    data = np.empty((len(lines) - 1, len(header)))
    for k, row in enumerate(lines[1:]):
        if len(row) != len(header):
            raise UserError(f"{path}: line {k + 2} has {len(row)} values, the header {len(header)}")
        for j, cell in enumerate(row):
            try:
                data[k, j] = float(cell)
            except ValueError:
                raise UserError(
                    f"{path}: line {k + 2}, column {header[j]!r}: {cell.strip()!r} is not a number"
                ) from None
    return {name: data[:, j] for j, name in enumerate(header)}


def read_measurements(path, params: RobotParams, rows="actuator") -> Measurements:
    """Read a CSV data file for :func:`prr3jax.identify`: columns ``t, x, y, phi`` (s, m, rad), optional
    :data:`RATE_COLUMNS` (else from :func:`~prr3jax.core.motion.motion_from_samples`), measured
    ``f10_A, f10_B, f10_C`` and, with
    ``rows="all"``, ``f10y_L, m10_L, f21x_L, f21y_L, f32x_L, f32y_L`` for L = A, B, C in the
    paper's local frames (the columns of ``prr3jax simulate``'s ``loads.csv``), converted to world
    components with the frames of :func:`~prr3jax.paper_components`. Raises
    :class:`~prr3jax.core.errors.UserError` naming the file, the column and the line; NaN
    measurements are kept (``identify`` drops those samples with a warning)."""
    if rows not in ("actuator", "all"):
        raise UserError(f"rows: expected 'actuator' or 'all', got {rows!r}")
    table = _read_table(path)
    needed = ["t", "x", "y", "phi"] + [f"f10_{leg}" for leg in LEG_NAMES]
    if rows == "all":
        needed += [f"{name}_{leg}" for name in PAPER_LOAD_COLUMNS for leg in LEG_NAMES]
    missing = [c for c in needed if c not in table]
    if missing:
        raise UserError(f"{path}: missing column(s) {', '.join(missing)} (rows={rows})")
    rates = [c for c in RATE_COLUMNS if c in table]
    if rates and len(rates) != len(RATE_COLUMNS):
        absent = [c for c in RATE_COLUMNS if c not in table]
        raise UserError(f"{path}: rate columns must all be given or none; missing {', '.join(absent)}")
    t = table["t"]
    kinematic = ["t", "x", "y", "phi"] + rates
    for c in kinematic:
        bad = np.flatnonzero(~np.isfinite(table[c]))
        if bad.size:
            raise UserError(f"{path}: column {c!r} is not finite at line {int(bad[0]) + 2}")
    if t.size < 4:
        raise UserError(f"{path}: {t.size} samples; identification needs at least 4")
    step = np.diff(t)
    if np.any(step <= 0):
        k = int(np.flatnonzero(step <= 0)[0])
        raise UserError(f"{path}: times must increase strictly; line {k + 3} (t = {t[k + 1]:g}) does not")
    pose = np.column_stack([table["x"], table["y"], table["phi"]])
    if rates:
        vel = np.column_stack([table[c] for c in RATE_COLUMNS[:3]])
        acc = np.column_stack([table[c] for c in RATE_COLUMNS[3:]])
    else:
        spline = motion_from_samples(t, pose)
        vel, acc = np.asarray(spline.vel), np.asarray(spline.acc)
    motion = PlatformMotion(pose, vel, acc)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            check_motion(params, pose)
    except WorkspaceError as exc:
        k = exc.sample[0]
        raise UserError(
            f"{path}: the motion leaves the workspace at line {k + 2} (t = {t[k]:g} s): leg {exc.leg} is "
            f"{exc.reason}"
        ) from exc
    measured = [np.column_stack([table[f"f10_{leg}"] for leg in LEG_NAMES])]
    if rows == "all":
        geo = leg_geometry(params, jnp.asarray(pose))
        col = {n: np.column_stack([table[f"{n}_{leg}"] for leg in LEG_NAMES]) for n in PAPER_LOAD_COLUMNS}
        ux, uy, ex, ey = (
            np.column_stack([np.asarray(getattr(g, f)) for g in geo]) for f in ("ux", "uy", "ex", "ey")
        )
        f21 = (col["f21x"] * ux - col["f21y"] * uy, col["f21x"] * uy + col["f21y"] * ux)
        f32 = (col["f32x"] * ex - col["f32y"] * ey, col["f32x"] * ey + col["f32y"] * ex)
        measured += [col["f10y"], col["m10"]]
        measured.append(np.stack(f21, axis=-1).reshape(-1, 6))  # A x, A y, B x, ...
        measured.append(np.stack(f32, axis=-1).reshape(-1, 6))
    return Measurements(t, motion, np.concatenate(measured, axis=1), row_indices(rows), bool(rates))


# -- tables: loads.csv / loads.npz, tracking.csv ---------------------------------------------------

DATA_FORMATS = ("csv", "npz")


def write_csv_table(columns: dict[str, np.ndarray], path: Path) -> Path:
    """A CSV table of ``columns`` (equal lengths): a header row of their names, then one row per
    sample, comma-separated, in round-trip precision; a negative zero is written ``0``."""
    data = np.column_stack(list(columns.values())) + 0.0  # -0.0 + 0.0 == +0.0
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


# -- records: run.json, identified.json ------------------------------------------------------------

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


def identification_record(result: Identification) -> dict:
    """The JSON content of ``identified.json``: the base parameters of :func:`prr3jax.identify`."""
    return {
        "rows": [LOAD_NAMES[i] for i in result.rows],
        "names": list(result.names),
        "values": [float(v) for v in result.base],
        "std": [float(v) for v in result.std],
        "condition": result.condition,
        "residual_rms": result.residual_rms,
        "sigma": result.sigma,
        "samples": result.n_samples,
        "dropped": result.dropped,
        "parameters": list(INERTIAL_PARAMETER_NAMES),
        "matrix": [[float(v) for v in row] for row in result.basis.matrix],
    }
