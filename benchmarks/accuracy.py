"""Accuracy of the paper's virtual-work method against the independent formulations (float64).

Usage: python benchmarks/accuracy.py [--designs 200] [--poses 256]

Over random designs (per-leg geometry, masses, centres of mass, inertias, gravity direction),
random well-posed poses, velocities, accelerations and external wrenches (the generators of the
test suite), prints the largest relative difference between ``method="virtual_work"`` and
``method="newton_euler"`` (max over the 21 components, relative to the largest load of the pose)
and the largest power-balance residual (actuator + wrench power - d/dt energy, relative to the
total absolute actuator power), plus the same on the paper's two examples.
"""

from __future__ import annotations

import argparse
import pathlib
import sys

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from timing import Results, add_record_options  # noqa: E402

import prr3jax as pj  # noqa: E402
from tests.helpers import load_vector, random_case  # noqa: E402


def _errors(params, motion, wrench):
    vw = pj.inverse_dynamics(params, motion, wrench=wrench)
    ne = pj.inverse_dynamics(params, motion, wrench=wrench, method="newton_euler")
    a, b = load_vector(vw), load_vector(ne)
    rel = np.max(np.abs(a - b), -1) / np.maximum(np.max(np.abs(b), -1), 1.0)
    v10 = pj.relative_velocities(params, motion.pose, motion.vel).v10
    act = vw.actuator * v10
    power = jnp.sum(act, -1) + jnp.sum(wrench * motion.vel, -1)
    resid = np.abs(np.asarray(power - pj.energy_rate(params, motion)))
    scale = np.maximum(np.asarray(jnp.sum(jnp.abs(act), -1)), 1.0)
    return float(rel.max()), float((resid / scale).max()), float(resid.max())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--designs", type=int, default=200)
    ap.add_argument("--poses", type=int, default=256)
    add_record_options(ap)
    args = ap.parse_args()
    results = Results(args, "accuracy.py")
    worst = [0.0, 0.0, 0.0]
    count = 0
    for seed in range(args.designs):
        params, motion, wrench = random_case(10_000 + seed, args.poses)
        count += len(wrench)
        worst = [max(w, e) for w, e in zip(worst, _errors(params, motion, wrench), strict=True)]
    print(f"random: {args.designs} designs, {count} well-posed poses")
    print(f"  max relative |virtual_work - newton_euler|: {worst[0]:.2e}")
    print(f"  max power-balance residual: {worst[1]:.2e} relative, {worst[2]:.2e} W absolute")
    over = f"{count} random well-posed poses of {args.designs} random designs"
    results.add("accuracy_random_poses", count, "poses", f"poses checked: {over}")
    results.add("accuracy_vw_ne_max_rel", worst[0], "", f"max relative |virtual_work - newton_euler|, {over}")
    results.add("accuracy_power_residual_rel", worst[1], "", f"max relative power-balance residual, {over}")
    results.add("accuracy_power_residual_abs", worst[2], "W", f"max power-balance residual, {over}")
    t = jnp.linspace(0.0, 3.0, 301)
    for example in ("translation", "rotation"):
        motion = pj.paper_motion(t, example)
        rel, prel, pabs = _errors(pj.paper_params(), motion, jnp.zeros((301, 3)))
        print(f"paper {example}: max relative difference {rel:.2e}, power residual {pabs:.2e} W")
        of = f"the paper's {example} example, 301 samples"
        results.add(f"accuracy_paper_{example}_vw_ne_max_rel", rel, "", f"max relative difference, {of}")
        results.add(f"accuracy_paper_{example}_power_residual_abs", pabs, "W", f"power residual, {of}")
    results.save()


if __name__ == "__main__":
    main()
