"""The ``prr3jax`` command line: ``prr3jax simulate`` reproduces the paper's Figs. 2-13.

Each subcommand is a ``add_<name>_parser(subparsers)`` that sets ``func(args) -> int``; add
``loadmap`` or ``optimize`` the same way. Exit status: 0 success, 1 internal error, 2 user error
(bad option, parameters file, unreachable motion, unwritable output), 130 interrupted.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import traceback
import warnings

import jax

from ..analysis.region import HOME
from ..core.kinematics import MARGIN
from ..core.model import PARAM_FIELDS, STATIC_FIELDS, paper_params, with_payload
from ..core.motion import PAPER_EXAMPLES
from . import simulate as sim
from .figure_worker import FigureWorker
from .files import UserError, discard_staging, installed_outputs, write_atomically

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
FIGURE_FORMATS = ("png", "pdf", "svg", "none")


#: Upper limits of the counts a command accepts (memory and time stay bounded; exit 2 beyond).
MAX_SAMPLES = 100_000  # simulate: ~90 MB of CSV and figures of 1e5 points
MAX_OPTIMIZE_SAMPLES = 10_000  # optimize: every step differentiates the whole task
MAX_DPI = 1200  # a 1200 dpi figure is ~10^4 pixels wide
MAX_STEPS = 1_000_000  # optimize: the history keeps every step
MAX_GRID = 100_000  # points along one axis of a load map (the map's size is checked as well)


def _int_at_least(minimum: int, why: str = "", maximum: int | None = None, limit_why: str = ""):
    """An argparse ``type`` for integers ``>= minimum`` (and ``<= maximum``, when given)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}{why}, got {value}")
        if maximum is not None and value > maximum:
            raise argparse.ArgumentTypeError(f"must be <= {maximum:,}{limit_why}, got {value:,}")
        return value

    return parse


def add_output_options(
    parser, out: str, *, figures: str = "raster figures", figure_format: bool = False, dpi: bool = True
) -> None:
    """The options the commands share: ``--out DIR`` (default ``out``), ``--figure-format`` (where
    the command writes its figures in a choice of formats), ``--dpi`` (at most ``MAX_DPI``) and
    ``--debug``."""
    parser.add_argument("--out", default=out, metavar="DIR", help="output directory (default %(default)s)")
    if figure_format:
        parser.add_argument(
            "--figure-format",
            choices=FIGURE_FORMATS,
            default="png",
            help="figure file format, or none (default %(default)s)",
        )
    if dpi:
        parser.add_argument(
            "--dpi",
            type=_int_at_least(1, "", MAX_DPI, " (the limit for figures)"),
            default=150,
            help=f"resolution of {figures} (1 to {MAX_DPI}; default %(default)s)",
        )
    parser.add_argument("--debug", action="store_true", help="show Python tracebacks on errors")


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
        type=_int_at_least(2, " (the two ends of 0..3 s)", MAX_SAMPLES, " (the limit of this command)"),
        default=301,
        help=f"time samples, equally spaced over 0..3 s inclusive (2 to {MAX_SAMPLES:,}; "
        "default %(default)s)",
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
        "given; missing rates come from a cubic not-a-knot spline of the samples) and Fx, Fy, Mz "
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
        type=_int_at_least(2, "", MAX_GRID, " (the limit per axis)"),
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
        "--params", metavar="FILE.toml", help="TOML file overriding fields of the paper's robot (as simulate)"
    )
    add_output_options(parser, "prr3jax-loadmap", figures="the heatmaps")
    parser.set_defaults(func=run_loadmap)


def _check_loadmap_args(args) -> None:
    """Raise ``SimulationError`` naming the first bad option (before anything is computed)."""
    import math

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


def add_optimize_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "optimize",
        help="gradient-based design sizing (optax) to a workspace and payload requirement",
        description=(
            "Size the robot by Adam on design variables scaled by their bounds (prr3jax.design). "
            "Default problem: the paper's robot, variables base radius, platform radius, slider "
            "length, rod length and rod tube outer diameter within [0.6 x, 1.4 x] of the paper's; "
            "requirement: every pose in the disc of radius 0.05 m about the centre over phi in "
            "[-15, 15] degrees reachable with u.e >= 0.3 and a parallel margin >= 0.2, and a 2 kg "
            "payload (centre of mass 2 cm off G, 0.005 kg m^2) carried along the paper's translation "
            "and rotation examples and held still across that workspace with every actuator force "
            "within 100 N; objective the peak |actuator force| along the examples (a log-sum-exp "
            "while optimising). The optimum is checked on a dense grid afterwards. Writes "
            "<out>/result.json (the best feasible design, the requirement, the dense check), "
            "<out>/convergence.png (and pareto.png with --pareto), in float64."
        ),
        epilog="Exit status: 0 done, 2 bad input (config, infeasible start, unwritable --out), 1 internal.",
    )
    parser.add_argument(
        "--config",
        metavar="FILE.toml",
        help="problem file: objective, [variables] name = [lower, upper], [design], [task] "
        "(examples, samples), [constraints], [workspace] (center, radius, phi in m and rad), "
        "[payload] (mass, com, inertia), steps (see prr3jax.design.load_problem)",
    )
    parser.add_argument(
        "--params",
        metavar="FILE.toml",
        help="start from this robot (as simulate --params): its lengths and masses give the initial "
        "design, its angles, gravity, platform_com and working_modes stay",
    )
    parser.add_argument(
        "--payload",
        metavar="MASS[,CX,CY[,IZZ]]",
        help="the payload to carry, kg, its centre of mass in m from G (platform frame), its own "
        "inertia in kg m^2 (replaces the default 2,0.02,0,0.005 and the config's [payload])",
    )
    parser.add_argument(
        "--force-limit",
        type=float,
        metavar="N",
        help="actuator force limit in N along the motions and across the workspace (default: "
        "config, else 100)",
    )
    parser.add_argument(
        "--pareto",
        type=_int_at_least(2, " (the two ends of the front)", 50, " (the limit of this command)"),
        metavar="N",
        help="also compute N feasible designs trading moving mass against the objective "
        "(epsilon-constraint), into result.json and pareto.png",
    )
    parser.add_argument(
        "--steps",
        type=_int_at_least(0, "", MAX_STEPS, " (the limit of this command)"),
        help=f"optimiser steps (0 to {MAX_STEPS:,}; default: config, else 200)",
    )
    parser.add_argument(
        "--samples",
        type=_int_at_least(2, "", MAX_OPTIMIZE_SAMPLES, " (the limit of this command)"),
        help=f"time samples per example over 0..3 s (2 to {MAX_OPTIMIZE_SAMPLES:,}; "
        "default: config, else 61)",
    )
    add_output_options(parser, "prr3jax-optimize", dpi=False)
    parser.set_defaults(func=run_optimize)


