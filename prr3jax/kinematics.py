"""Kinematics of the 3-PRR robot: the paper's eqs. (1)-(9).

All routines are pure and elementwise: a pose has shape ``(..., 3)`` = (x, y, phi) and per-leg
results have the legs A, B, C on the last axis, shape ``(..., 3)``. They compose with
``jax.jit``, ``jax.vmap`` and ``jax.grad``; the library never jits internally.

Planar vectors are kept as separate x and y arrays (struct of arrays); world-frame components are
used throughout, so the paper's transformations ``a_{k,k-1}^T`` (eqs. 1-2) are identities on the
world components and appear explicitly only in :func:`rotation_matrices`.

Working mode (DESIGN.md section 1): with ``d = A3 - A0``,
``l1 + lam = d.u - sqrt((d.u)^2 - |d|^2 + l2^2)``, so that ``u . e = sqrt(...)/l2 > 0``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp

from .model import RobotParams

__all__ = [
    "Geometry",
    "LegCoordinates",
    "RelativeRates",
    "RelativeAccelerations",
    "Diagnostics",
    "FLAG_UNREACHABLE",
    "FLAG_SERIAL",
    "FLAG_PARALLEL",
    "describe_flags",
    "leg_geometry",
    "inverse_kinematics",
    "rotation_matrices",
    "relative_velocities",
    "relative_accelerations",
    "platform_jacobian",
    "inverse_jacobian",
    "diagnostics",
    "forward_kinematics",
]

#: Bit flags per leg (combine with ``|``): why the loads of a pose are NaN.
FLAG_UNREACHABLE = 1  # no real root of the inverse kinematics for this leg
FLAG_SERIAL = 2  # rod (nearly) perpendicular to its guide: u . e <= serial_tol
FLAG_PARALLEL = 4  # platform Jacobian (nearly) singular: set on every leg

SERIAL_TOL = 1e-9
PARALLEL_TOL = 1e-9


def describe_flags(flag: int) -> str:
    """Words for one leg's flag value."""
    words = []
    if flag & FLAG_UNREACHABLE:
        words.append("out of reach (no real inverse-kinematics root)")
    if flag & FLAG_SERIAL:
        words.append("serial singularity (rod perpendicular to its guide)")
    if flag & FLAG_PARALLEL:
        words.append("parallel singularity (platform Jacobian singular)")
    return "; ".join(words) if words else "ok"


# -- input checks -------------------------------------------------------------------------------


def check_vector3(name: str, value) -> jax.Array:
    """``value`` as a float array of shape ``(..., 3)``, or a clear error naming ``name``."""
    arr = jnp.asarray(value)
    if not (jnp.issubdtype(arr.dtype, jnp.floating) or jnp.issubdtype(arr.dtype, jnp.integer)):
        raise TypeError(f"{name}: expected a real float array of shape (..., 3), got dtype {arr.dtype}")
    if arr.ndim == 0 or arr.shape[-1] != 3:
        raise ValueError(f"{name}: expected shape (..., 3) = (x, y, phi), got shape {arr.shape}")
    if jnp.issubdtype(arr.dtype, jnp.integer):
        arr = arr.astype(jnp.zeros(()).dtype)
    return arr


def check_params(params) -> RobotParams:
    if not isinstance(params, RobotParams):
        raise TypeError(f"params: expected prr3jax.RobotParams, got {type(params).__name__}")
    return params


# -- small planar helpers -----------------------------------------------------------------------


def _dot(ax, ay, bx, by):
    return ax * bx + ay * by


def _cross(ax, ay, bx, by):
    """z-component of a x b."""
    return ax * by - ay * bx


def _safe(mask, x, fill=1.0):
    """``x`` where ``mask``, else ``fill``: keeps NaN/inf out of values and gradients."""
    return jnp.where(mask, x, fill)


# -- geometry and inverse kinematics (eqs. 4-5) --------------------------------------------------


class Geometry(NamedTuple):
    """Positions and directions of every leg at a pose; each field ``(..., 3)`` (legs last)."""

    ux: jax.Array  # guide direction u
    uy: jax.Array
    ex: jax.Array  # rod direction e (A2 -> A3)
    ey: jax.Array
    sx: jax.Array  # sigma = A3 - G (platform vertex from the centre)
    sy: jax.Array
    a1x: jax.Array  # slider frame origin A1
    a1y: jax.Array
    lam: jax.Array  # actuated displacement lambda_10
    l1: jax.Array
    l2: jax.Array
    ue: jax.Array  # u . e (> 0 in the working mode; 0 at a serial singularity)
    reachable: jax.Array  # bool: the leg's inverse kinematics has a real root


