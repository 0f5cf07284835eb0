"""Dynamic model identification: least squares on the base regressor, and excitation trajectories.

The loads are linear in the inertial parameters (:mod:`prr3jax.analysis.regressor`): for measured loads
``z`` of some rows over a motion, ``z = Y_b beta + noise`` with ``Y_b`` the base regressor (the
columns of ``Y`` at the leading parameters of :func:`~prr3jax.base_parameters`) and ``beta`` the
base parameters. :func:`identify` solves the (weighted) least-squares problem with the columns
scaled to unit norm, and gives the standard deviations ``sigma sqrt(diag((Y_b^T W^2 Y_b)^-1))``,
``sigma^2 = |r|^2 / (n - b)`` (``n`` measurements, ``b`` base parameters).

:func:`excitation_trajectory` builds the standard exciting motion, a finite Fourier series in
``x, y, phi``, and tunes its coefficients with optax (Adam) to lower the condition number of the
stacked, column-scaled base regressor, keeping every sample away from the serial and parallel
singularities by given margins and within velocity and acceleration limits.

Reading measured data from files (``prr3jax identify --data``) is
:func:`prr3jax.cli.formats.read_measurements`; its ``identified.json`` and ``fit.png`` are
:func:`prr3jax.cli.formats.identification_record` and :func:`prr3jax.cli.plots.fit_figure`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import optax

from ..core import kinematics as kin
from ..core.model import RobotParams
from ..core.motion import PlatformMotion
from ..core.progress import progress
from .regressor import (
    INERTIAL_PARAMETER_UNITS,
    LOAD_NAMES,
    BaseParameters,
    base_parameters_from_regressor,
    inertial_parameters,
    load_regressor,
    row_indices,
    with_inertial_parameters,
)

__all__ = [
    "Identification",
    "Excitation",
    "identify",
    "excitation_trajectory",
    "fourier_motion",
    "scaled_condition",
]

# typical magnitudes of the inertial parameters (kg, kg m, kg m^2), for the nearest physical design
_UNIT_TYPICAL = {"kg": 1.0, "kg m": 0.1, "kg m^2": 0.01}
_TYPICAL = np.array([_UNIT_TYPICAL[unit] for unit in INERTIAL_PARAMETER_UNITS])


@dataclasses.dataclass(frozen=True)
class Identification:
    """Result of :func:`identify`.

    ``names`` and ``base`` (the estimated base parameters, SI units) with their standard
    deviations ``std``, ``covariance``; ``sigma`` the noise level estimated from the residual
    (``sqrt(|r|^2 / (n - b))``) and ``residual_rms`` the root mean square of the residual;
    ``condition`` the condition number of the column-scaled stacked base regressor; ``basis`` the
    :class:`~prr3jax.analysis.regressor.BaseParameters` (``matrix``, ``leading``, ``rows``); ``n_samples``
    the samples used and ``dropped`` those left out (NaN in the measurement or flagged poses).
    """

    names: tuple[str, ...]
    base: np.ndarray
    std: np.ndarray
    covariance: np.ndarray
    sigma: float
    residual_rms: float
    condition: float
    basis: BaseParameters
    n_samples: int
    dropped: int
    reference: RobotParams

    @property
    def rows(self) -> tuple[int, ...]:
        return self.basis.rows

    def predict(self, motion: PlatformMotion) -> np.ndarray:
        """The identified model's loads of the same rows for any motion, ``(..., len(rows))``,
        from the base parameters alone (the geometry and gravity of the reference params)."""
        y = np.asarray(load_regressor(self.reference, motion))[..., list(self.rows), :]
        return y[..., list(self.basis.leading)] @ self.base

    @property
    def params(self) -> RobotParams | None:
        """A physically consistent ``RobotParams`` with these base parameters: the one nearest
        (relative to typical magnitudes) to the reference design's inertial parameters, with the
        reference's geometry. ``None`` when that one is not physical: a non-positive mass or
        inertia about a centre of mass, or (unless the reference has ``allow_outside_com``) a
        centre of mass outside its slider or rod."""
        pi0 = np.asarray(inertial_parameters(self.reference), float)
        s2 = (np.abs(pi0) + _TYPICAL) ** 2
        m = self.basis.matrix
        pi = pi0 + s2 * (m.T @ np.linalg.solve((m * s2) @ m.T, self.base - m @ pi0))
        try:
            return with_inertial_parameters(self.reference, pi)
        except ValueError:
            return None


def _scaled_svd(a: np.ndarray):
    d = np.linalg.norm(a, axis=0)
    d = np.where(d > 0, d, 1.0)
    u, s, vt = np.linalg.svd(a / d, full_matrices=False)
    return d, u, s, vt


#: ``identify`` warns where the condition number times the machine epsilon exceeds this (about
#: 4.5e12 in float64): the estimates then keep fewer than three significant digits.
CONDITION_WARN_EPS = 1e-3


def identify(
    params: RobotParams,
    motion: PlatformMotion,
    measured,
    rows="actuator",
    weights=None,
    *,
    rtol: float = 1e-8,
) -> Identification:
    """Identify the base parameters from measured loads by least squares.

    ``params`` gives the geometry and gravity (its inertial fields are only the prior of
    :attr:`Identification.params`); ``motion`` the sampled platform motion ``(T, 3)``;
    ``measured`` ``(T, len(rows))`` the measured loads of ``rows`` (``"actuator"`` by default:
    ``f10`` of legs A, B, C; ``"all"``: the 21 loads of :data:`~prr3jax.analysis.regressor.LOAD_NAMES`,
    world components; or row indices / load names). ``weights`` ``(len(rows),)`` or ``(T,
    len(rows))``: each equation is multiplied by its weight (the inverse of its noise level).
    Samples with a NaN measurement or a flagged pose are dropped with a warning.
    """
    idx = row_indices(rows)
    y = np.array(load_regressor(params, motion), dtype=float)
    if y.ndim != 3:
        raise ValueError(f"identify: expected a motion of shape (T, 3), got regressor shape {y.shape}")
    t = y.shape[0]
    z = np.asarray(measured, dtype=float)
    if z.ndim == 1 and len(idx) == 1:
        z = z[:, None]
    if z.shape != (t, len(idx)):
        raise ValueError(
            f"identify: measured must have shape (T, len(rows)) = ({t}, {len(idx)}) for rows "
            f"{[LOAD_NAMES[i] for i in idx]}, got {z.shape}"
        )
    w = np.ones((t, len(idx))) if weights is None else np.broadcast_to(np.asarray(weights, float), z.shape)
    if not (np.all(np.isfinite(w)) and np.all(w > 0)):
        raise ValueError("identify: weights must be finite and > 0")
    keep = np.all(np.isfinite(y[:, idx, :]), axis=(1, 2)) & np.all(np.isfinite(z), axis=1)
    dropped = int(t - keep.sum())
    if dropped:
        warnings.warn(
            f"identify: {dropped} of {t} samples dropped (NaN measurement or flagged pose), first at "
            f"sample {int(np.flatnonzero(~keep)[0])}",
            stacklevel=2,
        )
    y[~keep] = np.nan
    basis = base_parameters_from_regressor(y, idx, rtol=rtol)
    yb = y[keep][:, idx, :][..., list(basis.leading)]  # (n, R, b)
    a = (w[keep][..., None] * yb).reshape(-1, basis.rank)
    b = (w[keep] * z[keep]).reshape(-1)
    n, nb = a.shape
    if n <= nb:
        raise ValueError(f"identify: {n} equations for {nb} base parameters; more samples are needed")
    d, u, s, vt = _scaled_svd(a)
    condition = float(s[0] / s[-1])
    if condition * np.finfo(float).eps > CONDITION_WARN_EPS:
        warnings.warn(
            f"identify: the scaled regressor's condition number {condition:.3g} is near 1/eps "
            f"({1 / np.finfo(float).eps:.3g}): the estimates are mostly rounding noise; a larger rtol "
            f"(now {rtol:g}) groups the nearly dependent parameters",
            stacklevel=2,
        )
    beta = (vt.T @ ((u.T @ b) / s)) / d
    r = b - a @ beta
    sigma2 = float(r @ r) / (n - nb)
    cov = sigma2 * ((vt.T / s**2) @ vt) / np.outer(d, d)
    return Identification(
        names=basis.names,
        base=beta,
        std=np.sqrt(np.diag(cov)),
        covariance=cov,
        sigma=math.sqrt(sigma2),
        residual_rms=float(np.sqrt(np.mean(r**2))),
        condition=condition,
        basis=basis,
        n_samples=int(keep.sum()),
        dropped=dropped,
        reference=params,
    )


# --- excitation trajectories ---------------------------------------------------------------------


def fourier_motion(coefficients, t, duration, center=(0.0, 0.0, 0.0), amplitude=(0.02, 0.02, 0.2)):
    """A finite Fourier series motion (period ``duration``), ``(T, 3)``:
    ``q_j(t) = center_j + amplitude_j sum_k (a_jk sin(k w t) + b_jk (cos(k w t) - 1)) / k``,
    ``w = 2 pi / duration``, ``coefficients`` ``(3, K, 2)`` = (a, b); ``q(0) = center``."""
    c = jnp.asarray(coefficients)
    t = jnp.asarray(t, c.dtype)
    k = jnp.arange(1, c.shape[1] + 1, dtype=c.dtype)
    w = 2.0 * math.pi / duration
    arg = w * k[None, :] * t[:, None]  # (T, K)
    s, co = jnp.sin(arg), jnp.cos(arg)
    amp = jnp.asarray(amplitude, c.dtype) / 1.0
    a, b = c[..., 0] / k, c[..., 1] / k  # (3, K)
    pose = jnp.asarray(center, c.dtype) + amp * ((s @ a.T) + ((co - 1.0) @ b.T))
    vel = amp * (w * ((co * k) @ a.T - (s * k) @ b.T))
    acc = amp * (-(w**2) * ((s * k**2) @ a.T + (co * k**2) @ b.T))
    return PlatformMotion(pose, vel, acc)


def scaled_condition(a):
    """Condition number of ``a`` ``(n, b)`` with its columns scaled to unit norm (jnp, differentiable)."""
    a = a / jnp.linalg.norm(a, axis=0)
    s = jnp.linalg.svd(a, compute_uv=False)
    return s[0] / s[-1]


def _excitation_margins(params: RobotParams, m: PlatformMotion, limits):
    """The serial and parallel margins' minima and the inverse peak speed and acceleration of
    motion ``m``, each over its limit in ``limits`` (feasible: all >= 1)."""
    serial_margin, parallel_margin, vmax, amax = limits
    d = kin.diagnostics(params, m.pose)
    serial = jnp.min(d.serial_margin) / serial_margin
    parallel = jnp.min(d.parallel_margin) / parallel_margin
    vel = jnp.max(jnp.abs(m.vel) / vmax)
    acc = jnp.max(jnp.abs(m.acc) / amax)
    return jnp.stack([serial, parallel, 1.0 / vel, 1.0 / acc])


def excitation_objective(params: RobotParams, motion_of, rows, leading, limits):
    """The objective of :func:`excitation_trajectory` in the Fourier coefficients ``c``: the log
    condition number of the column-scaled regressor rows ``rows`` at the base columns ``leading``
    over the samples of ``motion_of(c)``, plus a soft barrier within 20 % of each of ``limits``
    (serial and parallel margin, peak speed and acceleration). Returns ``(value, value_and_grad)``:
    ``c -> (objective, (condition, margins))`` and the same with the exact gradient.

    The regressor is a forward derivative (in the inertial parameters); reverse mode through it
    compiles for over ten minutes on a CPU. So the gradient takes each sample's rows' derivative in
    its own pose, rate and acceleration (9 values) by a second forward derivative, and carries the
    condition number's cotangent back to ``c`` through these and the (cheap) Fourier series.
    """
    rows, leading = jnp.asarray(rows), jnp.asarray(leading)

    def sample_rows(q):  # one sample's (pose, vel, acc) -> its rows at the leading columns
        y = load_regressor(params, PlatformMotion(q[None, :3], q[None, 3:6], q[None, 6:]))[0]
        r = y[rows][:, leading]
        return r, r

    def samples(c):
        return jnp.concatenate(motion_of(c), -1)  # (n, 9)

    def log_condition(a):
        cond = scaled_condition(a.reshape(-1, leading.size))
        return jnp.log(cond), cond

    def barrier(c):
        m = _excitation_margins(params, motion_of(c), limits)
        return 10.0 * jnp.sum(jax.nn.relu(1.2 - m) ** 2), m

    def value(c):
        a = jax.vmap(lambda q: sample_rows(q)[0])(samples(c))
        log_cond, cond = log_condition(a)
        penalty, m = barrier(c)
        return log_cond + penalty, (cond, m)

    def value_and_grad(c):
        q, back = jax.vjp(samples, c)
        da, a = jax.vmap(jax.jacfwd(sample_rows, has_aux=True))(q)  # (n, k, b, 9), (n, k, b)
        (log_cond, cond), g_a = jax.value_and_grad(log_condition, has_aux=True)(a)
        (penalty, m), g_barrier = jax.value_and_grad(barrier, has_aux=True)(c)
        (g_c,) = back(jnp.einsum("nkb,nkbj->nj", g_a, da))
        return (log_cond + penalty, (cond, m)), g_c + g_barrier

    return value, value_and_grad


@functools.partial(jax.jit, static_argnames=("duration", "center", "amplitude", "rows", "leading"))
def _excitation_step(params, c, t, limits, *, duration, center, amplitude, rows, leading):
    """:func:`excitation_objective`'s value and gradient at ``c``, one program per shape and rows
    (so a second :func:`excitation_trajectory` of the same sizes compiles nothing)."""

    def motion_of(c):
        return fourier_motion(c, t, duration, center, amplitude)

    return excitation_objective(params, motion_of, rows, leading, limits)[1](c)


@dataclasses.dataclass(frozen=True)
class Excitation:
    """Result of :func:`excitation_trajectory`: the ``motion`` sampled at ``t``, its Fourier
    ``coefficients`` (see :func:`fourier_motion`), the condition numbers of the column-scaled
    stacked base regressor ``condition_before`` / ``condition_after``, the accepted condition
    number per step ``history``, and the ``basis`` whose leading columns were used."""

    motion: PlatformMotion
    t: np.ndarray
    coefficients: np.ndarray
    condition_before: float
    condition_after: float
    history: np.ndarray
    basis: BaseParameters
    duration: float
    center: tuple
    amplitude: tuple


def excitation_trajectory(
    params: RobotParams,
    duration: float = 4.0,
    harmonics: int = 5,
    *,
    samples: int = 100,
    rows="actuator",
    steps: int = 150,
    learning_rate: float = 0.03,
    center=(0.0, 0.0, 0.0),
    amplitude=(0.02, 0.02, 0.2),
    serial_margin: float = 0.3,
    parallel_margin: float = 0.2,
    max_vel=(0.3, 0.3, 2.0),
    max_acc=(3.0, 3.0, 20.0),
    seed: int = 0,
    show_progress: bool | None = None,
) -> Excitation:
    """A finite Fourier series motion (:func:`fourier_motion`) whose coefficients Adam (optax)
    tunes, with exact gradients (:func:`excitation_objective`), to minimise the log condition number of the
    column-scaled stacked base regressor of ``rows`` over ``samples`` samples of one period
    ``duration`` [s].

    Every sample keeps ``u.e >= serial_margin`` on each leg and a normalised parallel margin
    ``>= parallel_margin``, and ``|vel| <= max_vel``, ``|acc| <= max_acc`` per axis (m/s, rad/s;
    m/s^2, rad/s^2): a soft penalty keeps the iterates inside, and a step that leaves the set is
    refused (its step size halved), so the returned motion (the best accepted one) satisfies them.
    The start is a seeded random series, shrunk until it is feasible.
    """
    idx = row_indices(rows)
    dtype = jnp.result_type(params.base_radius)
    t = jnp.linspace(0.0, duration, samples, endpoint=False, dtype=dtype)
    limits = (serial_margin, parallel_margin, jnp.asarray(max_vel, dtype), jnp.asarray(max_acc, dtype))

    def motion_of(c):
        return fourier_motion(c, t, duration, center, amplitude)

    rng = np.random.default_rng(seed)
    c0 = rng.normal(0.0, 1.0, (3, harmonics, 2)) / math.sqrt(harmonics)
    for _ in range(60):  # eager: the library's compiled diagnostics, no program of its own
        if np.all(np.asarray(_excitation_margins(params, motion_of(jnp.asarray(c0, dtype)), limits)) >= 1.0):
            break
        c0 = 0.7 * c0
    else:
        raise ValueError("excitation_trajectory: no feasible start; lower the amplitude or the margins")
    basis = base_parameters_from_regressor(
        np.asarray(load_regressor(params, motion_of(jnp.asarray(c0, dtype)))), idx
    )
    shape = {"duration": float(duration), "center": tuple(map(float, center))}
    shape |= {"amplitude": tuple(map(float, amplitude)), "rows": idx, "leading": tuple(basis.leading)}

    def step_fn(c):
        return _excitation_step(params, c, t, limits, **shape)

    opt = optax.adam(1.0)
    c = jnp.asarray(c0, dtype)
    state = opt.init(c)
    (_, (cond, _)), grad = step_fn(c)
    before = float(cond)
    best_c, best_cond = c, before
    lr = learning_rate
    history = [before]
    for _ in progress(range(steps), total=steps, desc="excitation", enable=show_progress):
        updates, new_state = opt.update(grad, state, c)
        trial = c + lr * updates
        (t_value, (t_cond, t_m)), t_grad = step_fn(trial)
        if np.isfinite(float(t_value)) and np.all(np.asarray(t_m) >= 1.0):
            c, state, grad = trial, new_state, t_grad
            if float(t_cond) < best_cond:
                best_c, best_cond = c, float(t_cond)
        else:
            lr *= 0.5
        history.append(best_cond)
    motion = motion_of(best_c)
    return Excitation(
        motion=PlatformMotion(*(np.asarray(a) for a in motion)),
        t=np.asarray(t),
        coefficients=np.asarray(best_c),
        condition_before=before,
        condition_after=best_cond,
        history=np.asarray(history),
        basis=basis,
        duration=float(duration),
        center=tuple(center),
        amplitude=tuple(amplitude),
    )
