"""API errors name the argument and what was expected (issue 31 item 14)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import prr3jax as pj


@pytest.mark.parametrize(
    "kwargs, word",
    [({"mass": "2"}, "mass"), ({"mass": 1.0, "com": "0,0"}, "com"), ({"mass": 1.0, "inertia": None}, "inertia"),
     ({"mass": [1.0, "x"]}, "mass")],
)
def test_with_payload_names_a_non_numeric_argument(kwargs, word):
    with pytest.raises(TypeError, match=f"with_payload: {word} must be real numbers"):
        pj.with_payload(pj.paper_params(), **kwargs)
    # numbers in any container still work
    p = pj.with_payload(pj.paper_params(), np.float32(2.0), [0.01, 0.0], 0)
    assert float(p.platform_mass) == pytest.approx(float(pj.paper_params().platform_mass) + 2.0)


def test_check_motion_under_jit_says_it_is_eager_only():
    params = pj.paper_params()
    with pytest.raises(TypeError, match="check_motion: an eager check.*jax.jit"):
        jax.jit(lambda pose: pj.check_motion(params, pose))(jnp.zeros(3))
    assert pj.check_motion(params, jnp.zeros(3)).flags.shape == (3,)  # eagerly: fine