def _optimize_overrides(args) -> dict:
    """:func:`prr3jax.design.make_problem` arguments from the command line (checked)."""
    import math

    from ..analysis import design

    overrides = {"samples": args.samples} if args.samples else {}
    if args.params:
        overrides["params"] = sim.load_params(args.params)
    payload, _ = payload_and_wrench(args)
    if payload is not None:
        overrides["payload"] = design.Payload(payload[0], tuple(payload[1:3]), payload[3])
    if args.force_limit is not None:
        if not (math.isfinite(args.force_limit) and args.force_limit > 0):
            raise UserError(f"--force-limit: expected a finite number of newtons > 0, got {args.force_limit}")
        overrides["force_limit"] = args.force_limit
    return overrides


def run_optimize(args) -> int:
    from ..analysis import design
    from . import design_files

    overrides = _optimize_overrides(args)
    limits = {"force_limit": overrides.pop("force_limit")} if "force_limit" in overrides else {}
    steps = 200
    if args.config:
        problem = design_files.load_problem(args.config, constraint_overrides=limits, **overrides)
        steps = design_files.config_steps(args.config, steps)
    else:
        problem = design.make_problem(constraints=design.Constraints(**limits), **overrides)
    steps = args.steps if args.steps is not None else steps
    result = design.optimize(problem, steps)
    front = design.pareto_front(problem, args.pareto, steps) if args.pareto else None
    record = _optimize_record(args, result)
    paths = design_files.write_result(result, args.out, extra_files={"run.json": record}, pareto=front)
    init, best = result.initial, result.optimized
    unit = design.OBJECTIVES[problem.objective][0]
    print(f"prr3jax optimize: {args.config or 'default problem'}, {problem.objective}, float64")
    print(design.describe_requirement(problem))
    print(f"initial   {init['objective']:.6g} {unit} (peak |f10| {init['peak_actuator_force']:.6g} N)")
    print(f"optimized {best['objective']:.6g} {unit} (peak |f10| {best['peak_actuator_force']:.6g} N)")
    ends = design_files.result_json(result)["optimized"]["at_bounds"]
    print(
        "variables: "
        + ", ".join(f"{n} {v:.4g} ({ends[n]})" for n, v in zip(problem.variables, best["x"], strict=True))
    )
    print(design.describe_verification(result.verification))
    if front is not None:
        print(f"pareto front ({args.pareto} designs): moving mass [kg] -> {problem.objective} [{unit}]")
        for mass, obj, ok in zip(front["moving_mass"], front["objective"], front["verified"], strict=True):
            print(f"  {mass:8.4f} -> {obj:.6g}" + ("" if ok else "  (fails the dense check)"))
    print(f"-> {', '.join(os.path.relpath(p) for p in paths)}")
    return EXIT_OK


def _optimize_record(args, result) -> str:
    """``run.json`` of ``optimize``: the optimized design's parameters (and the initial ones)."""
    import json

    from .formats import params_record

    p = result.problem
    task = dict(p.task_spec)
    extra = {}
    if p.payload is not None:
        extra["payload"] = p.payload.record()
    record = sim.run_record(
        _argv(args),
        p.robot(result.optimized["x"]),
        {"kind": "paper examples", "examples": list(task.get("examples", ())), "samples": task["samples"]},
        {},
        initial_params=params_record(p.robot(result.initial["x"])),
        config=args.config,
        files={"result.json": "the best feasible design and the history", "convergence.png": "figure"},
        **extra,
    )
    return json.dumps(record, indent=2, allow_nan=False) + "\n"


