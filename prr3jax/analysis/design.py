"""Gradient-based design sizing of the 3-PRR robot with optax (issue 5).

A *design* is a dict of scalars (:data:`DESIGN_FIELDS`): geometry shared by the three legs,
the rods' cross-section and material, the platform plate and the slider mass. :func:`design_params`
maps it, differentiably, to :class:`~prr3jax.RobotParams` (the mass model). A :class:`Problem`
picks some fields as variables with bounds, a task (platform motions sampled in time), an
objective (:data:`OBJECTIVES`) and :class:`Constraints`; :func:`optimize` runs optax's Adam on the
variables scaled to [0, 1] by their bounds; :func:`differential_evolution` is the gradient-free
baseline and :func:`sweep` evaluates thousands of designs at once (``jax.vmap``).

Constraint handling: the bounds by projection (clip to [0, 1] after each step), the reach,
serial, parallel, buckling and stress constraints by a smooth quadratic penalty on normalised
violations, summed over the task samples. Iterates may leave the feasible set; the reported
optimum is the best *feasible* iterate (never an infeasible or singular one), so the result of
:func:`optimize` is feasible whenever the start is, which :func:`make_problem` requires.

Evaluations are counted as objective evaluations over the whole task: a forward pass is one, a
gradient step (one forward and one reverse pass) is two.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import threading
from collections.abc import Callable, Mapping, Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from ..core.dynamics import inverse_dynamics
from ..core.errors import UserError
from ..core.kinematics import diagnostics, leg_geometry, relative_velocities, stack_legs
from ..core.model import RobotParams, paper_params, with_payload
from ..core.motion import PAPER_DURATION, PAPER_EXAMPLES, PlatformMotion, paper_motion
from ..core.progress import progress
from .distributed import gather_shares, process_share

__all__ = [
    "DesignError",
    "DESIGN_FIELDS",
    "OBJECTIVES",
    "paper_design",
    "rod_section",
    "design_params",
    "Task",
    "paper_task",
    "Constraints",
    "Problem",
    "make_problem",
    "evaluate",
    "sweep",
    "optimize",
    "OptimizationResult",
    "differential_evolution",
    "Workspace",
    "Payload",
    "DEFAULT_WORKSPACE",
    "DEFAULT_PAYLOAD",
    "DEFAULT_FORCE_LIMIT",
    "WORKSPACE_SAMPLING",
    "DENSE_GRID",
    "OBJECTIVE_FORMULAS",
    "design_from_params",
    "moving_mass",
    "verify_design",
    "describe_verification",
    "describe_requirement",
    "pareto_front",
]

STEEL_DENSITY = 7850.0  # kg/m^3
STEEL_MODULUS = 210e9  # Pa
PLATE_AREA = 3 * math.sqrt(3) / 4  # equilateral plate of edge r sqrt(3): area = PLATE_AREA r^2


class DesignError(UserError, ValueError):
    """A bad design problem (unknown name, empty bounds, infeasible start); the message names it."""


def _is_number(value) -> bool:
    return isinstance(value, int | float | np.number) and not isinstance(value, bool)


def _config_numbers(what: str, values, count: int) -> list[float]:
    """``values`` as ``count`` floats, or a :class:`DesignError` naming ``what``."""
    values = list(values) if isinstance(values, list | tuple | np.ndarray) else [values]
    if len(values) != count or not all(_is_number(v) for v in values):
        raise DesignError(f"{what}: expected {count} number(s), got {values!r}")
    return [float(v) for v in values]


# -- mass model ---------------------------------------------------------------------------------


def paper_design() -> dict[str, float]:
    """The paper's robot as a design: steel tube rods of 40 mm outer diameter with the wall that
    gives ``m2 = 1.5`` kg, a steel plate of the thickness that gives ``m3 = 3`` kg."""
    r, l2, d = 0.1, 0.2, 0.04
    area = 1.5 / (STEEL_DENSITY * l2)
    return {
        "base_radius": 0.3,
        "platform_radius": r,
        "slider_length": r * math.sqrt(3),
        "rod_length": l2,
        "rod_outer_diameter": d,
        "rod_wall": (d - math.sqrt(d * d - 4 * area / math.pi)) / 2,
        "rod_density": STEEL_DENSITY,
        "rod_modulus": STEEL_MODULUS,
        "plate_thickness": 3.0 / (STEEL_DENSITY * PLATE_AREA * r * r),
        "plate_density": STEEL_DENSITY,
        "slider_mass": 1.0,
    }


DESIGN_FIELDS = tuple(paper_design())


def rod_section(design: Mapping) -> tuple[jax.Array, jax.Array]:
    """Area and second moment of area of the rod's tube (solid bar when ``rod_wall >= d/2``)."""
    d = jnp.asarray(design["rod_outer_diameter"])
    di = jnp.maximum(d - 2 * design["rod_wall"], 0.0)
    return math.pi / 4 * (d**2 - di**2), math.pi / 64 * (d**4 - di**4)


def design_params(design: Mapping, base: RobotParams | None = None) -> RobotParams:
    """The mass model: ``RobotParams`` of a design, differentiable in every design field.

    Rod: ``m2 = rho A l2``, centre ``c2 = l2/2``, ``J2 = m2 l2^2/12`` (slender bar about its
    centre; the section's own term ``m2 d^2/16`` is neglected). Plate: equilateral of edge
    ``a = r sqrt(3)``, ``m3 = rho t (sqrt(3)/4) a^2``, ``J3 = m3 a^2/12 = m3 r^2/4`` about its
    centre of mass. Slider: given mass, centre ``c1 = l1/2``. The fields a design does not size
    (angles, gravity, ``platform_com``, ``working_modes``, ``allow_outside_com``) come from
    ``base`` (default :func:`~prr3jax.paper_params`), e.g. a robot read from a params file; a
    payload is added on top with :func:`~prr3jax.with_payload`.
    """
    unknown = set(design) - set(DESIGN_FIELDS)
    if unknown:
        raise DesignError(f"unknown design field(s) {sorted(unknown)}; known: {', '.join(DESIGN_FIELDS)}")
    missing = [name for name in DESIGN_FIELDS if name not in design]
    if missing:
        raise DesignError(
            f"design_params: missing design field(s) {', '.join(missing)}; a design names every field "
            "of DESIGN_FIELDS (start from {**paper_design(), ...})"
        )
    base = paper_params() if base is None else base
    r, l1, l2 = design["platform_radius"], design["slider_length"], design["rod_length"]
    m2 = design["rod_density"] * rod_section(design)[0] * l2
    m3 = design["plate_density"] * design["plate_thickness"] * PLATE_AREA * r**2
    ones = jnp.ones(3)
    return base.replace(
        base_radius=design["base_radius"],
        platform_radius=r,
        slider_length=l1 * ones,
        rod_length=l2 * ones,
        slider_mass=design["slider_mass"] * ones,
        slider_com=l1 / 2 * ones,
        rod_mass=m2 * ones,
        rod_com=l2 / 2 * ones,
        rod_inertia=m2 * l2**2 / 12 * ones,
        platform_mass=m3,
        platform_inertia=m3 * r**2 / 4,
    )


