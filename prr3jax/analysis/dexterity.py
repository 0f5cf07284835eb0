"""Orientation workspace and dexterity: how far the platform can turn, and how well it is conditioned.

:func:`orientation_range` gives, at each position ``(x, y)``, the interval of orientations ``phi``
around ``phi0`` over which the pose stays usable (every leg reachable, every ``|u.e|`` and the
parallel margin above the margin; docs/conventions.md, Usable poses). :func:`dexterity_map`
gives, on a grid of poses, the condition number and the smallest singular value of the
Jacobian ``J = d lam / d(x, y, phi)`` (eq. 6 with the rods eliminated, rows
``(e_i, sigma_i x e_i) / (u_i . e_i)``) with its rotation column divided by a characteristic
length ``L`` (default ``platform_radius``), so that ``J_L`` maps the twist ``(x', y', L phi')``
[m/s] to the slider rates [m/s] and is dimensionless (docs/conventions.md, Dexterity).

Both evaluate their points in chunks of a fixed size with one compiled program, on the default
device, with a progress bar over chunks.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..core.kinematics import (
    MARGIN,
    check_params,
    geometry_diagnostics,
    jacobian_from_geometry,
    leg_geometry,
    margin_tolerances,
    platform_adjugate,
)
from ..core.model import RobotParams
from ..core.progress import progress as progress_bar

__all__ = ["OrientationRange", "Dexterity", "orientation_range", "dexterity_map"]

#: Default scan of :func:`orientation_range`: steps per side of ``phi0``, then halvings per edge.
SAMPLES = 256
BISECTIONS = 40
CHUNK = 4096


class OrientationRange(NamedTuple):
    """Per position (the broadcast shape of ``x`` and ``y``): the usable orientations
    ``[lo, hi]`` around ``phi0`` [rad] and ``width = hi - lo``; ``lo = hi = NaN`` and
    ``width = 0`` where ``phi0`` itself is not usable."""

    lo: np.ndarray
    hi: np.ndarray
    width: np.ndarray


class Dexterity(NamedTuple):
    """On the grid ``meshgrid(x, y, phi, indexing="ij")`` (shape ``(nx, ny, nphi)``):
    ``condition`` = ``sigma_max / sigma_min`` of ``J_L`` (1: isotropic) and ``min_singular`` =
    ``sigma_min`` (0 at a parallel singularity; the slider speed per unit normalised twist in
    the worst direction), NaN where the pose is not usable at the margin (``usable`` False);
    ``length`` [m]: the characteristic length ``L`` of the rotation column."""

    x: np.ndarray
    y: np.ndarray
    phi: np.ndarray
    condition: np.ndarray
    min_singular: np.ndarray
    usable: np.ndarray
    length: float


def _usable(params, pose, tols):
    geo = leg_geometry(params, pose)
    diag = geometry_diagnostics(params, geo, platform_adjugate(geo)[1], *tols)
    return jnp.all(diag.flags == 0, axis=-1)


@functools.partial(jax.jit, static_argnames=("samples", "bisections"))
def _range_chunk(params, x, y, limits, phi0, tols, *, samples, bisections):
    """The usable interval around ``phi0`` of each point ``(x[k], y[k])``: a scan of ``samples``
    steps to each limit, then bisection of the first step that leaves the usable set."""

    def usable(phi):
        return _usable(params, jnp.stack([x, y, phi], axis=-1), tols)

    def edge(limit):
        step = (limit - phi0) / samples
        phis = phi0 + step * jnp.arange(samples + 1)  # (samples + 1,)
        ok = jax.vmap(usable, out_axes=-1)(jnp.broadcast_to(phis, x.shape + phis.shape).T)
        first_bad = jnp.argmax(~ok, axis=-1)
        inside = jnp.all(ok, axis=-1)
        a = phi0 + step * (first_bad - 1)  # usable
        b = phi0 + step * first_bad  # not usable

        def halve(_, ab):
            a, b = ab
            mid = 0.5 * (a + b)
            good = usable(mid)
            return jnp.where(good, mid, a), jnp.where(good, b, mid)

        a, _ = jax.lax.fori_loop(0, bisections, halve, (a, b))
        return jnp.where(inside, limit, a), ok[..., 0]

    hi, start = edge(limits[1])
    lo, _ = edge(limits[0])
    lo, hi = jnp.where(start, lo, jnp.nan), jnp.where(start, hi, jnp.nan)
    return lo, hi, jnp.where(start, hi - lo, 0.0)


def _check_points(x, y, dtype):
    try:
        x, y = np.broadcast_arrays(np.asarray(x, dtype=dtype), np.asarray(y, dtype=dtype))
    except ValueError:
        raise ValueError(f"x, y: shapes {np.shape(x)} and {np.shape(y)} do not broadcast together") from None
    for name, a in (("x", x), ("y", y)):
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name}: expected finite positions in m, got a non-finite value")
    return x, y


def _chunks(n: int, chunk: int, show, desc: str):
    starts = range(0, n, chunk)
    return progress_bar(starts, total=len(starts), desc=desc, enable=show)


def _pad(a, n: int):
    """``a`` (1-D) padded to length ``n`` by repeating its last value."""
    return np.concatenate([a, np.repeat(a[-1:], n - a.size)]) if a.size < n else a


def orientation_range(
    params: RobotParams,
    x,
    y,
    *,
    margin: float = MARGIN,
    phi_limits=(-math.pi, math.pi),
    phi0: float = 0.0,
    samples: int = SAMPLES,
    bisections: int = BISECTIONS,
    chunk_size: int = CHUNK,
    progress: bool | None = None,
) -> OrientationRange:
    """Interval of usable orientations ``[lo, hi]`` around ``phi0`` at each position ``(x, y)``.

    ``x``, ``y`` [m] broadcast together (e.g. ``x[:, None]`` and ``y[None, :]`` for a grid); the
    orientation ``phi`` [rad] moves from ``phi0`` towards each end of ``phi_limits`` while the pose
    stays usable at ``margin`` (the rule of :func:`~prr3jax.load_map`). Each side is scanned in
    ``samples`` equal steps, and the first step that leaves the usable set is halved
    ``bisections`` times, so an edge is located within ``(limit - phi0) / samples / 2**bisections``
    (pi / 256 / 2^40, 3e-15 rad by default): ``lo`` and ``hi`` are usable, an orientation that
    distance beyond them is not. An unusable gap narrower than one step may be missed. Where no
    edge is met, ``lo`` / ``hi`` are the limits. Where ``phi0`` is not usable: NaN, width 0.
    """
    params = check_params(params)
    if jnp.ndim(params.platform_mass) != 0:
        raise ValueError("params: expected one design (jax.vmap over designs is not supported here)")
    dtype = jnp.asarray(params.platform_mass).dtype
    lo_lim, hi_lim = (float(v) for v in phi_limits)
    if not (math.isfinite(lo_lim) and math.isfinite(hi_lim) and lo_lim <= phi0 <= hi_lim):
        raise ValueError(
            f"phi_limits, phi0: expected finite limits lo <= phi0 <= hi, got {tuple(phi_limits)} and {phi0!r}"
        )
    for name, value, least in (
        ("samples", samples, 1),
        ("bisections", bisections, 0),
        ("chunk_size", chunk_size, 1),
    ):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < least:
            raise ValueError(f"{name}: expected an integer >= {least}, got {value!r}")
    tols = jnp.asarray(margin_tolerances(dtype, margin), dtype)
    x, y = _check_points(x, y, dtype)
    shape, xf, yf = x.shape, x.ravel(), y.ravel()
    n = xf.size
    chunk = min(int(chunk_size), max(n, 1))
    out = [np.empty(n, dtype) for _ in range(3)]
    limits = jnp.asarray([lo_lim, hi_lim], dtype)
    for start in _chunks(n, chunk, progress, "orientation range"):
        part = slice(start, min(start + chunk, n))
        cx, cy = _pad(xf[part], chunk), _pad(yf[part], chunk)
        res = _range_chunk(
            params, cx, cy, limits, dtype.type(phi0), tols, samples=int(samples), bisections=int(bisections)
        )
        for o, r in zip(out, res, strict=True):
            o[part] = np.asarray(r)[: part.stop - part.start]
    return OrientationRange(*(o.reshape(shape) for o in out))


@jax.jit
def _dexterity_chunk(params, pose, tols, length):
    geo = leg_geometry(params, pose)
    jp, d = jacobian_from_geometry(geo)
    scale = jnp.stack([jnp.ones_like(length), jnp.ones_like(length), 1.0 / length])
    jac = jp / d[..., None] * scale  # J_L = diag(1 / u.e) J_p diag(1, 1, 1 / L)
    usable = _usable(params, pose, tols)
    sv = jnp.linalg.svd(jnp.where(usable[..., None, None], jac, jnp.eye(3)), compute_uv=False)
    cond = jnp.where(usable, sv[..., 0] / sv[..., -1], jnp.nan)
    return cond, jnp.where(usable, sv[..., -1], jnp.nan), usable


def dexterity_map(
    params: RobotParams,
    x,
    y,
    phi,
    *,
    margin: float = MARGIN,
    length: float | None = None,
    chunk_size: int = 16_384,
    progress: bool | None = None,
) -> Dexterity:
    """Condition number and smallest singular value of ``J_L`` on ``meshgrid(x, y, phi,
    indexing="ij")`` (strictly increasing axes, m and rad); ``length`` ``L`` [m] scales the
    rotation column (default ``params.platform_radius``: a platform turn of 1 rad moves its
    vertices by ``L``). NaN where the pose is not usable at ``margin``."""
    params = check_params(params)
    if jnp.ndim(params.platform_mass) != 0:
        raise ValueError("params: expected one design (jax.vmap over designs is not supported here)")
    dtype = jnp.asarray(params.platform_mass).dtype
    axes = []
    for name, a in (("x", x), ("y", y), ("phi", phi)):
        a = np.asarray(a, dtype=dtype)
        if a.ndim != 1 or a.size == 0 or not np.all(np.isfinite(a)) or np.any(np.diff(a) <= 0):
            raise ValueError(f"{name}: expected a non-empty, finite, strictly increasing 1-D axis")
        axes.append(a)
    length = float(params.platform_radius) if length is None else length
    if not (np.ndim(length) == 0 and math.isfinite(length) and length > 0):
        raise ValueError(f"length: expected a positive characteristic length in m, got {length!r}")
    tols = jnp.asarray(margin_tolerances(dtype, margin), dtype)
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, int | np.integer) or chunk_size < 1:
        raise ValueError(f"chunk_size: expected an integer >= 1, got {chunk_size!r}")
    poses = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    n = poses.shape[0]
    chunk = min(int(chunk_size), n)
    cond, smin, ok = np.empty(n, dtype), np.empty(n, dtype), np.empty(n, bool)
    for start in _chunks(n, chunk, progress, "dexterity map"):
        part = slice(start, min(start + chunk, n))
        block = poses[part]
        if block.shape[0] < chunk:
            block = np.concatenate([block, np.repeat(block[-1:], chunk - block.shape[0], axis=0)])
        res = _dexterity_chunk(params, block, tols, dtype.type(length))
        for o, r in zip((cond, smin, ok), res, strict=True):
            o[part] = np.asarray(r)[: part.stop - part.start]
    shape = tuple(a.size for a in axes)
    return Dexterity(*axes, cond.reshape(shape), smin.reshape(shape), ok.reshape(shape), float(length))