def add_identify_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "identify",
        help="identify the base inertial parameters from measured loads (least squares)",
        description=(
            "Least-squares identification of the base inertial parameters (prr3jax.identify) from a "
            "measured trajectory: a CSV file with columns t, x, y, phi (s, m, rad), optional rates "
            "vx, vy, vphi, ax, ay, aphi (else a not-a-knot cubic spline of the poses gives them), and "
            "the measured actuator forces f10_A, f10_B, f10_C (N); with --rows all also f10y_L, m10_L, "
            "f21x_L, f21y_L, f32x_L, f32y_L (L = A, B, C, the paper's local frames, as loads.csv of "
            "prr3jax simulate). Writes <out>/identified.json (base parameter names, values, std, "
            "condition number, residual) and <out>/fit.png, in float64. Samples with a NaN load are "
            "dropped with a warning."
        ),
        epilog="Exit status: 0 done, 2 bad input (data or parameters file, unwritable --out), 1 internal.",
    )
    parser.add_argument("--data", required=True, metavar="FILE.csv", help="measured trajectory and loads")
    parser.add_argument(
        "--params",
        metavar="FILE.toml",
        help="TOML file overriding fields of the paper's robot (as simulate): the geometry and gravity "
        "used, and the prior for the physically consistent design",
    )
    parser.add_argument(
        "--rows",
        choices=("actuator", "all"),
        default="actuator",
        help="loads used: the actuator forces, or all 21 loads (default %(default)s)",
    )
    add_output_options(parser, "prr3jax-identify", figures="fit.png")
    parser.set_defaults(func=run_identify)


def run_identify(args) -> int:
    import json

    from ..analysis import identification as ident

    params = sim.load_params(args.params) if args.params else paper_params()
    data = ident.read_measurements(args.data, params, args.rows)
    try:
        result = ident.identify(params, data.motion, data.measured, rows=args.rows)
    except ValueError as exc:
        raise UserError(f"{args.data}: {exc}") from exc
    predicted = result.predict(data.motion)

    def write(staging):
        (staging / "identified.json").write_text(json.dumps(ident.result_table(result), indent=2) + "\n")
        ident.fit_figure(data.t, data.measured, predicted, result.rows).savefig(
            staging / "fit.png", dpi=args.dpi
        )
        return ["identified.json", "fit.png"]

    paths = write_atomically(args.out, write)
    rates = "from the file" if data.rates_given else "from a cubic spline of the poses"
    print(
        f"prr3jax identify: {args.data}, {result.n_samples} samples ({result.dropped} dropped), rows "
        f"{args.rows}, rates {rates}, float64"
    )
    print(f"condition number {result.condition:.4g}, residual rms {result.residual_rms:.4g}")
    width = max(len(n) for n in result.names)
    for name, value, std in zip(result.names, result.base, result.std, strict=True):
        print(f"  {name:<{width}}  {value:14.6g} +- {std:.3g}")
    print(f"-> {os.path.relpath(paths[0].parent)}/ ({', '.join(p.name for p in paths)})")
    return EXIT_OK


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
    limit = _numbers_option("--force-limit", args.force_limit, (1, 3), "N or NA,NB,NC")
    if min(limit) <= 0:
        raise UserError(f"--force-limit: expected limits > 0 N, got {args.force_limit!r}")
    args.force_limit = limit[0] if len(limit) == 1 else limit
    if args.joint_force_limit is not None:
        (joint,) = _numbers_option("--joint-force-limit", args.joint_force_limit, (1,), "N")
        if joint <= 0:
            raise UserError(f"--joint-force-limit: expected a limit > 0 N, got {args.joint_force_limit!r}")
        args.joint_force_limit = joint
    com = args.payload_com
    args.payload_com = [0.0, 0.0] if com is None else _numbers_option("--payload-com", com, (2,), "CX,CY")
    mass = args.payload_mass
    args.payload_mass = 0.0 if mass is None else _numbers_option("--payload-mass", mass, (1,), "KG")[0]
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
    import numpy as np

    from ..analysis import maps as workspace
    from ..analysis.capability import CAPACITY_LIMITS
    from . import plots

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
        **tols,
    )
    payload = np.asarray(cap.payload)
    over_phi = np.asarray(cap.over_orientations())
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
        "capacity_at": "the map's acc" if args.acc is not None else "static (zero velocity and acceleration)",
        "acc_capability_payload_kg": args.payload_mass,
        "acc_capability_velocity": "rest",
        "acc_capability_length_m": float(np.asarray(params.platform_radius)),
        "acc_capability_space": "(x'', y'', length * phi''), m/s^2",
    }

    within = f"within $|f_{{10}}| \\leq$ {np.array2string(np.asarray(args.force_limit), separator=', ')} N"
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

    summary = []
    for name, values, unit in (
        ("payload capacity", over_phi, "kg"),
        ("acc. capability", arrays["acc_capability_over_phi"], "m/s^2"),
    ):
        if np.any(np.isfinite(values)):
            i, j = np.unravel_index(np.nanargmin(values), values.shape)
            summary.append(
                f"  min {name:<17}{values[i, j]:12.4f} {unit} at x = {x[i]:.4f} m, y = {y[j]:.4f} m "
                f"(max {np.nanmax(values):.4f} {unit}; over the valid grid, every orientation)"
            )
    return CapabilityOutputs(arrays, record, figures, summary)


# -- prr3jax track: computed-torque tracking of a paper example (issue 17) -------------------------

#: Time samples ``track`` accepts: every sample is a saved state of the ODE solve.
MAX_TRACK_SAMPLES = 20_000
TRACK_CHUNKS = 10  # the solve runs in up to this many equal pieces, for the progress bar
TRACK_SMOOTHING = 1e-3  # m/s: default Coulomb smoothing velocity of --friction


