"""``prr3jax loadmap``: every joint load over an x-y grid of poses at given orientations, the
peak-load heatmaps and where the peaks occur; with ``--force-limit``, the payload-capacity and
acceleration-capability maps too; with ``--stiffness``, the stiffness map (and the deflection under
``--wrench``).
"""

from __future__ import annotations

import math
import os
from typing import NamedTuple

import numpy as np

from ..analysis.region import HOME
from ..core.errors import UserError
from ..core.kinematics import FLAG_OVERFLOW, MARGIN
from . import plots
from .files import write_atomically
from .formats import run_record, write_run_json
from .notices import compiling
from .options import (
    EXIT_OK,
    add_output_options,
    command_argv,
    int_at_least,
    large_inputs,
    number_cell,
    numbers_option,
    robot_params,
)

__all__ = [
    "MAX_GRID",
    "add_loadmap_parser",
    "run_loadmap",
    "CapabilityOutputs",
    "capability_maps",
    "StiffnessOutputs",
    "stiffness_maps",
]

#: Upper limit of the points along one axis of a load map (the map's size is checked as well).
MAX_GRID = 100_000
#: About what a first run's compilation of the load map took (s; 39 s first run, 14 s repeated,
#: on the shared 2-core CPU), for the notice.
LOADMAP_COMPILE_S = 25.0


def add_loadmap_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "loadmap",
        help="joint loads over the workspace: peak-load heatmaps and where the peaks occur",
        description=(
            "Every joint load (eqs. 10-17, float64) on an x-y grid at the given orientations, with "
            "one platform acceleration at every pose (default: the static map under gravity). "
            "Writes <out>/loadmap.npz (axes, loads, reach and singularity margins, peaks over phi) "
            "and the heatmaps actuator_peak.png and joint_force_peak.png, then prints each peak "
            "and the pose (x, y, phi) where it occurs. Poses within --margin of a singularity are "
            "masked, and the peaks are over the usable region that holds --home (the connected "
            "singularity-free poses around it, per orientation) unless --whole-grid. Files are "
            "replaced only when the whole run succeeded."
        ),
        epilog=(
            "Exit status: 0 done, 2 bad input (options, parameters file, no reachable pose, "
            "unwritable --out; nothing written), 130 interrupted, 1 internal error."
        ),
    )
    parser.add_argument(
        "--extent",
        nargs=4,
        type=float,
        default=(-0.2, 0.2, -0.2, 0.2),
        metavar=("XMIN", "XMAX", "YMIN", "YMAX"),
        help="grid extent in m (default: %(default)s, covering the paper's workspace)",
    )
    parser.add_argument(
        "--grid",
        nargs=2,
        type=int_at_least(2, "", MAX_GRID, " (the limit per axis)"),
        default=(201, 201),
        metavar=("NX", "NY"),
        help=f"grid points along x and y, ends included (2 to {MAX_GRID:,}; default %(default)s)",
    )
    parser.add_argument(
        "--phi",
        nargs="+",
        type=float,
        default=(0.0,),
        metavar="DEG",
        help="platform orientations in degrees, increasing; peaks are over all (default 0)",
    )
    parser.add_argument(
        "--acc",
        nargs=3,
        type=float,
        default=None,
        metavar=("AX", "AY", "ALPHA"),
        help="platform acceleration at every pose, m/s^2 and rad/s^2 (default: static, zero)",
    )
    parser.add_argument(
        "--margin",
        type=float,
        default=MARGIN,
        help="mask poses whose serial margin |u.e| or normalised parallel margin is at or below this, "
        "so the loads next to singular curves do not dominate the map (0 <= M < 1; default "
        "%(default)s, as the API's margin; docs/conventions.md, Usable poses)",
    )
    parser.add_argument(
        "--home",
        nargs=2,
        type=float,
        default=HOME,
        metavar=("X", "Y"),
        help="home position in m: the peaks are over the connected usable region that holds the grid "
        "point nearest it, per orientation (default %(default)s, the centre)",
    )
    parser.add_argument(
        "--whole-grid",
        action="store_true",
        help="report the peaks over every usable pose of the grid instead of the home pose's region",
    )
    add_capability_options(parser)
    parser.add_argument(
        "--wrench",
        metavar="FX,FY,MZ",
        help="external wrench on the platform at G at every pose, N and N m (base frame): in the loads, "
        "the capability maps and the deflection of --stiffness (default: none)",
    )
    parser.add_argument(
        "--stiffness",
        metavar="KA,KR",
        help="actuator and rod stiffness in N/m: adds the stiffness map (stiffness.png; arrays stiffness_* "
        "in loadmap.npz), at the balance under --wrench if given (with the deflection), else unloaded",
    )
    parser.add_argument(
        "--params", metavar="FILE.toml", help="TOML file overriding fields of the paper's robot (as simulate)"
    )
    add_output_options(parser, "prr3jax-loadmap", figures="the heatmaps")
    parser.set_defaults(func=run_loadmap)


