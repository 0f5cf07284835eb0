"""``prr3jax optimize``: gradient-based design sizing (:mod:`prr3jax.analysis.design`, optax) to a
workspace and payload requirement; writes ``result.json``, ``run.json`` and the figures.
"""

from __future__ import annotations

import json
import math
import os
import sys

import numpy as np

from ..core.errors import UserError
from .formats import params_record, run_record
from .notices import compiling
from .options import (
    EXIT_OK,
    HUGE_INPUT,
    add_output_options,
    command_argv,
    int_at_least,
    large_inputs,
    payload_and_wrench,
    robot_params,
)

__all__ = ["MAX_OPTIMIZE_SAMPLES", "MAX_STEPS", "add_optimize_parser", "run_optimize"]

#: Upper limits of --samples (every step differentiates the whole task) and --steps (the
#: history keeps every step).
MAX_OPTIMIZE_SAMPLES = 10_000
MAX_STEPS = 1_000_000
#: What a first run's compilation took (s), for the notice (the README's benchmarks/commands.py
#: figure: 24 s for the first run against 7 s for a repeated one).
OPTIMIZE_COMPILE_S = 20.0


def add_optimize_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "optimize",
        help="gradient-based design sizing (optax) to a workspace and payload requirement",
        description=(
            "Size the robot by Adam on design variables scaled by their bounds (prr3jax.analysis.design). "
            "Default problem: the paper's robot, variables base radius, platform radius, slider "
            "length, rod length and rod tube outer diameter within [0.6 x, 1.4 x] of the paper's; "
            "requirement: every pose in the disc of radius 0.05 m about the centre over phi in "
            "[-15, 15] degrees reachable with u.e >= 0.3 and a parallel margin >= 0.2, and a 2 kg "
            "payload (centre of mass 2 cm off G, 0.005 kg m^2) carried along the paper's translation "
            "and rotation examples and held still across that workspace with every actuator force "
            "within 100 N; objective the peak |actuator force| along the examples (a log-sum-exp "
            "while optimising). The optimum is checked on a dense grid afterwards. Writes "
            "<out>/result.json (the best feasible design, the requirement, the dense check), "
            "<out>/convergence.png (and pareto.png with --pareto), in float64."
        ),
        epilog="Exit status: 0 done, 2 bad input (config, infeasible start, unwritable --out), 1 internal.",
    )
    parser.add_argument(
        "--config",
        metavar="FILE.toml",
        help="problem file: objective, [variables] name = [lower, upper], [design], [task] "
        "(examples, samples), [constraints], [workspace] (center, radius, phi in m and rad), "
        "[payload] (mass, com, inertia), steps (see prr3jax.cli.design_files.load_problem)",
    )
    parser.add_argument(
        "--params",
        metavar="FILE.toml",
        help="start from this robot (as simulate --params): its lengths and masses give the initial "
        "design, its angles, gravity, platform_com and working_modes stay",
    )
    parser.add_argument(
        "--payload",
        metavar="MASS[,CX,CY[,IZZ]]",
        help="the payload to carry, kg, its centre of mass in m from G (platform frame), its own "
        "inertia in kg m^2 (replaces the default 2,0.02,0,0.005 and the config's [payload])",
    )
    parser.add_argument(
        "--force-limit",
        type=float,
        metavar="N",
        help="actuator force limit in N along the motions and across the workspace (default: "
        "config, else 100)",
    )
    parser.add_argument(
        "--pareto",
        type=int_at_least(2, " (the two ends of the front)", 50, " (the limit of this command)"),
        metavar="N",
        help="also compute N feasible designs trading moving mass against the objective "
        "(epsilon-constraint), into result.json and pareto.png",
    )
    parser.add_argument(
        "--steps",
        type=int_at_least(0, "", MAX_STEPS, " (the limit of this command)"),
        help=f"optimiser steps (0 to {MAX_STEPS:,}; default: config, else 200)",
    )
    parser.add_argument(
        "--samples",
        type=int_at_least(2, "", MAX_OPTIMIZE_SAMPLES, " (the limit of this command)"),
        help=f"time samples per example over 0..3 s (2 to {MAX_OPTIMIZE_SAMPLES:,}; "
        "default: config, else 61)",
    )
    add_output_options(parser, "prr3jax-optimize", dpi=False)
    parser.set_defaults(func=run_optimize)


def _optimize_overrides(args) -> dict:
    """:func:`prr3jax.analysis.design.make_problem` arguments from the command line (checked); a payload
    as ``[mass, cx, cy, izz]``."""
    overrides = {"samples": args.samples} if args.samples else {}
    if args.params:
        overrides["params"] = robot_params(args.params)
    payload, _ = payload_and_wrench(args)
    if payload is not None:
        overrides["payload"] = payload
    if args.force_limit is not None:
        if not (math.isfinite(args.force_limit) and args.force_limit > 0):
            raise UserError(f"--force-limit: expected a finite number of newtons > 0, got {args.force_limit}")
        overrides["force_limit"] = args.force_limit
    return overrides


