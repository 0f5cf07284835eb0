"""The design problem: the design fields and the mass model that maps them to
:class:`~prr3jax.RobotParams` (:func:`paper_design`, :func:`design_params`,
:func:`design_from_params`, :func:`moving_mass`), the requirement (:class:`Workspace`,
:class:`Payload`) and the task (:class:`Task`), the :class:`Problem` (:func:`make_problem`) and
its :func:`evaluate`, which scores a design by :mod:`.objectives`."""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ...core.errors import UserError
from ...core.model import RobotParams, paper_params, with_payload
from ...core.motion import PAPER_DURATION, PAPER_EXAMPLES, PlatformMotion, paper_motion
from ..stiffness import Stiffness, rod_stiffness
from .objectives import (
    DEFLECTION_OBJECTIVES,
    OBJECTIVES,
    Constraints,
    Evaluation,
    energy,
    footprint,
    quantities,
    weight_deflection,
)

STEEL_DENSITY = 7850.0  # kg/m^3
STEEL_MODULUS = 210e9  # Pa
PLATE_AREA = 3 * math.sqrt(3) / 4  # equilateral plate of edge r sqrt(3): area = PLATE_AREA r^2
#: The actuators' stiffness along their guides of the default design (N/m; a ball-screw drive as in
#: notebooks/07_stiffness.ipynb); read only by the deflection constraint and objective.
ACTUATOR_STIFFNESS = 2e6


class DesignError(UserError, ValueError):
    """A bad design problem (unknown name, empty bounds, infeasible start); the message names it."""


class InfeasibleStartError(DesignError):
    """The initial design misses the requirement; the message names each constraint it misses."""


def is_number(value) -> bool:
    """Whether ``value`` is a real number (int, float or NumPy scalar; not a bool)."""
    return isinstance(value, int | float | np.number) and not isinstance(value, bool)


def _config_numbers(what: str, values, count: int) -> list[float]:
    """``values`` as ``count`` floats, or a :class:`DesignError` naming ``what``."""
    values = list(values) if isinstance(values, list | tuple | np.ndarray) else [values]
    if len(values) != count or not all(is_number(v) for v in values):
        raise DesignError(f"{what}: expected {count} number(s), got {values!r}")
    return [float(v) for v in values]


# -- mass model ---------------------------------------------------------------------------------


