"""``prr3jax track``: forward dynamics of the robot under computed-torque control tracking a paper
example (issue 17); writes ``tracking.csv``, ``run.json`` and the figures.
"""

from __future__ import annotations

import math
import os

import jax.numpy as jnp
import numpy as np

from ..analysis.forward import ForwardSimulationError, computed_torque, simulate_forward
from ..core.dynamics import inverse_dynamics
from ..core.errors import UserError
from ..core.friction import Friction
from ..core.kinematics import FLAG_OVERFLOW
from ..core.motion import PAPER_DURATION, PlatformMotion, paper_motion
from ..core.progress import progress
from . import plots
from .files import write_atomically
from .formats import example_record, params_record, run_record, write_csv_table, write_run_json
from .notices import compiling
from .options import (
    EXIT_OK,
    add_output_options,
    command_argv,
    int_at_least,
    large_inputs,
    numbers_option,
    payload_option,
    payload_params,
    robot_params,
)

__all__ = [
    "MAX_TRACK_SAMPLES",
    "TRACK_CHUNKS",
    "TRACK_SMOOTHING",
    "TRACK_COLUMNS",
    "TrackReference",
    "track_pieces",
    "track",
    "add_track_parser",
    "run_track",
]

#: Time samples ``track`` accepts: every sample is a saved state of the ODE solve.
MAX_TRACK_SAMPLES = 20_000
#: What the first run's compilation of the forward dynamics took (s), on the shared 2-core CPU
#: under load (issue 32); for the notice of :func:`~prr3jax.cli.notices.compiling`.
TRACK_COMPILE_S = 120.0
TRACK_CHUNKS = 10  # the solve runs in up to this many equal pieces, for the progress bar
#: The solver's step budget per piece (:func:`prr3jax.simulate_forward`'s ``max_steps``).
TRACK_MAX_STEPS = 100_000
#: Steps of the explicit solver (Tsit5) per unit of ``rate * time``: its stability region reaches
#: about 3.5 along the negative real axis, so a closed loop with a pole at ``-rate`` needs steps
#: of at most ``3.5 / rate``.
STEPS_PER_RATE_TIME = 1 / 3.5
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
        type=int_at_least(2, " (the two ends)", MAX_TRACK_SAMPLES, " (the limit of this command)"),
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
        k = PAPER_DURATION / self.duration
        base = paper_motion(t * k, self.example)
        return PlatformMotion(base.pose, base.vel * k, base.acc * (k * k))


def _track_options(args) -> dict:
    """The checked options of ``track`` (a :class:`UserError` in one line for a bad value)."""
    out = {
        "payload": payload_option("--payload", args.payload),
        "model_payload": payload_option("--model-payload", args.model_payload),
        "duration": 3.0 if args.duration is None else args.duration,
        "start_error": [0.0, 0.0, 0.0],
        "friction": None,
    }
    if not (math.isfinite(out["duration"]) and out["duration"] > 0):
        raise UserError(f"--duration: expected a positive number of seconds, got {args.duration}")
    for name in ("kp", "kd"):
        gains = numbers_option(f"--{name}", getattr(args, name), (1, 3), name.upper() + "[,...,...]")
        if any(g < 0 for g in gains):
            raise UserError(f"--{name}: gains must be >= 0, got {getattr(args, name)!r}")
        out[name] = gains
    if args.start_error is not None:
        out["start_error"] = numbers_option("--start-error", args.start_error, (3,), "DX,DY,DPHI")
    if args.friction is not None:
        values = numbers_option("--friction", args.friction, (2, 3), "MU,B[,VS]")
        if len(values) == 2:
            values.append(TRACK_SMOOTHING)
        if any(v < 0 for v in values[:2]) or values[2] <= 0:
            raise UserError(
                "--friction: MU, B and VS must be >= 0, and VS (the smoothing velocity, m/s) > 0; "
                f"got {args.friction!r}"
            )
        out["friction"] = values
    return out


def _refuse_stiff(opts, robot, pieces: int) -> None:
    """Refuse, before integrating, gains or viscous friction whose fastest closed-loop rate needs
    more steps of the explicit solver than it has: the error dynamics ``e'' + kd e' + kp e = 0``
    of computed torque have poles of size up to ``max(kd, sqrt(kp))``, and viscous friction ``b``
    on a slider of mass ``m1`` one of ``b / m1``; Coulomb friction smoothed over ``VS`` one of
    about ``mu N / (VS m1)``, with the guide's normal force ``N`` taken as the weight of the whole
    robot (an estimate: the normal forces are of that order at rest)."""
    kd, kp = max(opts["kd"]), max(opts["kp"])
    rates = {"--kd": kd, "--kp": math.sqrt(kp)}
    if opts["friction"] is not None:
        mu, b, vs = opts["friction"]
        m1 = float(np.min(np.asarray(robot.slider_mass)))
        weight = float(np.hypot(*np.asarray(robot.gravity))) * float(
            np.sum(np.asarray(robot.slider_mass)) + np.sum(np.asarray(robot.rod_mass)) + robot.platform_mass
        )
        rates["--friction B"] = b / m1
        rates["--friction MU"] = mu * weight / (vs * m1)
    option, rate = max(rates.items(), key=lambda item: item[1])
    steps = STEPS_PER_RATE_TIME * rate * opts["duration"]
    budget = TRACK_MAX_STEPS * pieces
    if steps > budget:
        raise UserError(
            f"{option}: a closed-loop rate of about {rate:.3g} 1/s needs about {steps:.3g} solver steps "
            f"over {opts['duration']:g} s, more than the {budget:,} the solver has; use smaller "
            "--kp/--kd (or viscous friction)"
        )


