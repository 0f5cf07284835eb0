"""The ``prr3jax`` command line: ``prr3jax simulate`` reproduces the paper's Figs. 2-13.

Each subcommand is a ``add_<name>_parser(subparsers)`` that sets ``func(args) -> int``; add
``loadmap`` or ``optimize`` the same way. Exit status: 0 success, 1 internal error, 2 user error
(bad option, parameters file, unreachable motion, unwritable output), 130 interrupted.
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback
import warnings

import jax

from . import simulate as sim
from .fileio import UserError, write_atomically
from .model import PARAM_FIELDS, paper_params

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
FIGURE_FORMATS = ("png", "pdf", "svg", "none")


def _int_at_least(minimum: int, why: str = ""):
    """An argparse ``type`` for integers ``>= minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}{why}, got {value}")
        return value

    return parse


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
            f"Fields for --params: {', '.join(PARAM_FIELDS)}. Exit status: 0 done, 2 bad input "
            "(options, parameters file, a motion out of the workspace, unwritable --out; nothing "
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
        type=_int_at_least(2, " (the two ends of 0..3 s)"),
        default=301,
        help="time samples, equally spaced over 0..3 s inclusive (>= 2; default %(default)s)",
    )
    parser.add_argument(
        "--params",
        metavar="FILE.toml",
        help="TOML file overriding fields of the paper's robot by RobotParams field name, e.g. "
        "'rod_mass = [1.5, 1.5, 2.0]' (per leg A, B, C; one number means all legs), "
        "'platform_mass = 3.5', 'gravity = [0.0, -9.81]'. SI units. Fields not named keep the paper's "
        "values (derived ones such as rod_com = rod_length / 2 are not recomputed). "
        "Default: the paper's robot",
    )
    parser.add_argument(
        "--out", default="prr3jax-out", metavar="DIR", help="output directory (default %(default)s)"
    )
    parser.add_argument(
        "--format",
        dest="data_format",
        choices=("csv", "npz"),
        default="csv",
        help="loads table format (default %(default)s)",
    )
    parser.add_argument(
        "--figure-format",
        choices=FIGURE_FORMATS,
        default="png",
        help="figure file format, or none (default %(default)s)",
    )
    parser.add_argument(
        "--dpi", type=_int_at_least(1), default=150, help="resolution of raster figures (default %(default)s)"
    )
    parser.add_argument("--debug", action="store_true", help="show Python tracebacks on errors")
    parser.set_defaults(func=run_simulate)


def add_loadmap_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "loadmap",
        help="joint loads over the workspace: peak-load heatmaps and where the peaks occur",
        description=(
            "Every joint load (eqs. 10-17, float64) on an x-y grid at the given orientations, with "
            "one platform acceleration at every pose (default: the static map under gravity). "
            "Writes <out>/loadmap.npz (axes, loads, reach and singularity margins, peaks over phi) "
            "and the heatmaps actuator_peak.png and joint_force_peak.png, then prints each peak "
            "and the pose (x, y, phi) where it occurs. Files are replaced only when the whole run "
            "succeeded."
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
        type=_int_at_least(2),
        default=(201, 201),
        metavar=("NX", "NY"),
        help="grid points along x and y, ends included (>= 2; default %(default)s)",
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
        default=0.05,
        help="mask poses whose serial margin u.e or normalised parallel margin is at or below this, "
        "so the loads next to singular curves do not dominate the map (0 <= M < 1; default %(default)s)",
    )
    parser.add_argument(
        "--params", metavar="FILE.toml", help="TOML file overriding fields of the paper's robot (as simulate)"
    )
    parser.add_argument(
        "--out", default="prr3jax-loadmap", metavar="DIR", help="output directory (default %(default)s)"
    )
    parser.add_argument(
        "--dpi", type=_int_at_least(1), default=150, help="resolution of the heatmaps (default %(default)s)"
    )
    parser.add_argument("--debug", action="store_true", help="show Python tracebacks on errors")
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


def add_optimize_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "optimize",
        help="gradient-based design sizing (optax): minimise the peak actuator force",
        description=(
            "Size the robot by Adam on design variables scaled by their bounds (prr3jax.design). "
            "Default problem: the paper's robot over its translation and rotation examples; variables "
            "base radius, platform radius, slider length, rod length and rod tube outer diameter "
            "within [0.6 x, 1.4 x] of the paper's; objective the peak |actuator force|; constraints "
            "every pose reachable, u.e >= 0.3 and a parallel margin >= 0.2. Writes <out>/result.json "
            "(the best feasible design) and <out>/convergence.png, in float64."
        ),
        epilog="Exit status: 0 done, 2 bad input (config, infeasible start, unwritable --out), 1 internal.",
    )
    parser.add_argument(
        "--config",
        metavar="FILE.toml",
        help="problem file: objective, [variables] name = [lower, upper], [design], [task] "
        "(examples, samples), [constraints], steps (see prr3jax.design.load_problem)",
    )
    parser.add_argument("--steps", type=_int_at_least(0), help="optimiser steps (default: config, else 200)")
    parser.add_argument(
        "--samples", type=_int_at_least(2), help="time samples per example over 0..3 s (default 61)"
    )
    parser.add_argument(
        "--out", default="prr3jax-optimize", metavar="DIR", help="output directory (default %(default)s)"
    )
    parser.add_argument("--debug", action="store_true", help="show Python tracebacks on errors")
    parser.set_defaults(func=run_optimize)