def _check_loadmap_args(args) -> None:
    """Raise :class:`UserError` naming the first bad option (before anything is computed)."""
    xmin, xmax, ymin, ymax = args.extent
    if not all(math.isfinite(v) for v in args.extent) or not (xmin < xmax and ymin < ymax):
        raise UserError(f"--extent: expected finite XMIN < XMAX and YMIN < YMAX, got {args.extent}")
    if not all(math.isfinite(v) for v in args.phi) or any(
        b <= a for a, b in zip(args.phi, args.phi[1:], strict=False)
    ):
        raise UserError(f"--phi: expected finite, strictly increasing angles in degrees, got {args.phi}")
    if args.acc is not None and not all(math.isfinite(v) for v in args.acc):
        raise UserError(f"--acc: expected finite AX AY ALPHA, got {args.acc}")
    if not (math.isfinite(args.margin) and 0 <= args.margin < 1):
        raise UserError(f"--margin: expected a number in [0, 1), got {args.margin}")
    if not all(math.isfinite(v) for v in args.home):
        raise UserError(f"--home: expected finite X Y in m, got {args.home}")
    check_capability_options(args)
    if args.wrench is not None:
        args.wrench = numbers_option("--wrench", args.wrench, (3,), "FX,FY,MZ")
    if args.stiffness is not None:
        k = numbers_option("--stiffness", args.stiffness, (2,), "KA,KR")
        if min(k) <= 0:
            raise UserError(f"--stiffness: expected spring rates > 0 N/m, got {args.stiffness!r}")
        args.stiffness = k


