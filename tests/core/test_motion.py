import math

import jax.numpy as jnp
import numpy as np
import pytest

import prr3jax as pj


def test_paper_motion_formula_eq3():
    t = jnp.linspace(0.0, 3.0, 7)
    m = pj.paper_motion(t, "general")
    s = 1 - np.cos(np.pi * np.asarray(t) / 3)
    np.testing.assert_allclose(m.pose, np.outer(s, [-0.025, 0.025, math.pi / 12]), atol=1e-15)
    np.testing.assert_allclose(pj.paper_motion(t, "translation").pose[:, 2], 0.0)
    np.testing.assert_allclose(pj.paper_motion(t, "rotation").pose[:, :2], 0.0)
    # starts and ends at rest
    np.testing.assert_allclose(np.asarray(m.vel)[[0, -1]], 0.0, atol=1e-15)


def test_motion_from_function_equals_closed_form_derivatives():
    amp = jnp.array([-0.025, 0.025, math.pi / 12])
    t = jnp.linspace(0.0, 3.0, 13)
    auto = pj.motion_from_function(lambda s: amp * (1 - jnp.cos(jnp.pi * s / 3)), t)
    exact = pj.paper_motion(t, "general")
    for a, b in zip(auto, exact, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-14)
    one = pj.motion_from_function(lambda s: amp * s**2, 0.5)
    np.testing.assert_allclose(one.acc, 2 * amp)


def test_motion_errors():
    with pytest.raises(ValueError, match="unknown example 'spin'"):
        pj.paper_motion(0.0, "spin")
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        pj.motion_from_function(lambda s: jnp.array([s, s]), jnp.linspace(0, 1, 3))
