"""Inverse dynamics by the principle of virtual work: the paper's eqs. (10)-(17).

Every load of docs/conventions.md, Loads (actuator force ``f10``, guide force ``f10y`` and moment
``m10``, joint forces ``f21`` and ``f32``) is the virtual power, in one virtual motion of set
(8), of the wrenches ``F_k``, ``M_k`` of the recursive relations (10)-(11). The virtual motion of
a load component opens exactly the constraint that component enforces, with unit relative
virtual velocity, keeping every actuator and every other constraint closed; eq. (7) then gives
the virtual velocities of all bodies (the printed braces of (12)-(17) repeat one term loosely;
here each component uses its own motion, docs/conventions.md, Paper corrections).

Sign conventions: ``F_k0 = m_k a_k - m_k g - f_ext`` and ``M_k0`` (about joint ``A_k``; the
platform's is computed about G and moved to ``A3`` of each leg in eq. 11) are the
paper's ``-f_in - f*`` and ``-m_in - m*``; a constraint wrench ``(f, m)`` acting on body k
produces power ``f . v + m omega`` in the opening motion, which equals ``sum_k F_k0 . v_k +
M_k0 omega_k``. The virtual motion for ``f10y`` slides slider i along ``n_i``; for ``m10`` it
turns slider i about ``A1_i``; for ``f21`` it separates the rod from the slider at ``A2_i`` along
the base axes ``(u_i, n_i)``; for ``f32`` it separates the platform from the rod at ``A3_i``
along ``(e_i, e_i^perp)``.

Derivatives: the loads solve the Newton-Euler balance ``B(q) lam = w`` of every body, and eqs.
(11)-(17) apply ``V = B^-1`` to the wrenches. ``jax.jvp`` and ``jax.grad`` differentiate that
balance at fixed loads and apply ``V`` to the result (implicit function theorem; a
``jax.custom_jvp``), so reverse mode runs one adjoint virtual motion per pose instead of
differentiating the formulas through ``J_p^-1``. Forward mode and higher orders work as usual.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

from . import kinematics as kin
from .arguments import check_platform_motion, check_wrench, wrench_or_zeros
from .compiled import entry
from .friction import add_guide_friction, check_friction
from .leg import Leg
from .model import RobotParams, broadcast_params
from .motion import PlatformMotion
from .newton_euler import newton_euler_loads
from .planar import cross, dot, keep_where
from .prr import PRR
from .results import JointLoads, PaperLoads

__all__ = [
    "JointLoads",
    "PaperLoads",
    "BodyWrenches",
    "body_wrenches",
    "inverse_dynamics",
    "inverse_dynamics_with_diagnostics",
    "paper_components",
    "METHODS",
]

METHODS = ("virtual_work", "newton_euler")


class BodyWrenches(NamedTuple):
    """Eq. (10)'s ``F_k0``, ``M_k0`` of slider (about A1), rod (about A2), platform (about G, with
    its centre of mass at ``G + R(phi) platform_com``); NaN for the legs out of reach."""

    slider_fx: jax.Array
    slider_fy: jax.Array
    slider_m: jax.Array
    rod_fx: jax.Array
    rod_fy: jax.Array
    rod_m: jax.Array
    platform_fx: jax.Array
    platform_fy: jax.Array
    platform_m: jax.Array


def _check_method(method):
    if method not in METHODS:
        raise ValueError(f"inverse_dynamics: unknown method {method!r}; expected one of {METHODS}")
    return method


#: The eager checks of the public routines; their non-array options are static under ``jit``.
_LOADS_CHECKS = dict(params=kin.check_params, motion=check_platform_motion, wrench=check_wrench)
_LOADS_OPTIONS = ("method", "serial_tol", "parallel_tol")


def _leg_wrenches(params: RobotParams, geo: kin.Geometry, motion: PlatformMotion):
    """Eq. (10)'s ``F_k0``, ``M_k0`` of each leg's bodies, by the leg type (``params.leg``)."""
    return params.leg.body_wrenches(params, geo, motion.vel, motion.acc)


def _platform_com_offset(params: RobotParams, phi):
    """``c = R(phi) platform_com``: the platform's centre of mass from G, base components."""
    cx, cy = params.platform_com[..., 0], params.platform_com[..., 1]
    cos, sin = jnp.cos(phi), jnp.sin(phi)
    return cos * cx - sin * cy, sin * cx + cos * cy


