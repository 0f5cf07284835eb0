"""``prr3jax identify``: least-squares identification of the base inertial parameters
(:func:`prr3jax.identify`) from a measured trajectory; writes ``identified.json`` and ``fit.png``.
"""

from __future__ import annotations

import json
import os

from ..core.errors import UserError
from . import plots
from .files import write_atomically
from .formats import identification_record, read_measurements
from .notices import compiling
from .options import EXIT_OK, add_output_options, robot_params

#: What a first run's compilation took (s) on the shared 2-core CPU (issue 32), for the notice.
IDENTIFY_COMPILE_S = 50.0

__all__ = ["add_identify_parser", "run_identify"]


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
    from ..analysis.identification import identify  # here, not at import: optax; keeps --help quick

    params = robot_params(args.params)
    data = read_measurements(args.data, params, args.rows)
    try:
        with compiling("identify", "the load regressor and the fit", IDENTIFY_COMPILE_S):
            result = identify(params, data.motion, data.measured, rows=args.rows)
    except ValueError as exc:
        raise UserError(f"{args.data}: {exc}") from exc
    predicted = result.predict(data.motion)

    def write(staging):
        (staging / "identified.json").write_text(json.dumps(identification_record(result), indent=2) + "\n")
        plots.fit_figure(data.t, data.measured, predicted, result.rows).savefig(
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
