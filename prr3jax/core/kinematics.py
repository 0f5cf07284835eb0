"""Kinematics of the 3-PRR robot: the paper's eqs. (1)-(9).

All routines are pure and elementwise: a pose has shape ``(..., 3)`` = (x, y, phi) and per-leg
results have the legs A, B, C on the last axis, shape ``(..., 3)``. They compose with
``jax.jit``, ``jax.vmap`` and ``jax.grad``.

This module is the platform closure: what is specific to a leg (its inverse kinematics, joint
rates and accelerations) is the leg type's, ``params.leg`` (:mod:`prr3jax.core.leg`; the PRR leg
is :mod:`prr3jax.core.prr`). ``leg_geometry``, ``platform_adjugate`` and ``geometry_diagnostics``
are the stages the dynamics builds on.

Planar vectors are kept as separate x and y arrays (struct of arrays); world-frame components are
used throughout, so the paper's transformations ``a_{k,k-1}^T`` (eqs. 1-2) are identities on the
world components and appear explicitly only in :func:`rotation_matrices`.

Working mode (docs/conventions.md, Working mode): with ``d = A3 - A0``,
``l1 + lam = d.u - m sqrt((d.u)^2 - |d|^2 + l2^2)``, so that ``u . e = m sqrt(...)/l2``, with
``m = params.working_modes[i]`` in {+1, -1} (+1, the paper's branch: ``u . e > 0``). ``u . e`` keeps
its sign everywhere; the serial margin is ``|u . e|``.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .arguments import check_batch_shapes, check_params, check_vector3
from .compiled import entry
from .model import RobotParams
from .planar import cross
from .prr import LegGeometry, RelativeAccelerations, RelativeRates

__all__ = [
    "Geometry",
    "LegGeometry",
    "mask_unreachable",
    "check_vector3",
    "check_params",
    "check_batch_shapes",
    "LegCoordinates",
    "RelativeRates",
    "RelativeAccelerations",
    "Diagnostics",
    "FLAG_UNREACHABLE",
    "FLAG_SERIAL",
    "FLAG_PARALLEL",
    "FLAG_NONFINITE",
    "FLAG_OVERFLOW",
    "SERIAL_TOL_FACTOR",
    "PARALLEL_TOL_FACTOR",
    "default_tolerances",
    "resolve_tolerances",
    "MARGIN",
    "margin_tolerances",
    "describe_flags",
    "leg_geometry",
    "platform_adjugate",
    "jacobian_from_geometry",
    "geometry_diagnostics",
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
FLAG_NONFINITE = 8  # a pose, velocity, acceleration or wrench component is NaN or infinite
FLAG_OVERFLOW = 16  # finite inputs, but a computed load is NaN or infinite: set on every leg

#: Defaults of every ``serial_tol`` / ``parallel_tol`` argument: None, the dtype rule of
#: :func:`default_tolerances`.
SERIAL_TOL = None
PARALLEL_TOL = None
#: ``serial_tol = SERIAL_TOL_FACTOR * sqrt(eps)``, ``parallel_tol = PARALLEL_TOL_FACTOR * sqrt(eps)``.
SERIAL_TOL_FACTOR = 64.0
PARALLEL_TOL_FACTOR = 1.0


def default_tolerances(dtype) -> tuple[float, float]:
    """``(serial_tol, parallel_tol)`` for a computation in ``dtype``: below them the loads are
    rounding noise (float64: 9.5e-7 and 1.5e-8; float32: 0.022 and 3.5e-4).

    Serial: ``u.e = sqrt(disc) / l2`` with ``disc = (d.u)^2 - |d|^2 + l2^2`` (eq. 5), a difference
    of squares of size ``S^2`` (``S = max(|d|, l2)``, ``S / l2`` about 2), so rounding (of the pose
    too) leaves ``disc`` uncertain by ``k eps S^2`` (``k`` a few units): ``u.e`` is uncertain by
    about ``sqrt(k eps) S / l2`` at the singularity, and the loads, which grow like ``(u.e)^-3``
    through the accelerations (eqs. 6 and 9), by ``1.5 k eps (S / l2)^2 / (u.e)^2`` relative.
    ``u.e <= 64 sqrt(eps)`` bounds that at about 1 %; a margin within a few ``sqrt(eps)`` of zero
    is noise whose sign and size change between ``jit`` and eager calls.

    Parallel: the loads are the adjugate of ``J_p`` over ``det J_p`` (eq. 7 by Cramer's rule);
    rounding leaves the normalised determinant (the parallel margin) uncertain by ``k eps``, so
    the loads by ``k eps / margin`` relative: ``margin <= sqrt(eps)`` keeps at least about half
    of their digits.
    """
    root = math.sqrt(float(jnp.finfo(dtype).eps))
    return SERIAL_TOL_FACTOR * root, PARALLEL_TOL_FACTOR * root


def resolve_tolerances(dtype, serial_tol=None, parallel_tol=None):
    """``serial_tol``, ``parallel_tol`` with each None replaced by :func:`default_tolerances`."""
    serial, parallel = default_tolerances(dtype)
    return (serial if serial_tol is None else serial_tol), (
        parallel if parallel_tol is None else parallel_tol
    )


#: Default ``margin`` of the workspace maps (``load_map``, ``peak_map``, ``dynamic_envelope``,
#: ``orientation_range``, ``dexterity_map``) and of ``prr3jax loadmap --margin``: a pose is usable
#: where every ``|u_i.e_i| > MARGIN`` and the parallel margin ``> MARGIN`` (docs/conventions.md,
#: Usable poses). Next to a singularity the loads grow like ``1 / margin``; at 0.05 a rod is within
#: 3 degrees of perpendicular to its guide.
MARGIN = 0.05


def margin_tolerances(dtype, margin=MARGIN, serial_tol=None, parallel_tol=None) -> tuple[float, float]:
    """The ``(serial_tol, parallel_tol)`` a workspace map flags with: ``max(margin, rounding floor)``
    for each (the floor is :func:`default_tolerances` of ``dtype``, so ``margin = 0`` is the
    rounding-noise rule of :func:`~prr3jax.inverse_dynamics`); a ``serial_tol`` or
    ``parallel_tol`` that is not None overrides its measure (the low-level arguments, kept for
    backwards compatibility). Raises ``ValueError`` naming a value outside ``[0, 1)``."""
    for name, value in (("margin", margin), ("serial_tol", serial_tol), ("parallel_tol", parallel_tol)):
        if value is None and name != "margin":
            continue
        ok = not isinstance(value, bool | str | bytes) and np.ndim(value) == 0
        if not (ok and np.issubdtype(np.asarray(value).dtype, np.number) and 0 <= float(value) < 1):
            raise ValueError(f"{name}: expected a margin in [0, 1), got {value!r}")
    floor_s, floor_p = default_tolerances(dtype)
    serial = max(float(margin), floor_s) if serial_tol is None else float(serial_tol)
    parallel = max(float(margin), floor_p) if parallel_tol is None else float(parallel_tol)
    return serial, parallel


def describe_flags(flag) -> str:
    """Words for a flag value: one leg's (an integer), or each leg of an array of flags such as
    a pose's ``loads.flags[k]`` (one line per leg, ``leg A: ...``; leading axes are indexed)."""
    arr = np.asarray(flag)
    if arr.dtype == bool or not np.issubdtype(arr.dtype, np.integer):
        raise TypeError(f"describe_flags: expected integer flags (prr3jax.FLAG_*), got {flag!r}")
    if arr.ndim == 0:
        return _describe_flag(int(arr))
    lines = []
    for index in np.ndindex(arr.shape):
        *lead, leg = index
        where = f"[{', '.join(map(str, lead))}] " if lead else ""
        name = f"leg {'ABC'[leg]}" if arr.shape[-1] == 3 else f"[{leg}]"
        lines.append(f"{where}{name}: {_describe_flag(int(arr[index]))}")
    return "\n".join(lines)


def _describe_flag(flag: int) -> str:
    words = []
    if flag & FLAG_UNREACHABLE:
        words.append("out of reach (no real inverse-kinematics root)")
    if flag & FLAG_SERIAL:
        words.append("serial singularity (rod perpendicular to its guide)")
    if flag & FLAG_PARALLEL:
        words.append("parallel singularity (platform Jacobian singular)")
    if flag & FLAG_NONFINITE:
        words.append("non-finite input (NaN or inf in the pose, velocity, acceleration or wrench)")
    if flag & FLAG_OVERFLOW:
        words.append("non-finite result (overflow: velocity, acceleration or wrench too large)")
    return "; ".join(words) if words else "ok"


# -- input checks -------------------------------------------------------------------------------


#: Boundary checks of the public routines (see prr3jax.core.compiled): each names its argument.
_POSE = dict(params=check_params, pose=functools.partial(check_vector3, "pose"))
_VEL = dict(_POSE, vel=functools.partial(check_vector3, "vel"))
_ACC = dict(_VEL, acc=functools.partial(check_vector3, "acc"))
_TOLS = ("serial_tol", "parallel_tol")


def _check_lam(lam) -> jax.Array:
    lam = jnp.asarray(lam)
    if lam.shape != (3,):
        raise ValueError(f"forward_kinematics: lam must have shape (3,), got {lam.shape}")
    return lam


def _check_initial_pose(pose):
    return None if pose is None else check_vector3("initial_pose", pose)


# -- geometry and inverse kinematics (eqs. 4-5) --------------------------------------------------


#: The geometry of the three legs at a pose: one :class:`LegGeometry` whose fields are
#: ``(..., 3)``, legs A, B, C last.
Geometry = LegGeometry


def _platform_vertices(params: RobotParams, phi):
    """``sigma_i = A3_i - G = R(phi) r (cos gamma_i, sin gamma_i)`` for the three legs, as
    ``(sx, sy)``, each ``(..., 3)``, from one cosine and one sine of ``phi`` (eq. 5, angle addition).

    ``(cos phi, sin phi)`` is divided by its norm (1 up to rounding). XLA:CPU counts ``cos`` and
    ``sin`` as cheap and, having no multi-output fusion, repeats them in every kernel that reads a
    vertex (twelve calls per pose, seventy with a closed-over design); it never duplicates a
    division, so the normalised pair is computed once per pose and kept.
    """
    c, s = jnp.cos(phi), jnp.sin(phi)
    norm = jnp.sqrt(c * c + s * s)
    c, s = (c / norm)[..., None], (s / norm)[..., None]
    r, gamma = params.platform_radius, params.platform_angles
    rcg, rsg = r[..., None] * jnp.cos(gamma), r[..., None] * jnp.sin(gamma)
    return c * rcg - s * rsg, s * rcg + c * rsg


def leg_geometry(params: RobotParams, pose) -> Geometry:
    """Eq. (5) for each leg, by its leg type (``params.leg``, :mod:`prr3jax.core.leg`), with the
    points and directions dynamics needs; the platform vertices use one sine and cosine of phi per
    pose (angle addition, :func:`_platform_vertices`). The three legs are one computation over a
    trailing leg axis (every field ``(..., 3)``). Unreachable legs get placeholder finite values
    and ``reachable = False``; callers mask them.
    """
    pose = check_vector3("pose", pose)
    check_batch_shapes("params (a stack of designs)", jnp.shape(params.base_radius), "pose", pose.shape[:-1])
    sx, sy = _platform_vertices(params, pose[..., 2])
    return params.leg.geometry(params, pose[..., 0:1], pose[..., 1:2], sx, sy)


class LegCoordinates(NamedTuple):
    """Joint coordinates of the three legs, each ``(..., 3)``; NaN where a leg is out of reach."""

    lam: jax.Array  # lambda_10: actuated slider displacement (m)
    phi21: jax.Array  # rod angle relative to the slider frame rotated by pi/6 (rad)
    phi32: jax.Array  # platform angle relative to the rod: phi - phi21 (rad), eq. (4)
    reachable: jax.Array  # bool


@entry(**_POSE)
def inverse_kinematics(params: RobotParams, pose) -> LegCoordinates:
    """Eqs. (4)-(5): ``lambda_10``, ``phi21``, ``phi32`` of each leg for a platform pose."""
    params = check_params(params)
    pose = check_vector3("pose", pose)
    geo = leg_geometry(params, pose)
    lam, phi21 = params.leg.coordinates(params, geo)
    ok = geo.reachable
    return LegCoordinates(
        lam=jnp.where(ok, lam, jnp.nan),
        phi21=jnp.where(ok, phi21, jnp.nan),
        phi32=jnp.where(ok, pose[..., 2:3] - phi21, jnp.nan),
        reachable=ok,
    )


def rotation_z(angle):
    """The rotation matrix about z, ``(..., 3, 3)``, in the paper's convention (eqs. 1-2)."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    z, o = jnp.zeros_like(angle), jnp.ones_like(angle)
    return jnp.stack([jnp.stack([c, s, z], -1), jnp.stack([-s, c, z], -1), jnp.stack([z, z, o], -1)], -2)


@entry(params=check_params)
def rotation_matrices(params: RobotParams, legs: LegCoordinates):
    """Eqs. (1)-(2): ``a10 = theta_alpha``, ``a21 = a21^phi theta``, ``a32 = a32^phi theta``.

    Each is ``(..., 3, 3, 3)`` (legs, then the 3x3 matrix) and maps components in frame k-1 to
    frame k (``v_k = a_{k,k-1} v_{k-1}``), so ``a_{k0}^T`` maps body-frame components to the base.
    """
    theta = math.pi / 6
    a10 = rotation_z(jnp.broadcast_to(params.guide_angles, legs.phi21.shape))
    a21 = rotation_z(legs.phi21 + theta)
    a32 = rotation_z(legs.phi32 + theta)
    return a10, a21, a32


# -- velocities and accelerations (eqs. 6 and 9) ------------------------------------------------


def mask_unreachable(geo: Geometry, values):
    """Each of the per-leg arrays ``values`` (``(..., 3)``), NaN for the legs out of reach."""
    return [jnp.where(geo.reachable, v, jnp.nan) for v in values]


@entry(**_VEL)
def relative_velocities(params: RobotParams, pose, vel) -> RelativeRates:
    """Eq. (6), solved per leg in closed form for ``v10``, ``omega21``, ``omega32``; NaN for legs
    out of reach."""
    geo = leg_geometry(check_params(params), pose)
    vel = check_vector3("vel", vel)
    check_batch_shapes("vel", vel.shape[:-1], "pose", jnp.shape(pose)[:-1])
    return RelativeRates(*mask_unreachable(geo, params.leg.rates(geo, vel)))


@entry(**_ACC)
def relative_accelerations(params: RobotParams, pose, vel, acc) -> RelativeAccelerations:
    """Eq. (9), per leg: ``gamma10``, ``eps21``, ``eps32`` (misprints corrected, docs/conventions.md); NaN
    for legs out of reach."""
    geo = leg_geometry(check_params(params), pose)
    vel, acc = check_vector3("vel", vel), check_vector3("acc", acc)
    for name, a in (("vel", vel), ("acc", acc)):
        check_batch_shapes(name, a.shape[:-1], "pose", jnp.shape(pose)[:-1])
    accs = params.leg.accelerations(geo, acc, params.leg.rates(geo, vel))
    return RelativeAccelerations(*mask_unreachable(geo, accs))


# -- Jacobians and virtual motions (eqs. 7-8) ---------------------------------------------------


def _platform_rows(g: LegGeometry):
    """Rows ``(e_x, e_y, sigma x e)`` of the platform Jacobian, each ``(..., 3)`` over the legs."""
    return g.ex, g.ey, cross(g.sx, g.sy, g.ex, g.ey)


def next_legs(values, k: int = 1):
    """Each ``(..., 3)`` array of ``values`` with leg ``i`` replaced by leg ``i + k`` (mod 3)."""
    return tuple(jnp.roll(v, -k, axis=-1) for v in values)


def platform_adjugate(geo: Geometry):
    """Columns of the adjugate of ``J_p`` (closed form) and ``det J_p``, ``(..., 1)``.

    Column j divided by ``det J_p``, ``(kx, ky, kw)`` (each ``(..., 3)``, column j at index j), is
    the platform twist ``(vG, omega)`` produced by a unit value of ``e_j . b_j`` in leg j and zero
    in the others (eq. 7 with the rods eliminated, by Cramer's rule): the cross product of the
    rows of the two other legs.
    """
    rows = _platform_rows(geo)
    (ax, ay, aw), (bx, by, bw) = next_legs(rows, 1), next_legs(rows, 2)
    cols = (ay * bw - aw * by, aw * bx - ax * bw, ax * by - ay * bx)
    det = sum(r[..., 0:1] * c[..., 0:1] for r, c in zip(rows, cols, strict=True))
    return cols, det


@entry(**_POSE)
def platform_jacobian(params: RobotParams, pose):
    """``(J_p, d)``: the platform twist maps to slider rates by ``d * lam' = J_p (x', y', phi')``.

    ``J_p`` is ``(..., 3, 3)`` with rows ``(e_i, sigma_i x e_i)``; ``d = u_i . e_i`` is ``(..., 3)``.
    Parallel singularity: ``det J_p = 0``; serial singularity: ``d_i = 0``.
    """
    geo = leg_geometry(check_params(params), pose)
    jp, d = jacobian_from_geometry(geo)
    ok = geo.reachable
    return jnp.where(ok[..., None], jp, jnp.nan), jnp.where(ok, d, jnp.nan)


def jacobian_from_geometry(geo: Geometry):
    """``(J_p, u . e)`` of :func:`platform_jacobian`, unmasked."""
    return jnp.stack(_platform_rows(geo), axis=-1), geo.ue


@entry(**_POSE)
def inverse_jacobian(params: RobotParams, pose):
    """``d lam / d pose`` (``(..., 3, 3)``): rows ``(e_i, sigma_i x e_i) / (u_i . e_i)``; NaN rows
    for legs out of reach."""
    jp, d = platform_jacobian(params, pose)
    return jp / d[..., None]


class Diagnostics(NamedTuple):
    """Per-pose reach and singularity measures."""

    reachable: jax.Array  # (..., 3) bool
    serial_margin: jax.Array  # (..., 3): |u_i . e_i| = |cos| of the angle rod-guide; 0 is singular
    parallel_margin: jax.Array  # (...,): |det J_p D| / prod |rows|, in [0, 1]; 0 is singular
    flags: jax.Array  # (..., 3) int32 bit flags (FLAG_*)


def geometry_diagnostics(params: RobotParams, geo: Geometry, det, serial_tol, parallel_tol) -> Diagnostics:
    """Reach, margins and flags; ``det`` is ``det J_p`` from :func:`platform_adjugate`.

    The parallel margin is ``|det J_p D|`` over the product of the row norms of ``J_p D``, with
    ``D = diag(1, 1, 1/r)`` making the moment column dimensionless (Hadamard: within [0, 1]).
    A leg is flagged serial where ``|u.e| <= serial_tol``, every leg parallel where the margin is
    ``<= parallel_tol``; None is the rule of :func:`default_tolerances` for the dtype of ``geo``.
    """
    serial_tol, parallel_tol = resolve_tolerances(geo.ue.dtype, serial_tol, parallel_tol)
    r = params.platform_radius
    c = cross(geo.sx, geo.sy, geo.ex, geo.ey) / r[..., None]
    row_norms = jnp.sqrt(1.0 + c * c)  # |e| = 1
    norms = row_norms[..., 0] * row_norms[..., 1] * row_norms[..., 2]
    parallel = jnp.abs(det[..., 0] / r) / norms
    reach = geo.reachable
    ue = jnp.abs(geo.ue)  # |u . e|: either working mode
    all_reach = jnp.all(reach, axis=-1)
    flags = jnp.where(reach, 0, FLAG_UNREACHABLE)
    flags = flags | jnp.where(reach & (ue <= serial_tol), FLAG_SERIAL, 0)
    flags = flags | jnp.where((all_reach & (parallel <= parallel_tol))[..., None], FLAG_PARALLEL, 0)
    return Diagnostics(
        reachable=reach,
        serial_margin=jnp.where(reach, ue, jnp.nan),
        parallel_margin=jnp.where(all_reach, parallel, jnp.nan),
        flags=flags.astype(jnp.int32),
    )


@entry(static_argnames=_TOLS, **_POSE)
def diagnostics(params: RobotParams, pose, *, serial_tol=SERIAL_TOL, parallel_tol=PARALLEL_TOL):
    """Each leg's reach, the serial margin ``|u . e|`` and the parallel margin of a pose; flags
    where they are at or below the tolerances (None: :func:`default_tolerances` of the dtype)."""
    params = check_params(params)
    geo = leg_geometry(params, pose)
    return geometry_diagnostics(params, geo, platform_adjugate(geo)[1], serial_tol, parallel_tol)


# -- forward kinematics -------------------------------------------------------------------------


@entry(static_argnames=("iterations",), params=check_params, lam=_check_lam, initial_pose=_check_initial_pose)
def forward_kinematics(params: RobotParams, lam, initial_pose=None, *, iterations: int = 30):
    """Pose ``(x, y, phi)`` with slider displacements ``lam`` (``(3,)``), in the working mode.

    Newton iterations on ``inverse_kinematics(pose).lam = lam`` from ``initial_pose``, so the
    solution is in ``params.working_modes`` (the residual is that of the inverse kinematics' root)
    and ``converged`` tests the same root. Default start: the central configuration, or, where
    that pose is flagged in the params' working modes (e.g. every leg of the paper's robot in mode
    -1 makes it a parallel singularity), the central position turned by ``phi = 0.1`` rad.
    Several platform poses (assembly modes) may close the legs in the same working modes; Newton
    may reach another one than expected (more often with legs in mode -1): pass an
    ``initial_pose`` near the one meant, or find them all.
    Differentiable by the implicit function theorem (``jax.lax.custom_root``). Returns
    ``(pose, converged)``; single pose only (``jax.vmap`` for batches).
    """
    params = check_params(params)
    lam = jnp.asarray(lam)
    if lam.shape != (3,):
        raise ValueError(f"forward_kinematics: lam must have shape (3,), got {lam.shape}")
    dtype = jnp.result_type(lam, params.rod_length)
    if initial_pose is None:
        central = jnp.zeros(3, dtype)
        flagged = jnp.any(diagnostics(params, central, parallel_tol=1e-6).flags != 0)
        initial_pose = jnp.where(flagged, jnp.array([0.0, 0.0, 0.1], dtype), central)
    initial_pose = check_vector3("initial_pose", initial_pose).astype(dtype)

    def residual(pose):
        return leg_geometry(params, pose).lam - lam

    def solve(f, x0):
        def step(_, x):
            jp, d = jacobian_from_geometry(leg_geometry(params, x))  # unmasked: iterates may stray
            jac = jp / d[..., None]
            dx = jnp.linalg.solve(jac, f(x))
            return x - jnp.where(jnp.all(jnp.isfinite(dx)), dx, 0.0)

        return jax.lax.fori_loop(0, iterations, step, x0)

    def tangent_solve(g, y):
        return jnp.linalg.solve(jax.jacfwd(g)(y), y)

    pose = jax.lax.custom_root(residual, initial_pose, solve, tangent_solve)
    legs = inverse_kinematics(params, pose)
    tol = (1e-10 if dtype == jnp.float64 else 1e-5) * jnp.max(params.rod_length)
    converged = jnp.all(legs.reachable) & (jnp.max(jnp.abs(legs.lam - lam)) <= tol)
    return pose, converged