def add_track_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "track",
        help="simulate the robot under computed-torque control tracking a paper example",
        description=(
            "Forward dynamics (prr3jax.simulate_forward: diffrax Tsit5, adaptive steps, exact loop "
            "closure) of the robot, with --payload and --friction, under computed-torque control "
            "(prr3jax.computed_torque) built from a model of it (with --model-payload, no friction) "
            "that tracks the paper's example motion (eq. 3). Writes <out>/tracking.csv (reference, "
            "simulated pose, tracking error, simulated velocity, actuator forces applied, the "
            "model's feedforward along the reference and, with --friction, the friction share "
            "ffric_L; units in run.json), run.json and the figures tracking_error and "
            "actuator_forces, then prints the largest tracking error. Files are replaced only when "
            "the whole run succeeded."
        ),
        epilog=(
            "Exit status: 0 done, 2 bad input (options, parameters file, a motion that meets a "
            "singularity or leaves the workspace, unwritable --out; nothing written), 130 "
            "interrupted, 1 internal error."
        ),
    )
    parser.add_argument(
        "--example",
        choices=("translation", "rotation"),
        default="rotation",
        help="reference motion: the paper's translation or rotation example (default %(default)s)",
    )
    parser.add_argument(
        "--duration",
        type=float,
        metavar="S",
        help="stretch the reference in time to last S seconds (eq. 3 with t/3 -> t/S; default 3)",
    )
    parser.add_argument(
        "--samples",
        type=_int_at_least(2, " (the two ends)", MAX_TRACK_SAMPLES, " (the limit of this command)"),
        default=301,
        help=f"time samples written, equally spaced over the motion, ends included (2 to "
        f"{MAX_TRACK_SAMPLES:,}; default %(default)s)",
    )
    parser.add_argument(
        "--params", metavar="FILE.toml", help="TOML file overriding fields of the paper's robot (as simulate)"
    )
    parser.add_argument(
        "--payload",
        metavar="MASS[,CX,CY[,IZZ]]",
        help="a payload on the simulated robot (kg; centre from G in the platform frame, m; own inertia, "
        "kg m^2), as simulate --payload",
    )
    parser.add_argument(
        "--model-payload",
        metavar="MASS[,CX,CY[,IZZ]]",
        help="the payload the controller's model assumes (default: none, so a --payload is unknown to it)",
    )
    parser.add_argument(
        "--friction",
        metavar="MU,B[,VS]",
        help="guide friction of the simulated robot (prr3jax.Friction): Coulomb coefficient mu, viscous "
        f"coefficient b in N s/m, smoothing velocity in m/s (default {TRACK_SMOOTHING:g}); "
        "the model has none",
    )
    parser.add_argument(
        "--kp",
        default="400",
        metavar="KP[,KP,KP]",
        help="proportional gain in 1/s^2, one value or one per coordinate x, y, phi (default %(default)s)",
    )
    parser.add_argument(
        "--kd",
        default="40",
        metavar="KD[,KD,KD]",
        help="derivative gain in 1/s, one value or one per coordinate (default %(default)s: 2 sqrt(kp), "
        "critically damped)",
    )
    parser.add_argument(
        "--start-error",
        metavar="DX,DY,DPHI",
        help="start the robot this far from the reference's start pose (m, m, rad; default 0,0,0)",
    )
    add_output_options(parser, "prr3jax-track", figure_format=True)
    parser.set_defaults(func=run_track)


class TrackReference:
    """The paper's example (eq. 3) stretched to ``duration`` s, as ``reference(t) ->
    PlatformMotion`` for :func:`prr3jax.computed_torque` (traceable in ``t``)."""

    def __init__(self, example: str, duration: float):
        self.example, self.duration = example, float(duration)

    # equal references share the compiled solve (the reference is static data of the controller)
    def __eq__(self, other):
        return isinstance(other, TrackReference) and (self.example, self.duration) == (
            other.example,
            other.duration,
        )

    def __hash__(self):
        return hash((TrackReference, self.example, self.duration))

    def __call__(self, t):
        from ..core.motion import PAPER_DURATION, PlatformMotion, paper_motion

        k = PAPER_DURATION / self.duration
        base = paper_motion(t * k, self.example)
        return PlatformMotion(base.pose, base.vel * k, base.acc * (k * k))


def _track_payload(option: str, text: str | None):
    """``[mass, cx, cy, izz]`` of a payload option, or None."""
    if text is None:
        return None
    payload = _numbers_option(option, text, (1, 3, 4), "MASS[,CX,CY[,IZZ]]")
    payload += [0.0, 0.0, 0.0, 0.0][len(payload) :]
    if payload[0] < 0 or payload[3] < 0:
        raise UserError(f"{option}: MASS and IZZ must be >= 0, got {text!r}")
    return payload


def _track_options(args) -> dict:
    """The checked options of ``track`` (a :class:`UserError` in one line for a bad value)."""
    import math

    out = {
        "payload": _track_payload("--payload", args.payload),
        "model_payload": _track_payload("--model-payload", args.model_payload),
        "duration": 3.0 if args.duration is None else args.duration,
        "start_error": [0.0, 0.0, 0.0],
        "friction": None,
    }
    if not (math.isfinite(out["duration"]) and out["duration"] > 0):
        raise UserError(f"--duration: expected a positive number of seconds, got {args.duration}")
    for name in ("kp", "kd"):
        gains = _numbers_option(f"--{name}", getattr(args, name), (1, 3), name.upper() + "[,...,...]")
        if any(g < 0 for g in gains):
            raise UserError(f"--{name}: gains must be >= 0, got {getattr(args, name)!r}")
        out[name] = gains
    if args.start_error is not None:
        out["start_error"] = _numbers_option("--start-error", args.start_error, (3,), "DX,DY,DPHI")
    if args.friction is not None:
        values = _numbers_option("--friction", args.friction, (2, 3), "MU,B[,VS]")
        if len(values) == 2:
            values.append(TRACK_SMOOTHING)
        if any(v < 0 for v in values):
            raise UserError(f"--friction: MU, B and VS must be >= 0, got {args.friction!r}")
        out["friction"] = values
    return out


