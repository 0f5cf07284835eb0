"""``prr3jax simulate``: the paper's simulations (eq. 3, Figs. 2-13), and any sampled motion, as
tables, figures and a summary.

:func:`simulate` computes every quantity the paper plots, for one example motion, through the
public API; :func:`load_columns` lays it out as the columns of ``loads.csv`` / ``loads.npz``;
:func:`write_results` writes a run atomically; :func:`add_simulate_parser` and
:func:`run_simulate` are the command. Call the functions with ``jax_enable_x64`` on for float64
results. The file formats are :mod:`prr3jax.cli.formats`.
"""

from __future__ import annotations

import contextlib
import os
import warnings
from collections.abc import Sequence
from pathlib import Path

import jax
import numpy as np

from ..core.checks import NearSingularityWarning, WorkspaceError, check_motion
from ..core.dynamics import inverse_dynamics, paper_components
from ..core.errors import UserError
from ..core.kinematics import describe_flags as kin_describe_flags
from ..core.kinematics import inverse_kinematics, relative_velocities
from ..core.model import LEG_NAMES, PARAM_FIELDS, STATIC_FIELDS, RobotParams
from ..core.motion import (
    PAPER_DURATION,
    PlatformMotion,
    RateWarning,
    TimeScaleError,
    motion_from_samples,
    paper_motion,
)
from ..core.results import PaperLoads, Simulation
from . import plots
from .figure_worker import FigureWorker, save_figures
from .files import write_atomically
from .formats import (
    MOTION_COLUMNS,
    example_record,
    read_motion_csv,
    run_record,
    write_run_json,
    write_table,
)
from .options import (
    EXIT_OK,
    add_output_options,
    command_argv,
    int_at_least,
    large_inputs,
    number_cell,
    payload_and_wrench,
    payload_params,
    robot_params,
)

__all__ = [
    "Simulation",
    "SimulationError",
    "DEFAULT_EXAMPLES",
    "MAX_SAMPLES",
    "simulate",
    "simulate_motion",
    "example_motion",
    "NEAR_SINGULAR_MARGIN",
    "near_singular_samples",
    "near_singular_note",
    "load_columns",
    "column_units",
    "peak_table",
    "write_results",
    "quick_compilation",
    "add_simulate_parser",
    "run_simulate",
]

#: Examples of the paper's application section, in its order (Figs. 2-7, then 8-13).
DEFAULT_EXAMPLES = ("translation", "rotation")
#: Per-leg joint coordinates (eqs. 4-5) and loads (the paper's components), in column order.
COORDINATES = ("lam", "phi21", "phi32")
LOADS = PaperLoads._fields
#: Upper limit of --samples (memory and time stay bounded; exit 2 beyond).
MAX_SAMPLES = 100_000  # ~90 MB of CSV and figures of 1e5 points
#: Default of --samples (the paper's figures at 10 ms).
DEFAULT_SAMPLES = 301


#: Margin below which a sample counts as near a singularity (:func:`~prr3jax.check_motion`'s
#: warning margin): its loads grow like 1 / margin, so the singularity, not the motion, sets them.
NEAR_SINGULAR_MARGIN = 0.05
#: The force loads compared in the near-singularity note (N; m10 is a moment).
_FORCES = ("f10", "f10y", "f21x", "f21y", "f32x", "f32y")


#: A user error (bad input, a motion out of the workspace, an unwritable output); the message says
#: what and where. The same class as :class:`prr3jax.core.errors.UserError`.
SimulationError = UserError


class LoadOverflowError(UserError):
    """The loads of a sample are not finite although the motion is in the workspace (they overflow
    float64: ``FLAG_OVERFLOW``); ``sample`` is its index. The command adds the inputs to blame."""

    def __init__(self, message: str, sample: int):
        super().__init__(message)
        self.sample = sample


