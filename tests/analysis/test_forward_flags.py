"""forward_dynamics flags non-finite actuator forces and overflow as inverse_dynamics does
(issue 31 item 4): NaN acceleration, ``FLAG_NONFINITE`` / ``FLAG_OVERFLOW`` on every leg, not
valid, eagerly and under ``jit``, with and without friction."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import prr3jax as pj

NAN, INF = float("nan"), float("inf")
# actuator forces at the centre pose at rest: fine, NaN, inf, huge (the solve overflows), fine
ACTUATOR = np.array(
    [[1.0, -2.0, 3.0], [NAN, 0.0, 0.0], [0.0, -INF, 0.0], [1e308, 1e308, 1e308], [0.0, 0.0, 0.0]]
)
WANT = [0, pj.FLAG_NONFINITE, pj.FLAG_NONFINITE, pj.FLAG_OVERFLOW, 0]


@pytest.mark.parametrize(
    "friction", [None, pj.Friction(guide_coulomb=0.15, guide_viscous=2.0, smoothing=1e-3)]
)
def test_non_finite_and_overflowing_actuator_forces_are_flagged(friction):
    params = pj.paper_params()
    pose = jnp.zeros((5, 3))
    vel = jnp.zeros((5, 3))

    def call(p, v, f):
        return pj.forward_dynamics(params, p, v, f, friction=friction)

    for out in (call(pose, vel, ACTUATOR), jax.jit(call)(pose, vel, ACTUATOR)):
        flags, acc = np.asarray(out.flags), np.asarray(out.acc)
        for k, want in enumerate(WANT):
            assert np.all(flags[k] == want), (k, flags[k])
            assert np.all(np.isfinite(acc[k])) == (want == 0), (k, acc[k])
            assert bool(out.valid[k]) == (want == 0)


def test_batch_shapes_that_do_not_broadcast_are_named():
    params = pj.paper_params()
    with pytest.raises(ValueError, match=r"pose \(5, 3\), vel \(5, 3\), actuator \(4, 3\): the batch shapes"):
        pj.forward_dynamics(params, jnp.zeros((5, 3)), jnp.zeros((5, 3)), jnp.zeros((4, 3)))
    with pytest.raises(ValueError, match=r"pose \(2, 3\), vel \(3, 3\): the batch shapes"):
        pj.task_space_dynamics(params, jnp.zeros((2, 3)), jnp.zeros((3, 3)))
