"""Wall time of the commands from the shell, with figures: ``prr3jax simulate`` (two 301-sample
examples) and ``prr3jax optimize`` (200 steps), on a first run (empty compilation cache) and on
repeated runs (the cache filled by the first), and without the cache (``PRR3JAX_NO_CACHE=1``).

    python benchmarks/commands.py [--repeats 2] [--commands simulate optimize] [--phases]
                                  [--baseline CHECKOUT] [--record]

``--phases`` also splits a repeated ``simulate`` into its parts (import, loads, table, figures),
timed in a fresh process with the cache filled by the runs before. Repeated ``simulate`` runs
alternate with runs that draw every figure in the command's own process
(``PRR3JAX_NO_FIGURE_WORKER=1``), for the figure worker's gain.

Each run is a fresh subprocess (``python -m prr3jax``) with ``XDG_CACHE_HOME`` pointed at a
temporary folder, so the user's own cache is neither used nor touched. ``--baseline CHECKOUT``
(another checkout's root, e.g. a ``git worktree`` of an earlier commit) runs every measurement of
that checkout's package too, each in turn with this one's (``PYTHONPATH``, its own cache folder),
and prints both rows; only this checkout's figures are recorded. Targets (issue 14): repeated
runs under 4 s (simulate) and 6 s (optimize); first runs under 8 s and 12 s.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

COMMANDS = {
    "simulate": ["simulate"],
    "optimize": ["optimize", "--steps", "200"],
}


def wall(args: list[str], env: dict, out: str) -> float:
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "prr3jax", *args, "--out", out],
        env=env,
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    return time.perf_counter() - t0


def time_in_turn(name: str, trees: dict, tmp: str, repeats: int) -> tuple[dict, dict]:
    """Wall times of command ``name`` for each tree (``{label: checkout root, or None for the
    installed package}``), one run of every tree in turn: the first run, ``repeats`` repeated runs
    (simulate: each followed by one without the figure worker) and one uncached run. Each tree
    has its own cache and output folder under ``tmp``. Returns ``{tree: {kind: [s, ...]}}`` and
    the environment of each tree."""
    base_env = {
        k: v for k, v in os.environ.items() if k not in ("PRR3JAX_NO_CACHE", "JAX_COMPILATION_CACHE_DIR")
    }
    envs, outs = {}, {}
    for tree, root in trees.items():
        env = dict(base_env, XDG_CACHE_HOME=os.path.join(tmp, tree, "cache"))
        if root is not None:
            env["PYTHONPATH"] = os.pathsep.join(filter(None, [root, env.get("PYTHONPATH")]))
        envs[tree], outs[tree] = env, os.path.join(tmp, tree, "out")
    times = {tree: {"first": [], "repeated": [], "one_process": [], "uncached": []} for tree in trees}

    def each(kind, extra=None):
        for tree in trees:
            times[tree][kind].append(wall(COMMANDS[name], {**envs[tree], **(extra or {})}, outs[tree]))

    each("first")
    for _ in range(repeats):
        each("repeated")
        if name == "simulate":
            each("one_process", {"PRR3JAX_NO_FIGURE_WORKER": "1"})
    each("uncached", {"PRR3JAX_NO_CACHE": "1"})
    return times, envs


def simulate_phases(out: str) -> dict:
    """In this (fresh) process: the parts of ``prr3jax simulate``, each in seconds (wall)."""
    t0 = time.perf_counter()
    import jax

    from prr3jax import paper_params
    from prr3jax.cli import formats
    from prr3jax.cli import main as cli
    from prr3jax.cli import simulate as sim

    t1 = time.perf_counter()
    jax.config.update("jax_enable_x64", True)
    cli.use_compilation_cache()  # the command's own cache set-up
    from pathlib import Path

    from prr3jax.cli import plots
    from prr3jax.cli.figure_worker import FigureWorker, save_figures

    # the command's compiler settings, and its figure worker started before the loads
    with sim.quick_compilation(), FigureWorker() as worker:
        params = paper_params()
        runs = [sim.simulate(params, example) for example in sim.DEFAULT_EXAMPLES]
        t2 = time.perf_counter()
        jobs = []
        for run in runs:
            directory = Path(out) / run.example
            directory.mkdir(parents=True, exist_ok=True)
            formats.write_table(sim.load_columns(run), directory, "csv")
            jobs += plots.example_figure_jobs(run, directory, "png", 150, params=params)
        t3 = time.perf_counter()
        save_figures(jobs, worker)
        t4 = time.perf_counter()
    return {"import": t1 - t0, "loads": t2 - t1, "table": t3 - t2, "figures": t4 - t3}


def main(argv=None) -> None:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["--phases-child"]:  # before anything imports JAX: the child times its import
        print(json.dumps(simulate_phases(argv[1])))
        return
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from timing import Results, add_record_options  # imports JAX

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=2, help="repeated (cached) runs per command")
    ap.add_argument("--commands", nargs="+", choices=sorted(COMMANDS), default=list(COMMANDS))
    ap.add_argument("--phases", action="store_true", help="split a repeated simulate into its parts")
    ap.add_argument("--baseline", metavar="CHECKOUT", help="another checkout, timed in turn (not recorded)")
    add_record_options(ap)
    args = ap.parse_args(argv)
    print(f"machine: {platform.node()}, {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}")
    results = Results(args, "commands.py")
    print(f"{'command':10} {'first (empty cache)':>20} {'repeated (median)':>18} {'no cache':>10}")
    trees = {"this": None}
    if args.baseline:
        trees["baseline"] = os.path.abspath(args.baseline)
    for name in args.commands:
        with tempfile.TemporaryDirectory() as tmp:
            times, envs = time_in_turn(name, trees, tmp, args.repeats)
            if args.phases and name == "simulate":
                child = [sys.executable, __file__, "--phases-child", os.path.join(tmp, "phases")]
                run = subprocess.run(child, env=envs["this"], capture_output=True, text=True, check=True)
                phases = json.loads(run.stdout.strip().splitlines()[-1])
        if args.baseline:
            b = times["baseline"]
            base_first, base_rep = b["first"][0], statistics.median(b["repeated"])
            base_unc = b["uncached"][0]
            print(f"{name + ' (base)':10} {base_first:19.2f}s {base_rep:17.2f}s {base_unc:9.2f}s")
        t = times["this"]
        first, repeated, uncached = t["first"][0], statistics.median(t["repeated"]), t["uncached"][0]
        one_process = t["one_process"]
        print(f"{name:10} {first:19.2f}s {repeated:17.2f}s {uncached:9.2f}s")
        what = f"prr3jax {' '.join(COMMANDS[name])}, wall time from the shell with figures"
        results.add(f"command_{name}_first", first, "s", f"{what}, first run (empty compilation cache)")
        results.add(f"command_{name}_repeated", repeated, "s", f"{what}, repeated run (median)")
        results.add(f"command_{name}_uncached", uncached, "s", f"{what}, PRR3JAX_NO_CACHE=1")
        if one_process:
            median = statistics.median(one_process)
            print(
                f"  repeated simulate, all figures in one process (PRR3JAX_NO_FIGURE_WORKER=1): {median:.2f}s"
            )
            results.add(
                "command_simulate_repeated_one_process",
                median,
                "s",
                f"{what}, repeated run (median), PRR3JAX_NO_FIGURE_WORKER=1",
            )
        if args.phases and name == "simulate":
            print("  repeated simulate, in parts: " + ", ".join(f"{k} {v:.2f}s" for k, v in phases.items()))
            for k, v in phases.items():
                results.add(
                    f"command_simulate_phase_{k}", v, "s", f"repeated prr3jax simulate, its part: {k}"
                )
    results.save()


if __name__ == "__main__":
    main()
