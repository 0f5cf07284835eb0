"""``prr3jax export``: the robot as a model for another tool; ``--mjcf FILE.xml`` writes the MuJoCo
model of :func:`prr3jax.to_mjcf` (issue 30), whole or not at all.
"""

from __future__ import annotations

from ..core.model import with_payload
from .files import write_file_atomically
from .mjcf import MJCF_JOINTS, to_mjcf
from .options import EXIT_OK, payload_option, robot_params

__all__ = ["add_export_parser", "run_export"]


def add_export_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "export",
        help="write the robot as a MuJoCo model (MJCF)",
        description=(
            "Write the robot (the paper's, or --params FILE.toml, with --payload) as a MuJoCo model "
            "(prr3jax.to_mjcf): per leg a slide joint slide_L (lam), a hinge hinge_L (phi21) and a "
            "motor f10_L (the actuator force), the platform on px, py, pphi (the pose of G), and "
            "a connect equality loop_L closing each loop. The file is replaced only when written "
            "whole. prr3jax.mjcf_state gives qpos, qvel and qacc in the model's joint order for a "
            "platform motion."
        ),
        epilog="Exit status: 0 done, 2 bad input (options, parameters file, unwritable file), "
        "130 interrupted, 1 internal error.",
    )
    parser.add_argument("--mjcf", required=True, metavar="FILE.xml", help="the MJCF file to write")
    parser.add_argument(
        "--params", metavar="FILE.toml", help="TOML file overriding fields of the paper's robot (as simulate)"
    )
    parser.add_argument(
        "--payload",
        metavar="MASS[,CX,CY[,IZZ]]",
        help="a payload on the platform (kg; centre from G in the platform frame, m; own inertia, "
        "kg m^2), combined with it as simulate --payload (prr3jax.with_payload)",
    )
    parser.add_argument("--debug", action="store_true", help="show Python tracebacks on errors")
    parser.set_defaults(func=run_export)


def run_export(args) -> int:
    params = robot_params(args.params)
    payload = payload_option("--payload", args.payload)
    if payload is not None:
        params = with_payload(params, payload[0], payload[1:3], payload[3])
    path = write_file_atomically(args.mjcf, to_mjcf(params))
    print(f"wrote {path}: MuJoCo model, joints {', '.join(MJCF_JOINTS)}")
    return EXIT_OK
