"""The files of ``prr3jax optimize``: the problem's TOML config (:func:`load_problem`,
:func:`config_steps`) and the result's records (:func:`result_json`, :func:`params_json`) and
files (:func:`write_result`: ``result.json`` and the figures). The design itself is
:mod:`prr3jax.analysis.design`, which reads and writes no file."""

from __future__ import annotations

import dataclasses
import difflib
import json
import os
from collections.abc import Mapping
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from ..analysis.design import (
    OBJECTIVE_FORMULAS,
    OBJECTIVES,
    WORKSPACE_SAMPLING,
    Constraints,
    DesignError,
    OptimizationResult,
    Payload,
    Problem,
    Workspace,
    make_problem,
)
from ..analysis.design.problem import as_record, is_number
from ..core.model import RobotParams
from . import plots
from .files import read_toml, write_atomically

__all__ = ["load_problem", "config_steps", "params_json", "result_json", "write_result"]


def load_problem(
    path: str | os.PathLike, *, constraint_overrides: Mapping | None = None, **overrides
) -> Problem:
    """A :class:`Problem` from a TOML file with optional keys ``objective``, ``temperature``,
    ``penalty``, ``steps``, tables ``[variables]`` (``name = [lower, upper]``, or ``name =
    "default"``), ``[design]`` (fixed values, e.g. ``rod_density = 2700``), ``[task]``
    (``examples``, ``samples``), ``[constraints]`` (:class:`Constraints` fields; ``false`` drops
    one), ``[workspace]`` (``center = [x, y]``, ``radius``, ``phi = [lo, hi]`` in m and rad) and
    ``[payload]`` (``mass``, ``com = [cx, cy]``, ``inertia``); ``workspace = false`` or ``payload
    = false`` drops the requirement. ``overrides`` (keyword arguments of :func:`make_problem`,
    e.g. ``samples`` from the command line) and ``constraint_overrides`` (:class:`Constraints`
    fields, e.g. ``force_limit``) replace the file's values. The whole file is checked before anything is
    computed: a :class:`DesignError` names the file, the key and its value."""
    path = Path(path)
    table = read_toml(path, DesignError, "config file")
    try:
        kwargs = _problem_arguments(table)
        kwargs.update(overrides)
        if constraint_overrides:
            kwargs["constraints"] = dataclasses.replace(kwargs["constraints"], **constraint_overrides)
        return make_problem(**kwargs)
    except DesignError as exc:
        raise DesignError(f"{path}: {exc}") from exc


