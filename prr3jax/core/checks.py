"""Eager, checked entry points: clear errors for motions that leave the workspace.

Under ``jit``/``vmap`` nothing can raise; the loads there carry NaN and ``flags``. These checks
run on concrete arrays, before or after a computation, and name the leg, the time sample, the pose
and the reason.
"""

from __future__ import annotations

import operator
import warnings

import jax
import numpy as np

from . import kinematics as kin
from .dynamics import inverse_dynamics_with_diagnostics
from .model import LEG_NAMES, RobotParams
from .motion import PlatformMotion

__all__ = ["WorkspaceError", "NearSingularityWarning", "check_motion"]


def positive_count(value) -> int | None:
    """``value`` as a Python int if it is a positive integer (``int`` or NumPy integer, not a
    bool), else None (the caller names the argument)."""
    if isinstance(value, bool):
        return None
    try:
        count = operator.index(value)
    except TypeError:
        return None
    return count if count > 0 else None


def check_devices(devices) -> list:
    """``devices`` as a non-empty list of this process's jax devices, or an error naming them."""
    devices = list(devices)
    if not devices or not all(isinstance(d, jax.Device) for d in devices):
        raise ValueError(f"devices: expected a non-empty sequence of jax devices, got {devices!r}")
    others = [d for d in devices if d.process_index != jax.process_index()]
    if others:
        raise ValueError(
            f"devices: {others} belong to other processes; pass this process's (jax.local_devices())"
        )
    return devices


# A host-side check: compiled once per shape instead of dispatching op by op.
_diagnostics_jit = jax.jit(kin.diagnostics)


@jax.jit
def _motion_diagnostics(params, motion, serial_tol, parallel_tol):
    """Diagnostics of a motion with the flags of its loads (``FLAG_OVERFLOW`` included)."""
    return inverse_dynamics_with_diagnostics(
        params, motion, serial_tol=serial_tol, parallel_tol=parallel_tol
    )[1]


class WorkspaceError(ValueError):
    """A pose is out of reach or singular. Attributes: ``leg``, ``sample``, ``pose``, ``reason``."""

    def __init__(self, leg: str, sample: tuple[int, ...], pose: np.ndarray, reason: str):
        self.leg, self.sample, self.pose, self.reason = leg, sample, pose, reason
        where = f"sample {sample[0] if len(sample) == 1 else sample}" if sample else "the pose"
        x, y, phi = (float(v) for v in pose)
        super().__init__(
            f"leg {leg}: {reason} at {where}, pose (x={x:.6g} m, y={y:.6g} m, phi={phi:.6g} rad)"
        )


class NearSingularityWarning(UserWarning):
    """A pose is valid but close to a singularity (its loads may be very large)."""


def check_motion(
    params: RobotParams,
    pose,
    *,
    serial_tol: float | None = kin.SERIAL_TOL,
    parallel_tol: float | None = kin.PARALLEL_TOL,
    warn_margin: float = 0.05,
) -> kin.Diagnostics:
    """Raise :class:`WorkspaceError` at the first pose (``(..., 3)``, or a ``PlatformMotion``) that
    is out of reach or singular, or (for a motion) whose loads overflow; warn when a valid pose has
    a margin below ``warn_margin``. The tolerances default (None) to those of
    :func:`~prr3jax.inverse_dynamics` (:func:`~prr3jax.default_tolerances` of the dtype).

    Returns the diagnostics of all poses.
    """
    if any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree.leaves((params, pose))):
        raise TypeError(
            "check_motion: an eager check (it raises on concrete values) called under a JAX "
            "transformation (jax.jit, jax.vmap, jax.grad); call it outside, or use the loads' flags "
            "there (inverse_dynamics(...).flags, describe_flags)"
        )
    named = (
        zip(("pose", "vel", "acc"), pose, strict=True)
        if isinstance(pose, PlatformMotion)
        else [("pose", pose)]
    )
    for name, value in named:
        arr = np.asarray(kin.check_vector3(name, value))
        if not np.all(np.isfinite(arr)):
            idx = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
            raise ValueError(f"{name}: non-finite value {arr[idx].item()} at index {idx} (x, y, phi last)")
    motion = None
    if isinstance(pose, PlatformMotion):
        if not pose.pose.shape == pose.vel.shape == pose.acc.shape:
            raise ValueError(
                "motion: pose, vel and acc must have the same shape, got "
                f"{pose.pose.shape}, {pose.vel.shape}, {pose.acc.shape}"
            )
        motion, pose = pose, pose.pose
    pose_np = np.asarray(kin.check_vector3("pose", pose))
    if motion is None:
        diag = _diagnostics_jit(params, pose_np, serial_tol=serial_tol, parallel_tol=parallel_tol)
    else:
        diag = _motion_diagnostics(kin.check_params(params), motion, serial_tol, parallel_tol)
    flags = np.asarray(diag.flags)
    flat = flags.reshape(-1, 3)
    bad = np.flatnonzero(np.any(flat != 0, axis=-1))
    batch = pose_np.shape[:-1]
    if bad.size:
        k = int(bad[0])
        leg = int(np.flatnonzero(flat[k])[0])
        sample = tuple(int(i) for i in np.unravel_index(k, batch)) if batch else ()
        raise WorkspaceError(
            LEG_NAMES[leg], sample, pose_np.reshape(-1, 3)[k], kin.describe_flags(int(flat[k, leg]))
        )
    serial = np.asarray(diag.serial_margin).reshape(-1, 3)
    parallel = np.asarray(diag.parallel_margin).reshape(-1)
    k_s, k_p = np.unravel_index(np.argmin(serial), serial.shape), int(np.argmin(parallel))

    def sample_of(k):
        return np.unravel_index(k, batch)[0] if len(batch) == 1 else tuple(np.unravel_index(k, batch))

    if serial[k_s] < warn_margin:
        warnings.warn(
            f"leg {LEG_NAMES[k_s[1]]}: close to a serial singularity at sample {sample_of(k_s[0])} "
            f"(u.e = {serial[k_s]:.3g} < {warn_margin})",
            NearSingularityWarning,
            stacklevel=2,
        )
    if parallel[k_p] < warn_margin:
        warnings.warn(
            f"close to a parallel singularity at sample {sample_of(k_p)} "
            f"(normalised det J_p = {parallel[k_p]:.3g} < {warn_margin})",
            NearSingularityWarning,
            stacklevel=2,
        )
    return diag
