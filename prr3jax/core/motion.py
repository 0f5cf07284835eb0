"""Platform trajectories (the paper's eq. 3 and user-supplied ones).

A :class:`PlatformMotion` holds the pose ``(x, y, phi)`` of the platform's centre G and its
orientation, with first and second time derivatives, each of shape ``(..., 3)``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

__all__ = [
    "PlatformMotion",
    "paper_motion",
    "motion_from_function",
    "PAPER_EXAMPLES",
    "motion_from_samples",
    "motion_from_waypoints",
    "WAYPOINT_VIA",
    "RATE_TOLERANCE",
    "RateWarning",
    "TimeScaleError",
]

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


# -- motions from data: sampled poses and waypoints ----------------------------------------------


def _sample_array(name: str, value, n: int | None) -> np.ndarray:
    """``value`` as a finite float64 array ``(n, 3)``, or a ``ValueError`` naming the sample."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected real numbers of shape (N, 3) = (x, y, phi): {exc}") from None
    if arr.ndim != 2 or arr.shape[1] != 3 or (n is not None and arr.shape[0] != n):
        want = f"({n}, 3)" if n is not None else "(N, 3)"
        raise ValueError(f"{name}: expected shape {want} = (x, y, phi) per sample, got shape {arr.shape}")
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        k, j = (int(v) for v in bad[0])
        component = ("x", "y", "phi")[j]
        raise ValueError(f"{name}: non-finite value {arr[k, j]} at sample {k}, component {component}")
    return arr


