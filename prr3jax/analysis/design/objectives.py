"""What a design is scored by: the loads along a task (:func:`quantities`), the objectives
(:data:`OBJECTIVES`, :data:`OBJECTIVE_FORMULAS`) and the :class:`Constraints` on them, all read
from one evaluation record, and the deflection under a payload's weight
(:func:`weight_deflection`). Imports only the core and :mod:`prr3jax.analysis.stiffness`;
:mod:`.problem` evaluates a problem with them."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp

from ...core.dynamics import inverse_dynamics
from ...core.kinematics import diagnostics, leg_geometry, relative_velocities, stack_legs
from ...core.model import RobotParams
from ...core.motion import PlatformMotion
from ..stiffness import Stiffness, deflection_with_diagnostics

#: The default force limit of ``prr3jax optimize`` (N; :class:`Constraints`' ``force_limit``).
DEFAULT_FORCE_LIMIT = 100.0


class _Quantities(NamedTuple):
    """Per-sample loads of a design over motions (K, N) or still poses (M,), zero where a pose is
    invalid (NaN-free)."""

    valid: jax.Array  # the loads exist (reachable, not singular)
    f10: jax.Array  # (..., 3) actuator forces
    v10: jax.Array  # (..., 3) slider speeds
    f21: jax.Array  # (..., 3) |f21|, joint A2 (slider - rod)
    f32: jax.Array  # (..., 3) |f32|, joint A3 (rod - platform)
    guide: jax.Array  # (..., 3) max(|N1|, |N2|): the guide's bearings at A1 and A2
    axial: jax.Array  # (..., 3) rod compression f32 . e (N; negative in tension)
    reach: jax.Array  # (..., 3) 1 - (dist(A3, guide line) / l2)^2: (u.e)^2 when reachable, < 0 if not
    parallel: jax.Array  # (...) parallel margin, 1 where not every leg reaches
    condition: jax.Array  # (...) condition number of the scaled inverse Jacobian, 1 where invalid
    extent: jax.Array  # (..., 3) max(|A1|, |A2|): the slider's distance from O


def _norm(v):
    sq = jnp.sum(v * v, axis=-1)
    return jnp.where(sq > 0, jnp.sqrt(jnp.where(sq > 0, sq, 1.0)), 0.0)


def quantities(params: RobotParams, motion: PlatformMotion) -> _Quantities:
    """The :class:`_Quantities` of the robot ``params`` at every sample of ``motion``."""
    pose, vel = motion.pose, motion.vel
    loads = inverse_dynamics(params, motion)
    ok = loads.valid
    geo = leg_geometry(params, pose)
    f32 = jnp.where(ok[..., None, None], loads.rod_platform, 0.0)
    e = jnp.stack([stack_legs([g.ex for g in geo]), stack_legs([g.ey for g in geo])], -1)
    # A1 - A0 is along u, so the distance of A3 = G + sigma from the guide line is |(A3 - A1) x u|
    h = stack_legs(
        [((pose[..., 0] + g.sx - g.a1x) * g.uy - (pose[..., 1] + g.sy - g.a1y) * g.ux) / g.l2 for g in geo]
    )
    pm = diagnostics(params, pose).parallel_margin
    n2 = loads.guide_moment / params.slider_length  # guide bearing at A2; at A1: f10y - N2
    guide = jnp.maximum(jnp.abs(loads.guide_normal - n2), jnp.abs(n2))
    # K = diag(1/(u.e)) J_p diag(1, 1, 1/r): slider rates per (x', y', r phi')
    r = params.platform_radius
    rows = [jnp.stack([g.ex, g.ey, (g.sx * g.ey - g.sy * g.ex) / r], -1) / g.ue[..., None] for g in geo]
    k = jnp.where(ok[..., None, None], jnp.stack(rows, -2), jnp.eye(3))
    s = jnp.linalg.svd(k, compute_uv=False)
    a1 = [jnp.stack([g.a1x, g.a1y], -1) for g in geo]
    a2 = [a + g.l1[..., None] * jnp.stack([g.ux, g.uy], -1) for a, g in zip(a1, geo, strict=True)]
    extent = stack_legs([jnp.maximum(_norm(a), _norm(b)) for a, b in zip(a1, a2, strict=True)])
    return _Quantities(
        valid=ok,
        f10=jnp.where(ok[..., None], loads.actuator, 0.0),
        v10=jnp.where(ok[..., None], relative_velocities(params, pose, vel).v10, 0.0),
        f21=_norm(jnp.where(ok[..., None, None], loads.slider_rod, 0.0)),
        f32=_norm(f32),
        guide=jnp.where(ok[..., None], guide, 0.0),
        axial=jnp.sum(jnp.where(ok[..., None, None], f32 * e, 0.0), -1),
        reach=1 - h * h,
        parallel=jnp.where(jnp.isnan(pm), 1.0, pm),
        condition=jnp.where(ok, s[..., 0] / s[..., -1], 1.0),
        extent=jnp.where(ok[..., None], extent, 0.0),
    )


def weight_deflection(params: RobotParams, pose, mass, com, stiffness: Stiffness):
    """The translational deflection ``|(dx, dy)|`` of G (m, ``(M,)``) under the weight of a mass
    ``mass`` (kg) at ``com`` (m, from G in the platform frame) at the poses ``pose`` ``(M, 3)``:
    :func:`~prr3jax.deflection` under ``W = (m g, (R(phi) com) x m g)``, ``g = params.gravity``;
    and whether the balance exists there (no flag). Zero where it does not (NaN-free)."""
    c, s = jnp.cos(pose[..., 2]), jnp.sin(pose[..., 2])
    cx, cy = c * com[0] - s * com[1], s * com[0] + c * com[1]
    fx, fy = mass * params.gravity[0], mass * params.gravity[1]
    wrench = jnp.stack(
        [jnp.broadcast_to(fx, cx.shape), jnp.broadcast_to(fy, cx.shape), cx * fy - cy * fx], -1
    )
    out, _ = deflection_with_diagnostics(params, pose, wrench, stiffness)
    ok = jnp.all(out.flags == 0, -1)
    return _norm(jnp.where(ok[..., None], out.displacement[..., :2], 0.0)), ok


class Evaluation(NamedTuple):
    """What objectives and constraints read: the loads along the task's motions (``q``) and at its
    still workspace poses (``w``, None without a workspace), with the design's own numbers;
    ``deflection``: :func:`weight_deflection` of the payload at the workspace poses (M,), None
    where the problem does not ask for it."""

    t: jax.Array
    q: _Quantities
    w: _Quantities | None
    moving_mass: jax.Array
    base_radius: jax.Array
    area: jax.Array  # rod section
    p_cr: jax.Array  # Euler buckling load pi^2 E I / l2^2 (pinned-pinned)
    deflection: jax.Array | None = None  # |(dx, dy)| of G under the payload's weight (m)

    def both(self, name):
        """Field ``name`` of ``q`` and (when present) ``w``, flattened into one vector."""
        parts = [self.q] if self.w is None else [self.q, self.w]
        return jnp.concatenate([jnp.ravel(getattr(p, name)) for p in parts])


def _peak(x, tau):
    """``max(x)``, or its smooth upper bound ``tau logsumexp(x / tau)`` (within ``tau log x.size``)."""
    x = jnp.ravel(x)
    return jnp.max(x) if tau is None else tau * jax.nn.logsumexp(x / tau)


def energy(e: Evaluation):
    """``sum_k sum_i int |f10_i v10_i| dt`` over the task's motions (trapezoid rule)."""
    return jnp.sum(jnp.trapezoid(jnp.abs(e.q.f10 * e.q.v10), e.t, axis=-2))


