"""Memory of the compiled inverse dynamics against batch size (XLA's own accounting).

Usage: python benchmarks/memory.py [--sizes 1000 100000 1000000 10000000]

For each batch size prints the compiled program's argument, output and temporary buffer sizes
(``Compiled.memory_analysis()``: deterministic, not a noisy process measurement) and the ratio of
temporaries to output (target: about 2 or less), float64.
"""

from __future__ import annotations

import argparse
import os
import platform

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
from timing import Results, add_record_options  # noqa: E402

import prr3jax as pj  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[1_000, 100_000, 1_000_000, 10_000_000])
    add_record_options(ap)
    args = ap.parse_args()
    results = Results(args, "memory.py")
    params = pj.paper_params()
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cpus, jax {jax.__version__} on "
        f"{jax.devices()[0].platform}, float64"
    )
    print(f"{'poses':>10}{'args MB':>10}{'output MB':>11}{'temp MB':>10}{'temp/out':>10}")
    for n in args.sizes:
        spec = jax.ShapeDtypeStruct((n, 3), jnp.float64)
        motion = pj.PlatformMotion(spec, spec, spec)
        compiled = jax.jit(lambda m: pj.inverse_dynamics(params, m)).lower(motion).compile()
        ma = compiled.memory_analysis()
        a, o, t = (
            x / 1e6 for x in (ma.argument_size_in_bytes, ma.output_size_in_bytes, ma.temp_size_in_bytes)
        )
        print(f"{n:>10}{a:>10.1f}{o:>11.1f}{t:>10.1f}{t / o:>10.2f}")
        of = f"the compiled inverse dynamics on {n} poses, float64"
        results.add(f"memory_{n}_temp_over_output", t / o, "x", f"temporaries / output of {of}")
        results.add(f"memory_{n}_temp", t, "MB", f"temporary buffers of {of}")
        results.add(f"memory_{n}_output", o, "MB", f"output buffers of {of}")
    results.save()


if __name__ == "__main__":
    main()