def _track_pieces(samples: int) -> int:
    """The number of equal pieces (at most :data:`TRACK_CHUNKS`) the ``samples - 1`` intervals
    split into: equal pieces share one compiled solve."""
    return max(k for k in range(1, TRACK_CHUNKS + 1) if (samples - 1) % k == 0)


def track(robot, model, reference, ts, kp, kd, *, friction=None, start_error=(0.0, 0.0, 0.0), show=None):
    """Simulate ``robot`` under :func:`prr3jax.computed_torque` of ``model`` tracking
    ``reference`` over the times ``ts``, in equal pieces (one compiled solve, a progress bar);
    returns ``(t, pose, vel, acc, actuator)`` as NumPy arrays (``acc`` from the forward
    dynamics). A motion that meets a singularity raises
    :class:`~prr3jax.ForwardSimulationError` naming the time."""
    import jax.numpy as jnp
    import numpy as np

    from ..analysis.forward import computed_torque, simulate_forward
    from ..core.progress import progress

    control = computed_torque(model, reference, jnp.asarray(kp), jnp.asarray(kd))
    start = reference(jnp.asarray(ts[0]))
    pose, vel = start.pose + jnp.asarray(start_error), start.vel
    pieces = _track_pieces(len(ts))
    m = (len(ts) - 1) // pieces
    poses, vels, accs, forces = [np.asarray(pose)[None]], [np.asarray(vel)[None]], [], []
    for k in progress(range(pieces), total=pieces, desc="prr3jax track", enable=show):
        piece = jnp.asarray(ts[k * m : (k + 1) * m + 1])
        sim = simulate_forward(robot, pose, vel, piece, control, friction=friction)
        pose, vel = sim.motion.pose[-1], sim.motion.vel[-1]
        poses.append(np.asarray(sim.motion.pose[1:]))
        vels.append(np.asarray(sim.motion.vel[1:]))
        accs.append(np.asarray(sim.motion.acc[:-1]))
        forces.append(np.asarray(sim.actuator[:-1]))
    accs.append(np.asarray(sim.motion.acc[-1:]))
    forces.append(np.asarray(sim.actuator[-1:]))
    stack = (np.concatenate(a) for a in (poses, vels, accs, forces))
    return (np.asarray(ts), *stack)


TRACK_COLUMNS = (
    {"t": "s"}
    | {
        f"{q}{suffix}": unit
        for suffix, units in (
            ("_ref", ("m", "m", "rad")),
            ("", ("m", "m", "rad")),
            ("_err", ("m", "m", "rad")),
        )
        for q, unit in zip(("x", "y", "phi"), units, strict=True)
    }
    | {"vx": "m/s", "vy": "m/s", "vphi": "rad/s"}
)


