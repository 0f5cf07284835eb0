"""Forward dynamics, simulation and control: the robot under given actuator forces.

The inverse dynamics of eqs. (10)-(17) is affine in the platform acceleration: for a pose ``x``
and a velocity ``x'``, every load is ``L(x, x', x'') = L_a(x) x'' + L_0(x, x')`` (the wrenches
``F_k``, ``M_k`` of eq. 10 are affine in the accelerations of eq. 9, which are affine in
``x''``, and the virtual motions of eqs. 7-8 depend on ``x`` only). For the actuator forces this
is affine: ``f = A(x) x'' + b(x, x')``. By virtual work (power ``f . lam' = (J^T f) . x'``, with
``J = d lam / d x`` the inverse Jacobian) the generalised force on the platform coordinates is
``J^T f``, and the task-space model is

    ``J^T f = M(x) x'' + h(x, x')``,

with the 3 x 3 task-space mass matrix ``M = J^T A`` (symmetric positive definite away from
singularities: the kinetic energy is ``x'^T M x' / 2``) and the bias ``h = J^T b`` (gravity,
velocity terms, the external wrench). ``A`` itself is not symmetric. :func:`task_space_dynamics`
computes all of them exactly from :func:`~prr3jax.inverse_dynamics` at ``x'' = 0`` and at the three
unit accelerations (an affine map is fixed by four points; no finite-difference step).

The robot has three independent coordinates (the platform pose), so its forward dynamics is an
ODE in ``(x, x')`` with the loop closure exact by construction: no constraint drift, no penalty
springs. :func:`simulate_forward` integrates it with diffrax (an adaptive Runge-Kutta solver with
a PID step-size controller; differentiable by ``RecursiveCheckpointAdjoint``).

Guide friction (:mod:`prr3jax.core.friction`) depends on the acceleration through the guide's contact
forces, so with friction :func:`forward_dynamics` solves ``A x'' + b + F(x'') = f`` by Newton's
method on the smooth model, from the frictionless solution (the loads are affine in ``x''``, so
each iteration is one 3 x 3 solve; ``FRICTION_ITERATIONS`` iterations, and ``converged`` says
whether the residual reached rounding level).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..core import kinematics as kin
from ..core.compiled import entry
from ..core.dynamics import check_wrench, inverse_dynamics
from ..core.errors import UserError
from ..core.friction import Friction, check_friction, guide_friction
from ..core.model import RobotParams
from ..core.motion import PlatformMotion
from ..core.results import JointLoads

__all__ = [
    "TaskSpaceDynamics",
    "PlatformAcceleration",
    "ForwardSimulation",
    "ForwardSimulationError",
    "task_space_dynamics",
    "forward_dynamics",
    "simulate_forward",
    "computed_torque",
    "ComputedTorque",
    "FRICTION_ITERATIONS",
]

#: Newton iterations of the friction solve in :func:`forward_dynamics`.
FRICTION_ITERATIONS = 8


class TaskSpaceDynamics(NamedTuple):
    """``jacobian.T @ f = mass @ acc + bias`` (module docstring): ``mass`` (..., 3, 3) symmetric
    positive definite [kg, kg m, kg m^2], ``bias`` (..., 3) [N, N, N m], ``jacobian`` (..., 3, 3)
    ``d lam / d pose``; ``actuator_mass`` (..., 3, 3) and ``actuator_bias`` (..., 3) give the actuator
    forces directly, ``f = actuator_mass @ acc + actuator_bias``. ``flags`` (..., 3) as in
    :class:`~prr3jax.JointLoads` (NaN where non-zero)."""

    mass: jax.Array
    bias: jax.Array
    jacobian: jax.Array
    actuator_mass: jax.Array
    actuator_bias: jax.Array
    flags: jax.Array

    @property
    def valid(self) -> jax.Array:
        return jnp.all(self.flags == 0, axis=-1)


class PlatformAcceleration(NamedTuple):
    """The result of :func:`forward_dynamics`: ``acc`` (..., 3) = (x'', y'', phi''), NaN where
    ``flags`` (..., 3) is non-zero; ``converged`` (...) is False where the friction solve did not
    reach rounding level or the pose is flagged (always True otherwise without friction)."""

    acc: jax.Array
    flags: jax.Array
    converged: jax.Array

    @property
    def valid(self) -> jax.Array:
        return jnp.all(self.flags == 0, axis=-1) & self.converged


class _Affine(NamedTuple):
    """The loads that friction needs, as affine maps of the acceleration: value at ``x'' = 0``
    (``*_0``, (3,)) and derivative (``*_a``, (3, 3))."""

    actuator_0: jax.Array
    actuator_a: jax.Array
    normal_0: jax.Array
    normal_a: jax.Array
    moment_0: jax.Array
    moment_a: jax.Array
    slider_speed: jax.Array
    flags: jax.Array


def _affine_loads(params: RobotParams, pose, vel, wrench) -> _Affine:
    """One pose: actuator force, guide normal force and guide moment as affine maps of ``x''``.

    The loads at ``x'' = 0`` and at the three unit accelerations, in one batched call of
    :func:`~prr3jax.inverse_dynamics`; the columns of the linear part are the differences (exact
    for an affine map up to rounding, and a quarter of the compile time of ``jax.jacfwd``).
    """
    acc = jnp.concatenate([jnp.zeros((1, 3), pose.dtype), jnp.eye(3, dtype=pose.dtype)])
    four = PlatformMotion(jnp.broadcast_to(pose, (4, 3)), jnp.broadcast_to(vel, (4, 3)), acc)
    L = inverse_dynamics(params, four, wrench=wrench)
    value = jnp.stack([L.actuator, L.guide_normal, L.guide_moment])  # (load, acceleration, leg)
    linear = jnp.swapaxes(value[:, 1:] - value[:, :1], -1, -2)  # (load, leg, acceleration)
    speed = kin.relative_velocities(params, pose, vel).v10
    return _Affine(value[0, 0], linear[0], value[1, 0], linear[1], value[2, 0], linear[2], speed, L.flags[0])


def _flat_batch(pose, *others, names=("pose", "vel", "wrench")):
    """Broadcast ``pose`` and ``others`` (each (..., 3) or None) to one batch, flattened to rows;
    a ``ValueError`` naming the arguments (``names``) and their shapes when they do not broadcast."""
    arrays = [kin.check_vector3("pose", pose)] + [None if o is None else jnp.asarray(o) for o in others]
    present = [a for a in arrays if a is not None]
    try:
        batch = jnp.broadcast_shapes(*(a.shape[:-1] for a in present))
    except ValueError:
        shapes = ", ".join(f"{n} {a.shape}" for n, a in zip(names, arrays, strict=True) if a is not None)
        raise ValueError(
            f"{shapes}: the batch shapes (all but the last axis) must broadcast, aligned at the right "
            "(e.g. (N, 3) each, or (3,) for all N)"
        ) from None
    dtype = jnp.result_type(*present)
    rows = [
        None if a is None else jnp.broadcast_to(a, batch + (3,)).astype(dtype).reshape(-1, 3) for a in arrays
    ]
    return batch, rows


def _check_single_design(params: RobotParams, what: str) -> RobotParams:
    params = kin.check_params(params)
    if jnp.ndim(params.base_radius) != 0:
        raise ValueError(
            f"{what}: params holds a stack of designs {jnp.shape(params.base_radius)}; pass one design "
            "and jax.vmap over a stack"
        )
    return params


_POSE_VEL = dict(
    pose=functools.partial(kin.check_vector3, "pose"),
    vel=functools.partial(kin.check_vector3, "vel"),
    wrench=check_wrench,
)


@entry(params=functools.partial(_check_single_design, what="task_space_dynamics"), **_POSE_VEL)
def task_space_dynamics(params: RobotParams, pose, vel, wrench=None) -> TaskSpaceDynamics:
    """``M(x)``, ``h(x, x')`` with ``J^T f10 = M x'' + h``, and ``A``, ``b`` with ``f10 = A x'' + b``
    (module docstring): exact, batched over the
    leading axes of ``pose``, ``vel`` and ``wrench`` (``(..., 3)``, broadcast together); one design
    (``jax.vmap`` over stacked designs)."""
    params = _check_single_design(params, "task_space_dynamics")
    batch, (pose, vel, wrench) = _flat_batch(pose, kin.check_vector3("vel", vel), wrench)
    if wrench is None:
        aff = jax.vmap(lambda p, v: _affine_loads(params, p, v, None))(pose, vel)
    else:
        aff = jax.vmap(lambda p, v, w: _affine_loads(params, p, v, w))(pose, vel, wrench)
    jac = kin.inverse_jacobian(params, pose)
    jt = jnp.swapaxes(jac, -1, -2)
    return TaskSpaceDynamics(
        mass=(jt @ aff.actuator_a).reshape(batch + (3, 3)),
        bias=(jt @ aff.actuator_0[..., None])[..., 0].reshape(batch + (3,)),
        jacobian=jac.reshape(batch + (3, 3)),
        actuator_mass=aff.actuator_a.reshape(batch + (3, 3)),
        actuator_bias=aff.actuator_0.reshape(batch + (3,)),
        flags=aff.flags.reshape(batch + (3,)),
    )


def _friction_force(params, aff: _Affine, acc, friction: Friction):
    normal, moment = aff.normal_0 + aff.normal_a @ acc, aff.moment_0 + aff.moment_a @ acc
    return guide_friction(params, normal, moment, aff.slider_speed, friction)


def _forward_one(params, pose, vel, actuator, wrench, friction) -> PlatformAcceleration:
    """One pose: the platform acceleration under the actuator forces ``actuator`` (3,)."""
    aff = _affine_loads(params, pose, vel, wrench)
    ok = jnp.all(aff.flags == 0)
    eye = jnp.eye(3, dtype=aff.actuator_a.dtype)
    mass = jnp.where(ok, aff.actuator_a, eye)  # flagged poses: a harmless solve, NaN result
    bias = jnp.where(ok, aff.actuator_0, 0.0)
    acc = jnp.linalg.solve(mass, actuator - bias)
    converged = jnp.array(True)
    if friction is not None:

        def residual(a):
            return mass @ a + bias + _friction_force(params, aff, a, friction) - actuator

        def step(_, a):
            da = jnp.linalg.solve(jax.jacfwd(residual)(a), residual(a))
            return a - jnp.where(jnp.all(jnp.isfinite(da)), da, 0.0)

        acc = jax.lax.fori_loop(0, FRICTION_ITERATIONS, step, acc)
        scale = jnp.max(jnp.abs(actuator)) + jnp.max(jnp.abs(bias)) + 1.0
        eps = jnp.finfo(acc.dtype).eps
        converged = jnp.max(jnp.abs(residual(acc))) <= 1e3 * eps * scale
    # as inverse_dynamics: non-finite actuator forces, and a non-finite result of finite inputs
    # (overflow), are flagged on every leg
    bad_input = ~jnp.all(jnp.isfinite(actuator))
    overflow = ok & ~bad_input & ~jnp.all(jnp.isfinite(acc))
    flags = (
        aff.flags
        | jnp.where(bad_input, kin.FLAG_NONFINITE, 0).astype(aff.flags.dtype)
        | jnp.where(overflow, kin.FLAG_OVERFLOW, 0).astype(aff.flags.dtype)
    )
    valid = jnp.all(flags == 0)
    return PlatformAcceleration(jnp.where(valid, acc, jnp.nan), flags, converged & valid)


@entry(
    params=functools.partial(_check_single_design, what="forward_dynamics"),
    actuator=functools.partial(kin.check_vector3, "actuator"),
    friction=check_friction,
    **_POSE_VEL,
)
def forward_dynamics(
    params: RobotParams, pose, vel, actuator, *, wrench=None, friction: Friction | None = None
) -> PlatformAcceleration:
    """The platform acceleration ``x''`` produced by the actuator forces ``actuator`` (``(..., 3)``,
    N) at ``(pose, vel)``: ``A x'' + b = f`` (module docstring), with guide friction where given
    (Newton's method, from the frictionless solution). NaN and non-zero ``flags`` at flagged
    poses, as :func:`~prr3jax.inverse_dynamics`. One design (``jax.vmap`` over stacked designs)."""
    params = _check_single_design(params, "forward_dynamics")
    friction = check_friction(friction)
    vel = kin.check_vector3("vel", vel)
    actuator = kin.check_vector3("actuator", actuator)
    batch, (pose, vel, actuator, wrench) = _flat_batch(
        pose, vel, actuator, wrench, names=("pose", "vel", "actuator", "wrench")
    )
    one = lambda p, v, f, w: _forward_one(params, p, v, f, w, friction)  # noqa: E731
    if wrench is None:
        out = jax.vmap(lambda p, v, f: one(p, v, f, None))(pose, vel, actuator)
    else:
        out = jax.vmap(one)(pose, vel, actuator, wrench)
    return PlatformAcceleration(
        out.acc.reshape(batch + (3,)), out.flags.reshape(batch + (3,)), out.converged.reshape(batch)
    )


# -- simulation -----------------------------------------------------------------------------------


class ForwardSimulation(NamedTuple):
    """The result of :func:`simulate_forward`: ``t`` (N,), ``motion`` (a PlatformMotion at ``t``,
    the acceleration from the forward dynamics), ``actuator`` (N, 3) the control forces applied,
    ``loads`` (the JointLoads along the motion, friction included), ``ok`` (bool: the solve reached
    the last time without meeting a singularity), ``t_stop`` (the last time reached) and ``steps``
    (accepted solver steps). Samples after ``t_stop`` are NaN."""

    t: jax.Array
    motion: PlatformMotion
    actuator: jax.Array
    loads: JointLoads
    ok: jax.Array
    t_stop: jax.Array
    steps: jax.Array


class ForwardSimulationError(UserError):
    """A simulated motion reached a singularity or left the workspace, or the solver failed
    (``solver_failed`` True: too many steps or a step too small, e.g. a stiff closed loop)."""

    solver_failed = False


def _split(fn):
    """``(arrays, static)`` of a callable pytree (e.g. :class:`ComputedTorque`): its arrays become
    arguments of the compiled solve (traced, differentiable), the rest (functions, structure) its
    static part, so a new controller with the same structure reuses the compiled program."""
    import equinox as eqx

    return eqx.partition(fn, eqx.is_array)


def _check_wrench_arg(wrench, dtype):
    """``(wrench_array, wrench_fn)``: a constant (3,) wrench, or a callable ``(t, pose, vel)``."""
    if wrench is None:
        return None, None
    if callable(wrench):
        return None, wrench
    w = jnp.asarray(wrench, dtype)
    if w.shape != (3,):
        raise ValueError(
            f"wrench: expected (Fx, Fy, Mz) of shape (3,) or a callable (t, pose, vel), got {w.shape}"
        )
    return w, None


@functools.partial(
    jax.jit,
    static_argnames=("control_static", "wrench_static", "rtol", "atol", "max_steps", "solver", "stop_margin"),
)
def _simulate(
    params,
    pose0,
    vel0,
    ts,
    friction,
    wrench,
    control_arrays,
    wrench_arrays,
    *,
    control_static,
    wrench_static,
    rtol,
    atol,
    max_steps,
    solver,
    stop_margin,
):
    """The compiled core of :func:`simulate_forward`: one program per shape and per structure of
    ``control`` (its arrays are arguments, the rest is static; :func:`_split`)."""
    import diffrax
    import equinox as eqx

    control = eqx.combine(control_arrays, control_static)
    wrench_fn = eqx.combine(wrench_arrays, wrench_static)
    dtype = pose0.dtype

    def wrench_at(t, pose, vel):
        if wrench_fn is not None:
            return jnp.broadcast_to(jnp.asarray(wrench_fn(t, pose, vel), dtype), (3,))
        return wrench

    def acceleration(t, pose, vel):
        f = jnp.broadcast_to(jnp.asarray(control(t, pose, vel), dtype), (3,))
        return _forward_one(params, pose, vel, f, wrench_at(t, pose, vel), friction), f

    def field(t, y, args):
        pose, vel = y
        return vel, acceleration(t, pose, vel)[0].acc

    def stop(t, y, args, **kwargs):
        diag = kin.diagnostics(params, y[0])
        margin = jnp.minimum(jnp.min(diag.serial_margin), diag.parallel_margin)
        return jnp.any(diag.flags != 0) | ~(margin >= stop_margin)  # NaN margin: out of reach

    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(field),
        diffrax.Tsit5() if solver is None else solver,
        ts[0],
        ts[-1],
        None,
        (pose0, vel0),
        saveat=diffrax.SaveAt(subs=[diffrax.SubSaveAt(ts=ts), diffrax.SubSaveAt(t1=True)]),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
        adjoint=diffrax.RecursiveCheckpointAdjoint(),
        event=diffrax.Event(stop),
        max_steps=max_steps,
        throw=False,
    )
    (pose, vel), (end_pose, _) = sol.ys[0], sol.ys[1]
    t_stop = sol.ts[1][0]
    ok = (sol.result == diffrax.RESULTS.successful) & (t_stop >= ts[-1])
    stopped_by_event = sol.result == diffrax.RESULTS.event_occurred
    reached = (ts <= t_stop)[:, None] & jnp.isfinite(pose) & jnp.isfinite(vel)
    safe_pose, safe_vel = jnp.where(reached, pose, 0.0), jnp.where(reached, vel, 0.0)
    out, f = jax.vmap(acceleration)(ts, safe_pose, safe_vel)
    motion = PlatformMotion(*(jnp.where(reached, a, jnp.nan) for a in (safe_pose, safe_vel, out.acc)))
    w = None if wrench is None and wrench_fn is None else jax.vmap(wrench_at)(ts, safe_pose, safe_vel)
    loads = inverse_dynamics(params, motion, wrench=w, friction=friction)
    steps = sol.stats["num_accepted_steps"]
    return ForwardSimulation(ts, motion, jnp.where(reached, f, jnp.nan), loads, ok, t_stop, steps), (
        stopped_by_event,
        end_pose[0],
    )


def simulate_forward(
    params: RobotParams,
    pose0,
    vel0,
    ts,
    control: Callable,
    *,
    wrench=None,
    friction: Friction | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    max_steps: int = 100_000,
    solver=None,
    stop_margin: float = 1e-3,
) -> ForwardSimulation:
    """Integrate the platform motion from ``(pose0, vel0)`` (``(3,)`` each) over the times ``ts``
    (``(N,)``, increasing; the first is the start) under ``control(t, pose, vel) -> actuator forces
    (3,)`` (a JAX-traceable callable), with an optional external ``wrench`` at G (a constant (3,)
    or a callable ``(t, pose, vel) -> (3,)``) and guide ``friction``.

    diffrax's ``Tsit5`` (or ``solver``) with a PID step-size controller at ``rtol``/``atol``,
    differentiable w.r.t. ``params``, the initial state, ``friction`` and whatever ``control``
    closes over (``RecursiveCheckpointAdjoint``). The solve stops where a step ends at a flagged
    pose (out of reach or singular). Called eagerly, a stop before ``ts[-1]`` raises
    :class:`ForwardSimulationError` naming the time and pose; under a transformation (``jit``,
    ``grad``, ``vmap``) nothing can raise and ``ok``/``t_stop`` say it. The program is compiled
    once per ``control`` (and ``wrench``) callable and shape: reuse the same callable object.
    """
    params = _check_single_design(params, "simulate_forward")
    friction = check_friction(friction)
    pose0, vel0 = kin.check_vector3("pose0", pose0), kin.check_vector3("vel0", vel0)
    if pose0.shape != (3,) or vel0.shape != (3,):
        raise ValueError(
            f"simulate_forward: pose0 and vel0 must have shape (3,), got {pose0.shape}, {vel0.shape}"
        )
    if not callable(control):
        raise TypeError(f"control: expected a callable (t, pose, vel) -> (3,), got {type(control).__name__}")
    dtype = jnp.result_type(pose0, vel0, params.rod_length)
    ts = jnp.asarray(ts, dtype)
    if ts.ndim != 1 or ts.shape[0] < 2:
        raise ValueError(
            f"simulate_forward: ts must be a 1-D array of at least 2 times, got shape {ts.shape}"
        )
    # checked on the host (NumPy): inside a caller's jit, jnp operations on a closed-over,
    # concrete ``ts`` would be traced and could not be tested
    if not isinstance(ts, jax.core.Tracer) and not bool(np.all(np.diff(np.asarray(ts)) > 0)):
        host = np.asarray(ts)
        k = int(np.argmax(np.diff(host) <= 0)) + 1
        raise ValueError(
            f"simulate_forward: ts must increase strictly; ts[{k}] = {float(host[k])} "
            f"follows {float(host[k - 1])}"
        )
    wrench, wrench_fn = _check_wrench_arg(wrench, dtype)
    control_arrays, control_static = _split(control)
    wrench_arrays, wrench_static = _split(wrench_fn)
    result, (by_event, end_pose) = _simulate(
        params,
        pose0.astype(dtype),
        vel0.astype(dtype),
        ts,
        friction,
        wrench,
        control_arrays,
        wrench_arrays,
        control_static=control_static,
        wrench_static=wrench_static,
        rtol=float(rtol),
        atol=float(atol),
        max_steps=int(max_steps),
        solver=solver,
        stop_margin=float(stop_margin),
    )
    if not isinstance(result.ok, jax.core.Tracer) and not bool(result.ok):
        why = (
            f"comes within {stop_margin:g} of a singularity or leaves the workspace"
            if bool(by_event)
            else "could not be integrated (the solver failed; try a smaller rtol or more max_steps)"
        )
        x, y, phi = (float(v) for v in end_pose)
        error = ForwardSimulationError(
            f"simulate_forward: the motion {why} at t = {float(result.t_stop):.6g} s, "
            f"pose (x={x:.6g} m, y={y:.6g} m, phi={phi:.6g} rad)"
        )
        error.solver_failed = not bool(by_event)
        raise error
    return result


# -- control --------------------------------------------------------------------------------------


class ComputedTorque(NamedTuple):
    """The controller of :func:`computed_torque`, a callable pytree: ``model_params``, ``kp``,
    ``kd`` and ``friction`` are its arrays (so gradients reach them), ``reference`` is static."""

    model_params: RobotParams
    reference: Callable
    kp: jax.Array
    kd: jax.Array
    friction: Friction | None

    def __call__(self, t, pose, vel):
        ref = self.reference(t)
        aff = _affine_loads(self.model_params, pose, vel, None)
        acc = ref.acc + self.kd * (ref.vel - vel) + self.kp * (ref.pose - pose)
        f = aff.actuator_a @ acc + aff.actuator_0
        if self.friction is not None:
            f = f + _friction_force(self.model_params, aff, acc, self.friction)
        return f


def computed_torque(
    model_params: RobotParams, reference: Callable, kp, kd, *, friction=None
) -> ComputedTorque:
    """A ``control(t, pose, vel)`` for :func:`simulate_forward`: computed torque in task space,

        ``f = A(x) (x_r'' + kd (x_r' - x') + kp (x_r - x)) + b(x, x')`` (+ the model's friction),

    with ``A = actuator_mass``, ``b = actuator_bias`` of :func:`task_space_dynamics` for
    ``model_params`` (the map, through ``M``, from a commanded acceleration to actuator forces;
    the model may differ from the simulated robot: a wrong payload, no friction) and the reference
    ``reference(t) -> PlatformMotion`` of ``(3,)`` arrays. On the reference this is the feedforward
    ``inverse_dynamics(model_params, reference(t))``; with an exact model the tracking error obeys
    ``e'' + kd e' + kp e = 0``. ``kp``, ``kd`` are scalars or per-coordinate (3,) gains [1/s^2, 1/s].
    The result is a :class:`ComputedTorque` (a pytree): one with other gains or another model
    reuses the compiled simulation, and gradients w.r.t. its gains and model flow through
    :func:`simulate_forward`.
    """
    model_params = _check_single_design(model_params, "computed_torque")
    friction = check_friction(friction)
    if not callable(reference):
        raise TypeError(f"reference: expected a callable t -> PlatformMotion, got {type(reference).__name__}")
    return ComputedTorque(model_params, reference, jnp.asarray(kp), jnp.asarray(kd), friction)
