"""Cost of the gradient of a scalar load objective with respect to every RobotParams field.

Usage: python benchmarks/gradient.py [--batch 100000] [--repeats 7] [--chunk 16384] [--devices 1]

Objective: sum of squared actuator forces over a batch of poses of the paper's rotation example.
Prints the compiled forward and reverse-mode gradient times (medians) and their ratios to the
forward (target: gradient <= 3x forward, benchmarks/README.md), float64. Two gradient routes, timed in the
same process: ``jax.grad`` of the whole batch, and ``prr3jax.summed_value_and_grad``, which
accumulates the value and gradient over chunks of ``--chunk`` poses. With ``--devices N`` the
process has N CPU devices (``jax_num_cpu_devices``): ``summed_value_and_grad`` and the chunked
forward pass hand the chunks to them in turn.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
from timing import Results, add_record_options, in_turn, median_time  # noqa: E402

import prr3jax as pj  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--batch", type=int, default=100_000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--chunk", type=int, default=pj.GRADIENT_CHUNK)
    ap.add_argument("--devices", type=int, default=1, help="CPU devices the chunks go to in turn")
    add_record_options(ap)
    args = ap.parse_args()
    results = Results(args, "gradient.py")
    jax.config.update("jax_num_cpu_devices", args.devices)
    devices = jax.devices()
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cpus, jax {jax.__version__} on "
        f"{len(devices)} x {devices[0].platform}, float64"
    )
    params = pj.paper_params()
    motion = pj.paper_motion(jnp.linspace(0.0, 3.0, args.batch), "rotation")

    def objective(p, m):  # the motion is an argument: no constant folding of the batch
        return jnp.sum(pj.inverse_dynamics(p, m).actuator ** 2)

    rows = []
    for name, fn in (
        ("forward", jax.jit(objective)),
        ("gradient (all fields)", jax.jit(jax.grad(objective))),
    ):
        t0 = time.perf_counter()
        compiled = fn.lower(params, motion).compile()
        t_compile = time.perf_counter() - t0
        jax.block_until_ready(compiled(params, motion))
        med = median_time(lambda c=compiled: jax.block_until_ready(c(params, motion)), args.repeats)
        rows.append((name, t_compile, med))
    if args.batch > args.chunk:  # compiles on the first call, timed like the others after it
        forward = jax.jit(objective)
        starts = range(0, args.batch, args.chunk)
        chunks = [jax.tree.map(lambda a, i=i: a[i : i + args.chunk], motion) for i in starts]
        forward_values = in_turn(forward, params, chunks, devices)
        spread = devices if len(devices) > 1 else None  # one device: the default route

        def forward_chunks():  # the forward pass the same chunked way, for a like-for-like ratio
            return jax.block_until_ready(sum(jax.device_put(v, devices[0]) for v in forward_values()))

        t0 = time.perf_counter()
        forward_chunks()
        t_first = time.perf_counter() - t0
        med = median_time(forward_chunks, args.repeats)
        rows.append((f"forward, chunks of {args.chunk}", t_first - med, med))
        t0 = time.perf_counter()
        jax.block_until_ready(
            pj.summed_value_and_grad(
                objective, params, motion, chunk_size=args.chunk, devices=spread, progress=False
            )
        )
        t_first = time.perf_counter() - t0
        med = median_time(
            lambda: jax.block_until_ready(
                pj.summed_value_and_grad(
                    objective, params, motion, chunk_size=args.chunk, devices=spread, progress=False
                )
            ),
            args.repeats,
        )
        rows.append(("summed_value_and_grad", t_first - med, med))
    print(f"{'pass':<30}{'compile s':>10}{'median s':>10}{'/ forward':>10}")
    for name, tc, tm in rows:
        print(f"{name:<30}{tc:>10.2f}{tm:>10.4f}{tm / rows[0][2]:>9.2f}x")
    print(f"gradient / forward: {rows[1][2] / rows[0][2]:.2f}x ({args.batch} poses)")
    if len(rows) > 2:
        print(
            f"summed_value_and_grad / forward: {rows[3][2] / rows[0][2]:.2f}x; "
            f"/ chunked forward: {rows[3][2] / rows[2][2]:.2f}x"
        )
    tag = f"{args.batch}" + ("" if args.devices == 1 else f"_devices{args.devices}")
    of = f"sum(f10**2) over {args.batch} poses" + (
        "" if args.devices == 1 else f", {args.devices} CPU devices"
    )
    results.add(f"gradient_{tag}_forward_time", rows[0][2], "s", f"forward pass of {of}")
    results.add(f"gradient_{tag}_grad_time", rows[1][2], "s", f"jax.grad (every RobotParams field) of {of}")
    results.add(f"gradient_{tag}_grad_ratio", rows[1][2] / rows[0][2], "x", f"jax.grad / forward, {of}")
    results.add(f"gradient_{tag}_grad_compile", rows[1][1], "s", f"compile time of jax.grad of {of}")
    if len(rows) > 2:
        results.add(f"gradient_{tag}_summed_time", rows[3][2], "s", f"summed_value_and_grad of {of}")
        results.add(
            f"gradient_{tag}_summed_ratio",
            rows[3][2] / rows[0][2],
            "x",
            f"summed_value_and_grad / forward, {of}",
        )
        results.add(
            f"gradient_{tag}_summed_chunked_ratio",
            rows[3][2] / rows[2][2],
            "x",
            f"summed_value_and_grad / the forward pass in chunks of {args.chunk}, {of}",
        )
        results.add(
            f"gradient_{tag}_grad_over_summed",
            rows[1][2] / rows[3][2],
            "x",
            f"jax.grad time / summed_value_and_grad time (speed-up of the chunked gradient), {of}",
        )
    results.save()


if __name__ == "__main__":
    main()
