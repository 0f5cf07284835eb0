"""The leg seam (core/leg.py): a second leg type plugs in through ``RobotParams.leg`` alone.

The trivial leg here is the PRR leg with massless bodies. Its loads have a closed form that
this file computes on its own: each rod is then a two-force member, so ``f32_i = T_i e_i`` with
``J_p^T T`` equal to the platform's wrench (eq. 10), and the massless slider passes ``T_i e_i``
on to its guide (``f10 = T u.e``, ``f10y = T u x e``, ``m10 = l1 T u x e``).
"""

import pickle

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import prr3jax as pj
from prr3jax.core.prr import PRR, LegWrench, PRRLeg


class MasslessPRR(PRRLeg):
    """A PRR leg whose slider and rod have no mass: only its body wrenches differ."""

    name = "massless PRR"

    def __repr__(self) -> str:
        return "MasslessPRR"

    def body_wrenches(self, params, g, vel, acc):
        zero = jnp.zeros_like(g.ex)
        return LegWrench(zero, zero, zero, zero, zero, zero)


MASSLESS = MasslessPRR()


def _two_force_loads(params, motion):
    """The loads of massless legs from the platform's balance alone (this file's own solve)."""
    jp, ue = pj.platform_jacobian(params, motion.pose)  # rows (e_i, sigma_i x e_i)
    w = pj.body_wrenches(params, motion)
    platform = jnp.stack([w.platform_fx, w.platform_fy, w.platform_m], -1)
    tension = jnp.linalg.solve(jnp.swapaxes(jp, -1, -2), platform[..., None])[..., 0]
    e = jp[..., :2]  # (..., 3 legs, 2)
    alpha = params.guide_angles
    u = jnp.stack([jnp.cos(alpha), jnp.sin(alpha)], -1)
    u_cross_e = u[..., 0] * e[..., 1] - u[..., 1] * e[..., 0]
    return {
        "actuator": tension * ue,
        "guide_normal": tension * u_cross_e,
        "guide_moment": params.slider_length * tension * u_cross_e,
        "slider_rod": tension[..., None] * e,
        "rod_platform": tension[..., None] * e,
    }


@pytest.fixture(scope="module")
def motion():
    return pj.paper_motion(jnp.linspace(0.0, 3.0, 61), "rotation")


def test_the_default_leg_is_the_prr_leg():
    assert pj.paper_params().leg is PRR
    assert pickle.loads(pickle.dumps(PRR)) == PRR and MASSLESS != PRR
    assert PRR.coordinate_names == ("lam", "phi21", "phi32")
    assert len(PRR.load_names) == 7


def test_a_massless_leg_gives_the_two_force_member_loads(motion):
    params = pj.paper_params().replace(leg=MASSLESS)
    loads = pj.inverse_dynamics(params, motion)
    expected = _two_force_loads(params, motion)
    scale = float(jnp.max(jnp.abs(expected["actuator"])))
    for name, value in expected.items():
        np.testing.assert_allclose(getattr(loads, name), value, rtol=0, atol=1e-12 * scale, err_msg=name)
    # and the legs' masses did matter for the PRR leg, so the comparison above is not vacuous
    prr = pj.inverse_dynamics(pj.paper_params(), motion)
    assert float(jnp.max(jnp.abs(prr.actuator - loads.actuator))) > 1.0


def test_the_leg_type_reaches_maps_and_gradients_through_the_core(motion):
    """load_map and jax.grad use the massless leg without a change outside core/leg.py's users."""
    params = pj.paper_params().replace(leg=MASSLESS)
    x, y = np.linspace(-0.04, 0.04, 5), np.linspace(-0.03, 0.03, 4)
    acc = np.array([0.3, -0.2, 0.5])
    grid = pj.load_map(params, x, y, [0.0], acc=acc)
    gx, gy = np.meshgrid(x, y, indexing="ij")
    pose = np.stack([gx, gy, np.zeros_like(gx)], -1)
    one = pj.inverse_dynamics(
        params, pj.PlatformMotion(pose, np.zeros_like(pose), np.broadcast_to(acc, pose.shape))
    )
    np.testing.assert_allclose(np.squeeze(grid.loads.actuator), one.actuator, rtol=1e-13, atol=1e-12)
    # the leg masses no longer enter the loads: their gradient is zero, the platform's is not
    grad = jax.grad(lambda p: jnp.sum(pj.inverse_dynamics(p, motion).actuator ** 2))(params)
    assert float(jnp.max(jnp.abs(grad.rod_mass))) == 0.0
    assert float(jnp.abs(grad.platform_mass)) > 0.0


def test_newton_euler_refuses_a_leg_it_does_not_model(motion):
    params = pj.paper_params().replace(leg=MASSLESS)
    with pytest.raises(ValueError, match="newton_euler.*MasslessPRR"):
        pj.inverse_dynamics(params, motion, method="newton_euler")
