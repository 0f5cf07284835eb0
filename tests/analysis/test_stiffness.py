"""Stiffness (issue 29): the loaded-mode deflection, the stiffness matrix and its map.

The reference here is independent of the library's Newton solve and closed-form Hessian: NumPy
geometry, each slider balanced alone for a fixed platform pose (scipy's scalar root finder), then
scipy's root finder on the platform pose for the wrench; tangents by central differences of that
wrench. The rigid geometry at the commanded pose comes from ``pj.platform_jacobian``.
"""

from __future__ import annotations

import contextlib
import io
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads
from scipy import optimize

import prr3jax as pj
from prr3jax.cli.main import main

PARAMS = pj.paper_params()
RNG = np.random.default_rng(29)


def _design(rng, modes=(1, 1, 1)):
    p = PARAMS
    return pj.RobotParams(
        **{
            **{f: getattr(p, f) for f in pj.PARAM_FIELDS},
            "base_radius": p.base_radius * (1 + 0.1 * rng.uniform(-1, 1)),
            "platform_radius": p.platform_radius * (1 + 0.1 * rng.uniform(-1, 1)),
            "rod_length": p.rod_length * (1 + 0.1 * rng.uniform(-1, 1, 3)),
            "slider_length": p.slider_length * (1 + 0.1 * rng.uniform(-1, 1, 3)),
            "guide_angles": p.guide_angles + 0.05 * rng.uniform(-1, 1, 3),
            "platform_angles": p.platform_angles + 0.05 * rng.uniform(-1, 1, 3),
        },
        working_modes=modes,
    )


def _cases(modes, n=4):
    """``n`` random designs, each at a usable pose, with random springs and wrench."""
    designs, poses = [], []
    while len(designs) < n:
        p = _design(RNG, modes)
        pose = np.array([*RNG.uniform(-0.04, 0.04, 2), RNG.uniform(-0.15, 0.15)])
        d = pj.diagnostics(p, pose)
        if (
            np.all(np.asarray(d.flags) == 0)
            and np.min(np.asarray(d.serial_margin)) > 0.2
            and float(d.parallel_margin) > 0.2
        ):
            designs.append(p)
            poses.append(pose)
    k = pj.Stiffness(10 ** RNG.uniform(5, 7, (n, 3)), 10 ** RNG.uniform(6, 8, (n, 3)))
    wrench = np.concatenate([RNG.normal(0, 200, (n, 2)), RNG.normal(0, 10, (n, 1))], -1)
    return designs, np.array(poses), k, wrench


def _stack(designs):
    return jax.tree.map(lambda *a: jnp.stack(a), *designs)


# -- the independent reference (NumPy, scipy) ----------------------------------------------------


def _np(p):
    return {f: np.asarray(getattr(p, f), float) for f in pj.PARAM_FIELDS if getattr(p, f) is not None}


def _leg(q, i, X, s):
    """``e``, ``rho``, ``u``, ``L`` of leg ``i`` at platform pose ``X`` and slider position ``s``."""
    u = np.array([np.cos(q["guide_angles"][i]), np.sin(q["guide_angles"][i])])
    a0 = q["base_radius"] * np.array([np.cos(q["base_angles"][i]), np.sin(q["base_angles"][i])])
    a2 = a0 + (s + q["slider_length"][i]) * u
    ang = X[2] + q["platform_angles"][i]
    rho = q["platform_radius"] * np.array([np.cos(ang), np.sin(ang)])
    d = X[:2] + rho - a2
    length = np.hypot(*d)
    return d / length, rho, u, length


def _sliders(q, ka, kr, s0, X):
    """Each slider balanced alone for the platform at ``X``: ``k_a (s - s0) = T (e . u)``."""
    s = np.empty(3)
    for i in range(3):

        def f(si, i=i):
            e, _, u, length = _leg(q, i, X, si)
            return ka[i] * (si - s0[i]) - kr[i] * (length - q["rod_length"][i]) * (e @ u)

        s[i] = optimize.newton(f, s0[i], tol=1e-15, maxiter=200)
    return s


