"""motion_from_samples and motion_from_waypoints: rates of sampled and commanded motions."""

from __future__ import annotations

import jax
import numpy as np
import pytest

import prr3jax as pj

_loads = jax.jit(pj.inverse_dynamics)


def load_vector(loads):
    return np.concatenate(
        [
            np.asarray(v).reshape(v.shape[0], -1)
            for v in (
                loads.actuator,
                loads.guide_normal,
                loads.guide_moment,
                loads.slider_rod,
                loads.rod_platform,
            )
        ],
        -1,
    )


@pytest.fixture(scope="module")
def general_at_1ms():
    """The paper's motion (eq. 3), both translation and rotation, shrunk to stay reachable with
    the paper's robot, sampled at 1 ms over 0..3 s."""
    t = np.linspace(0.0, 3.0, 3001)
    exact = pj.paper_motion(t, "general")
    exact = pj.PlatformMotion(*(0.6 * np.asarray(a) for a in exact))
    return t, exact


def test_spline_rates_match_the_analytic_ones(general_at_1ms):
    t, exact = general_at_1ms
    motion = pj.motion_from_samples(t, exact.pose)
    inner = slice(50, -50)  # away from the ends (50 ms)
    for got, want, name in zip(motion[1:], exact[1:], ("vel", "acc"), strict=True):
        got, want = np.asarray(got)[inner], np.asarray(want)[inner]
        rel = np.max(np.abs(got - want)) / np.max(np.abs(want))
        assert rel < {"vel": 1e-9, "acc": 1e-6}[name], (name, rel)
    np.testing.assert_array_equal(motion.pose, exact.pose)


def test_loads_of_a_motion_sampled_at_1ms_agree_with_the_exact_loads(general_at_1ms):
    t, exact = general_at_1ms
    params = pj.paper_params()
    got = load_vector(_loads(params, pj.motion_from_samples(t, exact.pose)))[50:-50]
    want = load_vector(_loads(params, exact))[50:-50]
    rel = np.max(np.abs(got - want), axis=0) / np.max(np.abs(want), axis=0)
    assert np.all(np.isfinite(rel)) and np.max(rel) < 1e-6, np.max(rel)


