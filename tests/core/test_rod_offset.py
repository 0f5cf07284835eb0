"""The rods' centres of mass off their axes: ``rod_com`` ``(3, 2)``, along and across the rod
(issue 30; across = to the left of e, as parroblib's ``rSges``).

The loads with an offset are checked against the independent routes: Newton-Euler per body (its
own rod moment row), the power balance (the energies' own body positions), the Hessian of the
kinetic energy, and the gradients by ``check_grads``; the test's own geometry is
tests/core/test_first_principles.py's, MuJoCo's model tests/cli/test_mjcf.py's.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

import prr3jax as pj
from prr3jax.cli import formats
from tests.helpers import load_vector, load_vector_jnp, random_case

N = 48  # poses of every case: one shape, one compile per program
SEEDS = range(4)


def offset_case(seed):
    """A random design of tests.helpers with the rods' centres of mass up to 4 cm off their axes,
    N well-posed random motion samples and random wrenches."""
    params, motion, wrench = random_case(seed, N)
    across = np.random.default_rng(100 + seed).uniform(-0.04, 0.04, 3)
    return params.replace(rod_com=np.column_stack([params.rod_com, across])), motion, wrench


def _relative(a, b):
    a, b = load_vector(a), load_vector(b)
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


@pytest.mark.parametrize("seed", SEEDS)
def test_virtual_work_equals_newton_euler_and_the_offset_matters(seed):
    params, motion, wrench = offset_case(seed)
    vw = pj.inverse_dynamics(params, motion, wrench=wrench)
    ne = pj.inverse_dynamics(params, motion, wrench=wrench, method="newton_euler")
    assert np.all(np.asarray(vw.valid))
    assert _relative(vw, ne) < 1e-12
    on_axis = pj.inverse_dynamics(params.replace(rod_com=params.rod_com_along), motion, wrench=wrench)
    assert _relative(on_axis, vw) > 1e-3  # the comparison sees the offset


@pytest.mark.parametrize("seed", SEEDS)
def test_power_balance(seed):
    """Actuator power + the wrench's = d/dt (kinetic + potential energy), the energies from the
    bodies' own positions (the rod's centre of mass at A2 + c2 e + d2 e_perp)."""
    params, motion, wrench = offset_case(seed)
    loads = pj.inverse_dynamics(params, motion, wrench=wrench)
    v10 = pj.relative_velocities(params, motion.pose, motion.vel).v10
    power = jnp.sum(loads.actuator * v10, -1) + jnp.sum(wrench * motion.vel, -1)
    scale = np.maximum(np.asarray(jnp.sum(jnp.abs(loads.actuator * v10), -1)), 1.0)
    assert np.max(np.abs(np.asarray(power - pj.energy_rate(params, motion))) / scale) < 1e-11


def test_task_space_mass_is_the_hessian_of_kinetic_energy():
    params, motion, wrench = offset_case(0)
    ts = pj.task_space_dynamics(params, motion.pose, motion.vel, wrench)
    hess = jax.vmap(jax.hessian(lambda x, v: pj.mechanical_energy(params, x, v), argnums=1))(
        motion.pose, motion.vel
    )
    mass = np.asarray(ts.mass)
    np.testing.assert_allclose(mass, np.asarray(hess), rtol=1e-10, atol=1e-12 * np.abs(mass).max())
    actuator = pj.inverse_dynamics(params, motion, wrench=wrench).actuator
    out = pj.forward_dynamics(params, motion.pose, motion.vel, actuator, wrench=wrench)
    np.testing.assert_allclose(out.acc, motion.acc, rtol=0, atol=1e-10 * np.abs(motion.acc).max())


def test_nothing_across_is_the_axis():
    """``(3, 2)`` with zeros across gives the ``(3,)`` model's loads (to a few ulps: the programs
    differ by the terms in d2)."""
    params, motion, wrench = random_case(0, N)
    zero = params.replace(rod_com=np.column_stack([params.rod_com, np.zeros(3)]))
    assert zero.rod_com_off_axis and not params.rod_com_off_axis
    np.testing.assert_array_equal(zero.rod_com_across, params.rod_com_across)
    for method in pj.METHODS:
        a = pj.inverse_dynamics(zero, motion, wrench=wrench, method=method)
        b = pj.inverse_dynamics(params, motion, wrench=wrench, method=method)
        assert _relative(a, b) < 8 * np.finfo(float).eps


def test_gradients_match_finite_differences():
    """``check_grads`` (forward and reverse) of the loads w.r.t. ``rod_com`` (3, 2) and the rod
    masses, through the virtual-work solve."""
    params, motion, wrench = offset_case(1)
    m = pj.PlatformMotion(*(jnp.asarray(a)[:6] for a in motion))
    weights = jnp.asarray(np.random.default_rng(5).normal(size=(6, 21)))

    def f(rod_com, rod_mass):
        loads = pj.inverse_dynamics(params.replace(rod_com=rod_com, rod_mass=rod_mass), m, wrench=wrench[:6])
        return jnp.sum(weights * load_vector_jnp(loads))

    args = (jnp.asarray(params.rod_com), jnp.asarray(params.rod_mass))
    check_grads(jax.jit(f), args, order=1, modes=("fwd", "rev"))
    grad = jax.jit(jax.grad(f))(*args)
    assert grad.shape == (3, 2) and np.all(np.abs(np.asarray(grad)[:, 1]) > 0)


def test_designs_stacked_and_mapped_equal_one_by_one():
    p0, motion, wrench = offset_case(2)
    p1 = p0.replace(rod_com=np.asarray(p0.rod_com) * [1.0, -1.5])
    stacked = jax.tree_util.tree_map(lambda a, b: jnp.stack([a, b]), p0, p1)
    assert np.shape(stacked.rod_com) == (2, 3, 2) and stacked.rod_com_off_axis
    both = jax.vmap(lambda p: pj.inverse_dynamics(p, motion, wrench=wrench))(stacked)
    for k, p in enumerate((p0, p1)):
        one = pj.inverse_dynamics(p, motion, wrench=wrench)
        np.testing.assert_allclose(load_vector(both)[k], load_vector(one), rtol=1e-13, atol=1e-12)
    # a load map of the design takes it: its loads are the poses' own
    x, y, phi = np.linspace(-0.02, 0.02, 3), np.linspace(-0.01, 0.01, 2), np.array([0.0, 0.2])
    lm = pj.load_map(p0, x, y, phi, progress=False)
    grid = np.stack(np.meshgrid(x, y, phi, indexing="ij"), -1).reshape(-1, 3)
    still = pj.PlatformMotion(grid, np.zeros_like(grid), np.zeros_like(grid))
    expected = pj.inverse_dynamics(p0, still).actuator
    np.testing.assert_allclose(np.asarray(lm.loads.actuator).reshape(-1, 3), expected, rtol=1e-12, atol=1e-12)


def test_the_model_checks_name_the_leg_and_the_component():
    p = pj.paper_params()
    com = np.array([[0.1, 0.01], [0.1, np.nan], [0.1, 0.0]])
    with pytest.raises(ValueError, match=r"rod_com \(leg B, across\).*finite"):
        p.replace(rod_com=com)
    with pytest.raises(ValueError, match=r"rod_com \(leg C, along the rod\).*outside the body"):
        p.replace(rod_com=np.array([[0.1, 0.0], [0.1, 0.0], [0.25, 0.0]]))
    p.replace(rod_com=np.array([[0.1, 0.0], [0.1, 0.0], [0.25, 0.0]]), allow_outside_com=True)
    with pytest.raises(ValueError, match=r"rod_com.*\(\.\.\., 3\) or \(\.\.\., 3, 2\)"):
        p.replace(rod_com=np.array([0.1, 0.01]))
    with pytest.raises(ValueError, match="design-stack shape"):
        p.replace(rod_com=np.zeros((2, 3, 2)) + 0.1)
    q = p.replace(rod_com=np.array([[0.1, 0.01], [0.12, -0.02], [0.08, 0.0]]))
    np.testing.assert_array_equal(q.rod_com_along, [0.1, 0.12, 0.08])
    np.testing.assert_array_equal(q.rod_com_across, [0.01, -0.02, 0.0])


def test_params_file_takes_along_and_across(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_text("rod_com = [[0.1, 0.01], [0.1, 0.0], [0.1, -0.005]]\n")
    params = formats.load_params(path)
    np.testing.assert_array_equal(params.rod_com, [[0.1, 0.01], [0.1, 0.0], [0.1, -0.005]])
    path.write_text("rod_com = [[0.1], [0.1], [0.1]]\n")
    with pytest.raises(formats.ParamsError, match=r"rod_com.*\[\[along, across\]"):
        formats.load_params(path)