def _wrench(q, ka, kr, s0, X):
    """The wrench that holds the platform at ``X`` with the sliders in balance, and the tensions."""
    s = _sliders(q, ka, kr, s0, X)
    w, tension = np.zeros(3), np.empty(3)
    for i in range(3):
        e, rho, _, length = _leg(q, i, X, s[i])
        tension[i] = kr[i] * (length - q["rod_length"][i])
        w += tension[i] * np.array([*e, rho[0] * e[1] - rho[1] * e[0]])
    return w, tension, s


def _floor(q, kr):
    """The rounding floor of a wrench [N]: ``T = k_r (L - l2)`` loses ``eps L`` to cancellation."""
    return (
        8
        * np.finfo(float).eps
        * np.max(kr)
        * (q["base_radius"] + q["platform_radius"] + q["rod_length"].max())
    )


def _reference(p, pose, ka, kr, wrench, start=(0.0, 0.0, 0.0)):
    """The balance by Newton's method on the platform pose alone, the sliders balanced per leg
    (:func:`_sliders`) and the Jacobian by central differences (:func:`_tangent`), from ``X0 +
    start``."""
    q, s0 = _np(p), np.asarray(pj.inverse_kinematics(p, pose).lam)
    X = np.array(pose, float) + start
    for _ in range(60):
        residual = _wrench(q, ka, kr, s0, X)[0] - wrench
        if np.abs(residual).max() <= _floor(q, kr):
            break
        X = X - np.linalg.solve(_tangent(p, pose, ka, kr, X), residual)
    assert np.abs(residual).max() <= _floor(q, kr)
    _, tension, s = _wrench(q, ka, kr, s0, X)
    return X - pose, tension, -ka * (s - s0)


def _energy(z, p, pose, ka, kr, wrench):
    """``U - W . X`` at ``z = (X, s)`` (jax.numpy, for autodiff), ``s0`` the rigid sliders."""
    s0 = pj.inverse_kinematics(p, pose).lam
    u = jnp.stack([jnp.cos(p.guide_angles), jnp.sin(p.guide_angles)], -1)
    a2 = (
        p.base_radius * jnp.stack([jnp.cos(p.base_angles), jnp.sin(p.base_angles)], -1)
        + (z[3:] + p.slider_length)[:, None] * u
    )
    ang = z[2] + p.platform_angles
    a3 = z[:2] + p.platform_radius * jnp.stack([jnp.cos(ang), jnp.sin(ang)], -1)
    stretch = jnp.linalg.norm(a3 - a2, axis=-1) - p.rod_length
    return jnp.sum(ka / 2 * (z[3:] - s0) ** 2 + kr / 2 * stretch**2) - jnp.dot(wrench, z[:3])


def _stationary(p, pose, ka, kr, wrench, start):
    """Newton's method on the gradient of :func:`_energy` (autodiff Hessian) from ``X0 + start``."""
    z = jnp.concatenate([jnp.asarray(pose) + jnp.asarray(start), pj.inverse_kinematics(p, pose).lam])
    grad = jax.jit(jax.grad(_energy))
    step = jax.jit(lambda z, *a: z - jnp.linalg.solve(jax.hessian(_energy)(z, *a), jax.grad(_energy)(z, *a)))
    for _ in range(30):
        z = step(z, p, pose, ka, kr, wrench)
    assert np.abs(np.asarray(grad(z, p, pose, ka, kr, wrench))).max() < 1e-6
    return np.asarray(z)


def _tangent(p, pose, ka, kr, X, h=1e-6):
    """``dW/dX`` at ``X`` by central differences of :func:`_wrench` (rotation step ``h / r``)."""
    q, s0 = _np(p), np.asarray(pj.inverse_kinematics(p, pose).lam)
    steps = np.array([h, h, h / q["platform_radius"]])
    cols = []
    for j in range(3):
        dx = np.zeros(3)
        dx[j] = steps[j]
        cols.append((_wrench(q, ka, kr, s0, X + dx)[0] - _wrench(q, ka, kr, s0, X - dx)[0]) / (2 * steps[j]))
    return np.stack(cols, -1)