def design_from_params(params: RobotParams, *, rod_outer_diameter: float = 0.04) -> dict[str, float]:
    """The design whose mass model gives the geometry and masses of ``params`` (three equal legs):
    its lengths and slider mass, a steel tube of ``rod_outer_diameter`` with the wall that gives
    ``rod_mass``, a steel plate of the thickness that gives ``platform_mass`` (the inertias then
    follow the mass model). ``design_from_params(paper_params()) == paper_design()``."""
    values = {}
    for name in ("slider_length", "rod_length", "slider_mass", "rod_mass"):
        leg = np.asarray(getattr(params, name), dtype=float)
        if leg.shape != (3,) or not np.allclose(leg, leg[0], rtol=1e-12, atol=0):
            raise DesignError(
                f"design from params: {name} = {leg.tolist()} differs between legs (or is a stack of "
                "designs); the mass model sizes three identical legs"
            )
        values[name] = float(leg[0])
    r, l2, d = float(params.platform_radius), values["rod_length"], rod_outer_diameter
    area = values["rod_mass"] / (STEEL_DENSITY * l2)
    if not 0 < area <= math.pi * d * d / 4:
        raise DesignError(
            f"design from params: rod_mass = {values['rod_mass']:g} kg does not fit a steel tube of "
            f"{d * 1e3:g} mm over {l2:g} m"
        )
    return {
        "base_radius": float(params.base_radius),
        "platform_radius": r,
        "slider_length": values["slider_length"],
        "rod_length": l2,
        "rod_outer_diameter": d,
        "rod_wall": (d - math.sqrt(d * d - 4 * area / math.pi)) / 2,
        "rod_density": STEEL_DENSITY,
        "rod_modulus": STEEL_MODULUS,
        "plate_thickness": float(params.platform_mass) / (STEEL_DENSITY * PLATE_AREA * r * r),
        "plate_density": STEEL_DENSITY,
        "slider_mass": values["slider_mass"],
    }


def moving_mass(params: RobotParams) -> jax.Array:
    """``sum_i (m1_i + m2_i) + m3``: the mass the actuators move (kg), the payload not included."""
    return jnp.sum(params.slider_mass, -1) + jnp.sum(params.rod_mass, -1) + params.platform_mass


# -- task, requirement, loads and objectives ----------------------------------------------------


def _traced(*values) -> bool:
    """A record rebuilt by JAX from its leaves (arrays, tracers, placeholders): not checked again."""
    leaves = jax.tree.leaves(values, is_leaf=lambda v: v is None)
    return any(isinstance(v, jax.Array | jax.core.Tracer) or type(v) is object or v is None for v in leaves)


@dataclasses.dataclass(frozen=True)
class Workspace:
    """A required workspace: every pose ``(x, y, phi)`` with ``(x, y)`` in the disc of ``center``
    (m) and ``radius`` (m) and ``phi`` in ``[phi[0], phi[1]]`` (rad) must be reachable with the
    problem's margins and carry the payload statically within the force limit.

    The optimiser sees it at :meth:`poses` (the centre, ``rings`` concentric circles, ``phis``
    orientations); :func:`verify_design` checks it on a dense grid of the same form."""

    center: tuple[float, float] = (0.0, 0.0)
    radius: float = 0.05
    phi: tuple[float, float] = (-math.pi / 12, math.pi / 12)

    def __post_init__(self):
        if _traced(self.center, self.radius, self.phi):
            return
        center = _config_numbers("workspace center", self.center, 2)
        (radius,) = _config_numbers("workspace radius", self.radius, 1)
        phi = _config_numbers("workspace phi", self.phi, 2)
        if not all(np.isfinite(center + phi)) or not (np.isfinite(radius) and radius >= 0):
            raise DesignError(f"workspace: expected finite numbers and radius >= 0, got {self}")
        if not phi[0] <= phi[1]:
            raise DesignError(f"workspace: phi = [{phi[0]:g}, {phi[1]:g}] rad is inverted")
        object.__setattr__(self, "center", tuple(center))
        object.__setattr__(self, "radius", radius)
        object.__setattr__(self, "phi", tuple(phi))

    def poses(self, rings: int = 2, points: int = 24, phis: int = 5) -> np.ndarray:  # WORKSPACE_SAMPLING
        """Sample poses ``(M, 3)``: the centre and ``rings`` circles of radii ``k R / rings`` with
        ``max(3, round(points k / rings))`` equally spaced points each, at ``phis`` equally spaced
        orientations over ``phi`` (the ends included)."""
        xy = [np.zeros((1, 2))]
        for k in range(1, rings + 1):
            n = max(3, round(points * k / rings))
            a = 2 * np.pi * np.arange(n) / n
            xy.append(self.radius * k / rings * np.stack([np.cos(a), np.sin(a)], -1))
        xy = np.concatenate(xy) + np.asarray(self.center)
        phi = np.linspace(*self.phi, phis) if phis > 1 else np.array([np.mean(self.phi)])
        xy, phi = np.repeat(xy, len(phi), 0), np.tile(phi, len(xy))
        return np.concatenate([xy, phi[:, None]], -1)

    def record(self) -> dict:
        return {"center": list(self.center), "radius": self.radius, "phi": list(self.phi)}


@dataclasses.dataclass(frozen=True)
class Payload:
    """A rigid payload on the platform (:func:`~prr3jax.with_payload`): ``mass`` (kg), ``com``
    (m, from G in the platform frame) and ``inertia`` (kg m^2, about its own centre of mass)."""

    mass: float
    com: tuple[float, float] = (0.0, 0.0)
    inertia: float = 0.0

    def __post_init__(self):
        if _traced(self.mass, self.com, self.inertia):
            return
        (mass,) = _config_numbers("payload mass", self.mass, 1)
        com = _config_numbers("payload com", self.com, 2)
        (inertia,) = _config_numbers("payload inertia", self.inertia, 1)
        if not (np.isfinite(mass) and mass >= 0 and np.isfinite(inertia) and inertia >= 0):
            raise DesignError(f"payload: mass and inertia must be finite and >= 0, got {self}")
        if not all(np.isfinite(com)):
            raise DesignError(f"payload: com must be finite, got {self.com}")
        object.__setattr__(self, "mass", mass)
        object.__setattr__(self, "com", tuple(com))
        object.__setattr__(self, "inertia", inertia)

    def record(self) -> dict:
        return {"mass": self.mass, "com": list(self.com), "inertia": self.inertia}


