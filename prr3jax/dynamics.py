"""Inverse dynamics by the principle of virtual work: the paper's eqs. (10)-(17).

Every load of DESIGN.md section 1 (actuator force ``f10``, guide force ``f10y`` and moment
``m10``, joint forces ``f21`` and ``f32``) is the virtual power, in one virtual motion of set
(8), of the wrenches ``F_k``, ``M_k`` of the recursive relations (10)-(11). The virtual motion of
a load component opens exactly the constraint that component enforces, with unit relative
virtual velocity, keeping every actuator and every other constraint closed; eq. (7) then gives
the virtual velocities of all bodies (the printed braces of (12)-(17) repeat one term loosely;
here each component uses its own motion, DESIGN.md section 3).

Sign conventions: ``F_k0 = m_k a_k - m_k g - f_ext`` and ``M_k0`` (about joint ``A_k``) are the
paper's ``-f_in - f*`` and ``-m_in - m*``; a constraint wrench ``(f, m)`` acting on body k
produces power ``f . v + m omega`` in the opening motion, which equals ``sum_k F_k0 . v_k +
M_k0 omega_k``. The virtual motion for ``f10y`` slides slider i along ``n_i``; for ``m10`` it
turns slider i about ``A1_i``; for ``f21`` it separates the rod from the slider at ``A2_i`` along
the base axes ``(u_i, n_i)``; for ``f32`` it separates the platform from the rod at ``A3_i``
along ``(e_i, e_i^perp)``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from . import kinematics as kin
from .model import RobotParams
from .motion import PlatformMotion

__all__ = [
    "JointLoads",
    "PaperLoads",
    "BodyWrenches",
    "body_wrenches",
    "inverse_dynamics",
    "paper_components",
    "METHODS",
]

METHODS = ("virtual_work", "newton_euler")


class JointLoads(NamedTuple):
    """Actuator force and every joint reaction of each leg (world components, N and N m).

    ``actuator`` (..., 3): force of the actuator on the slider along ``u_i`` (paper ``f10``);
    ``guide_normal`` (..., 3): force of the guide on the slider along ``n_i`` (``f10y``);
    ``guide_moment`` (..., 3): moment of the guide on the slider about ``A1_i`` (``m10``);
    ``slider_rod`` (..., 3, 2): force of the slider on the rod at ``A2_i``, (x0, y0);
    ``rod_platform`` (..., 3, 2): force of the rod on the platform at ``A3_i``, (x0, y0);
    ``flags`` (..., 3) int32: 0 where the pose is fine, else ``kinematics.FLAG_*`` bits (the
    loads of a flagged pose are NaN).
    """

    actuator: jax.Array
    guide_normal: jax.Array
    guide_moment: jax.Array
    slider_rod: jax.Array
    rod_platform: jax.Array
    flags: jax.Array

    @property
    def valid(self) -> jax.Array:
        """``(...)`` bool: the pose is reachable and away from singularities."""
        return jnp.all(self.flags == 0, axis=-1)


class PaperLoads(NamedTuple):
    """The paper's components, each ``(..., 3)``: ``f21`` in the slider frame T1 ``(u, n)``,
    ``f32`` in the rod frame T2 (along the rod ``e`` and its left normal)."""

    f10: jax.Array
    f10y: jax.Array
    m10: jax.Array
    f21x: jax.Array
    f21y: jax.Array
    f32x: jax.Array
    f32y: jax.Array


class BodyWrenches(NamedTuple):
    """Eq. (10)'s ``F_k0``, ``M_k0`` of slider (about A1), rod (about A2), platform (about G)."""

    slider_fx: jax.Array
    slider_fy: jax.Array
    slider_m: jax.Array
    rod_fx: jax.Array
    rod_fy: jax.Array
    rod_m: jax.Array
    platform_fx: jax.Array
    platform_fy: jax.Array
    platform_m: jax.Array


def _check_wrench(wrench, like):
    if wrench is None:
        return jnp.zeros((3,), like.dtype)
    wrench = jnp.asarray(wrench)
    if not (jnp.issubdtype(wrench.dtype, jnp.floating) or jnp.issubdtype(wrench.dtype, jnp.integer)):
        raise TypeError(f"wrench: expected real floats (Fx, Fy, Mz), got dtype {wrench.dtype}")
    if wrench.ndim == 0 or wrench.shape[-1] != 3:
        raise ValueError(f"wrench: expected shape (..., 3) = (Fx, Fy, Mz about G), got {wrench.shape}")
    return wrench.astype(like.dtype)


