"""Gradient accumulation (issue 6): ``summed_value_and_grad`` against ``jax.value_and_grad``."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import prr3jax as pj
from tests.helpers import load_vector_jnp, random_motion, random_params


def masked_sum(params, motion):
    """A sum over poses of every load squared, zero for flagged poses (as a sizing objective)."""
    loads = pj.inverse_dynamics(params, motion)
    sq = jnp.sum(load_vector_jnp(loads) ** 2, -1)
    return jnp.sum(jnp.where(loads.valid, sq, 0.0))


@pytest.fixture(scope="module")
def case():
    rng = np.random.default_rng(6)
    params = random_params(rng)
    motion = random_motion(rng, 700)
    pose = np.array(motion.pose)
    pose[::97, 0] = 1.0  # out of reach: flagged, NaN loads, no contribution and no NaN gradient
    return params, pj.PlatformMotion(jnp.asarray(pose), *map(jnp.asarray, motion[1:]))


@pytest.fixture(scope="module")
def reference(case):
    """``jax.value_and_grad`` of the whole batch at once, compiled and computed once for the module."""
    return jax.jit(jax.value_and_grad(masked_sum))(*case)


def test_equals_value_and_grad_of_the_whole_batch(case, reference):
    params, motion = case
    # 700 = 2 x 256 + 188: two full chunks and a shorter last one
    value, grad = pj.summed_value_and_grad(masked_sum, params, motion, chunk_size=256)
    ref_value, ref_grad = reference
    assert not bool(jnp.all(pj.inverse_dynamics(params, motion).valid))  # the mask is exercised
    np.testing.assert_allclose(value, ref_value, rtol=1e-13)
    assert isinstance(grad, pj.RobotParams)
    for name in pj.PARAM_FIELDS:
        g, r = np.asarray(getattr(grad, name)), np.asarray(getattr(ref_grad, name))
        assert np.all(np.isfinite(g)), name
        np.testing.assert_allclose(g, r, rtol=1e-12, atol=1e-12 * np.max(np.abs(r)), err_msg=name)


def test_one_chunk_when_the_batch_is_small(case, reference):
    params, motion = case
    value, grad = pj.summed_value_and_grad(masked_sum, params, motion, chunk_size=10_000)
    ref_value, ref_grad = reference
    assert float(value) == float(ref_value)
    for g, r in zip(jax.tree.leaves(grad), jax.tree.leaves(ref_grad), strict=True):
        np.testing.assert_array_equal(g, r)


@pytest.mark.parametrize(
    ("objective", "motion", "chunk", "match"),
    [
        (
            lambda p, m: pj.inverse_dynamics(p, m).actuator,
            None,
            256,
            r"objective: must return a real scalar.*\(256, 3\)",
        ),
        (masked_sum, "flat", 256, r"batch.pose: expected shape \(N, \.\.\., 3\)"),
        (masked_sum, "short_vel", 256, r"same number of poses .*'batch.vel': 699"),
        (masked_sum, "no_vel", 256, "batch.vel: is None; expected an array"),
        (masked_sum, None, 0, "chunk_size: expected a positive integer, got 0"),
        (masked_sum, None, 2.5, "chunk_size: expected a positive integer, got 2.5"),
        (masked_sum, None, True, "chunk_size: expected a positive integer, got True"),
        (masked_sum, None, "no devices", "devices: expected a non-empty sequence of jax devices"),
    ],
)
def test_bad_input_is_named(case, objective, motion, chunk, match):
    params, good = case
    motion = {
        None: good,
        "flat": pj.PlatformMotion(good.pose.reshape(-1), good.vel.reshape(-1), good.acc.reshape(-1)),
        "short_vel": pj.PlatformMotion(good.pose, good.vel[:-1], good.acc),
        "no_vel": pj.PlatformMotion(good.pose, None, good.acc),
    }[motion]
    kwargs = {"devices": []} if chunk == "no devices" else {"chunk_size": chunk}
    with pytest.raises(ValueError, match=match):
        pj.summed_value_and_grad(objective, params, motion, **kwargs)


def test_any_batch_of_arrays_with_a_pose_axis(case):
    """A per-pose wrench travels with the motion, sliced chunk by chunk."""
    params, motion = case
    wrench = jnp.asarray(np.random.default_rng(1).normal(0, 10, (motion.pose.shape[0], 3)))

    def with_wrench(p, batch):
        m, w = batch
        return jnp.sum(jnp.nan_to_num(pj.inverse_dynamics(p, m, wrench=w).rod_platform) ** 2)

    value, grad = pj.summed_value_and_grad(with_wrench, params, (motion, wrench), chunk_size=300)
    ref_value, ref_grad = jax.jit(jax.value_and_grad(with_wrench))(params, (motion, wrench))
    np.testing.assert_allclose(value, ref_value, rtol=1e-13)
    for g, r in zip(jax.tree.leaves(grad), jax.tree.leaves(ref_grad), strict=True):
        np.testing.assert_allclose(g, r, rtol=1e-12, atol=1e-12 * np.max(np.abs(r)))
    with pytest.raises(ValueError, match=r"batch\[1\]: expected a leading pose axis"):
        pj.summed_value_and_grad(with_wrench, params, (motion, jnp.float64(1.0)))
    with pytest.raises(ValueError, match="batch: expected arrays"):
        pj.summed_value_and_grad(with_wrench, params, ())


def test_objective_must_be_a_function(case):
    params, motion = case
    with pytest.raises(TypeError, match="objective: expected a function"):
        pj.summed_value_and_grad("masked_sum", params, motion)


class _Unhashable:
    """A callable objective with ``__eq__`` and no ``__hash__`` (as a dataclass has)."""

    __hash__ = None

    def __eq__(self, other):
        return isinstance(other, _Unhashable)

    def __call__(self, params, motion):
        return masked_sum(params, motion)


def test_numpy_chunk_sizes_unhashable_objectives_and_time_axes(case, reference):
    """``chunk_size`` may be a NumPy integer, the objective an unhashable callable, and the motion
    ``(N, T, 3)`` (N trajectories of T samples); the result is still that of the whole batch."""
    params, motion = case
    ref_value, ref_grad = reference
    value, grad = pj.summed_value_and_grad(_Unhashable(), params, motion, chunk_size=np.int64(256))
    np.testing.assert_allclose(value, ref_value, rtol=1e-13)
    for g, r in zip(jax.tree.leaves(grad), jax.tree.leaves(ref_grad), strict=True):
        np.testing.assert_allclose(g, r, rtol=1e-12, atol=1e-12 * np.max(np.abs(r)))
    trajectories = pj.PlatformMotion(*(a.reshape(70, 10, 3) for a in motion))
    value, grad = pj.summed_value_and_grad(masked_sum, params, trajectories, chunk_size=32)
    np.testing.assert_allclose(value, ref_value, rtol=1e-13)
    for g, r in zip(jax.tree.leaves(grad), jax.tree.leaves(ref_grad), strict=True):
        np.testing.assert_allclose(g, r, rtol=1e-12, atol=1e-12 * np.max(np.abs(r)))


def test_two_devices_take_the_chunks_in_turn(tmp_path):
    """Given two CPU devices the chunks alternate between them; the sum equals that of one device
    and of ``jax.value_and_grad`` of the whole batch, and lands on the first device given. With
    no devices given the chunks run where the inputs are. (Chunks of 256, as above: the chunk
    programs of 256 and 188 poses are in the session's compilation cache by then.)"""
    script = textwrap.dedent(
        """
        import jax, numpy as np
        jax.config.update("jax_num_cpu_devices", 2)
        jax.config.update("jax_enable_x64", True)
        import prr3jax as pj
        from tests.analysis.test_accumulate import masked_sum
        from tests.helpers import random_motion, random_params
        assert len(jax.devices()) == 2, jax.devices()
        rng = np.random.default_rng(6)
        params, motion = random_params(rng), random_motion(rng, 700)
        calls, device_put = [], jax.device_put
        def recorded(x, device=None, **kw):
            if isinstance(x, pj.PlatformMotion):
                calls.append(device.id)
            return device_put(x, device, **kw)
        jax.device_put = recorded
        two = pj.summed_value_and_grad(masked_sum, params, motion, chunk_size=256, devices=jax.devices())
        jax.device_put = device_put
        one = pj.summed_value_and_grad(masked_sum, params, motion, chunk_size=256, devices=jax.devices()[1:])
        default = pj.summed_value_and_grad(masked_sum, params, motion, chunk_size=256)
        ref = jax.jit(jax.value_and_grad(masked_sum))(params, motion)
        assert two[0].devices() == {jax.devices()[0]}, two[0].devices()
        assert one[0].devices() == {jax.devices()[1]}, one[0].devices()  # the one device given
        for a, b in zip(jax.tree.leaves(default), jax.tree.leaves(ref), strict=True):
            assert a.devices() == {jax.devices()[0]}  # no devices given: where the inputs are
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.max(np.abs(b)))
        for a, b, c in zip(jax.tree.leaves(two), jax.tree.leaves(one), jax.tree.leaves(ref), strict=True):
            np.testing.assert_allclose(a, c, rtol=1e-12, atol=1e-12 * np.max(np.abs(c)))
            np.testing.assert_allclose(b, c, rtol=1e-12, atol=1e-12 * np.max(np.abs(c)))
        print("chunks to devices", calls)
        """
    )
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    proc = subprocess.run(
        [sys.executable, "-c", script], cwd=root, env=env, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "chunks to devices [0, 1, 0]" in proc.stdout, proc.stdout  # 700 = 2 x 256 + 188