# -- fixtures: one batched call of each routine --------------------------------------------------


@pytest.fixture(scope="module", params=[(1, 1, 1), (1, -1, 1)], ids=["modes+++", "modes+-+"])
def case(request):
    designs, poses, k, wrench = _cases(request.param)
    params = _stack(designs)
    d = pj.deflection(params, poses, wrench, k)
    k0 = pj.stiffness_matrix(params, poses, k)
    return designs, poses, k, wrench, d, np.asarray(k0)


def test_geometry_at_the_commanded_pose_is_the_kinematics(case):
    """The unloaded matrix against the closed form ``sum_i k_eff,i j_i j_i^T`` of the rows of
    ``pj.platform_jacobian`` and ``u.e``: ``1/k_eff = 1/k_r + (e.u)^2 / k_a``."""
    designs, poses, k, _, _, k0 = case
    for n, p in enumerate(designs):
        jp, ue = (np.asarray(a) for a in pj.platform_jacobian(p, poses[n]))
        keff = 1 / (1 / np.asarray(k.rod[n]) + ue**2 / np.asarray(k.actuator[n]))
        closed = (jp.T * keff) @ jp
        np.testing.assert_allclose(k0[n], closed, rtol=1e-12, atol=1e-12 * np.abs(closed).max())
        assert np.all(np.linalg.eigvalsh(k0[n]) > 0)


def test_deflection_against_an_independent_solution(case):
    designs, poses, k, wrench, d, _ = case
    assert np.all(np.asarray(d.flags) == 0)
    for n, p in enumerate(designs):
        ka, kr = np.asarray(k.actuator[n]), np.asarray(k.rod[n])
        dx, tension, force = _reference(p, poses[n], ka, kr, wrench[n])
        np.testing.assert_allclose(d.displacement[n], dx, rtol=1e-9, atol=1e-9 * np.abs(dx).max())
        np.testing.assert_allclose(d.rod_tension[n], tension, rtol=1e-9, atol=1e-9 * np.abs(tension).max())
        np.testing.assert_allclose(d.actuator_force[n], force, rtol=1e-9, atol=1e-9 * np.abs(force).max())


def test_equilibrium_residual_is_at_rounding_level(case):
    """The wrench that holds the platform where ``deflection`` puts it, sliders balanced alone
    (NumPy), is the applied one to rounding (:func:`_floor`)."""
    designs, poses, k, wrench, d, _ = case
    for n, p in enumerate(designs):
        q, s0 = _np(p), np.asarray(pj.inverse_kinematics(p, poses[n]).lam)
        ka, kr = np.asarray(k.actuator[n]), np.asarray(k.rod[n])
        w, tension, s = _wrench(q, ka, kr, s0, poses[n] + np.asarray(d.displacement[n]))
        assert np.abs(w - wrench[n]).max() <= _floor(q, kr)
        np.testing.assert_allclose(-ka * (s - s0), d.actuator_force[n], rtol=1e-9, atol=_floor(q, kr))


def test_loaded_matrix_against_central_differences_and_symmetric(case):
    designs, poses, k, _, d, k0 = case
    for n, p in enumerate(designs):
        ka, kr = np.asarray(k.actuator[n]), np.asarray(k.rod[n])
        kd = np.asarray(d.stiffness[n])
        fd = _tangent(p, poses[n], ka, kr, poses[n] + np.asarray(d.displacement[n]))
        np.testing.assert_allclose(kd, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())
        np.testing.assert_allclose(kd, kd.T, rtol=0, atol=1e-10 * np.abs(kd).max())
        assert not np.allclose(kd, k0[n], rtol=1e-9)  # the load changes it


