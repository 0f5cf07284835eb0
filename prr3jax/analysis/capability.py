"""Capability measures: the largest payload and the largest platform accelerations within limits.

Both rest on the affine structure of the dynamics (eqs. 10-17), so both are in closed form (no
bisection, no sampling of directions) and differentiable, which makes them design constraints.

**Payload capacity** (:func:`payload_capacity`). A rigid payload of mass ``m`` at ``payload_com``
(platform frame) with inertia ``payload_inertia`` about its own centre of mass changes the
platform's mass ``m3 + m``, first moment ``m3 c3 + m c`` and inertia about G ``J3 + m3 |c3|^2 +
I + m |c|^2`` (:func:`~prr3jax.with_payload`); each is affine in ``m`` and the loads are linear in
them, so every load is ``L(m) = a + b m`` exactly. Equivalently (and so computed, with the robot's
own parameters) the payload loads the platform like an external wrench at G: ``m`` times that of a
unit mass at ``c`` (its weight less its inertia force, and their moment about G) plus ``(0, 0, -I
phi'')``; ``a = L(0)`` and ``b = L(1) - L(0)`` come from one evaluation of the loads at both
wrenches (the geometry once). The payload held fixed is the inertia ``I`` (kg m^2), not a radius
of gyration. With limits ``F_i`` on the actuator forces and ``L_j`` on the joint-force magnitudes
(the six 2-vectors ``f21_i`` at ``A2_i`` and ``f32_i`` at ``A3_i``):

- actuator ``i``: ``|a_i + b_i m| <= F_i`` holds on ``[0, m_i]`` with ``m_i = (F_i - a_i) / b_i``
  for ``b_i > 0``, ``(F_i + a_i) / -b_i`` for ``b_i < 0``, ``inf`` for ``b_i = 0``;
- joint ``j``: ``|a_j + b_j m|^2 <= L_j^2`` is ``A m^2 + 2 B m + C <= 0`` with ``A = |b_j|^2``,
  ``B = a_j . b_j``, ``C = |a_j|^2 - L_j^2``; with ``C <= 0`` it holds on ``[0, m_j]``, ``m_j`` the
  larger root, ``-C / (B + sqrt(B^2 - A C))`` for ``B > 0`` and ``(-B + sqrt(B^2 - A C)) / A``
  otherwise (both forms free of cancellation);
- the capacity is ``min_k m_k`` over the limits, ``binding`` the index ``k`` of the smallest
  (:data:`CAPACITY_LIMITS`). Each feasible set is an interval and their intersection too, so every
  mass in ``[0, capacity]`` is within every limit. Where the robot without payload already exceeds a
  limit (``feasible`` False) the capacity is 0 and ``binding`` the limit most exceeded (largest
  ``|a_k| / limit_k``); where no limit depends on ``m`` it is ``inf`` (``binding`` -1).

**Acceleration capability** (:func:`acceleration_capability`). With ``f = A x'' + b``
(:func:`~prr3jax.task_space_dynamics`; ``b`` holds gravity, the velocity terms, the payload and the
external wrench), the accelerations within ``|f_i| <= F_i`` form a polytope. Accelerations are
compared in the scaled space ``s = (x'', y'', ell phi'')`` [m/s^2], ``ell`` a characteristic length
(default the platform radius ``r``: ``ell phi''`` is then the tangential acceleration of a
platform vertex about G, the same scaling as the parallel margin's). With ``f = R s + b``,
``R = A diag(1, 1, 1/ell)``, row ``i`` bounds ``s`` between the planes ``R_i . s = +-F_i - b_i``:

- ``isotropic = min_i (F_i - |b_i|) / |R_i|``: the distance from ``s = 0`` to the nearest facet,
  i.e. ``min`` over unit directions ``d`` of the largest ``t`` with ``t d`` feasible (the worst
  direction); ``worst_direction`` is ``sign(b_i) R_i / |R_i|`` of that leg, ``binding`` the leg;
- ``best``: the largest ``|s|`` in the polytope, at one of its 8 vertices ``s = R^-1 (sigma F - b)``,
  ``sigma`` in ``{-1, 1}^3`` (``R`` is invertible away from singularities), along ``best_direction``;
- ``translational = min_i (F_i - |b_i|) / |(A_i1, A_i2)|``: the same with ``phi'' = 0`` (every
  direction of the x''-y'' plane), m/s^2; ``angular = min_i (F_i - |b_i|) / |A_i3|``: the largest
  ``|phi''|`` of either sense with ``x'' = y'' = 0``, rad/s^2.

Where ``|b_i| > F_i`` (the pose cannot even be held at ``x'' = 0``) all are 0 and ``feasible`` is
False. Flagged poses (out of reach, singular within the tolerances, overflow) give NaN, ``binding``
-1.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..core import kinematics as kin
from ..core.compiled import entry
from ..core.dynamics import inverse_dynamics_with_diagnostics
from ..core.model import RobotParams, with_payload
from ..core.motion import PlatformMotion
from ..core.planar import cross
from ..core.planar import norm as vector_norm
from .forward import task_space_dynamics

__all__ = [
    "CAPACITY_LIMITS",
    "PayloadCapacity",
    "AccelerationCapability",
    "payload_capacity",
    "payload_capacity_with_diagnostics",
    "acceleration_capability",
    "acceleration_capability_with_diagnostics",
    "check_limit",
]

#: The limits of :func:`payload_capacity`, in the order of ``binding``: the actuator force of each
#: leg, then the joint-force magnitudes at ``A2`` (slider-rod) and at ``A3`` (rod-platform).
CAPACITY_LIMITS = tuple(
    [f"actuator {leg}" for leg in "ABC"]
    + [f"slider_rod {leg}" for leg in "ABC"]
    + [f"rod_platform {leg}" for leg in "ABC"]
)


class PayloadCapacity(NamedTuple):
    """:func:`payload_capacity` per pose ``(...)``: ``payload`` [kg] (NaN at flagged poses, 0 where
    ``feasible`` is False), ``binding`` (int32: index in :data:`CAPACITY_LIMITS`, -1 where none or
    flagged), ``feasible`` (the robot without payload is within every limit), ``flags`` (..., 3)."""

    payload: jax.Array
    binding: jax.Array
    feasible: jax.Array
    flags: jax.Array


class AccelerationCapability(NamedTuple):
    """:func:`acceleration_capability` per pose ``(...)``, in the scaled space ``(x'', y'', ell
    phi'')`` [m/s^2] (module docstring): ``isotropic`` (every direction; the worst one is
    ``worst_direction`` (..., 3), limited by leg ``binding``), ``best`` (the best direction,
    ``best_direction``), ``translational`` [m/s^2] (every direction with ``phi'' = 0``),
    ``angular`` [rad/s^2] (pure rotation, both senses), ``feasible`` (the pose is held at
    ``x'' = 0`` within the limits), ``flags`` (..., 3); NaN at flagged poses."""

    isotropic: jax.Array
    worst_direction: jax.Array
    binding: jax.Array
    best: jax.Array
    best_direction: jax.Array
    translational: jax.Array
    angular: jax.Array
    feasible: jax.Array
    flags: jax.Array


# -- checks -------------------------------------------------------------------------------------


def check_limit(name: str, value, shapes=((), (3,))):
    """A force limit as an array: concrete values must be real, finite and positive, of one of
    ``shapes`` (e.g. a scalar for every leg or ``(3,)`` per leg); tracers pass unchecked."""
    if value is None:
        return None
    if isinstance(value, jax.core.Tracer):
        return value
    if isinstance(value, bool | str | bytes):
        raise TypeError(f"{name}: expected a positive number of newtons, got {value!r}")
    a = np.asarray(value)
    if not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
        raise TypeError(f"{name}: expected real numbers, got dtype {a.dtype}")
    if a.shape not in shapes:
        raise ValueError(f"{name}: expected a shape in {list(shapes)}, got {a.shape}")
    bad = ~(np.isfinite(a) & (a > 0))
    if np.any(bad):
        where = "" if a.ndim == 0 else f" at index {np.unravel_index(np.flatnonzero(bad)[0], a.shape)}"
        raise ValueError(f"{name}: expected finite limits > 0 [N], got {a[bad].flat[0]!r}{where}")
    return jnp.asarray(value)


def _check_vector(name: str, value, shape):
    if value is None or isinstance(value, jax.core.Tracer):
        return value
    a = np.asarray(value)
    if not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
        raise TypeError(f"{name}: expected real numbers, got dtype {a.dtype}")
    if a.shape[-len(shape) :] != shape:
        raise ValueError(f"{name}: expected shape (..., {', '.join(map(str, shape))}), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected finite values, got {a.tolist()}")
    return jnp.asarray(value)


def _check_nonneg(name: str, value):
    if isinstance(value, jax.core.Tracer):
        return value
    if isinstance(value, bool | str | bytes) or np.ndim(value) != 0:
        raise ValueError(f"{name}: expected a number >= 0, got {value!r}")
    if not (np.isfinite(value) and value >= 0):
        raise ValueError(f"{name}: expected a finite number >= 0, got {value!r}")
    return jnp.asarray(value)


def _check_length(value):
    if value is None or isinstance(value, jax.core.Tracer):
        return value
    if isinstance(value, bool | str | bytes) or np.ndim(value) != 0 or not (np.isfinite(value) and value > 0):
        raise ValueError(f"length: expected a finite length > 0 [m] or None, got {value!r}")
    return jnp.asarray(value)


_CHECKS = dict(
    params=kin.check_params,
    pose=lambda v: kin.check_vector3("pose", v),
    force_limit=lambda v: check_limit("force_limit", v),
    payload_com=lambda v: _check_vector("payload_com", v, (2,)),
    payload_inertia=lambda v: _check_nonneg("payload_inertia", v),
    vel=lambda v: None if v is None else kin.check_vector3("vel", v),
    wrench=lambda v: None if v is None else kin.check_vector3("wrench", v),
)
_TOLS = ("serial_tol", "parallel_tol")


# -- payload capacity ---------------------------------------------------------------------------


def _motion(pose, vel, acc) -> PlatformMotion:
    batch = jnp.broadcast_shapes(pose.shape, *(jnp.shape(v) for v in (vel, acc) if v is not None))
    dtype = jnp.result_type(pose, *(v for v in (vel, acc) if v is not None))
    fill = lambda v: jnp.broadcast_to(jnp.zeros((), dtype) if v is None else v, batch).astype(dtype)  # noqa: E731
    return PlatformMotion(fill(pose), fill(vel), fill(acc))


def _interval_end(a, b, limit):
    """Largest ``m >= 0`` with ``|a + b m| <= limit`` on ``[0, m]`` (given ``|a| <= limit``)."""
    up = b > 0
    down = b < 0
    safe_b = jnp.where(up | down, b, 1.0)
    end = jnp.where(up, limit - a, limit + a) / jnp.abs(safe_b)
    return jnp.where(up | down, end, jnp.inf)


def _quadratic_end(a, b, limit):
    """Largest ``m >= 0`` with ``|a + b m| <= limit`` (2-vectors on the last axis) on ``[0, m]``,
    given ``|a| <= limit``: the larger root of ``|b|^2 m^2 + 2 (a.b) m + |a|^2 - limit^2``."""
    A = jnp.sum(b * b, -1)
    B = jnp.sum(a * b, -1)
    C = jnp.minimum(jnp.sum(a * a, -1) - limit * limit, 0.0)
    disc = B * B - A * C
    root = jnp.sqrt(jnp.where(disc > 0, disc, 1.0)) * (disc > 0)
    big = B > 0
    num = jnp.where(big, -C, -B + root)
    den = jnp.where(big, B + root, A)
    ok = den > 0
    return jnp.where(ok, num / jnp.where(ok, den, 1.0), jnp.inf)


def _capacity_from_affine(a_act, b_act, a_joint, b_joint, force_limit, joint_force_limit):
    """The closed form of the module docstring: ``a + b m`` for the actuator forces (..., 3) and
    the joint forces (..., 6, 2) (or None)."""
    limit = jnp.broadcast_to(force_limit, a_act.shape)
    ends = [_interval_end(a_act, b_act, limit)]
    ratios = [jnp.abs(a_act) / limit]
    if a_joint is not None:
        jl = jnp.broadcast_to(joint_force_limit, a_joint.shape[:-1])
        ends.append(_quadratic_end(a_joint, b_joint, jl))
        ratios.append(vector_norm(a_joint) / jl)
    ends, ratios = jnp.concatenate(ends, -1), jnp.concatenate(ratios, -1)
    feasible = jnp.all(ratios <= 1.0, -1)
    capacity = jnp.min(ends, -1)
    binding = jnp.where(
        feasible,
        jnp.where(jnp.isinf(capacity), -1, jnp.argmin(ends, -1)),
        jnp.argmax(ratios, -1),
    )
    return jnp.where(feasible, capacity, 0.0), binding.astype(jnp.int32), feasible


def _joint_limits(joint_force_limit, dtype):
    """``(3,)`` per leg or a scalar -> (6,) in the order slider_rod A, B, C, rod_platform A, B, C;
    ``(2, 3)`` (joint kind, leg) is taken as given."""
    jl = jnp.asarray(joint_force_limit, dtype)
    return jnp.broadcast_to(jl, (2, 3)).reshape(6)


def _unit_payload_wrench(params: RobotParams, motion: PlatformMotion, com):
    """The wrench at G (Fx, Fy, Mz) of a unit point mass at ``com`` (platform frame) moving with
    the platform: its weight less its inertia force, ``g - a_P`` with ``a_P = a_G + phi'' k x r -
    phi'^2 r``, ``r = R(phi) com``, and that force's moment about G. A payload of mass ``m`` and
    inertia ``I`` loads the platform like the wrench ``m`` times this plus ``(0, 0, -I phi'')``:
    the same loads as :func:`~prr3jax.with_payload` (checked against it in the tests)."""
    phi, omega = motion.pose[..., 2], motion.vel[..., 2]
    alpha = motion.acc[..., 2]
    c, s = jnp.cos(phi), jnp.sin(phi)
    rx, ry = c * com[0] - s * com[1], s * com[0] + c * com[1]
    fx = params.gravity[..., 0] - (motion.acc[..., 0] - alpha * ry - omega * omega * rx)
    fy = params.gravity[..., 1] - (motion.acc[..., 1] + alpha * rx - omega * omega * ry)
    return jnp.stack([fx, fy, cross(rx, ry, fx, fy)], -1)


@entry(
    static_argnames=_TOLS,
    **_CHECKS,
    acc=lambda v: None if v is None else kin.check_vector3("acc", v),
    joint_force_limit=lambda v: check_limit("joint_force_limit", v, ((), (3,), (2, 3))),
)
def payload_capacity_with_diagnostics(
    params: RobotParams,
    pose,
    *,
    force_limit,
    payload_com=(0.0, 0.0),
    payload_inertia=0.0,
    vel=None,
    acc=None,
    wrench=None,
    joint_force_limit=None,
    serial_tol: float | None = kin.SERIAL_TOL,
    parallel_tol: float | None = kin.PARALLEL_TOL,
) -> tuple[PayloadCapacity, kin.Diagnostics]:
    """:func:`payload_capacity` and the :class:`~prr3jax.Diagnostics` of the poses (one geometry)."""
    params = kin.check_params(params)
    motion = _motion(jnp.asarray(pose), vel, acc)
    dtype = motion.pose.dtype
    base = jnp.zeros((3,), dtype) if wrench is None else jnp.asarray(wrench, dtype)
    inertia = jnp.asarray(payload_inertia, dtype)
    base = base + jnp.stack([0 * inertia, 0 * inertia, -inertia]) * motion.acc[..., 2:]
    unit = _unit_payload_wrench(params, motion, jnp.asarray(payload_com, dtype))

    def loads(w):
        out, diag = inverse_dynamics_with_diagnostics(
            params, motion, wrench=w, serial_tol=serial_tol, parallel_tol=parallel_tol
        )
        return (out.actuator, jnp.concatenate([out.slider_rod, out.rod_platform], -2)), diag  # (..., 6, 2)

    # the loads at m = 0 and m = 1 in one vmap over the wrench: the geometry does not depend on
    # it, so it is computed once; b = L(1) - L(0) is exact for an affine map (up to rounding)
    (acts, joints), diags = jax.vmap(loads)(jnp.stack([base, base + unit]))
    a_act, b_act = acts[0], acts[1] - acts[0]
    a_joint, b_joint = joints[0], joints[1] - joints[0]
    diag = jax.tree.map(lambda v: v[0], diags)._replace(flags=diags.flags[0] | diags.flags[1])
    if joint_force_limit is None:
        a_joint = b_joint = jl = None
    else:
        jl = _joint_limits(joint_force_limit, dtype)
    force_limit = jnp.asarray(force_limit, dtype)
    # flagged poses have NaN loads: compute on zeros there, then mask (no NaN in gradients)
    valid = jnp.all(diag.flags == 0, -1)

    def clean(v):
        if v is None:
            return None
        return jnp.where(valid.reshape(valid.shape + (1,) * (v.ndim - valid.ndim)), v, 0.0)

    capacity, binding, feasible = _capacity_from_affine(
        clean(a_act), clean(b_act), clean(a_joint), clean(b_joint), force_limit, jl
    )
    result = PayloadCapacity(
        payload=jnp.where(valid, capacity, jnp.nan),
        binding=jnp.where(valid, binding, -1),
        feasible=valid & feasible,
        flags=diag.flags,
    )
    return result, diag


def payload_capacity(
    params: RobotParams,
    pose,
    *,
    force_limit,
    payload_com=(0.0, 0.0),
    payload_inertia=0.0,
    vel=None,
    acc=None,
    wrench=None,
    joint_force_limit=None,
    serial_tol: float | None = kin.SERIAL_TOL,
    parallel_tol: float | None = kin.PARALLEL_TOL,
) -> PayloadCapacity:
    """The largest payload mass [kg] the robot carries at ``pose`` (..., 3) within the limits.

    ``force_limit`` [N] bounds every ``|f10_i|`` (a scalar, or ``(3,)`` per leg);
    ``joint_force_limit`` [N], where given, every joint-force magnitude ``|f21_i|``, ``|f32_i|``
    (a scalar, ``(3,)`` per leg, or ``(2, 3)``: slider-rod then rod-platform, per leg). The payload
    sits at ``payload_com`` [m] (platform frame, from G) with ``payload_inertia`` [kg m^2] about its
    own centre of mass, held fixed as the mass varies (:func:`~prr3jax.with_payload`). ``vel`` and
    ``acc`` (``(..., 3)``; None: zero, the static capacity under gravity) and ``wrench`` (external,
    at G) as in :func:`~prr3jax.inverse_dynamics`. Closed form from ``loads = a + b m``
    (:mod:`prr3jax.analysis.capability`); pure, so ``jit``, ``vmap`` and ``grad`` (in ``params``, the limits,
    the payload's position) compose with it. NaN at flagged poses (tolerances as in
    :func:`~prr3jax.inverse_dynamics`).
    """
    return payload_capacity_with_diagnostics(
        params,
        pose,
        force_limit=force_limit,
        payload_com=payload_com,
        payload_inertia=payload_inertia,
        vel=vel,
        acc=acc,
        wrench=wrench,
        joint_force_limit=joint_force_limit,
        serial_tol=serial_tol,
        parallel_tol=parallel_tol,
    )[0]


# -- acceleration capability --------------------------------------------------------------------

_SIGNS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)


def _acceleration_from_affine(A, b, force_limit, length):
    """The closed forms of the module docstring for ``f = A x'' + b`` (A (..., 3, 3), b (..., 3))."""
    F = jnp.broadcast_to(force_limit, b.shape)
    R = A * jnp.stack([jnp.ones_like(length), jnp.ones_like(length), 1.0 / length])  # columns scaled
    slack = F - jnp.abs(b)  # (..., 3)
    feasible = jnp.all(slack >= 0, -1)
    slack = jnp.maximum(slack, 0.0)

    def radius(rows):
        norm = vector_norm(rows)
        ok = norm > 0
        return jnp.where(ok, slack / jnp.where(ok, norm, 1.0), jnp.inf), norm

    per_leg, norms = radius(R)
    leg = jnp.argmin(per_leg, -1)
    isotropic = jnp.min(per_leg, -1)
    row = jnp.take_along_axis(R, leg[..., None, None], -2)[..., 0, :]
    sign = jnp.where(jnp.take_along_axis(b, leg[..., None], -1) >= 0, 1.0, -1.0)
    norm = jnp.take_along_axis(norms, leg[..., None], -1)
    worst = sign * row / jnp.where(norm > 0, norm, 1.0)
    # vertices s = R^-1 (sigma F - b): one solve with 8 right-hand sides
    rhs = jnp.asarray(_SIGNS, b.dtype) * F[..., None, :] - b[..., None, :]  # (..., 8, 3)
    vertices = jnp.swapaxes(jnp.linalg.solve(R, jnp.swapaxes(rhs, -1, -2)), -1, -2)
    reach = vector_norm(vertices)  # (..., 8)
    k = jnp.argmax(reach, -1)
    best = jnp.max(reach, -1)
    best_dir = (
        jnp.take_along_axis(vertices, k[..., None, None], -2)[..., 0, :]
        / jnp.where(best > 0, best, 1.0)[..., None]
    )
    translational = jnp.min(radius(A[..., :2])[0], -1)
    angular = jnp.min(radius(A[..., 2:])[0], -1)
    zero = lambda v: jnp.where(feasible, v, 0.0)  # noqa: E731
    return AccelerationCapability(
        isotropic=zero(isotropic),
        worst_direction=worst,
        binding=leg.astype(jnp.int32),
        best=zero(best),
        best_direction=best_dir,
        translational=zero(translational),
        angular=zero(angular),
        feasible=feasible,
        flags=None,
    )


@entry(
    static_argnames=_TOLS,
    **_CHECKS,
    payload_mass=lambda v: _check_nonneg("payload_mass", v),
    length=_check_length,
)
def acceleration_capability_with_diagnostics(
    params: RobotParams,
    pose,
    *,
    force_limit,
    vel=None,
    payload_mass=0.0,
    payload_com=(0.0, 0.0),
    payload_inertia=0.0,
    wrench=None,
    length=None,
    serial_tol: float | None = kin.SERIAL_TOL,
    parallel_tol: float | None = kin.PARALLEL_TOL,
) -> tuple[AccelerationCapability, kin.Diagnostics]:
    """:func:`acceleration_capability` and the :class:`~prr3jax.Diagnostics` of the poses."""
    params = kin.check_params(params)
    pose = jnp.asarray(pose)
    dtype = jnp.result_type(pose, params.platform_mass)
    vel = jnp.zeros_like(pose) if vel is None else jnp.broadcast_to(vel, pose.shape)
    p = with_payload(
        params,
        jnp.asarray(payload_mass, dtype),
        jnp.asarray(payload_com, dtype),
        jnp.asarray(payload_inertia, dtype),
    )
    diag = kin.diagnostics(p, pose, serial_tol=serial_tol, parallel_tol=parallel_tol)
    ts = task_space_dynamics(p, pose, vel, wrench)
    flags = diag.flags | ts.flags
    valid = jnp.all(flags == 0, -1)
    eye = jnp.eye(3, dtype=dtype)
    A = jnp.where(valid[..., None, None], ts.actuator_mass, eye)  # harmless values, then masked
    b = jnp.where(valid[..., None], ts.actuator_bias, 0.0)
    length = params.platform_radius if length is None else jnp.asarray(length, dtype)
    cap = _acceleration_from_affine(A, b, jnp.asarray(force_limit, dtype), length)
    nan = lambda v: jnp.where(valid.reshape(valid.shape + (1,) * (v.ndim - valid.ndim)), v, jnp.nan)  # noqa: E731
    result = cap._replace(
        isotropic=nan(cap.isotropic),
        worst_direction=nan(cap.worst_direction),
        binding=jnp.where(valid, cap.binding, -1),
        best=nan(cap.best),
        best_direction=nan(cap.best_direction),
        translational=nan(cap.translational),
        angular=nan(cap.angular),
        feasible=valid & cap.feasible,
        flags=flags,
    )
    return result, diag._replace(flags=flags)


def acceleration_capability(
    params: RobotParams,
    pose,
    *,
    force_limit,
    vel=None,
    payload_mass=0.0,
    payload_com=(0.0, 0.0),
    payload_inertia=0.0,
    wrench=None,
    length=None,
    serial_tol: float | None = kin.SERIAL_TOL,
    parallel_tol: float | None = kin.PARALLEL_TOL,
) -> AccelerationCapability:
    """The platform accelerations reachable at ``pose`` (..., 3) within ``|f10_i| <= force_limit``.

    At velocity ``vel`` (None: rest) with a payload (``payload_mass`` [kg] at ``payload_com``, with
    ``payload_inertia``, :func:`~prr3jax.with_payload`) and an external ``wrench`` at G. Angular
    accelerations are scaled by ``length`` [m] (None: the platform radius) into ``(x'', y'', length
    phi'')`` [m/s^2]; ``isotropic`` is the largest magnitude reachable in every direction of that
    space, ``best`` the largest in any; ``translational`` and ``angular`` the same restricted to
    ``phi'' = 0`` and to pure rotation. Closed forms (:mod:`prr3jax.analysis.capability`), pure and
    differentiable (where the binding leg does not switch).
    """
    return acceleration_capability_with_diagnostics(
        params,
        pose,
        force_limit=force_limit,
        vel=vel,
        payload_mass=payload_mass,
        payload_com=payload_com,
        payload_inertia=payload_inertia,
        wrench=wrench,
        length=length,
        serial_tol=serial_tol,
        parallel_tol=parallel_tol,
    )[0]