def _series(legs, paper, v10, flags, t, where: str, rows=None) -> dict[str, np.ndarray]:
    """The columns of a simulation, or :class:`LoadOverflowError` naming the first sample whose
    loads are flagged or not finite (what is written is never NaN or infinite)."""
    series = {name: np.asarray(getattr(legs, name)) for name in COORDINATES}
    series.update({k: np.asarray(v) for k, v in paper._asdict().items()})
    series["p10"] = series["f10"] * np.asarray(v10)
    flags = np.asarray(flags)
    bad = np.any(flags != 0, axis=-1)
    for values in series.values():
        bad |= ~np.all(np.isfinite(values), axis=-1)
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        legs_bad = np.flatnonzero(flags[k]) if np.any(flags[k]) else [0]
        reason = (
            kin_describe_flags(int(flags[k, legs_bad[0]]))
            if np.any(flags[k])
            else "non-finite result (overflow of float64)"
        )
        row = f"sample index {k} of {t.size}"
        row = f"row {rows[k]} ({row})" if rows is not None else row
        raise LoadOverflowError(
            f"{where}: the loads overflow float64 at {row}, t = {t[k]:.6g} s (leg "
            f"{LEG_NAMES[legs_bad[0]]}: {reason})",
            k,
        )
    return series


@jax.jit
def _paper_quantities(params: RobotParams, motion: PlatformMotion, wrench=None):
    loads = inverse_dynamics(params, motion, wrench=wrench)
    legs = inverse_kinematics(params, motion.pose)
    v10 = relative_velocities(params, motion.pose, motion.vel).v10
    return legs, paper_components(params, motion.pose, loads), v10, loads.flags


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
        diag = _check_quietly(params, motion.pose)
    except WorkspaceError as exc:
        k = exc.sample[0]
        x, y, phi = exc.pose
        raise SimulationError(
            f"example {example!r} leaves the workspace at sample index {k} of {samples} (t = {t[k]:.6g} s), "
            f"pose x = {x:.6g} m, y = {y:.6g} m, phi = {phi:.6g} rad: leg {exc.leg} is {exc.reason}"
        ) from exc
    wrench = None if wrench is None else np.asarray(wrench, dtype=np.asarray(motion.pose).dtype)
    out = jax.device_get(_paper_quantities(params, motion, wrench))
    series = _series(*out, t, f"example {example!r}")
    return _warned(Simulation(example, t, np.asarray(motion.pose), series, near_singular_samples(diag)), diag)


def _check_quietly(params: RobotParams, motion):
    """:func:`check_motion`'s diagnostics, without its one-line warning: :func:`_warned` says more."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NearSingularityWarning)
        return check_motion(params, motion, warn_margin=NEAR_SINGULAR_MARGIN)


def _warned(sim: Simulation, diag) -> Simulation:
    note = near_singular_note(sim, diag)
    if note is not None:
        warnings.warn(note, NearSingularityWarning, stacklevel=3)
    return sim


def near_singular_samples(diag, margin: float = NEAR_SINGULAR_MARGIN) -> np.ndarray:
    """(N,) bool: the samples whose parallel margin or some leg's serial margin ``|u.e|``
    (:func:`~prr3jax.diagnostics`) is below ``margin``."""
    serial, parallel = np.asarray(diag.serial_margin), np.asarray(diag.parallel_margin)
    return (parallel < margin) | np.any(serial < margin, axis=-1)


def _spans(t: np.ndarray, mask: np.ndarray, most: int = 3) -> str:
    """The runs of ``mask``'s samples as time spans, e.g. ``t = 1.41..1.63 s``."""
    idx = np.flatnonzero(mask)
    cut = np.flatnonzero(np.diff(idx) > 1)
    runs = list(zip(np.r_[idx[0], idx[cut + 1]], np.r_[idx[cut], idx[-1]], strict=True))
    parts = [f"t = {t[a]:.3g} s" if a == b else f"t = {t[a]:.3g}..{t[b]:.3g} s" for a, b in runs[:most]]
    return ", ".join(parts + ([f"{len(runs) - most} more spans"] if len(runs) > most else []))


