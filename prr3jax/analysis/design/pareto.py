"""Exploring the design space: :func:`sweep` evaluates thousands of designs at once (``jax.vmap``,
split among processes under ``jax.distributed``); :func:`pareto_front` trades the moving mass
against the objective by the epsilon-constraint method, one :func:`~.optimisers.optimize` per
design."""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

from ..distributed import gather_shares, process_share
from .optimisers import optimize
from .problem import DesignError, Problem, evaluate, evaluate_jit, evaluate_many


def sweep(
    problem: Problem, designs, batch_size: int = 512, *, all_processes: bool | None = None
) -> dict[str, np.ndarray]:
    """:func:`evaluate` at each row of ``designs`` ((M, n), physical values), vmapped in batches
    of ``batch_size`` designs; returns NumPy arrays (M,) by metric name.

    ``all_processes`` (``None``: when ``jax.process_count() > 1``, i.e. under
    ``jax.distributed``): every process, called with the same arguments, evaluates a contiguous
    share of the batches and every process returns all M rows, bit-identical to one process
    (:mod:`prr3jax.analysis.distributed`); ``False`` evaluates every design on the calling process."""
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
        out = {k: np.asarray(v) for k, v in evaluate_many(problem, designs, batch_size=batch_size).items()}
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
        mine = jax.device_get(evaluate_many(problem, designs[lo:hi], batch_size=batch))
    else:  # an empty share still takes part in the gather
        shapes = jax.eval_shape(lambda x: evaluate(problem, x), designs[0])
        mine = {k: np.empty((0,) + s.shape, s.dtype) for k, s in shapes.items()}
    return gather_shares(mine, [b - a for a, b in rows])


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
    mass0 = float(evaluate_jit(problem, jnp.asarray(problem.initial))["moving_mass"])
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
    scored = [jax.device_get(evaluate_jit(problem, jnp.asarray(r.optimized["x"]))) for r in results]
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
