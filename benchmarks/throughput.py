"""Throughput of the jit-compiled inverse dynamics (all 21 loads) on batches of poses.

Usage: python benchmarks/throughput.py [--sizes 1000 100000 1000000] [--repeats 7] [--dtype float64]
                                       [--chunk 16384] [--devices 1]

Prints, per batch size and method, the compile time and the median run time over repeats,
and poses per second. The routes are timed in the same process: the broadcast (struct-of-
arrays) call with the design closed over (a constant, as a user with one design writes it), the
same call with the design as an argument ("argument"), ``jax.vmap`` over single poses, and, for
batches larger than ``--chunk``, the argument call compiled once for ``--chunk`` poses and run
chunk after chunk (the last chunk padded), its results kept on the device as a list of chunk
arrays; that is how ``prr3jax.load_map`` runs (design as an argument, intermediates of a large
batch kept in cache). ``--devices N`` gives the process N CPU devices (``jax_num_cpu_devices``):
the batch of the other routes is then split over them, and a "rr chunks" route hands whole
chunks to the devices in turn (as ``summed_value_and_grad`` does).
"""

from __future__ import annotations

import argparse
import functools
import os
import platform
import time

import jax
from timing import Results, add_record_options, in_turn, median_time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[1_000, 100_000, 1_000_000])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--dtype", choices=["float32", "float64"], default="float64")
    ap.add_argument("--devices", type=int, default=1, help="host devices to split the batch over")
    ap.add_argument("--methods", nargs="+", default=["virtual_work"])
    ap.add_argument("--chunk", type=int, default=16_384, help="poses per chunk of the chunked route")
    add_record_options(ap)
    args = ap.parse_args()
    results = Results(args, "throughput.py")
    jax.config.update("jax_num_cpu_devices", args.devices)
    jax.config.update("jax_enable_x64", args.dtype == "float64")
    import jax.numpy as jnp
    import numpy as np

    import prr3jax as pj

    dtype = jnp.dtype(args.dtype)
    params = jax.tree_util.tree_map(lambda x: x.astype(dtype), pj.paper_params())
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cpus, "
        f"jax {jax.__version__} on {len(jax.devices())} x {jax.devices()[0].platform}, dtype {args.dtype}"
    )
    print(f"{'method':<14}{'route':<10}{'poses':>10}{'compile s':>11}{'median s':>11}{'Mposes/s':>10}")
    rng = np.random.default_rng(0)
    mesh = jax.sharding.Mesh(np.array(jax.devices()), ("batch",))
    batch_sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("batch"))
    for n in args.sizes:
        t = rng.uniform(0, 3, n).astype(dtype)
        unsharded = motion = pj.paper_motion(jnp.asarray(t), "rotation")
        if args.devices > 1:  # batch axis split over the host devices
            motion = jax.device_put(motion, batch_sharding)
        for method in args.methods:

            def loads(m, method=method):
                return pj.inverse_dynamics(params, m, method=method)

            def design_loads(p, m, method=method):
                return pj.inverse_dynamics(p, m, method=method)

            routes = {
                "broadcast": (jax.jit(loads), (), motion),
                "argument": (jax.jit(design_loads), (params,), motion),
                "vmap": (jax.jit(jax.vmap(loads)), (), motion),
            }
            if n > args.chunk:
                routes["chunked"] = (jax.jit(design_loads), (params,), _chunks(motion, args.chunk))
            for route, (fn, design, arg) in routes.items():
                chunked = route == "chunked"
                t0 = time.perf_counter()
                compiled = functools.partial(fn.lower(*design, arg[0] if chunked else arg).compile(), *design)
                t_compile = time.perf_counter() - t0
                med = _median_run(compiled, arg, chunked, args.repeats)
                print(f"{method:<14}{route:<10}{n:>10}{t_compile:>11.3f}{med:>11.4f}{n / med / 1e6:>10.2f}")
                _record(results, args, method, route, n, t_compile, med)
            if args.devices > 1 and n > args.chunk:  # whole chunks to the devices in turn
                calls = in_turn(jax.jit(design_loads), params, _chunks(unsharded, args.chunk), jax.devices())

                def run(calls=calls):
                    return jax.block_until_ready(calls())

                t0 = time.perf_counter()
                run()  # compiles once per device
                t_first = time.perf_counter() - t0
                med = median_time(run, args.repeats)
                t_compile = t_first - med
                route = "rr chunks"
                print(f"{method:<14}{route:<10}{n:>10}{t_compile:>11.3f}{med:>11.4f}{n / med / 1e6:>10.2f}")
                _record(results, args, method, "rr_chunks", n, t_compile, med)
    results.save()


def _record(results, args, method, route, n, t_compile, med):
    """Throughput and compile time of one route, named by dtype, size, route (and method and
    device count where they are not the defaults)."""
    tag = f"{args.dtype}_{n}_{route}"
    tag += "" if method == "virtual_work" else f"_{method}"
    tag += "" if args.devices == 1 else f"_devices{args.devices}"
    what = f"inverse dynamics, all 21 loads, {n} poses, {args.dtype}, route {route!r}"
    what += "" if args.devices == 1 else f", {args.devices} CPU devices"
    results.add(f"throughput_{tag}", n / med / 1e6, "M poses/s", what)
    results.add(f"compile_{tag}", t_compile, "s", f"compile time of {what}")


def _median_run(compiled, arg, chunked, repeats):
    """Median wall time of ``compiled`` on ``arg`` (on each chunk in turn if ``chunked``), after a
    warm-up run."""

    def run():
        return jax.block_until_ready([compiled(c) for c in arg] if chunked else compiled(arg))

    run()
    return median_time(run, repeats)


def _chunks(motion, size):
    """``motion`` as a list of ``size``-pose motions, the last padded with its final pose."""
    import jax.numpy as jnp

    n = motion.pose.shape[0]
    pad = -n % size
    padded = [jnp.concatenate([a, jnp.repeat(a[-1:], pad, 0)]) for a in motion]
    return [type(motion)(*(a[s : s + size] for a in padded)) for s in range(0, n + pad, size)]


if __name__ == "__main__":
    main()
