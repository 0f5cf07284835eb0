"""The paper's simulations (eq. 3, Figs. 2-13) as data, tables and files.

:func:`simulate` computes every quantity the paper plots, for one example motion, through the
public API; :func:`load_columns` lays it out as the columns of ``loads.csv`` / ``loads.npz``;
:func:`write_results` writes a run atomically. The command line (:mod:`prr3jax.cli`) is a thin
layer over these. Call them with ``jax_enable_x64`` on for float64 results.
"""

from __future__ import annotations

import difflib
import os
import warnings
from collections.abc import Sequence
from pathlib import Path

import jax
import numpy as np

from ..core.checks import WorkspaceError, check_motion
from ..core.dynamics import inverse_dynamics, paper_components
from ..core.kinematics import inverse_kinematics, relative_velocities
from ..core.model import LEG_NAMES, PARAM_FIELDS, STATIC_FIELDS, RobotParams, paper_params
from ..core.motion import PAPER_DURATION, PlatformMotion, paper_motion
from ..core.results import PaperLoads, Simulation
from . import plots
from .figure_worker import FigureWorker, save_figures
from .files import OutputError, UserError, read_toml, write_atomically

__all__ = [
    "Simulation",
    "SimulationError",
    "ParamsError",
    "DerivedFieldsNote",
    "DERIVED_FIELDS",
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


#: A user error (bad input, a motion out of the workspace, an unwritable output); the message says
#: what and where. The same class as :class:`prr3jax.fileio.UserError`.
SimulationError = UserError


class ParamsError(SimulationError):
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


@jax.jit
def _paper_quantities(params: RobotParams, motion: PlatformMotion, wrench=None):
    loads = inverse_dynamics(params, motion, wrench=wrench)
    legs = inverse_kinematics(params, motion.pose)
    v10 = relative_velocities(params, motion.pose, motion.vel).v10
    return legs, paper_components(params, motion.pose, loads), v10


def simulate(params: RobotParams, example: str, samples: int = 301, *, wrench=None) -> Simulation:
    """The paper's example motion (eq. 3) at ``samples`` equally spaced times over 0..3 s.

    ``wrench``: an optional constant external wrench ``(Fx, Fy, Mz)`` on the platform at G (base
    frame; N, N, N m).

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
    wrench = None if wrench is None else np.asarray(wrench, dtype=np.asarray(motion.pose).dtype)
    legs, paper, v10 = jax.device_get(_paper_quantities(params, motion, wrench))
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
    *,
    params: RobotParams | None = None,
    records: Sequence[dict] | None = None,
    animate: bool = False,
    worker: FigureWorker | None = None,
) -> list[Path]:
    """Write ``<out>/<example>/`` (table and figures) for each simulation, atomically
    (:func:`write_atomically`). ``figure_format=None`` writes no figures. With ``params``, the
    overview includes a drawing of the robot at the start pose and ``animate`` writes
    ``motion.gif``; ``records`` (one per simulation, :func:`run_record`) are written as
    ``run.json``. With a running ``worker`` (:class:`~prr3jax.cli.figure_worker.FigureWorker`), the
    figures are drawn in two processes. Returns the example directories."""
    if records is not None and len(records) != len(simulations):
        raise ValueError("write_results: one record per simulation expected")

    def write(staging: Path) -> list[str]:
        figures = []
        for k, sim in enumerate(simulations):
            directory = staging / sim.example
            directory.mkdir()
            write_table(load_columns(sim), directory, data_format)
            if figure_format is not None:
                figures += plots.example_figure_jobs(sim, directory, figure_format, dpi, params=params)
            if records is not None:
                write_run_json(records[k], directory)
        save_figures(figures, worker)  # every example's figures in one queue, for the two processes
        if animate and params is not None:
            for sim in simulations:
                plots.save_motion_gif(sim, params, staging / sim.example / "motion.gif")
        return [sim.example for sim in simulations]

    return write_atomically(out, write)


# -- motions other than the paper's (motion files, stretched or scaled examples), run records ----


@jax.jit
def _motion_quantities(params: RobotParams, motion: PlatformMotion, wrench):
    loads = inverse_dynamics(params, motion, wrench=wrench)
    legs = inverse_kinematics(params, motion.pose)
    v10 = relative_velocities(params, motion.pose, motion.vel).v10
    return legs, paper_components(params, motion.pose, loads), v10


def example_motion(
    example: str, samples: int = 301, duration: float | None = None, scale: float | None = None
):
    """The paper's example motion (eq. 3) stretched in time to ``duration`` s (default 3 s) and
    its amplitudes ``x*, y*, phi*`` multiplied by ``scale`` (default 1): ``(t, motion)`` at
    ``samples`` equally spaced times over ``0..duration``."""
    duration = PAPER_DURATION if duration is None else float(duration)
    scale = 1.0 if scale is None else float(scale)
    if not (np.isfinite(duration) and duration > 0):
        raise SimulationError(f"--duration: expected a positive number of seconds, got {duration}")
    if not (np.isfinite(scale) and scale > 0):
        raise SimulationError(f"--scale: expected a positive factor, got {scale}")
    t = np.linspace(0.0, duration, samples)
    base = paper_motion(t * (PAPER_DURATION / duration), example)
    k = PAPER_DURATION / duration
    motion = PlatformMotion(*(scale * np.asarray(a) * k**n for n, a in enumerate(base)))
    return t, motion


def simulate_motion(
    params: RobotParams,
    name: str,
    t,
    motion: PlatformMotion,
    wrench=None,
    *,
    where: str | None = None,
    rows=None,
) -> Simulation:
    """Loads of any sampled motion (``t`` (N,), ``motion`` fields (N, 3), optional external
    ``wrench`` (N, 3) or (3,) = (Fx, Fy, Mz at G, base frame)), laid out like :func:`simulate`.

    Raises :class:`SimulationError` naming ``where`` (e.g. the motion file), the sample (and its
    ``rows[k]``, the line in the file, when given), its time and pose, and the leg that is out of
    reach or singular.
    """
    t = np.asarray(t, dtype=float)
    where = where or f"motion {name!r}"
    try:
        check_motion(params, motion)
    except WorkspaceError as exc:
        k = exc.sample[0]
        x, y, phi = exc.pose
        row = f"sample index {k} of {t.size}"
        row = f"row {rows[k]} ({row})" if rows is not None else row
        raise SimulationError(
            f"{where} leaves the workspace at {row}, t = {t[k]:.6g} s, "
            f"pose x = {x:.6g} m, y = {y:.6g} m, phi = {phi:.6g} rad: leg {exc.leg} is {exc.reason}"
        ) from exc
    except ValueError as exc:  # a non-finite or misshapen motion
        raise SimulationError(f"{where}: {exc}") from exc
    wrench = np.zeros(3) if wrench is None else np.asarray(wrench, dtype=float)
    legs, paper, v10 = jax.device_get(_motion_quantities(params, motion, wrench))
    series = {n: getattr(legs, n) for n in COORDINATES}
    series.update(paper._asdict())
    series["p10"] = paper.f10 * v10
    return Simulation(name, t, np.asarray(motion.pose), {k: np.asarray(v) for k, v in series.items()})


#: Unit of each per-leg series of ``loads.csv`` (before the ``_A``, ``_B``, ``_C`` suffix).
SERIES_UNITS = {"lam": "m", "phi21": "rad", "phi32": "rad"} | {n: plots.QUANTITIES[n].unit for n in LOADS}


def column_units(sim: Simulation) -> dict[str, str]:
    """The unit of every column of :func:`load_columns`."""
    units = {"t": "s", "x": "m", "y": "m", "phi": "rad"}
    for name in load_columns(sim):
        if name not in units:
            units[name] = SERIES_UNITS[name.rsplit("_", 1)[0]]
    return units


def run_record(command: Sequence[str], params: RobotParams, motion: dict | None, columns: dict, **extra):
    """The contents of ``run.json``: what produced an output folder. ``command`` is the command
    line (argv), ``motion`` the motion source, ``columns`` the unit of every table column;
    ``payload`` and ``wrench`` default to None (not applied)."""
    import datetime
    import shlex

    from .. import __version__
    from .formats import params_record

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
    import json

    path = Path(directory) / "run.json"
    path.write_text(json.dumps(record, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    return path
