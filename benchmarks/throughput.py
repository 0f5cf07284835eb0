"""Throughput of the jit-compiled inverse dynamics (all 21 loads) on batches of poses.

Usage: python benchmarks/throughput.py [--sizes 1000 100000 1000000] [--repeats 7] [--dtype float64]

Prints, per batch size and method, the compile time and the median run time over repeats,
and poses per second. Both routes are timed in the same process: the broadcast (struct-of-
arrays) call and ``jax.vmap`` over single poses.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import jax


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[1_000, 100_000, 1_000_000])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--dtype", choices=["float32", "float64"], default="float64")
    ap.add_argument("--devices", type=int, default=1, help="host devices to shard over (XLA flag)")
    ap.add_argument("--methods", nargs="+", default=["virtual_work"])
    args = ap.parse_args()
    if args.devices > 1:
        os.environ["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={args.devices}"
    jax.config.update("jax_enable_x64", args.dtype == "float64")
    import jax.numpy as jnp
    import numpy as np

    import prr3jax as pj

    dtype = jnp.dtype(args.dtype)
    params = jax.tree_util.tree_map(lambda x: x.astype(dtype), pj.paper_params())
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cpus, "
        f"jax {jax.__version__} on {jax.devices()[0].platform}, dtype {args.dtype}"
    )
    print(f"{'method':<14}{'route':<10}{'poses':>10}{'compile s':>11}{'median s':>11}{'Mposes/s':>10}")
    rng = np.random.default_rng(0)
    for n in args.sizes:
        t = rng.uniform(0, 3, n).astype(dtype)
        motion = pj.paper_motion(jnp.asarray(t), "rotation")
        for method in args.methods:
            routes = {
                "broadcast": jax.jit(lambda m, method=method: pj.inverse_dynamics(params, m, method=method)),
                "vmap": jax.jit(
                    jax.vmap(lambda m, method=method: pj.inverse_dynamics(params, m, method=method))
                ),
            }
            for route, fn in routes.items():
                t0 = time.perf_counter()
                compiled = fn.lower(motion).compile()
                t_compile = time.perf_counter() - t0
                jax.block_until_ready(compiled(motion))
                times = []
                for _ in range(args.repeats):
                    t0 = time.perf_counter()
                    jax.block_until_ready(compiled(motion))
                    times.append(time.perf_counter() - t0)
                med = statistics.median(times)
                print(f"{method:<14}{route:<10}{n:>10}{t_compile:>11.3f}{med:>11.4f}{n / med / 1e6:>10.2f}")


if __name__ == "__main__":
    main()
