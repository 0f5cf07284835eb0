"""The compiled public entry points (prr3jax._entry): one compile per shape and option set, the
same results as the unjitted routines, the same errors raised eagerly, and transformations that
still compose."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import prr3jax as pj
from prr3jax.core import dynamics
from tests.helpers import load_vector, random_case

N = 8  # one small shape for every test here: each entry compiles once for the module


@pytest.fixture(scope="module")
def case():
    params, motion, wrench = random_case(3, 32)
    motion = pj.PlatformMotion(*(np.asarray(a)[:N] for a in motion))
    # one pose out of reach and one non-finite velocity: flags and NaNs must match too
    pose = np.array(motion.pose)
    pose[1] = (1.0, 1.0, 0.0)
    vel = np.array(motion.vel)
    vel[2, 0] = np.nan
    return params, pj.PlatformMotion(pose, vel, np.asarray(motion.acc)), np.asarray(wrench)[:N]


_compiles = []
jax.monitoring.register_event_duration_secs_listener(
    lambda event, _, **kw: _compiles.append(event) if event.endswith("backend_compile_duration") else None
)


def _same(a, b):
    """Equal pytrees: exactly for integers and booleans, to rounding for floats (XLA may fuse
    the jitted arithmetic differently), NaN where NaN."""
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
        x, y = np.asarray(x), np.asarray(y)
        assert x.shape == y.shape and x.dtype == y.dtype
        if np.issubdtype(x.dtype, np.floating):
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12, equal_nan=True)
        else:
            np.testing.assert_array_equal(x, y)


def _calls(params, motion, wrench):
    """(entry point, arguments, keyword options) for every compiled public routine."""
    pose, vel, acc = motion
    legs = pj.inverse_kinematics.__wrapped__(params, pose)
    loads = dynamics.inverse_dynamics_with_diagnostics.__wrapped__(params, motion)[0]
    return [
        (pj.inverse_dynamics, (params, motion), dict(wrench=wrench)),
        (pj.inverse_dynamics, (params, motion), dict(method="newton_euler")),
        (dynamics.inverse_dynamics_with_diagnostics, (params, motion), dict(serial_tol=0.05)),
        (pj.body_wrenches, (params, motion, wrench), {}),
        (pj.paper_components, (params, pose, loads), {}),
        (pj.inverse_kinematics, (params, pose), {}),
        (pj.rotation_matrices, (params, legs), {}),
        (pj.relative_velocities, (params, pose, vel), {}),
        (pj.relative_accelerations, (params, pose, vel, acc), {}),
        (pj.platform_jacobian, (params, pose), {}),
        (pj.inverse_jacobian, (params, pose), {}),
        (pj.diagnostics, (params, pose), dict(parallel_tol=0.1)),
        (pj.forward_kinematics, (params, legs.lam[0]), dict(iterations=20)),
        (pj.mechanical_energy, (params, pose, vel), {}),
        (pj.energy_rate, (params, motion), {}),
        (pj.forward_kinematics_all, (params, legs.lam[0]), {}),
        (pj.task_space_dynamics, (params, pose, vel), dict(wrench=wrench)),
        (
            pj.forward_dynamics,
            (params, pose, vel, loads.actuator),
            dict(friction=pj.Friction(0.1, 2.0, 1e-3)),
        ),
        (pj.load_regressor, (params, motion), dict(method="newton_euler")),
    ]


def _core(fn):
    """The unjitted routine, with the entry points it calls unjitted too (the old eager route)."""

    def run(*args, **kwargs):
        with jax.disable_jit():
            return fn.__wrapped__(*args, **kwargs)

    return run


#: Entry points whose unjitted run dispatches loops and nested derivatives op by op (3.5-31 s
#: each on the 2-core machine, 8 poses): their own test files check them, through the entry
#: point, against independent references (a dense scan of the assembly modes, Newton-Euler,
#: finite differences).
_LOOP_HEAVY = {"forward_kinematics_all", "task_space_dynamics", "forward_dynamics", "load_regressor"}


def test_entries_equal_unjitted_core(case):
    for fn, args, kwargs in _calls(*case):
        if fn.__name__ not in _LOOP_HEAVY:
            _same(fn(*args, **kwargs), _core(fn)(*args, **kwargs))


@pytest.mark.quick
def test_second_call_does_not_compile(case):
    params, motion, wrench = case
    for fn, args, kwargs in _calls(params, motion, wrench):
        fn(*args, **kwargs)  # first call (or already compiled by another test)
        # new arrays of the same shapes and types (copied before counting: a copy compiles)
        fresh = jax.tree.map(lambda a: jnp.array(a) if isinstance(a, jax.Array) else np.array(a), args)
        size, compiled = fn._jitted._cache_size(), len(_compiles)
        jax.block_until_ready(fn(*fresh, **kwargs))
        assert len(_compiles) == compiled, fn.__name__
        assert fn._jitted._cache_size() == size, fn.__name__
    # a defaulted option keys the same program as the same option given explicitly
    pj.inverse_dynamics(params, motion)
    size = pj.inverse_dynamics._jitted._cache_size()
    pj.inverse_dynamics(params, motion, wrench=None, method="virtual_work")
    assert pj.inverse_dynamics._jitted._cache_size() == size


def test_errors_raised_eagerly_with_the_same_messages(case):
    params, motion, _ = case
    pose = motion.pose
    bad = [
        (pj.inverse_dynamics, ("not params", motion), {}),
        (pj.inverse_dynamics, (params, (pose, pose)), {}),
        (pj.inverse_dynamics, (params, pj.PlatformMotion(pose, pose[:2], pose)), {}),
        (pj.inverse_dynamics, (params, pj.PlatformMotion(pose[:, :2], pose, pose)), {}),
        (pj.inverse_dynamics, (params, motion), dict(wrench=np.zeros(2))),
        (pj.inverse_dynamics, (params, motion), dict(wrench=np.array(["a", "b", "c"]))),
        (pj.inverse_dynamics, (params, motion), dict(method="lagrange")),
        (pj.body_wrenches, (params, motion, np.zeros((N, 4))), {}),
        (pj.inverse_kinematics, (params, np.zeros(2)), {}),
        (pj.relative_velocities, (params, pose, np.zeros((N, 2))), {}),
        (pj.relative_accelerations, (params, pose, pose, np.ones((N, 2), bool)), {}),
        (pj.diagnostics, (params, "pose"), {}),
        (pj.forward_kinematics, (params, np.zeros(4)), {}),
        (pj.forward_kinematics, (params, np.zeros(3), np.zeros(2)), {}),
        (pj.mechanical_energy, (params, pose, np.zeros((N, 1))), {}),
        (pj.forward_kinematics_all, (params, np.zeros(2)), {}),
        (pj.task_space_dynamics, (params, pose, np.zeros((N, 2))), {}),
        (pj.forward_dynamics, (params, pose, pose, pose), dict(friction="rough")),
        (pj.load_regressor, ("not params", motion), {}),
    ]
    for fn, args, kwargs in bad:
        with pytest.raises((TypeError, ValueError)) as core_error:
            _core(fn)(*args, **kwargs)
        with pytest.raises(core_error.type) as entry_error:
            fn(*args, **kwargs)
        assert str(entry_error.value) == str(core_error.value), fn.__name__
        # raised by the Python-boundary check, not while tracing the routine under jit
        codes = [entry.frame.code.raw for entry in entry_error.traceback]
        assert fn.__wrapped__.__code__ not in codes, fn.__name__


def test_transformations_compose(case):
    params, motion, wrench = case
    ok = np.all(np.asarray(pj.inverse_dynamics(params, motion).flags) == 0, axis=-1)
    motion = pj.PlatformMotion(*(np.asarray(a)[ok] for a in motion))

    def objective(forward):
        return lambda p, w: jnp.sum(forward(p, motion, wrench=w).actuator ** 2)

    args = (params, wrench[ok])
    _same(
        jax.grad(objective(pj.inverse_dynamics), (0, 1))(*args),
        jax.grad(objective(_core(pj.inverse_dynamics)), (0, 1))(*args),
    )
    # under a user's jit and vmap (over the poses, one at a time), and with traced options
    one = jax.jit(jax.vmap(lambda m: pj.inverse_dynamics(params, m)))
    np.testing.assert_allclose(
        load_vector(one(motion)), load_vector(pj.inverse_dynamics(params, motion)), rtol=1e-12
    )
    traced_tol = jax.jit(lambda tol: pj.diagnostics(params, motion.pose, serial_tol=tol).flags)
    np.testing.assert_array_equal(
        traced_tol(0.999), pj.diagnostics(params, motion.pose, serial_tol=0.999).flags
    )
