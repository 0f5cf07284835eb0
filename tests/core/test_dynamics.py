import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

import prr3jax as pj
from prr3jax.core import dynamics as dyn
from tests.helpers import load_vector, load_vector_jnp, random_case, random_motion, random_params

SEEDS = range(20)


def _rel_diff(a: pj.JointLoads, b: pj.JointLoads) -> np.ndarray:
    """Per pose: max |a - b| over the 21 components, relative to the largest load (or 1 N)."""
    va, vb = load_vector(a), load_vector(b)
    return np.max(np.abs(va - vb), axis=-1) / np.maximum(np.max(np.abs(vb), axis=-1), 1.0)


def test_static_smoke_value_of_design_notes():
    params = pj.paper_params()
    still = pj.PlatformMotion(jnp.zeros(3), jnp.zeros(3), jnp.zeros(3))
    for method in pj.METHODS:
        loads = pj.inverse_dynamics(params, still, method=method)
        np.testing.assert_allclose(loads.actuator, [44.6025, -14.8675, -29.7350], atol=5e-5)
        np.testing.assert_allclose(loads.guide_normal, [25.7513, -25.7512, 0.0], atol=1e-4)


@pytest.mark.parametrize("seed", [pytest.param(SEEDS[0], marks=pytest.mark.quick), *SEEDS[1:]])
def test_virtual_work_equals_newton_euler(seed):
    """Eqs. (10)-(17) against the per-body Newton-Euler balance: random designs, poses,
    velocities, accelerations, gravity directions and external wrenches."""
    params, motion, wrench = random_case(seed)
    vw = pj.inverse_dynamics(params, motion, wrench=wrench)
    ne = pj.inverse_dynamics(params, motion, wrench=wrench, method="newton_euler")
    assert np.all(np.asarray(vw.flags) == 0)
    assert np.all(np.isfinite(load_vector(vw)))
    assert np.max(_rel_diff(vw, ne)) < 1e-10


def test_the_methods_differ_when_a_term_is_dropped():
    """The comparison is sensitive: removing the rods' inertia from one side breaks agreement."""
    params, motion, _ = random_case(0)
    ne = pj.inverse_dynamics(params, motion, method="newton_euler")
    lighter = params.replace(rod_inertia=params.rod_inertia * 0.5)
    vw = pj.inverse_dynamics(lighter, motion)
    assert np.max(_rel_diff(vw, ne)) > 1e-4


@pytest.mark.parametrize("seed", [pytest.param(SEEDS[0], marks=pytest.mark.quick), *SEEDS[1:]])
def test_power_balance(seed):
    """Actuator power + external wrench power = d/dt (kinetic + potential energy)."""
    params, motion, wrench = random_case(seed)
    loads = pj.inverse_dynamics(params, motion, wrench=wrench)
    lam_dot = jax.vmap(lambda p, v: jax.jvp(lambda q: pj.inverse_kinematics(params, q).lam, (p,), (v,))[1])(
        motion.pose, motion.vel
    )
    power = jnp.sum(loads.actuator * lam_dot, -1) + jnp.sum(wrench * motion.vel, -1)
    rate = pj.energy_rate(params, motion)
    scale = np.maximum(np.abs(np.asarray(jnp.sum(jnp.abs(loads.actuator * lam_dot), -1))), 1.0)
    assert np.max(np.abs(np.asarray(power - rate)) / scale) < 1e-10


@pytest.mark.quick
def test_paper_examples_agree_and_balance():
    params = pj.paper_params()
    t = jnp.linspace(0.0, 3.0, 301)
    for example in ("translation", "rotation"):
        motion = pj.paper_motion(t, example)
        vw = pj.inverse_dynamics(params, motion)
        ne = pj.inverse_dynamics(params, motion, method="newton_euler")
        assert np.all(np.asarray(vw.flags) == 0)
        assert np.max(_rel_diff(vw, ne)) < 1e-12
        v10 = pj.relative_velocities(params, motion.pose, motion.vel).v10
        residual = jnp.sum(vw.actuator * v10, -1) - pj.energy_rate(params, motion)
        assert float(jnp.max(jnp.abs(residual))) < 1e-11