def run_loadmap(args) -> int:
    from ..analysis import maps as workspace  # here, not at import: keeps `prr3jax --help` quick

    _check_loadmap_args(args)
    params = robot_params(args.params)
    xmin, xmax, ymin, ymax = args.extent
    x, y = np.linspace(xmin, xmax, args.grid[0]), np.linspace(ymin, ymax, args.grid[1])
    phi = np.radians(args.phi)
    try:
        with compiling("loadmap", "the load map", LOADMAP_COMPILE_S):
            result = workspace.load_map(
                params, x, y, phi, acc=args.acc, wrench=args.wrench, margin=args.margin
            )
    except ValueError as exc:  # a grid too large for a full map
        raise UserError(f"--grid/--phi: {exc}") from exc
    over = "all" if args.whole_grid else "usable"
    peaks = result.peaks(region=over, home=args.home)
    if not np.any(np.asarray(peaks.reachable)):
        _refuse_overflow("the load map", result.loads.flags, {"--acc": args.acc}, params, args.params)
        raise UserError("--extent/--phi: no pose of the grid is reachable and away from singularities")
    if not np.any(np.isfinite(np.asarray(peaks.actuator))):
        raise UserError(
            f"--home: the grid point nearest {tuple(args.home)} is not usable at any orientation "
            "(use --whole-grid, or another --home)"
        )
    arrays = {"x": x, "y": y, "phi": phi, "reachable": result.reachable}
    arrays.update(result.loads._asdict())
    arrays.update(
        serial_margin=result.diagnostics.serial_margin, parallel_margin=result.diagnostics.parallel_margin
    )
    arrays["usable_region"] = result.usable_region(args.home)
    arrays.update(
        {f"peak_{k}": v for k, v in peaks._asdict().items() if k not in ("x", "y", "phi") and v is not None}
    )

    with compiling("loadmap", "the capacity maps", LOADMAP_COMPILE_S, enable=args.force_limit is not None):
        capability = capability_maps(args, params, x, y, phi, peaks)
    arrays.update(capability.arrays)
    stiffness = stiffness_maps(args, params, x, y, phi, peaks)
    arrays.update(stiffness.arrays)

    motion_record = {
        "kind": "static" if args.acc is None else "constant platform acceleration",
        "acc": None if args.acc is None else list(args.acc),
        "acc_units": ["m/s^2", "m/s^2", "rad/s^2"],
        "extent_m": list(args.extent),
        "grid": list(args.grid),
        "phi_deg": list(args.phi),
        "margin": args.margin,
        "home_m": list(args.home),
        "peaks_over": "whole grid" if args.whole_grid else "usable region of the home pose",
    }
    if capability.record:
        motion_record["capability"] = capability.record
    if stiffness.record:
        motion_record["stiffness"] = stiffness.record
    units = {k: capability.units.get(k) or stiffness.UNITS.get(k) or _loadmap_unit(k) for k in arrays}
    wrench = (
        None if args.wrench is None else {"value": list(args.wrench), "units": ["N", "N", "N m"], "at": "G"}
    )
    record = run_record(command_argv(args), params, motion_record, units, file="loadmap.npz", wrench=wrench)

    def write(staging):
        np.savez(staging / "loadmap.npz", **{k: np.asarray(v) for k, v in arrays.items()})
        write_run_json(record, staging)
        figures = plots.save_load_map_figures(peaks, staging, "png", args.dpi)
        for stem, fig in {**capability.figures(), **stiffness.figures()}.items():
            fig.savefig(staging / f"{stem}.png", dpi=args.dpi, format="png")
            figures.append(staging / f"{stem}.png")
        return ["loadmap.npz", "run.json"] + [p.name for p in figures]

    paths = write_atomically(args.out, write)
    motion = "static" if args.acc is None else f"acc = {tuple(args.acc)}"
    print(
        f"prr3jax loadmap: {args.params or 'paper_params()'}, {args.grid[0]} x {args.grid[1]} x {phi.size} "
        f"poses, {motion}, float64, margin {args.margin:g}; usable: {float(np.mean(result.loads.valid)):.1%}"
    )
    if args.whole_grid:
        print("  peaks over every usable pose of the grid (--whole-grid)")
    else:
        share = float(np.mean(result.usable_region(args.home)))
        print(
            f"  peaks over the usable region of the home pose ({args.home[0]:g}, {args.home[1]:g}) m: the "
            f"connected singularity-free poses around it, per orientation, {share:.1%} of the grid "
            "(--whole-grid: every usable pose)"
        )
    rows = [
        (f"|f10| leg {leg}", peaks.actuator[..., i], peaks.actuator_phi[..., i])
        for i, leg in enumerate("ABC")
    ]
    rows.append(("max joint force", peaks.joint_force, peaks.joint_force_phi))
    for name, values, at in rows:
        values, at = np.asarray(values), np.asarray(at)
        i, j = np.unravel_index(np.nanargmax(values), values.shape)
        print(
            f"  peak {name:<16}{number_cell(values[i, j])} N at x = {x[i]:.4f} m, y = {y[j]:.4f} m, "
            f"phi = {np.degrees(at[i, j]):.2f} deg"
        )
    print(peak_positions(result, over, args.home))
    for line in capability.summary + stiffness.summary:
        print(line)
    print(f"-> {os.path.relpath(paths[0].parent)}/ ({', '.join(p.name for p in paths)})")
    return EXIT_OK


def _minimum_lines(rows, x, y, cell: str, short: str) -> list[str]:
    """The summary line of each ``(name, values over (x, y), unit)`` with a finite value: where
    its minimum sits, and its maximum (``cell``, ``short``: the number formats)."""
    lines = []
    for name, values, unit in rows:
        if np.any(np.isfinite(values)):
            i, j = np.unravel_index(np.nanargmin(values), values.shape)
            lines.append(
                f"  min {name:<17}{values[i, j]:{cell}} {unit} at x = {x[i]:.4f} m, y = {y[j]:.4f} m "
                f"(max {np.nanmax(values):{short}} {unit}; over the valid grid, every orientation)"
            )
    return lines


def _refuse_overflow(what: str, flags, inputs: dict, params, params_file) -> None:
    """A :class:`UserError` naming the inputs to blame when loads of ``what`` overflow float64
    (``FLAG_OVERFLOW`` on some pose), for a map left with no valid pose."""
    if np.any(np.asarray(flags) & FLAG_OVERFLOW):
        raise UserError(
            f"{what} has no valid pose: the loads overflow float64 at every pose in reach; "
            + large_inputs(inputs, params, params_file)
        )


