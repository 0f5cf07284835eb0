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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="prr3jax",
        description="Joint forces of the 3-PRR planar parallel robot (Staicu), in JAX.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    add_simulate_parser(subparsers)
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


def main(argv=None) -> int:
    """Entry point of ``prr3jax`` and ``python -m prr3jax``; returns the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, or a usage error already printed by argparse
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    jax.config.update("jax_enable_x64", True)
    prefix = f"prr3jax {args.command}"
    try:
        with warnings.catch_warnings():
            if not args.debug:  # one line per warning, without the source location
                warnings.showwarning = lambda message, *_, **__: print(
                    f"{prefix}: warning: {message}", file=sys.stderr
                )
            return args.func(args)
    except sim.SimulationError as exc:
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
