"""First call of ``excitation_trajectory`` (its defaults: 100 samples, 5 harmonics, 150 Adam steps)
in a fresh process without a compilation cache, with a baseline checkout side by side.

    python benchmarks/excitation.py [--rounds 3] [--steps 150] [--baseline CHECKOUT]

Each round runs this checkout's process, then the baseline's (``PYTHONPATH`` = the checkout).
Each process reports the wall time of the whole first call (compile included), the seconds of its
largest XLA compile (the step's program), the conditions before and after, and the wall time of a
second call in the same process (what compiles again there, compiles again). Float64, the
paper's robot; medians over the rounds.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import time

HERE = pathlib.Path(__file__).resolve().parent


def _child(steps: int) -> None:
    import jax
    import jax.monitoring

    jax.config.update("jax_enable_x64", True)
    compiles = []

    def listen(event, duration, **_):
        if event == "/jax/core/compile/backend_compile_duration":
            compiles.append(duration)

    jax.monitoring.register_event_duration_secs_listener(listen)
    import prr3jax as pj

    params = pj.paper_params()
    t0 = time.perf_counter()
    exc = pj.excitation_trajectory(params, steps=steps, show_progress=False)
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    pj.excitation_trajectory(params, steps=steps, show_progress=False)
    again = time.perf_counter() - t0
    out = {
        "first_s": first,
        "largest_compile_s": max(compiles),
        "second_s": again,
        "before": exc.condition_before,
        "after": exc.condition_after,
    }
    print(json.dumps(out), flush=True)


def _run(checkout: pathlib.Path, steps: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(checkout), JAX_ENABLE_COMPILATION_CACHE="false")
    command = [sys.executable, str(HERE / "excitation.py"), "--child", "--steps", str(steps)]
    out = subprocess.run(command, cwd=checkout, env=env, capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"excitation.py failed on {checkout}:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--baseline", type=pathlib.Path, default=None, metavar="CHECKOUT")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        return _child(args.steps)
    print(f"excitation_trajectory, {args.steps} steps, float64, load average {os.getloadavg()[0]:.1f}")
    runs = {"this": [], "baseline": []}
    for _ in range(args.rounds):
        runs["this"].append(_run(HERE.parent, args.steps))
        if args.baseline:
            runs["baseline"].append(_run(args.baseline.resolve(), args.steps))
    keys = ("first_s", "largest_compile_s", "second_s", "before", "after")
    print(f"{'checkout':<9} " + " ".join(f"{k:>17}" for k in keys))
    for name, rs in runs.items():
        if rs:
            print(f"{name:<9} " + " ".join(f"{statistics.median(r[k] for r in rs):>17.4g}" for k in keys))
    print(f"load average at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
