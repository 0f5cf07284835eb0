"""Where the time of the compiled inverse dynamics goes: CPU time and bytes of each XLA kernel.

Usage: python benchmarks/kernels.py [--poses 100000] [--repeats 10] [--top 15] [--gradient]

Compiles the all-loads program (or, with ``--gradient``, the gradient of ``sum(f10**2)`` with
respect to every ``RobotParams`` field) with XLA's per-kernel trace annotations
(``xla_cpu_enable_xprof_traceme``), runs it ``--repeats`` times under ``jax.profiler.trace`` and
sums each kernel's duration over all threads. Prints the kernels that take the most CPU time,
with the bytes each reads and writes (the sizes of its operands and result in the compiled HLO),
and the totals: kernel count, CPU time and bytes per pose, and the wall time of the same program
without the profiler (median). ``CPU / wall`` near the core count means both cores are busy.
"""

from __future__ import annotations

import argparse
import collections
import glob
import os
import platform
import re
import tempfile

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from timing import median_time  # noqa: E402

import prr3jax as pj  # noqa: E402

_BYTES = {"f64": 8, "s64": 8, "f32": 4, "s32": 4, "u32": 4, "pred": 1}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--poses", type=int, default=100_000)
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--top", type=int, default=15, help="kernels to list")
    ap.add_argument("--gradient", action="store_true", help="profile the gradient instead")
    args = ap.parse_args()
    n = args.poses
    params = pj.paper_params()
    t = jnp.asarray(np.random.default_rng(0).uniform(0, 3, n))
    motion = pj.paper_motion(t, "rotation")

    if args.gradient:

        def program(p, m):
            return jax.grad(lambda p: jnp.sum(pj.inverse_dynamics(p, m).actuator ** 2))(p)

        name = "gradient of sum(f10**2) w.r.t. every RobotParams field"
    else:

        def program(p, m):
            return pj.inverse_dynamics(p, m)

        name = "inverse dynamics, all 21 loads and the flags"
    lowered = jax.jit(program).lower(params, motion)
    compiled = lowered.compile(compiler_options={"xla_cpu_enable_xprof_traceme": True})
    plain = lowered.compile()

    def run(c=compiled):
        return jax.block_until_ready(c(params, motion))

    run()
    wall = median_time(lambda: run(plain), args.repeats)
    cpu = _kernel_times(run, args.repeats)
    moved = _kernel_bytes(compiled.as_text())
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cpus, jax "
        f"{jax.__version__} on {jax.devices()[0].platform}, float64; {name}; {n} poses"
    )
    total_cpu, total_bytes = sum(cpu.values()), sum(moved.values())
    print(f"{'kernel':<34}{'CPU us':>10}{'share':>8}{'ns/pose':>9}{'B/pose':>8}")
    for kernel, ns in cpu.most_common(args.top):
        print(
            f"{kernel:<34}{ns / 1e3:>10.1f}{ns / total_cpu:>8.1%}{ns / n:>9.2f}"
            f"{moved.get(kernel, 0) / n:>8.0f}"
        )
    print(
        f"{len(moved)} kernels, {total_bytes / n:.0f} B/pose moved; kernel CPU time "
        f"{total_cpu / 1e6:.2f} ms ({total_cpu / n:.0f} ns/pose); wall {wall * 1e3:.2f} ms without "
        f"the profiler ({n / wall / 1e6:.2f} M poses/s); CPU / wall {total_cpu / 1e9 / wall:.2f}"
    )


def _kernel_times(run, repeats: int) -> collections.Counter:
    """Mean nanoseconds per call of each kernel, summed over the threads that ran its parts."""
    totals: collections.Counter = collections.Counter()
    with tempfile.TemporaryDirectory() as trace_dir:
        with jax.profiler.trace(trace_dir):
            for _ in range(repeats):
                run()
        (path,) = glob.glob(os.path.join(trace_dir, "**", "*.xplane.pb"), recursive=True)
        profile = jax.profiler.ProfileData.from_file(path)
        for plane in profile.planes:
            for line in plane.lines:
                if not line.name.startswith("tf_XLA"):  # the runtime's threads, not Python's
                    continue
                for event in line.events:
                    if not event.name.startswith(("ThunkExecutor", "end: ")):
                        totals[event.name] += event.duration_ns / repeats
    return totals


def _kernel_bytes(hlo: str) -> dict[str, int]:
    """Bytes each kernel of the compiled ``hlo`` reads and writes: its operands' and result's
    sizes (a kernel that reads a buffer twice counts it once; bitcasts move nothing)."""
    entry = hlo[hlo.index("\nENTRY") :]
    sizes: dict[str, int] = {}
    moved = {}
    for line in entry.splitlines():
        m = re.match(r"\s*(?:ROOT )?%([\w.\-]+) = (\(.*?\)|\S+) ([\w-]+)\((.*?)\)", line)
        if not m:
            continue
        name, shape, op, operands = m.groups()
        sizes[name] = sum(
            _BYTES.get(dtype, 8) * int(np.prod([int(d) for d in dims.split(",") if d]))
            for dtype, dims in re.findall(r"(\w+)\[([\d,]*)\]", shape)
        )
        if op in ("fusion", "copy", "custom-call", "sort", "dot", "reduce", "transpose"):
            reads = {a.strip().lstrip("%") for a in operands.split(",") if a.strip().startswith("%")}
            moved[name] = sizes[name] + sum(sizes.get(a, 0) for a in reads)
    return moved


if __name__ == "__main__":
    main()