# Records of the requirement are pytrees of their numbers, so problems that differ only in the
# workspace or payload values share compiled code (the checks above run on concrete values only).
for _record in (Workspace, Payload):
    jax.tree_util.register_dataclass(
        _record, data_fields=[f.name for f in dataclasses.fields(_record)], meta_fields=[]
    )


#: How the optimiser samples a workspace (:meth:`Workspace.poses`' defaults): 37 points x 5 angles.
WORKSPACE_SAMPLING = {"rings": 2, "points": 24, "phis": 5}

#: The default requirement of ``prr3jax optimize``: a disc of 5 cm radius about the centre over
#: +-15 degrees, a 2 kg payload 2 cm off G, every actuator force within 100 N.
DEFAULT_WORKSPACE = Workspace()
DEFAULT_PAYLOAD = Payload(2.0, (0.02, 0.0), 0.005)
DEFAULT_FORCE_LIMIT = 100.0


class Task(NamedTuple):
    """Platform motions sampled at times ``t`` (N,): ``motion`` fields are (K, N, 3);
    ``workspace``: static poses (M, 3) (zero rates) the robot must hold, or None."""

    t: jax.Array
    motion: PlatformMotion
    workspace: PlatformMotion | None = None


def paper_task(
    samples: int = 61,
    examples: Sequence[str] = ("translation", "rotation"),
    workspace: Workspace | None = None,
    **sampling,
) -> Task:
    """The paper's example motions (eq. 3) at ``samples`` equally spaced times over 0..3 s, and
    the poses of ``workspace`` (``sampling``: :meth:`Workspace.poses`' arguments) held still."""
    if samples < 2:
        raise DesignError(f"task: samples must be >= 2, got {samples}")
    for name in examples:
        if name not in PAPER_EXAMPLES:
            raise DesignError(f"task: unknown example {name!r}; expected one of {sorted(PAPER_EXAMPLES)}")
    if not examples:
        raise DesignError("task: no examples")
    t = jnp.linspace(0.0, PAPER_DURATION, samples)
    motions = [paper_motion(t, name) for name in examples]
    still = None
    if workspace is not None:
        pose = jnp.asarray(workspace.poses(**sampling))
        still = PlatformMotion(pose, jnp.zeros_like(pose), jnp.zeros_like(pose))
    return Task(t, PlatformMotion(*(jnp.stack(parts) for parts in zip(*motions, strict=True))), still)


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


def _quantities(params: RobotParams, motion: PlatformMotion) -> _Quantities:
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


def _task_quantities(params: RobotParams, task: Task):
    """:func:`_quantities` along the motions ``(K, N)`` and at the still poses ``(M,)``, from one
    batch of ``K N + M`` poses (one program to compile, not two)."""
    shape = task.motion.pose.shape[:-1]
    if task.workspace is None:
        return _quantities(params, task.motion), None
    flat = PlatformMotion(
        *(jnp.concatenate([a.reshape(-1, 3), b]) for a, b in zip(task.motion, task.workspace, strict=True))
    )
    both = _quantities(params, flat)
    n = math.prod(shape)
    q = jax.tree.map(lambda a: a[:n].reshape(shape + a.shape[1:]), both)
    return q, jax.tree.map(lambda a: a[n:], both)


class _Evaluation(NamedTuple):
    """What objectives and constraints read: the loads along the task's motions (``q``) and at its
    still workspace poses (``w``, None without a workspace), with the design's own numbers."""

    t: jax.Array
    q: _Quantities
    w: _Quantities | None
    moving_mass: jax.Array
    base_radius: jax.Array
    area: jax.Array  # rod section
    p_cr: jax.Array  # Euler buckling load pi^2 E I / l2^2 (pinned-pinned)

    def both(self, name):
        """Field ``name`` of ``q`` and (when present) ``w``, flattened into one vector."""
        parts = [self.q] if self.w is None else [self.q, self.w]
        return jnp.concatenate([jnp.ravel(getattr(p, name)) for p in parts])


def _peak(x, tau):
    """``max(x)``, or its smooth upper bound ``tau logsumexp(x / tau)`` (within ``tau log x.size``)."""
    x = jnp.ravel(x)
    return jnp.max(x) if tau is None else tau * jax.nn.logsumexp(x / tau)


def _energy(e: _Evaluation):
    """``sum_k sum_i int |f10_i v10_i| dt`` over the task's motions (trapezoid rule)."""
    return jnp.sum(jnp.trapezoid(jnp.abs(e.q.f10 * e.q.v10), e.t, axis=-2))


def _footprint(e: _Evaluation, tau):
    """``max(l0, max |A1_i|, |A2_i|)`` over every sample: the circle about O holding the guides'
    anchors and the sliders' travel."""
    return _peak(jnp.concatenate([jnp.ravel(e.base_radius), e.both("extent")]), tau)


#: name -> (unit, f(evaluation, tau), formula); ``tau`` is the smooth-maximum temperature, None
#: for exact. Peaks over "the task" are over every motion sample (``q``); ``_workspace`` ones
#: include the still workspace poses.
OBJECTIVES: dict[str, tuple[str, Callable]] = {
    "peak_actuator_force": ("N", lambda e, tau: _peak(jnp.abs(e.q.f10), tau)),
    "rms_actuator_force": ("N", lambda e, tau: jnp.sqrt(jnp.mean(e.q.f10**2))),
    "actuator_energy": ("J", lambda e, tau: _energy(e)),
    "peak_rod_stress": ("Pa", lambda e, tau: _peak(jnp.abs(e.q.axial) / e.area, tau)),
    "buckling_ratio": ("1", lambda e, tau: _peak(e.q.axial / e.p_cr, tau)),
    "peak_bearing_force": ("N", lambda e, tau: _peak(jnp.concatenate([e.q.f21, e.q.f32]), tau)),
    "moving_mass": ("kg", lambda e, tau: e.moving_mass),
    "footprint": ("m", _footprint),
    "peak_condition_number": ("1", lambda e, tau: _peak(e.both("condition"), tau)),
}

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
    <=`` [kg]; ``max_energy``: the actuator energy over the task ``<=`` [J].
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

    def violations(self, e: _Evaluation) -> jax.Array:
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
            v.append(above(_energy(e), self.max_energy))
        return jnp.concatenate(v)


jax.tree_util.register_dataclass(
    Constraints, data_fields=[f.name for f in dataclasses.fields(Constraints)], meta_fields=[]
)


