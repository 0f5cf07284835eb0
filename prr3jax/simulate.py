"""The paper's simulations (eq. 3, Figs. 2-13) as data, tables and files.

:func:`simulate` computes every quantity the paper plots, for one example motion, through the
public API; :func:`load_columns` lays it out as the columns of ``loads.csv`` / ``loads.npz``;
:func:`write_results` writes a run atomically. The command line (:mod:`prr3jax.cli`) is a thin
layer over these. Call them with ``jax_enable_x64`` on for float64 results.
"""

from __future__ import annotations

import dataclasses
import difflib
import os
import shutil
import tempfile
import tomllib
from collections.abc import Callable, Sequence
from pathlib import Path

import jax
import numpy as np

from . import plots
from .checks import WorkspaceError, check_motion
from .dynamics import PaperLoads, inverse_dynamics, paper_components
from .kinematics import inverse_kinematics, relative_velocities
from .model import LEG_NAMES, PARAM_FIELDS, RobotParams, paper_params
from .motion import PAPER_DURATION, PlatformMotion, paper_motion

__all__ = [
    "Simulation",
    "SimulationError",
    "ParamsError",
    "OutputError",
    "DATA_FORMATS",
    "DEFAULT_EXAMPLES",
    "load_params",
    "simulate",
    "load_columns",
    "peak_table",
    "write_results",
    "write_atomically",
]

#: Examples of the paper's application section, in its order (Figs. 2-7, then 8-13).
DEFAULT_EXAMPLES = ("translation", "rotation")
DATA_FORMATS = ("csv", "npz")
#: Per-leg joint coordinates (eqs. 4-5) and loads (the paper's components), in column order.
COORDINATES = ("lam", "phi21", "phi32")
LOADS = PaperLoads._fields


class SimulationError(Exception):
    """A user error (bad input, a motion out of the workspace, an unwritable output); the message
    says what and where."""


class ParamsError(SimulationError):
    """A parameters file that cannot be read or holds invalid values."""


class OutputError(SimulationError):
    """The output directory cannot be written."""


@dataclasses.dataclass(frozen=True)
class Simulation:
    """One example motion sampled in time: ``t`` (N,), ``pose`` (N, 3) = (x, y, phi), and
    ``series`` with ``(N, 3)`` arrays (legs A, B, C) named ``lam``, ``phi21``, ``phi32``, the
    paper's loads ``f10 ... f32y`` (:class:`~prr3jax.PaperLoads`), and the actuator power ``p10``
    = ``f10 v10`` [W]."""

    example: str
    t: np.ndarray
    pose: np.ndarray
    series: dict[str, np.ndarray]