def footprint(e: Evaluation, tau):
    """``max(l0, max |A1_i|, |A2_i|)`` over every sample: the circle about O holding the guides'
    anchors and the sliders' travel."""
    return _peak(jnp.concatenate([jnp.ravel(e.base_radius), e.both("extent")]), tau)


#: name -> (unit, f(evaluation, tau), formula); ``tau`` is the smooth-maximum temperature, None
#: for exact. Peaks over "the task" are over every motion sample (``q``); ``_workspace`` ones
#: include the still workspace poses.
OBJECTIVES: dict[str, tuple[str, Callable]] = {
    "peak_actuator_force": ("N", lambda e, tau: _peak(jnp.abs(e.q.f10), tau)),
    "rms_actuator_force": ("N", lambda e, tau: jnp.sqrt(jnp.mean(e.q.f10**2))),
    "actuator_energy": ("J", lambda e, tau: energy(e)),
    "peak_rod_stress": ("Pa", lambda e, tau: _peak(jnp.abs(e.q.axial) / e.area, tau)),
    "buckling_ratio": ("1", lambda e, tau: _peak(e.q.axial / e.p_cr, tau)),
    "peak_bearing_force": ("N", lambda e, tau: _peak(jnp.concatenate([e.q.f21, e.q.f32]), tau)),
    "moving_mass": ("kg", lambda e, tau: e.moving_mass),
    "footprint": ("m", footprint),
    "peak_condition_number": ("1", lambda e, tau: _peak(e.both("condition"), tau)),
    "peak_deflection": ("m", lambda e, tau: _peak(e.deflection, tau)),
}

#: The objectives that read :attr:`Evaluation.deflection` (the problem then computes it).
DEFLECTION_OBJECTIVES = ("peak_deflection",)

#: The formula of each objective (README and ``prr3jax optimize --help`` quote it).
OBJECTIVE_FORMULAS = {
    "peak_actuator_force": "max_{k,n,i} |f10_i| along the task's motions (log-sum-exp while optimising)",
    "rms_actuator_force": "sqrt(mean_{k,n,i} f10_i^2) along the task's motions",
    "actuator_energy": "sum_{k,i} int_0^T |f10_i v10_i| dt (trapezoid) along the task's motions",
    "peak_rod_stress": "max |f32 . e| / A, A the rod tube's section",
    "buckling_ratio": "max (f32 . e) / P_cr, P_cr = pi^2 E I / l2^2 (pinned-pinned Euler)",
    "peak_bearing_force": "max(|f21|, |f32|) along the task's motions",
    "moving_mass": "sum_i (m1_i + m2_i) + m3, the payload not included",
    "footprint": "max(l0, |A1_i|, |A2_i|) over motions and workspace: radius about O of the installation",
    "peak_condition_number": "max cond_2(diag(1/(u_i.e_i)) J_p diag(1, 1, 1/r)) over motions and workspace",
    "peak_deflection": (
        "max |(dx, dy)| of G under the payload's weight over the workspace poses (springs k_a = "
        "actuator_stiffness, k_r = E A / l2)"
    ),
}