def test_newton_third_law_at_the_platform():
    """Sum of the rod forces on the platform balances its weight and inertia (a direct check of
    the rod_platform convention: force of the rod on the platform, world components)."""
    params = pj.paper_params()
    motion = pj.paper_motion(jnp.linspace(0, 3, 31), "rotation")
    loads = pj.inverse_dynamics(params, motion)
    total = jnp.sum(loads.rod_platform, axis=-2)
    expected = 3.0 * (motion.acc[:, :2] - params.gravity)
    np.testing.assert_allclose(total, expected, atol=1e-11)


def test_paper_components_are_the_local_frames():
    params = pj.paper_params()
    motion = pj.paper_motion(jnp.linspace(0, 3, 11), "translation")
    loads = pj.inverse_dynamics(params, motion)
    pc = pj.paper_components(params, motion.pose, loads)
    # magnitudes are frame independent
    np.testing.assert_allclose(pc.f21x**2 + pc.f21y**2, jnp.sum(loads.slider_rod**2, -1), rtol=1e-12)
    np.testing.assert_allclose(pc.f32x**2 + pc.f32y**2, jnp.sum(loads.rod_platform**2, -1), rtol=1e-12)
    # at rest in the central configuration rod A is vertical: f32x is its y0 component
    still = pj.PlatformMotion(jnp.zeros(3), jnp.zeros(3), jnp.zeros(3))
    l0 = pj.inverse_dynamics(params, still)
    p0 = pj.paper_components(params, still.pose, l0)
    np.testing.assert_allclose(p0.f32x[0], l0.rod_platform[0, 1], atol=1e-12)
    np.testing.assert_allclose(p0.f32y[0], -l0.rod_platform[0, 0], atol=1e-12)