def _check_motion(motion) -> PlatformMotion:
    if not isinstance(motion, tuple) or len(motion) != 3:
        raise TypeError(
            f"motion: expected prr3jax.PlatformMotion(pose, vel, acc), got {type(motion).__name__}"
        )
    pose, vel, acc = (
        kin.check_vector3(n, v)
        for n, v in zip(("motion.pose", "motion.vel", "motion.acc"), motion, strict=True)
    )
    if not (pose.shape == vel.shape == acc.shape):
        raise ValueError(
            f"motion: pose, vel and acc must have the same shape, got {pose.shape}, {vel.shape}, {acc.shape}"
        )
    dtype = jnp.result_type(pose, vel, acc)
    return PlatformMotion(pose.astype(dtype), vel.astype(dtype), acc.astype(dtype))


def _body_wrenches(params: RobotParams, geo: kin.Geometry, motion: PlatformMotion, wrench) -> BodyWrenches:
    vel, acc = motion.vel, motion.acc
    rates = kin._relative_velocities(geo, vel)
    accs = kin._relative_accelerations(geo, vel, acc, rates)
    gx, gy = params.gravity[..., 0:1], params.gravity[..., 1:2]
    # slider: translation gamma10 along u; centre of mass c1 u from A1
    m1, c1 = params.slider_mass, params.slider_com
    f1x = m1 * (accs.gamma10 * geo.ux - gx)
    f1y = m1 * (accs.gamma10 * geo.uy - gy)
    m1a = c1 * kin._cross(geo.ux, geo.uy, f1x, f1y)
    # rod: rotation omega21, eps21 (the slider does not turn); centre of mass c2 e from A2
    m2, c2, j2 = params.rod_mass, params.rod_com, params.rod_inertia
    w2, e2 = rates.omega21, accs.eps21
    acx = accs.gamma10 * geo.ux + c2 * (-e2 * geo.ey - w2 * w2 * geo.ex)
    acy = accs.gamma10 * geo.uy + c2 * (e2 * geo.ex - w2 * w2 * geo.ey)
    f2x, f2y = m2 * (acx - gx), m2 * (acy - gy)
    m2a = j2 * e2 + c2 * kin._cross(geo.ex, geo.ey, f2x, f2y)
    # platform: centre of mass at G; external wrench (Fx, Fy, Mz about G) applied
    m3, j3 = params.platform_mass[..., None], params.platform_inertia[..., None]
    f3x = m3 * (acc[..., 0:1] - gx) - wrench[..., 0:1]
    f3y = m3 * (acc[..., 1:2] - gy) - wrench[..., 1:2]
    m3g = j3 * acc[..., 2:3] - wrench[..., 2:3]
    return BodyWrenches(f1x, f1y, m1a, f2x, f2y, m2a, f3x, f3y, m3g)


def body_wrenches(params: RobotParams, motion: PlatformMotion, wrench=None) -> BodyWrenches:
    """Eq. (10)'s ``F_k0 = -f_in - f*``, ``M_k0 = -m_in - m*`` of every body (world components)."""
    params = kin.check_params(params)
    motion = _check_motion(motion)
    geo = kin.leg_geometry(params, motion.pose)
    return _body_wrenches(params, geo, motion, _check_wrench(wrench, motion.pose))


def _virtual_work_loads(params: RobotParams, geo: kin.Geometry, w: BodyWrenches):
    ux, uy, ex, ey = geo.ux, geo.uy, geo.ex, geo.ey
    nx, ny = -uy, ux  # n = u^perp
    px, py = -ey, ex  # e^perp
    # Eq. (11): recursion along each leg with the platform in that leg's chain (world frame).
    F3x, F3y = jnp.broadcast_to(w.platform_fx, ex.shape), jnp.broadcast_to(w.platform_fy, ex.shape)
    M3 = w.platform_m - kin._cross(geo.sx, geo.sy, F3x, F3y)  # platform wrench about A3
    F2x, F2y = w.rod_fx + F3x, w.rod_fy + F3y
    M2 = w.rod_m + M3 + geo.l2 * kin._cross(ex, ey, F3x, F3y)
    F1x, F1y = w.slider_fx + F2x, w.slider_fy + F2y
    M1 = w.slider_m + M2 + geo.l1 * kin._cross(ux, uy, F2x, F2y)
    M2rod = w.rod_m  # the other legs' chains hold the rod only (their sliders stay still)

    # Eq. (7) for a unit value of e_j . b_j in leg j: platform twist (columns of J_p^-1) and the
    # absolute rod rates of every leg i, omega[..., i, j]; the rods of the legs that are not
    # opened turn about their fixed A2.
    kx, ky, kw, _ = kin._platform_inverse(geo)
    es = kin._dot(ex, ey, geo.sx, geo.sy)
    omega = (
        px[..., :, None] * kx[..., None, :]
        + py[..., :, None] * ky[..., None, :]
        + es[..., :, None] * kw[..., None, :]
    ) / geo.l2[..., :, None]
    omega_own = jnp.diagonal(omega, axis1=-2, axis2=-1)
    others = jnp.sum(omega * M2rod[..., :, None], axis=-2) - omega_own * M2rod

    def virtual_power(b, v_a1=(0.0, 0.0), w10=0.0, s21=(0.0, 0.0), s32=(0.0, 0.0)):
        """Eqs. (12)-(17): power of F_k, M_k in the virtual motion opening one joint of leg j.

        ``b`` is the velocity the opening gives A3 of leg j with the rod frozen (eq. 7's
        right-hand contribution); ``v_a1``, ``w10`` the slider's twist about A1; ``s21``,
        ``s32`` the relative translations opened at A2 and A3.
        """
        h = kin._dot(ex, ey, *b)
        w3 = h * kw
        w2 = h * omega_own - kin._dot(px, py, *b) / geo.l2  # omega_2 of the opened leg
        return (
            kin._dot(*v_a1, F1x, F1y)
            + w10 * M1
            + kin._dot(*s21, F2x, F2y)
            + (w2 - w10) * M2  # omega21 M2
            + kin._dot(*s32, F3x, F3y)
            + (w3 - w2) * M3  # omega32 M3
            + h * others  # omega21 M2 of the other two legs
        )

    u, n, e, ep = (ux, uy), (nx, ny), (ex, ey), (px, py)
    return PaperLoads(
        f10=virtual_power(u, v_a1=u),
        f10y=virtual_power(n, v_a1=n),  # eq. (12)
        m10=virtual_power((geo.l1 * nx, geo.l1 * ny), w10=1.0),  # eq. (13)
        f21x=virtual_power(u, s21=u),  # eq. (14)
        f21y=virtual_power(n, s21=n),  # eq. (15)
        f32x=virtual_power(e, s32=e),  # eq. (16)
        f32y=virtual_power(ep, s32=ep),  # eq. (17)
    )


