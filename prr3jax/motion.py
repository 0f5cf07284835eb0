"""Platform trajectories (the paper's eq. 3 and user-supplied ones).

A :class:`PlatformMotion` holds the pose ``(x, y, phi)`` of the platform's centre G and its
orientation, with first and second time derivatives, each of shape ``(..., 3)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp

__all__ = ["PlatformMotion", "paper_motion", "motion_from_function", "PAPER_EXAMPLES"]

#: Amplitudes (x*, y*, phi*) of eq. (3) for the paper's examples; "general" combines both.
PAPER_EXAMPLES: dict[str, tuple[float, float, float]] = {
    "translation": (-0.025, 0.025, 0.0),
    "rotation": (0.0, 0.0, math.pi / 12),
    "general": (-0.025, 0.025, math.pi / 12),
}
PAPER_DURATION = 3.0


class PlatformMotion(NamedTuple):
    """Pose, velocity and acceleration of the platform, each ``(..., 3)`` = (x, y, phi)."""

    pose: jax.Array
    vel: jax.Array
    acc: jax.Array


def paper_motion(t, example: str = "translation") -> PlatformMotion:
    """Eq. (3): ``x/x* = y/y* = phi/phi* = 1 - cos(pi t / 3)``, for ``0 <= t <= 3`` s.

    ``example`` is ``"translation"`` (phi* = 0), ``"rotation"`` (x* = y* = 0) or ``"general"``
    (both). ``t`` may be a scalar or an array; outputs have shape ``t.shape + (3,)``.
    """
    if example not in PAPER_EXAMPLES:
        raise ValueError(
            f"paper_motion: unknown example {example!r}; expected one of {sorted(PAPER_EXAMPLES)}"
        )
    t = jnp.asarray(t)
    if not jnp.issubdtype(t.dtype, jnp.floating):
        t = t.astype(jnp.zeros(()).dtype)
    amp = jnp.asarray(PAPER_EXAMPLES[example], dtype=t.dtype)
    w = math.pi / PAPER_DURATION
    s, c = jnp.sin(w * t)[..., None], jnp.cos(w * t)[..., None]
    return PlatformMotion(pose=amp * (1 - c), vel=amp * w * s, acc=amp * w * w * c)


def motion_from_function(pose_fn: Callable[[jax.Array], jax.Array], t) -> PlatformMotion:
    """Motion from any differentiable ``pose_fn(t) -> (3,)``, derivatives by forward-mode AD.

    ``pose_fn`` takes a scalar time; ``t`` may be a scalar or a 1-D array of times.
    """
    t = jnp.asarray(t)
    if not jnp.issubdtype(t.dtype, jnp.floating):
        t = t.astype(jnp.zeros(()).dtype)

    def one(ti):
        def pose_and_vel(s):
            p, v = jax.jvp(pose_fn, (s,), (jnp.ones_like(s),))
            return p, v

        (p, v), (_, a) = jax.jvp(pose_and_vel, (ti,), (jnp.ones_like(ti),))
        p = jnp.asarray(p)
        if p.shape != (3,):
            raise ValueError(
                f"motion_from_function: pose_fn(t) must return shape (3,) = (x, y, phi), got {p.shape}"
            )
        return PlatformMotion(p, jnp.asarray(v), jnp.asarray(a))

    if t.ndim == 0:
        return one(t)
    if t.ndim != 1:
        raise ValueError(f"motion_from_function: t must be a scalar or 1-D array, got shape {t.shape}")
    return jax.vmap(one)(t)
