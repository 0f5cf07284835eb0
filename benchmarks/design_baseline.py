"""Gradient (Adam) versus gradient-free (differential evolution) design sizing, equal budgets.

The default problem of ``prr3jax optimize``. One evaluation = the objective over the whole task;
an Adam step costs 2 (forward + reverse pass), a DE trial design 1. Run:

    python benchmarks/design_baseline.py [--steps 200] [--budget-factor 1] [--seeds 3]
    python benchmarks/design_baseline.py --pareto 5 [--steps 200]

``--pareto N``: the front of moving mass against peak actuator force (``design.pareto_front``,
epsilon-constraint) against DE solving the same N problems (mass minimised; the force minimised
under each mass bound; the force minimised) with the evaluations Adam spent on each.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import jax
import numpy as np

jax.config.update("jax_enable_x64", True)

from timing import Results, add_record_options  # noqa: E402

from prr3jax.analysis import design  # noqa: E402


def best_at(evaluations, best, budget):
    """Best feasible objective reached within ``budget`` evaluations (None if none yet)."""
    reached = np.asarray(best)[(np.asarray(evaluations) <= budget) & np.isfinite(best)]
    return float(reached.min()) if reached.size else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--budget-factor", type=float, default=1.0, help="DE budget / Adam's")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--pareto", type=int, default=0, metavar="N", help="compare fronts of N designs")
    add_record_options(parser)
    args = parser.parse_args()
    results = Results(args, "design_baseline.py")
    problem = design.make_problem()
    if args.pareto:
        pareto(problem, args, results)
        return
    t0 = time.perf_counter()
    adam = design.optimize(problem, args.steps, show_progress=False)
    t_adam = time.perf_counter() - t0
    budget = int(args.budget_factor * adam.history["evaluations"][-1])
    runs, t0 = [], time.perf_counter()
    for seed in range(args.seeds):
        runs.append(design.differential_evolution(problem, budget, seed=seed))
    t_de = (time.perf_counter() - t0) / args.seeds
    print(f"machine: {platform.machine()}, {os.cpu_count()} cpus, jax {jax.__version__}, float64")
    print(f"initial peak |f10|: {problem.scale:.4f} N; Adam {args.steps} steps; DE budget {budget}")
    print(
        f"{'evaluations':>12} {'Adam':>10} "
        + " ".join(f"{'DE seed ' + str(s):>10}" for s in range(args.seeds))
    )
    for b in np.unique(np.linspace(0, budget, 9).astype(int)[1:]):
        row = [best_at(adam.history["evaluations"], adam.history["best_objective"], b)]
        row += [best_at(r["evaluations"], r["best_objective"], b) for r in runs]
        print(f"{b:>12d} " + " ".join(f"{'-':>10}" if v is None else f"{v:>10.4f}" for v in row))
    print(f"wall time (incl. compile): Adam {t_adam:.1f} s, DE {t_de:.1f} s per seed")
    final = [best_at(r["evaluations"], r["best_objective"], budget) for r in runs]
    final = [v for v in final if v is not None]
    task = f"the default sizing problem, budget {budget} evaluations"
    results.add(
        "design_initial_peak", problem.scale, "N", "peak |f10| of the paper's robot on its two examples"
    )
    results.add(
        "design_adam_best",
        best_at(adam.history["evaluations"], adam.history["best_objective"], budget),
        "N",
        f"best feasible peak |f10| of Adam ({args.steps} steps), {task}",
    )
    if final:
        results.add(
            "design_de_best", min(final), "N", f"differential evolution, best of {args.seeds} seeds, {task}"
        )
        results.add(
            "design_de_worst", max(final), "N", f"differential evolution, worst of {args.seeds} seeds, {task}"
        )
    results.add("design_evaluations", budget, "evaluations", f"evaluations spent by each method, {task}")
    results.add("design_adam_wall_time", t_adam, "s", f"wall time of Adam including compile, {task}")
    results.save()
    print(
        "Adam optimum:",
        {n: round(float(v), 5) for n, v in zip(problem.variables, adam.optimized["x"], strict=True)},
    )


def pareto(problem, args, results) -> None:
    """Adam's epsilon-constraint front against DE's on the same N problems, equal evaluations."""
    import dataclasses

    t0 = time.perf_counter()
    front = design.pareto_front(problem, args.pareto, args.steps)
    t_adam = time.perf_counter() - t0
    mass0 = float(design.evaluate(problem, problem.initial)["moving_mass"])
    de = []
    for bound, budget in zip(front["mass_bound"], front["evaluations"], strict=True):
        if bound is None and not de:  # the light end: the moving mass minimised
            p = dataclasses.replace(problem, objective="moving_mass", scale=mass0)
        elif bound is None:
            p = problem
        else:
            p = dataclasses.replace(
                problem, constraints=dataclasses.replace(problem.constraints, max_moving_mass=bound)
            )
        best = None
        for seed in range(args.seeds):
            run = design.differential_evolution(p, int(budget), seed=seed)
            x = np.asarray(run["x"])[None]
            ok, m = design.sweep(p, x)["feasible"][0], design.sweep(problem, x)
            score = (float(m["moving_mass"][0]), float(m["peak_actuator_force"][0]))
            by = 0 if p.objective == "moving_mass" else 1  # DE's own objective picks its best seed
            if bool(ok) and (best is None or score[by] < best[by]):
                best = score
        de.append(best)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cpus, jax {jax.__version__}, float64 (loaded)")
    print(
        f"pareto front, {args.pareto} designs, Adam {args.steps} steps each ({t_adam:.0f} s incl. compile);"
    )
    print(f"DE (best of {args.seeds} seeds) at the evaluations Adam spent on each design")
    print(
        f"{'mass bound':>11} {'Adam mass':>10} {'Adam |f10|':>11} {'DE mass':>9} {'DE |f10|':>9} {'evals':>6}"
    )
    for i, bound in enumerate(front["mass_bound"]):
        d = de[i] or (float("nan"), float("nan"))
        b = "-" if bound is None else f"{bound:.4f}"
        print(
            f"{b:>11} {front['moving_mass'][i]:>10.4f} {front['objective'][i]:>11.4f} {d[0]:>9.4f} "
            f"{d[1]:>9.4f} {front['evaluations'][i]:>6d}"
        )
    task = f"pareto front of {args.pareto} designs, {args.steps} Adam steps each"
    results.add("design_pareto_light_mass", float(front["moving_mass"][0]), "kg", f"lightest design, {task}")
    results.add(
        "design_pareto_light_force_adam", float(front["objective"][0]), "N", f"its peak |f10|, {task}"
    )
    results.add(
        "design_pareto_best_force_adam", float(front["objective"][-1]), "N", f"least peak |f10|, {task}"
    )
    if de[0] is not None:
        results.add(
            "design_pareto_light_mass_de", de[0][0], "kg", f"DE's lightest design, equal evaluations, {task}"
        )
    if de[-1] is not None:
        results.add(
            "design_pareto_best_force_de", de[-1][1], "N", f"DE's least peak |f10|, equal evaluations, {task}"
        )
    results.save()


if __name__ == "__main__":
    main()