def test_small_wrench_limit_and_the_rigid_loads():
    """``deflection(eps W) / eps -> K^-1 W`` with an error O(eps); the actuator forces and rod
    forces -> those of ``pj.inverse_dynamics`` due to the wrench (the paper's virtual work)."""
    pose, w = np.array([0.02, -0.03, 0.1]), np.array([80.0, -40.0, 6.0])
    k = pj.Stiffness(np.array([2e6, 3e6, 5e6]), np.array([4e7, 6e7, 9e7]))
    eps = np.array([1.0, 0.1])
    d = pj.deflection(PARAMS, pose, eps[:, None] * w, k)
    k0 = np.asarray(pj.stiffness_matrix(PARAMS, pose, k))
    linear = np.linalg.solve(k0, w)
    errors = [
        np.abs(np.asarray(d.displacement[i]) / eps[i] - linear).max() / np.abs(linear).max() for i in range(2)
    ]
    assert errors[0] < 1e-3 and 8 < errors[0] / errors[1] < 12
    zero = jnp.zeros((2, 3))
    loads = pj.inverse_dynamics(
        PARAMS, pj.PlatformMotion(jnp.stack([pose, pose]), zero, zero), wrench=jnp.stack([w, 0 * w])
    )
    rigid = np.asarray(loads.actuator[0] - loads.actuator[1])
    np.testing.assert_allclose(
        np.asarray(d.actuator_force[1]) / eps[1], rigid, rtol=3e-5 * 10, atol=3e-5 * np.abs(rigid).max()
    )
    # the rod's force on the platform at A3 is -T e
    jp, _ = pj.platform_jacobian(PARAMS, pose)
    rod = -np.asarray(loads.rod_platform[0] - loads.rod_platform[1])
    np.testing.assert_allclose(
        np.asarray(d.rod_tension[1]) / eps[1], np.sum(rod * np.asarray(jp)[:, :2], -1), rtol=1e-3
    )


def test_geometric_term_stiffens_under_tension_and_softens_under_compression():
    """With all three rods in (nearly) equal tension ``t`` (wrench ``t sum_i j_i``) the
    translational block of the loaded matrix, less the elastic ``sum k_eff e e^T`` at the deflected
    geometry, is positive semi-definite (a taut string resists sideways motion) and negative under
    compression; actuators 10^4 times stiffer than the rods so the term is the rods'."""
    pose = np.array([0.01, 0.02, 0.05])
    jp = np.asarray(pj.platform_jacobian(PARAMS, pose)[0])
    k = pj.Stiffness(1e11, 1e7)
    t = 500.0
    d = pj.deflection(PARAMS, np.stack([pose, pose]), np.stack([t * jp.sum(0), -t * jp.sum(0)]), k)
    q, s0 = _np(PARAMS), np.asarray(pj.inverse_kinematics(PARAMS, pose).lam)
    for n, sign in enumerate((1, -1)):
        assert np.all(sign * np.asarray(d.rod_tension[n]) > 0.9 * t)
        X = pose + np.asarray(d.displacement[n])
        s = s0 - np.asarray(d.actuator_force[n]) / 1e11
        elastic = np.zeros((2, 2))
        geometric = np.zeros((2, 2))
        for i in range(3):
            e, _, u, length = _leg(q, i, X, s[i])
            elastic += 1 / (1e-7 + (e @ u) ** 2 / 1e11) * np.outer(e, e)
            nrm = np.array([-e[1], e[0]])
            geometric += d.rod_tension[n][i] / length * np.outer(nrm, nrm)
        extra = np.asarray(d.stiffness[n])[:2, :2] - elastic
        assert np.all(sign * np.linalg.eigvalsh(extra) > -1e-6 * t / 0.2)
        assert sign * np.trace(extra) > 0.5 * 3 * t / 0.3
        np.testing.assert_allclose(extra, geometric, rtol=1e-3, atol=1e-3 * t)


