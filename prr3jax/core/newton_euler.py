"""Independent formulations used to check the paper's method: Newton-Euler and energy.

Nothing here uses eqs. (6)-(17): body velocities and accelerations come from forward-mode
differentiation of the positions (inverse kinematics, eq. 5), and the 21 joint loads of a pose
come from one linear solve of the 21 Newton-Euler balance equations (3 per slider, 3 per rod,
3 for the platform).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

from . import kinematics as kin
from .arguments import check_platform_motion
from .compiled import entry
from .model import RobotParams
from .motion import PlatformMotion
from .results import JointLoads

__all__ = [
    "BodyStates",
    "body_states",
    "platform_com_states",
    "newton_euler_loads",
    "mechanical_energy",
    "energy_rate",
]


class _Positions(NamedTuple):
    c1x: jax.Array  # slider centre of mass
    c1y: jax.Array
    c2x: jax.Array  # rod centre of mass
    c2y: jax.Array
    theta: jax.Array  # rod direction angle
    lam: jax.Array  # slider displacement


def _positions(params: RobotParams, pose) -> _Positions:
    legs = []
    for i, g in enumerate(kin.leg_geometry(params, pose)):
        c1, c2, d2 = params.slider_com[..., i], params.rod_com_along[..., i], params.rod_com_across[..., i]
        a2x, a2y = g.a1x + g.l1 * g.ux, g.a1y + g.l1 * g.uy
        legs.append(
            (
                g.a1x + c1 * g.ux,
                g.a1y + c1 * g.uy,
                a2x + c2 * g.ex - d2 * g.ey,  # A2 + c2 e + d2 e_perp, e_perp = (-e_y, e_x)
                a2y + c2 * g.ey + d2 * g.ex,
                jnp.arctan2(g.ey, g.ex),
                g.lam,
            )
        )
    return _Positions(*(kin.stack_legs(v) for v in zip(*legs, strict=True)))


class BodyStates(NamedTuple):
    """Positions, velocities and accelerations of the moving bodies (legs last)."""

    pos: _Positions
    vel: _Positions
    acc: _Positions


def _states_along(position, motion: PlatformMotion):
    """Value, rate and acceleration of ``position(pose)`` along the motion: nested ``jax.jvp``
    along ``pose(t) = p + v t + a t^2 / 2`` at ``t = 0``."""
    p, v, a = motion

    def along(t):
        return position(p + v * t + 0.5 * a * t * t)

    def with_rate(t):
        return jax.jvp(along, (t,), (jnp.ones_like(t),))

    t0 = jnp.zeros((), p.dtype)
    (pos, vel), (_, acc) = jax.jvp(with_rate, (t0,), (jnp.ones_like(t0),))
    return pos, vel, acc


def body_states(params: RobotParams, motion: PlatformMotion) -> BodyStates:
    """Body states by forward-mode differentiation of the positions along the motion."""
    return BodyStates(*_states_along(lambda pose: _positions(params, pose), motion))


def _platform_com(params: RobotParams, pose):
    """The platform's centre of mass ``C = G + R(phi) platform_com``, as ``(Cx, Cy)``."""
    cx, cy = params.platform_com[..., 0], params.platform_com[..., 1]
    c, s = jnp.cos(pose[..., 2]), jnp.sin(pose[..., 2])
    return pose[..., 0] + c * cx - s * cy, pose[..., 1] + s * cx + c * cy


def platform_com_states(params: RobotParams, motion: PlatformMotion):
    """Position, velocity and acceleration of the platform's centre of mass, each ``(Cx, Cy)``,
    by forward-mode differentiation of its position along the motion (as :func:`body_states`)."""
    return _states_along(lambda pose: _platform_com(params, pose), motion)