def peak_positions(result, region: str, home) -> str:
    """Where each printed peak sits (:meth:`~prr3jax.LoadMap.peak`): inside the region, or on
    its edge, where the margin that cuts the region sets it, so that it moves with ``--margin``
    and ``--grid`` (a finer grid reaches closer to the singularity)."""
    names = [(f"|f10| leg {leg}", "actuator", i) for i, leg in enumerate("ABC")]
    names.append(("max joint force", "joint_force", None))
    edge, inside, grid = [], [], []
    for name, load, leg in names:
        p = result.peak(load, leg, region=region, home=home)
        if p.on_edge:
            margin = p.serial_margin if p.depends_on == "serial" else p.parallel_margin
            edge.append(f"{name} ({p.depends_on} margin {margin:.3g})")
        else:
            (grid if p.on_grid_edge else inside).append(name)
    parts = []
    if edge:
        cut = ", ".join(f"{t:g}" for t in result.tolerances) if result.tolerances is not None else "?"
        parts.append(
            f"on the usable region's edge, set by the margin that cuts it (serial, parallel: {cut}), so "
            f"they move with --margin and --grid: {', '.join(edge)}"
        )
    if grid:
        parts.append(f"on the grid's edge (a larger --extent may find more): {', '.join(grid)}")
    if inside:
        parts.append(f"inside the region: {', '.join(inside)}")
    return "  peaks " + "; ".join(parts)


def _loadmap_unit(name: str) -> str:
    """Unit of an array of ``loadmap.npz``."""
    base = name.removeprefix("peak_")
    if base in ("x", "y"):
        return "m"
    if base == "phi" or base.endswith("_phi"):
        return "rad"
    if base in ("guide_moment",):
        return "N m"
    if base in ("actuator", "guide_normal", "slider_rod", "rod_platform", "joint_force"):
        return "N"
    return "1"


# -- loadmap --force-limit: the capability maps -------------------------------------------------


def add_capability_options(parser) -> None:
    """``loadmap``'s options of the payload-capacity and acceleration-capability maps."""
    parser.add_argument(
        "--force-limit",
        metavar="N[,NB,NC]",
        help="actuator force limit in N (one for every leg, or one per leg A, B, C): adds the maps of "
        "the largest payload (capacity.png) and of the platform acceleration reachable in every "
        "direction (acceleration_capability.png) within it, at the --acc of the map",
    )
    parser.add_argument(
        "--joint-force-limit",
        metavar="N",
        help="also bound every joint-force magnitude |f21|, |f32| (N) in the payload capacity",
    )
    parser.add_argument(
        "--payload-com",
        metavar="CX,CY",
        help="the payload's centre of mass from G in the platform frame, m (default 0,0)",
    )
    parser.add_argument(
        "--payload-mass",
        metavar="KG",
        help="the payload carried in the acceleration-capability map, kg (default 0)",
    )


def check_capability_options(args) -> None:
    """The capability options as numbers on ``args`` (``UserError`` in one line when bad)."""
    given = [o for o in ("joint_force_limit", "payload_com", "payload_mass") if getattr(args, o) is not None]
    if args.force_limit is None:
        if given:
            option = "--" + given[0].replace("_", "-")
            raise UserError(
                f"{option}: needs --force-limit N (the capability maps are computed only with it)"
            )
        return
    limit = numbers_option("--force-limit", args.force_limit, (1, 3), "N or NA,NB,NC")
    if min(limit) <= 0:
        raise UserError(f"--force-limit: expected limits > 0 N, got {args.force_limit!r}")
    args.force_limit = limit[0] if len(limit) == 1 else limit
    if args.joint_force_limit is not None:
        (joint,) = numbers_option("--joint-force-limit", args.joint_force_limit, (1,), "N")
        if joint <= 0:
            raise UserError(f"--joint-force-limit: expected a limit > 0 N, got {args.joint_force_limit!r}")
        args.joint_force_limit = joint
    com = args.payload_com
    args.payload_com = [0.0, 0.0] if com is None else numbers_option("--payload-com", com, (2,), "CX,CY")
    mass = args.payload_mass
    args.payload_mass = 0.0 if mass is None else numbers_option("--payload-mass", mass, (1,), "KG")[0]
    if args.payload_mass < 0:
        raise UserError(f"--payload-mass: expected a mass >= 0 kg, got {mass!r}")