def run_track(args) -> int:
    import jax.numpy as jnp
    import numpy as np

    from ..core.dynamics import inverse_dynamics
    from ..core.friction import Friction
    from . import plots

    opts = _track_options(args)
    base = sim.load_params(args.params) if args.params else paper_params()
    robot, model = base, base
    if opts["payload"] is not None:
        p = opts["payload"]
        robot = with_payload(base, p[0], p[1:3], p[3])
    if opts["model_payload"] is not None:
        p = opts["model_payload"]
        model = with_payload(base, p[0], p[1:3], p[3])
    friction = None if opts["friction"] is None else Friction(*opts["friction"])
    reference = TrackReference(args.example, opts["duration"])
    ts = np.linspace(0.0, opts["duration"], args.samples)
    ref = reference(jnp.asarray(ts))
    where = f"example {args.example!r} (duration {opts['duration']:g} s)"
    for name, params in (("model", model), ("robot", robot)):
        legs_ok = np.asarray(inverse_dynamics(params, ref).valid)
        if not legs_ok.all():
            k = int(np.argmin(legs_ok))
            raise UserError(
                f"{where}: the reference leaves the workspace of the {name} or meets a singularity "
                f"at t = {ts[k]:.6g} s"
            )
    kp, kd = (opts[k][0] if len(opts[k]) == 1 else opts[k] for k in ("kp", "kd"))
    t, pose, vel, acc, applied = track(
        robot, model, reference, ts, kp, kd, friction=friction, start_error=opts["start_error"]
    )
    error = np.asarray(ref.pose) - pose
    feedforward = np.asarray(inverse_dynamics(model, ref).actuator)
    columns = {"t": t}
    for suffix, values in (("_ref", np.asarray(ref.pose)), ("", pose), ("_err", error)):
        columns.update({f"{q}{suffix}": values[:, i] for i, q in enumerate(("x", "y", "phi"))})
    columns.update({q: vel[:, i] for i, q in enumerate(("vx", "vy", "vphi"))})
    units = dict(TRACK_COLUMNS)
    for i, leg in enumerate("ABC"):
        columns[f"f10_{leg}"], units[f"f10_{leg}"] = applied[:, i], "N"
    for i, leg in enumerate("ABC"):
        columns[f"f10ff_{leg}"], units[f"f10ff_{leg}"] = feedforward[:, i], "N"
    if friction is not None:  # the friction share of the applied force, along the simulated motion
        from ..core.motion import PlatformMotion

        motion = PlatformMotion(*(jnp.asarray(a) for a in (pose, vel, acc)))
        rough = inverse_dynamics(robot, motion, friction=friction).actuator
        share = np.asarray(rough - inverse_dynamics(robot, motion).actuator)
        for i, leg in enumerate("ABC"):
            columns[f"ffric_{leg}"], units[f"ffric_{leg}"] = share[:, i], "N"
    figure_format = None if args.figure_format == "none" else args.figure_format
    extra = {
        "payload": None if opts["payload"] is None else _payload_entry(opts["payload"]),
        "model_payload": None if opts["model_payload"] is None else _payload_entry(opts["model_payload"]),
        "friction": None
        if friction is None
        else dict(zip(("guide_coulomb", "guide_viscous", "smoothing"), opts["friction"], strict=True))
        | {"units": {"guide_coulomb": "1", "guide_viscous": "N s/m", "smoothing": "m/s"}},
        "controller": {
            "law": "f = A_m(x) (x_r'' + kd (x_r' - x') + kp (x_r - x)) + b_m(x, x')",
            "function": "prr3jax.computed_torque",
            "kp": opts["kp"],
            "kd": opts["kd"],
            "units": {"kp": "1/s^2", "kd": "1/s"},
            "model_params": _params_record(model),
        },
        "start_error": {"value": opts["start_error"], "units": ["m", "m", "rad"]},
        "solver": "diffrax Tsit5, PID step-size control, rtol 1e-10, atol 1e-12",
        "file": "tracking.csv",
    }
    record = sim.run_record(
        _argv(args), robot, _example_record(args.example, args.samples, opts["duration"]), units, **extra
    )

    def write(staging):
        data = np.column_stack(list(columns.values()))
        header = ",".join(columns)
        np.savetxt(staging / "tracking.csv", data, fmt="%.17g", delimiter=",", header=header, comments="")
        names = ["tracking.csv", sim.write_run_json(record, staging).name]
        if figure_format is not None:
            title = f"{args.example}, kp {args.kp}, kd {args.kd}"
            figs = {
                "tracking_error": plots.tracking_error_figure(t, error, title=f"Tracking error ({title})"),
                "actuator_forces": plots.tracking_forces_figure(
                    t, applied, feedforward, title=f"Actuator forces ({title})"
                ),
            }
            for stem, fig in figs.items():
                fig.savefig(staging / f"{stem}.{figure_format}", dpi=args.dpi, format=figure_format)
                names.append(f"{stem}.{figure_format}")
        return names

    paths = write_atomically(args.out, write)
    print(
        f"prr3jax track: {args.params or 'paper_params()'}, example {args.example}, {args.samples} samples "
        f"over 0..{opts['duration']:g} s, float64"
    )
    peak = np.max(np.abs(error), axis=0)
    final = np.abs(error[-1])
    print(
        f"  largest tracking error: x {peak[0] * 1e3:.4g} mm, y {peak[1] * 1e3:.4g} mm, "
        f"phi {peak[2] * 1e3:.4g} mrad; at the end: x {final[0] * 1e3:.4g} mm, y {final[1] * 1e3:.4g} mm, "
        f"phi {final[2] * 1e3:.4g} mrad"
    )
    print(
        "  peak |f10| applied: "
        + ", ".join(f"{leg} {v:.4g} N" for leg, v in zip("ABC", np.max(np.abs(applied), axis=0), strict=True))
    )
    print(f"-> {os.path.relpath(paths[0].parent)}/ ({', '.join(p.name for p in paths)})")
    return EXIT_OK


def _payload_entry(payload) -> dict:
    return {
        "mass": payload[0],
        "com": list(payload[1:3]),
        "inertia": payload[3],
        "units": {"mass": "kg", "com": "m", "inertia": "kg m^2"},
    }


def _params_record(params) -> dict:
    from .formats import params_record

    return params_record(params)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="prr3jax",
        description="Joint forces of the 3-PRR planar parallel robot (Staicu), in JAX.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    add_simulate_parser(subparsers)
    add_loadmap_parser(subparsers)
    add_optimize_parser(subparsers)
    add_identify_parser(subparsers)
    add_track_parser(subparsers)
    return parser


def _numbers_option(option: str, text: str, counts: tuple[int, ...], form: str) -> list[float]:
    """Comma-separated finite numbers for ``option``, as many as one of ``counts``, or a
    :class:`UserError` in one line."""
    import math

    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = None
    if values is None or len(values) not in counts or not all(math.isfinite(v) for v in values):
        raise UserError(f"{option}: expected {form} (finite numbers separated by commas), got {text!r}")
    return values


def payload_and_wrench(args) -> tuple[list[float] | None, list[float] | None]:
    """``--payload`` as ``[mass, cx, cy, izz]`` and ``--wrench`` as ``[fx, fy, mz]`` (None when
    not given); a :class:`UserError` for a bad value."""
    payload = wrench = None
    if getattr(args, "payload", None) is not None:
        payload = _numbers_option("--payload", args.payload, (1, 3, 4), "MASS[,CX,CY[,IZZ]]")
        payload += [0.0, 0.0, 0.0, 0.0][len(payload) :]  # defaults: centre at G, no own inertia
        if payload[0] < 0 or payload[3] < 0:
            raise UserError(f"--payload: MASS and IZZ must be >= 0, got {args.payload!r}")
    if getattr(args, "wrench", None) is not None:
        wrench = _numbers_option("--wrench", args.wrench, (3,), "FX,FY,MZ")
    return payload, wrench