def _multipliers(m, kind):
    """``deflection`` or the loaded ``stiffness_matrix`` of the paper robot with ``k_a``, ``k_r``,
    ``l2`` and ``l0`` scaled by ``1 + m`` (scaled outputs of order one)."""
    p = PARAMS
    p = jax.tree.map(lambda a: a, p)
    p = pj.RobotParams(
        **{
            **{f: getattr(p, f) for f in pj.PARAM_FIELDS},
            "rod_length": p.rod_length * (1 + m[2]),
            "base_radius": p.base_radius * (1 + m[3]),
        }
    )
    k = pj.Stiffness(3e6 * (1 + m[0]) * jnp.array([1.0, 1.2, 0.8]), 5e7 * (1 + m[1]) * jnp.ones(3))
    pose, w = jnp.array([0.02, -0.01, 0.1]), jnp.array([300.0, -200.0, 20.0])
    d = pj.deflection(p, pose, w, k)
    if kind == "deflection":
        return jnp.concatenate([d.displacement * 1e4, d.rod_tension / 100, d.actuator_force / 100])
    return (d.stiffness / 1e6).ravel()


@pytest.mark.parametrize("kind", ["deflection", "stiffness"])
def test_gradients_by_the_implicit_function_theorem(kind):
    check_grads(lambda m: _multipliers(m, kind), (jnp.zeros(4),), order=1, modes=["fwd", "rev"], eps=1e-6)


def test_batched_equals_one_by_one_and_vmap(case):
    designs, poses, k, wrench, d, _ = case
    for n in (0, 2):
        one = pj.deflection(designs[n], poses[n], wrench[n], jax.tree.map(lambda a, n=n: a[n], k))
        for a, b in zip(one, d, strict=True):
            np.testing.assert_allclose(a, b[n], rtol=1e-13, atol=1e-13 * np.nanmax(np.abs(b[n])))
    mapped = jax.vmap(pj.deflection)(_stack(designs), jnp.asarray(poses), jnp.asarray(wrench), k)
    for a, b in zip(mapped, d, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-13 * np.nanmax(np.abs(b)))


def test_flags_of_the_failure_cases():
    """Soft springs: a load past the stable branch's end has no balance near ``X0`` (Newton lands
    a platform rotation away, or nowhere); soft actuators next to a serial singularity with the
    rod of that leg compressed give a balance near ``X0`` that is a saddle of the energy (the
    reference finds it too, and its tangent by central differences is indefinite)."""
    soft = pj.Stiffness(1e3, 1e3)
    zero = np.zeros(3)
    near_serial = np.array([-0.125, -0.02, 0.0])  # |u_A . e_A| = 0.13
    j_a = np.asarray(pj.platform_jacobian(PARAMS, near_serial)[0])[0]
    cases = [
        (zero, [10.0, 0, 0], soft),
        (zero, [0, 60.0, 0], soft),  # the stable branch ends near 45 N
        (near_serial, -60.0 * j_a, pj.Stiffness(1e3, 1e8)),
        ([0.3, 0.3, 0.0], [10.0, 0, 0], soft),
        ([0.0, 0.0, -2.0954], [10.0, 0, 0], soft),  # parallel margin 0.004
    ]
    poses, wrenches = (np.array([c[i] for c in cases], float) for i in (0, 1))
    k = pj.Stiffness(
        *(np.stack([np.broadcast_to(getattr(c[2], f), (3,)) for c in cases]) for f in ("actuator", "rod"))
    )
    d = pj.deflection(PARAMS, poses, wrenches, k, parallel_tol=0.01)
    flags = np.asarray(d.flags)
    assert np.all(flags[0] == 0)
    assert np.all(flags[1] == pj.FLAG_NO_EQUILIBRIUM)
    assert np.all(flags[2] == pj.FLAG_UNSTABLE)
    assert np.any(flags[3] & pj.FLAG_UNREACHABLE)
    assert np.all(flags[4] & pj.FLAG_PARALLEL)
    for field in d[:4]:
        assert np.all(np.isnan(np.asarray(field[1:])))
    # the energy's stationary point near X0, by autodiff of the energy written out here (from a
    # start near it: the reduced reference does not converge there), is a saddle
    z = _stationary(PARAMS, near_serial, 1e3, 1e8, wrenches[2], start=(-0.01, 0.0, -0.07))
    assert np.abs(z[:2] - near_serial[:2]).max() < 0.02 and abs(z[2]) < 0.1
    assert (
        np.linalg.eigvalsh(np.asarray(jax.hessian(_energy)(z, PARAMS, near_serial, 1e3, 1e8, wrenches[2])))[0]
        < 0
    )
    assert np.all(np.asarray(pj.deflection(PARAMS, zero, [np.nan, 0, 0], soft).flags) & pj.FLAG_NONFINITE)


