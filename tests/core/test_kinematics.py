import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import prr3jax as pj
from prr3jax.core import kinematics as kin
from tests.helpers import random_case

RNG_SEEDS = range(5)


def _cases(seed, n=64):
    params, motion, _ = random_case(seed, n)
    return params, motion


def test_central_configuration():
    legs = pj.inverse_kinematics(pj.paper_params(), jnp.zeros(3))
    np.testing.assert_allclose(legs.lam, 0.0, atol=1e-15)
    np.testing.assert_allclose(legs.phi21, 0.0, atol=1e-15)
    np.testing.assert_allclose(legs.phi32, 0.0, atol=1e-15)
    assert bool(jnp.all(legs.reachable))


@pytest.mark.parametrize("seed", RNG_SEEDS)
def test_inverse_kinematics_closes_every_loop(seed):
    """Eq. (5): the chain A0 -> A1 -> A2 -> A3 meets the platform vertex, rod at its length."""
    params, motion = _cases(seed)
    legs = pj.inverse_kinematics(params, motion.pose)
    p = params
    u = np.stack([np.cos(p.guide_angles), np.sin(p.guide_angles)], -1)
    a0 = float(p.base_radius) * np.stack([np.cos(p.base_angles), np.sin(p.base_angles)], -1)
    a2 = a0 + (np.asarray(legs.lam) + np.asarray(p.slider_length))[..., None] * u
    theta = np.asarray(p.guide_angles) + math.pi / 6 + np.asarray(legs.phi21)
    a3_leg = a2 + np.asarray(p.rod_length)[..., None] * np.stack([np.cos(theta), np.sin(theta)], -1)
    beta = motion.pose[:, 2:3] + np.asarray(p.platform_angles)
    a3_plat = motion.pose[:, None, :2] + float(p.platform_radius) * np.stack([np.cos(beta), np.sin(beta)], -1)
    np.testing.assert_allclose(a3_leg, a3_plat, atol=1e-14)


@pytest.mark.parametrize("seed", RNG_SEEDS)
def test_orientation_condition_eq4(seed):
    """Eq. (4): q30_0^T q32 q21 q10 = rot(z, phi) for every leg, where phi is the platform
    orientation measured from the vertices that the legs' chains reach (not the input angle)."""
    params, motion = _cases(seed, 8)
    pose = motion.pose[0]
    legs = pj.inverse_kinematics(params, pose)
    p = params
    theta = np.asarray(p.guide_angles) + math.pi / 6 + np.asarray(legs.phi21)
    u = np.stack([np.cos(p.guide_angles), np.sin(p.guide_angles)], -1)
    a0 = float(p.base_radius) * np.stack([np.cos(p.base_angles), np.sin(p.base_angles)], -1)
    a3 = a0 + (np.asarray(legs.lam) + np.asarray(p.slider_length))[:, None] * u
    a3 = a3 + np.asarray(p.rod_length)[:, None] * np.stack([np.cos(theta), np.sin(theta)], -1)
    edge = a3[1] - a3[0]
    gam = np.asarray(p.platform_angles)
    edge0 = np.array([np.cos(gam[1]) - np.cos(gam[0]), np.sin(gam[1]) - np.sin(gam[0])])
    phi_measured = np.arctan2(edge0[0] * edge[1] - edge0[1] * edge[0], edge0 @ edge)
    a10, a21, a32 = pj.rotation_matrices(params, legs)
    rot = kin.rotation_z(jnp.asarray(math.pi / 6))
    for i in range(3):
        q30 = a32[i] @ a21[i] @ a10[i]
        q30_0 = rot @ rot @ kin.rotation_z(params.guide_angles[i])
        np.testing.assert_allclose(q30_0.T @ q30, kin.rotation_z(jnp.asarray(phi_measured)), atol=1e-12)


def _ik_coords(params, pose):
    legs = pj.inverse_kinematics(params, pose)
    return jnp.stack([legs.lam, legs.phi21, legs.phi32])


@jax.jit
@functools.partial(jax.vmap, in_axes=(None, 0, 0, 0))
def _rates_and_autodiff(params, p, v, a):
    """Eqs. (6) and (9) of one pose, and the same rates by forward-mode autodiff of eq. (5)."""

    def derivative(q, v):
        return jax.jvp(lambda q: _ik_coords(params, q), (q,), (v,))[1]

    d1 = derivative(p, v)
    d2 = jax.jvp(lambda q: derivative(q, v), (p,), (v,))[1] + derivative(p, a)
    rates = jnp.stack(pj.relative_velocities(params, p, v))
    accs = jnp.stack(pj.relative_accelerations(params, p, v, a))
    return rates, d1, accs, d2


