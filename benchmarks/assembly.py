"""Speed of ``forward_kinematics_all`` (every assembly mode) and how many modes it finds.

Usage: python benchmarks/assembly.py [--batch 1000] [--repeats 3]

For ``--batch`` random actuator positions of the paper's robot (uniform in [-0.3, 0.3] m per
slider), prints the compile time, the median time of a batched call (``jax.jit`` of the
``vmap``-ed search), inputs per second, the histogram of mode counts and the largest loop-closure
residual of any mode found, in float64.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from timing import median_time  # noqa: E402

import prr3jax as pj  # noqa: E402
from prr3jax.core import assembly  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    params = pj.paper_params()
    lam = np.random.default_rng(0).uniform(-0.3, 0.3, (args.batch, 3))
    fn = jax.jit(pj.forward_kinematics_all)
    t0 = time.perf_counter()
    modes = jax.block_until_ready(fn(params, lam))
    compile_s = time.perf_counter() - t0
    run_s = median_time(lambda: jax.block_until_ready(fn(params, lam)), args.repeats)
    counts = np.bincount(np.asarray(modes.count), minlength=assembly.MAX_MODES + 1)
    worst = float(np.nanmax(np.asarray(modes.residual))) if np.any(np.asarray(modes.count)) else 0.0
    print(f"forward_kinematics_all, {jax.devices()[0].platform}, float64, batch {args.batch}")
    print(f"  compile + first call  {compile_s:8.2f} s")
    print(f"  batched call          {run_s * 1e3:8.2f} ms  ({args.batch / run_s:,.0f} inputs/s)")
    print("  modes found           " + ", ".join(f"{k}: {c}" for k, c in enumerate(counts)))
    print(f"  largest closure residual {worst:.2e} m")


if __name__ == "__main__":
    main()
