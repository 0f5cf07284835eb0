"""Trace, lowering and XLA compile time of the programs a user meets first, one by one.

Usage: python benchmarks/compile.py [--poses 301] [--record]

On the paper's translation example (``--poses`` samples, float64), each program is traced,
lowered and compiled by ``jax.jit(f).trace(params).lower().compile()`` with the compilation cache
off, in this order: the loads by virtual work and by Newton-Euler, the gradient of ``sum(f10**2)``
in every design parameter by each method, and the gradient of the body states that the
Newton-Euler check differentiates (nested forward-mode AD of the positions). These compile times
are most of the test suite's time, of a first eager gradient and of a first command run (issue
14; ``benchmarks/suite.py --compile-profile`` measures the suite's share).
``JAX_DISABLE_MOST_OPTIMIZATIONS=1`` (the test session's setting) shows the quick-compile trade.
"""

from __future__ import annotations

import argparse
import time

import jax

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_enable_compilation_cache", False)
import jax.numpy as jnp  # noqa: E402
from timing import Results, add_record_options  # noqa: E402

import prr3jax as pj  # noqa: E402
from prr3jax.core import newton_euler  # noqa: E402


def programs(motion):
    """``{name: f(params)}``, in the order they are compiled."""

    def loads(method):
        return lambda p: pj.inverse_dynamics(p, motion, method=method)

    def gradient(method):
        return jax.grad(lambda p: jnp.sum(pj.inverse_dynamics(p, motion, method=method).actuator ** 2))

    def states(p):
        return sum(jnp.sum(x) for x in jax.tree.leaves(newton_euler.body_states(p, motion)))

    return {
        "loads_virtual_work": loads("virtual_work"),
        "loads_newton_euler": loads("newton_euler"),
        "gradient_virtual_work": gradient("virtual_work"),
        "gradient_newton_euler": gradient("newton_euler"),
        "gradient_body_states": jax.grad(states),
    }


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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--poses", type=int, default=301)
    add_record_options(ap)
    args = ap.parse_args()
    results = Results(args, "compile.py")
    params = pj.paper_params()
    motion = pj.paper_motion(jnp.linspace(0.0, 3.0, args.poses), "translation")
    quick = jax.config.read("jax_disable_most_optimizations")  # as JAX parsed the environment
    setting = "quick compile (JAX_DISABLE_MOST_OPTIMIZATIONS=1)" if quick else "users' compiler settings"
    print(f"{args.poses} poses of the translation example, float64, {setting}")
    print(f"{'program':<24} {'jaxpr eqns':>10} {'trace s':>8} {'lower s':>8} {'compile s':>9}")
    tag = "quick" if quick else "default"
    for name, f in programs(motion).items():
        t0 = time.perf_counter()
        traced = jax.jit(f).trace(params)
        t1 = time.perf_counter()
        lowered = traced.lower()
        t2 = time.perf_counter()
        lowered.compile()
        t3 = time.perf_counter()
        eqns = equations(traced.jaxpr.jaxpr)
        print(f"{name:<24} {eqns:>10} {t1 - t0:>8.2f} {t2 - t1:>8.2f} {t3 - t2:>9.2f}")
        what = f"XLA compile time of {name.replace('_', ' ')}, {args.poses} poses, float64, {setting}"
        results.add(f"compile_{name}_{args.poses}_{tag}", t3 - t2, "s", what)
    results.save()


if __name__ == "__main__":
    main()