class CapabilityOutputs:
    """What ``loadmap --force-limit`` adds: arrays, their units, the run record, figures, lines."""

    UNITS = {
        "capacity": "kg",
        "capacity_over_phi": "kg",
        "capacity_binding": "1 (index in capacity_limits)",
        "capacity_feasible": "1",
        "acc_capability": "m/s^2",
        "acc_capability_over_phi": "m/s^2",
        "acc_capability_translational": "m/s^2",
        "acc_capability_translational_over_phi": "m/s^2",
        "acc_capability_angular": "rad/s^2",
        "acc_capability_best": "m/s^2",
    }

    def __init__(self, arrays=None, record=None, figures=None, summary=()):
        self.arrays = arrays or {}
        self.record = record
        self.units = self.UNITS if arrays else {}
        self.figures = figures or dict
        self.summary = list(summary)


def capability_maps(args, params, x, y, phi, peaks) -> CapabilityOutputs:
    """:func:`~prr3jax.capacity_map` and :func:`~prr3jax.acceleration_map` on the load map's grid."""
    # here, not at import: keeps `prr3jax --help` quick
    from ..analysis import maps as workspace
    from ..analysis.capability import CAPACITY_LIMITS

    if args.force_limit is None:
        return CapabilityOutputs()
    tols = dict(margin=args.margin, progress=False)
    cap = workspace.capacity_map(
        params,
        x,
        y,
        phi,
        force_limit=args.force_limit,
        payload_com=args.payload_com,
        acc=args.acc,
        wrench=args.wrench,
        joint_force_limit=args.joint_force_limit,
        **tols,
    )
    accel = workspace.acceleration_map(
        params,
        x,
        y,
        phi,
        force_limit=args.force_limit,
        payload_mass=args.payload_mass,
        payload_com=args.payload_com,
        wrench=args.wrench,
        **tols,
    )
    payload = np.asarray(cap.payload)
    over_phi = np.asarray(cap.over_orientations())
    for name, values, flags, inputs in (
        ("the payload-capacity map", payload, cap.diagnostics.flags, {"--force-limit": args.force_limit}),
        (
            "the acceleration-capability map",
            np.asarray(accel.isotropic),
            accel.diagnostics.flags,
            {"--payload-mass": args.payload_mass, "--force-limit": args.force_limit},
        ),
    ):
        if not np.any(np.isfinite(values)):  # never an empty figure
            inputs = inputs | {"--acc": args.acc, "--payload-com": args.payload_com}
            _refuse_overflow(name, flags, inputs, params, args.params)
            raise UserError(f"--force-limit: {name} has no valid pose (every pose is flagged)")
    # the limit that binds at the orientation where the capacity is smallest
    k = np.argmin(np.where(np.isnan(payload), np.inf, payload), axis=-1)
    binding = np.take_along_axis(np.asarray(cap.binding), k[..., None], -1)[..., 0]
    arrays = {
        "capacity": payload,
        "capacity_over_phi": over_phi,
        "capacity_binding": np.asarray(cap.binding),
        "capacity_feasible": np.asarray(cap.feasible),
        "capacity_limits": np.array(CAPACITY_LIMITS),
        "acc_capability": np.asarray(accel.isotropic),
        "acc_capability_over_phi": np.asarray(accel.over_orientations()),
        "acc_capability_translational": np.asarray(accel.translational),
        "acc_capability_translational_over_phi": np.asarray(accel.over_orientations(accel.translational)),
        "acc_capability_angular": np.asarray(accel.angular),
        "acc_capability_best": np.asarray(accel.best),
    }
    record = {
        "force_limit_N": args.force_limit,
        "joint_force_limit_N": args.joint_force_limit,
        "payload_com_m": list(args.payload_com),
        "payload_inertia_kg_m2": 0.0,
        "capacity_at": "the map's acc and wrench"
        if args.acc is not None or args.wrench is not None
        else "static (zero velocity and acceleration)",
        "acc_capability_payload_kg": args.payload_mass,
        "acc_capability_velocity": "rest",
        "acc_capability_length_m": float(np.asarray(params.platform_radius)),
        "acc_capability_space": "(x'', y'', length * phi''), m/s^2",
    }

    limits = ", ".join(f"{v:g}" for v in np.atleast_1d(np.asarray(args.force_limit, float)))
    within = f"within $|f_{{10}}| \\leq$ {limits} N"
    if args.joint_force_limit is not None:
        within += f", joint forces $\\leq$ {args.joint_force_limit:g} N"

    def figures():
        return {
            "capacity": plots.capacity_map_figure(
                peaks, over_phi, binding, limits=CAPACITY_LIMITS, title=f"Payload capacity {within}"
            ),
            "acceleration_capability": plots.acceleration_map_figure(
                peaks,
                arrays["acc_capability_over_phi"],
                arrays["acc_capability_translational_over_phi"],
                title=f"Acceleration capability, payload {args.payload_mass:g} kg, "
                + within.split(", joint")[0],
            ),
        }

    rows = (
        ("payload capacity", over_phi, "kg"),
        ("acc. capability", arrays["acc_capability_over_phi"], "m/s^2"),
    )
    summary = _minimum_lines(rows, x, y, "12.4f", ".4f")
    return CapabilityOutputs(arrays, record, figures, summary)