def _to_world(geo: kin.Geometry, p: PaperLoads, flags) -> JointLoads:
    nx, ny = -geo.uy, geo.ux
    px, py = -geo.ey, geo.ex
    slider_rod = jnp.stack([p.f21x * geo.ux + p.f21y * nx, p.f21x * geo.uy + p.f21y * ny], -1)
    rod_platform = jnp.stack([p.f32x * geo.ex + p.f32y * px, p.f32x * geo.ey + p.f32y * py], -1)
    return JointLoads(p.f10, p.f10y, p.m10, slider_rod, rod_platform, flags)


def _mask(loads: JointLoads) -> JointLoads:
    ok = jnp.all(loads.flags == 0, axis=-1)
    return JointLoads(
        *(jnp.where(ok.reshape(ok.shape + (1,) * (x.ndim - ok.ndim)), x, jnp.nan) for x in loads[:5]),
        loads.flags,
    )


def inverse_dynamics(
    params: RobotParams,
    motion: PlatformMotion,
    *,
    wrench=None,
    method: str = "virtual_work",
    serial_tol: float = kin.SERIAL_TOL,
    parallel_tol: float = kin.PARALLEL_TOL,
) -> JointLoads:
    """Actuator forces and all joint forces and moments for a platform motion.

    ``method="virtual_work"`` (default) is the paper's eqs. (10)-(17); ``"newton_euler"`` solves
    the 21 per-body balance equations instead (independent check). ``wrench`` is an external
    ``(Fx, Fy, Mz about G)`` on the platform, ``(..., 3)``. Poses out of reach or closer to a
    singularity than the tolerances give NaN loads and non-zero ``flags``.
    """
    params = kin.check_params(params)
    motion = _check_motion(motion)
    wrench = _check_wrench(wrench, motion.pose)
    if method not in METHODS:
        raise ValueError(f"inverse_dynamics: unknown method {method!r}; expected one of {METHODS}")
    geo = kin.leg_geometry(params, motion.pose)
    flags = kin._diagnostics(params, geo, serial_tol, parallel_tol).flags
    if method == "newton_euler":
        from .newton_euler import newton_euler_loads

        loads = newton_euler_loads(params, motion, wrench)._replace(flags=flags)
    else:
        paper = _virtual_work_loads(params, geo, _body_wrenches(params, geo, motion, wrench))
        loads = _to_world(geo, paper, flags)
    return _mask(loads)


def paper_components(params: RobotParams, pose, loads: JointLoads) -> PaperLoads:
    """The paper's local-frame components (Figs. 2-13): ``f21`` along ``(u, n)`` of frame T1,
    ``f32`` along the rod and its left normal (frame T2)."""
    geo = kin.leg_geometry(kin.check_params(params), pose)
    f21, f32 = loads.slider_rod, loads.rod_platform
    return PaperLoads(
        f10=loads.actuator,
        f10y=loads.guide_normal,
        m10=loads.guide_moment,
        f21x=kin._dot(geo.ux, geo.uy, f21[..., 0], f21[..., 1]),
        f21y=kin._cross(geo.ux, geo.uy, f21[..., 0], f21[..., 1]),
        f32x=kin._dot(geo.ex, geo.ey, f32[..., 0], f32[..., 1]),
        f32y=kin._cross(geo.ex, geo.ey, f32[..., 0], f32[..., 1]),
    )
