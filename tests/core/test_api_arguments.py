"""API errors name the argument and what was expected (issue 31 item 14)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import prr3jax as pj


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"mass": "2"}, "mass"),
        ({"mass": 1.0, "com": "0,0"}, "com"),
        ({"mass": 1.0, "inertia": None}, "inertia"),
        ({"mass": [1.0, "x"]}, "mass"),
    ],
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


def test_platform_and_payload_centres_of_mass_beyond_the_platform_are_refused_unless_allowed():
    p = pj.paper_params()
    with pytest.raises(ValueError, match=r"platform_com: \(10, 0\) m is 10 m from G, outside the platform"):
        p.replace(platform_com=np.array([10.0, 0.0]))
    assert (
        float(p.replace(platform_com=np.array([10.0, 0.0]), allow_outside_com=True).platform_com[0]) == 10.0
    )
    assert float(p.replace(platform_com=np.array([0.06, -0.08])).platform_com[1]) == -0.08  # |c| = r: inside
    with pytest.raises(ValueError, match=r"with_payload: com = \[10000000000.0, 0.0\] m is 1e\+10 m from G"):
        pj.with_payload(p, 1.0, [1e10, 0.0])
    far = pj.with_payload(p.replace(allow_outside_com=True), 1.0, [0.5, 0.0])
    assert float(far.platform_com[0]) == pytest.approx(0.5 / (float(p.platform_mass) + 1.0), rel=1e-15)


def test_with_payload_takes_tracers_in_any_container():
    def platform_mass(m, cx, cy):
        return pj.with_payload(pj.paper_params(), m, (cx, cy), 0.0).platform_mass

    assert float(jax.jit(platform_mass)(1.0, 0.01, 0.0)) == pytest.approx(
        float(pj.paper_params().platform_mass) + 1
    )
    assert float(jax.grad(platform_mass)(1.0, 0.01, 0.0)) == 1.0