def newton_euler_loads(params: RobotParams, motion: PlatformMotion, wrench, valid=None):
    """All 21 joint loads by the Newton-Euler equations of each body, one linear solve per pose.

    Unknowns per leg i (columns ``7 i + k``): f10, f10y, m10, f21 (x0, y0), f32 (x0, y0); the
    conventions of docs/conventions.md (Loads). Returns a ``JointLoads`` with zero flags. Where ``valid``
    (``(...)`` bool) is False the matrix is replaced by the identity and the right-hand side by
    zero before the solve (zero loads), so that a singular matrix at a flagged pose puts no inf or
    NaN into the loads' derivatives (the double-``where`` pattern).
    """
    st = body_states(params, motion)
    pose, acc = motion.pose, motion.acc
    com, _, com_acc = platform_com_states(params, motion)
    geo = kin.leg_geometry(params, pose)
    ux, uy, ex, ey, sx, sy, l1, l2 = (
        kin.stack_legs([getattr(g, f) for g in geo]) for f in ("ux", "uy", "ex", "ey", "sx", "sy", "l1", "l2")
    )
    gx, gy = params.gravity[..., 0:1], params.gravity[..., 1:2]
    m1, m2, c1, c2 = params.slider_mass, params.rod_mass, params.slider_com, params.rod_com_along
    d2, j2 = params.rod_com_across, params.rod_inertia
    m3, j3 = params.platform_mass, params.platform_inertia
    batch = jnp.broadcast_shapes(ux.shape, pose.shape, wrench.shape)[:-1]
    dtype = ux.dtype
    a, rhs = {}, {}  # the non-zero entries: of the matrix by (row, column), of the right side by row

    def leg(x, i):
        return jnp.broadcast_to(x, batch + (3,))[..., i]

    for i in range(3):
        c, r = 7 * i, 6 * i  # columns: f10 f10y m10 f21x f21y f32x f32y
        u = (leg(ux, i), leg(uy, i))
        e = (leg(ex, i), leg(ey, i))
        # slider: f10 u + f10y n - f21 = m1 (a_c1 - g)
        sx1 = leg(m1, i) * (leg(st.acc.c1x, i) - gx[..., 0])
        sy1 = leg(m1, i) * (leg(st.acc.c1y, i) - gy[..., 0])
        for k, (col_f10, col_f10y) in enumerate(((u[0], -u[1]), (u[1], u[0]))):
            a[r + k, c + 0], a[r + k, c + 1], a[r + k, c + 3 + k] = col_f10, col_f10y, -1.0
        rhs[r + 0], rhs[r + 1] = sx1, sy1
        # slider moment about A1 (no rotation): m10 - l1 u x f21 = c1 u x m1 (a_c1 - g)
        li = leg(l1, i)
        a[r + 2, c + 2], a[r + 2, c + 3], a[r + 2, c + 4] = 1.0, li * u[1], -li * u[0]
        rhs[r + 2] = leg(c1, i) * (u[0] * sy1 - u[1] * sx1)
        # rod: f21 - f32 = m2 (a_c2 - g)
        a[r + 3, c + 3], a[r + 3, c + 5], a[r + 4, c + 4], a[r + 4, c + 6] = 1.0, -1.0, 1.0, -1.0
        rhs[r + 3] = leg(m2, i) * (leg(st.acc.c2x, i) - gx[..., 0])
        rhs[r + 4] = leg(m2, i) * (leg(st.acc.c2y, i) - gy[..., 0])
        # rod moment about its centre C2 = A2 + c2 e + d2 e_perp: (A2 - C2) x f21 - (A3 - C2) x f32
        # = J2 theta'', with A2 - C2 = -(c2 e + d2 e_perp) and A3 - C2 = (l2 - c2) e - d2 e_perp
        ci, lo, di = leg(c2, i), leg(l2, i) - leg(c2, i), leg(d2, i)
        a[r + 5, c + 3], a[r + 5, c + 4] = ci * e[1] + di * e[0], -(ci * e[0] - di * e[1])
        a[r + 5, c + 5], a[r + 5, c + 6] = lo * e[1] - di * e[0], -(lo * e[0] + di * e[1])
        rhs[r + 5] = leg(j2, i) * leg(st.acc.theta, i)
        # platform, moments about G (C: centre of mass, G + R(phi) platform_com):
        # sum f32 = m3 (a_C - g) - F_ext ; sum sigma x f32 = J3 phi'' + (C - G) x m3 (a_C - g) - M_ext
        a[18, c + 5], a[19, c + 6], a[20, c + 5], a[20, c + 6] = 1.0, 1.0, -leg(sy, i), leg(sx, i)
    f3x, f3y = m3 * (com_acc[0] - gx[..., 0]), m3 * (com_acc[1] - gy[..., 0])
    arm_x, arm_y = com[0] - pose[..., 0], com[1] - pose[..., 1]
    rhs[18], rhs[19] = f3x - wrench[..., 0], f3y - wrench[..., 1]
    rhs[20] = j3 * acc[..., 2] + arm_x * f3y - arm_y * f3x - wrench[..., 2]

    # the matrix as one stack of its entries rather than sixty scatters into it: the gradient of
    # the loads then compiles a fifth faster (11.7 -> 9.4 s, 301 poses); the same entries, loads
    # equal to rounding (2e-15)
    def full(v):
        return jnp.broadcast_to(jnp.asarray(v, dtype), batch)

    zero = jnp.zeros(batch, dtype)
    A = jnp.stack([jnp.stack([full(a.get((i, j), zero)) for j in range(21)], -1) for i in range(21)], -2)
    b = jnp.stack([full(rhs[i]) for i in range(21)], -1)
    if valid is not None:
        ok = jnp.broadcast_to(valid, batch)
        A = jnp.where(ok[..., None, None], A, jnp.eye(21, dtype=dtype))
        b = jnp.where(ok[..., None], b, 0)
    x = jnp.linalg.solve(A, b[..., None])[..., 0].reshape(batch + (3, 7))
    return JointLoads(
        actuator=x[..., 0],
        guide_normal=x[..., 1],
        guide_moment=x[..., 2],
        slider_rod=x[..., 3:5],
        rod_platform=x[..., 5:7],
        flags=jnp.zeros(batch + (3,), jnp.int32),
    )