def _newtons(value: float) -> str:
    return f"{value:,.0f} N" if value >= 100 else f"{value:.3g} N"


def near_singular_note(sim: Simulation, diag, margin: float = NEAR_SINGULAR_MARGIN) -> str | None:
    """What a motion's near-singular samples (``sim.near_singular``, from ``diag``) mean for its
    loads: where they are, how close, and how far the largest force there exceeds its peak over
    the other samples. None when no sample is near a singularity."""
    mask = sim.near_singular
    if mask is None or not mask.any():
        return None
    serial, parallel = np.asarray(diag.serial_margin), np.asarray(diag.parallel_margin)
    kinds = []
    if parallel.min() < margin:
        k = int(np.argmin(parallel))
        where = f"down to {parallel[k]:.3g} at t = {sim.t[k]:.3g} s"
        kinds.append(f"a parallel singularity (normalised det J_p {where})")
    if serial.min() < margin:
        k, i = np.unravel_index(np.argmin(serial), serial.shape)
        where = f"down to {serial[k, i]:.3g} at t = {sim.t[k]:.3g} s"
        kinds.append(f"a serial singularity of leg {LEG_NAMES[i]} (u.e {where})")
    pairs = [(n, i) for n in _FORCES for i in range(3)]
    name, leg = max(pairs, key=lambda ni: np.max(np.abs(sim.series[ni[0]][mask, ni[1]])))
    values = np.abs(sim.series[name][:, leg])
    near, what = values[mask].max(), f"|{name}_{LEG_NAMES[leg]}|"
    text = (
        f"{sim.example}: {int(mask.sum())} of {mask.size} samples ({_spans(sim.t, mask)}) are within "
        f"{margin:g} of {' and '.join(kinds)}, so the singularity, not the motion, sets their loads: "
    )
    if mask.all():
        text += f"every sample is near it (peak {what} {_newtons(near)})"
    else:
        regular = values[~mask].max()
        ratio = f" ({near / regular:.3g}x)" if regular > 0 else ""
        text += f"peak {what} {_newtons(near)} there against {_newtons(regular)} at the other samples{ratio}"
    return (
        text + "; the figures shade those samples. A robot (--params, e.g. its working_modes) or a "
        f"motion that keeps every margin above {margin:g} gives loads of the motion"
    )


def load_columns(sim: Simulation) -> dict[str, np.ndarray]:
    """Columns of ``loads.csv``: ``t, x, y, phi``, then for each leg L: ``lam_L, phi21_L,
    phi32_L, f10_L, f10y_L, m10_L, f21x_L, f21y_L, f32x_L, f32y_L``."""
    columns = {"t": sim.t, "x": sim.pose[:, 0], "y": sim.pose[:, 1], "phi": sim.pose[:, 2]}
    for i, leg in enumerate(LEG_NAMES):
        for name in COORDINATES + LOADS:
            columns[f"{name}_{leg}"] = sim.series[name][:, i]
    return columns


def peak_table(sim: Simulation) -> str:
    """Peak ``|value|`` of each load and of the actuator power per leg, with its time."""
    header = f"{'load':<6}{'unit':<6}" + "".join(f"{'leg ' + leg:>21}" for leg in LEG_NAMES)
    lines = [header]
    for name in LOADS + ("p10",):
        values = np.abs(sim.series[name])
        at = np.argmax(values, axis=0)
        cells = "".join(f"{number_cell(values[k, i])} @ {sim.t[k]:4.2f} s" for i, k in enumerate(at))
        lines.append(f"{name:<6}{plots.QUANTITIES[name].unit:<6}{cells}")
    note = rounding_noise_note(sim)
    return "\n".join(lines + ([note] if note else []))


