"""What the commands share: exit statuses, the output options, argparse types and the parsing of
comma-separated number options (``--payload``, ``--wrench``, ``--kp`` ...), each written once.

Light on purpose: :mod:`prr3jax.cli.main` imports it, through the command modules, to build the
parser, so ``prr3jax --help`` does not wait for it.
"""

from __future__ import annotations

import argparse
import math
import re
import sys

import numpy as np

from ..core.errors import UserError
from ..core.model import PARAM_FIELDS, RobotParams, paper_params, with_payload
from .formats import load_params

__all__ = [
    "EXIT_OK",
    "EXIT_INTERNAL",
    "EXIT_USAGE",
    "EXIT_INTERRUPTED",
    "FIGURE_FORMATS",
    "MAX_DPI",
    "int_at_least",
    "add_output_options",
    "numbers_option",
    "payload_option",
    "payload_and_wrench",
    "robot_params",
    "command_argv",
    "HUGE_INPUT",
    "large_inputs",
    "number_cell",
    "Parser",
    "payload_params",
]

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
FIGURE_FORMATS = ("png", "pdf", "svg", "none")
MAX_DPI = 1200  # a 1200 dpi figure is ~10^4 pixels wide


#: A command-line token that is a (list of) negative number(s), e.g. ``-1,0,0``, ``-2e-1``: a value,
#: never an option (no option of the commands starts with a digit).
NEGATIVE_VALUE = re.compile(r"^-(\d|\.\d|inf|nan)", re.IGNORECASE)


class Parser(argparse.ArgumentParser):
    """The commands' argument parser: values may be negative numbers in their natural form
    (``--wrench -1,0,0``, ``--extent -0.2 0.2 -0.2 0.2``), and a usage error is one line that
    points to ``--help``, like every other error (exit 2)."""

    def _parse_optional(self, arg_string):
        if NEGATIVE_VALUE.match(arg_string):
            return None  # a value (argparse would take "-1,0,0" or "-2e-1" for an unknown option)
        return super()._parse_optional(arg_string)

    def error(self, message):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def int_at_least(minimum: int, why: str = "", maximum: int | None = None, limit_why: str = ""):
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


def output_folder(text: str) -> str:
    """An argparse ``type`` for ``--out``: a non-empty path (``""`` would mean the working directory
    by accident; that is ``--out .``)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(
            f"expected a folder, got an empty path {text!r} (for the working directory: --out .)"
        )
    return text


def add_output_options(
    parser, out: str, *, figures: str = "raster figures", figure_format: bool = False, dpi: bool = True
) -> None:
    """The options the commands share: ``--out DIR`` (default ``out``), ``--figure-format`` (where
    the command writes its figures in a choice of formats), ``--dpi`` (at most ``MAX_DPI``) and
    ``--debug``."""
    parser.add_argument(
        "--out", default=out, type=output_folder, metavar="DIR", help="output directory (default %(default)s)"
    )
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
            type=int_at_least(1, "", MAX_DPI, " (the limit for figures)"),
            default=150,
            help=f"resolution of {figures} (1 to {MAX_DPI}; default %(default)s)",
        )
    parser.add_argument("--debug", action="store_true", help="show Python tracebacks on errors")


def numbers_option(option: str, text: str, counts: tuple[int, ...], form: str) -> list[float]:
    """Comma-separated finite numbers for ``option``, as many as one of ``counts``, or a
    :class:`UserError` in one line."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = None
    if values is None or len(values) not in counts or not all(math.isfinite(v) for v in values):
        raise UserError(f"{option}: expected {form} (finite numbers separated by commas), got {text!r}")
    return values


def payload_option(option: str, text: str | None) -> list[float] | None:
    """A payload option ``MASS[,CX,CY[,IZZ]]`` as ``[mass, cx, cy, izz]`` (centre at G and no own
    inertia by default), or None when not given; a :class:`UserError` for a bad value."""
    if text is None:
        return None
    payload = numbers_option(option, text, (1, 3, 4), "MASS[,CX,CY[,IZZ]]")
    payload += [0.0, 0.0, 0.0, 0.0][len(payload) :]
    if payload[0] < 0 or payload[3] < 0:
        raise UserError(f"{option}: MASS and IZZ must be >= 0, got {text!r}")
    return payload


def payload_params(option: str, params: RobotParams, payload: list[float] | None) -> RobotParams:
    """``params`` carrying the payload ``[mass, cx, cy, izz]`` of ``option`` (unchanged for None); a
    :class:`UserError` naming the option for a centre of mass beyond the platform (the params file's
    ``allow_outside_com = true`` accepts it)."""
    if payload is None:
        return params
    try:
        return with_payload(params, payload[0], payload[1:3], payload[3])
    except ValueError as exc:
        raise UserError(f"{option}: {exc} (allow_outside_com = true in a --params file)") from exc


def payload_and_wrench(args) -> tuple[list[float] | None, list[float] | None]:
    """``--payload`` as ``[mass, cx, cy, izz]`` and ``--wrench`` as ``[fx, fy, mz]`` (None when
    not given); a :class:`UserError` for a bad value."""
    payload = payload_option("--payload", getattr(args, "payload", None))
    wrench = None
    if getattr(args, "wrench", None) is not None:
        wrench = numbers_option("--wrench", args.wrench, (3,), "FX,FY,MZ")
    return payload, wrench


def robot_params(path: str | None) -> RobotParams:
    """The robot of ``--params FILE.toml`` (:func:`~prr3jax.cli.formats.load_params`), or the
    paper's when not given."""
    return load_params(path) if path else paper_params()


def command_argv(args) -> list[str]:
    """The command line of this run (for ``run.json``)."""
    return list(getattr(args, "argv", None) or sys.argv[1:])


#: An input at least this large in magnitude is named as a cause when loads overflow float64:
#: every load is a sum of products of at most three inputs (mass x length x rate^2, mass x
#: acceleration, ...), so finite inputs overflow (1.8e308) only if one of them is near
#: ``1.8e308 ** (1/3) = 5.6e102`` or more.
HUGE_INPUT = 1e100


def large_inputs(options: dict, params: RobotParams | None = None, params_file: str | None = None) -> str:
    """The inputs that make the loads overflow, for an error message: ``options`` (what to call an
    input, e.g. ``"--payload"``, mapped to its numbers, None when not given) and, with ``params_file``,
    the fields of ``params`` read from it; those of magnitude >= :data:`HUGE_INPUT`, largest first,
    else the largest one."""
    found = []
    for option, values in options.items():
        if values is not None and np.size(values):
            found.append((float(np.max(np.abs(np.asarray(values, float)))), option))
    if params is not None and params_file:
        for field in PARAM_FIELDS:
            size = float(np.max(np.abs(np.asarray(getattr(params, field), float))))
            found.append((size, f"{field} in {params_file}"))
    if not found:
        return "the inputs are too large for float64"
    found.sort(key=lambda item: -item[0])
    named = [f"{what} (|value| up to {size:.3g})" for size, what in found if size >= HUGE_INPUT]
    return "too large for float64: " + (
        ", ".join(named) if named else f"{found[0][1]} (|value| up to {found[0][0]:.3g})"
    )


def number_cell(value: float) -> str:
    """A load in 12 characters: fixed point, or with an exponent where that would be wider."""
    return f"{value:>12.4f}" if abs(value) < 1e7 else f"{value:>12.5g}"