def test_spline_error_falls_as_h_squared():
    """The acceleration error of the cubic spline is O(h^2): halving the step quarters it."""
    errs = []
    for n in (301, 601):
        t = np.linspace(0, 3, n)
        exact = pj.paper_motion(t, "rotation")
        acc = np.asarray(pj.motion_from_samples(t, exact.pose).acc)[n // 6 : -n // 6]
        errs.append(np.max(np.abs(acc - np.asarray(exact.acc)[n // 6 : -n // 6])))
    assert 3.5 < errs[0] / errs[1] < 4.5, errs


def test_given_rates_are_used_as_given(general_at_1ms):
    t, exact = general_at_1ms
    m = pj.motion_from_samples(t[::10], exact.pose[::10], exact.vel[::10], exact.acc[::10])
    np.testing.assert_array_equal(m.vel, exact.vel[::10])
    np.testing.assert_array_equal(m.acc, exact.acc[::10])
    m = pj.motion_from_samples(t[::10], exact.pose[::10], vel=exact.vel[::10])
    np.testing.assert_array_equal(m.vel, exact.vel[::10])
    inner = slice(10, -10)
    np.testing.assert_allclose(m.acc[inner], exact.acc[::10][inner], atol=1e-6)


def test_phi_is_unwrapped():
    t = np.linspace(0, 1, 201)
    phi = 4 * np.pi * t  # two full turns
    wrapped = np.mod(phi + np.pi, 2 * np.pi) - np.pi
    pose = np.column_stack([np.zeros_like(t), np.zeros_like(t), wrapped])
    m = pj.motion_from_samples(t, pose)
    np.testing.assert_allclose(m.pose[:, 2] - m.pose[0, 2], phi - phi[0], atol=1e-12)
    np.testing.assert_allclose(m.vel[:, 2], 4 * np.pi, rtol=1e-9)


@pytest.mark.parametrize(
    "t, pose, match",
    [
        ([0.0, 0.1, 0.1, 0.3], np.zeros((4, 3)), r"sample 2 \(t = 0.1 s\) follows sample 1"),
        ([0.0, 0.2, 0.1], np.zeros((3, 3)), "strictly increasing, but sample 2"),
        ([0.0, np.nan, 0.1], np.zeros((3, 3)), "non-finite time nan at sample 1"),
        ([0.0, 0.1], [[0, 0, 0], [0, np.inf, 0]], "non-finite value inf at sample 1, component y"),
        ([0.0, 0.1, 0.2], np.zeros((2, 3)), r"expected shape \(3, 3\)"),
        ([0.0], np.zeros((1, 3)), "at least 2 times"),
    ],
)
def test_bad_samples_are_named(t, pose, match):
    with pytest.raises(ValueError, match=match):
        pj.motion_from_samples(t, pose)


def test_waypoints_rest_to_rest():
    times = np.array([0.0, 1.0, 3.0])
    poses = np.array([[0.0, 0.0, 0.0], [0.02, -0.01, 0.2], [-0.01, 0.01, -0.1]])
    t = np.linspace(-0.5, 3.5, 801)
    m = pj.motion_from_waypoints(times, poses, t)
    for k, tk in enumerate(times):
        i = int(np.argmin(np.abs(t - tk)))
        np.testing.assert_allclose(m.pose[i], poses[k], atol=1e-15)
        np.testing.assert_allclose(m.vel[i], 0, atol=1e-15)
        np.testing.assert_allclose(m.acc[i], 0, atol=1e-12)
    # minimum-jerk profile of the first segment: p0 + (p1 - p0)(10 s^3 - 15 s^4 + 6 s^5)
    s = t[(t >= 0) & (t <= 1)]
    np.testing.assert_allclose(
        m.pose[(t >= 0) & (t <= 1)], np.outer(10 * s**3 - 15 * s**4 + 6 * s**5, poses[1]), atol=1e-15
    )
    # at rest outside the waypoint times
    np.testing.assert_array_equal(m.pose[t < 0], np.broadcast_to(poses[0], m.pose[t < 0].shape))
    np.testing.assert_array_equal(m.vel[t > 3], 0)


@pytest.mark.parametrize("via", ["stop", "smooth"])
def test_waypoint_rates_are_the_derivatives_of_the_pose(via):
    times = np.array([0.0, 0.7, 1.5, 2.0])
    poses = np.array([[0.0, 0.0, 0.0], [0.02, 0.01, 0.2], [0.03, -0.01, 0.1], [0.0, 0.0, 0.0]])
    f = lambda s: pj.motion_from_waypoints(times, poses, s, via=via).pose  # noqa: E731
    t = np.linspace(0.01, 1.99, 37)
    by_ad = pj.motion_from_function(f, t)
    m = pj.motion_from_waypoints(times, poses, t, via=via)
    np.testing.assert_allclose(m.vel, by_ad.vel, atol=1e-12)
    np.testing.assert_allclose(m.acc, by_ad.acc, atol=1e-10)


def test_smooth_via_points_do_not_stop_and_keep_velocity_continuous():
    times = np.array([0.0, 1.0, 2.0])
    poses = np.array([[0.0, 0.0, 0.0], [0.01, 0.01, 0.1], [0.03, 0.02, 0.3]])
    eps = 1e-9
    m = pj.motion_from_waypoints(times, poses, np.array([1 - eps, 1.0, 1 + eps]), via="smooth")
    np.testing.assert_allclose(m.vel[1], 0.5 * (poses[1] - poses[0] + poses[2] - poses[1]), rtol=1e-12)
    np.testing.assert_allclose(m.vel[0], m.vel[2], atol=1e-7)
    np.testing.assert_allclose(m.acc[1], 0, atol=1e-12)
    with pytest.raises(ValueError, match="via must be one of"):
        pj.motion_from_waypoints(times, poses, 0.5, via="spline")


def test_waypoints_compose_with_jit_and_the_loads():
    times, poses = np.array([0.0, 1.5]), np.array([[0.0, 0.0, 0.0], [-0.02, 0.02, 0.2]])
    t = np.linspace(0, 1.5, 31)
    m = jax.jit(lambda s: pj.motion_from_waypoints(times, poses, s))(t)
    eager = pj.motion_from_waypoints(times, poses, t)
    for a, b in zip(m, eager, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-15)
    assert np.all(np.asarray(_loads(pj.paper_params(), m).flags) == 0)