#: A force component whose peak is below this fraction of the largest force of its sample is
#: rounding noise of that larger one (float64 keeps about 16 digits, and the loads' formulas lose
#: a few to cancellation), not a load to read (issue 31, item 8).
ROUNDING_NOISE = 1e-9


def rounding_noise_note(sim: Simulation) -> str | None:
    """A line naming the force components whose peak is rounding noise next to a much larger
    component of the same sample (:data:`ROUNDING_NOISE`), or None."""
    forces = np.stack([np.abs(sim.series[n]) for n in _FORCES])  # (load, sample, leg)
    scale = forces.max(axis=(0, 2))  # the largest force of each sample
    noisy = []
    for name, values in zip(_FORCES, forces, strict=True):
        for i, leg in enumerate(LEG_NAMES):
            if np.all(values[:, i] <= ROUNDING_NOISE * scale) and np.any(scale > 0):
                noisy.append(f"{name}_{leg}")
    if not noisy:
        return None
    names = ", ".join(noisy)
    largest = float(scale.max())
    return (
        f"  rounding noise: {names} stay below {ROUNDING_NOISE:g} of the largest force of their sample "
        f"(up to {largest:.4g} N): zero to float64's precision, not loads to read"
    )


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
    ``motion.gif``; ``records`` (one per simulation, :func:`~prr3jax.cli.formats.run_record`) are written as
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


# -- motions other than the paper's (motion files, stretched or scaled examples) -------------------


@jax.jit
def _motion_quantities(params: RobotParams, motion: PlatformMotion, wrench):
    loads = inverse_dynamics(params, motion, wrench=wrench)
    legs = inverse_kinematics(params, motion.pose)
    v10 = relative_velocities(params, motion.pose, motion.vel).v10
    return legs, paper_components(params, motion.pose, loads), v10, loads.flags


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
    k = np.float64(PAPER_DURATION / duration)
    with np.errstate(over="ignore", invalid="ignore"):
        motion = PlatformMotion(*(scale * np.asarray(a) * k**n for n, a in enumerate(base)))
    if not all(np.all(np.isfinite(a)) for a in motion):
        raise SimulationError(
            f"--duration {duration:g} s, --scale {scale:g}: the example's velocities or accelerations "
            "overflow float64 (a longer --duration or a smaller --scale)"
        )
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
        diag = _check_quietly(params, motion)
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
    out = jax.device_get(_motion_quantities(params, motion, wrench))
    series = _series(*out, t, where, rows)
    return _warned(Simulation(name, t, np.asarray(motion.pose), series, near_singular_samples(diag)), diag)


#: Unit of each per-leg series of ``loads.csv`` (before the ``_A``, ``_B``, ``_C`` suffix).
SERIES_UNITS = {"lam": "m", "phi21": "rad", "phi32": "rad"} | {n: plots.QUANTITIES[n].unit for n in LOADS}


def column_units(sim: Simulation) -> dict[str, str]:
    """The unit of every column of :func:`load_columns`."""
    units = {"t": "s", "x": "m", "y": "m", "phi": "rad"}
    for name in load_columns(sim):
        if name not in units:
            units[name] = SERIES_UNITS[name.rsplit("_", 1)[0]]
    return units


# -- the command -----------------------------------------------------------------------------------