def _problem_arguments(table: Mapping) -> dict:
    """The keyword arguments of :func:`make_problem` in a config table, every key and type checked."""
    known = {
        "objective",
        "temperature",
        "penalty",
        "variables",
        "design",
        "task",
        "constraints",
        "steps",
        "workspace",
        "payload",
    }
    for key in table:
        if key not in known:
            close = difflib.get_close_matches(key, sorted(known), n=1)
            hint = f"did you mean {close[0]!r}?" if close else f"expected one of {', '.join(sorted(known))}"
            raise DesignError(f"unknown key {key!r}; {hint}")
    for key in ("variables", "design", "task", "constraints", "workspace", "payload"):
        if key in table and not isinstance(table[key], dict | bool):
            raise DesignError(f"{key}: expected a table [{key}], got {key} = {table[key]!r}")
        if (
            key in table
            and isinstance(table[key], bool)
            and (key not in ("workspace", "payload") or table[key])
        ):
            raise DesignError(
                f"{key}: expected a table [{key}] (or {key} = false), got {key} = {table[key]!r}"
            )
    for key, kind in (("workspace", Workspace), ("payload", Payload)):
        if key in table:  # a table of the record's fields, or false: none
            value = table[key]
            try:
                kwargs_value = None if value is False else as_record(kind, value, f"[{key}]")
            except (TypeError, ValueError) as exc:
                raise DesignError(f"[{key}]: {exc}") from exc
            table = {**table, key: kwargs_value}
    kwargs = {}
    if "objective" in table:
        if not isinstance(table["objective"], str):
            raise DesignError(f"objective: expected a name in quotes, got objective = {table['objective']!r}")
        kwargs["objective"] = table["objective"]
    for key in ("temperature", "penalty"):
        if key in table:
            value = table[key]
            if not (is_number(value) and np.isfinite(value) and value > 0):
                raise DesignError(f"{key}: expected a finite number > 0, got {key} = {value!r}")
            kwargs[key] = value
    if "steps" in table:
        _check_steps(table["steps"])
    task = table.get("task", {})
    for key, value in task.items():
        if key == "samples":
            if isinstance(value, bool) or not isinstance(value, int) or value < 2:
                raise DesignError(f"[task] samples: expected a whole number >= 2, got samples = {value!r}")
        elif key == "examples":
            if not (isinstance(value, list) and value and all(isinstance(v, str) for v in value)):
                raise DesignError(
                    f'[task] examples: expected a list of names such as ["translation"], got {value!r}'
                )
        else:
            raise DesignError(f"[task]: unknown key {key!r}; expected examples, samples")
        kwargs[key] = value
    names = [f.name for f in dataclasses.fields(Constraints)]
    cons = {}
    for key, value in table.get("constraints", {}).items():
        if key not in names:
            raise DesignError(
                f"[constraints]: unknown constraint {key!r}; expected one of {', '.join(names)}"
            )
        if value is not False and not (is_number(value) and np.isfinite(value) and value > 0):
            raise DesignError(f"[constraints] {key}: expected a number > 0 or false, got {key} = {value!r}")
        cons[key] = None if value is False else value
    kwargs["constraints"] = Constraints(**cons)
    if "variables" in table:
        variables = {}
        for name, b in table["variables"].items():
            if b == "default":
                variables[name] = None
            elif isinstance(b, list) and len(b) == 2 and all(is_number(v) for v in b):
                variables[name] = b
            else:
                raise DesignError(
                    f'[variables] {name}: expected [lower, upper] or "default", got {name} = {b!r}'
                )
        kwargs["variables"] = variables
    for key in ("workspace", "payload"):
        if key in table:
            kwargs[key] = table[key]
    if "design" in table:
        for name, value in table["design"].items():
            if not (is_number(value) and np.isfinite(value) and value > 0):
                raise DesignError(f"[design] {name}: expected a finite number > 0, got {name} = {value!r}")
        kwargs["design"] = table["design"]
    return kwargs


def _check_steps(steps) -> int:
    if not isinstance(steps, int) or isinstance(steps, bool) or steps < 0:
        raise DesignError(f"steps: expected a whole number >= 0, got steps = {steps!r}")
    return steps


def config_steps(path: str | os.PathLike, default: int = 200) -> int:
    """The ``steps`` key of a config file (checked), or ``default``."""
    steps = read_toml(path, DesignError, "config file").get("steps", default)
    try:
        return _check_steps(steps)
    except DesignError as exc:
        raise DesignError(f"{path}: {exc}") from exc


# -- results ------------------------------------------------------------------------------------


def _numbers(x):
    return np.asarray(x).tolist()


def params_json(params: RobotParams) -> dict:
    """Every :class:`~prr3jax.RobotParams` field as plain numbers (``RobotParams(**d)`` rebuilds it)."""
    return {name: _numbers(value) for name, value in params.as_dict().items()} | {
        "allow_outside_com": bool(params.allow_outside_com)
    }


def _summary(problem: Problem, point: dict) -> dict:
    keys = ("objective", "violation", "min_serial_margin", "min_parallel_margin", "max_buckling_ratio")
    metrics = (
        "moving_mass",
        "peak_workspace_force",
        "actuator_energy",
        "peak_actuator_speed",
        "max_condition_number",
        "footprint",
        "peak_slider_rod_force",
        "peak_rod_platform_force",
        "peak_guide_force",
    )
    return {
        "variables": dict(zip(problem.variables, _numbers(point["x"]), strict=True)),
        "params": params_json(problem.robot(jnp.asarray(point["x"]))),
        "peak_actuator_force": float(point["peak_actuator_force"]),
        "feasible": bool(point["feasible"]),
        "constraints": {k: float(point[k]) for k in keys},
        "rod_mass": float(point["rod_mass"]),
        **{k: float(point[k]) for k in metrics},
        **({"peak_deflection": float(point["peak_deflection"])} if "peak_deflection" in point else {}),
    }


def _task_json(p: Problem) -> dict:
    task = dict(p.task_spec)
    return {
        "examples": list(task["examples"]),
        "samples": task["samples"],
        "workspace": None if p.workspace is None else p.workspace.record(),
        "workspace_sampling": {**WORKSPACE_SAMPLING, **dict(task.get("sampling", ()))},
        "payload": None if p.payload is None else p.payload.record(),
    }