def read_toml(path: str | os.PathLike, error: type[Exception], what: str) -> dict:
    """The table of a TOML file, or ``error`` naming the file and why it cannot be read."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise error(f"cannot read {what} {path}: {exc.strerror or exc}") from exc
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise error(f"{path}: not valid TOML: {exc}") from exc


def load_params(path: str | os.PathLike) -> RobotParams:
    """``paper_params()`` with the fields named in a TOML file replaced.

    Keys are :data:`~prr3jax.PARAM_FIELDS`; a per-leg field takes a list of 3 numbers or one
    number for all legs, ``gravity`` a list ``[gx, gy]``, the others one number. Fields derived
    from others in the paper's defaults (e.g. ``slider_com = slider_length / 2``) are not
    recomputed. Raises :class:`ParamsError` naming the file, the field and the reason.
    """
    path = Path(path)
    table = read_toml(path, ParamsError, "parameters file")
    defaults = paper_params()
    changes = {}
    for name, value in table.items():
        if name not in PARAM_FIELDS:
            close = difflib.get_close_matches(name, PARAM_FIELDS, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else f"; known fields: {', '.join(PARAM_FIELDS)}"
            raise ParamsError(f"{path}: unknown field {name!r}{hint}")
        default_shape = np.shape(getattr(defaults, name))
        allowed = {default_shape, ()} if default_shape == (3,) else {default_shape}
        numbers = value if isinstance(value, list) else [value]
        if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in numbers):
            raise ParamsError(f"{path}: field {name!r}: expected numbers, got {value!r}")
        if np.shape(value) not in allowed:
            want = {(): "one number", (2,): "a list [gx, gy]", (3,): "3 numbers (legs A, B, C) or one number"}
            raise ParamsError(f"{path}: field {name!r}: expected {want[default_shape]}, got {value!r}")
        changes[name] = np.asarray(value, dtype=float)
    try:
        return defaults.replace(**changes)
    except (ValueError, TypeError) as exc:
        raise ParamsError(f"{path}: {exc}") from exc


@jax.jit
def _paper_quantities(params: RobotParams, motion: PlatformMotion):
    loads = inverse_dynamics(params, motion)
    legs = inverse_kinematics(params, motion.pose)
    v10 = relative_velocities(params, motion.pose, motion.vel).v10
    return legs, paper_components(params, motion.pose, loads), v10


def simulate(params: RobotParams, example: str, samples: int = 301) -> Simulation:
    """The paper's example motion (eq. 3) at ``samples`` equally spaced times over 0..3 s.

    Loads by virtual work (eqs. 10-17), in the paper's frames (Figs. 2-13). Raises
    :class:`SimulationError` naming the first sample where a leg is out of reach or singular
    (:func:`~prr3jax.check_motion`).
    """
    if samples < 2:
        raise SimulationError(f"samples must be >= 2, got {samples}")
    t = np.linspace(0.0, PAPER_DURATION, samples)
    motion = paper_motion(t, example)
    try:
        check_motion(params, motion.pose)
    except WorkspaceError as exc:
        k = exc.sample[0]
        x, y, phi = exc.pose
        raise SimulationError(
            f"example {example!r} leaves the workspace at sample index {k} of {samples} (t = {t[k]:.6g} s), "
            f"pose x = {x:.6g} m, y = {y:.6g} m, phi = {phi:.6g} rad: leg {exc.leg} is {exc.reason}"
        ) from exc
    legs, paper, v10 = jax.device_get(_paper_quantities(params, motion))
    series = {name: getattr(legs, name) for name in COORDINATES}
    series.update(paper._asdict())
    series["p10"] = paper.f10 * v10
    return Simulation(example, t, np.asarray(motion.pose), {k: np.asarray(v) for k, v in series.items()})


def load_columns(sim: Simulation) -> dict[str, np.ndarray]:
    """Columns of ``loads.csv``: ``t, x, y, phi``, then for each leg L: ``lam_L, phi21_L,
    phi32_L, f10_L, f10y_L, m10_L, f21x_L, f21y_L, f32x_L, f32y_L``."""
    columns = {"t": sim.t, "x": sim.pose[:, 0], "y": sim.pose[:, 1], "phi": sim.pose[:, 2]}
    for i, leg in enumerate(LEG_NAMES):
        for name in COORDINATES + LOADS:
            columns[f"{name}_{leg}"] = sim.series[name][:, i]
    return columns


def write_table(columns: dict[str, np.ndarray], directory: Path, data_format: str) -> Path:
    """``loads.csv`` (header row, comma-separated, round-trip precision) or ``loads.npz``."""
    path = directory / f"loads.{data_format}"
    if data_format == "csv":
        data = np.column_stack(list(columns.values()))
        np.savetxt(path, data, fmt="%.17g", delimiter=",", header=",".join(columns), comments="")
    elif data_format == "npz":
        np.savez(path, **columns)
    else:
        raise SimulationError(f"unknown data format {data_format!r}; expected one of {DATA_FORMATS}")
    return path


def peak_table(sim: Simulation) -> str:
    """Peak ``|value|`` of each load and of the actuator power per leg, with its time."""
    header = f"{'load':<6}{'unit':<6}" + "".join(f"{'leg ' + leg:>21}" for leg in LEG_NAMES)
    lines = [header]
    for name in LOADS + ("p10",):
        values = np.abs(sim.series[name])
        at = np.argmax(values, axis=0)
        cells = "".join(f"{values[k, i]:>12.4f} @ {sim.t[k]:4.2f} s" for i, k in enumerate(at))
        lines.append(f"{name:<6}{plots.QUANTITIES[name].unit:<6}{cells}")
    return "\n".join(lines)


def write_results(
    simulations: Sequence[Simulation],
    out: str | os.PathLike,
    data_format: str = "csv",
    figure_format: str | None = "png",
    dpi: int = 150,
) -> list[Path]:
    """Write ``<out>/<example>/`` (table and figures) for each simulation, atomically
    (:func:`write_atomically`). ``figure_format=None`` writes no figures. Returns the example
    directories."""

    def write(staging: Path) -> list[str]:
        for sim in simulations:
            directory = staging / sim.example
            directory.mkdir()
            write_table(load_columns(sim), directory, data_format)
            if figure_format is not None:
                plots.save_example_figures(sim, directory, figure_format, dpi)
        return [sim.example for sim in simulations]

    return write_atomically(out, write)


def write_atomically(out: str | os.PathLike, write: Callable[[Path], Sequence[str]]) -> list[Path]:
    """Run ``write(staging)``, which creates entries (files or directories) in a temporary sibling
    of ``out`` and returns their names, then move each into ``out``. Earlier entries of the same
    names are set aside and restored if any move fails, so a failure or interrupt leaves no
    partial files and earlier results untouched; an ``OSError`` becomes :class:`OutputError`.
    Returns the paths in ``out``."""
    out = Path(os.path.abspath(out))
    if out.exists() and not out.is_dir():
        raise OutputError(f"cannot write to {out}: it is a file, not a directory")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    except OSError as exc:
        raise OutputError(f"cannot write to {out}: {_reason(exc)}") from exc
    moved: list[tuple[Path, Path | None]] = []  # (target, its earlier version set aside)
    try:
        names = write(staging)
        out.mkdir(exist_ok=True)
        for name in names:
            moved.append(_move_into_place(staging / name, out / name, staging))
        return [target for target, _ in moved]
    except BaseException as exc:
        _roll_back(moved)
        if isinstance(exc, OSError):
            raise OutputError(f"cannot write to {out}: {_reason(exc)}") from exc
        raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _reason(exc: OSError) -> str:
    where = f" ({exc.filename})" if exc.filename else ""
    return f"{exc.strerror or exc}{where}"


def _move_into_place(new: Path, target: Path, staging: Path) -> tuple[Path, Path | None]:
    """Rename ``new`` to ``target``, setting an existing ``target`` aside in ``staging``."""
    old = None
    if target.exists():
        old = staging / f"{target.name}.old"
        os.replace(target, old)
    try:
        os.replace(new, target)
    except BaseException:
        if old is not None:
            os.replace(old, target)
        raise
    return target, old


def _roll_back(moved: list[tuple[Path, Path | None]]) -> None:
    """Undo :func:`_move_into_place` calls, newest first: remove the new entry, restore the old."""
    for target, old in reversed(moved):
        if target.is_dir() and not target.is_symlink():
            shutil.rmtree(target, ignore_errors=True)
        else:
            target.unlink(missing_ok=True)
        if old is not None:
            os.replace(old, target)