@contextlib.contextmanager
def _quick_compilation():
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
        _quick_compilation(),
        FigureWorker() if figure_format is not None else contextlib.nullcontext() as worker,
    ):
        return _simulate_with(args, figure_format, worker)


def _simulate_with(args, figure_format: str | None, worker: FigureWorker | None) -> int:
    payload, wrench = payload_and_wrench(args)
    params = sim.load_params(args.params) if args.params else paper_params()
    if payload is not None:
        params = with_payload(params, payload[0], payload[1:3], payload[3])
    extra = _load_records(payload, wrench)
    if args.motion is not None or args.duration is not None or args.scale is not None:
        results, records, header = simulate_own_motion(args, params, wrench, extra)
    else:
        examples = (args.example,) if args.example else sim.DEFAULT_EXAMPLES
        results = [sim.simulate(params, example, args.samples, wrench=wrench) for example in examples]
        records = [
            sim.run_record(
                _argv(args), params, _example_record(r.example, args.samples), sim.column_units(r), **extra
            )
            for r in results
        ]
        header = f"{args.samples} samples over 0..3 s"
    directories = sim.write_results(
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
        print(sim.peak_table(result))
        print(f"-> {os.path.relpath(directory)}/ ({len(files)} files: {', '.join(files)})")
    return EXIT_OK


def _argv(args) -> list[str]:
    return list(getattr(args, "argv", None) or sys.argv[1:])


def _example_record(example: str, samples: int, duration: float = 3.0, scale: float = 1.0) -> dict:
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
    from pathlib import Path

    from ..core.motion import motion_from_samples
    from .formats import MOTION_COLUMNS, read_motion_csv

    if args.motion is None:
        examples = (args.example,) if args.example else sim.DEFAULT_EXAMPLES
        duration = 3.0 if args.duration is None else args.duration
        scale = 1.0 if args.scale is None else args.scale
        results, records = [], []
        for example in examples:
            t, motion = sim.example_motion(example, args.samples, duration, scale)
            where = f"example {example!r} (duration {duration:g} s, scale {scale:g})"
            result = sim.simulate_motion(params, example, t, motion, wrench, where=where)
            record = _example_record(example, args.samples, duration, scale)
            results.append(result)
            records.append(sim.run_record(_argv(args), params, record, sim.column_units(result), **extra))
        return results, records, f"{args.samples} samples over 0..{duration:g} s, scale {scale:g}"
    if args.example or args.duration is not None or args.scale is not None:
        raise UserError("--motion: give either a motion file or --example/--duration/--scale, not both")
    data = read_motion_csv(args.motion)
    if wrench is not None and data.wrench is not None:
        raise UserError(f"--wrench: {args.motion} has wrench columns Fx, Fy, Mz; give one or the other")
    try:
        motion = motion_from_samples(data.t, data.pose, data.vel, data.acc)
    except ValueError as exc:
        raise UserError(f"{args.motion}: {exc}") from exc
    name = Path(args.motion).stem
    result = sim.simulate_motion(
        params,
        name,
        data.t,
        motion,
        data.wrench if wrench is None else wrench,
        where=f"motion file {args.motion}",
        rows=data.lines,
    )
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
    run = sim.run_record(_argv(args), params, record, sim.column_units(result), **extra)
    span = f"motion file {args.motion} ({data.t.size} samples over {data.t[0]:g}..{data.t[-1]:g} s)"
    return [result], [run], span


def run_loadmap(args) -> int:
    import numpy as np

    from ..analysis import maps as workspace
    from . import plots

    _check_loadmap_args(args)
    params = sim.load_params(args.params) if args.params else paper_params()
    xmin, xmax, ymin, ymax = args.extent
    x, y = np.linspace(xmin, xmax, args.grid[0]), np.linspace(ymin, ymax, args.grid[1])
    phi = np.radians(args.phi)
    try:
        result = workspace.load_map(params, x, y, phi, acc=args.acc, margin=args.margin)
    except ValueError as exc:  # a grid too large for a full map
        raise UserError(f"--grid/--phi: {exc}") from exc
    over = "all" if args.whole_grid else "usable"
    peaks = result.peaks(region=over, home=args.home)
    if not np.any(np.asarray(peaks.reachable)):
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

    capability = capability_maps(args, params, x, y, phi, peaks)
    arrays.update(capability.arrays)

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
    units = {k: capability.units.get(k) or _loadmap_unit(k) for k in arrays}
    record = sim.run_record(_argv(args), params, motion_record, units, file="loadmap.npz")

    def write(staging):
        np.savez(staging / "loadmap.npz", **{k: np.asarray(v) for k, v in arrays.items()})
        sim.write_run_json(record, staging)
        figures = plots.save_load_map_figures(peaks, staging, "png", args.dpi)
        for stem, fig in capability.figures().items():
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
            f"  peak {name:<16}{values[i, j]:12.4f} N at x = {x[i]:.4f} m, y = {y[j]:.4f} m, "
            f"phi = {np.degrees(at[i, j]):.2f} deg"
        )
    for line in capability.summary:
        print(line)
    print(f"-> {os.path.relpath(paths[0].parent)}/ ({', '.join(p.name for p in paths)})")
    return EXIT_OK


