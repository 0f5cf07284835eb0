"""Wall time of the commands from the shell, with figures: ``prr3jax simulate`` (two 301-sample
examples) and ``prr3jax optimize`` (200 steps), on a first run (empty compilation cache) and on
repeated runs (the cache filled by the first), and without the cache (``PRR3JAX_NO_CACHE=1``).

    python benchmarks/commands.py [--repeats 2] [--commands simulate optimize]

Each run is a fresh subprocess (``python -m prr3jax``) with ``XDG_CACHE_HOME`` pointed at a
temporary folder, so the user's own cache is neither used nor touched. Targets (issue 14): repeated
runs under 4 s (simulate) and 6 s (optimize); first runs under 8 s and 12 s.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

COMMANDS = {
    "simulate": ["simulate"],
    "optimize": ["optimize", "--steps", "200"],
}


def wall(args: list[str], env: dict, out: str) -> float:
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "prr3jax", *args, "--out", out],
        env=env,
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    return time.perf_counter() - t0


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=2, help="repeated (cached) runs per command")
    ap.add_argument("--commands", nargs="+", choices=sorted(COMMANDS), default=list(COMMANDS))
    args = ap.parse_args(argv)
    print(f"machine: {platform.node()}, {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}")
    print(f"{'command':10} {'first (empty cache)':>20} {'repeated (median)':>18} {'no cache':>10}")
    for name in args.commands:
        with tempfile.TemporaryDirectory() as tmp:
            env = {
                k: v
                for k, v in os.environ.items()
                if k not in ("PRR3JAX_NO_CACHE", "JAX_COMPILATION_CACHE_DIR")
            }
            env["XDG_CACHE_HOME"] = os.path.join(tmp, "cache")
            out = os.path.join(tmp, "out")
            first = wall(COMMANDS[name], env, out)
            repeated = statistics.median(wall(COMMANDS[name], env, out) for _ in range(args.repeats))
            uncached = wall(COMMANDS[name], {**env, "PRR3JAX_NO_CACHE": "1"}, out)
        print(f"{name:10} {first:19.2f}s {repeated:17.2f}s {uncached:9.2f}s")


if __name__ == "__main__":
    main()