def add_simulate_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "simulate",
        help="reproduce the paper's examples: loads table, Figs. 2-13, peak summary",
        description=(
            "Inverse dynamics of the paper's example motions (eq. 3: x/x* = y/y* = phi/phi* = "
            "1 - cos(pi t / 3), 0 <= t <= 3 s) by virtual work (eqs. 10-17), in float64. Writes "
            "<out>/<example>/loads.csv (or .npz) and the paper's figures (Figs. 2-7 translation, "
            "8-13 rotation) plus actuator forces, actuator powers and an overview, then prints "
            "the peak |load| of each leg. Files are replaced only when the whole run succeeded."
        ),
        epilog=(
            f"Fields for --params: {', '.join(PARAM_FIELDS + STATIC_FIELDS)}. Exit status: 0 done, "
            "2 bad input (options, parameters file, a motion out of the workspace, unwritable --out; nothing "
            "written), 130 interrupted, 1 internal error."
        ),
    )
    parser.add_argument(
        "--example",
        choices=("translation", "rotation", "general"),
        help="one example motion: translation (phi* = 0, Figs. 2-7), rotation (x* = y* = 0, "
        "Figs. 8-13) or general (both; leaves the workspace with the paper's robot). "
        "Default: translation and rotation",
    )
    parser.add_argument(
        "--samples",
        type=int_at_least(2, " (the two ends of 0..3 s)", MAX_SAMPLES, " (the limit of this command)"),
        default=None,
        help=f"time samples, equally spaced over 0..3 s inclusive (2 to {MAX_SAMPLES:,}; "
        f"default {DEFAULT_SAMPLES}; not with --motion, whose rows are the samples)",
    )
    parser.add_argument(
        "--params",
        metavar="FILE.toml",
        help="TOML file overriding fields of the paper's robot by RobotParams field name, e.g. "
        "'rod_mass = [1.5, 1.5, 2.0]' (per leg A, B, C; one number means all legs), "
        "'platform_mass = 3.5', 'gravity = [0.0, -9.81]', 'platform_com = [0.01, 0.0]', "
        "'working_modes = [1, -1, 1]'. SI units. Fields not named keep the paper's values, except "
        "that slider_com, rod_com, rod_inertia and platform_inertia are re-derived (l1/2, l2/2, "
        "m2 l2^2/12, m3 r^2/4) when the file changes their inputs without giving them (a note "
        "says so). Default: the paper's robot",
    )
    parser.add_argument(
        "--payload",
        metavar="MASS[,CX,CY[,IZZ]]",
        help="a rigid payload on the platform: mass in kg, its centre of mass from G in the platform "
        "frame in m (default 0,0) and its own inertia about that centre in kg m^2 (default 0), "
        "combined with the platform by the parallel-axis theorem (prr3jax.with_payload)",
    )
    parser.add_argument(
        "--wrench",
        metavar="FX,FY,MZ",
        help="constant external wrench on the platform at G, base frame: N, N, N m (default none)",
    )
    parser.add_argument(
        "--format",
        dest="data_format",
        choices=("csv", "npz"),
        default="csv",
        help="loads table format (default %(default)s)",
    )
    add_output_options(parser, "prr3jax-out", figure_format=True)
    add_motion_options(parser)
    parser.set_defaults(func=run_simulate)


def add_motion_options(parser) -> None:
    """``simulate``'s motion sources other than the paper's examples, and the animation."""
    group = parser.add_argument_group("motions of your own")
    group.add_argument(
        "--motion",
        metavar="FILE.csv",
        help="simulate a sampled motion instead of the paper's examples: a CSV file with header "
        "t, x, y, phi (s, m, m, rad) and optional columns vx, vy, vphi and ax, ay, aphi (used as "
        "given, with a warning where they differ from the spline's derivatives by more than 5%% of "
        "their largest value; accelerations need velocities; missing rates come from a cubic "
        "not-a-knot spline of the samples) and Fx, Fy, Mz "
        "(N, N m: an external wrench on the platform at G, base frame, per sample). Writes "
        "<out>/<file stem>/ with one row of loads.csv per sample",
    )
    group.add_argument(
        "--duration",
        type=float,
        metavar="S",
        help="stretch the paper examples in time to last S seconds (eq. 3 with t/3 -> t/S; default 3)",
    )
    group.add_argument(
        "--scale",
        type=float,
        metavar="K",
        help="multiply the amplitudes x*, y*, phi* of the paper examples by K (default 1), e.g. "
        "--example general --scale 0.5 to keep the general motion in the workspace",
    )
    group.add_argument(
        "--animate",
        action="store_true",
        help="also write motion.gif: the robot moving, its actuator forces as arrows",
    )