# -- the problem ----------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class Problem:
    """Minimise ``objective`` over ``variables`` within ``[lower, upper]``, the other design fields
    fixed at ``design``, under ``constraints``, over ``task``, the robot built on ``base``
    (:func:`design_params`) and carrying ``payload`` (None: none).

    ``temperature`` is the smooth maximum's, relative to ``scale`` (the exact objective of the
    initial design): ``tau = temperature x scale`` in ``tau logsumexp(f / tau)``, which exceeds
    the exact peak by at most ``tau log(samples)``; ``penalty`` weighs the sum of squared
    normalised violations against the objective divided by ``scale``. A pytree (names, objective
    and task description static), so problems of one structure share compiled code.
    """

    variables: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    design: dict[str, float]
    task: Task
    task_spec: tuple = ()
    objective: str = "peak_actuator_force"
    constraints: Constraints = Constraints()
    temperature: float = 0.005
    penalty: float = 100.0
    scale: float = 1.0
    base: RobotParams = dataclasses.field(default_factory=paper_params)
    payload: Payload | None = None
    workspace: Workspace | None = None

    @property
    def initial(self) -> np.ndarray:
        return np.array([self.design[n] for n in self.variables])

    def bounds_of(self, name: str) -> tuple[float, float]:
        i = self.variables.index(name)
        return float(self.lower[i]), float(self.upper[i])

    def to_unit(self, x):
        return (x - self.lower) / (self.upper - self.lower)

    def from_unit(self, z):
        return self.lower + z * (self.upper - self.lower)

    def full_design(self, x) -> dict:
        return {**self.design, **{n: x[..., i] for i, n in enumerate(self.variables)}}

    def robot(self, x) -> RobotParams:
        """The robot of variables ``x``, without the payload."""
        return design_params(self.full_design(x), self.base)

    def loaded(self, x) -> RobotParams:
        """The robot of variables ``x`` carrying the payload."""
        robot = self.robot(x)
        if self.payload is None:
            return robot
        p = self.payload
        return with_payload(robot, p.mass, p.com, p.inertia)


_DYNAMIC = (
    "lower",
    "upper",
    "design",
    "task",
    "constraints",
    "temperature",
    "penalty",
    "scale",
    "base",
    "payload",
    "workspace",
)
_STATIC = ("variables", "task_spec", "objective")
jax.tree_util.register_dataclass(Problem, data_fields=list(_DYNAMIC), meta_fields=list(_STATIC))


def evaluate(problem: Problem, x) -> dict[str, jax.Array]:
    """Exact objective, smooth objective, peak actuator force, margins and feasibility at ``x``
    (physical variable values, ``(n,)``); pure, so ``jax.jit`` / ``jax.vmap`` apply. Loads are
    those of the robot carrying the payload; ``moving_mass`` is the robot's own."""
    design = problem.full_design(x)
    robot = design_params(design, problem.base)
    loaded = problem.loaded(x)
    task = problem.task
    area, inertia = rod_section(design)
    q, w = _task_quantities(loaded, task)
    e = _Evaluation(
        t=task.t,
        q=q,
        w=w,
        moving_mass=moving_mass(robot),
        base_radius=robot.base_radius,
        area=area,
        p_cr=math.pi**2 * design["rod_modulus"] * inertia / design["rod_length"] ** 2,
    )
    f = OBJECTIVES[problem.objective][1]
    v = problem.constraints.violations(e)
    reach = e.both("reach")
    serial = jnp.sign(reach) * jnp.sqrt(jnp.abs(reach))
    valid = jnp.all(e.q.valid) & (True if e.w is None else jnp.all(e.w.valid))
    still = jnp.zeros(()) if e.w is None else jnp.max(jnp.abs(e.w.f10))
    return {
        "objective": f(e, None),
        "smooth_objective": f(e, problem.temperature * problem.scale),
        "peak_actuator_force": jnp.max(jnp.abs(e.q.f10)),
        "peak_workspace_force": still,
        "violation": jnp.max(v),
        "penalty": jnp.sum(v * v),
        "valid": valid,
        "feasible": valid & (jnp.max(v) <= 0),
        "min_serial_margin": jnp.min(serial),
        "min_parallel_margin": jnp.min(e.both("parallel")),
        "max_buckling_ratio": jnp.max(e.both("axial") / e.p_cr),
        "peak_rod_stress": jnp.max(jnp.abs(e.both("axial")) / e.area),
        "rod_mass": robot.rod_mass[0],
        "moving_mass": e.moving_mass,
        "actuator_energy": _energy(e),
        "peak_actuator_speed": jnp.max(jnp.abs(e.q.v10)),
        "peak_slider_rod_force": jnp.max(e.both("f21")),
        "peak_rod_platform_force": jnp.max(e.both("f32")),
        "peak_guide_force": jnp.max(e.both("guide")),
        "max_condition_number": jnp.max(e.both("condition")),
        "footprint": _footprint(e, None),
    }


def _evaluate_unit(problem: Problem, z):
    return evaluate(problem, problem.from_unit(z))


def _loss(problem: Problem, z):
    """Smooth objective / scale + penalty, and the metrics, at scaled variables ``z``."""
    m = _evaluate_unit(problem, z)
    return m["smooth_objective"] / problem.scale + problem.penalty * m["penalty"], m


#: XLA's quick settings (as ``JAX_DISABLE_MOST_OPTIMIZATIONS``) for the evaluations run once per
#: problem (:func:`make_problem`'s, the last iterate's, :func:`verify_design`'s).
_RUN_ONCE = {"xla_backend_optimization_level": 0, "xla_llvm_disable_expensive_passes": True}
_evaluate_jit = jax.jit(evaluate, compiler_options=_RUN_ONCE)


@functools.partial(jax.jit, static_argnames="batch_size")
def _evaluate_many(problem: Problem, xs, batch_size: int = 512):
    return jax.lax.map(lambda x: evaluate(problem, x), xs, batch_size=min(batch_size, xs.shape[0]))