def _platform_wrench(params: RobotParams, motion: PlatformMotion, wrench):
    """Eq. (10) for the platform, about G; the external wrench acts at G.

    With the centre of mass at ``C = G + c``, ``c = R(phi) platform_com``: ``a_C = a_G + phi'' k x
    c - phi'^2 c``, ``F = m3 (a_C - g) - f_ext`` and ``M_G = J3 phi'' + c x m3 (a_C - g) - m_ext``
    (``J3`` about C). With ``platform_com = 0`` this is the paper's ``m3 (a_G - g)``, ``J3 phi''``.
    """
    acc = motion.acc
    m3, j3 = params.platform_mass, params.platform_inertia
    cx, cy = _platform_com_offset(params, motion.pose[..., 2])
    w, wd = motion.vel[..., 2], motion.acc[..., 2]
    ix = m3 * (acc[..., 0] - wd * cy - w * w * cx - params.gravity[..., 0])
    iy = m3 * (acc[..., 1] + wd * cx - w * w * cy - params.gravity[..., 1])
    return ix - wrench[..., 0], iy - wrench[..., 1], j3 * wd + cross(cx, cy, ix, iy) - wrench[..., 2]


@entry(**_LOADS_CHECKS)
def body_wrenches(params: RobotParams, motion: PlatformMotion, wrench=None) -> BodyWrenches:
    """Eq. (10)'s ``F_k0 = -f_in - f*``, ``M_k0 = -m_in - m*`` of every body (world components)."""
    params = kin.check_params(params)
    motion = check_platform_motion(motion)
    geo = kin.leg_geometry(params, motion.pose)
    legs = kin.mask_unreachable(geo, _leg_wrenches(params, geo, motion))
    return BodyWrenches(*legs, *_platform_wrench(params, motion, wrench_or_zeros(wrench, motion.pose)))


def _virtual_work_loads(leg: Leg, geo: kin.Geometry, legs, platform, cols, det) -> JointLoads:
    """Eqs. (11)-(17) for every leg j at once (arrays ``(..., 3)``, legs last); ``legs`` are the
    legs' body wrenches, ``platform`` the platform's (``(...)``), ``cols`` the columns of the
    adjugate of ``J_p`` and ``det`` its determinant (eq. 7 by Cramer's rule; ``det`` is 1 at
    flagged poses).

    Each load component of leg j is the virtual power of ``F_k``, ``M_k`` in its virtual motion of
    set (8): ``P = v_A1 . F1 + w10 M1 + s21 . F2 + s32 . F3 + w21 M2 + w32 M3 + sum_{i != j}
    w21^i M2^i``, where the opening gives vertex A3 of leg j the velocity ``b`` with rod j frozen
    (``b = u, n, l1 n, u, n, e, e_perp`` for f10, f10y, m10, f21x, f21y, f32x, f32y), the
    slider the twist ``(v_A1, w10)`` about A1, and the joints the relative translations ``s21``,
    ``s32``. By eq. (7) every rate is linear in ``b``, so the rotation terms (the paper's braces)
    sum to ``b . W_j`` with one vector ``W_j`` per leg:

    ``f10 = u . (W + F1)``, ``f10y = n . (W + F1)`` (12), ``m10 = l1 n . W + M1 - M2`` (13),
    ``f21 = W + F2`` (14, 15) and ``f32 = W + F3`` (16, 17), in base components.
    """
    p3x, p3y, p3m = (p[..., None] for p in platform)
    g = geo
    # Eq. (11): recursion along each leg, with the platform in its chain (world components).
    M3 = p3m - cross(g.sx, g.sy, p3x, p3y)  # platform, about A3
    F2x, F2y = legs.rod_fx + p3x, legs.rod_fy + p3y  # rod + platform, about A2
    M2 = legs.rod_m + M3 + g.l2 * cross(g.ex, g.ey, p3x, p3y)
    # Eq. (7) per unit e_j . b: platform twist = column j of J_p^-1 = cols[j] / det; rod i turns
    # at omega_i = e_i_perp . (vG + w3 k x sigma_i) / l2_i about its still A2 (i != j): for leg j
    # (the last axis), rod i = j + k is the leg array moved by k (kin.next_legs).
    kx, ky, kw = cols

    def rod_rate(ex, ey, sx, sy, l2):
        return (-ey * kx + ex * ky + dot(ex, ey, sx, sy) * kw) / l2

    own = (g.ex, g.ey, g.sx, g.sy, g.l2)
    others = sum(rod_rate(*kin.next_legs(own, k)) * kin.next_legs((legs.rod_m,), k)[0] for k in (1, 2))
    # rod j turns at h omega_j - (e x b) / l2 and the platform at h kw, with h = e . b: the
    # rotation terms w21 M2 + w32 M3 + sum w21^i M2^i equal alpha (e . b) - beta (e x b), with
    # omega and kw taken per unit det here. The terms in cols are summed first and divided by det
    # once (alpha): XLA does not duplicate a division into its consumers, so it ends a stage that
    # XLA:CPU would otherwise recompute in each output kernel (benchmarks/NOTES.md).
    alpha = (rod_rate(*own) * (M2 - M3) + kw * M3 + others) / det
    beta = (M2 - M3) / g.l2
    wx, wy = alpha * g.ex + beta * g.ey, alpha * g.ey - beta * g.ex
    f10, f10y, m10, f21x, f21y, f32x, f32y = leg.loads(g, legs, (F2x, F2y, M2), (wx, wy), (p3x, p3y))
    return JointLoads(
        actuator=f10,
        guide_normal=f10y,
        guide_moment=m10,
        slider_rod=jnp.stack([f21x, f21y], -1),
        rod_platform=jnp.stack([f32x, f32y], -1),
        flags=None,
    )