def leg_geometry(params: RobotParams, pose) -> Geometry:
    """Eq. (5) solved in closed form for every leg, with the points and directions dynamics needs.

    Unreachable legs get placeholder (finite) values and ``reachable = False``; callers mask them.
    """
    pose = check_vector3("pose", pose)
    x, y, phi = pose[..., 0:1], pose[..., 1:2], pose[..., 2:3]
    l0 = params.base_radius[..., None]
    r = params.platform_radius[..., None]
    l1, l2 = params.slider_length, params.rod_length
    ux, uy = jnp.cos(params.guide_angles), jnp.sin(params.guide_angles)
    a0x, a0y = l0 * jnp.cos(params.base_angles), l0 * jnp.sin(params.base_angles)
    beta = phi + params.platform_angles
    sx, sy = r * jnp.cos(beta), r * jnp.sin(beta)
    a3x, a3y = x + sx, y + sy
    dx, dy = a3x - a0x, a3y - a0y
    du = _dot(dx, dy, ux, uy)
    disc = du * du - (dx * dx + dy * dy) + l2 * l2
    reachable = disc > 0
    root = jnp.sqrt(_safe(reachable, disc))
    s = du - root  # l1 + lambda (working mode of the central configuration)
    ex, ey = (dx - s * ux) / l2, (dy - s * uy) / l2
    return Geometry(
        ux=jnp.broadcast_to(ux, ex.shape),
        uy=jnp.broadcast_to(uy, ey.shape),
        ex=ex,
        ey=ey,
        sx=sx,
        sy=sy,
        a1x=a0x + (s - l1) * ux,
        a1y=a0y + (s - l1) * uy,
        lam=s - l1,
        l1=jnp.broadcast_to(l1, s.shape),
        l2=jnp.broadcast_to(l2, s.shape),
        ue=root / l2,
        reachable=reachable,
    )


class LegCoordinates(NamedTuple):
    """Joint coordinates of the three legs, each ``(..., 3)``; NaN where a leg is out of reach."""

    lam: jax.Array  # lambda_10: actuated slider displacement (m)
    phi21: jax.Array  # rod angle relative to the slider frame rotated by pi/6 (rad)
    phi32: jax.Array  # platform angle relative to the rod: phi - phi21 (rad), eq. (4)
    reachable: jax.Array  # bool


def _joint_angles(params: RobotParams, geo: Geometry, phi):
    c0 = params.guide_angles + math.pi / 6
    cx, cy = jnp.cos(c0), jnp.sin(c0)
    phi21 = jnp.arctan2(_cross(cx, cy, geo.ex, geo.ey), _dot(cx, cy, geo.ex, geo.ey))
    return phi21, phi - phi21


def inverse_kinematics(params: RobotParams, pose) -> LegCoordinates:
    """Eqs. (4)-(5): ``lambda_10``, ``phi21``, ``phi32`` of each leg for a platform pose."""
    params = check_params(params)
    pose = check_vector3("pose", pose)
    geo = leg_geometry(params, pose)
    phi21, phi32 = _joint_angles(params, geo, pose[..., 2:3])
    nan = jnp.nan
    ok = geo.reachable
    return LegCoordinates(
        lam=jnp.where(ok, geo.lam, nan),
        phi21=jnp.where(ok, phi21, nan),
        phi32=jnp.where(ok, phi32, nan),
        reachable=ok,
    )


def _rot_z(angle):
    c, s = jnp.cos(angle), jnp.sin(angle)
    z, o = jnp.zeros_like(angle), jnp.ones_like(angle)
    return jnp.stack([jnp.stack([c, s, z], -1), jnp.stack([-s, c, z], -1), jnp.stack([z, z, o], -1)], -2)


def rotation_matrices(params: RobotParams, legs: LegCoordinates):
    """Eqs. (1)-(2): ``a10 = theta_alpha``, ``a21 = a21^phi theta``, ``a32 = a32^phi theta``.

    Each is ``(..., 3, 3, 3)`` (legs, then the 3x3 matrix) and maps components in frame k-1 to
    frame k (``v_k = a_{k,k-1} v_{k-1}``), so ``a_{k0}^T`` maps body-frame components to the base.
    """
    theta = math.pi / 6
    a10 = _rot_z(jnp.broadcast_to(params.guide_angles, legs.phi21.shape))
    a21 = _rot_z(legs.phi21 + theta)
    a32 = _rot_z(legs.phi32 + theta)
    return a10, a21, a32


# -- velocities and accelerations (eqs. 6 and 9) ------------------------------------------------


class RelativeRates(NamedTuple):
    """Eq. (6): slider speed ``v10``, rod rate ``omega21``, platform-rod rate ``omega32``."""

    v10: jax.Array
    omega21: jax.Array
    omega32: jax.Array


