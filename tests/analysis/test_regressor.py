"""The load regressor: Y @ pi against both inverse-dynamics methods, independence of the inertial
fields, the base-parameter rank against finite differences of Newton-Euler, NaN rows, gradients."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import prr3jax as pj
from prr3jax.analysis import regressor as reg
from tests.helpers import random_motion, random_params, well_posed

N = 32  # poses per case: one shape, one compile
SEEDS = (0, 1)  # each working mode compiles anew: two cases cover both modes
MODES = {0: (1, 1, 1), 1: (-1, 1, -1)}  # working modes per seed

_Y = jax.jit(reg.load_regressor, static_argnames="method")
_LOADS = jax.jit(
    lambda p, m, method: reg.load_vector(pj.inverse_dynamics(p, m, method=method)), static_argnames="method"
)


def case(seed):
    """A random design with an off-centre platform, the rods' centres of mass off their axes and
    the working modes of MODES[seed], and N well-posed random motion samples."""
    rng = np.random.default_rng(seed)
    params = random_params(rng)
    params = params.replace(
        platform_com=rng.uniform(-0.03, 0.03, 2),
        rod_com=np.column_stack([params.rod_com, rng.uniform(-0.03, 0.03, 3)]),
        working_modes=MODES[seed],
    )
    motion = random_motion(rng, 8 * N)
    keep = well_posed(params, motion.pose)
    assert keep.sum() >= N, "too few well-posed random poses"
    return params, pj.PlatformMotion(*(np.asarray(a)[keep][:N] for a in motion))


@pytest.fixture(scope="module", params=SEEDS)
def regressor_case(request):
    params, motion = case(request.param)
    return params, motion, np.asarray(_Y(params, motion))


def test_parameter_names_and_round_trip():
    params, _ = case(0)
    pi = np.asarray(pj.inertial_parameters(params))
    assert pi.shape == (22,) == (len(pj.INERTIAL_PARAMETER_NAMES),)
    assert len(reg.INERTIAL_PARAMETER_UNITS) == 22
    c2, d2 = params.rod_com[1]
    assert pi[pj.INERTIAL_PARAMETER_NAMES.index("I2_B")] == pytest.approx(
        params.rod_inertia[1] + params.rod_mass[1] * (c2**2 + d2**2)
    )
    assert pi[pj.INERTIAL_PARAMETER_NAMES.index("m2d2_B")] == pytest.approx(params.rod_mass[1] * d2)
    back = pj.with_inertial_parameters(params, pi)
    for f in (
        "slider_mass",
        "slider_com",
        "rod_mass",
        "rod_com",
        "rod_inertia",
        "platform_mass",
        "platform_com",
    ):
        np.testing.assert_allclose(getattr(back, f), getattr(params, f), rtol=1e-14)
    np.testing.assert_allclose(back.platform_inertia, params.platform_inertia, rtol=1e-13)
    bad = pi.copy()
    bad[pj.INERTIAL_PARAMETER_NAMES.index("m2_C")] = -1.0
    with pytest.raises(ValueError, match="rod_mass"):
        pj.with_inertial_parameters(params, bad)
    # a design on the rods' axes comes back along and across, with nothing across
    on_axis = params.replace(rod_com=params.rod_com_along)
    back = pj.with_inertial_parameters(on_axis, pj.inertial_parameters(on_axis))
    assert np.shape(back.rod_com) == (3, 2)
    np.testing.assert_allclose(back.rod_com_along, on_axis.rod_com, rtol=1e-14)
    assert np.all(np.asarray(back.rod_com_across) == 0.0)


@pytest.mark.parametrize("method", pj.METHODS)
def test_regressor_times_pi_equals_loads(regressor_case, method):
    params, motion, y = regressor_case
    loads = np.asarray(_LOADS(params, motion, method))
    pred = y @ np.asarray(pj.inertial_parameters(params))
    scale = np.max(np.abs(loads), axis=0)  # per load row
    assert np.all(np.isfinite(y))
    assert np.max(np.abs(pred - loads) / scale) < 1e-10


def test_regressor_by_newton_euler_is_the_same(regressor_case):
    params, motion, y = regressor_case
    y_ne = np.asarray(_Y(params, motion, method="newton_euler"))
    np.testing.assert_allclose(y_ne, y, rtol=1e-9, atol=1e-9 * np.abs(y).max())


def test_regressor_does_not_depend_on_inertial_fields(regressor_case):
    params, motion, y = regressor_case
    rng = np.random.default_rng(7)
    other = params.replace(
        slider_mass=rng.uniform(0.1, 5, 3),
        slider_com=rng.uniform(-0.1, 0.3, 3),
        rod_mass=rng.uniform(0.1, 5, 3),
        rod_com=rng.uniform(0.0, 0.3, (3, 2)),
        rod_inertia=rng.uniform(1e-3, 0.1, 3),
        platform_mass=rng.uniform(0.5, 9),
        platform_inertia=rng.uniform(1e-3, 0.1),
        platform_com=rng.uniform(-0.05, 0.05, 2),
    )
    np.testing.assert_array_equal(np.asarray(_Y(other, motion)), y)


@jax.jit
def _NE_PI(p, m, pi):
    """Newton-Euler loads of the design with inertial parameters pi."""
    return reg.load_vector(pj.inverse_dynamics(pj.with_inertial_parameters(p, pi), m, method="newton_euler"))


def _rank(a, rtol):
    n = np.linalg.norm(a, axis=0)
    a = a[:, n > rtol * n.max()] / n[n > rtol * n.max()]
    s = np.linalg.svd(a, compute_uv=False)
    return int(np.sum(s > rtol * s[0]))


@pytest.mark.parametrize("rows, expected", [("actuator", 13), ("all", 22)])
def test_rank_matches_newton_euler_finite_differences(regressor_case, rows, expected):
    """Central differences of the Newton-Euler loads w.r.t. pi (exact up to rounding: the loads
    are linear in pi) have the rank base_parameters finds, 13 for the actuators (module docs)."""
    params, motion, y = regressor_case
    pi = np.asarray(pj.inertial_parameters(params))
    h = 1e-3 * (np.abs(pi) + 0.01)
    cols = []
    for k in range(22):
        e = np.zeros(22)
        e[k] = h[k]
        cols.append(
            (np.asarray(_NE_PI(params, motion, pi + e)) - np.asarray(_NE_PI(params, motion, pi - e)))
            / (2 * h[k])
        )
    fd = np.stack(cols, axis=-1)  # (N, 21, 22)
    idx = list(reg.row_indices(rows))
    np.testing.assert_allclose(fd, y, rtol=1e-6, atol=1e-7 * np.abs(y).max())
    base = pj.base_parameters(params, motion, rows)
    assert base.rank == _rank(fd[:, idx].reshape(-1, 22), 1e-7) == expected
    # Y = Y[..., leading] @ matrix
    sub = y[:, idx]
    np.testing.assert_allclose(sub[..., list(base.leading)] @ base.matrix, sub, atol=1e-9 * np.abs(sub).max())


def test_base_parameter_groupings(regressor_case):
    params, motion, y = regressor_case
    base = reg.base_parameters_from_regressor(y, "actuator")
    assert base.matrix.shape == (13, 22)
    joined = " | ".join(base.names)
    for leg in "ABC":
        assert any(n.startswith(f"m1_{leg} + m2_{leg}") for n in base.names)
        assert f"m2d2_{leg}" in base.names  # A3 is on the rod's axis: nothing to group it with
        assert f"m1c1_{leg}" not in joined  # the slider's first moment acts on the guide only
    assert base.names == tuple(reg.describe_combination(r) for r in base.matrix)
    full = reg.base_parameters_from_regressor(y, "all")
    assert full.names == pj.INERTIAL_PARAMETER_NAMES
    np.testing.assert_allclose(full.matrix, np.eye(22), atol=1e-12)


def test_without_gravity_slider_first_moments_drop_out():
    params, motion = case(0)
    base = pj.base_parameters(params.replace(gravity=np.zeros(2)), motion, "all")
    assert base.rank == 19
    assert not any("m1c1" in n for n in base.names)


def test_flagged_poses_give_nan_rows():
    params, motion = case(0)
    pose = np.array(motion.pose)
    pose[3] = [1.0, 0.0, 0.0]  # out of reach
    y = np.asarray(_Y(params, motion._replace(pose=pose)))
    assert np.all(np.isnan(y[3]))
    assert np.all(np.isfinite(np.delete(y, 3, axis=0)))


def test_regressor_batched_over_designs_equals_one_by_one():
    p0, motion = case(0)
    p1 = p0.replace(
        rod_length=1.02 * p0.rod_length, platform_com=np.array([0.01, -0.02]), rod_mass=p0.rod_mass + 0.1
    )
    stacked = jax.tree_util.tree_map(lambda a, b: jnp.stack([a, b]), p0, p1)
    m = pj.PlatformMotion(*(np.asarray(a)[:4] for a in motion))
    both = np.asarray(jax.jit(jax.vmap(reg.load_regressor, in_axes=(0, None)))(stacked, m))
    for k, p in enumerate((p0, p1)):
        np.testing.assert_allclose(both[k], np.asarray(_Y(p, motion))[:4], rtol=1e-13, atol=1e-12)


def test_regressor_derivative_wrt_geometry_matches_finite_differences():
    """Forward mode through the regressor (a jacfwd through the virtual-work implicit derivative)
    against central differences, along a direction in the rod lengths and platform radius."""
    params, motion = case(0)
    m = pj.PlatformMotion(*(jnp.asarray(a)[:4] for a in motion))
    w = jnp.asarray(np.random.default_rng(3).normal(size=(4, 21, 22)))
    d_l2, d_r = jnp.array([1.0, -0.5, 0.3]), 0.7

    def f(s):
        p = dataclasses.replace(
            params, rod_length=params.rod_length + s * d_l2, platform_radius=params.platform_radius + s * d_r
        )
        return jnp.sum(w * reg.load_regressor(p, m))

    jvp = jax.jit(lambda s: jax.jvp(f, (s,), (jnp.ones_like(s),)))
    value, slope = jvp(jnp.zeros(()))
    h = 1e-5
    fd = (jvp(jnp.asarray(h))[0] - jvp(jnp.asarray(-h))[0]) / (2 * h)  # one compile
    assert np.isfinite(float(value))
    assert float(slope) == pytest.approx(float(fd), rel=1e-6)


def test_bad_rows_are_named():
    with pytest.raises(ValueError, match="rows"):
        reg.row_indices("joints")
    with pytest.raises(ValueError, match="rows"):
        reg.row_indices([0, 0])
    assert reg.row_indices(["actuator_B", 20]) == (1, 20)