def paper_design() -> dict[str, float]:
    """The paper's robot as a design: steel tube rods of 40 mm outer diameter with the wall that
    gives ``m2 = 1.5`` kg, a steel plate of the thickness that gives ``m3 = 3`` kg, actuators of
    :data:`ACTUATOR_STIFFNESS` along their guides."""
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
        "actuator_stiffness": ACTUATOR_STIFFNESS,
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
    follow the mass model), actuators of :data:`ACTUATOR_STIFFNESS`.
    ``design_from_params(paper_params()) == paper_design()``."""
    values = {}
    for name in ("slider_length", "rod_length", "slider_mass", "rod_mass"):
        leg = np.asarray(getattr(params, name), dtype=float)
        if leg.shape != (3,):
            raise DesignError(
                f"design from params: {name} has shape {leg.shape} (a stack of designs?); expected one robot"
            )
        if not np.allclose(leg, leg[0], rtol=1e-12, atol=0):
            raise DesignError(
                f"design from params: {name} = {leg.tolist()} differs between legs; the design model "
                "sizes three identical legs (one slider_length, rod_length, slider_mass and rod_mass "
                f"for all), so give one number, e.g. {name} = {float(np.mean(leg)):.4g} (their mean)"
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
        "actuator_stiffness": ACTUATOR_STIFFNESS,
    }


def design_stiffness(design: Mapping, params: RobotParams) -> Stiffness:
    """The legs' springs of a design: actuators of ``actuator_stiffness`` along their guides, rods
    of :func:`~prr3jax.rod_stiffness` ``E A / l2`` of the design's tube (``rod_modulus``,
    ``rod_outer_diameter``, ``rod_wall``; a solid bar when ``rod_wall >= d/2``, as
    :func:`rod_section`) on ``params`` (:func:`design_params` of the design)."""
    d = jnp.asarray(design["rod_outer_diameter"])
    rod = rod_stiffness(params, design["rod_modulus"], d, wall=jnp.minimum(design["rod_wall"], d / 2))
    return Stiffness(jnp.broadcast_to(jnp.asarray(design["actuator_stiffness"], rod.dtype), rod.shape), rod)


def needs_deflection(problem) -> bool:
    """Whether the problem's constraints or objective read the payload's deflection (static)."""
    return problem.constraints.max_deflection is not None or problem.objective in DEFLECTION_OBJECTIVES


def moving_mass(params: RobotParams) -> jax.Array:
    """``sum_i (m1_i + m2_i) + m3``: the mass the actuators move (kg), the payload not included."""
    return jnp.sum(params.slider_mass, -1) + jnp.sum(params.rod_mass, -1) + params.platform_mass


# -- requirement and task ----------------------------------------------------------------------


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
#: +-15 degrees, a 2 kg payload 2 cm off G, every actuator force within 100 N
#: (:data:`~prr3jax.analysis.design.objectives.DEFAULT_FORCE_LIMIT`).
DEFAULT_WORKSPACE = Workspace()
DEFAULT_PAYLOAD = Payload(2.0, (0.02, 0.0), 0.005)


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


# -- the problem ----------------------------------------------------------------------------------


def _task_quantities(params: RobotParams, task: Task):
    """:func:`quantities` along the motions ``(K, N)`` and at the still poses ``(M,)``, from one
    batch of ``K N + M`` poses (one program to compile, not two)."""
    shape = task.motion.pose.shape[:-1]
    if task.workspace is None:
        return quantities(params, task.motion), None
    flat = PlatformMotion(
        *(jnp.concatenate([a.reshape(-1, 3), b]) for a, b in zip(task.motion, task.workspace, strict=True))
    )
    both = quantities(params, flat)
    n = math.prod(shape)
    q = jax.tree.map(lambda a: a[:n].reshape(shape + a.shape[1:]), both)
    return q, jax.tree.map(lambda a: a[n:], both)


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
    bent, bent_ok = None, True
    if needs_deflection(problem):  # make_problem requires the workspace and the payload
        p = problem.payload
        bent, ok = weight_deflection(
            robot, task.workspace.pose, p.mass, jnp.asarray(p.com), design_stiffness(design, robot)
        )
        bent_ok = jnp.all(ok)
    e = Evaluation(
        t=task.t,
        q=q,
        w=w,
        moving_mass=moving_mass(robot),
        base_radius=robot.base_radius,
        area=area,
        p_cr=math.pi**2 * design["rod_modulus"] * inertia / design["rod_length"] ** 2,
        deflection=bent,
    )
    f = OBJECTIVES[problem.objective][1]
    v = problem.constraints.violations(e)
    reach = e.both("reach")
    serial = jnp.sign(reach) * jnp.sqrt(jnp.abs(reach))
    valid = jnp.all(e.q.valid) & (True if e.w is None else jnp.all(e.w.valid)) & bent_ok
    still = jnp.zeros(()) if e.w is None else jnp.max(jnp.abs(e.w.f10))
    extra = {} if bent is None else {"peak_deflection": jnp.max(bent), "deflection_found": bent_ok}
    return extra | {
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
        "actuator_energy": energy(e),
        "peak_actuator_speed": jnp.max(jnp.abs(e.q.v10)),
        "peak_slider_rod_force": jnp.max(e.both("f21")),
        "peak_rod_platform_force": jnp.max(e.both("f32")),
        "peak_guide_force": jnp.max(e.both("guide")),
        "max_condition_number": jnp.max(e.both("condition")),
        "footprint": footprint(e, None),
    }


#: XLA's quick settings (as ``JAX_DISABLE_MOST_OPTIMIZATIONS``) for the evaluations run once per
#: problem (:func:`make_problem`'s, the last iterate's, :func:`verify_design`'s).
_RUN_ONCE = {"xla_backend_optimization_level": 0, "xla_llvm_disable_expensive_passes": True}
#: :func:`evaluate` compiled with those settings.
evaluate_jit = jax.jit(evaluate, compiler_options=_RUN_ONCE)


@functools.partial(jax.jit, static_argnames="batch_size")
def evaluate_many(problem: Problem, xs, batch_size: int = 512):
    """:func:`evaluate` at each row of ``xs`` ((M, n)), ``batch_size`` rows at a time (``jax.lax.map``)."""
    return jax.lax.map(lambda x: evaluate(problem, x), xs, batch_size=min(batch_size, xs.shape[0]))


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
    constraints: Constraints = Constraints(),  # noqa: B008 (a frozen dataclass: immutable)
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
    workspace = as_record(Workspace, workspace, "workspace")
    payload = as_record(Payload, payload, "payload")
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
        if not (is_number(value) and np.isfinite(value) and value > 0):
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
    if (constraints.max_deflection is not None or objective in DEFLECTION_OBJECTIVES) and (
        workspace is None or payload is None
    ):
        what = (
            "constraint max_deflection"
            if constraints.max_deflection is not None
            else f"objective {objective}"
        )
        raise DesignError(
            f"{what} needs a workspace and a payload: it is the deflection under the payload's weight "
            "over the required workspace"
        )
    if not isinstance(samples, int | np.integer) or isinstance(samples, bool):
        raise DesignError(f"samples must be a whole number >= 2, got {samples!r}")
    for field in dataclasses.fields(constraints):
        value = getattr(constraints, field.name)
        if value is None and field.name == "serial_margin":
            raise DesignError(
                "constraint serial_margin is always imposed (it also demands reach): give a number > 0"
            )
        if value is not None and not (is_number(value) and np.isfinite(value) and value > 0):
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
    m = jax.device_get(evaluate_jit(problem, jnp.asarray(x0)))
    if not m["feasible"]:
        raise InfeasibleStartError(
            f"the initial design misses the requirement: {describe_infeasible(problem, m)} (over the "
            "required workspace and along the task's motions)"
        )
    return dataclasses.replace(problem, scale=float(m["objective"]))


def as_record(kind, value, what):
    """``value`` as a :class:`Workspace` / :class:`Payload` (given one, a mapping of its fields, or None)."""
    if value is None or isinstance(value, kind):
        return value
    names = [f.name for f in dataclasses.fields(kind)]
    if not isinstance(value, Mapping):
        raise DesignError(f"{what}: expected prr3jax.{kind.__name__} or a mapping of {', '.join(names)}")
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


def describe_infeasible(problem: Problem, m) -> str:
    """Which constraints the metrics ``m`` of :func:`evaluate` violate, in words."""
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
    if "deflection_found" in m and not m["deflection_found"]:
        why.append(
            "max_deflection: no stable balance under the payload's weight near a workspace pose "
            "(springs too soft for the load, or a pose near a singularity)"
        )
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
    ("max_deflection", "peak_deflection", "m"),
)


def describe_requirement(problem: Problem) -> str:
    """One line: the problem's workspace, payload, force limit and deflection limit."""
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
    if c.max_deflection is not None:
        k = problem.design["actuator_stiffness"]
        springs = "" if "actuator_stiffness" in problem.variables else f" (actuators {k:g} N/m)"
        parts.append(f"deflection under the payload's weight <= {c.max_deflection:g} m{springs}")
    return "requirement: " + ("; ".join(parts) or "none beyond the task's margins")
