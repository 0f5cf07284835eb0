"""Verification of a design on a dense grid (:data:`DENSE_GRID`): :func:`verify_design` checks
every constraint of a problem away from the optimiser's samples; :func:`describe_verification`
says what it found in one line."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from .problem import DesignError, Problem, evaluate_jit, paper_task

#: The dense grid :func:`verify_design` checks a design on: 20 rings (radius steps of R/20) with 6 k
#: points on ring k (arc steps <= 2 pi R / 120), 21 orientations, 301 time samples per motion.
DENSE_GRID = {"rings": 20, "points": 120, "phis": 21, "samples": 301}


def dense_problem(problem: Problem, grid: dict) -> Problem:
    """``problem`` with its task sampled on ``grid`` (all keys of :data:`DENSE_GRID`)."""
    sampling = {k: grid[k] for k in ("rings", "points", "phis")}
    task = paper_task(grid["samples"], dict(problem.task_spec)["examples"], problem.workspace, **sampling)
    return dataclasses.replace(problem, task=task)


def verify_design(problem: Problem, x, **grid) -> dict:
    """Check every constraint of ``problem`` at variables ``x`` on a dense grid (``grid``: keys of
    :data:`DENSE_GRID`), not only at the optimiser's samples: the task's motions at ``samples``
    instants and the workspace at :meth:`Workspace.poses` of ``rings``, ``points``, ``phis``.
    Returns plain numbers: ``satisfied`` (every pose valid and every constraint met), the largest
    normalised ``violation``, the margins' minima and the loads' maxima over that grid (and
    ``peak_deflection`` where the problem reads the deflection under the payload)."""
    unknown = set(grid) - set(DENSE_GRID)
    if unknown:
        raise DesignError(
            f"verify_design: unknown grid key(s) {sorted(unknown)}; expected {', '.join(DENSE_GRID)}"
        )
    grid = {**DENSE_GRID, **grid}
    return verify_dense(dense_problem(problem, grid), x, grid)


def verify_dense(dense: Problem, x, grid: dict) -> dict:
    """:func:`verify_design` on ``dense``, the problem already sampled on ``grid``."""
    task = dense.task
    m = jax.device_get(evaluate_jit(dense, jnp.asarray(x)))
    keys = (
        "violation",
        "min_serial_margin",
        "min_parallel_margin",
        "peak_actuator_force",
        "peak_workspace_force",
        "max_condition_number",
        "footprint",
        *(["peak_deflection"] if "peak_deflection" in m else []),
    )
    return {
        "grid": {
            **grid,
            "workspace_poses": 0 if task.workspace is None else int(task.workspace.pose.shape[0]),
        },
        "satisfied": bool(m["feasible"]),
        **{k: float(m[k]) for k in keys},
    }


def describe_verification(v: dict) -> str:
    """One line: what :func:`verify_design` checked and found."""
    g = v["grid"]
    where = f"{g['workspace_poses']} workspace poses and {g['samples']} samples per motion"
    verdict = "requirement met" if v["satisfied"] else f"requirement VIOLATED (by {v['violation']:.3g})"
    return (
        f"dense check on {where}: {verdict}; min |u.e| {v['min_serial_margin']:.4g}, min parallel margin "
        f"{v['min_parallel_margin']:.4g}, peak |f10| {v['peak_actuator_force']:.4g} N along the motions, "
        f"{v['peak_workspace_force']:.4g} N held still"
        + (
            ""
            if "peak_deflection" not in v
            else f", deflection under the payload <= {v['peak_deflection']:.4g} m"
        )
    )