def balance_residual(params: RobotParams, motion: PlatformMotion, wrench, loads: JointLoads):
    """Eq. (10)'s ``F_k0``, ``M_k0`` minus the resultant of the joint loads ``loads`` on each body,
    in the representation of :func:`_virtual_work_loads`'s wrench arguments (the legs' bodies,
    ``(..., 3)``: slider about A1, rod about A2; the platform about G, ``(...)``): zero at the
    solution (the Newton-Euler balance ``B lam = w``).

    The force of the rod on the slider is ``-f21`` at ``A2 = A1 + l1 u``, that of the platform on
    the rod ``-f32`` at ``A3 = A2 + l2 e``; the guide acts by ``f10 u + f10y n`` and ``m10`` at A1.
    """
    geo = kin.leg_geometry(params, motion.pose)
    p3x, p3y, p3m = _platform_wrench(params, motion, wrench)
    legs, (f32x, f32y) = params.leg.residual(geo, _leg_wrenches(params, geo, motion), loads)
    moment = cross(geo.sx, geo.sy, f32x, f32y)
    return legs, (p3x - jnp.sum(f32x, -1), p3y - jnp.sum(f32y, -1), p3m - jnp.sum(moment, -1))


def _solve_virtual_work(params: RobotParams, motion: PlatformMotion, wrench, valid):
    geo = kin.leg_geometry(params, motion.pose)
    cols, det = kin.platform_adjugate(geo)
    det = keep_where(valid[..., None], det)  # flagged poses: no huge values, finite derivatives
    legs = _leg_wrenches(params, geo, motion)
    platform = _platform_wrench(params, motion, wrench)
    return geo, cols, det, _virtual_work_loads(params.leg, geo, legs, platform, cols, det)


@jax.custom_jvp
def _virtual_work(params: RobotParams, motion: PlatformMotion, wrench, valid) -> JointLoads:
    """Eqs. (10)-(17): the loads ``lam = V w`` (``V = B^-1``, the virtual motions of set 8)."""
    return _solve_virtual_work(params, motion, wrench, valid)[3]


@_virtual_work.defjvp
def _virtual_work_jvp(primals, tangents):
    """Implicit derivative of ``B(q) lam = w``: ``lam' = V r'``, with ``r'`` the derivative of
    :func:`balance_residual` at fixed ``lam``. ``V`` is linear, so reverse mode transposes it to
    the adjoint virtual motion ``V^T lam_bar`` instead of differentiating eqs. (11)-(17) through
    ``J_p^-1`` (gradient of ``sum(f10**2)`` on 16 384 poses: 7.3-8.2 ms against 10.3-11.3 ms)."""
    params, motion, wrench, valid = primals
    geo, cols, det, loads = _solve_virtual_work(params, motion, wrench, valid)
    # where the loads overflowed (flagged FLAG_OVERFLOW by the caller) the derivative is taken at
    # zero loads, velocity, acceleration and wrench instead, so that no inf or NaN reaches it
    fits = _finite_loads(loads)
    safe = _keep_finite(fits, loads)
    motion = PlatformMotion(motion.pose, *(jnp.where(fits[..., None], a, 0) for a in motion[1:]))
    wrench = jnp.where(fits[..., None], wrench, 0)
    _, (legs_dot, platform_dot) = jax.jvp(
        lambda p, m, w: balance_residual(p, m, w, safe), (params, motion, wrench), tangents[:3]
    )
    return loads, _keep_finite(fits, _virtual_work_loads(params.leg, geo, legs_dot, platform_dot, cols, det))


