"""Size, compile time and run time of the main programs, with a baseline checkout side by side.

Usage: python benchmarks/compile.py [--poses 301] [--repeats 20] [--only NAME ...]
                                    [--baseline CHECKOUT] [--record]

Each program is traced, lowered and compiled by ``jax.jit(f).trace(...).lower().compile()`` with
the persistent compilation cache off, then run ``--repeats`` times (median). For each it prints
the jaxpr equations (nested jaxprs counted where they appear), the XLA kernels (``" fusion("`` in
the optimised HLO, as issue 33 counts them), the compile seconds and the run time. Float64, the
paper's rotation example on ``--poses`` samples:

- ``loads``: ``inverse_dynamics`` (virtual work); ``loads_newton_euler``: by Newton-Euler;
- ``gradient``: ``jax.grad`` of ``sum(actuator ** 2)`` in every design parameter;
- ``load_map_chunk``: the kernel of one ``load_map`` chunk (``--poses`` poses);
- ``forward_dynamics``: ``forward_dynamics`` at ``--poses`` states (the vector field of a step);
- ``regressor``: ``load_regressor``;
- ``excitation``: value and exact gradient of the excitation objective
  (``identification.excitation_objective``: the log condition number of the column-scaled
  actuator regressor and the soft barrier, in the Fourier coefficients of the motion), as
  ``excitation_trajectory`` compiles it. Its reverse-mode gradient compiled for over ten minutes
  on the unrolled core; the forward-over-forward one compiles in well under a minute.

``--baseline CHECKOUT`` runs the same measurements on another checkout (e.g. a worktree of main)
in a subprocess, one program at a time in each, interleaved, and prints the pairs. XLA flags
(``XLA_FLAGS``) are read from the environment, as JAX does; the header says which were set.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import time

HERE = pathlib.Path(__file__).resolve().parent
PROGRAMS = (
    "loads",
    "loads_newton_euler",
    "gradient",
    "load_map_chunk",
    "forward_dynamics",
    "regressor",
    "excitation",
)


def equations(jaxpr) -> int:
    """Equations of ``jaxpr`` and of every jaxpr nested in it (jit, custom derivative rules, cond
    branches), each counted where it appears."""
    total = 0
    for eqn in jaxpr.eqns:
        total += 1
        for value in eqn.params.values():
            for sub in value if isinstance(value, tuple | list) else (value,):
                sub = getattr(sub, "jaxpr", sub)  # a ClosedJaxpr holds its Jaxpr
                if hasattr(sub, "eqns"):
                    total += equations(sub)
    return total


def build(name: str, poses: int):
    """``(f, args)`` of program ``name``."""
    import jax.numpy as jnp

    import prr3jax as pj

    params = pj.paper_params()
    motion = pj.paper_motion(jnp.linspace(0.0, 3.0, poses), "rotation")
    if name == "loads":
        return (lambda p: pj.inverse_dynamics(p, motion)), (params,)
    if name == "loads_newton_euler":
        return (lambda p: pj.inverse_dynamics(p, motion, method="newton_euler")), (params,)
    if name == "gradient":
        import jax

        return jax.grad(lambda p: jnp.sum(pj.inverse_dynamics(p, motion).actuator ** 2)), (params,)
    if name == "load_map_chunk":
        from prr3jax.analysis.maps import load_map

        # one chunk of the map: the grid's poses in one call, as load_map's kernel sees them
        side = max(2, int(round(poses**0.5)))
        x = jnp.linspace(-0.05, 0.05, side)
        return (lambda p: load_map(p, x, x, [0.1], acc=[0.5, -0.2, 1.0]).loads.actuator), (params,)
    if name == "forward_dynamics":
        force = jnp.broadcast_to(jnp.array([30.0, -10.0, -20.0]), motion.pose.shape)
        return (lambda p, q, v: pj.forward_dynamics(p, q, v, force).acc), (params, motion.pose, motion.vel)
    if name == "regressor":
        return (lambda p: pj.load_regressor(p, motion)), (params,)
    if name == "excitation":
        from prr3jax.analysis.identification import excitation_objective, fourier_motion

        t = jnp.linspace(0.0, 4.0, 100, endpoint=False)
        limits = (0.3, 0.2, jnp.array([0.3, 0.3, 2.0]), jnp.array([3.0, 3.0, 20.0]))
        lead = tuple(range(10))  # a fixed set of columns: the program's size, not the basis, matters
        _, value_and_grad = excitation_objective(
            params, lambda c: fourier_motion(c, t, 4.0), (0, 1, 2), lead, limits
        )
        return value_and_grad, (0.3 * jnp.ones((3, 5, 2)),)
    raise ValueError(f"unknown program {name!r}; expected one of {PROGRAMS}")


def measure(name: str, poses: int, repeats: int) -> dict:
    """Equations, kernels, compile and run seconds of program ``name`` in this process."""
    import statistics

    import jax

    f, args = build(name, poses)
    t0 = time.perf_counter()
    traced = jax.jit(f).trace(*args)
    lowered = traced.lower()
    t1 = time.perf_counter()
    compiled = lowered.compile()
    t2 = time.perf_counter()
    jax.block_until_ready(compiled(*args))
    runs = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(compiled(*args))
        runs.append(time.perf_counter() - t)
    return {
        "equations": equations(traced.jaxpr.jaxpr),
        "kernels": compiled.as_text().count(" fusion("),
        "trace_s": t1 - t0,
        "compile_s": t2 - t1,
        "run_ms": 1e3 * statistics.median(runs),
    }


def _child(args) -> None:
    """``--child``: measure the programs of ``--only`` and print one JSON line per program."""
    import jax

    jax.config.update("jax_enable_x64", True)
    jax.config.update("jax_enable_compilation_cache", False)
    for name in args.only:
        print(json.dumps({"name": name, **measure(name, args.poses, args.repeats)}), flush=True)


def _run(checkout: pathlib.Path, name: str, args) -> dict:
    """Program ``name`` measured in a fresh process on ``checkout``."""
    env = dict(os.environ, PYTHONPATH=str(checkout), JAX_ENABLE_COMPILATION_CACHE="false")
    command = [sys.executable, str(HERE / "compile.py"), "--child", "--only", name]
    command += ["--poses", str(args.poses), "--repeats", str(args.repeats)]
    out = subprocess.run(command, cwd=checkout, env=env, capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"compile.py: {name} failed on {checkout}:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def _row(m: dict) -> str:
    return f"{m['equations']:>6} {m['kernels']:>7} {m['compile_s']:>9.2f} {m['run_ms']:>8.3f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--poses", type=int, default=301)
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--only", nargs="+", choices=PROGRAMS, default=list(PROGRAMS), metavar="NAME")
    ap.add_argument("--baseline", type=pathlib.Path, default=None, metavar="CHECKOUT")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    sys.path.insert(0, str(HERE))
    from timing import Results, add_record_options

    add_record_options(ap)
    args = ap.parse_args()
    if args.child:
        return _child(args)
    results = Results(args, "compile.py")
    here = HERE.parent
    flags = os.environ.get("XLA_FLAGS", "") or "none"
    quick = os.environ.get("JAX_DISABLE_MOST_OPTIMIZATIONS", "") or "unset"
    print(f"{args.poses} poses of the rotation example, float64, one fresh process per program")
    load = os.getloadavg()[0]
    print(f"XLA_FLAGS: {flags}; JAX_DISABLE_MOST_OPTIMIZATIONS: {quick}; load average {load:.1f}")
    cols = f"{'eqns':>6} {'kernels':>7} {'compile s':>9} {'run ms':>8}"
    ratios = f"   | baseline {cols}   kernels  compile    run" if args.baseline else ""
    print(f"{'program':<20} {cols}{ratios}")
    for name in args.only:
        new = _run(here, name, args)
        line = f"{name:<20} {_row(new)}"
        if args.baseline:
            old = _run(args.baseline.resolve(), name, args)
            line += f"   |          {_row(old)}   " + "  ".join(
                f"{new[k] / old[k]:>6.2f}x" for k in ("kernels", "compile_s", "run_ms")
            )
        print(line, flush=True)
        what = f"{name.replace('_', ' ')}, {args.poses} poses, float64, XLA_FLAGS {flags}"
        results.add(f"compile_{name}_kernels", new["kernels"], "kernels", f"XLA kernels of {what}")
        results.add(f"compile_{name}_s", new["compile_s"], "s", f"XLA compile time of {what}")
    print(f"load average at the end {os.getloadavg()[0]:.1f}")
    results.save()


if __name__ == "__main__":
    main()