def sweep(
    problem: Problem, designs, batch_size: int = 512, *, all_processes: bool | None = None
) -> dict[str, np.ndarray]:
    """:func:`evaluate` at each row of ``designs`` ((M, n), physical values), vmapped in batches
    of ``batch_size`` designs; returns NumPy arrays (M,) by metric name.

    ``all_processes`` (``None``: when ``jax.process_count() > 1``, i.e. under
    ``jax.distributed``): every process, called with the same arguments, evaluates a contiguous
    share of the batches and every process returns all M rows, bit-identical to one process
    (:mod:`prr3jax.distributed`); ``False`` evaluates every design on the calling process."""
    if isinstance(batch_size, bool) or not isinstance(batch_size, int | np.integer) or batch_size < 1:
        raise DesignError(f"sweep: batch_size must be a whole number >= 1, got {batch_size!r}")
    designs = jnp.atleast_2d(jnp.asarray(designs, dtype=jnp.zeros(()).dtype))
    if designs.shape[-1] != len(problem.variables):
        raise DesignError(
            f"sweep: designs must have shape (M, {len(problem.variables)}), got {designs.shape}"
        )
    bad = ~(np.isfinite(np.asarray(designs)) & (np.asarray(designs) > 0))
    if bad.any():
        row, col = (int(i) for i in np.argwhere(bad)[0])
        raise DesignError(
            f"sweep: design {row}: {problem.variables[col]} = {float(designs[row, col])!r} is not physical "
            "(every design field must be finite and > 0)"
        )
    if all_processes is None:
        all_processes = jax.process_count() > 1
    if all_processes:
        out = _sweep_shared(problem, designs, min(batch_size, designs.shape[0]))
    else:
        out = {k: np.asarray(v) for k, v in _evaluate_many(problem, designs, batch_size=batch_size).items()}
    for key in ("objective", "smooth_objective", "peak_actuator_force"):  # no number for a design
        out[key] = np.where(out["valid"], out[key], np.nan)  # that cannot follow its whole task
    return out