def _finite_loads(loads: JointLoads) -> jax.Array:
    """``(...)`` bool: every one of the 21 loads of the pose is finite."""
    ok = [jnp.all(jnp.isfinite(x), axis=-1) for x in loads[:3]]
    ok += [jnp.all(jnp.isfinite(x), axis=(-2, -1)) for x in loads[3:5]]
    return ok[0] & ok[1] & ok[2] & ok[3] & ok[4]


def _keep_finite(fits, loads: JointLoads) -> JointLoads:
    """``loads`` where ``fits``, zero elsewhere (the flags are kept)."""
    return loads._replace(
        **{
            k: jnp.where(fits.reshape(fits.shape + (1,) * (x.ndim - fits.ndim)), x, 0)
            for k, x in zip(loads._fields[:5], loads[:5], strict=True)
        }
    )


def _newton_euler(params: RobotParams, motion: PlatformMotion, wrench, valid):
    """The Newton-Euler loads and where they are finite, by the safe-solve pattern: a first solve
    without derivatives finds the poses whose loads overflow; the solve that is differentiated
    gets, at those and at the flagged poses, zero velocity, acceleration and wrench and the
    identity for its 21x21 matrix (:func:`~prr3jax.core.newton_euler.newton_euler_loads`' ``valid``),
    so that its derivative stays finite there."""
    trial = newton_euler_loads(*jax.lax.stop_gradient((params, motion, wrench)), valid=valid)
    fits = _finite_loads(trial)
    ok = valid & fits
    motion = PlatformMotion(motion.pose, *(jnp.where(ok[..., None], a, 0) for a in motion[1:]))
    return newton_euler_loads(params, motion, jnp.where(ok[..., None], wrench, 0), valid=ok), fits


def _mask(loads: JointLoads) -> JointLoads:
    ok = loads.valid
    return JointLoads(
        *(jnp.where(ok.reshape(ok.shape + (1,) * (x.ndim - ok.ndim)), x, jnp.nan) for x in loads[:5]),
        loads.flags,
    )


@entry(static_argnames=_LOADS_OPTIONS, method=_check_method, friction=check_friction, **_LOADS_CHECKS)
def inverse_dynamics(
    params: RobotParams,
    motion: PlatformMotion,
    *,
    wrench=None,
    method: str = "virtual_work",
    serial_tol: float | None = kin.SERIAL_TOL,
    parallel_tol: float | None = kin.PARALLEL_TOL,
    friction=None,
) -> JointLoads:
    """Actuator forces and all joint forces and moments for a platform motion.

    ``method="virtual_work"`` (default) is the paper's eqs. (10)-(17); ``"newton_euler"`` solves
    the 21 per-body balance equations instead (independent check). ``wrench`` is an external
    ``(Fx, Fy, Mz about G)`` on the platform, ``(..., 3)``. Poses out of reach or closer to a
    singularity than the tolerances give NaN loads and non-zero ``flags``; so do poses whose loads
    overflow (``FLAG_OVERFLOW``; their derivatives are zero, never NaN). The tolerances default
    (None) to :func:`~prr3jax.default_tolerances` of the dtype: ``serial_tol = 64 sqrt(eps)`` on
    ``u.e``, ``parallel_tol = sqrt(eps)`` on the parallel margin, below which the loads are
    rounding noise. The result's dtype is the promotion of the params' and the motion's (cast both
    to float32 for a float32 run).
    ``friction`` (a :class:`~prr3jax.Friction`) adds guide friction to the actuator forces, from
    the guide's contact forces (:mod:`prr3jax.core.friction`); no other load changes.
    An eager call runs a compiled program: the first call of each shape compiles (about 1-2 s
    on a CPU), later ones reuse it (``prr3jax.core.compiled``).
    """
    return inverse_dynamics_with_diagnostics(
        params,
        motion,
        wrench=wrench,
        method=method,
        serial_tol=serial_tol,
        parallel_tol=parallel_tol,
        friction=friction,
    )[0]