class RelativeAccelerations(NamedTuple):
    """Eq. (9): ``gamma10``, ``eps21``, ``eps32`` (``eps21 + eps32 = phi''``)."""

    gamma10: jax.Array
    eps21: jax.Array
    eps32: jax.Array


def _solve_leg(geo: Geometry, rhs_x, rhs_y):
    """Solve ``a u + b l2 e_perp = rhs`` per leg (the 2x2 block of eqs. 6, 7 and 9)."""
    ue = _safe(geo.ue > 0, geo.ue)
    a = _dot(geo.ex, geo.ey, rhs_x, rhs_y) / ue
    b = _cross(geo.ex, geo.ey, rhs_x - a * geo.ux, rhs_y - a * geo.uy) / geo.l2
    return a, b


def _relative_velocities(geo: Geometry, vel) -> RelativeRates:
    vx, vy, w = vel[..., 0:1], vel[..., 1:2], vel[..., 2:3]
    # velocity of the vertex A3 as a platform point: vG + phi' k x sigma
    v10, omega21 = _solve_leg(geo, vx - w * geo.sy, vy + w * geo.sx)
    return RelativeRates(v10, omega21, w - omega21)


def _relative_accelerations(geo: Geometry, vel, acc, rates: RelativeRates) -> RelativeAccelerations:
    ax, ay, wd = acc[..., 0:1], acc[..., 1:2], acc[..., 2:3]
    w21, w32 = rates.omega21, rates.omega32
    # p = G - A2 = l2 e - sigma, q = G - A3 = -sigma (eq. 9 with its misprints corrected:
    # gamma10 multiplies u1, and eps21 + eps32 = phi'')
    px, py = geo.l2 * geo.ex - geo.sx, geo.l2 * geo.ey - geo.sy
    cq = w32 * w32 + 2 * w21 * w32
    rx = ax + w21 * w21 * px - cq * geo.sx - wd * geo.sy
    ry = ay + w21 * w21 * py - cq * geo.sy + wd * geo.sx
    gamma10, eps21 = _solve_leg(geo, rx, ry)
    return RelativeAccelerations(gamma10, eps21, wd - eps21)


def relative_velocities(params: RobotParams, pose, vel) -> RelativeRates:
    """Eq. (6), solved per leg in closed form for ``v10``, ``omega21``, ``omega32``."""
    geo = leg_geometry(check_params(params), pose)
    return _relative_velocities(geo, check_vector3("vel", vel))


def relative_accelerations(params: RobotParams, pose, vel, acc) -> RelativeAccelerations:
    """Eq. (9), per leg: ``gamma10``, ``eps21``, ``eps32`` (misprints corrected, DESIGN.md 3)."""
    geo = leg_geometry(check_params(params), pose)
    vel, acc = check_vector3("vel", vel), check_vector3("acc", acc)
    return _relative_accelerations(geo, vel, acc, _relative_velocities(geo, vel))


# -- Jacobians and virtual motions (eqs. 7-8) ---------------------------------------------------


def _platform_rows(geo: Geometry):
    """Rows ``(e_x, e_y, sigma x e)`` of the platform Jacobian, one per leg."""
    return geo.ex, geo.ey, _cross(geo.sx, geo.sy, geo.ex, geo.ey)


def _platform_inverse(geo: Geometry):
    """Columns of ``J_p^{-1}`` (closed-form adjugate) and ``det J_p``.

    Returns ``(kx, ky, kw, det)``; ``(kx[..., j], ky[..., j], kw[..., j])`` is the platform twist
    ``(vG, omega)`` produced by a unit value of ``e_j . b_j`` in leg j and zero in the others.
    """
    rx, ry, rw = _platform_rows(geo)
    # column j of the inverse = (row_{j+1} x row_{j+2}) / det
    r1 = [jnp.roll(c, -1, axis=-1) for c in (rx, ry, rw)]
    r2 = [jnp.roll(c, -2, axis=-1) for c in (rx, ry, rw)]
    cx = r1[1] * r2[2] - r1[2] * r2[1]
    cy = r1[2] * r2[0] - r1[0] * r2[2]
    cw = r1[0] * r2[1] - r1[1] * r2[0]
    det = jnp.sum(rx * cx, axis=-1, keepdims=True)
    inv = 1.0 / _safe(det != 0, det)
    return cx * inv, cy * inv, cw * inv, det


def platform_jacobian(params: RobotParams, pose):
    """``(J_p, d)``: the platform twist maps to slider rates by ``d * lam' = J_p (x', y', phi')``.

    ``J_p`` is ``(..., 3, 3)`` with rows ``(e_i, sigma_i x e_i)``; ``d = u_i . e_i`` is ``(..., 3)``.
    Parallel singularity: ``det J_p = 0``; serial singularity: ``d_i = 0``.
    """
    geo = leg_geometry(check_params(params), pose)
    return jnp.stack(_platform_rows(geo), axis=-1), geo.ue