def test_rod_stiffness():
    e, d, w = 2.1e11, 0.012, 0.002
    solid = np.asarray(pj.rod_stiffness(PARAMS, e, d))
    tube = np.asarray(pj.rod_stiffness(PARAMS, e, d, wall=w))
    l2 = np.asarray(PARAMS.rod_length)
    np.testing.assert_allclose(solid, e * np.pi * d**2 / 4 / l2, rtol=1e-15)
    np.testing.assert_allclose(tube, e * np.pi * (d**2 - (d - 2 * w) ** 2) / 4 / l2, rtol=1e-15)
    np.testing.assert_allclose(pj.rod_stiffness(PARAMS, e, d, wall=d / 2), solid, rtol=1e-15)


@pytest.mark.parametrize(
    "call, error, words",
    [
        (
            lambda: pj.deflection(PARAMS, np.zeros(3), np.zeros(3), (1e6, 1e7)),
            TypeError,
            "stiffness: expected prr3jax.Stiffness",
        ),
        (
            lambda: pj.deflection(PARAMS, np.zeros(3), np.zeros(3), pj.Stiffness(1e6, -1.0)),
            ValueError,
            "stiffness.rod: expected a spring rate > 0",
        ),
        (
            lambda: pj.deflection(PARAMS, np.zeros(3), np.zeros(3), pj.Stiffness(np.ones(2), 1.0)),
            ValueError,
            "stiffness.actuator: expected a scalar or shape (..., 3)",
        ),
        (
            lambda: pj.deflection(PARAMS, np.zeros(3), np.zeros(2), pj.Stiffness(1.0, 1.0)),
            ValueError,
            "wrench: expected shape (..., 3)",
        ),
        (
            lambda: pj.deflection(PARAMS, np.zeros((2, 3)), np.zeros((3, 3)), pj.Stiffness(1.0, 1.0)),
            ValueError,
            "pose has batch shape (2,) and wrench",
        ),
        (
            lambda: pj.stiffness_matrix(PARAMS, np.zeros(2), pj.Stiffness(1.0, 1.0)),
            ValueError,
            "pose: expected shape (..., 3)",
        ),
        (lambda: pj.rod_stiffness(PARAMS, 2e11, 0.01, wall=0.006), ValueError, "wall: a tube wall"),
        (
            lambda: pj.rod_stiffness(PARAMS, 0.0, 0.01),
            ValueError,
            "youngs_modulus: expected a Young's modulus > 0",
        ),
        (
            lambda: pj.stiffness_map(PARAMS, [0.0], [0.0], [0.0], pj.Stiffness(np.ones((2, 3)), 1.0)),
            ValueError,
            "stiffness.actuator: expected a scalar or shape (3,) for a map",
        ),
    ],
)
def test_bad_input_is_named(call, error, words):
    with pytest.raises(error) as info:
        call()
    assert words in str(info.value)