@pytest.mark.parametrize("seed", [pytest.param(RNG_SEEDS[0], marks=pytest.mark.quick), *RNG_SEEDS[1:]])
def test_rates_eq6_and_accelerations_eq9_equal_autodiff(seed):
    params, motion = _cases(seed, 16)
    rates, d1, accs, d2 = _rates_and_autodiff(params, *motion)  # every pose in one compiled call
    assert rates.shape == d1.shape == accs.shape == d2.shape == (16, 3, 3)
    for k in range(16):  # pose by pose, as the tolerances are meant
        np.testing.assert_allclose(rates[k], d1[k], rtol=1e-10, atol=1e-12, err_msg=f"pose {k}")
        np.testing.assert_allclose(accs[k], d2[k], rtol=1e-10, atol=1e-11, err_msg=f"pose {k}")


@jax.jit
@functools.partial(jax.vmap, in_axes=(None, 0))
def _inverse_jacobian_and_jacfwd(params, p):
    return pj.inverse_jacobian(params, p), jax.jacfwd(lambda q: pj.inverse_kinematics(params, q).lam)(p)


@pytest.mark.parametrize("seed", RNG_SEEDS)
def test_inverse_jacobian_equals_jacfwd(seed):
    params, motion = _cases(seed, 8)
    jac, expected = _inverse_jacobian_and_jacfwd(params, motion.pose)
    assert jac.shape == (8, 3, 3)
    for k in range(8):
        np.testing.assert_allclose(jac[k], expected[k], rtol=1e-11, atol=1e-13, err_msg=f"pose {k}")


_forward_kinematics = jax.jit(jax.vmap(pj.forward_kinematics, in_axes=(None, 0)))  # single pose: vmap


@pytest.mark.parametrize("seed", [pytest.param(RNG_SEEDS[0], marks=pytest.mark.quick), *RNG_SEEDS[1:]])
def test_forward_kinematics_inverts_inverse_kinematics(seed):
    params, motion = _cases(seed, 8)
    lam = jax.jit(pj.inverse_kinematics)(params, motion.pose).lam
    pose, ok = _forward_kinematics(params, lam)  # a batch of slider positions: one program for all seeds
    assert pose.shape == (8, 3) and np.asarray(ok).shape == (8,)
    for k, p in enumerate(motion.pose):
        assert bool(ok[k])
        np.testing.assert_allclose(pose[k], p, atol=1e-12)


