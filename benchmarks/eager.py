"""Eager (un-jitted) calls of the public routines: first and repeated calls, new route vs old.

The new route is what a user calls (``prr3jax.inverse_dynamics``: checks in Python, then the
library's own compiled program). The old route is the unjitted core, dispatched op by op
(``inverse_dynamics_with_diagnostics.__wrapped__``; on a checkout without the compiled entry
points it is the public function itself). First calls are timed in fresh subprocesses (one per
route, so neither warms the other's caches); repeated calls are medians, side by side in one
process. Float64, the paper's translation example on 301 samples; the gradient objective is
``max |f10 of leg A|`` with respect to every design parameter. The same for the assembly modes
(``prr3jax.forward_kinematics_all`` of one actuator position; its old route ran its loops op by op
and compiled them again on every call).

    python benchmarks/eager.py [--repeats 20] [--record]

With ``--record`` the figures go into ``benchmarks/results.json`` (``eager_<route>_...``; targets of
issue 14: a repeated forward under 5 ms, a repeated gradient under 0.1 s, a first gradient under 3 s).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402

import prr3jax  # noqa: E402
import prr3jax.core.dynamics  # noqa: E402

sys.path.insert(0, os.path.dirname(__file__))
from timing import Results, add_record_options, median_time  # noqa: E402


def routes():
    """``{route: forward(params, motion)}``; the old route is the unjitted core."""
    core = getattr(prr3jax.core.dynamics.inverse_dynamics_with_diagnostics, "__wrapped__", None)
    new = prr3jax.inverse_dynamics
    if core is None:  # a checkout without compiled entry points: the public function is the old route
        return {"old": new}
    return {"new": new, "old": lambda p, m: core(p, m)[0]}


#: Actuator positions with six assembly modes (the paper's design).
LAM = (-0.033, 0.048, 0.188)


def modes_routes():
    """``{route: forward_kinematics_all}``, as :func:`routes`."""
    new = prr3jax.forward_kinematics_all
    core = getattr(new, "__wrapped__", None)
    return {"old": new} if core is None else {"new": new, "old": core}


def problem():
    params = prr3jax.paper_params()
    motion = prr3jax.paper_motion(jnp.linspace(0.0, 3.0, 301), "translation")
    return params, motion


def objective(forward, motion):
    return lambda p: jnp.max(jnp.abs(forward(p, motion).actuator[:, 0]))


def block(tree):
    return jax.block_until_ready(tree)


def first_calls(route: str) -> dict:
    """In this (fresh) process: the first forward call, then the first gradient."""
    params, motion = problem()
    block((params, motion))
    forward = routes()[route]
    t0 = time.perf_counter()
    block(forward(params, motion))
    t1 = time.perf_counter()
    block(jax.grad(objective(forward, motion))(params))
    t2 = time.perf_counter()
    block(modes_routes()[route](params, jnp.asarray(LAM)))
    t3 = time.perf_counter()
    return {"first_forward_s": t1 - t0, "first_grad_s": t2 - t1, "first_modes_s": t3 - t2}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--first", choices=("new", "old"), help=argparse.SUPPRESS)
    add_record_options(ap)
    args = ap.parse_args(argv)
    if args.first:
        print(json.dumps(first_calls(args.first)))
        return
    print(
        f"machine: {platform.node()}, {os.cpu_count()} CPUs, {jax.devices()[0].device_kind}, "
        f"jax {jax.__version__}"
    )
    params, motion = problem()
    rows = {}
    for route, forward in routes().items():
        run = subprocess.run(
            [sys.executable, __file__, "--first", route], capture_output=True, text=True, check=True
        )
        first = json.loads(run.stdout.strip().splitlines()[-1])
        grad = jax.grad(objective(forward, motion))
        block(forward(params, motion))
        block(grad(params))
        rows[route] = {
            **first,
            "forward_s": median_time(lambda f=forward: block(f(params, motion)), args.repeats),
            "grad_s": median_time(lambda g=grad: block(g(params)), max(3, args.repeats // 4)),
        }
        modes, lam = modes_routes()[route], jnp.asarray(LAM)
        block(modes(params, lam))
        repeats = max(3, args.repeats // 4)
        rows[route]["modes_s"] = median_time(lambda m=modes, x=lam: block(m(params, x)), repeats)
    print(
        f"{'route':6} {'1st forward':>12} {'forward':>10} {'1st grad':>10} {'grad':>10} "
        f"{'1st modes':>10} {'modes':>10}"
    )
    for route, r in rows.items():
        print(
            f"{route:6} {r['first_forward_s']:11.3f}s {r['forward_s'] * 1e3:8.2f}ms "
            f"{r['first_grad_s']:9.3f}s {r['grad_s'] * 1e3:8.2f}ms "
            f"{r['first_modes_s']:9.3f}s {r['modes_s'] * 1e3:8.2f}ms"
        )
    results = Results(args, "eager.py")
    words = {
        "new": "eager prr3jax.inverse_dynamics (checks, then the library's compiled program)",
        "old": "the unjitted core, op by op",
    }
    what = {
        "first_forward_s": "first call in a fresh process, 301 poses",
        "forward_s": "repeated call (median), 301 poses",
        "first_grad_s": "first jax.grad of max|f10 of leg A| in a fresh process (after the first call)",
        "grad_s": "repeated jax.grad of max|f10 of leg A| (median)",
        "first_modes_s": "first forward_kinematics_all of one lam in a fresh process (after the gradient)",
        "modes_s": "repeated forward_kinematics_all of one lam (median)",
    }
    for route, r in rows.items():
        for key, text in what.items():
            first = key.startswith("first")  # first calls in s, repeated ones in ms
            value, unit = (r[key], "s") if first else (r[key] * 1e3, "ms")
            results.add(f"eager_{route}_{key[:-2]}", value, unit, f"{words[route]}: {text}")
    results.save()


if __name__ == "__main__":
    main()
