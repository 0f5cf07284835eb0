"""prr3jax against the per-pose NumPy loop of the same method (benchmarks/numpy_baseline.py) and,
when the optional extra is installed (``pip install ".[bench]"``), Pinocchio solving the same
closed-chain inverse dynamics one pose at a time (benchmarks/pinocchio_baseline.py).

Usage: python benchmarks/baselines.py [--loop-poses 300] [--batch 100000] [--repeats 5]

All run in this process, float64: the loops on the paper's general example at half amplitude,
prr3jax on the rotation example with the design closed over (the 'broadcast' route of
throughput.py, slower than its design-as-argument route), both sampled at random times. Prints the
median time per pose of each, the ratios, and the largest difference of each baseline from prr3jax.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import platform
import sys

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import numpy_baseline  # noqa: E402
from timing import Results, add_record_options, median_time  # noqa: E402

import prr3jax as pj  # noqa: E402

try:
    import pinocchio
except ImportError:
    pinocchio = None
else:
    import pinocchio_baseline


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--loop-poses", type=int, default=300)
    ap.add_argument("--batch", type=int, default=100_000)
    ap.add_argument("--repeats", type=int, default=5)
    add_record_options(ap)
    args = ap.parse_args()
    results = Results(args, "baselines.py")
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cpus, jax {jax.__version__}, numpy {np.__version__}"
    )
    params = pj.paper_params()
    p = {k: np.asarray(v) for k, v in params.as_dict().items()}
    rng = np.random.default_rng(0)
    small = pj.paper_motion(rng.uniform(0, 3, args.loop_poses), "general")
    small = pj.PlatformMotion(*(np.asarray(a) * 0.5 for a in small))  # stay inside the workspace
    big = pj.paper_motion(jnp.asarray(rng.uniform(0, 3, args.batch)), "rotation")

    ref = numpy_baseline.loads(p, *small)
    paper = pj.paper_components(params, small.pose, pj.inverse_dynamics(params, small))
    mine = np.stack([np.asarray(x) for x in paper], -1)
    diff = np.max(np.abs(mine - ref)) / np.max(np.abs(ref))

    t_loop = median_time(lambda: numpy_baseline.loads(p, *small), max(1, args.repeats // 2)) / args.loop_poses
    fn = jax.jit(lambda m: pj.inverse_dynamics(params, m)).lower(big).compile()
    jax.block_until_ready(fn(big))
    t_jax = median_time(lambda: jax.block_until_ready(fn(big)), args.repeats) / args.batch
    pin = _pinocchio(p, params, small, max(1, args.repeats // 2)) if pinocchio else None
    print(f"{'implementation':<40}{'us/pose':>10}{'poses/s':>12}")
    print(f"{'NumPy loop, one pose at a time':<40}{t_loop * 1e6:>10.2f}{1 / t_loop:>12.3g}")
    if pin:
        t_pin, _ = pin
        name = f"Pinocchio (pin {'.'.join(pinocchio.__version__.split('.')[:2])}), one pose at a time"
        print(f"{name:<40}{t_pin * 1e6:>10.2f}{1 / t_pin:>12.3g}")
    print(f"{'prr3jax, jit, batch of ' + str(args.batch):<40}{t_jax * 1e6:>10.3f}{1 / t_jax:>12.3g}")
    print(f"speed-up: {t_loop / t_jax:.0f}x; max relative difference of the 21 loads: {diff:.1e}")
    results.add(
        "baseline_numpy_us_per_pose", t_loop * 1e6, "us/pose", "per-pose NumPy loop of the same method"
    )
    results.add(
        "baseline_prr3jax_us_per_pose",
        t_jax * 1e6,
        "us/pose",
        f"prr3jax, jit, batch of {args.batch}, design closed over (the 'broadcast' route of throughput.py)",
    )
    results.add("baseline_speedup_numpy", t_loop / t_jax, "x", "prr3jax over the per-pose NumPy loop")
    results.add(
        "baseline_numpy_max_rel_diff", diff, "", "NumPy loop vs prr3jax, relative to the largest load"
    )
    if not pin:
        print('Pinocchio: skipped, not installed (pip install ".[bench]")')
        results.save()
        return
    t_pin, diffs = pin
    print(
        f"speed-up over Pinocchio: {t_pin / t_jax:.0f}x; max relative difference of the 21 loads: "
        f"{max(diffs.values()):.1e}"
    )
    print("  by load: " + ", ".join(f"{k} {v:.1e}" for k, v in diffs.items()))
    results.add("baseline_pinocchio_us_per_pose", t_pin * 1e6, "us/pose", "Pinocchio, one pose at a time")
    results.add("baseline_speedup_pinocchio", t_pin / t_jax, "x", "prr3jax over Pinocchio one pose at a time")
    results.add(
        "baseline_pinocchio_max_rel_diff",
        max(diffs.values()),
        "",
        "Pinocchio vs prr3jax, relative to the largest load",
    )
    results.save()


def _pinocchio(p, params, motion, repeats):
    """Time per pose of the Pinocchio loop, and its largest difference from prr3jax per load,
    relative to the largest of all 21 loads."""
    ref = pj.inverse_dynamics(params, motion)
    mine = pinocchio_baseline.loads(p, *motion)
    scale = max(np.max(np.abs(np.asarray(getattr(ref, k)))) for k in mine)
    diffs = {k: np.max(np.abs(v - np.asarray(getattr(ref, k)))) / scale for k, v in mine.items()}
    t = median_time(lambda: pinocchio_baseline.loads(p, *motion), repeats) / len(motion.pose)
    return t, diffs


if __name__ == "__main__":
    main()
