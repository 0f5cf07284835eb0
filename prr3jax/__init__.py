"""prr3jax: kinematics and joint-force dynamics of the 3-PRR planar parallel robot in JAX.

Implements S. Staicu, "Calculus of joint forces in dynamics of a 3-PRR planar parallel robot":
inverse kinematics (eqs. 1-5), velocities and accelerations (eqs. 6, 9), virtual motions
(eqs. 7-8), and every joint force by the principle of virtual work (eqs. 10-17), checked against
Newton-Euler. Routines are pure; callers ``jax.jit`` / ``jax.vmap`` / ``jax.grad`` them.

The package has three layers, each importing only the ones above it in this list
(docs/architecture.md): :mod:`prr3jax.core` (the robot and the paper), :mod:`prr3jax.analysis`
(what is computed from the core) and :mod:`prr3jax.cli` (the commands, file formats, figures).

The public names below are imported from their modules on first use (PEP 562), so that
``import prr3jax`` does not import JAX: the console script can then catch Ctrl-C before JAX
starts (:mod:`prr3jax.__main__`). ``pj.NAME`` and ``from prr3jax import NAME`` work as usual.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

#: module (below prr3jax) -> the public names it gives
_EXPORTS = {
    # core: the robot and the paper: parameters, motions, kinematics, the loads, friction, assembly, checks
    "core.model": (
        "LEG_NAMES",
        "PARAM_FIELDS",
        "STATIC_FIELDS",
        "RobotParams",
        "paper_params",
        "with_payload",
    ),
    "core.motion": (
        "PAPER_EXAMPLES",
        "PlatformMotion",
        "motion_from_function",
        "motion_from_samples",
        "RATE_TOLERANCE",
        "RateWarning",
        "TimeScaleError",
        "motion_from_waypoints",
        "paper_motion",
    ),
    "core.results": ("JointLoads", "PaperLoads"),
    "core.compiled": ("enable_compilation_cache",),
    "core.kinematics": (
        "FLAG_NONFINITE",
        "FLAG_OVERFLOW",
        "FLAG_PARALLEL",
        "FLAG_SERIAL",
        "FLAG_UNREACHABLE",
        "MARGIN",
        "Diagnostics",
        "LegCoordinates",
        "RelativeAccelerations",
        "RelativeRates",
        "default_tolerances",
        "describe_flags",
        "diagnostics",
        "forward_kinematics",
        "inverse_jacobian",
        "inverse_kinematics",
        "margin_tolerances",
        "platform_jacobian",
        "relative_accelerations",
        "relative_velocities",
        "rotation_matrices",
    ),
    "core.dynamics": ("METHODS", "BodyWrenches", "body_wrenches", "inverse_dynamics", "paper_components"),
    "core.newton_euler": ("energy_rate", "mechanical_energy"),
    "core.friction": ("Friction",),
    "core.assembly": ("AssemblyModes", "forward_kinematics_all"),
    "core.checks": ("NearSingularityWarning", "WorkspaceError", "check_motion"),
    # analysis: maps, capability, dexterity, identification, forward dynamics, design, several processes
    "analysis.maps": (
        "AccelerationMap",
        "CapacityMap",
        "Envelope",
        "LoadMap",
        "Peak",
        "PeakMap",
        "StiffnessMap",
        "acceleration_map",
        "capacity_map",
        "dynamic_envelope",
        "load_map",
        "peak_map",
        "stiffness_map",
    ),
    "analysis.region": ("usable_region",),
    "analysis.capability": (
        "CAPACITY_LIMITS",
        "AccelerationCapability",
        "PayloadCapacity",
        "acceleration_capability",
        "payload_capacity",
    ),
    "analysis.dexterity": ("Dexterity", "OrientationRange", "dexterity_map", "orientation_range"),
    "analysis.stiffness": (
        "FLAG_NO_EQUILIBRIUM",
        "FLAG_UNSTABLE",
        "Deflection",
        "Stiffness",
        "deflection",
        "rod_stiffness",
        "stiffness_matrix",
    ),
    "analysis.regressor": (
        "INERTIAL_PARAMETER_NAMES",
        "LOAD_NAMES",
        "BaseParameters",
        "base_parameters",
        "inertial_parameters",
        "load_regressor",
        "with_inertial_parameters",
    ),
    "analysis.identification": ("Excitation", "Identification", "excitation_trajectory", "identify"),
    "analysis.forward": (
        "ForwardSimulation",
        "ForwardSimulationError",
        "PlatformAcceleration",
        "TaskSpaceDynamics",
        "computed_torque",
        "forward_dynamics",
        "simulate_forward",
        "task_space_dynamics",
    ),
    "analysis.accumulate": ("GRADIENT_CHUNK", "summed_value_and_grad"),
    "analysis.distributed": ("gather_shares", "process_share"),
    "analysis.design": (
        "Constraints",
        "DesignError",
        "InfeasibleStartError",
        "Payload",
        "Workspace",
        "design_from_params",
        "design_params",
        "make_problem",
        "moving_mass",
        "optimize",
        "paper_design",
        "pareto_front",
        "sweep",
        "verify_design",
    ),
    # cli: file formats other tools read
    "cli.mjcf": ("MJCF_JOINTS", "MjcfState", "mjcf_state", "to_mjcf"),
}

_MODULE_OF = {name: module for module, names in _EXPORTS.items() for name in names}
__all__ = sorted(_MODULE_OF)


def __getattr__(name: str):
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module 'prr3jax' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value  # later look-ups are plain attribute reads
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