def _sweep_shared(problem: Problem, designs, batch: int) -> dict[str, np.ndarray]:
    """:func:`sweep` split among the processes in whole batches of the one-process layout (so
    each design is evaluated by the same program as on one process), gathered on every process."""
    m = designs.shape[0]
    rows = [
        (min(s.start * batch, m), min(s.stop * batch, m))
        for s in (process_share(-(-m // batch), p) for p in range(jax.process_count()))
    ]
    lo, hi = rows[jax.process_index()]
    if hi > lo:
        mine = jax.device_get(_evaluate_many(problem, designs[lo:hi], batch_size=batch))
    else:  # an empty share still takes part in the gather
        shapes = jax.eval_shape(lambda x: evaluate(problem, x), designs[0])
        mine = {k: np.empty((0,) + s.shape, s.dtype) for k, s in shapes.items()}
    return gather_shares(mine, [b - a for a, b in rows])


def _check_bounds(variables: Mapping) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
    if not variables:
        raise DesignError("no design variables")
    for name, bounds in variables.items():
        if name not in DESIGN_FIELDS:
            close = difflib.get_close_matches(name, DESIGN_FIELDS, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else f"; known: {', '.join(DESIGN_FIELDS)}"
            raise DesignError(f"unknown design variable {name!r}{hint}")
        lo, hi = _config_numbers(f"bounds of design variable {name!r}", bounds, 2)
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise DesignError(f"design variable {name!r}: bounds [{lo:g}, {hi:g}] are empty or inverted")
        if lo <= 0:
            raise DesignError(
                f"design variable {name!r}: bounds [{lo:g}, {hi:g}] must be > 0 (every design field is "
                "a positive length, density, modulus or mass)"
            )
    arr = np.array([[float(b) for b in v] for v in variables.values()])
    return tuple(variables), arr[:, 0], arr[:, 1]


def make_problem(
    variables: Mapping[str, Sequence[float] | None] | Sequence[str] = (
        "base_radius",
        "platform_radius",
        "slider_length",
        "rod_length",
        "rod_outer_diameter",
    ),
    *,
    objective: str = "peak_actuator_force",
    constraints: Constraints = Constraints(),
    design: Mapping[str, float] | None = None,
    samples: int = 61,
    examples: Sequence[str] = ("translation", "rotation"),
    temperature: float = 0.005,
    penalty: float = 100.0,
    workspace: Workspace | Mapping | None = DEFAULT_WORKSPACE,
    payload: Payload | Mapping | None = DEFAULT_PAYLOAD,
    params: RobotParams | None = None,
    workspace_sampling: Mapping | None = None,
) -> Problem:
    """A checked :class:`Problem`. ``variables``: names (bounds ``[0.6 x, 1.4 x]`` of the initial
    value) or ``name -> [lower, upper]`` (None for the default). ``design`` overrides fields of
    the start: :func:`paper_design`, or :func:`design_from_params` of ``params`` (a robot from a
    params file, whose angles, gravity, ``platform_com`` and working modes the design keeps).
    ``workspace`` (:class:`Workspace` or its fields; None: none) and ``payload``
    (:class:`Payload` or its fields; None: none) are the requirement, with ``constraints``
    (its margins and ``force_limit``); ``workspace_sampling``: :meth:`Workspace.poses`' arguments.
    Raises :class:`DesignError` (a ``ValueError``) naming an unknown variable or objective, empty
    bounds, or the constraint an infeasible start violates."""
    workspace = _as_record(Workspace, workspace, "workspace")
    payload = _as_record(Payload, payload, "payload")
    if params is not None and not isinstance(params, RobotParams):
        raise DesignError(f"params: expected prr3jax.RobotParams, got {type(params).__name__}")
    robot = paper_params() if params is None else params
    base = paper_design() if params is None else design_from_params(params)
    if design is not None and not isinstance(design, Mapping):
        raise DesignError(f"design: expected a mapping of design field -> value, got {design!r}")
    for name, value in (design or {}).items():
        if name not in DESIGN_FIELDS:
            raise DesignError(f"unknown design field {name!r}; known: {', '.join(DESIGN_FIELDS)}")
        (base[name],) = _config_numbers(f"design field {name!r}", [value], 1)
        if not (np.isfinite(base[name]) and base[name] > 0):
            raise DesignError(
                f"design field {name!r}: expected a finite number > 0 (a positive length, density, "
                f"modulus or mass), got {value!r}"
            )
    for name, value in (("temperature", temperature), ("penalty", penalty)):
        if not (_is_number(value) and np.isfinite(value) and value > 0):
            raise DesignError(f"{name}: expected a finite number > 0, got {value!r}")
    if isinstance(examples, str) or not isinstance(examples, Sequence):
        raise DesignError(
            f"examples: expected a list of example names (e.g. ['translation']), got {examples!r}"
        )
    constraints = _as_constraints(constraints)
    if isinstance(variables, str | bytes) or not isinstance(variables, Mapping | Sequence):
        raise DesignError(
            "variables: expected a sequence of design field names or a mapping name -> [lower, upper], "
            f"got {variables!r}"
            + (f" (for one variable write [{variables!r}])" if isinstance(variables, str) else "")
        )
    if not isinstance(variables, Mapping):
        for name in variables:
            if not isinstance(name, str):
                raise DesignError(f"variables: expected design field names, got {name!r}")
        variables = dict.fromkeys(variables)
    for name in variables:
        if name not in DESIGN_FIELDS:
            _check_bounds({name: (0, 1)})
    variables = {n: (0.6 * base[n], 1.4 * base[n]) if b is None else b for n, b in variables.items()}
    names, lower, upper = _check_bounds(variables)
    if objective not in OBJECTIVES:
        raise DesignError(f"unknown objective {objective!r}; expected one of {', '.join(OBJECTIVES)}")
    if not isinstance(samples, int | np.integer) or isinstance(samples, bool):
        raise DesignError(f"samples must be a whole number >= 2, got {samples!r}")
    for field in dataclasses.fields(constraints):
        value = getattr(constraints, field.name)
        if value is None and field.name == "serial_margin":
            raise DesignError(
                "constraint serial_margin is always imposed (it also demands reach): give a number > 0"
            )
        if value is not None and not (_is_number(value) and np.isfinite(value) and value > 0):
            raise DesignError(f"constraint {field.name} must be a positive number, got {value!r}")
    sampling = dict(workspace_sampling or {})
    unknown = set(sampling) - {"rings", "points", "phis"}
    if unknown:
        raise DesignError(
            f"workspace_sampling: unknown key(s) {sorted(unknown)}; expected rings, points, phis"
        )
    problem = Problem(
        names,
        lower,
        upper,
        base,
        paper_task(samples, tuple(examples), workspace, **sampling),
        (("examples", tuple(examples)), ("samples", samples), ("sampling", tuple(sorted(sampling.items())))),
        objective,
        constraints,
        temperature,
        penalty,
        base=robot,
        payload=payload,
        workspace=workspace,
    )
    x0 = problem.initial
    outside = [n for n, v, lo, hi in zip(names, x0, lower, upper, strict=True) if not lo <= v <= hi]
    if outside:
        raise DesignError(f"the initial design lies outside the bounds of {', '.join(outside)}")
    m = jax.device_get(_evaluate_jit(problem, jnp.asarray(x0)))
    if not m["feasible"]:
        raise DesignError(f"the initial design is infeasible: {_describe_infeasible(problem, m)}")
    return dataclasses.replace(problem, scale=float(m["objective"]))


def _as_record(kind, value, what):
    """``value`` as a :class:`Workspace` / :class:`Payload` (given one, a mapping of its fields, or None)."""
    if value is None or isinstance(value, kind):
        return value
    names = [f.name for f in dataclasses.fields(kind)]
    if not isinstance(value, Mapping):
        raise DesignError(
            f"{what}: expected prr3jax.design.{kind.__name__} or a mapping of {', '.join(names)}"
        )
    unknown = [k for k in value if k not in names]
    if unknown:
        raise DesignError(f"{what}: unknown key {unknown[0]!r}; expected {', '.join(names)}")
    return kind(**value)


def _as_constraints(constraints) -> Constraints:
    """A :class:`Constraints`, or a mapping of its fields (unknown names are refused)."""
    if isinstance(constraints, Constraints):
        return constraints
    names = [f.name for f in dataclasses.fields(Constraints)]
    if not isinstance(constraints, Mapping):
        raise DesignError(
            f"constraints: expected prr3jax.Constraints or a mapping of {', '.join(names)}, "
            f"got {constraints!r}"
        )
    for key in constraints:
        if key not in names:
            close = difflib.get_close_matches(str(key), names, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise DesignError(
                f"constraints: unknown constraint {key!r}{hint}; expected one of {', '.join(names)}"
            )
    return Constraints(**constraints)


def _describe_infeasible(problem: Problem, m) -> str:
    c = problem.constraints
    why = []
    if m["min_serial_margin"] <= 0:
        why.append("a task or workspace pose is out of reach")
    elif m["min_serial_margin"] < c.serial_margin:
        why.append(f"serial_margin {m['min_serial_margin']:.4g} < {c.serial_margin:g}")
    if c.parallel_margin is not None and m["min_parallel_margin"] < c.parallel_margin:
        why.append(f"parallel_margin {m['min_parallel_margin']:.4g} < {c.parallel_margin:g}")
    if c.buckling_factor is not None and m["max_buckling_ratio"] * c.buckling_factor > 1:
        why.append(
            f"buckling_factor: P_cr / compression = {1 / m['max_buckling_ratio']:.4g} < {c.buckling_factor:g}"
        )
    if c.max_rod_stress is not None and m["peak_rod_stress"] > c.max_rod_stress:
        why.append(f"max_rod_stress: {m['peak_rod_stress']:.4g} Pa > {c.max_rod_stress:g} Pa")
    if c.force_limit is not None:
        peak = max(float(m["peak_actuator_force"]), float(m["peak_workspace_force"]))
        if peak > c.force_limit:
            why.append(f"force_limit: peak |f10| {peak:.4g} N > {c.force_limit:g} N")
    for name, metric, unit in _LIMITS:
        limit = getattr(c, name)
        if limit is not None and m[metric] > limit:
            why.append(f"{name}: {metric} {m[metric]:.4g} {unit} > {limit:g} {unit}")
    return "; ".join(why) or "a task pose is singular"


#: Constraint -> (the metric of :func:`evaluate` it bounds, unit), for messages and summaries.
_LIMITS = (
    ("max_actuator_speed", "peak_actuator_speed", "m/s"),
    ("max_slider_rod_force", "peak_slider_rod_force", "N"),
    ("max_rod_platform_force", "peak_rod_platform_force", "N"),
    ("max_guide_force", "peak_guide_force", "N"),
    ("max_condition", "max_condition_number", ""),
    ("max_footprint", "footprint", "m"),
    ("max_moving_mass", "moving_mass", "kg"),
    ("max_energy", "actuator_energy", "J"),
)


# -- verification on a dense grid ---------------------------------------------------------------

#: The dense grid :func:`verify_design` checks a design on: 20 rings (radius steps of R/20) with 6 k
#: points on ring k (arc steps <= 2 pi R / 120), 21 orientations, 301 time samples per motion.
DENSE_GRID = {"rings": 20, "points": 120, "phis": 21, "samples": 301}


def _dense_problem(problem: Problem, grid: dict) -> Problem:
    """``problem`` with its task sampled on ``grid`` (all keys of :data:`DENSE_GRID`)."""
    sampling = {k: grid[k] for k in ("rings", "points", "phis")}
    task = paper_task(grid["samples"], dict(problem.task_spec)["examples"], problem.workspace, **sampling)
    return dataclasses.replace(problem, task=task)


def verify_design(problem: Problem, x, **grid) -> dict:
    """Check every constraint of ``problem`` at variables ``x`` on a dense grid (``grid``: keys of
    :data:`DENSE_GRID`), not only at the optimiser's samples: the task's motions at ``samples``
    instants and the workspace at :meth:`Workspace.poses` of ``rings``, ``points``, ``phis``.
    Returns plain numbers: ``satisfied`` (every pose valid and every constraint met), the largest
    normalised ``violation``, the margins' minima and the loads' maxima over that grid."""
    unknown = set(grid) - set(DENSE_GRID)
    if unknown:
        raise DesignError(
            f"verify_design: unknown grid key(s) {sorted(unknown)}; expected {', '.join(DENSE_GRID)}"
        )
    grid = {**DENSE_GRID, **grid}
    return _verify_dense(_dense_problem(problem, grid), x, grid)


def _verify_dense(dense: Problem, x, grid: dict) -> dict:
    """:func:`verify_design` on ``dense``, the problem already sampled on ``grid``."""
    task = dense.task
    m = jax.device_get(_evaluate_jit(dense, jnp.asarray(x)))
    keys = (
        "violation",
        "min_serial_margin",
        "min_parallel_margin",
        "peak_actuator_force",
        "peak_workspace_force",
        "max_condition_number",
        "footprint",
    )
    return {
        "grid": {
            **grid,
            "workspace_poses": 0 if task.workspace is None else int(task.workspace.pose.shape[0]),
        },
        "satisfied": bool(m["feasible"]),
        **{k: float(m[k]) for k in keys},
    }


def describe_requirement(problem: Problem) -> str:
    """One line: the problem's workspace, payload and force limit."""
    c, ws, pl = problem.constraints, problem.workspace, problem.payload
    parts = []
    if ws is not None:
        lo, hi = (math.degrees(v) for v in ws.phi)
        parts.append(
            f"workspace: disc r = {ws.radius:g} m about ({ws.center[0]:g}, {ws.center[1]:g}) m, phi "
            f"{lo:g}..{hi:g} deg, |u.e| >= {c.serial_margin:g}"
            + ("" if c.parallel_margin is None else f", parallel margin >= {c.parallel_margin:g}")
        )
    if pl is not None:
        parts.append(f"payload {pl.mass:g} kg at ({pl.com[0]:g}, {pl.com[1]:g}) m, {pl.inertia:g} kg m^2")
    if c.force_limit is not None:
        parts.append(f"|f10| <= {c.force_limit:g} N")
    return "requirement: " + ("; ".join(parts) or "none beyond the task's margins")


def describe_verification(v: dict) -> str:
    """One line: what :func:`verify_design` checked and found."""
    g = v["grid"]
    where = f"{g['workspace_poses']} workspace poses and {g['samples']} samples per motion"
    verdict = "requirement met" if v["satisfied"] else f"requirement VIOLATED (by {v['violation']:.3g})"
    return (
        f"dense check on {where}: {verdict}; min |u.e| {v['min_serial_margin']:.4g}, min parallel margin "
        f"{v['min_parallel_margin']:.4g}, peak |f10| {v['peak_actuator_force']:.4g} N along the motions, "
        f"{v['peak_workspace_force']:.4g} N held still"
    )


# -- optimiser and baseline ---------------------------------------------------------------------


class OptimizationResult(NamedTuple):
    """``history``: per step (of the iterate before the step) the exact and smooth objective,
    peak actuator force, constraint violation, feasibility and evaluations spent; ``initial`` and
    ``optimized`` (the best feasible iterate): variable values ``x`` and :func:`evaluate` metrics;
    ``verification``: :func:`verify_design` of the optimum on the dense grid (None when not asked)."""

    problem: Problem
    history: dict[str, np.ndarray]
    initial: dict
    optimized: dict
    verification: dict | None = None


def _optimizer(learning_rate):
    """Adam after clipping the gradient's norm to 1 (a penalty spike would otherwise inflate Adam's
    second moment and stall the following steps)."""
    return optax.chain(optax.clip_by_global_norm(1.0), optax.adam(learning_rate))


_value_and_grad = jax.jit(jax.value_and_grad(_loss, argnums=1, has_aux=True))


@jax.jit
def _update(z, g, state, learning_rate):
    """One Adam step projected onto the bounds (``z`` clipped to [0, 1])."""
    updates, state = _optimizer(learning_rate).update(g, state, z)
    return jnp.clip(optax.apply_updates(z, updates), 0.0, 1.0), state


def _compile_ahead(fn, *args) -> threading.Thread:
    """Call ``fn(*args)`` in a daemon thread, for its compiled program only (result and errors
    dropped: the real call raises them); XLA compiles without the GIL, so on two or more cores
    this overlaps the compile with the caller's work. ``join()`` the thread before the real call."""

    def run():
        try:
            jax.block_until_ready(fn(*args))
        except Exception:  # the real call reports it
            pass

    thread = threading.Thread(target=run, name="prr3jax-compile-ahead", daemon=True)
    thread.start()
    return thread


def optimize(
    problem: Problem,
    steps: int = 200,
    learning_rate: float = 0.05,
    *,
    show_progress: bool | None = None,
    dense_check: bool = True,
) -> OptimizationResult:
    """Adam on the variables scaled to [0, 1], projected onto the bounds after each step; keeps the
    best feasible iterate and (``dense_check``) verifies it on :data:`DENSE_GRID` (:func:`verify_design`).
    The value-and-gradient and the update are jit-compiled once per problem structure (a second
    run, or another problem with the same names, does not recompile); the dense check's program
    compiles in another thread while the steps run, and that thread ends before this returns or
    raises."""
    if not isinstance(steps, int | np.integer) or isinstance(steps, bool) or steps < 0:
        raise DesignError(f"steps must be a whole number >= 0, got {steps!r}")
    if not (_is_number(learning_rate) and np.isfinite(learning_rate) and learning_rate > 0):
        raise DesignError(f"learning_rate: expected a finite number > 0, got {learning_rate!r}")
    dense = _dense_problem(problem, DENSE_GRID) if dense_check else None
    ahead = None if dense is None else _compile_ahead(_evaluate_jit, dense, jnp.asarray(problem.initial))
    try:
        history, start, best = _descend(problem, steps, learning_rate, show_progress)
    finally:  # no thread outlives the call
        if ahead is not None:
            ahead.join()
    check = None if dense is None else _verify_dense(dense, best["x"], DENSE_GRID)
    return OptimizationResult(problem, history, start, best, check)


def _descend(problem: Problem, steps: int, learning_rate: float, show_progress):
    """The steps of :func:`optimize`: the history, the start and the best feasible iterate."""
    z = jnp.asarray(problem.to_unit(problem.initial))
    state = _optimizer(learning_rate).init(z)
    records, best = [], None
    for k in progress(range(steps + 1), total=steps, desc="optimize", enable=show_progress):
        if k < steps:
            (_, m), g = _value_and_grad(problem, z)
            z_next, state = _update(z, g, state, learning_rate)
        else:  # the last iterate: one forward evaluation
            m = _evaluate_jit(problem, problem.from_unit(z))
        m = {key: np.asarray(v) for key, v in jax.device_get(m).items()}
        m["evaluations"] = 2 * k + 1
        records.append(m)
        if m["feasible"] and (best is None or m["objective"] < best[1]["objective"]):
            best = (np.asarray(problem.from_unit(z)), m)
        if k < steps:
            z = z_next
    history = {key: np.array([r[key] for r in records]) for key in records[0]}
    history["best_objective"] = np.fmin.accumulate(
        np.where(history["feasible"], history["objective"], np.nan)
    )
    start = {"x": problem.initial, **records[0]}
    if best is None:
        raise DesignError(
            f"optimize: no feasible iterate in {steps} steps (the start violates: "
            f"{_describe_infeasible(problem, records[0])})"
        )
    return history, start, {"x": best[0], **best[1]}


def pareto_front(
    problem: Problem,
    count: int,
    steps: int = 200,
    learning_rate: float = 0.05,
    *,
    show_progress: bool | None = None,
) -> dict:
    """``count`` feasible designs trading the moving mass against ``problem.objective`` (e.g.
    the peak actuator force), by the epsilon-constraint method: the lightest design (the moving
    mass minimised), the best one (the objective minimised), and between them the objective
    minimised under ``max_moving_mass`` bounds equally spaced between their masses, each run
    started from the previous (lighter) optimum, which satisfies the next, looser bound. Every
    design is the best feasible iterate of its run and is verified on the dense grid.

    Returns, per design in order of increasing mass, ``mass_bound`` (None at the two ends),
    ``moving_mass``, ``objective``, ``peak_actuator_force``, ``x`` ((count, n)), ``feasible``,
    ``verified``, ``dominated`` (another design is no heavier and better; only after runs too
    short to converge) and ``evaluations``, and ``results`` (the :class:`OptimizationResult` of
    each run)."""
    if isinstance(count, bool) or not isinstance(count, int | np.integer) or count < 2:
        raise DesignError(f"pareto: count must be a whole number >= 2, got {count!r}")
    if problem.objective == "moving_mass":
        raise DesignError("pareto: the front is moving_mass against another objective; choose one")
    if problem.constraints.max_moving_mass is not None:
        raise DesignError("pareto: drop the max_moving_mass constraint (the front sets it)")
    run = functools.partial(optimize, steps=steps, learning_rate=learning_rate, show_progress=show_progress)
    mass0 = float(_evaluate_jit(problem, jnp.asarray(problem.initial))["moving_mass"])
    light = run(dataclasses.replace(problem, objective="moving_mass", scale=mass0))
    best = run(problem)
    lo, hi = float(light.optimized["moving_mass"]), float(best.optimized["moving_mass"])
    results, bounds, start = [light], [None], light.optimized["x"]
    for bound in np.linspace(lo, hi, count)[1:-1]:
        bounded = dataclasses.replace(
            problem,
            design={k: float(v) for k, v in problem.full_design(np.asarray(start)).items()},
            constraints=dataclasses.replace(problem.constraints, max_moving_mass=float(bound)),
        )
        res = run(bounded)
        results.append(res)
        bounds.append(float(bound))
        start = res.optimized["x"]
    results.append(best)
    bounds.append(None)
    # the objective of each design under the problem's own scoring (the light end minimised mass)
    scored = [jax.device_get(_evaluate_jit(problem, jnp.asarray(r.optimized["x"]))) for r in results]
    mass = np.array([float(s["moving_mass"]) for s in scored])
    obj = np.array([float(s["objective"]) for s in scored])
    order = np.argsort(mass, kind="stable")  # short runs may not order the ends themselves
    dominated = np.array(
        [np.any((mass <= mass[i]) & (obj < obj[i]) | (mass < mass[i]) & (obj <= obj[i])) for i in order]
    )
    return {
        "mass_bound": [bounds[i] for i in order],
        "moving_mass": mass[order],
        "objective": obj[order],
        "peak_actuator_force": np.array([float(s["peak_actuator_force"]) for s in scored])[order],
        "x": np.array([r.optimized["x"] for r in results])[order],
        "feasible": np.array([bool(r.optimized["feasible"]) for r in results])[order],
        "verified": np.array([bool(r.verification["satisfied"]) for r in results])[order],
        "dominated": dominated,
        "evaluations": np.array([int(r.history["evaluations"][-1]) for r in results])[order],
        "results": [results[i] for i in order],
    }


def differential_evolution(
    problem: Problem, budget: int, population: int = 16, *, seed: int = 0, mutation=0.7, crossover=0.9
) -> dict[str, np.ndarray]:
    """DE/rand/1/bin on the scaled variables, the start in the first population; a feasible design
    beats an infeasible one, feasible ones compare by the exact objective, infeasible ones by
    violation. One evaluation per design; stops before exceeding ``budget``. Returns
    ``evaluations``, ``best_objective`` (best feasible so far, NaN before one is found), ``x``."""
    rng = np.random.default_rng(seed)
    n = len(problem.variables)

    def score(z):
        m = jax.device_get(_evaluate_many(problem, problem.from_unit(jnp.asarray(z))))
        return np.where(m["feasible"], m["objective"] / problem.scale, 1e6 + m["violation"])

    pop = rng.uniform(size=(population, n))
    pop[0] = problem.to_unit(problem.initial)
    fit = score(pop)
    evals, best = [population], [np.min(fit)]
    while evals[-1] + population <= budget:
        idx = np.array(
            [rng.choice(np.delete(np.arange(population), i), 3, replace=False) for i in range(population)]
        )
        mutant = np.clip(pop[idx[:, 0]] + mutation * (pop[idx[:, 1]] - pop[idx[:, 2]]), 0, 1)
        cross = rng.uniform(size=(population, n)) < crossover
        cross[np.arange(population), rng.integers(n, size=population)] = True
        trial = np.where(cross, mutant, pop)
        trial_fit = score(trial)
        better = trial_fit <= fit
        pop[better], fit[better] = trial[better], trial_fit[better]
        evals.append(evals[-1] + population)
        best.append(np.min(fit))
    best = np.array(best)
    return {
        "evaluations": np.array(evals),
        "best_objective": np.where(best < 1e6, best * problem.scale, np.nan),
        "x": problem.from_unit(pop[np.argmin(fit)]),
    }
