"""Poses per second of :func:`prr3jax.load_map` (all 21 loads and the diagnostics) on a grid.

Usage: python benchmarks/load_map.py [--grid 1000 1000 8] [--repeats 3] [--dtype float64] [--peaks]
                                     [--devices 1]

The first call compiles and runs (compile time = first call - median run); then the median of
``--repeats`` full maps is reported. ``--peaks`` times :func:`prr3jax.peak_map` instead.
``--devices N`` gives the process N CPU devices (``jax_num_cpu_devices``), which take the chunks
in turn; the map is then also timed on the first device alone, in the same process.
Side by side, in the same process, the chunked kernel alone (the same compiled chunk function on
the same chunks, poses already on the device, results left there), timed in turn with the map
round by round: the end-to-end map should run at 90 % or more of the kernel's throughput (issue
14; the median of the rounds' ratios, so a change of the machine's load between rounds cancels).
Target (issue 4): 5 M poses/s for a 1000 x 1000 x 8 map in float64.
Then, in the same process on the same grid and devices, :func:`prr3jax.capacity_map` (the largest
payload within a 100 N actuator limit, closed form from the loads at two payload masses) and
:func:`prr3jax.acceleration_map` (the acceleration capability, four loads per pose), each in
poses/s and as a fraction of ``load_map``'s throughput (issue 18; ``--no-capability`` skips them).
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import jax
from timing import Results, add_record_options, median_time, paired_times


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--grid", type=int, nargs=3, default=[1000, 1000, 8], metavar=("NX", "NY", "NPHI"))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--dtype", choices=["float32", "float64"], default="float64")
    ap.add_argument("--peaks", action="store_true", help="time peak_map (per-(x, y) peaks only)")
    ap.add_argument("--devices", type=int, default=1, help="CPU devices the chunks go to in turn")
    ap.add_argument("--no-capability", action="store_true", help="skip capacity_map and acceleration_map")
    add_record_options(ap)
    args = ap.parse_args()
    results = Results(args, "load_map.py")
    jax.config.update("jax_num_cpu_devices", args.devices)
    jax.config.update("jax_enable_x64", args.dtype == "float64")
    import numpy as np

    import prr3jax as pj
    from prr3jax.analysis import maps as workspace

    nx, ny, nphi = args.grid
    x, y = np.linspace(-0.2, 0.2, nx), np.linspace(-0.2, 0.2, ny)
    phi = np.radians(np.linspace(-20, 20, nphi))
    params = jax.tree_util.tree_map(lambda a: a.astype(args.dtype), pj.paper_params())
    fn = pj.peak_map if args.peaks else pj.load_map
    n = nx * ny * nphi
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cpus, "
        f"jax {jax.__version__} on {len(jax.devices())} x {jax.devices()[0].platform}, dtype {args.dtype}"
    )
    chunk = min(workspace.MEMORY_BUDGET // workspace.BYTES_PER_POSE, workspace.CACHE_CHUNK)
    print(f"{fn.__name__}: {nx} x {ny} x {nphi} = {n:,} poses, chunks of ~{chunk:,} poses")

    routes = {f"{len(jax.devices())} device(s)": jax.devices()}
    if len(jax.devices()) > 1:
        routes["1 device"] = jax.devices()[:1]
    for name, devices in routes.items():

        def run(devices=devices):
            return jax.block_until_ready(fn(params, x, y, phi, devices=devices, progress=False))

        t0 = time.perf_counter()
        run()  # compiles the chunk function (one shape for every chunk, once per device), then runs
        first = time.perf_counter() - t0
        if args.peaks:
            med = median_time(run, args.repeats)  # each map is dropped before the next
        else:  # the map and its kernel in turn, round by round (timing.paired_times)
            kernel = kernel_route(params, x, y, phi, devices)
            jax.block_until_ready(kernel())
            med_k, med, ratio = paired_times(lambda k=kernel: jax.block_until_ready(k()), run, args.repeats)
        print(f"{name}: first call {first:.2f} s, so compile ~ {first - med:.2f} s")
        print(f"{name}: median of {args.repeats}: {med:.2f} s -> {n / med / 1e6:.2f} M poses/s (target 5)")
        tag = f"{fn.__name__}_{nx}x{ny}x{nphi}_{args.dtype}_devices{len(devices)}"
        what = f"{fn.__name__} on a {nx} x {ny} x {nphi} grid, {args.dtype}, {len(devices)} CPU device(s)"
        if len(jax.devices()) > 1:
            what += f" of {len(jax.devices())}"
            tag += f"of{len(jax.devices())}"
        results.add(f"{tag}_throughput", n / med / 1e6, "M poses/s", what)
        results.add(f"{tag}_compile", first - med, "s", f"compile time (first call - median), {what}")
        if not args.peaks:
            print(
                f"{name}: chunked kernel alone: {med_k:.2f} s -> {n / med_k / 1e6:.2f} M poses/s; "
                f"load_map at {1 / ratio:.0%} of the kernel's throughput (median of the rounds' "
                "ratios; target 90 %)"
            )
            results.add(
                f"{tag}_kernel_ratio",
                1 / ratio,
                "1",
                f"load_map / chunked kernel throughput (median of {args.repeats} rounds, each timing "
                f"both in turn), {what}",
            )
            if not args.no_capability:
                capability(params, x, y, phi, devices, args.repeats, med, name, what, results)
    results.save()


def capability(params, x, y, phi, devices, repeats, load_map_time, name, what, results):
    """``capacity_map`` and ``acceleration_map`` on the grid of the load map just timed."""
    import prr3jax as pj

    n = x.size * y.size * phi.size
    maps = {
        "capacity_map": lambda: pj.capacity_map(
            params, x, y, phi, force_limit=100.0, devices=devices, progress=False
        ),
        "acceleration_map": lambda: pj.acceleration_map(
            params, x, y, phi, force_limit=100.0, devices=devices, progress=False
        ),
    }
    for fn_name, fn in maps.items():

        def run(fn=fn):
            return jax.block_until_ready(fn())

        t0 = time.perf_counter()
        run()
        first = time.perf_counter() - t0
        med = median_time(run, repeats)
        print(
            f"{name}: {fn_name}: first call {first:.2f} s, median of {repeats}: {med:.2f} s -> "
            f"{n / med / 1e6:.2f} M poses/s, {load_map_time / med:.0%} of load_map's throughput"
        )
        tag = f"{fn_name}_{x.size}x{y.size}x{phi.size}_{params.platform_mass.dtype}_devices{len(devices)}"
        if len(jax.devices()) > 1:
            tag += f"of{len(jax.devices())}"
        label = what.replace("load_map", fn_name)
        results.add(f"{tag}_throughput", n / med / 1e6, "M poses/s", f"{label}, 100 N actuator limit")
        results.add(
            f"{tag}_over_load_map", load_map_time / med, "1", f"{fn_name} / load_map throughput, {label}"
        )


def kernel_route(params, x, y, phi, devices):
    """The chunks of :func:`prr3jax.load_map`, built beforehand and put on the devices in turn,
    through its compiled chunk function only (no grid building, no copy out)."""
    import numpy as np
    from timing import in_turn

    from prr3jax.analysis import maps as workspace

    # load_map's default: the margin rule with no per-measure override
    g = workspace.plan_grid(params, x, y, phi, None, None, None, devices, None, None)
    points = workspace.chunk_points(g, None, 1)
    total, ny = g.x.size * g.y.size, g.y.size
    chunks = []
    for start in range(0, total, points):
        ix, iy = np.divmod(np.minimum(np.arange(start, start + points), total - 1), ny)
        pose = np.empty((points, g.phi.size, 3), g.x.dtype)
        pose[..., 0], pose[..., 1], pose[..., 2] = g.x[ix, None], g.y[iy, None], g.phi[None, :]
        chunks.append(pose)
    fn = workspace.grid_kernel("full", False)
    rest = (g.vel, g.acc, g.wrench, g.tols)
    return in_turn(lambda p, c: fn(p[0], c, *p[1]), (g.params, rest), chunks, devices)


if __name__ == "__main__":
    main()