@entry(
    params=kin.check_params,
    pose=functools.partial(kin.check_vector3, "pose"),
    vel=functools.partial(kin.check_vector3, "vel"),
)
def mechanical_energy(params: RobotParams, pose, vel):
    """Kinetic plus potential energy of all bodies (``V = -sum m g . c``), ``(...)``; NaN where
    a leg is out of reach. The platform's terms are those of its centre of mass ``C = G + R(phi)
    platform_com`` (``J3`` about C)."""
    pose, vel = kin.check_vector3("pose", pose), kin.check_vector3("vel", vel)
    ok = jnp.all(kin.stack_legs([g.reachable for g in kin.leg_geometry(params, pose)]), axis=-1)
    motion = PlatformMotion(pose, vel, jnp.zeros_like(pose))
    st = body_states(params, motion)
    gx, gy = params.gravity[..., 0:1], params.gravity[..., 1:2]
    p, v = st.pos, st.vel
    m1, m2, j2 = params.slider_mass, params.rod_mass, params.rod_inertia
    m3, j3 = params.platform_mass, params.platform_inertia
    legs = (
        0.5 * m1 * (v.c1x**2 + v.c1y**2)
        + 0.5 * m2 * (v.c2x**2 + v.c2y**2)
        + 0.5 * j2 * v.theta**2
        - m1 * (gx * p.c1x + gy * p.c1y)
        - m2 * (gx * p.c2x + gy * p.c2y)
    )
    com, com_vel, _ = platform_com_states(params, motion)
    platform = (
        0.5 * m3 * (com_vel[0] ** 2 + com_vel[1] ** 2)
        + 0.5 * j3 * vel[..., 2] ** 2
        - m3 * (gx[..., 0] * com[0] + gy[..., 0] * com[1])
    )
    return jnp.where(ok, jnp.sum(legs, axis=-1) + platform, jnp.nan)


@entry(params=kin.check_params, motion=check_platform_motion)
def energy_rate(params: RobotParams, motion: PlatformMotion):
    """``d/dt`` of :func:`mechanical_energy` along the motion (forward-mode AD)."""
    p, v, a = motion
    energy, rate = jax.jvp(lambda q, w: mechanical_energy(params, q, w), (p, v), (v, a))
    return jnp.where(jnp.isnan(energy), jnp.nan, rate)