@entry(static_argnames=_LOADS_OPTIONS, method=_check_method, friction=check_friction, **_LOADS_CHECKS)
def inverse_dynamics_with_diagnostics(
    params: RobotParams,
    motion: PlatformMotion,
    *,
    wrench=None,
    method: str = "virtual_work",
    serial_tol: float | None = kin.SERIAL_TOL,
    parallel_tol: float | None = kin.PARALLEL_TOL,
    friction=None,
) -> tuple[JointLoads, kin.Diagnostics]:
    """:func:`inverse_dynamics` and :func:`~prr3jax.core.kinematics.diagnostics` of the poses from one
    geometry: calling both separately computes the geometry twice (half the speed of a load map).
    A non-finite pose gets the diagnostics of the zero pose; the diagnostics' ``flags`` are those
    of the loads (with ``FLAG_NONFINITE`` and ``FLAG_OVERFLOW``)."""
    params = kin.check_params(params)
    motion = check_platform_motion(motion)
    wrench = wrench_or_zeros(wrench, motion.pose)
    friction = check_friction(friction)
    if method not in METHODS:
        raise ValueError(f"inverse_dynamics: unknown method {method!r}; expected one of {METHODS}")
    if method == "newton_euler" and params.leg != PRR:
        raise ValueError(
            f"inverse_dynamics: method='newton_euler' is the independent check of the PRR leg; "
            f"params.leg is {params.leg!r}, whose loads only method='virtual_work' computes"
        )
    # non-finite inputs are flagged, and replaced by zeros so that no NaN reaches a gradient; the
    # pose is masked by its own finiteness only, so the geometry does not depend on vel, acc or
    # the wrench (one geometry for many accelerations under vmap, as in dynamic_envelope)
    finite = jnp.all(jnp.isfinite(jnp.concatenate(jnp.broadcast_arrays(*motion, wrench), -1)), -1)
    pose = jnp.where(jnp.all(jnp.isfinite(motion.pose), -1, keepdims=True), motion.pose, 0)
    motion = PlatformMotion(pose, *(jnp.where(finite[..., None], a, 0) for a in motion[1:]))
    wrench = jnp.where(finite[..., None], wrench, 0)
    params = broadcast_params(params, jnp.broadcast_shapes(finite.shape, jnp.shape(params.base_radius)))
    geo = kin.leg_geometry(params, motion.pose)
    diag = kin.geometry_diagnostics(params, geo, kin.platform_adjugate(geo)[1], serial_tol, parallel_tol)
    flags = diag.flags | jnp.where(finite, 0, kin.FLAG_NONFINITE)[..., None]
    valid = jnp.all(flags == 0, axis=-1)
    if method == "newton_euler":
        loads, fits = _newton_euler(params, motion, wrench, valid)
    else:
        loads = _virtual_work(params, motion, wrench, valid)
        fits = _finite_loads(loads)
    if friction is not None:
        v10 = params.leg.rates(geo, motion.vel).v10
        loads = add_guide_friction(params, loads, v10, friction)
    # finite inputs, non-finite loads: an overflow (e.g. the v^2 terms of eqs. 9-10 for huge rates)
    flags = flags | jnp.where(valid & ~fits, kin.FLAG_OVERFLOW, 0)[..., None]
    return _mask(loads._replace(flags=flags)), diag._replace(flags=flags)


@entry(params=kin.check_params, pose=functools.partial(kin.check_vector3, "pose"))
def paper_components(params: RobotParams, pose, loads: JointLoads) -> PaperLoads:
    """The paper's local-frame components (Figs. 2-13): ``f21`` along ``(u, n)`` of frame T1,
    ``f32`` along the rod and its left normal (frame T2)."""
    geo = kin.leg_geometry(kin.check_params(params), pose)
    kin.check_batch_shapes("loads", jnp.shape(loads.actuator)[:-1], "pose", jnp.shape(pose)[:-1])
    f21x, f21y = loads.slider_rod[..., 0], loads.slider_rod[..., 1]
    f32x, f32y = loads.rod_platform[..., 0], loads.rod_platform[..., 1]
    return PaperLoads(
        f10=loads.actuator,
        f10y=loads.guide_normal,
        m10=loads.guide_moment,
        f21x=dot(geo.ux, geo.uy, f21x, f21y),
        f21y=cross(geo.ux, geo.uy, f21x, f21y),
        f32x=dot(geo.ex, geo.ey, f32x, f32y),
        f32y=cross(geo.ex, geo.ey, f32x, f32y),
    )