@contextlib.contextmanager
def quick_compilation():
    """XLA's quick compilation (``jax_disable_most_optimizations``) while the block runs, unless
    the environment sets ``JAX_DISABLE_MOST_OPTIMIZATIONS`` either way. For ``simulate``: its
    programs run once, on at most ``MAX_SAMPLES`` samples, so compiling them (1-2 s less on a first
    run) matters and running them two to three times slower (milliseconds) does not."""
    name = "jax_disable_most_optimizations"
    if "JAX_DISABLE_MOST_OPTIMIZATIONS" in os.environ:
        yield
        return
    previous = jax.config.read(name)
    jax.config.update(name, True)
    try:
        yield
    finally:
        jax.config.update(name, previous)


def run_simulate(args) -> int:
    figure_format = None if args.figure_format == "none" else args.figure_format
    # the second process for the figures starts now: its start-up overlaps the loads' computation
    with (
        quick_compilation(),
        FigureWorker() if figure_format is not None else contextlib.nullcontext() as worker,
    ):
        return _simulate_with(args, figure_format, worker)


def _simulate_with(args, figure_format: str | None, worker: FigureWorker | None) -> int:
    if args.motion is not None and args.samples is not None:
        raise UserError("--samples: a motion file's rows are its samples; leave --samples out with --motion")
    args.samples = DEFAULT_SAMPLES if args.samples is None else args.samples
    payload, wrench = payload_and_wrench(args)
    base = robot_params(args.params)
    params = payload_params("--payload", base, payload)
    extra = _load_records(payload, wrench)
    own = args.motion is not None or args.duration is not None or args.scale is not None
    try:
        if own:
            results, records, header = simulate_own_motion(args, params, wrench, extra)
        else:
            examples = (args.example,) if args.example else DEFAULT_EXAMPLES
            results = [simulate(params, example, args.samples, wrench=wrench) for example in examples]
    except LoadOverflowError as exc:
        inputs = {"--payload": payload, "--wrench": wrench} | getattr(exc, "inputs", {})
        raise UserError(f"{exc}; {large_inputs(inputs, base, args.params)}") from exc
    if not own:
        records = [
            run_record(
                command_argv(args), params, example_record(r.example, args.samples), column_units(r), **extra
            )
            for r in results
        ]
        header = f"{args.samples} samples over 0..3 s"
    directories = write_results(
        results,
        args.out,
        args.data_format,
        figure_format,
        args.dpi,
        params=params,
        records=records,
        animate=args.animate,
        worker=worker,
    )
    source = args.params or "paper_params()"
    if payload is not None:
        source += (
            f", payload {payload[0]:g} kg at ({payload[1]:g}, {payload[2]:g}) m, J {payload[3]:g} kg m^2"
        )
    if wrench is not None:
        source += f", wrench ({wrench[0]:g} N, {wrench[1]:g} N, {wrench[2]:g} N m) at G"
    print(f"prr3jax simulate: {source}, {header}, float64")
    for result, directory in zip(results, directories, strict=True):
        files = sorted(p.name for p in directory.iterdir())
        print(f"\n{result.example}: peak |value| per leg @ time of peak")
        print(peak_table(result))
        print(f"-> {os.path.relpath(directory)}/ ({len(files)} files: {', '.join(files)})")
    return EXIT_OK


def _load_records(payload, wrench) -> dict:
    """``run.json``'s ``payload`` and ``wrench`` entries for the ``--payload``/``--wrench`` options."""
    extra = {}
    if payload is not None:
        extra["payload"] = {"mass": payload[0], "com": list(payload[1:3]), "inertia": payload[3]}
    if wrench is not None:
        extra["wrench"] = {"source": "--wrench", "value": list(wrench), "point": "G", "frame": "base"}
    return extra


