import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import prr3jax as pj


def test_paper_params_values():
    p = pj.paper_params()
    assert float(p.base_radius) == 0.3
    assert float(p.platform_radius) == 0.1
    np.testing.assert_allclose(p.slider_length, 0.1 * math.sqrt(3))
    np.testing.assert_allclose(p.rod_length, 0.2)
    np.testing.assert_allclose(p.slider_mass, 1.0)
    np.testing.assert_allclose(p.rod_mass, 1.5)
    assert float(p.platform_mass) == 3.0
    np.testing.assert_allclose(p.rod_inertia, 1.5 * 0.04 / 12)
    np.testing.assert_allclose(p.platform_inertia, 3 * 0.01 / 4)
    np.testing.assert_allclose(p.guide_angles, [math.pi / 3, math.pi, -math.pi / 3])
    np.testing.assert_allclose(p.platform_angles, [math.pi / 6, 5 * math.pi / 6, -math.pi / 2])
    np.testing.assert_allclose(p.gravity, [0.0, -9.81])
    assert p.slider_mass.dtype == jnp.float64


def test_every_field_is_a_float_leaf():
    p = pj.paper_params()
    leaves, treedef = jax.tree_util.tree_flatten(p)
    assert len(leaves) == len(pj.PARAM_FIELDS) == 16  # working_modes, allow_outside_com: static
    assert all(jnp.issubdtype(x.dtype, jnp.floating) for x in leaves)
    assert jax.tree_util.tree_unflatten(treedef, leaves).as_dict().keys() == p.as_dict().keys()


def test_scalar_broadcasts_to_legs_and_ints_become_floats():
    p = pj.paper_params().replace(slider_mass=2)
    assert p.slider_mass.shape == (3,)
    assert jnp.issubdtype(p.slider_mass.dtype, jnp.floating)


@pytest.mark.parametrize(
    "field, value, words",
    [
        ("slider_mass", [1.0, -1.0, 1.0], ["slider_mass", "leg B", "-1"]),
        ("rod_length", [0.2, 0.2, 0.0], ["rod_length", "leg C"]),
        ("platform_inertia", -0.1, ["platform_inertia", "> 0"]),
        ("rod_com", [0.1, np.nan, 0.1], ["rod_com", "leg B", "finite"]),
        ("gravity", [0.0, np.inf], ["gravity", "finite"]),
    ],
)
def test_non_physical_values_are_named(field, value, words):
    with pytest.raises(ValueError) as err:
        pj.paper_params().replace(**{field: value})
    for w in words:
        assert w in str(err.value)


def test_wrong_shapes_and_dtypes_are_named():
    with pytest.raises(ValueError, match=r"rod_mass.*\(\.\.\., 3\).*\(2,\)"):
        pj.paper_params().replace(rod_mass=[1.0, 2.0])
    with pytest.raises(ValueError, match="gravity"):
        pj.paper_params().replace(gravity=[0.0, -9.81, 0.0])
    with pytest.raises(TypeError, match="rod_mass.*dtype"):
        pj.paper_params().replace(rod_mass=["a", "b", "c"])
    with pytest.raises(TypeError, match="no field"):
        pj.paper_params().replace(rod_masss=1.0)


def test_gradients_and_tangents_may_be_negative():
    """Pytree reconstruction inside transformations must not run the physical checks."""
    p = pj.paper_params()
    neg = jax.tree_util.tree_map(lambda x: -x, p)
    assert float(neg.platform_mass) == -3.0
    g = jax.grad(lambda q: -jnp.sum(q.rod_mass))(p)
    assert isinstance(g, pj.RobotParams)
    np.testing.assert_allclose(g.rod_mass, -1.0)


def test_stacked_params_vmap():
    p = pj.paper_params()
    stacked = jax.tree_util.tree_map(lambda x: jnp.stack([x, 2 * x]), p)
    out = jax.vmap(lambda q: q.rod_mass.sum() + q.platform_mass)(stacked)
    np.testing.assert_allclose(out, [7.5, 15.0])


def test_construction_under_jit_skips_checks_on_tracers():
    p = pj.paper_params()

    @jax.jit
    def f(m):
        return p.replace(platform_mass=m).platform_mass * 2

    assert float(f(3.0)) == 6.0


def test_design_stack_shapes_must_agree():
    """A scalar field given three values would silently become three designs: it is an error."""
    with pytest.raises(ValueError, match=r"base_radius \(3,\)"):
        pj.paper_params().replace(base_radius=[0.3, 0.31, 0.32])
    with pytest.raises(ValueError, match="rod_mass"):
        pj.paper_params().replace(rod_mass=np.ones((2, 3)))