def track_pieces(samples: int) -> int:
    """The number of equal pieces (at most :data:`TRACK_CHUNKS`) the ``samples - 1`` intervals
    split into: equal pieces share one compiled solve."""
    return max(k for k in range(1, TRACK_CHUNKS + 1) if (samples - 1) % k == 0)


def track(robot, model, reference, ts, kp, kd, *, friction=None, start_error=(0.0, 0.0, 0.0), show=None):
    """Simulate ``robot`` under :func:`prr3jax.computed_torque` of ``model`` tracking
    ``reference`` over the times ``ts``, in equal pieces (one compiled solve, a progress bar);
    returns ``(t, pose, vel, acc, actuator)`` as NumPy arrays (``acc`` from the forward
    dynamics). A motion that meets a singularity raises
    :class:`~prr3jax.ForwardSimulationError` naming the time."""
    control = computed_torque(model, reference, jnp.asarray(kp), jnp.asarray(kd))
    start = reference(jnp.asarray(ts[0]))
    pose, vel = start.pose + jnp.asarray(start_error), start.vel
    pieces = track_pieces(len(ts))
    m = (len(ts) - 1) // pieces
    poses, vels, accs, forces = [np.asarray(pose)[None]], [np.asarray(vel)[None]], [], []

    def solve(k, pose, vel):
        piece = jnp.asarray(ts[k * m : (k + 1) * m + 1])
        try:
            sim = simulate_forward(
                robot, pose, vel, piece, control, friction=friction, max_steps=TRACK_MAX_STEPS
            )
        except ForwardSimulationError as exc:
            if not exc.solver_failed:
                raise
            raise ForwardSimulationError(
                str(exc).replace(
                    "try a smaller rtol or more max_steps",
                    "the closed loop is too stiff for it: smaller --kp/--kd, less --friction, or a larger VS",
                )
            ) from exc
        poses.append(np.asarray(sim.motion.pose[1:]))
        vels.append(np.asarray(sim.motion.vel[1:]))
        accs.append(np.asarray(sim.motion.acc[:-1]))
        forces.append(np.asarray(sim.actuator[:-1]))
        return sim

    # the first piece compiles the solve (announced, counted), the others reuse it (a progress bar)
    with compiling("track", "the forward dynamics", TRACK_COMPILE_S, enable=show):
        sim = solve(0, pose, vel)
    for k in progress(range(1, pieces), total=pieces - 1, desc="prr3jax track", enable=show):
        sim = solve(k, sim.motion.pose[-1], sim.motion.vel[-1])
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
    opts = _track_options(args)
    base = robot_params(args.params)
    robot = payload_params("--payload", base, opts["payload"])
    model = payload_params("--model-payload", base, opts["model_payload"])
    friction = None if opts["friction"] is None else Friction(*opts["friction"])
    reference = TrackReference(args.example, opts["duration"])
    ts = np.linspace(0.0, opts["duration"], args.samples)
    ref = reference(jnp.asarray(ts))
    where = f"example {args.example!r} (duration {opts['duration']:g} s)"
    for name, params, option in (("model", model, "--model-payload"), ("robot", robot, "--payload")):
        loads = inverse_dynamics(params, ref)
        legs_ok = np.asarray(loads.valid)
        if not legs_ok.all():
            k = int(np.argmin(legs_ok))
            if np.any(np.asarray(loads.flags)[k] & FLAG_OVERFLOW):
                inputs = {option: opts[option[2:].replace("-", "_")]}
                raise UserError(
                    f"{where}: the {name}'s loads along the reference overflow float64 at t = {ts[k]:.6g} s; "
                    + large_inputs(inputs, base, args.params)
                )
            raise UserError(
                f"{where}: the reference leaves the workspace of the {name} or meets a singularity "
                f"at t = {ts[k]:.6g} s"
            )
    _refuse_stiff(opts, robot, track_pieces(args.samples))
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
            "model_params": params_record(model),
        },
        "start_error": {"value": opts["start_error"], "units": ["m", "m", "rad"]},
        "solver": "diffrax Tsit5, PID step-size control, rtol 1e-10, atol 1e-12",
        "file": "tracking.csv",
    }
    record = run_record(
        command_argv(args),
        robot,
        example_record(args.example, args.samples, opts["duration"]),
        units,
        **extra,
    )

    def write(staging):
        write_csv_table(columns, staging / "tracking.csv")
        names = ["tracking.csv", write_run_json(record, staging).name]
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
