"""The overflow-safe magnitude of loads (issue 31 item 2)."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from prr3jax.core.planar import norm


def test_norm_of_huge_and_tiny_components_against_math_hypot():
    rng = np.random.default_rng(0)
    for exponent in (-300, -160, 0, 160, 200, 307):
        v = rng.normal(size=(50, 3)) * 10.0**exponent
        got = np.asarray(norm(jnp.asarray(v)))
        want = np.array([math.hypot(*row) for row in v])
        assert np.all(np.isfinite(got)) and np.all(got > 0)
        np.testing.assert_allclose(got, want, rtol=4e-16)
    assert float(norm(jnp.array([3e307, 4e307]))) == math.hypot(3e307, 4e307)  # the squares overflow
    assert not np.isfinite(float(jnp.linalg.norm(jnp.array([3e200, 4e200]))))


def test_norm_of_zero_inf_nan_and_its_gradient():
    got = norm(jnp.array([[0.0, 0.0], [np.inf, 1.0], [-np.inf, -np.inf], [np.nan, 1.0]]))
    np.testing.assert_array_equal(got, [0.0, np.inf, np.inf, np.nan])
    g = jax.grad(norm)(jnp.array([3.0, -4.0]))
    np.testing.assert_allclose(g, [0.6, -0.8], rtol=1e-15)
    assert np.all(np.isfinite(jax.grad(norm)(jnp.zeros(2))))