def run_optimize(args) -> int:
    from . import design

    overrides = {"samples": args.samples} if args.samples else {}
    steps = 200
    if args.config:
        problem = design.load_problem(args.config, **overrides)
        steps = design.config_steps(args.config, steps)
    else:
        problem = design.make_problem(**overrides)
    result = design.optimize(problem, args.steps if args.steps is not None else steps)
    paths = design.write_result(result, args.out)
    init, best = result.initial, result.optimized
    unit = design.OBJECTIVES[problem.objective][0]
    print(f"prr3jax optimize: {args.config or 'default problem'}, {problem.objective}, float64")
    print(f"initial   {init['objective']:.6g} {unit} (peak |f10| {init['peak_actuator_force']:.6g} N)")
    print(f"optimized {best['objective']:.6g} {unit} (peak |f10| {best['peak_actuator_force']:.6g} N)")
    print(f"-> {', '.join(os.path.relpath(p) for p in paths)}")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="prr3jax",
        description="Joint forces of the 3-PRR planar parallel robot (Staicu), in JAX.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    add_simulate_parser(subparsers)
    add_loadmap_parser(subparsers)
    add_optimize_parser(subparsers)
    return parser


def run_simulate(args) -> int:
    params = sim.load_params(args.params) if args.params else paper_params()
    examples = (args.example,) if args.example else sim.DEFAULT_EXAMPLES
    results = [sim.simulate(params, example, args.samples) for example in examples]
    figure_format = None if args.figure_format == "none" else args.figure_format
    directories = sim.write_results(results, args.out, args.data_format, figure_format, args.dpi)
    source = args.params or "paper_params()"
    print(f"prr3jax simulate: {source}, {args.samples} samples over 0..3 s, float64")
    for result, directory in zip(results, directories, strict=True):
        files = sorted(p.name for p in directory.iterdir())
        print(f"\n{result.example}: peak |value| per leg @ time of peak")
        print(sim.peak_table(result))
        print(f"-> {os.path.relpath(directory)}/ ({len(files)} files: {', '.join(files)})")
    return EXIT_OK


def run_loadmap(args) -> int:
    import numpy as np

    from . import plots, workspace

    _check_loadmap_args(args)
    params = sim.load_params(args.params) if args.params else paper_params()
    xmin, xmax, ymin, ymax = args.extent
    x, y = np.linspace(xmin, xmax, args.grid[0]), np.linspace(ymin, ymax, args.grid[1])
    phi = np.radians(args.phi)
    try:
        result = workspace.load_map(
            params, x, y, phi, acc=args.acc, serial_tol=args.margin, parallel_tol=args.margin
        )
    except ValueError as exc:  # a grid too large for a full map
        raise UserError(f"--grid/--phi: {exc}") from exc
    peaks = result.peaks()
    if not np.any(np.asarray(peaks.reachable)):
        raise UserError("--extent/--phi: no pose of the grid is reachable and away from singularities")
    arrays = {"x": x, "y": y, "phi": phi, "reachable": result.reachable}
    arrays.update(result.loads._asdict())
    arrays.update(
        serial_margin=result.diagnostics.serial_margin, parallel_margin=result.diagnostics.parallel_margin
    )
    arrays.update({f"peak_{k}": v for k, v in peaks._asdict().items() if k not in ("x", "y", "phi")})

    def write(staging):
        np.savez(staging / "loadmap.npz", **{k: np.asarray(v) for k, v in arrays.items()})
        return ["loadmap.npz"] + [
            p.name for p in plots.save_load_map_figures(peaks, staging, "png", args.dpi)
        ]

    paths = write_atomically(args.out, write)
    motion = "static" if args.acc is None else f"acc = {tuple(args.acc)}"
    print(
        f"prr3jax loadmap: {args.params or 'paper_params()'}, {args.grid[0]} x {args.grid[1]} x {phi.size} "
        f"poses, {motion}, float64; reachable and regular: {float(np.mean(result.loads.valid)):.1%}"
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


def main(argv=None) -> int:
    """Entry point of ``prr3jax`` and ``python -m prr3jax``; returns the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, or a usage error already printed by argparse
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    jax.config.update("jax_enable_x64", True)
    _use_compilation_cache()
    prefix = f"prr3jax {args.command}"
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
        print(f"{prefix}: interrupted; earlier results left as they were", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:
        if args.debug:
            raise
        print(f"{prefix}: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        print(f"{prefix}: rerun with --debug for the traceback", file=sys.stderr)
        return EXIT_INTERNAL