def test_forward_kinematics_gradient_is_the_jacobian():
    params = pj.paper_params()
    p = jnp.array([0.01, -0.02, 0.1])
    lam = pj.inverse_kinematics(params, p).lam
    jac = jax.jit(jax.jacfwd(lambda q: pj.forward_kinematics(params, q)[0]))(lam)
    jac_rev = jax.jit(jax.jacrev(lambda q: pj.forward_kinematics(params, q)[0]))(lam)
    inv = jnp.linalg.inv(pj.inverse_jacobian(params, p))
    np.testing.assert_allclose(jac, inv, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(jac_rev, inv, rtol=1e-9, atol=1e-12)


def test_forward_kinematics_reports_unreachable_slider_positions():
    _, ok = pj.forward_kinematics(pj.paper_params(), jnp.array([0.5, 0.5, 0.5]))
    assert not bool(ok)


def test_out_of_reach_pose_is_nan_and_flagged_per_leg():
    params = pj.paper_params()
    pose = jnp.array([[0.0, 0.0, 0.0], [0.0, 0.5, 0.0]])
    legs = jax.jit(pj.inverse_kinematics)(params, pose)
    assert bool(jnp.all(legs.reachable[0]))
    assert not bool(jnp.all(legs.reachable[1]))
    assert bool(jnp.all(jnp.isnan(legs.lam[1][~legs.reachable[1]])))
    d = jax.jit(pj.diagnostics)(params, pose)
    assert np.all(np.asarray(d.flags[0]) == 0)
    bad = np.asarray(d.flags[1])
    np.testing.assert_array_equal(bad & pj.FLAG_UNREACHABLE > 0, ~np.asarray(legs.reachable[1]))


def test_serial_singularity_is_flagged_at_the_reach_boundary():
    """At the reach boundary the rod is perpendicular to its guide: u.e = 0."""
    params = pj.paper_params()
    # move along +y until leg A's discriminant vanishes; bisection on reachability
    reachable = jax.jit(lambda y: pj.inverse_kinematics(params, jnp.array([0.0, y, 0.0])).reachable.all())
    lo, hi = 0.0, 0.5
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        ok = bool(reachable(mid))
        lo, hi = (mid, hi) if ok else (lo, mid)
    d = pj.diagnostics(params, jnp.array([0.0, lo, 0.0]), serial_tol=1e-6)
    assert float(jnp.nanmin(d.serial_margin)) < 1e-6
    assert np.any(np.asarray(d.flags) & pj.FLAG_SERIAL)


def test_parallel_singularity_is_flagged():
    """Inside the reachable workspace det J_p changes sign (the rod lines become concurrent);
    at the root the pose is flagged on every leg and its loads are NaN."""
    params = pj.paper_params()
    xy = jnp.array([-0.15, -0.145])
    phis = jnp.linspace(-1.5, 0.0, 301)
    poses = jnp.concatenate([jnp.broadcast_to(xy, (301, 2)), phis[:, None]], -1)
    ok = np.asarray(pj.inverse_kinematics(params, poses).reachable).all(-1)
    det = np.linalg.det(
        np.nan_to_num(np.asarray(pj.platform_jacobian(params, poses)[0]))
    )  # NaN: out of reach
    roots = [i for i in range(300) if ok[i] and ok[i + 1] and det[i] * det[i + 1] < 0]
    assert roots, "expected a sign change of det J_p inside the reachable workspace"
    a, b = float(phis[roots[0]]), float(phis[roots[0] + 1])

    det_of = jax.jit(lambda phi: jnp.linalg.det(pj.platform_jacobian(params, jnp.array([*xy, phi]))[0]))

    def det_at(phi):
        return float(det_of(phi))

    for _ in range(60):
        m = 0.5 * (a + b)
        a, b = (m, b) if det_at(a) * det_at(m) > 0 else (a, m)
    pose = jnp.array([*xy, a])
    d = pj.diagnostics(params, pose)
    assert np.all(np.asarray(d.reachable))
    assert np.all(np.asarray(d.flags) == pj.FLAG_PARALLEL)
    far = pj.diagnostics(params, jnp.array([*xy, a + 0.2]))
    assert float(far.parallel_margin) > 1e-3 and np.all(np.asarray(far.flags) == 0)
    loads = pj.inverse_dynamics(params, pj.PlatformMotion(pose, jnp.zeros(3), jnp.zeros(3)))
    assert np.all(np.isnan(np.asarray(loads.actuator)))


def test_pose_shape_and_dtype_errors():
    params = pj.paper_params()
    with pytest.raises(ValueError, match=r"pose: expected shape \(\.\.\., 3\)"):
        pj.inverse_kinematics(params, jnp.zeros(2))
    with pytest.raises(TypeError, match="pose: expected a real float array"):
        pj.inverse_kinematics(params, jnp.zeros(3, complex))
    with pytest.raises(TypeError, match="params: expected prr3jax.RobotParams"):
        pj.inverse_kinematics({"a": 1}, jnp.zeros(3))


def test_public_rates_and_jacobians_are_nan_for_legs_out_of_reach():
    params = pj.paper_params()
    pose, vel = jnp.array([0.0, 0.25, 0.0]), jnp.array([0.1, 0.0, 0.0])
    out = ~np.asarray(pj.inverse_kinematics(params, pose).reachable)
    assert out.any() and not out.all()
    rates = pj.relative_velocities(params, pose, vel)
    accs = pj.relative_accelerations(params, pose, vel, vel)
    jp, d = pj.platform_jacobian(params, pose)
    for arr in (*rates, *accs, d):
        a = np.asarray(arr)
        assert np.all(np.isnan(a[out])) and np.all(np.isfinite(a[~out]))
    assert np.all(np.isnan(np.asarray(jp)[out])) and np.all(
        np.isnan(np.asarray(pj.inverse_jacobian(params, pose))[out])
    )
    assert np.isnan(float(pj.mechanical_energy(params, pose, vel)))
    assert np.isnan(float(pj.energy_rate(params, pj.PlatformMotion(pose, vel, vel))))
