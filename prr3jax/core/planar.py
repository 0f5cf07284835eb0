"""Planar vector algebra on separate x and y arrays (struct of arrays), and gradient-safe masking.

Every stage keeps planar vectors as pairs of arrays of the batch shape, so these helpers are
elementwise and compose with ``jax.jit``, ``jax.vmap`` and ``jax.grad``.
"""

from __future__ import annotations

import jax.numpy as jnp

__all__ = ["dot", "cross", "keep_where", "norm"]


def dot(ax, ay, bx, by):
    """``a . b``."""
    return ax * bx + ay * by


def cross(ax, ay, bx, by):
    """z-component of ``a x b``."""
    return ax * by - ay * bx


def keep_where(mask, x, fill=1.0):
    """``x`` where ``mask``, else ``fill``: keeps NaN and inf out of values and gradients (the
    double-``where`` pattern: mask the operand of a division or square root, then the result)."""
    return jnp.where(mask, x, fill)


def norm(v):
    """Euclidean norm of ``v`` over its last axis without overflow or underflow of the squares:
    ``s sqrt(sum((v / s)^2))`` with ``s = max |v_i|`` (as ``hypot``), so the components of a load
    up to the float64 range give a finite magnitude. 0 for a zero vector (with a finite gradient),
    inf where a component is infinite, NaN where one is NaN."""
    s = jnp.max(jnp.abs(v), axis=-1)
    # XLA:CPU's max may drop NaN (fast min/max), so a NaN component is looked for, not left to it
    s = jnp.where(jnp.any(jnp.isnan(v), axis=-1), jnp.nan, s)
    ok = (s > 0) & jnp.isfinite(s)
    scale = jnp.where(ok, s, 1.0)
    squares = jnp.sum(jnp.square(v / scale[..., None]), axis=-1)
    return jnp.where(ok, scale * jnp.sqrt(jnp.where(ok, squares, 1.0)), s)
