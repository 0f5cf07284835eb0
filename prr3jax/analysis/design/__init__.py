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

The stages, each module importing only those before it: :mod:`.objectives` (the loads along a
task, the objectives and constraints), :mod:`.problem` (the design fields and mass model, the
requirement and task, :class:`Problem` and :func:`evaluate`), :mod:`.verification` (the dense
check), :mod:`.optimisers` (:func:`optimize`, :func:`differential_evolution`) and :mod:`.pareto`
(:func:`sweep`, :func:`pareto_front`). The problem's config file and the result's files are the
command line's (:mod:`prr3jax.cli.design_files`).
"""

from .objectives import DEFAULT_FORCE_LIMIT, OBJECTIVE_FORMULAS, OBJECTIVES, Constraints
from .optimisers import OptimizationResult, differential_evolution, optimize, value_and_grad
from .pareto import pareto_front, sweep
from .problem import (
    DEFAULT_PAYLOAD,
    DEFAULT_WORKSPACE,
    DESIGN_FIELDS,
    WORKSPACE_SAMPLING,
    DesignError,
    InfeasibleStartError,
    Payload,
    Problem,
    Task,
    Workspace,
    describe_requirement,
    design_from_params,
    design_params,
    evaluate,
    evaluate_jit,
    make_problem,
    moving_mass,
    paper_design,
    paper_task,
    rod_section,
)
from .verification import DENSE_GRID, describe_verification, verify_design

__all__ = [
    "DesignError",
    "InfeasibleStartError",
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
    "evaluate_jit",
    "sweep",
    "optimize",
    "value_and_grad",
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
