"""Forward kinematics in every assembly mode: all platform poses that close the three rods.

With the slider displacements ``lam`` given, the revolute joints ``A2_i = A0_i + (l1_i + lam_i) u_i``
are fixed points and the rest of the robot is a 3-RR (3-RPR with locked rods) linkage: the platform
vertices ``A3_i = G + R(phi) s_i`` (eq. 5, ``s_i = r (cos gamma_i, sin gamma_i)``) must satisfy
``|A3_i - A2_i| = l2_i``. It has at most six real assembly modes.

Method (the classical 3-RPR elimination, evaluated numerically rather than expanded):

1. Subtracting the closure equation of leg A from those of legs B and C leaves two equations
   linear in ``G``: ``M(phi) G = b(phi)``, solved by Cramer's rule, ``G = adj(M) b / det M``.
2. Substituting into the equation of leg A and clearing the denominator gives the scalar residual
   ``F(phi) = |adj(M) b + det(M) (R s_A - A2_A)|^2 - det(M)^2 l2_A^2``, a trigonometric polynomial
   of degree 6 in ``phi`` (the sextic in ``tan(phi / 2)`` of the 3-RPR literature).
3. ``F`` is sampled on :data:`SCAN_POINTS` equally spaced angles over the full turn. Every sign
   change is bracketed and refined by bisection. Two roots closer than the grid spacing show no
   sign change but a local minimum of ``|F|``: at each such minimum a golden-section search finds
   the extremum of ``F`` between the neighbouring grid points and, if ``F`` changes sign there,
   both roots are bisected; otherwise the extremum itself is a candidate (a double root at a
   parallel singularity).
4. Each candidate ``(G(phi), phi)`` is refined by Newton's method on the three loop-closure
   equations ``(|A3_i - A2_i|^2 - l2_i^2) / (2 l2_i) = 0`` and kept if it converged to machine
   precision; duplicates are merged.

Shapes are fixed (six slots, NaN rows where fewer modes exist), so the routine composes with
``jax.jit`` and ``jax.vmap``; batch dimensions of ``lam`` are mapped over.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .compiled import entry
from .kinematics import check_params
from .model import RobotParams

__all__ = ["AssemblyModes", "forward_kinematics_all", "closure_residual", "SCAN_POINTS", "MAX_MODES"]

#: At most six real assembly modes (3-RPR sextic).
MAX_MODES = 6
#: Angles of the scan of ``F(phi)`` over one turn.
SCAN_POINTS = 2048
#: Candidates refined by Newton: sign-change brackets, and local minima of |F| (two each).
_BRACKETS = 12
_NEAR = 8
_CANDIDATES = _BRACKETS + 2 * _NEAR
_GOLDEN = 60
_BISECTIONS = 48
_NEWTON_STEPS = 40


class AssemblyModes(NamedTuple):
    """Every assembly mode for actuator positions ``lam`` (batch shape ``(...)``).

    ``poses`` (..., 6, 3): (x, y, phi) of each mode, phi in (-pi, pi], sorted by phi, NaN rows
    after the last; ``count`` (...): number of modes; ``working_modes`` (..., 6, 3): the sign of
    ``u_i . e_i`` of each leg in each mode (+1 the paper's branch of eq. 5, -1 the other, 0 on a
    serial singularity), 0 in empty rows; ``residual`` (..., 6): the largest loop-closure error
    ``| |A3_i - A2_i| - l2_i |`` in metres (NaN in empty rows).
    """

    poses: jax.Array
    count: jax.Array
    working_modes: jax.Array
    residual: jax.Array


def _fixed_points(params: RobotParams, lam):
    """Revolute joints ``A2_i`` (3, 2), guide directions ``u_i`` (3, 2), platform vertices in the
    platform frame ``s_i`` (3, 2) and rod lengths ``l2`` (3,)."""
    alpha, psi = params.guide_angles, params.base_angles
    u = jnp.stack([jnp.cos(alpha), jnp.sin(alpha)], -1)
    a0 = params.base_radius * jnp.stack([jnp.cos(psi), jnp.sin(psi)], -1)
    a2 = a0 + (params.slider_length + lam)[:, None] * u
    gamma = params.platform_angles
    s = params.platform_radius * jnp.stack([jnp.cos(gamma), jnp.sin(gamma)], -1)
    return a2, u, s, params.rod_length


def _rotate(s, phi):
    c, n = jnp.cos(phi), jnp.sin(phi)
    return jnp.stack([c * s[..., 0] - n * s[..., 1], n * s[..., 0] + c * s[..., 1]], -1)


def closure_residual(params: RobotParams, lam, pose) -> jax.Array:
    """``(|A3_i - A2_i|^2 - l2_i^2) / (2 l2_i)`` for each leg (3,): zero when the rods close at
    ``pose`` for actuator positions ``lam`` (one pose, one ``lam``)."""
    a2, _, s, l2 = _fixed_points(params, lam)
    d = pose[:2] + _rotate(s, pose[2]) - a2
    return (jnp.sum(d * d, -1) - l2 * l2) / (2 * l2)


def _eliminated(a2, s, l2, phi):
    """``F(phi)`` and the numerator and denominator of ``G(phi)`` (steps 1-2 of the method)."""
    w = _rotate(s, phi[..., None]) - a2  # R s_i - A2_i, (..., 3, 2)
    c = jnp.sum(w * w, -1) - l2 * l2  # |G + w_i|^2 - l2_i^2 = |G|^2 + 2 G.w_i + c_i
    m = 2 * (w[..., 1:, :] - w[..., :1, :])  # rows: legs B, C minus A
    b = -(c[..., 1:] - c[..., :1])
    det = m[..., 0, 0] * m[..., 1, 1] - m[..., 0, 1] * m[..., 1, 0]
    gx = m[..., 1, 1] * b[..., 0] - m[..., 0, 1] * b[..., 1]
    gy = m[..., 0, 0] * b[..., 1] - m[..., 1, 0] * b[..., 0]
    nx, ny = gx + det * w[..., 0, 0], gy + det * w[..., 0, 1]
    f = nx * nx + ny * ny - (det * l2[0]) ** 2
    return f, jnp.stack([gx, gy], -1), det


def _one(params: RobotParams, lam) -> AssemblyModes:
    a2, u, s, l2 = _fixed_points(params, lam)
    dtype = a2.dtype
    scale = jnp.max(l2)
    n = SCAN_POINTS
    grid = -jnp.pi + (2 * jnp.pi / n) * jnp.arange(n, dtype=dtype)

    def f_of(phi):
        return _eliminated(a2, s, l2, phi)[0]

    f = f_of(grid)
    f_next, f_prev = jnp.roll(f, -1), jnp.roll(f, 1)
    sign_change = (f == 0) | (jnp.sign(f) * jnp.sign(f_next) < 0)
    af = jnp.abs(f)
    near = (af <= jnp.abs(f_next)) & (af < jnp.abs(f_prev)) & ~sign_change & ~jnp.roll(sign_change, 1)
    h = 2 * jnp.pi / n
    bracket_idx = jnp.argsort(jnp.where(sign_change, 0, 1), stable=True)[:_BRACKETS]
    near_idx = jnp.argsort(jnp.where(near, af, jnp.inf), stable=True)[:_NEAR]

    def bisect(lo, hi):
        def step(_, ab):
            a, b = ab
            mid = 0.5 * (a + b)
            same = jnp.sign(f_of(mid)) == jnp.sign(f_of(a))
            return jnp.where(same, mid, a), jnp.where(same, b, mid)

        a, b = jax.lax.fori_loop(0, _BISECTIONS, step, (lo, hi))
        return 0.5 * (a + b)

    def split(j):
        """Golden-section search for the extremum of F next to the local minimum of |F| at grid
        point j; if F changes sign there, the two roots on either side of it."""
        sgn = jnp.sign(f[j])
        g = (jnp.sqrt(5.0) - 1) / 2

        def step(_, ab):
            a, b = ab
            c, d = b - g * (b - a), a + g * (b - a)
            left = sgn * f_of(c) < sgn * f_of(d)
            return jnp.where(left, a, c), jnp.where(left, d, b)

        a, b = jax.lax.fori_loop(0, _GOLDEN, step, (grid[j] - h, grid[j] + h))
        m = 0.5 * (a + b)
        crosses = sgn * f_of(m) < 0
        left = jnp.where(crosses, bisect(grid[j] - h, m), m)
        right = jnp.where(crosses, bisect(m, grid[j] + h), m)
        return jnp.stack([left, right])

    phi0 = jnp.concatenate(
        [jax.vmap(lambda j: bisect(grid[j], grid[j] + h))(bracket_idx), jax.vmap(split)(near_idx).ravel()]
    )
    is_candidate = jnp.concatenate([sign_change[bracket_idx], jnp.repeat(near[near_idx], 2)])

    def start(phi):
        _, g_num, det = _eliminated(a2, s, l2, phi)
        g = g_num / jnp.where(det == 0, 1.0, det)
        return jnp.concatenate([g, phi[None]])

    def residual(pose):
        return closure_residual(params, lam, pose)

    def newton(pose):
        def step(_, x):
            r, jac = residual(x), jax.jacfwd(residual)(x)
            dx = jnp.linalg.solve(jac, r)
            ok = jnp.all(jnp.isfinite(dx))
            return x - jnp.where(ok, dx, 0.0)

        return jax.lax.fori_loop(0, _NEWTON_STEPS, step, pose)

    poses = jax.vmap(newton)(jax.vmap(start)(phi0))
    poses = poses.at[:, 2].set(jnp.pi - jnp.mod(jnp.pi - poses[:, 2], 2 * jnp.pi))  # (-pi, pi]
    err = jnp.max(jnp.abs(jax.vmap(residual)(poses)), -1)
    tol = (1e-12 if dtype == jnp.float64 else 1e-5) * scale
    ok = is_candidate & jnp.all(jnp.isfinite(poses), -1) & (err <= tol)
    # merge duplicates: a candidate equal to an earlier accepted one is dropped
    dphi = poses[:, None, 2] - poses[None, :, 2]
    dphi = jnp.abs(jnp.mod(dphi + jnp.pi, 2 * jnp.pi) - jnp.pi)
    dxy = jnp.max(jnp.abs(poses[:, None, :2] - poses[None, :, :2]), -1)
    same = (dphi <= 1e-7) & (dxy <= 1e-7 * scale)
    earlier = jnp.tril(jnp.ones((_CANDIDATES, _CANDIDATES), bool), -1)
    dup = jnp.any(same & earlier & ok[None, :], axis=1)
    keep = ok & ~dup
    sort_key = jnp.where(keep, poses[:, 2], jnp.inf)
    pick = jnp.argsort(sort_key)[:MAX_MODES]
    kept = keep[pick]
    out = jnp.where(kept[:, None], poses[pick], jnp.nan)
    a3 = out[:, None, :2] + _rotate(s, out[:, 2:3])
    e = (a3 - a2) / l2[:, None]
    modes = jnp.where(kept[:, None], jnp.sign(jnp.sum(e * u, -1)), 0).astype(jnp.int32)
    return AssemblyModes(
        poses=out,
        count=jnp.minimum(jnp.sum(keep), MAX_MODES).astype(jnp.int32),
        working_modes=modes,
        residual=jnp.where(kept, err[pick], jnp.nan),
    )


def _check_one_design(params) -> RobotParams:
    params = check_params(params)
    if any(jnp.ndim(getattr(params, name)) > 1 for name in ("rod_length", "slider_length")):
        raise ValueError("forward_kinematics_all: params must be one design (leg fields of shape (3,))")
    return params


def _check_lam(lam) -> jax.Array:
    lam = jnp.asarray(lam)
    if not jnp.issubdtype(lam.dtype, jnp.floating):
        lam = lam.astype(jnp.zeros(()).dtype)
    if lam.ndim == 0 or lam.shape[-1] != 3:
        raise ValueError(f"forward_kinematics_all: lam must have shape (..., 3), got {lam.shape}")
    return lam


@entry(params=_check_one_design, lam=_check_lam)
def forward_kinematics_all(params: RobotParams, lam) -> AssemblyModes:
    """Every platform pose that closes the three rods for actuator positions ``lam`` (``(..., 3)``),
    whatever working modes of eq. (5) they imply (method: module docstring).

    Each mode is refined by Newton's method on the loop-closure equations to machine precision.
    ``params`` is one design (no batch axes); batch axes of ``lam`` are mapped with ``jax.vmap``.
    Composes with ``jax.jit`` and ``jax.vmap``. Not differentiable through the mode search (use
    :func:`prr3jax.forward_kinematics` from a mode's pose for derivatives).
    """
    params, lam = _check_one_design(params), _check_lam(lam)
    lam = lam.astype(jnp.result_type(lam, params.rod_length))
    fn = lambda x: _one(params, x)  # noqa: E731
    for _ in range(lam.ndim - 1):
        fn = jax.vmap(fn)
    return fn(lam)