# -- loadmap --stiffness: the stiffness map -------------------------------------------------------


class StiffnessOutputs(NamedTuple):
    """What ``loadmap --stiffness`` adds: arrays, the run record, figures, lines."""

    arrays: dict = {}
    record: dict | None = None
    figures: object = dict
    summary: list = []
    UNITS = {
        "stiffness_translational": "N/m",
        "stiffness_translational_over_phi": "N/m",
        "stiffness_rotational": "N m/rad",
        "stiffness_rotational_over_phi": "N m/rad",
        "stiffness_softest_direction": "1 (unit vector, x >= 0)",
        "stiffness_matrix": "N/m, N/rad; N m/m, N m/rad (rows Fx, Fy, Mz; columns x, y, phi)",
        "stiffness_flags": "1 (bit flags, docs/conventions.md, Stiffness)",
        "deflection": "m, m, rad",
    }


def stiffness_maps(args, params, x, y, phi, peaks) -> StiffnessOutputs:
    """:func:`~prr3jax.stiffness_map` on the load map's grid (``--stiffness KA,KR``)."""
    # here, not at import: keeps `prr3jax --help` quick
    from ..analysis import maps as workspace
    from ..analysis.stiffness import Stiffness

    if args.stiffness is None:
        return StiffnessOutputs()
    ka, kr = args.stiffness
    m = workspace.stiffness_map(
        params, x, y, phi, Stiffness(ka, kr), args.wrench, margin=args.margin, progress=False
    )
    translational, rotational = np.asarray(m.translational), np.asarray(m.rotational)
    over_phi = _nan_min(translational)
    # the softest direction at the orientation where the translational stiffness is smallest
    k = np.argmin(np.where(np.isnan(translational), np.inf, translational), axis=-1)
    direction = np.take_along_axis(np.asarray(m.softest_direction), k[..., None, None], -2)[..., 0, :]
    arrays = {
        "stiffness_translational": translational,
        "stiffness_translational_over_phi": over_phi,
        "stiffness_rotational": rotational,
        "stiffness_rotational_over_phi": _nan_min(rotational),
        "stiffness_softest_direction": np.asarray(m.softest_direction),
        "stiffness_matrix": np.asarray(m.matrix),
        "stiffness_flags": np.asarray(m.diagnostics.flags),
    }
    if m.displacement is not None:
        arrays["deflection"] = np.asarray(m.displacement)
    record = {
        "actuator_stiffness_N_per_m": ka,
        "rod_stiffness_N_per_m": kr,
        "at": "the balance under the map's wrench" if args.wrench is not None else "unloaded",
    }
    loaded = f"under wrench {tuple(args.wrench)}" if args.wrench is not None else "unloaded"

    def figures():
        return {
            "stiffness": plots.stiffness_map_figure(
                peaks,
                over_phi,
                arrays["stiffness_rotational_over_phi"],
                direction,
                title=f"Stiffness, $k_a$ = {ka:g} N/m, $k_r$ = {kr:g} N/m, {loaded}",
            )
        }

    rows = (
        ("transl. stiffness", over_phi, "N/m"),
        ("rot. stiffness", arrays["stiffness_rotational_over_phi"], "N m/rad"),
    )
    summary = _minimum_lines(rows, x, y, "12.4g", ".4g")
    if m.displacement is not None:
        moved = np.hypot(arrays["deflection"][..., 0], arrays["deflection"][..., 1])
        if np.any(np.isfinite(moved)):
            summary.append(f"  max deflection of G    {np.nanmax(moved):12.4g} m under the wrench")
    return StiffnessOutputs(arrays, record, figures, summary)


def _nan_min(values):
    """Minimum over the orientations (last axis), NaN where none is valid."""
    filled = np.where(np.isnan(values), np.inf, values)
    return np.where(np.all(np.isnan(values), axis=-1), np.nan, filled.min(axis=-1))