def inverse_jacobian(params: RobotParams, pose):
    """``d lam / d pose`` (``(..., 3, 3)``): rows ``(e_i, sigma_i x e_i) / (u_i . e_i)``."""
    jp, d = platform_jacobian(params, pose)
    return jp / d[..., None]


class Diagnostics(NamedTuple):
    """Per-pose reach and singularity measures."""

    reachable: jax.Array  # (..., 3) bool
    serial_margin: jax.Array  # (..., 3): u_i . e_i = cos of the angle rod-guide; 0 is singular
    parallel_margin: jax.Array  # (...,): |det J_p D| / prod |rows|, in [0, 1]; 0 is singular
    flags: jax.Array  # (..., 3) int32 bit flags (FLAG_*)


def _diagnostics(params: RobotParams, geo: Geometry, serial_tol, parallel_tol) -> Diagnostics:
    rx, ry, rw = _platform_rows(geo)
    rw = rw / params.platform_radius[..., None]  # make the moment column dimensionless
    norms = jnp.sqrt(rx * rx + ry * ry + rw * rw)
    det = (
        rx[..., 0] * (ry[..., 1] * rw[..., 2] - rw[..., 1] * ry[..., 2])
        - ry[..., 0] * (rx[..., 1] * rw[..., 2] - rw[..., 1] * rx[..., 2])
        + rw[..., 0] * (rx[..., 1] * ry[..., 2] - ry[..., 1] * rx[..., 2])
    )
    parallel = jnp.abs(det) / jnp.prod(norms, axis=-1)
    reach = geo.reachable
    all_reach = jnp.all(reach, axis=-1, keepdims=True)
    flags = jnp.where(reach, 0, FLAG_UNREACHABLE)
    flags = flags | jnp.where(reach & (geo.ue <= serial_tol), FLAG_SERIAL, 0)
    flags = flags | jnp.where(all_reach & (parallel[..., None] <= parallel_tol), FLAG_PARALLEL, 0)
    return Diagnostics(
        reachable=reach,
        serial_margin=jnp.where(reach, geo.ue, jnp.nan),
        parallel_margin=jnp.where(jnp.all(reach, axis=-1), parallel, jnp.nan),
        flags=flags.astype(jnp.int32),
    )


def diagnostics(params: RobotParams, pose, *, serial_tol=SERIAL_TOL, parallel_tol=PARALLEL_TOL):
    """Each leg's reach, the serial margin ``u . e`` and the parallel margin of a pose."""
    params = check_params(params)
    return _diagnostics(params, leg_geometry(params, pose), serial_tol, parallel_tol)


# -- forward kinematics -------------------------------------------------------------------------


def forward_kinematics(params: RobotParams, lam, initial_pose=None, *, iterations: int = 30):
    """Pose ``(x, y, phi)`` with slider displacements ``lam`` (``(3,)``), in the working mode.

    Newton iterations on ``inverse_kinematics(pose).lam = lam`` from ``initial_pose`` (default:
    the central configuration), so the solution keeps the inverse kinematics' working mode.
    Differentiable by the implicit function theorem (``jax.lax.custom_root``). Returns
    ``(pose, converged)``; single pose only (``jax.vmap`` for batches).
    """
    params = check_params(params)
    lam = jnp.asarray(lam)
    if lam.shape != (3,):
        raise ValueError(f"forward_kinematics: lam must have shape (3,), got {lam.shape}")
    dtype = jnp.result_type(lam, params.rod_length)
    if initial_pose is None:
        initial_pose = jnp.zeros(3, dtype)
    initial_pose = check_vector3("initial_pose", initial_pose).astype(dtype)

    def residual(pose):
        return leg_geometry(params, pose).lam - lam

    def solve(f, x0):
        def step(_, x):
            jac = inverse_jacobian(params, x)
            dx = jnp.linalg.solve(jac, f(x))
            return x - jnp.where(jnp.all(jnp.isfinite(dx)), dx, 0.0)

        return jax.lax.fori_loop(0, iterations, step, x0)

    def tangent_solve(g, y):
        return jnp.linalg.solve(jax.jacfwd(g)(y), y)

    pose = jax.lax.custom_root(residual, initial_pose, solve, tangent_solve)
    geo = leg_geometry(params, pose)
    scale = jnp.max(params.rod_length)
    tol = (1e-10 if dtype == jnp.float64 else 1e-5) * scale
    converged = jnp.all(geo.reachable) & (jnp.max(jnp.abs(geo.lam - lam)) <= tol)
    return pose, converged
