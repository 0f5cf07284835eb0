"""Checks at the Python boundary of the public routines: each returns its argument converted (to
an array of the right shape and dtype) or raises an error that names the argument and what is
wrong with it. Under ``jit`` they see shapes only; values are checked by flags (kinematics)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .model import RobotParams
from .motion import PlatformMotion

__all__ = [
    "check_vector3",
    "check_batch_shapes",
    "check_params",
    "check_platform_motion",
    "check_wrench",
    "wrench_or_zeros",
]


def check_vector3(name: str, value) -> jax.Array:
    """``value`` as a float array of shape ``(..., 3)``, or a clear error naming ``name``."""
    if value is None or isinstance(value, str | bytes):
        raise TypeError(f"{name}: expected a real float array of shape (..., 3), got {value!r}")
    try:
        arr = jnp.asarray(value)
    except (TypeError, ValueError) as exc:
        raise TypeError(
            f"{name}: expected a real float array of shape (..., 3), got {type(value).__name__} ({exc})"
        ) from None
    if not (jnp.issubdtype(arr.dtype, jnp.floating) or jnp.issubdtype(arr.dtype, jnp.integer)):
        raise TypeError(f"{name}: expected a real float array of shape (..., 3), got dtype {arr.dtype}")
    if arr.ndim == 0 or arr.shape[-1] != 3:
        raise ValueError(f"{name}: expected shape (..., 3) = (x, y, phi), got shape {arr.shape}")
    if jnp.issubdtype(arr.dtype, jnp.integer):
        arr = arr.astype(jnp.zeros(()).dtype)
    return arr


def check_batch_shapes(name: str, shape, other: str, other_shape) -> tuple[int, ...]:
    """The broadcast of two batch shapes, or a ``ValueError`` naming both and the rule."""
    try:
        return tuple(np.broadcast_shapes(tuple(shape), tuple(other_shape)))
    except ValueError:
        example = (
            f"; e.g. {shape[0]} designs at each of {other_shape[0]} poses: designs ({shape[0]}, 1) with "
            f"poses ({other_shape[0]}, 3), or map over the designs with jax.vmap"
            if "design" in name and len(shape) == 1 and len(other_shape) == 1
            else ""
        )
        raise ValueError(
            f"{name} has batch shape {tuple(shape)} and {other} has batch shape {tuple(other_shape)}: "
            "they must be equal or broadcast together (NumPy rules, aligned at the right; a 1 or a "
            f"missing axis repeats){example}"
        ) from None


def check_params(params) -> RobotParams:
    if not isinstance(params, RobotParams):
        raise TypeError(f"params: expected prr3jax.RobotParams, got {type(params).__name__}")
    return params


def wrench_or_zeros(wrench, like):
    """``wrench`` ``(..., 3)`` checked and in the dtype of ``like`` (a pose), zeros for None."""
    if wrench is None:
        return jnp.zeros((3,), like.dtype)
    wrench = jnp.asarray(wrench)
    if not (jnp.issubdtype(wrench.dtype, jnp.floating) or jnp.issubdtype(wrench.dtype, jnp.integer)):
        raise TypeError(f"wrench: expected real floats (Fx, Fy, Mz), got dtype {wrench.dtype}")
    if wrench.ndim == 0 or wrench.shape[-1] != 3:
        raise ValueError(f"wrench: expected shape (..., 3) = (Fx, Fy, Mz about G), got {wrench.shape}")
    check_batch_shapes("wrench", wrench.shape[:-1], "motion.pose", like.shape[:-1])
    return wrench.astype(like.dtype)


def check_platform_motion(motion) -> PlatformMotion:
    """``motion`` as a :class:`PlatformMotion` of three float arrays ``(..., 3)`` of one shape and
    dtype, or a clear error naming the field."""
    if not isinstance(motion, tuple) or len(motion) != 3:
        raise TypeError(
            f"motion: expected prr3jax.PlatformMotion(pose, vel, acc), got {type(motion).__name__}"
        )
    pose, vel, acc = (
        check_vector3(n, v) for n, v in zip(("motion.pose", "motion.vel", "motion.acc"), motion, strict=True)
    )
    if not (pose.shape == vel.shape == acc.shape):
        raise ValueError(
            f"motion: pose, vel and acc must have the same shape, got {pose.shape}, {vel.shape}, {acc.shape}"
        )
    dtype = jnp.result_type(pose, vel, acc)
    return PlatformMotion(pose.astype(dtype), vel.astype(dtype), acc.astype(dtype))


def check_wrench(wrench):
    """A wrench ``(..., 3)`` ``(Fx, Fy, Mz about G)`` at the Python boundary, or None; a clear
    error naming ``wrench`` otherwise (the dtype follows the motion's inside)."""
    return None if wrench is None else wrench_or_zeros(wrench, jnp.asarray(wrench))
