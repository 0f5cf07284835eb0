"""The optimisers: :func:`optimize` (optax's Adam on the variables scaled to [0, 1], the best
feasible iterate kept and checked on the dense grid, that check compiled in a thread during the
steps) and :func:`differential_evolution`, the gradient-free baseline."""

from __future__ import annotations

import threading
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from ...core.progress import progress
from .problem import (
    DesignError,
    Problem,
    describe_infeasible,
    evaluate,
    evaluate_jit,
    evaluate_many,
    is_number,
)
from .verification import DENSE_GRID, dense_problem, verify_dense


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


def _evaluate_unit(problem: Problem, z):
    return evaluate(problem, problem.from_unit(z))


def _loss(problem: Problem, z):
    """Smooth objective / scale + penalty, and the metrics, at scaled variables ``z``."""
    m = _evaluate_unit(problem, z)
    return m["smooth_objective"] / problem.scale + problem.penalty * m["penalty"], m


def _optimizer(learning_rate):
    """Adam after clipping the gradient's norm to 1 (a penalty spike would otherwise inflate Adam's
    second moment and stall the following steps)."""
    return optax.chain(optax.clip_by_global_norm(1.0), optax.adam(learning_rate))


#: The loss (smooth objective / scale + penalty) and its gradient at scaled variables ``z``, and the metrics.
value_and_grad = jax.jit(jax.value_and_grad(_loss, argnums=1, has_aux=True))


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
    if not (is_number(learning_rate) and np.isfinite(learning_rate) and learning_rate > 0):
        raise DesignError(f"learning_rate: expected a finite number > 0, got {learning_rate!r}")
    dense = dense_problem(problem, DENSE_GRID) if dense_check else None
    ahead = None if dense is None else _compile_ahead(evaluate_jit, dense, jnp.asarray(problem.initial))
    try:
        history, start, best = descend(problem, steps, learning_rate, show_progress)
    finally:  # no thread outlives the call
        if ahead is not None:
            ahead.join()
    check = None if dense is None else verify_dense(dense, best["x"], DENSE_GRID)
    return OptimizationResult(problem, history, start, best, check)


def descend(problem: Problem, steps: int, learning_rate: float, show_progress):
    """The steps of :func:`optimize`: the history, the start and the best feasible iterate."""
    z = jnp.asarray(problem.to_unit(problem.initial))
    state = _optimizer(learning_rate).init(z)
    records, best = [], None
    for k in progress(range(steps + 1), total=steps, desc="optimize", enable=show_progress):
        if k < steps:
            (_, m), g = value_and_grad(problem, z)
            z_next, state = _update(z, g, state, learning_rate)
        else:  # the last iterate: one forward evaluation
            m = evaluate_jit(problem, problem.from_unit(z))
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
            f"{describe_infeasible(problem, records[0])})"
        )
    return history, start, {"x": best[0], **best[1]}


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
        m = jax.device_get(evaluate_many(problem, problem.from_unit(jnp.asarray(z))))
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
