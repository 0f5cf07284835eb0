"""Planar vector algebra on separate x and y arrays (struct of arrays), and gradient-safe masking.

Every stage keeps planar vectors as pairs of arrays of the batch shape, so these helpers are
elementwise and compose with ``jax.jit``, ``jax.vmap`` and ``jax.grad``.
"""

from __future__ import annotations

import jax.numpy as jnp

__all__ = ["dot", "cross", "keep_where"]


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
