"""Identification time for 10^4 samples: the regressor (jit-compiled, compile apart), the least
squares with base parameters and standard deviations, and identify end to end.

    python benchmarks/identification.py [--samples 10000] [--rows actuator|all] [--repeats 5]
"""

from __future__ import annotations

import argparse
import platform
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import prr3jax as pj  # noqa: E402
from prr3jax.analysis import identification as ident  # noqa: E402
from prr3jax.analysis import regressor as reg  # noqa: E402

try:
    from timing import median_time  # noqa: E402
except ImportError:  # run from the repository root
    from benchmarks.timing import median_time  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=10_000)
    parser.add_argument("--rows", choices=("actuator", "all"), default="actuator")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()

    params = pj.paper_params()
    duration = 10.0
    coef = np.random.default_rng(0).normal(0, 1, (3, 5, 2)) / np.sqrt(5)
    t = np.linspace(0, duration, args.samples, endpoint=False)
    motion = pj.PlatformMotion(*(np.asarray(a) for a in ident.fourier_motion(coef, t, duration)))
    pj.check_motion(params, motion.pose)
    idx = list(reg.row_indices(args.rows))
    loads = np.asarray(jax.jit(lambda p, m: reg.load_vector(pj.inverse_dynamics(p, m)))(params, motion))
    measured = loads[:, idx] + np.random.default_rng(1).normal(0, 0.5, (args.samples, len(idx)))

    y_fn = jax.jit(reg.load_regressor)
    t0 = time.perf_counter()
    y = jax.block_until_ready(y_fn(params, motion))
    first = time.perf_counter() - t0
    regressor = median_time(lambda: jax.block_until_ready(y_fn(params, motion)), args.repeats)
    y = np.asarray(y)
    base = median_time(lambda: reg.base_parameters_from_regressor(y, args.rows), args.repeats)
    pj.identify(params, motion, measured, rows=args.rows)  # warm (the library's own jit)
    full = median_time(lambda: pj.identify(params, motion, measured, rows=args.rows), args.repeats)
    res = pj.identify(params, motion, measured, rows=args.rows)

    print(f"prr3jax identification benchmark: {platform.machine()} {platform.processor() or ''}".rstrip())
    device = jax.devices()[0].platform
    print(f"jax {jax.__version__}, {device}, float64, {args.samples} samples, rows {args.rows}")
    print(f"  regressor first call (compile + run) {first:8.3f} s")
    print(f"  regressor (21 x 19 per sample)       {regressor * 1e3:8.1f} ms")
    print(f"  base parameters (SVD, names)         {base * 1e3:8.1f} ms")
    print(f"  identify end to end                  {full * 1e3:8.1f} ms (median of {args.repeats})")
    print(f"  rank {res.basis.rank}, condition {res.condition:.4g}, residual rms {res.residual_rms:.4g} N")


if __name__ == "__main__":
    main()