@dataclasses.dataclass(frozen=True)
class Constraints:
    """Bounds on the margins and loads over every task sample, leg and (where the problem has one)
    workspace pose; None: not imposed, except ``serial_margin``, which is always imposed because
    it also demands reach. A pytree: which fields are None is its structure, the values are data,
    so problems that differ only in values share compiled code.

    ``serial_margin``: ``|u_i . e_i| >=`` (the smooth measure is ``1 - (dist(A3, guide)/l2)^2``,
    equal to ``(u.e)^2`` in reach and negative beyond); ``parallel_margin``:
    :func:`~prr3jax.diagnostics`' normalised parallel margin ``>=``; ``buckling_factor``: ``P_cr
    >= factor x`` the rod compression; ``max_rod_stress``: ``|f32 . e| / A <=`` [Pa];
    ``force_limit``: ``|f10_i| <=`` [N] along the motions and at the still workspace poses (the
    payload included); ``max_actuator_speed``: ``|v10_i| = |lambda_i'| <=`` [m/s] along the
    motions; ``max_slider_rod_force``, ``max_rod_platform_force``: ``|f21_i|``, ``|f32_i| <=``
    [N] (joints A2 and A3); ``max_guide_force``: ``max(|N1|, |N2|) <=`` [N], the guide's
    bearings at A1 and A2 (``N2 = m10 / l1``, ``N1 = f10y - N2``); ``max_condition``: the
    condition number of ``diag(1/(u.e)) J_p diag(1, 1, 1/r)`` ``<=``; ``max_footprint``: the
    footprint (see ``OBJECTIVE_FORMULAS``) ``<=`` [m]; ``max_moving_mass``: ``sum (m1 + m2) + m3
    <=`` [kg]; ``max_energy``: the actuator energy over the task ``<=`` [J]; ``max_deflection``:
    the translational deflection of G under the payload's weight ``<=`` [m] at every workspace
    pose (:func:`weight_deflection`; actuators of the design's ``actuator_stiffness``, rods of
    ``E A / l2``; it needs a workspace and a payload).
    """

    serial_margin: float = 0.3
    parallel_margin: float | None = 0.2
    buckling_factor: float | None = None
    max_rod_stress: float | None = None
    force_limit: float | None = DEFAULT_FORCE_LIMIT
    max_actuator_speed: float | None = None
    max_slider_rod_force: float | None = None
    max_rod_platform_force: float | None = None
    max_guide_force: float | None = None
    max_condition: float | None = None
    max_footprint: float | None = None
    max_moving_mass: float | None = None
    max_energy: float | None = None
    max_deflection: float | None = None

    def violations(self, e: Evaluation) -> jax.Array:
        """Normalised violations, >= 0, one per sample and constraint (0 where satisfied)."""

        def above(value, limit):  # value <= limit, normalised
            return jnp.maximum(jnp.ravel(value) / limit - 1, 0.0)

        v = [jnp.maximum(1 - e.both("reach") / self.serial_margin**2, 0.0)]
        if self.parallel_margin is not None:
            v.append(jnp.maximum(1 - e.both("parallel") / self.parallel_margin, 0.0))
        if self.buckling_factor is not None:
            v.append(jnp.maximum(self.buckling_factor * e.both("axial") / e.p_cr - 1, 0.0))
        if self.max_rod_stress is not None:
            v.append(above(jnp.abs(e.both("axial")) / e.area, self.max_rod_stress))
        for name, field in (
            ("force_limit", "f10"),
            ("max_slider_rod_force", "f21"),
            ("max_rod_platform_force", "f32"),
            ("max_guide_force", "guide"),
            ("max_condition", "condition"),
        ):
            limit = getattr(self, name)
            if limit is not None:
                v.append(above(jnp.abs(e.both(field)), limit))
        if self.max_actuator_speed is not None:
            v.append(above(jnp.abs(e.q.v10), self.max_actuator_speed))
        if self.max_footprint is not None:
            v.append(above(jnp.concatenate([jnp.ravel(e.base_radius), e.both("extent")]), self.max_footprint))
        if self.max_moving_mass is not None:
            v.append(above(e.moving_mass, self.max_moving_mass))
        if self.max_energy is not None:
            v.append(above(energy(e), self.max_energy))
        if self.max_deflection is not None:
            v.append(above(e.deflection, self.max_deflection))
        return jnp.concatenate(v)


jax.tree_util.register_dataclass(
    Constraints, data_fields=[f.name for f in dataclasses.fields(Constraints)], meta_fields=[]
)