def _check_times(name: str, t, minimum: int) -> np.ndarray:
    try:
        t = np.asarray(t, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected a 1-D array of real times: {exc}") from None
    if t.ndim != 1 or t.size < minimum:
        raise ValueError(f"{name}: expected a 1-D array of at least {minimum} times, got shape {t.shape}")
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise ValueError(f"{name}: non-finite time {t[bad[0]]} at sample {bad[0]}")
    step = np.flatnonzero(np.diff(t) <= 0)
    if step.size:
        k = int(step[0]) + 1
        raise ValueError(
            f"{name}: times must be strictly increasing, but sample {k} (t = {t[k]:.9g} s) "
            f"follows sample {k - 1} (t = {t[k - 1]:.9g} s)"
        )
    return t


#: Given rates that differ from the derivative of the samples' spline by more than this share of
#: the largest rate of their component warn (:class:`RateWarning`). The spline's error is far
#: smaller for any motion sampled finely enough to be simulated (below 1e-4 of the largest rate
#: for the paper's examples at 31 samples), so a larger difference is a mistake in the file: rates
#: of another motion, of another unit, zeros, or rates left over after the poses were changed.
RATE_TOLERANCE = 0.05


class TimeScaleError(ValueError):
    """The sample times make the derived rates overflow float64 (times in another unit than
    seconds, or far too close together); ``sample`` is the first sample affected."""

    def __init__(self, message: str, sample: int):
        super().__init__(message)
        self.sample = sample


class RateWarning(UserWarning):
    """Given rates disagree with the samples (:data:`RATE_TOLERANCE`): ``name`` (``"vel"`` or
    ``"acc"``), ``sample``, ``component`` (0, 1, 2 = x, y, phi) of the worst difference, and
    ``detail`` (the message without the sample and component)."""

    def __init__(self, name: str, sample: int, component: int, detail: str):
        self.name, self.sample, self.component, self.detail = name, sample, component, detail
        super().__init__(f"{name}: sample {sample}, component {('x', 'y', 'phi')[component]}: {detail}")


def _compare_rates(name: str, t, given, spline, of: str) -> None:
    """Warn (:class:`RateWarning`), once per component, at the worst sample where ``given``
    differs from ``spline`` by more than :data:`RATE_TOLERANCE` of the component's largest
    ``|rate|``."""
    scale = np.maximum(np.max(np.abs(given), axis=0), np.max(np.abs(spline), axis=0))  # (3,)
    diff = np.abs(given - spline)
    share = diff / np.where(scale > 0, scale, 1.0)
    for j, k in enumerate(np.argmax(share, axis=0)):
        if share[k, j] <= RATE_TOLERANCE:
            continue
        warnings.warn(
            RateWarning(
                name,
                int(k),
                int(j),
                f"{given[k, j]:.6g} at t = {t[k]:.6g} s, but the derivative of the cubic spline of the "
                f"{of} is {spline[k, j]:.6g}: they differ by {diff[k, j]:.3g}, {share[k, j]:.0%} of the "
                f"largest |rate| of the component ({scale[j]:.3g}; tolerance {RATE_TOLERANCE:.0%})",
            ),
            stacklevel=3,
        )


def motion_from_samples(t, pose, vel=None, acc=None) -> PlatformMotion:
    """A :class:`PlatformMotion` at the sample times ``t`` (N,) from sampled poses ``pose`` (N, 3).

    ``t`` must be strictly increasing; ``phi`` is unwrapped (jumps of more than pi between samples
    are taken as wraps of 2 pi). Rates not given are derivatives of a cubic interpolating spline
    (``scipy.interpolate.CubicSpline``, twice continuously differentiable, "not-a-knot" end
    conditions: the third derivative is continuous at the second and the second-last sample):
    ``vel`` from the spline of the poses; ``acc`` from the spline of ``vel`` when ``vel`` is given,
    else the second derivative of the spline of the poses. The error of the spline's first and
    second derivatives falls as ``h^3`` and ``h^2`` with the sample spacing ``h`` (a smooth motion
    sampled at 1 ms gives loads within about 1e-7 relative of the exact ones away from the two
    ends; the ends are less accurate, as every end condition guesses there). With fewer than four
    samples the spline is a parabola (three) or a line (two). Eager (NumPy), not traceable.

    Given rates are checked against the spline: ``vel`` against the derivative of the poses',
    ``acc`` against that of ``vel``'s; a difference beyond :data:`RATE_TOLERANCE` of the largest
    rate of its component warns (:class:`RateWarning`, naming the sample and the component).
    ``acc`` without ``vel`` is refused (``ValueError``): the velocities would come from the poses
    and the accelerations from elsewhere.
    """
    from scipy.interpolate import CubicSpline

    t = _check_times("t", t, 2)
    pose = _sample_array("pose", pose, t.size).copy()
    pose[:, 2] = np.unwrap(pose[:, 2])
    if vel is None and acc is not None:
        raise ValueError(
            "acc: accelerations given without velocities; give vel too, or neither (both then come "
            "from the spline of the poses)"
        )
    # the splines are in the normalised time s = (t - t0) / span (the same cubic spline, as the
    # spline is affine-invariant in its abscissa), so no time scale overflows inside SciPy
    span = t[-1] - t[0]
    if not np.isfinite(span):
        raise TimeScaleError(f"t: the times span {t[0]:.6g} .. {t[-1]:.6g} s, more than float64 holds", 0)
    u = (t - t[0]) / span

    def rates(values, order):
        out = CubicSpline(u, values, axis=0, bc_type="not-a-knot")(u, order)
        with np.errstate(over="ignore", invalid="ignore"):
            for _ in range(order):
                out = out / span
        bad = np.flatnonzero(~np.all(np.isfinite(out), axis=-1))
        if bad.size:
            k = int(bad[0])
            raise TimeScaleError(
                f"t: the rates of the samples overflow float64 at sample {k} (t = {t[k]:.6g} s): the "
                f"times span {span:.3g} s with steps down to {np.min(np.diff(t)):.3g} s; are they in "
                "seconds?",
                k,
            )
        return out

    if vel is None:
        vel, acc = rates(pose, 1), rates(pose, 2)
    else:
        vel = _sample_array("vel", vel, t.size)
        _compare_rates("vel", t, vel, rates(pose, 1), "poses")
        vel_spline = rates(vel, 1)
        if acc is None:
            acc = vel_spline
        else:
            acc = _sample_array("acc", acc, t.size)
            _compare_rates("acc", t, acc, vel_spline, "velocities")
    acc = _sample_array("acc", acc, t.size)
    return PlatformMotion(jnp.asarray(pose), jnp.asarray(vel), jnp.asarray(acc))


#: Velocity rules at the interior waypoints of :func:`motion_from_waypoints`.
WAYPOINT_VIA = ("stop", "smooth")


def motion_from_waypoints(times, poses, t, *, via: str = "stop") -> PlatformMotion:
    """Quintic (minimum-jerk) segments through ``poses`` (K, 3) reached at ``times`` (K,), the
    motion evaluated at the times ``t`` (scalar or 1-D).

    Each segment ``k`` is the quintic in ``s = (t - t_k) / (t_{k+1} - t_k)`` that meets the
    segment's end poses, velocities and accelerations. Acceleration is zero at every waypoint,
    velocity zero at the first and last. ``via="stop"`` (default) also stops at every interior
    waypoint (rest-to-rest segments: ``p_k + (p_{k+1} - p_k)(10 s^3 - 15 s^4 + 6 s^5)``);
    ``via="smooth"`` passes through them with the velocity the classic via-point rule gives (the
    mean of the two neighbouring segments' average velocities, zero where they differ in sign),
    so velocity and acceleration are continuous. Before ``times[0]`` and after ``times[-1]`` the
    platform rests at the first or last pose. ``phi`` is taken as given (not unwrapped).
    Traceable in ``t`` (``jax.jit``, ``jax.vmap``).
    """
    if via not in WAYPOINT_VIA:
        raise ValueError(f"motion_from_waypoints: via must be one of {WAYPOINT_VIA}, got {via!r}")
    times = _check_times("times", times, 2)
    poses = _sample_array("poses", poses, times.size)
    dt = np.diff(times)
    slope = np.diff(poses, axis=0) / dt[:, None]
    v = np.zeros_like(poses)
    if via == "smooth":
        inner = 0.5 * (slope[:-1] + slope[1:])
        v[1:-1] = np.where(slope[:-1] * slope[1:] > 0, inner, 0.0)
    t = jnp.asarray(t)
    if not jnp.issubdtype(t.dtype, jnp.floating):
        t = t.astype(jnp.zeros(()).dtype)
    k = jnp.clip(jnp.searchsorted(jnp.asarray(times), t, side="right") - 1, 0, times.size - 2)
    t0, h = jnp.asarray(times[:-1])[k], jnp.asarray(dt)[k]
    s = jnp.clip((t - t0) / h, 0.0, 1.0)[..., None]
    inside = ((t >= times[0]) & (t <= times[-1]))[..., None]
    p0, p1 = jnp.asarray(poses[:-1])[k], jnp.asarray(poses[1:])[k]
    v0, v1 = (jnp.asarray(v[:-1])[k] * h[..., None], jnp.asarray(v[1:])[k] * h[..., None])
    # quintic with p(0)=p0, p'(0)=v0, p(1)=p1, p'(1)=v1 (in s), p''(0)=p''(1)=0
    dp = p1 - p0
    c3 = 10 * dp - 6 * v0 - 4 * v1
    c4 = -15 * dp + 8 * v0 + 7 * v1
    c5 = 6 * dp - 3 * v0 - 3 * v1
    pose = p0 + s * (v0 + s * s * (c3 + s * (c4 + s * c5)))
    vel = (v0 + s * s * (3 * c3 + s * (4 * c4 + s * 5 * c5))) / h[..., None]
    acc = s * (6 * c3 + s * (12 * c4 + s * 20 * c5)) / (h * h)[..., None]
    zero = jnp.zeros_like(pose)
    return PlatformMotion(pose, jnp.where(inside, vel, zero), jnp.where(inside, acc, zero))