def test_map_against_pointwise_calls():
    x, y, phi = np.linspace(-0.12, 0.12, 5), np.linspace(-0.1, 0.14, 4), np.array([0.0, 0.2])
    k = pj.Stiffness(2e6, pj.rod_stiffness(PARAMS, 2.1e11, 0.01))
    w = np.array([0.0, -2 * 9.81, 0.0])
    m = pj.stiffness_map(PARAMS, x, y, phi, k, wrench=w, margin=0.1)
    poses = np.stack(np.meshgrid(x, y, phi, indexing="ij"), -1)
    d = pj.deflection(PARAMS, poses, w, k, serial_tol=0.1, parallel_tol=0.1)
    np.testing.assert_array_equal(m.diagnostics.flags, d.flags)
    np.testing.assert_allclose(m.matrix, d.stiffness, rtol=1e-12)
    np.testing.assert_allclose(m.displacement, d.displacement, rtol=1e-12, atol=1e-20)
    ok = np.all(np.asarray(d.flags) == 0, -1)
    assert 0 < ok.sum() < ok.size
    for index in zip(*np.nonzero(ok), strict=True):
        kk = np.asarray(d.stiffness[index])
        c = np.linalg.inv(kk)
        values, vectors = np.linalg.eigh(np.linalg.inv(c[:2, :2]))
        assert np.isclose(m.translational[index], values[0], rtol=1e-10)
        assert np.isclose(abs(np.asarray(m.softest_direction[index]) @ vectors[:, 0]), 1.0, rtol=1e-10)
        assert np.isclose(m.rotational[index], 1 / c[2, 2], rtol=1e-10)
        # the softest direction is the softest: the compliance's translational block is largest there
        assert np.isclose(1 / (vectors[:, 0] @ c[:2, :2] @ vectors[:, 0]), values[0], rtol=1e-10)
    assert np.all(np.isnan(np.asarray(m.translational)[~ok]))
    unloaded = pj.stiffness_map(PARAMS, x, y, phi, k, margin=0.1)
    assert unloaded.displacement is None
    k0 = pj.stiffness_matrix(PARAMS, poses, k, serial_tol=0.1, parallel_tol=0.1)
    np.testing.assert_allclose(unloaded.matrix, k0, rtol=1e-9, atol=1e-6)
    assert unloaded.usable_region().sum() > 0


def test_loadmap_command_writes_the_stiffness_map(tmp_path):
    out = tmp_path / "map"
    argv = ["loadmap", "--grid", "5", "4", "--extent", "-0.12", "0.12", "-0.1", "0.14", "--phi", "0", "10"]
    argv += [
        "--margin",
        "0.1",
        "--stiffness",
        "2e6,8e7",
        "--wrench",
        "0,-19.62,0",
        "--out",
        str(out),
        "--dpi",
        "40",
    ]
    assert main(argv) == 0
    data = np.load(out / "loadmap.npz")
    record = json.loads((out / "run.json").read_text())
    m = pj.stiffness_map(
        PARAMS, data["x"], data["y"], data["phi"], pj.Stiffness(2e6, 8e7), [0, -19.62, 0], margin=0.1
    )
    np.testing.assert_array_equal(data["stiffness_translational"], m.translational)
    np.testing.assert_array_equal(data["deflection"], m.displacement)
    assert record["columns"]["stiffness_translational"] == "N/m"
    assert record["columns"]["stiffness_rotational"] == "N m/rad"
    assert record["wrench"]["value"] == [0.0, -19.62, 0.0]
    assert (out / "stiffness.png").stat().st_size > 0
    # the wrench is in the loads too
    loads = pj.load_map(PARAMS, data["x"], data["y"], data["phi"], wrench=[0, -19.62, 0], margin=0.1).loads
    np.testing.assert_array_equal(data["actuator"], loads.actuator)
    for bad, words in (
        ("--stiffness=0,1e7", "--stiffness: expected spring rates > 0"),
        ("--wrench=1,2", "--wrench: expected FX,FY,MZ"),
    ):
        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            assert main(["loadmap", bad, "--out", str(tmp_path / "bad")]) == 2
        assert words in err.getvalue()
        assert not (tmp_path / "bad").exists()
