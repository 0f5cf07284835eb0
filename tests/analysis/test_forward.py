"""Forward dynamics, simulation, control and guide friction (prr3jax.analysis.forward, prr3jax.core.friction).

Each result is checked against an independent route: the task-space mass against the Hessian of
the kinetic energy (body states by forward-mode AD of the positions, prr3jax.core.newton_euler), the
forward dynamics against the inverse dynamics of both methods, the simulation against energy
conservation and against the closed-form error dynamics of computed torque.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

import prr3jax as pj
from prr3jax.core import friction as fr
from tests.helpers import load_vector, random_case

SEEDS = range(4)
POSES = 24  # one shape for every seed: each program compiles once


def case(seed):
    params, motion, wrench = random_case(seed)
    return params, pj.PlatformMotion(*(a[:POSES] for a in motion)), wrench[:POSES]


FRICTION = pj.Friction(guide_coulomb=0.15, guide_viscous=2.0, smoothing=1e-3)


def zero_force(t, pose, vel):
    return jnp.zeros(3, pose.dtype)


def _reference(t):
    return pj.paper_motion(t, "rotation")


def feedforward(t, pose, vel):
    return pj.inverse_dynamics(pj.paper_params(), _reference(t)).actuator


@pytest.mark.parametrize("seed", SEEDS)
def test_task_space_mass_is_the_hessian_of_kinetic_energy(seed):
    """``M = J^T A`` equals ``d^2 T / d x'^2`` (T from the body states of newton_euler), is
    symmetric positive definite, and ``J^T f = M x'' + h`` reproduces both inverse-dynamics methods."""
    params, motion, wrench = case(seed)
    ts = pj.task_space_dynamics(params, motion.pose, motion.vel, wrench)
    assert np.all(np.asarray(ts.flags) == 0)
    hess = jax.vmap(jax.hessian(lambda x, v: pj.mechanical_energy(params, x, v), argnums=1))(
        motion.pose, motion.vel
    )
    mass = np.asarray(ts.mass)
    np.testing.assert_allclose(mass, np.asarray(hess), rtol=1e-10, atol=1e-12 * np.abs(mass).max())
    assert np.all(np.linalg.eigvalsh(0.5 * (mass + np.swapaxes(mass, -1, -2))) > 0)
    for method in pj.METHODS:
        loads = pj.inverse_dynamics(params, motion, wrench=wrench, method=method)
        f = np.einsum("nij,nj->ni", ts.actuator_mass, motion.acc) + ts.actuator_bias
        np.testing.assert_allclose(f, loads.actuator, rtol=1e-10, atol=1e-10 * np.abs(loads.actuator).max())
        gen = np.einsum("nji,nj->ni", ts.jacobian, loads.actuator)  # J^T f
        lhs = np.einsum("nij,nj->ni", mass, motion.acc) + ts.bias
        np.testing.assert_allclose(lhs, gen, rtol=1e-10, atol=1e-10 * np.abs(gen).max())


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("friction", [None, FRICTION], ids=["frictionless", "friction"])
def test_forward_dynamics_inverts_inverse_dynamics(seed, friction):
    params, motion, wrench = case(seed)
    loads = pj.inverse_dynamics(params, motion, wrench=wrench, friction=friction)
    out = pj.forward_dynamics(
        params, motion.pose, motion.vel, loads.actuator, wrench=wrench, friction=friction
    )
    assert bool(jnp.all(out.valid))
    scale = np.abs(np.asarray(motion.acc)).max()
    assert np.max(np.abs(np.asarray(out.acc - motion.acc))) < 1e-10 * scale


@jax.jit
def _lagrange_acceleration(params, pose, vel, actuator, wrench):
    """The acceleration from Lagrange's equations written from the energies alone
    (``mechanical_energy``: the bodies' positions of newton_euler, none of eqs. 6-17): ``M x'' + h =
    J^T f + W`` with ``M = d2T/dv2``, ``h = d/dx(dT/dv) v - dT/dx + dV/dx`` and the actuators'
    generalised forces ``J^T f = d(f . lam(x))/dx`` (``lam`` by inverse kinematics)."""

    def one(x, v, f, w):
        def potential(q):
            return pj.mechanical_energy(params, q, jnp.zeros_like(q))

        def kinetic(q, u):
            return pj.mechanical_energy(params, q, u) - potential(q)

        mass = jax.hessian(kinetic, argnums=1)(x, v)
        mixed = jax.jacfwd(jax.grad(kinetic, argnums=1), argnums=0)(x, v)
        h = mixed @ v - jax.grad(kinetic, argnums=0)(x, v) + jax.grad(potential)(x)
        generalised = jax.grad(lambda q: jnp.dot(f, pj.inverse_kinematics(params, q).lam))(x)
        return jnp.linalg.solve(mass, generalised + w - h)

    return jax.vmap(one)(pose, vel, actuator, wrench)


@pytest.mark.parametrize("seed", SEEDS[:2])
def test_forward_dynamics_equals_lagranges_equations_of_the_energies(seed):
    """Random actuator forces (not the inverse dynamics' own): ``forward_dynamics`` against the
    energy route, which shares nothing with eqs. (6)-(17)."""
    params, motion, wrench = case(seed)
    actuator = np.random.default_rng(seed).normal(0.0, 20.0, (POSES, 3))
    out = pj.forward_dynamics(params, motion.pose, motion.vel, actuator, wrench=wrench)
    assert bool(jnp.all(out.valid))
    expected = np.asarray(_lagrange_acceleration(params, motion.pose, motion.vel, actuator, wrench))
    assert np.max(np.abs(np.asarray(out.acc) - expected)) < 1e-9 * np.abs(expected).max()


def test_forward_dynamics_flags_a_singular_pose_with_nan():
    params = pj.paper_params()
    far = jnp.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0]])  # the second is out of reach
    out = pj.forward_dynamics(params, far, jnp.zeros((2, 3)), jnp.zeros((2, 3)))
    assert np.all(np.isfinite(out.acc[0])) and np.all(np.isnan(out.acc[1]))
    assert np.all(np.asarray(out.flags[0]) == 0) and np.any(np.asarray(out.flags[1]) & pj.FLAG_UNREACHABLE)


@pytest.mark.parametrize("method", pj.METHODS)
def test_friction_adds_the_contact_formula_to_the_actuator_and_nothing_else(method):
    params, motion, wrench = case(7)
    plain = pj.inverse_dynamics(params, motion, wrench=wrench, method=method)
    rough = pj.inverse_dynamics(params, motion, wrench=wrench, method=method, friction=FRICTION)
    v10 = np.asarray(pj.relative_velocities(params, motion.pose, motion.vel).v10)
    l1 = np.asarray(params.slider_length)
    n2 = np.asarray(plain.guide_moment) / l1  # contact force at A2
    n1 = np.asarray(plain.guide_normal) - n2  # contact force at A1
    mu, b, vs = FRICTION
    expected = mu * (np.abs(n1) + np.abs(n2)) * np.tanh(v10 / vs) + b * v10
    np.testing.assert_allclose(np.asarray(rough.actuator - plain.actuator), expected, rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(expected)) > 1.0  # the friction is not negligible in this test
    np.testing.assert_array_equal(load_vector(rough)[:, 3:], load_vector(plain)[:, 3:])


def test_friction_is_refused_when_negative_or_not_a_friction():
    params, motion, _ = case(0)
    with pytest.raises(ValueError, match="Friction.guide_coulomb"):
        pj.inverse_dynamics(params, motion, friction=pj.Friction(guide_coulomb=-0.1))
    with pytest.raises(TypeError, match="friction: expected prr3jax.Friction"):
        pj.inverse_dynamics(params, motion, friction=0.1)
    assert fr.check_friction(None) is None


def test_free_motion_conserves_energy_over_ten_seconds():
    """No actuator force, no friction, no gravity: T stays constant to the solver's tolerance."""
    params = pj.paper_params().replace(gravity=np.zeros(2))
    ts = jnp.linspace(0.0, 10.0, 201)
    sim = pj.simulate_forward(params, jnp.zeros(3), jnp.array([2e-3, -1e-3, 0.02]), ts, zero_force)
    assert bool(sim.ok)
    energy = np.asarray(pj.mechanical_energy(params, sim.motion.pose, sim.motion.vel))
    assert np.max(np.abs(energy - energy[0])) / energy[0] < 1e-8
    assert np.max(np.abs(np.asarray(sim.motion.pose[-1]))) > 1e-3  # it did move


def test_falling_under_gravity_conserves_kinetic_plus_potential_energy_and_stops_at_the_edge():
    params = pj.paper_params()
    ts = jnp.linspace(0.0, 0.05, 201)
    sim = pj.simulate_forward(params, jnp.zeros(3), jnp.zeros(3), ts, zero_force)
    energy = np.asarray(pj.mechanical_energy(params, sim.motion.pose, sim.motion.vel))
    kinetic = energy - energy[0]  # potential released, as kinetic energy, must balance
    assert float(sim.motion.vel[-1, 1]) < -0.05  # it falls
    scale = np.abs(
        np.asarray(pj.mechanical_energy(params.replace(gravity=np.zeros(2)), *sim.motion[:2]))
    ).max()
    assert np.max(np.abs(kinetic)) < 1e-8 * scale
    with pytest.raises(
        pj.ForwardSimulationError,
        match=r"comes within 0.001 of a singularity or leaves the workspace at t = ",
    ):
        pj.simulate_forward(params, jnp.zeros(3), jnp.zeros(3), jnp.linspace(0.0, 5.0, 201), zero_force)


def test_feedforward_reproduces_the_reference_for_two_seconds():
    ts = jnp.linspace(0.0, 2.0, 201)
    sim = pj.simulate_forward(
        pj.paper_params(), jnp.zeros(3), jnp.zeros(3), ts, feedforward, rtol=1e-12, atol=1e-14
    )
    ref = _reference(ts)
    assert float(jnp.max(jnp.abs(sim.motion.pose[:, :2] - ref.pose[:, :2]))) < 1e-7
    assert float(jnp.max(jnp.abs(sim.motion.pose[:, 2] - ref.pose[:, 2]))) < 1e-6  # rad; 0.1 m lever
    np.testing.assert_allclose(sim.actuator, pj.inverse_dynamics(pj.paper_params(), ref).actuator, rtol=1e-6)


def test_computed_torque_with_an_exact_model_gives_the_closed_form_error():
    """With the model equal to the robot, ``e'' + kd e' + kp e = 0``: from e(0) = e0, e'(0) = 0 and
    a critically damped kd = 2 sqrt(kp), ``e(t) = e0 (1 + w t) exp(-w t)``."""
    params = pj.paper_params()
    w = 10.0
    control = pj.computed_torque(params, _reference, kp=w * w, kd=2 * w)
    e0 = jnp.array([0.004, -0.003, 0.02])
    ts = jnp.linspace(0.0, 1.0, 101)
    sim = pj.simulate_forward(params, -e0, jnp.zeros(3), ts, control)  # reference starts at 0
    error = np.asarray(_reference(ts).pose - sim.motion.pose)
    expected = np.asarray(e0)[None] * ((1 + w * ts) * jnp.exp(-w * ts))[:, None]
    np.testing.assert_allclose(error, expected, atol=1e-8)


def _hold(t):
    zero = jnp.zeros(3, jnp.asarray(t).dtype)
    return pj.PlatformMotion(zero, zero, zero)


def test_computed_torque_with_a_wrong_payload_converges_to_the_predicted_offset():
    """The model misses 1.5 kg on the platform: holding the centre, the PD loop settles where its
    force makes up the model's error, ``kp A_m(x) e = b_r(x) - b_m(x)`` (static equilibrium)."""
    model = pj.paper_params()
    robot = model.replace(platform_mass=4.5)
    kp = 400.0
    control = pj.computed_torque(model, _hold, kp=kp, kd=40.0)
    ts = jnp.linspace(0.0, 2.0, 201)
    sim = pj.simulate_forward(robot, jnp.array([0.004, -0.003, 0.02]), jnp.zeros(3), ts, control)
    end, still = sim.motion.pose[-1], jnp.zeros(3)
    assert float(jnp.max(jnp.abs(sim.motion.vel[-1]))) < 1e-9  # settled
    tr, tm = pj.task_space_dynamics(robot, end, still), pj.task_space_dynamics(model, end, still)
    predicted = jnp.linalg.solve(kp * tm.actuator_mass, tr.actuator_bias - tm.actuator_bias)
    np.testing.assert_allclose(-end, predicted, rtol=1e-6)
    assert float(jnp.abs(end[1])) > 1e-3  # the offset is real: the wrong payload sags the platform


def test_vmap_over_initial_states_equals_one_at_a_time():
    params = pj.paper_params().replace(gravity=np.zeros(2))
    ts = jnp.linspace(0.0, 0.5, 201)
    vel0 = jnp.array([[1e-3, 0.0, 0.0], [0.0, 2e-3, 0.01], [-1e-3, 1e-3, -0.02]])

    def final_pose(v):
        return pj.simulate_forward(params, jnp.zeros(3), v, ts, zero_force).motion.pose[-1]

    batched = jax.vmap(final_pose)(vel0)
    one = jnp.stack([final_pose(v) for v in vel0])
    np.testing.assert_allclose(batched, one, rtol=1e-9, atol=1e-14)


def test_gradients_of_a_simulated_quantity_match_finite_differences():
    """Through the adaptive solve: w.r.t. a mass of the robot and a controller gain."""
    ts = jnp.linspace(0.0, 0.2, 5)
    start = jnp.array([0.002, -0.001, 0.01])

    def final_error(platform_mass, kp):
        robot = pj.paper_params().replace(platform_mass=platform_mass)
        control = pj.computed_torque(pj.paper_params(), _reference, kp=kp, kd=20.0)
        sim = pj.simulate_forward(robot, start, jnp.zeros(3), ts, control)
        return jnp.sum((sim.motion.pose[-1] - _reference(ts[-1]).pose) ** 2) * 1e6

    check_grads(jax.jit(final_error), (3.5, 100.0), order=1, modes=["rev"], eps=1e-4, atol=1e-6, rtol=1e-5)


def test_gradients_of_the_forward_dynamics_with_friction_match_finite_differences():
    params, motion, wrench = case(3)
    pose, vel = motion.pose[:4], motion.vel[:4]
    f = pj.inverse_dynamics(params, pj.PlatformMotion(pose, vel, motion.acc[:4])).actuator

    def acc(rod_mass, mu, b):
        p = params.replace(rod_mass=rod_mass)
        return pj.forward_dynamics(p, pose, vel, f, friction=pj.Friction(mu, b, 1e-2)).acc

    check_grads(jax.jit(acc), (params.rod_mass, 0.1, 1.5), order=1, modes=["fwd", "rev"], eps=1e-6)


def test_simulate_forward_checks_the_times_and_traces_under_a_callers_jit():
    """A bad ``ts`` is named; a concrete ``ts`` closed over by a caller's ``jit`` is checked on the
    host, not traced (tracing only: ``make_jaxpr`` compiles nothing)."""
    params = pj.paper_params()
    with pytest.raises(ValueError, match=r"ts must increase strictly; ts\[2\] = 0.1 follows 0.2"):
        pj.simulate_forward(params, jnp.zeros(3), jnp.zeros(3), jnp.array([0.0, 0.2, 0.1]), zero_force)
    ts = jnp.linspace(0.0, 0.1, 3)
    jaxpr = jax.make_jaxpr(lambda p: pj.simulate_forward(params, p, jnp.zeros(3), ts, zero_force).t_stop)
    assert jaxpr(jnp.zeros(3)) is not None
