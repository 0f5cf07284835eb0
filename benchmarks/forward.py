"""Speed of :func:`prr3jax.simulate_forward`: accepted solver steps per second, for one initial
state and for ``jax.vmap`` over ``--batch`` initial states (free motion, gravity on, the paper's
feedforward along the rotation example, so the state stays in the workspace).

Usage: python benchmarks/forward.py [--batch 1000] [--duration 1.0] [--repeats 3] [--record]

Compile time (first call - median run) is reported separately; then the median of ``--repeats``
calls. The batched figure counts the steps of every member (vmap of an adaptive solve takes the
step count of its slowest member for all of them). With ``--record`` the figures go into
benchmarks/results.json (``forward_steps_per_s_one``, ``forward_steps_per_s_vmap<batch>`` and the
compile times), from where the README quotes them.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import jax
from timing import Results, add_record_options, median_time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--batch", type=int, default=1000)
    ap.add_argument("--duration", type=float, default=1.0)
    ap.add_argument("--repeats", type=int, default=3)
    add_record_options(ap)
    args = ap.parse_args()
    results = Results(args, "forward.py")
    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np

    import prr3jax as pj

    params = pj.paper_params()

    def reference(t):
        return pj.paper_motion(t, "rotation")

    control = pj.computed_torque(params, reference, kp=400.0, kd=40.0)
    ts = jnp.linspace(0.0, args.duration, 11)

    @jax.jit
    def one(pose0):
        sim = pj.simulate_forward(params, pose0, jnp.zeros(3), ts, control)
        return sim.motion.pose[-1], sim.steps

    batched = jax.jit(jax.vmap(one))
    rng = np.random.default_rng(0)
    starts = jnp.asarray(rng.uniform(-1, 1, (args.batch, 3)) * np.array([0.002, 0.002, 0.01]))
    cpu = f"{platform.machine()} {platform.processor() or ''}".strip()
    print(f"machine: {cpu}, {os.cpu_count()} cores, jax {jax.__version__}")
    runs = (
        ("one state", "one", one, starts[0]),
        (f"vmap over {args.batch}", f"vmap{args.batch}", batched, starts),
    )
    rates = {}
    for name, key, fn, arg in runs:
        t0 = time.perf_counter()
        _, steps = jax.block_until_ready(fn(arg))
        first = time.perf_counter() - t0
        run = median_time(lambda fn=fn, arg=arg: jax.block_until_ready(fn(arg)), args.repeats)
        total = int(np.sum(np.asarray(steps)))
        rates[key] = total / run
        print(
            f"{name:>16}: {total} steps in {run * 1e3:.1f} ms = {total / run:,.0f} steps/s "
            f"(compile {first - run:.1f} s)"
        )
        what = (
            f"simulate_forward, computed torque along the rotation example, {args.duration:g} s, {name}, "
            "float64, accepted steps of every member per second of wall time (median)"
        )
        results.add(f"forward_steps_per_s_{key}", total / run, "steps/s", what)
        results.add(f"forward_compile_{key}", first - run, "s", f"simulate_forward compile, {name}")
    ratio = rates[f"vmap{args.batch}"] / rates["one"]
    print(f"vmap over {args.batch} / one state: {ratio:.1f}x the steps per second")
    results.add(
        f"forward_vmap{args.batch}_over_one",
        ratio,
        "x",
        f"steps/s of vmap over {args.batch} initial states over steps/s of one state, same process",
    )
    results.save()


if __name__ == "__main__":
    main()