def run_optimize(args) -> int:
    from ..analysis import design  # here, not at import: optax, and keeps `prr3jax --help` quick
    from . import design_files

    overrides = _optimize_overrides(args)
    if "payload" in overrides:
        p = overrides["payload"]
        overrides["payload"] = design.Payload(p[0], tuple(p[1:3]), p[3])
    limits = {"force_limit": overrides.pop("force_limit")} if "force_limit" in overrides else {}

    def problem_of(overrides):
        if args.config:
            return design_files.load_problem(args.config, constraint_overrides=limits, **overrides)
        return design.make_problem(constraints=design.Constraints(**limits), **overrides)

    try:
        with compiling("optimize", "the design problem and its gradient", OPTIMIZE_COMPILE_S):
            problem = problem_of(overrides)
    except design.InfeasibleStartError as exc:
        _refuse_overflow(args, overrides, exc)
        raise UserError(f"{exc}; {_feasible_start(args, overrides, problem_of, design)}") from exc
    steps = design_files.config_steps(args.config, 200) if args.config else 200
    steps = args.steps if args.steps is not None else steps
    result = design.optimize(problem, steps)
    front = design.pareto_front(problem, args.pareto, steps) if args.pareto else None
    record = _optimize_record(args, result)
    paths = design_files.write_result(result, args.out, extra_files={"run.json": record}, pareto=front)
    init, best = result.initial, result.optimized
    unit = design.OBJECTIVES[problem.objective][0]
    print(f"prr3jax optimize: {args.config or 'default problem'}, {problem.objective}, float64")
    print(design.describe_requirement(problem))
    print(f"initial   {init['objective']:.6g} {unit} (peak |f10| {init['peak_actuator_force']:.6g} N)")
    print(f"optimized {best['objective']:.6g} {unit} (peak |f10| {best['peak_actuator_force']:.6g} N)")
    ends = design_files.result_json(result)["optimized"]["at_bounds"]
    print(
        "variables: "
        + ", ".join(f"{n} {v:.4g} ({ends[n]})" for n, v in zip(problem.variables, best["x"], strict=True))
    )
    print(design.describe_verification(result.verification))
    if front is not None:
        print(f"pareto front ({args.pareto} designs): moving mass [kg] -> {problem.objective} [{unit}]")
        for mass, obj, ok in zip(front["moving_mass"], front["objective"], front["verified"], strict=True):
            print(f"  {mass:8.4f} -> {obj:.6g}" + ("" if ok else "  (fails the dense check)"))
    print(f"-> {', '.join(os.path.relpath(p) for p in paths)}")
    return EXIT_OK


def _refuse_overflow(args, overrides, exc) -> None:
    """An infeasible start whose cause is an input too large for float64 (a payload of 1e308 kg
    makes every load overflow, which the design model sees as singular task poses): name the
    input, not the requirement (issue 31, item 9)."""
    payload, _ = payload_and_wrench(args)
    robot = overrides.get("params")
    inputs = {"--payload": payload}
    sizes = [np.max(np.abs(np.asarray(payload, float)))] if payload is not None else []
    if robot is not None and args.params:
        sizes += [np.max(np.abs(np.asarray(v, float))) for v in robot.as_dict().values()]
    if sizes and max(sizes) >= HUGE_INPUT:
        raise UserError(
            "the start cannot be evaluated: its loads overflow float64 at the task poses; "
            + large_inputs(inputs, robot, args.params)
        ) from exc


def _feasible_start(args, overrides, problem_of, design) -> str:
    """What to start from instead of an infeasible start: the robot of --params with the paper's
    working modes, or the paper's robot, whichever meets the same requirement (each tried, one
    compile), else which options relax the requirement."""
    tried = []
    robot = overrides.get("params")
    if robot is not None:
        candidates = []
        if tuple(robot.working_modes) != (1, 1, 1):
            paper_modes = overrides | {"params": robot.replace(working_modes=(1, 1, 1))}
            candidates.append((f"{args.params} with working_modes = [1, 1, 1]", paper_modes))
        paper_robot = {k: v for k, v in overrides.items() if k != "params"}
        candidates.append(("the paper's robot (leave out --params)", paper_robot))
        for words, candidate in candidates:
            print(f"prr3jax optimize: trying {words} as a start ...", file=sys.stderr, flush=True)
            try:
                problem_of(candidate)
            except design.DesignError:
                tried.append(words)
                continue
            return f"{words} is a feasible start for this requirement"
    tables = f"the [constraints] and [workspace] of {args.config}" if args.config else "a --config"
    either = "neither " + " nor ".join(tried) + " is feasible either; " if tried else ""
    return f"{either}relax the requirement (--force-limit, --payload, {tables})"


def _optimize_record(args, result) -> str:
    """``run.json`` of ``optimize``: the optimized design's parameters (and the initial ones)."""
    p = result.problem
    task = dict(p.task_spec)
    extra = {}
    if p.payload is not None:
        extra["payload"] = p.payload.record()
    record = run_record(
        command_argv(args),
        p.robot(result.optimized["x"]),
        {"kind": "paper examples", "examples": list(task.get("examples", ())), "samples": task["samples"]},
        {},
        initial_params=params_record(p.robot(result.initial["x"])),
        config=args.config,
        files={"result.json": "the best feasible design and the history", "convergence.png": "figure"},
        **extra,
    )
    return json.dumps(record, indent=2, allow_nan=False) + "\n"