#: Set (to anything but "" or "0") to run the commands without the persistent compilation cache.
NO_CACHE_ENV = "PRR3JAX_NO_CACHE"


def compilation_cache_dir() -> str | None:
    """The commands' folder for JAX's persistent compilation cache: ``$XDG_CACHE_HOME/prr3jax``
    (default ``~/.cache/prr3jax``) on Linux, ``~/Library/Caches/prr3jax`` on macOS,
    ``%LOCALAPPDATA%\\prr3jax`` on Windows; None when ``PRR3JAX_NO_CACHE`` is set."""
    if os.environ.get(NO_CACHE_ENV, "") not in ("", "0"):
        return None
    home = os.path.expanduser("~")
    if sys.platform == "win32":
        base = os.environ.get("LOCALAPPDATA") or os.path.join(home, "AppData", "Local")
    elif sys.platform == "darwin":
        base = os.path.join(home, "Library", "Caches")
    else:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(home, ".cache")
    return os.path.join(base, "prr3jax", "jax-compilation-cache")


def _use_compilation_cache() -> None:
    """Compiled programs persist between runs of a command (a repeated run skips XLA compilation).
    Only the commands do this, never the library at import; a cache folder already configured
    (``JAX_COMPILATION_CACHE_DIR``, e.g. by a test session) is kept, and a folder that cannot be
    made just means no cache."""
    path = compilation_cache_dir()
    if path is None or jax.config.jax_compilation_cache_dir:
        return
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:
        return
    jax.config.update("jax_compilation_cache_dir", path)
    # the commands compile many small programs; cache them all, not only those over 1 s
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)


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


def main(argv=None) -> int:
    """Entry point of ``prr3jax`` and ``python -m prr3jax``; returns the exit status.

    While a command runs, SIGINT (Ctrl-C) ends the process at once with status 130 and one line
    on stderr that says whether the output was already in place (:func:`_interrupted`); a
    ``KeyboardInterrupt`` raised otherwise gets the same line and status. The SIGINT handler
    that was there before is put back on return."""
    return _main(argv, restore_handler=True)


def _main(argv, restore_handler: bool) -> int:
    """:func:`main`; with ``restore_handler=False`` (:func:`entry`, which exits right after) the
    command's SIGINT handler stays, so a Ctrl-C after the output is in place still says so."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, or a usage error already printed by argparse
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    args.argv = list(sys.argv[1:] if argv is None else argv)  # for run.json
    jax.config.update("jax_enable_x64", True)
    _use_compilation_cache()
    prefix = f"prr3jax {args.command}"
    start = len(installed_outputs())
    previous = _catch_interrupts(prefix, start)
    try:
        with warnings.catch_warnings():
            if not args.debug:  # one line per warning, without the source location
                warnings.showwarning = lambda message, *_, **__: print(
                    f"{prefix}: warning: {message}", file=sys.stderr
                )
            return args.func(args)
    except UserError as exc:
        if args.debug:
            traceback.print_exc()
        print(f"{prefix}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(_interrupted(prefix, start), file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:
        if args.debug:
            raise
        print(f"{prefix}: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        print(f"{prefix}: rerun with --debug for the traceback", file=sys.stderr)
        return EXIT_INTERNAL
    finally:
        if restore_handler and previous is not None:
            signal.signal(signal.SIGINT, previous)


def _interrupted(prefix: str, start: int) -> str:
    """The one line for an interrupt: what is on disk now (outputs are put in place whole)."""
    written = installed_outputs()[start:]
    if written:
        where = ", ".join(f"{_relpath(p)}/" for p in written)
        return (
            f"{prefix}: interrupted after the output was written: {where} holds this run's complete results"
        )
    return f"{prefix}: interrupted; nothing written, earlier results left as they were"


def _relpath(path) -> str:
    try:
        return os.path.relpath(path)
    except (OSError, ValueError):
        return str(path)


def _catch_interrupts(prefix: str, start: int):
    """Make SIGINT end the process with :func:`_interrupted`'s line and status 130 right away
    (staging folders removed, no ``KeyboardInterrupt`` unwinding through JAX, no interpreter
    shutdown, which could crash or print tracebacks while XLA threads run). Returns the previous
    handler, or None where handlers cannot be set (not the main thread)."""

    def handler(signum, frame):
        discard_staging()
        _exit(EXIT_INTERRUPTED, _interrupted(prefix, start))

    try:
        return signal.signal(signal.SIGINT, handler)
    except ValueError:  # not the main thread
        return None


def _exit(code: int, line: str | None = None) -> None:
    """Flush, write ``line`` to stderr, and end the process without the interpreter's shutdown."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except BaseException:  # a write interrupted by this very signal; its text may be cut
            pass
    if line is not None:
        os.write(2, (line + "\n").encode(errors="replace"))
    os._exit(code)


def entry() -> None:
    """The console script ``prr3jax`` and ``python -m prr3jax``: :func:`main`, then exit at once
    (JAX's exit handlers are skipped, so a late Ctrl-C cannot print a traceback from them). The
    command's SIGINT handler stays until the exit: put back, the start-up one would report
    "nothing written" for a Ctrl-C that comes after the output was put in place."""
    try:
        code = _main(None, restore_handler=False)
    except KeyboardInterrupt:  # before main's handler was set
        _exit(EXIT_INTERRUPTED, "prr3jax: interrupted; nothing written, earlier results left as they were")
    _exit(code)