def test_jit_and_vmap_over_time_equal_unbatched():
    """Batching: a batch, a user's ``jax.jit`` and ``jax.vmap`` over time give each pose's loads
    computed alone. Every call here runs a compiled program (an eager call runs the library's
    own jit); eager against compiled, op by op under ``jax.disable_jit``, is test_eager.py's."""
    params, motion, wrench = random_case(1, 32)
    batched = pj.inverse_dynamics(params, motion, wrench=wrench)
    jitted = jax.jit(pj.inverse_dynamics, static_argnames="method")(params, motion, wrench=wrench)
    vmapped = jax.vmap(lambda m, w: pj.inverse_dynamics(params, m, wrench=w))(motion, wrench)
    for k in range(4):
        one = pj.inverse_dynamics(params, pj.PlatformMotion(*(a[k] for a in motion)), wrench=wrench[k])
        for out in (batched, jitted, vmapped):
            np.testing.assert_allclose(load_vector(out)[k], load_vector(one), rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(load_vector(jitted), load_vector(batched), rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(load_vector(vmapped), load_vector(batched), rtol=1e-13, atol=1e-12)


def test_loads_with_diagnostics_equal_the_separate_calls():
    rng = np.random.default_rng(6)
    params = random_params(rng)
    motion = pj.PlatformMotion(*(np.asarray(a) * 6 for a in random_motion(rng, 64)))  # some out of reach
    loads, diag = jax.jit(dyn.inverse_dynamics_with_diagnostics)(params, motion)
    want = pj.diagnostics(params, motion.pose)
    assert not np.all(want.reachable)  # both kinds of pose are exercised
    np.testing.assert_array_equal(diag.reachable, want.reachable)
    np.testing.assert_array_equal(diag.flags, want.flags)
    for got, ref in ((diag.serial_margin, want.serial_margin), (diag.parallel_margin, want.parallel_margin)):
        np.testing.assert_allclose(got, ref, rtol=1e-13, atol=0)  # jit against eager: rounding only
    ref = pj.inverse_dynamics(params, motion)
    np.testing.assert_array_equal(loads.flags, ref.flags)
    np.testing.assert_allclose(load_vector(loads), load_vector(ref), rtol=1e-13, atol=1e-12)


def test_vmap_over_stacked_parameter_sets():
    rng = np.random.default_rng(3)
    designs = [random_params(rng) for _ in range(4)]
    stacked = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *designs)
    motion = pj.PlatformMotion(jnp.array([0.01, 0.0, 0.05]), jnp.array([0.1, 0.0, 0.2]), jnp.ones(3))
    out = jax.jit(jax.vmap(lambda p: pj.inverse_dynamics(p, motion)))(stacked)
    for k, p in enumerate(designs):
        one = pj.inverse_dynamics(p, motion)
        np.testing.assert_allclose(load_vector(out)[k], load_vector(one), rtol=1e-13, atol=1e-12)


def test_unreachable_poses_are_nan_and_flagged_under_jit():
    params = pj.paper_params()
    pose = jnp.array([[0.0, 0.0, 0.0], [0.0, 0.4, 0.0]])
    motion = pj.PlatformMotion(pose, jnp.zeros_like(pose), jnp.zeros_like(pose))
    for method in pj.METHODS:
        loads = jax.jit(lambda m, method=method: pj.inverse_dynamics(params, m, method=method))(motion)
        v = load_vector(loads)
        assert np.all(np.isfinite(v[0])) and np.all(np.isnan(v[1]))
        assert bool(loads.valid[0]) and not bool(loads.valid[1])
        assert np.any(np.asarray(loads.flags[1]) & pj.FLAG_UNREACHABLE)


def test_gradients_stay_finite_next_to_unreachable_points():
    params = pj.paper_params()
    pose = jnp.array([[0.0, 0.0, 0.0], [0.0, 0.4, 0.0]])
    motion = pj.PlatformMotion(pose, jnp.zeros_like(pose), jnp.ones_like(pose))

    def objective(p):
        return jnp.nansum(pj.inverse_dynamics(p, motion).actuator ** 2)

    grads = jax.grad(objective)(params)
    assert all(np.all(np.isfinite(np.asarray(g))) for g in jax.tree_util.tree_leaves(grads))


def _objective(params, motion, wrench):
    loads = pj.inverse_dynamics(params, motion, wrench=wrench)
    return jnp.sum(load_vector_jnp(loads) ** 2) * 1e-3


@pytest.mark.quick
def test_gradients_match_finite_differences_for_every_field():
    """Forward and reverse derivatives with respect to every RobotParams field, each against a
    central difference along a random direction in that field (what ``check_grads`` does field by
    field), from one compiled forward-mode, one reverse-mode and one value program for all fields:
    a ``check_grads`` per field compiled two derivative programs per field."""
    params, motion, wrench = random_case(5, 8)
    eps, tol = 1e-6, 1e-6

    def objective(p):
        return _objective(p, motion, wrench)

    value = jax.jit(objective)
    grad = jax.jit(jax.grad(objective))(params)
    jvp = jax.jit(lambda p, t: jax.jvp(objective, (p,), (t,))[1])
    leaves, treedef = jax.tree_util.tree_flatten_with_path(params)
    paths = [jax.tree_util.keystr(path) for path, _ in leaves]

    def along(name, v):  # the tangent: v in the field ``name``, zero elsewhere (unflattened, so
        # not checked as a robot)
        pairs = zip(paths, leaves, strict=True)
        picked = [v if p == f".{name}" else jnp.zeros_like(x) for p, (_, x) in pairs]
        return jax.tree_util.tree_unflatten(treedef, picked)

    assert sorted(paths) == sorted(f".{name}" for name in pj.PARAM_FIELDS)
    rng = np.random.default_rng(5)
    for name in pj.PARAM_FIELDS:
        x = jnp.asarray(getattr(params, name))
        v = jnp.asarray(rng.normal(size=x.shape), x.dtype)
        fd = (value(params.replace(**{name: x + eps * v})) - value(params.replace(**{name: x - eps * v}))) / (
            2 * eps
        )
        forward = jvp(params, along(name, v))
        reverse = jnp.sum(jnp.asarray(getattr(grad, name)) * v)
        np.testing.assert_allclose(forward, fd, atol=tol, rtol=tol, err_msg=f"forward mode, {name}")
        np.testing.assert_allclose(reverse, fd, atol=tol, rtol=tol, err_msg=f"reverse mode, {name}")
        np.testing.assert_allclose(reverse, forward, atol=1e-12, rtol=1e-9, err_msg=f"fwd vs rev, {name}")


@pytest.mark.parametrize("name", ["guide_angles", "rod_length", "rod_com", "platform_inertia"])
def test_second_derivatives_match_finite_differences(name):
    """Second order in reverse (the implicit rule differentiated again) for geometry and mass
    fields."""
    params, motion, wrench = random_case(5, 4)

    def f(value):
        return _objective(params.replace(**{name: value}), motion, wrench)

    check_grads(jax.jit(f), (getattr(params, name),), order=2, modes=["rev"], eps=1e-5, atol=1e-5, rtol=1e-5)


def test_gradient_of_all_fields_at_once_matches_directional_fd():
    params, motion, wrench = random_case(6, 8)
    grads = jax.grad(_objective)(params, motion, wrench)
    rng = np.random.default_rng(0)
    direction = jax.tree_util.tree_map(lambda x: jnp.asarray(rng.normal(size=x.shape)), params)
    eps = 1e-6
    plus = jax.tree_util.tree_map(lambda x, d: x + eps * d * jnp.abs(x).clip(1e-2), params, direction)
    minus = jax.tree_util.tree_map(lambda x, d: x - eps * d * jnp.abs(x).clip(1e-2), params, direction)
    fd = (_objective(plus, motion, wrench) - _objective(minus, motion, wrench)) / (2 * eps)
    ad = sum(
        jnp.sum(g * d * jnp.abs(x).clip(1e-2))
        for g, d, x in zip(
            jax.tree_util.tree_leaves(grads),
            jax.tree_util.tree_leaves(direction),
            jax.tree_util.tree_leaves(params),
            strict=True,
        )
    )
    np.testing.assert_allclose(ad, fd, rtol=1e-6)


def test_balance_residual_vanishes_at_the_loads():
    """The Newton-Euler balance ``B lam = w`` behind the implicit derivative holds at the loads."""
    params, motion, wrench = random_case(7, 64)
    loads = pj.inverse_dynamics(params, motion, wrench=wrench)
    scale = np.max(np.abs(load_vector(loads)))

    def largest_residual(loads):
        legs, platform = dyn.balance_residual(params, motion, jnp.asarray(wrench), loads)
        parts = [x for leg in legs for x in leg] + list(platform)
        return max(float(np.max(np.abs(np.asarray(x)))) for x in parts)

    assert largest_residual(loads) < 1e-12 * scale
    # the balance is not trivially zero: each of the five loads, perturbed, leaves a residual
    rng = np.random.default_rng(7)
    for field in pj.JointLoads._fields[:5]:
        value = getattr(loads, field)
        wrong = loads._replace(**{field: value + 1e-3 * scale * rng.normal(size=value.shape)})
        assert largest_residual(wrong) > 1e-5 * scale, field


def test_implicit_derivatives_equal_those_of_the_newton_euler_solve():
    """Forward and reverse derivatives of the virtual-work loads (implicit rule, ``lam' = V r'``)
    equal those of the Newton-Euler loads (autodiff through the 21 x 21 solve), with respect to
    the design, the motion and the wrench together."""
    params, motion, wrench = random_case(8, 16)
    rng = np.random.default_rng(8)
    primals = (params, pj.PlatformMotion(*map(jnp.asarray, motion)), jnp.asarray(wrench))
    tangents = jax.tree_util.tree_map(lambda x: jnp.asarray(rng.normal(size=np.shape(x))), primals)

    def loads(method):
        return lambda p, m, w: load_vector_jnp(pj.inverse_dynamics(p, m, wrench=w, method=method))

    (vw, vw_dot), (ne, ne_dot) = (jax.jvp(loads(k), primals, tangents) for k in pj.METHODS)
    np.testing.assert_allclose(vw_dot, ne_dot, rtol=0, atol=1e-9 * np.max(np.abs(ne_dot)))
    cotangent = jnp.asarray(rng.normal(size=vw.shape))
    vw_bar, ne_bar = (jax.vjp(loads(k), *primals)[1](cotangent) for k in pj.METHODS)
    for a, b in zip(jax.tree_util.tree_leaves(vw_bar), jax.tree_util.tree_leaves(ne_bar), strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * np.max(np.abs(b)))


def test_gradients_with_respect_to_motion_and_wrench_match_finite_differences():
    """First derivatives in the motion and the wrench, forward and reverse, and second ones in
    reverse mode (the implicit rule is itself differentiated)."""
    params, motion, wrench = random_case(9, 8)

    def f(pose, vel, acc, w):
        return _objective(params, pj.PlatformMotion(pose, vel, acc), w)

    args = tuple(jnp.asarray(a) for a in (*motion, wrench))
    check_grads(jax.jit(f), args, order=1, modes=["fwd", "rev"], eps=1e-5, atol=1e-5, rtol=1e-5)
    check_grads(jax.jit(f), args, order=2, modes=["rev"], eps=1e-5, atol=1e-5, rtol=1e-5)


def test_float32_accuracy_against_float64():
    """float32 runs; relative to the largest load its error stays below 1e-4 on the paper's
    translation example (measured 5e-7)."""
    params64 = pj.paper_params()
    t = jnp.linspace(0.0, 3.0, 61)
    m64 = pj.paper_motion(t, "translation")
    l64 = pj.inverse_dynamics(params64, m64)
    params32 = jax.tree_util.tree_map(lambda x: x.astype(jnp.float32), params64)
    m32 = pj.PlatformMotion(*(a.astype(jnp.float32) for a in m64))
    l32 = pj.inverse_dynamics(params32, m32)
    assert l32.actuator.dtype == jnp.float32
    err = np.max(np.abs(load_vector(l32) - load_vector(l64))) / np.max(np.abs(load_vector(l64)))
    assert err < 1e-4


def test_input_errors_name_the_argument():
    params = pj.paper_params()
    good = pj.PlatformMotion(jnp.zeros(3), jnp.zeros(3), jnp.zeros(3))
    with pytest.raises(ValueError, match=r"motion.vel: expected shape \(\.\.\., 3\)"):
        pj.inverse_dynamics(params, pj.PlatformMotion(jnp.zeros(3), jnp.zeros(2), jnp.zeros(3)))
    with pytest.raises(ValueError, match="same shape"):
        pj.inverse_dynamics(params, pj.PlatformMotion(jnp.zeros((2, 3)), jnp.zeros(3), jnp.zeros(3)))
    with pytest.raises(ValueError, match=r"wrench: expected shape \(\.\.\., 3\)"):
        pj.inverse_dynamics(params, good, wrench=jnp.zeros(2))
    with pytest.raises(ValueError, match="unknown method"):
        pj.inverse_dynamics(params, good, method="lagrange")
    with pytest.raises(TypeError, match="motion: expected prr3jax.PlatformMotion"):
        pj.inverse_dynamics(params, jnp.zeros(3))


def test_check_motion_names_leg_sample_and_reason():
    params = pj.paper_params()
    t = jnp.linspace(0, 3, 31)
    motion = pj.paper_motion(t, "general")  # leaves leg A's reach near the end
    with pytest.raises(pj.WorkspaceError) as err:
        pj.check_motion(params, motion)
    e = err.value
    assert e.leg == "A" and "out of reach" in e.reason
    k = e.sample[0]
    assert not bool(pj.inverse_kinematics(params, motion.pose[k]).reachable[0])
    assert bool(jnp.all(pj.inverse_kinematics(params, motion.pose[k - 1]).reachable))
    assert f"sample {k}" in str(e) and "leg A" in str(e)
    pj.check_motion(params, pj.paper_motion(t, "translation"))  # passes silently


def test_check_motion_warns_near_a_singularity():
    params = pj.paper_params()
    with pytest.warns(pj.NearSingularityWarning, match="serial"):
        pj.check_motion(params, jnp.array([0.0, 0.0, 0.0]), warn_margin=0.9)


def test_non_finite_input_is_an_error_eagerly_and_nan_with_flags_under_jit():
    params = pj.paper_params()
    pose = jnp.array([[0.0, 0.0, 0.0], [jnp.nan, 0.0, 0.0], [0.0, jnp.inf, 0.0]])
    with pytest.raises(ValueError, match=r"pose: non-finite value nan at index \(1, 0\)"):
        pj.check_motion(params, pose)
    motion = pj.PlatformMotion(pose, jnp.zeros_like(pose), jnp.zeros_like(pose))
    loads = jax.jit(pj.inverse_dynamics)(params, motion)
    v = load_vector(loads)
    assert np.all(np.isfinite(v[0])) and np.all(np.isnan(v[1:]))
    assert np.all(np.asarray(loads.flags[1:]) & pj.FLAG_NONFINITE)
    # a non-finite velocity, acceleration or wrench is flagged too, never a silent NaN
    still = pj.PlatformMotion(jnp.zeros((3, 3)), jnp.zeros((3, 3)).at[1, 2].set(jnp.nan), jnp.zeros((3, 3)))
    wrench = jnp.zeros((3, 3)).at[2, 0].set(jnp.inf)
    loads = jax.jit(pj.inverse_dynamics)(params, still, wrench=wrench)
    np.testing.assert_array_equal(np.asarray(loads.flags)[:, 0], [0, pj.FLAG_NONFINITE, pj.FLAG_NONFINITE])
    assert np.all(np.isnan(load_vector(loads)[1:])) and np.all(np.isfinite(load_vector(loads)[0]))
    with pytest.raises(ValueError, match=r"vel: non-finite value nan at index \(1, 2\)"):
        pj.check_motion(params, still)


def test_a_non_finite_pose_does_not_poison_the_gradient():
    params = pj.paper_params()
    pose = jnp.array([[0.0, 0.0, 0.0], [jnp.nan, 0.0, 0.0]])
    motion = pj.PlatformMotion(pose, jnp.zeros_like(pose).at[0].set(0.1), jnp.ones_like(pose))

    def objective(p):
        loads = pj.inverse_dynamics(p, motion)
        return jnp.sum(jnp.where(loads.valid[:, None], loads.actuator, 0.0) ** 2)

    grads = jax.grad(objective)(params)
    assert all(np.all(np.isfinite(np.asarray(g))) for g in jax.tree_util.tree_leaves(grads))
    assert float(jnp.abs(grads.platform_mass)) > 0


def test_newton_euler_broadcasts_a_batched_wrench_like_virtual_work():
    params = pj.paper_params()
    still = pj.PlatformMotion(jnp.zeros(3), jnp.zeros(3), jnp.zeros(3))
    wrench = jnp.array([[0.0, 0.0, 0.0], [5.0, -3.0, 0.5]])
    vw = pj.inverse_dynamics(params, still, wrench=wrench)
    ne = pj.inverse_dynamics(params, still, wrench=wrench, method="newton_euler")
    assert vw.actuator.shape == ne.actuator.shape == (2, 3)
    np.testing.assert_allclose(load_vector(vw), load_vector(ne), atol=1e-12)