def simulate_own_motion(args, params, wrench=None, extra=None):
    """``simulate --motion FILE.csv``, or the paper examples with ``--duration``/``--scale``:
    ``(simulations, run records, summary header)``; ``wrench`` is ``--wrench`` (constant) and
    ``extra`` the run records' payload and wrench entries."""
    extra = {} if extra is None else extra
    if args.motion is None:
        examples = (args.example,) if args.example else DEFAULT_EXAMPLES
        duration = 3.0 if args.duration is None else args.duration
        scale = 1.0 if args.scale is None else args.scale
        results, records = [], []
        for example in examples:
            t, motion = example_motion(example, args.samples, duration, scale)
            where = f"example {example!r} (duration {duration:g} s, scale {scale:g})"
            try:
                result = simulate_motion(params, example, t, motion, wrench, where=where)
            except LoadOverflowError as exc:
                exc.inputs = {"the rates of --duration/--scale": np.stack([motion.vel, motion.acc])}
                raise
            record = example_record(example, args.samples, duration, scale)
            results.append(result)
            records.append(run_record(command_argv(args), params, record, column_units(result), **extra))
        return results, records, f"{args.samples} samples over 0..{duration:g} s, scale {scale:g}"
    if args.example or args.duration is not None or args.scale is not None:
        raise UserError("--motion: give either a motion file or --example/--duration/--scale, not both")
    data = read_motion_csv(args.motion)
    if wrench is not None and data.wrench is not None:
        raise UserError(f"--wrench: {args.motion} has wrench columns Fx, Fy, Mz; give one or the other")
    if data.acc is not None and data.vel is None:
        raise UserError(
            f"{args.motion}: columns ax, ay, aphi given without vx, vy, vphi; give both groups, or "
            "neither (both then come from a cubic spline of the poses)"
        )
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", RateWarning)
            motion = motion_from_samples(data.t, data.pose, data.vel, data.acc)
    except TimeScaleError as exc:
        raise UserError(f"{args.motion}: row {data.lines[exc.sample]}, column 't': {exc}") from exc
    except ValueError as exc:
        raise UserError(f"{args.motion}: {exc}") from exc
    for w in caught:  # the rates' warnings, by the file's row and column
        m = w.message
        if isinstance(m, RateWarning):
            column = (
                ("vx", "vy", "vphi")[m.component] if m.name == "vel" else ("ax", "ay", "aphi")[m.component]
            )
            warnings.warn(
                f"{args.motion}: row {data.lines[m.sample]}, column {column!r}: {m.detail}", stacklevel=1
            )
        else:
            warnings.warn_explicit(m, w.category, w.filename, w.lineno)
    name = Path(args.motion).stem
    try:
        result = simulate_motion(
            params,
            name,
            data.t,
            motion,
            data.wrench if wrench is None else wrench,
            where=f"motion file {args.motion}",
            rows=data.lines,
        )
    except LoadOverflowError as exc:
        exc.inputs = {
            f"the rates of {args.motion}": np.stack([motion.vel, motion.acc]),
            f"the wrench columns of {args.motion}": data.wrench,
        }
        raise
    rates = (
        "from the file"
        if data.acc is not None and data.vel is not None
        else ("missing rates from a cubic not-a-knot spline of the samples (prr3jax.motion_from_samples)")
    )
    record = {
        "kind": "file",
        "file": os.path.abspath(args.motion),
        "sha256": data.sha256,
        "samples": int(data.t.size),
        "columns": {c: MOTION_COLUMNS[c] for c in data.columns},
        "rates": rates,
    }
    if data.wrench is not None:
        extra = extra | {
            "wrench": {
                "source": "motion file columns Fx, Fy, Mz, per sample",
                "point": "G",
                "frame": "base",
                "units": {"Fx": "N", "Fy": "N", "Mz": "N m"},
            }
        }
    run = run_record(command_argv(args), params, record, column_units(result), **extra)
    span = f"motion file {args.motion} ({data.t.size} samples over {data.t[0]:g}..{data.t[-1]:g} s)"
    return [result], [run], span