def _bounds_at(p: Problem, x) -> dict:
    """Where each variable ended: ``"lower"``, ``"upper"`` (within 1e-6 of the range) or ``"interior"``."""
    z = np.asarray(p.to_unit(np.asarray(x)))
    return {
        n: "lower" if v < 1e-6 else "upper" if v > 1 - 1e-6 else "interior"
        for n, v in zip(p.variables, z, strict=True)
    }


def result_json(result: OptimizationResult, pareto: dict | None = None) -> dict:
    """The contents of ``result.json`` (plain numbers; NaN-free); ``pareto``: :func:`pareto_front`."""
    p = result.problem
    h = result.history
    keys = ("objective", "smooth_objective", "peak_actuator_force", "violation", "feasible", "evaluations")
    task = dict(p.task_spec)
    out = {
        "samples": task["samples"],
        "task": _task_json(p),
        "objective": p.objective,
        "objective_unit": OBJECTIVES[p.objective][0],
        "objective_formula": OBJECTIVE_FORMULAS[p.objective],
        "variables": list(p.variables),
        "bounds": {
            n: [float(lo), float(hi)] for n, lo, hi in zip(p.variables, p.lower, p.upper, strict=True)
        },
        "design": {k: float(v) for k, v in p.design.items()},
        "constraints": {
            k: (None if v is None else float(v)) for k, v in dataclasses.asdict(p.constraints).items()
        },
        "temperature": p.temperature,
        "penalty": p.penalty,
        "steps": len(h["objective"]) - 1,
        "feasible": bool(result.optimized["feasible"]),
        "history": {k: _numbers(h[k]) for k in keys},
        "initial": _summary(p, result.initial),
        "optimized": _summary(p, result.optimized) | {"at_bounds": _bounds_at(p, result.optimized["x"])},
        "verification": result.verification,
    }
    if pareto is not None:
        out["pareto"] = {
            "method": "epsilon-constraint: minimise the objective under max_moving_mass bounds",
            "designs": [
                {
                    "mass_bound": bound,
                    "moving_mass": float(mass),
                    "objective": float(obj),
                    "peak_actuator_force": float(force),
                    "variables": dict(zip(p.variables, _numbers(x), strict=True)),
                    "feasible": bool(feasible),
                    "verified": bool(ok),
                    "dominated": bool(dom),
                    "evaluations": int(n),
                }
                for bound, mass, obj, force, x, feasible, ok, dom, n in zip(
                    pareto["mass_bound"],
                    pareto["moving_mass"],
                    pareto["objective"],
                    pareto["peak_actuator_force"],
                    pareto["x"],
                    pareto["feasible"],
                    pareto["verified"],
                    pareto["dominated"],
                    pareto["evaluations"],
                    strict=True,
                )
            ],
        }
    return out


def write_result(
    result: OptimizationResult, out: str | os.PathLike, dpi: int = 120, *, extra_files=None, pareto=None
) -> list[Path]:
    """Write ``<out>/result.json`` and ``<out>/convergence.png`` atomically
    (:func:`prr3jax.cli.files.write_atomically`), ``<out>/pareto.png`` with a ``pareto`` front
    (:func:`pareto_front`), and ``extra_files`` (name -> text, e.g. the command line's
    ``run.json``) with them."""
    text = json.dumps(result_json(result, pareto), indent=2, allow_nan=False)

    def write(staging: Path) -> list[str]:
        (staging / "result.json").write_text(text + "\n", encoding="utf-8")
        unit = OBJECTIVES[result.problem.objective][0]
        fig = plots.convergence_figure(result.history, objective=result.problem.objective, unit=unit)
        fig.savefig(staging / "convergence.png", dpi=dpi)
        names = ["result.json", "convergence.png"]
        if pareto is not None:
            fig = plots.pareto_figure(pareto, objective=result.problem.objective, unit=unit)
            fig.savefig(staging / "pareto.png", dpi=dpi)
            names.append("pareto.png")
        for name, extra in (extra_files or {}).items():
            (staging / name).write_text(extra, encoding="utf-8")
        return [*names, *(extra_files or {})]

    return write_atomically(out, write)
