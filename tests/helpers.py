"""Random designs and motions for the tests (float64)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

import prr3jax as pj


def random_params(rng: np.random.Generator) -> pj.RobotParams:
    """A design near the paper's: per-leg lengths, masses, centre-of-mass offsets and inertias
    varied independently, gravity in a random direction."""
    p = pj.paper_params().as_dict()
    leg = lambda lo, hi: rng.uniform(lo, hi, 3)  # noqa: E731
    g_angle = rng.uniform(0, 2 * np.pi)
    l1 = p["slider_length"] * leg(0.8, 1.2)
    l2 = p["rod_length"] * leg(0.9, 1.2)
    return pj.RobotParams(
        base_radius=p["base_radius"] * rng.uniform(0.95, 1.05),
        base_angles=p["base_angles"] + leg(-0.05, 0.05),
        guide_angles=p["guide_angles"] + leg(-0.05, 0.05),
        platform_radius=p["platform_radius"] * rng.uniform(0.9, 1.1),
        platform_angles=p["platform_angles"] + leg(-0.05, 0.05),
        slider_length=l1,
        rod_length=l2,
        slider_mass=leg(0.5, 2.0),
        slider_com=l1 * leg(-0.2, 1.2),
        rod_mass=leg(0.5, 2.5),
        rod_com=l2 * leg(0.1, 0.9),
        rod_inertia=leg(0.002, 0.02),
        platform_mass=rng.uniform(1.0, 5.0),
        platform_inertia=rng.uniform(0.005, 0.05),
        gravity=9.81 * rng.uniform(0.0, 1.5) * np.array([np.cos(g_angle), np.sin(g_angle)]),
        allow_outside_com=True,  # slider_com in [-0.2, 1.2] l1: offsets beyond the slider too
    )


def random_motion(rng: np.random.Generator, n: int) -> pj.PlatformMotion:
    pose = np.column_stack([rng.uniform(-0.03, 0.03, (n, 2)), rng.uniform(-0.3, 0.3, n)])
    vel = rng.normal(0, 1, (n, 3)) * np.array([0.2, 0.2, 1.0])
    acc = rng.normal(0, 1, (n, 3)) * np.array([1.0, 1.0, 5.0])
    return pj.PlatformMotion(pose, vel, acc)


def well_posed(params: pj.RobotParams, pose, margin: float = 0.1) -> np.ndarray:
    """Poses that are reachable with a margin from both kinds of singularity."""
    d = pj.diagnostics(params, pose)
    serial = np.nan_to_num(np.asarray(d.serial_margin), nan=-1.0).min(axis=-1)
    parallel = np.nan_to_num(np.asarray(d.parallel_margin), nan=-1.0)
    return (serial > margin) & (parallel > margin)


def load_vector(loads: pj.JointLoads) -> np.ndarray:
    """The 21 load components of each pose, ``(..., 21)``, as a NumPy array."""
    return np.asarray(load_vector_jnp(loads))


def load_vector_jnp(loads: pj.JointLoads):
    """The 21 load components of each pose, ``(..., 21)``, as a traceable ``jnp`` array (for
    objectives and derivatives)."""
    return jnp.concatenate(
        [loads.actuator, loads.guide_normal, loads.guide_moment]
        + [loads.slider_rod[..., k] for k in range(2)]
        + [loads.rod_platform[..., k] for k in range(2)],
        axis=-1,
    )


def random_case(seed: int, n: int = 128):
    """A random design, its well-posed poses among ``n`` random motions, and random wrenches."""
    rng = np.random.default_rng(seed)
    params = random_params(rng)
    motion = random_motion(rng, n)
    keep = well_posed(params, motion.pose)
    assert keep.sum() > n // 4, "too few well-posed random poses to test"
    motion = pj.PlatformMotion(*(np.asarray(a)[keep] for a in motion))
    wrench = rng.normal(0, 1, (int(keep.sum()), 3)) * np.array([20.0, 20.0, 2.0])
    return params, motion, wrench
