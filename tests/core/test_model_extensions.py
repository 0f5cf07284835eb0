"""Issue 15, model: ``platform_com``, ``working_modes``, ``with_payload`` and the params-file rule.

Every new field is checked against the independent Newton-Euler solve and the power balance over
random designs (both working modes, off-centre payloads, float64), and by finite differences.
"""

from __future__ import annotations

import warnings

import jax
import jax.numpy as jnp
import matplotlib
import numpy as np
import pytest
from jax.test_util import check_grads

import prr3jax as pj
from prr3jax.cli import formats, plots
from prr3jax.cli.main import main
from prr3jax.core import kinematics, newton_euler
from tests.helpers import load_vector, load_vector_jnp, random_case, random_motion, well_posed

matplotlib.use("Agg")

#: Working modes cycled over the random cases: both roots on every leg.
MODES = [(1, -1, 1), (-1, -1, -1), (-1, 1, -1), (1, 1, -1)]
SEEDS = range(12)
POSES = 24  # fixed batch size: one compilation per working mode


def _rel_diff(a: pj.JointLoads, b: pj.JointLoads) -> np.ndarray:
    """Per pose: max |a - b| over the 21 components, relative to the largest load (or 1 N)."""
    va, vb = load_vector(a), load_vector(b)
    return np.max(np.abs(va - vb), axis=-1) / np.maximum(np.max(np.abs(vb), axis=-1), 1.0)


def extended_case(seed: int, n: int = POSES):
    """A random design of :func:`random_case` in a working mode of :data:`MODES`, with a random
    off-centre ``platform_com`` and an off-centre payload, and ``n`` well-posed random poses in
    that mode (with random wrenches)."""
    params, _, _ = random_case(seed, 8)
    rng = np.random.default_rng(1000 + seed)
    params = params.replace(working_modes=MODES[seed % len(MODES)], platform_com=rng.uniform(-0.04, 0.04, 2))
    params = pj.with_payload(
        params, rng.uniform(0.5, 3.0), rng.uniform(-0.06, 0.06, 2), rng.uniform(0.0, 0.01)
    )
    poses = []
    for _ in range(20):
        m = random_motion(rng, 256)
        keep = well_posed(params, m.pose)
        poses.append(pj.PlatformMotion(*(np.asarray(a)[keep] for a in m)))
        if sum(len(p.pose) for p in poses) >= n:
            break
    motion = pj.PlatformMotion(*(np.concatenate(parts)[:n] for parts in zip(*poses, strict=True)))
    assert len(motion.pose) == n, "too few well-posed random poses in this working mode"
    wrench = rng.normal(0, 1, (n, 3)) * np.array([20.0, 20.0, 2.0])
    return params, motion, wrench


@jax.jit
def _both_methods(params, motion, wrench):
    return tuple(pj.inverse_dynamics(params, motion, wrench=wrench, method=m) for m in pj.METHODS)


@jax.jit
def _power_residual(params, motion, wrench):
    """Actuator power + wrench power - d/dt energy, and the scale of the actuator power."""
    loads = pj.inverse_dynamics(params, motion, wrench=wrench)
    lam_dot = jax.vmap(lambda p, v: jax.jvp(lambda q: pj.inverse_kinematics(params, q).lam, (p,), (v,))[1])(
        motion.pose, motion.vel
    )
    power = jnp.sum(loads.actuator * lam_dot, -1) + jnp.sum(wrench * motion.vel, -1)
    scale = jnp.maximum(jnp.sum(jnp.abs(loads.actuator * lam_dot), -1), 1.0)
    return power - pj.energy_rate(params, motion), scale


@pytest.mark.parametrize("seed", SEEDS)
def test_virtual_work_equals_newton_euler_with_modes_and_payloads(seed):
    params, motion, wrench = extended_case(seed)
    assert any(m < 0 for m in params.working_modes)
    assert np.all(np.abs(np.asarray(params.platform_com)) > 1e-4)  # the centre of mass is off G
    vw, ne = _both_methods(params, motion, wrench)
    assert np.all(np.asarray(vw.flags) == 0)
    assert np.all(np.isfinite(load_vector(vw)))
    assert np.max(_rel_diff(vw, ne)) < 1e-10


@pytest.mark.parametrize("seed", SEEDS)
def test_power_balance_with_modes_and_payloads(seed):
    params, motion, wrench = extended_case(seed)
    residual, scale = _power_residual(params, motion, wrench)
    assert np.max(np.abs(np.asarray(residual)) / np.asarray(scale)) < 1e-10


def test_the_checks_see_the_new_fields():
    """The comparisons are sensitive: the other working mode, or the centre of mass at G on one
    side, breaks the agreement with Newton-Euler and the power balance."""
    params, motion, wrench = extended_case(0)
    _, ne = _both_methods(params, motion, wrench)
    vw_at_g, _ = _both_methods(params.replace(platform_com=np.zeros(2)), motion, wrench)
    assert np.max(_rel_diff(vw_at_g, ne)) > 1e-4
    # another mode of MODES (legs B and C flipped): its programs are already compiled above
    flipped = params.replace(working_modes=MODES[3])
    assert flipped.working_modes != params.working_modes
    residual, scale = _power_residual(flipped, motion, wrench)
    other_vw = _both_methods(flipped, motion, wrench)[0]
    valid = np.asarray(other_vw.valid)
    other = np.asarray(other_vw.actuator)
    assert np.nanmax(np.abs(other - np.asarray(ne.actuator))) > 1.0  # other root, other loads
    assert np.all(np.abs(np.asarray(residual)[valid]) / np.asarray(scale)[valid] < 1e-10)  # and consistent


def test_platform_body_wrench_balances_the_rod_forces():
    """Newton's law for the platform with its centre of mass off G: the rod forces on it add up to
    ``m3 (a_C - g) - f_ext`` (``a_C`` by differentiating ``C = G + R(phi) c``), and their moments
    about G to the platform's ``M`` of :func:`prr3jax.body_wrenches`."""
    params, motion, wrench = extended_case(3)
    loads = pj.inverse_dynamics(params, motion, wrench=wrench)
    bw = pj.body_wrenches(params, motion, wrench)
    _, _, a_c = newton_euler.platform_com_states(params, motion)
    want = params.platform_mass * (jnp.stack(a_c, -1) - params.gravity) - wrench[:, :2]
    scale = np.max(np.abs(want))
    np.testing.assert_allclose(jnp.sum(loads.rod_platform, -2), want, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(jnp.stack([bw.platform_fx, bw.platform_fy], -1), want, atol=1e-12 * scale)
    geo = kinematics.leg_geometry(params, motion.pose)
    f32 = loads.rod_platform
    moment = jnp.sum(geo.sx * f32[..., 1] - geo.sy * f32[..., 0], -1)
    np.testing.assert_allclose(moment, bw.platform_m, rtol=0, atol=1e-12 * np.max(np.abs(bw.platform_m)))


def test_energy_of_the_platform_is_that_of_its_centre_of_mass():
    params = pj.paper_params().replace(platform_com=np.array([0.02, -0.01]), gravity=np.zeros(2))
    pose, vel = jnp.array([0.01, 0.0, 0.3]), jnp.array([0.0, 0.0, 2.0])
    e_com = pj.mechanical_energy(params, pose, vel)
    e_g = pj.mechanical_energy(params.replace(platform_com=np.zeros(2)), pose, vel)
    # turning at phi' about G, the centre of mass at |c| from G moves at |c| phi'
    np.testing.assert_allclose(e_com - e_g, 0.5 * 3.0 * (0.02**2 + 0.01**2) * 2.0**2, rtol=1e-12)


# -- gradients ------------------------------------------------------------------------------------


def _objective(params, motion, wrench):
    return jnp.sum(load_vector_jnp(pj.inverse_dynamics(params, motion, wrench=wrench)) ** 2) * 1e-3


@pytest.fixture(scope="module")
def grad_case():
    params, motion, wrench = extended_case(1, 6)
    return params, pj.PlatformMotion(*map(jnp.asarray, motion)), jnp.asarray(wrench)


def test_gradient_in_platform_com_matches_finite_differences(grad_case):
    params, motion, wrench = grad_case

    def f(com):
        return _objective(params.replace(platform_com=com), motion, wrench)

    check_grads(f, (params.platform_com,), order=1, modes=["fwd", "rev"], eps=1e-6, atol=1e-6, rtol=1e-6)
    assert float(jnp.max(jnp.abs(jax.grad(f)(params.platform_com)))) > 1e-3  # not trivially zero


def test_gradient_in_the_payload_matches_finite_differences(grad_case):
    """In the payload's mass (and, together, its centre of mass and own inertia)."""
    params, motion, wrench = grad_case
    com, inertia = jnp.array([0.03, -0.02]), jnp.asarray(0.004)

    def f_mass(mass):
        return _objective(pj.with_payload(params, mass, com, inertia), motion, wrench)

    check_grads(f_mass, (jnp.asarray(1.3),), order=1, modes=["fwd", "rev"], eps=1e-6, atol=1e-6, rtol=1e-6)

    def f_all(mass, c, j):
        return _objective(pj.with_payload(params, mass, c, j), motion, wrench)

    check_grads(f_all, (jnp.asarray(1.3), com, inertia), order=1, modes=["fwd", "rev"], eps=1e-6, atol=1e-6)


def test_grad_over_params_keeps_the_working_modes_and_jit_specialises(grad_case):
    params, motion, wrench = grad_case
    grads = jax.grad(_objective)(params, motion, wrench)
    assert isinstance(grads, pj.RobotParams) and grads.working_modes == params.working_modes
    assert all(np.all(np.isfinite(np.asarray(g))) for g in jax.tree_util.tree_leaves(grads))
    f = jax.jit(_objective)
    other = params.replace(working_modes=(1, 1, 1))
    assert np.isfinite(float(f(other, motion, wrench)))  # both modes may be reachable
    assert float(f(params, motion, wrench)) == pytest.approx(
        float(_objective(params, motion, wrench)), rel=1e-13
    )
    assert float(f(other, motion, wrench)) != pytest.approx(float(f(params, motion, wrench)), rel=1e-6)


# -- with_payload ---------------------------------------------------------------------------------


def _particles(mass, com, inertia):
    """Two particles of mass/2 at com +- (d, 0), d = sqrt(J/m): same mass, centre and inertia."""
    d = np.sqrt(inertia / mass)
    return [(mass / 2, np.asarray(com) + [d, 0.0]), (mass / 2, np.asarray(com) - [d, 0.0])]


def test_with_payload_equals_the_composite_body():
    params = pj.paper_params().replace(platform_com=np.array([0.01, -0.005]))
    mass, com, inertia = 1.7, np.array([0.04, 0.03]), 0.002
    got = pj.with_payload(params, mass, com, inertia)
    points = _particles(3.0, params.platform_com, float(params.platform_inertia)) + _particles(
        mass, com, inertia
    )
    m = sum(p[0] for p in points)
    c = sum(p[0] * p[1] for p in points) / m
    j = sum(p[0] * np.sum((p[1] - c) ** 2) for p in points)
    np.testing.assert_allclose(got.platform_mass, m, rtol=1e-15)
    np.testing.assert_allclose(got.platform_com, c, rtol=1e-14)
    np.testing.assert_allclose(got.platform_inertia, j, rtol=1e-13)
    unchanged = pj.with_payload(params, 0.0)
    for name in ("platform_mass", "platform_com", "platform_inertia"):
        np.testing.assert_allclose(getattr(unchanged, name), getattr(params, name), rtol=1e-15)


def test_with_payload_loads_equal_the_payload_as_an_external_wrench():
    """The payload's weight and inertia, applied at G as an external wrench (``-mp (a_P - g)`` and
    ``-(Jp phi'' + p x mp (a_P - g))``, ``p = R(phi) cp``), give the same loads as the composite."""
    params, motion, wrench = extended_case(2)
    mass, com, inertia = 2.1, np.array([-0.03, 0.05]), 0.003
    phi, w, wd = motion.pose[:, 2], motion.vel[:, 2], motion.acc[:, 2]
    px = np.cos(phi) * com[0] - np.sin(phi) * com[1]
    py = np.sin(phi) * com[0] + np.cos(phi) * com[1]
    fx = mass * (motion.acc[:, 0] - wd * py - w * w * px - params.gravity[0])
    fy = mass * (motion.acc[:, 1] + wd * px - w * w * py - params.gravity[1])
    payload_wrench = -np.stack([fx, fy, inertia * wd + px * fy - py * fx], -1)
    composite = pj.inverse_dynamics(pj.with_payload(params, mass, com, inertia), motion, wrench=wrench)
    separate = pj.inverse_dynamics(params, motion, wrench=wrench + payload_wrench)
    assert np.max(_rel_diff(composite, separate)) < 1e-12


def test_with_payload_on_stacked_designs_and_bad_values():
    params = pj.paper_params()
    stacked = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), params, params.replace(platform_mass=4.0))
    got = pj.with_payload(stacked, jnp.array([1.0, 2.0]), jnp.array([[0.1, 0.0], [0.0, 0.1]]))
    np.testing.assert_allclose(got.platform_mass, [4.0, 6.0])
    np.testing.assert_allclose(got.platform_com, [[0.025, 0.0], [0.0, 0.2 / 6]])
    with pytest.raises(ValueError, match="with_payload: mass"):
        pj.with_payload(params, -1.0)
    with pytest.raises(ValueError, match="with_payload: inertia"):
        pj.with_payload(params, 1.0, inertia=-0.1)
    with pytest.raises(ValueError, match=r"with_payload: com must have shape"):
        pj.with_payload(params, 1.0, com=(0.1, 0.0, 0.0))


# -- working modes: kinematics, flags, figures, maps ------------------------------------------------


@pytest.mark.parametrize("modes", MODES)
def test_forward_kinematics_round_trip_in_every_working_mode(modes):
    rng = np.random.default_rng(sum(m * 3**i for i, m in enumerate(modes)) + 40)
    params = pj.paper_params().replace(working_modes=modes)
    pose = random_motion(rng, 64).pose
    pose = np.asarray(pose)[well_posed(params, pose)][:16]
    assert len(pose) == 16
    legs = pj.inverse_kinematics(params, pose)
    # from a guess near the pose, Newton returns that pose
    guess = pose + rng.normal(0, 1, pose.shape) * np.array([0.002, 0.002, 0.01])
    fk = jax.jit(jax.vmap(lambda lam, x0: pj.forward_kinematics(params, lam, x0)))
    solved, converged = fk(legs.lam, guess)
    assert np.all(np.asarray(converged))
    np.testing.assert_allclose(solved, pose, rtol=0, atol=1e-12)
    # from the default start (the central configuration, turned where that is singular, as for
    # (-1, -1, -1)) it may reach another assembly mode of the same working modes; what it calls
    # converged closes the legs in those modes
    solved, converged = jax.jit(jax.vmap(lambda lam: pj.forward_kinematics(params, lam)))(legs.lam)
    assert np.mean(np.asarray(converged)) > 0.5
    lam = np.asarray(pj.inverse_kinematics(params, solved).lam)[np.asarray(converged)]
    np.testing.assert_allclose(lam, np.asarray(legs.lam)[np.asarray(converged)], rtol=0, atol=1e-12)
    # the mode is what the inverse kinematics used: the sign of u.e, and other slider positions
    _, d = pj.platform_jacobian(params, pose)
    np.testing.assert_array_equal(np.sign(np.asarray(d)), np.broadcast_to(modes, d.shape))
    lam_paper = pj.inverse_kinematics(pj.paper_params(), pose).lam
    flipped = np.asarray(modes) < 0
    assert np.all(np.abs(np.asarray(legs.lam - lam_paper))[:, flipped] > 1e-3)
    np.testing.assert_allclose(
        np.asarray(legs.lam)[:, ~flipped], np.asarray(lam_paper)[:, ~flipped], atol=1e-15
    )


def test_serial_margin_is_the_absolute_value_in_either_mode():
    pose = np.array([[0.01, -0.02, 0.1], [0.0, 0.0, 0.0]])
    plus = pj.diagnostics(pj.paper_params(), pose)
    minus = pj.diagnostics(pj.paper_params().replace(working_modes=(-1, -1, -1)), pose)
    np.testing.assert_allclose(minus.serial_margin, plus.serial_margin, rtol=1e-13)  # the two roots
    assert np.all(np.asarray(minus.serial_margin) > 0)
    assert np.all(np.asarray(minus.flags) & pj.FLAG_SERIAL == 0)  # (the centre is parallel-singular)
    # the flag compares |u.e| with the tolerance: 0.866 at the central pose, in either mode
    for tol, flagged in ((0.5, False), (0.9, True)):
        d = pj.diagnostics(pj.paper_params().replace(working_modes=(-1, 1, -1)), np.zeros(3), serial_tol=tol)
        assert np.all((np.asarray(d.flags) & pj.FLAG_SERIAL > 0) == flagged)


def test_the_figure_draws_the_working_mode():
    """draw_robot closes every leg in the params' mode: the rod ends at the platform vertex, and
    the slider of a leg in mode -1 stands where that root puts it."""
    import matplotlib.pyplot as plt

    params = pj.paper_params().replace(working_modes=(1, -1, 1))
    pose = np.array([0.01, 0.005, 0.1])
    fig, ax = plt.subplots()
    plots.draw_robot(ax, params, pose, labels=False)
    lines = ax.lines[1:7]  # after the base: slider, rod for each leg
    g = kinematics.leg_geometry(params, pose)
    for i in range(3):
        slider, rod = lines[2 * i].get_xydata(), lines[2 * i + 1].get_xydata()
        np.testing.assert_allclose(slider[0], [g.a1x[i], g.a1y[i]], atol=1e-12)
        np.testing.assert_allclose(rod[1], [pose[0] + g.sx[i], pose[1] + g.sy[i]], atol=1e-12)
    plt.close(fig)


def test_load_map_honours_the_working_modes():
    params = pj.paper_params().replace(working_modes=(-1, 1, 1), platform_com=np.array([0.01, 0.0]))
    x, y, phi = np.linspace(-0.02, 0.02, 3), np.linspace(-0.01, 0.01, 2), np.array([0.0, 0.1])
    result = pj.load_map(params, x, y, phi, acc=np.array([0.5, -0.2, 1.0]))
    pose = np.stack(np.meshgrid(x, y, phi, indexing="ij"), -1)
    motion = pj.PlatformMotion(pose, np.zeros_like(pose), np.broadcast_to([0.5, -0.2, 1.0], pose.shape))
    direct = pj.inverse_dynamics(params, motion)
    assert np.all(np.asarray(direct.valid))
    np.testing.assert_allclose(result.loads.actuator, direct.actuator, rtol=1e-12)
    assert not np.allclose(result.loads.actuator, pj.inverse_dynamics(pj.paper_params(), motion).actuator)


def test_vmap_over_stacked_designs_sharing_a_mode():
    params = pj.paper_params().replace(working_modes=(1, -1, 1))
    designs = [params, pj.with_payload(params, 1.0, (0.02, 0.0))]
    stacked = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *designs)
    assert stacked.working_modes == (1, -1, 1)
    motion = pj.PlatformMotion(jnp.array([0.01, 0.0, 0.05]), jnp.array([0.1, 0.0, 0.2]), jnp.ones(3))
    out = jax.vmap(lambda p: pj.inverse_dynamics(p, motion))(stacked)
    for k, p in enumerate(designs):
        np.testing.assert_allclose(
            load_vector(out)[k], load_vector(pj.inverse_dynamics(p, motion)), rtol=1e-13
        )
    with pytest.raises(ValueError):  # designs of different modes do not stack
        jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), params, pj.paper_params())


# -- construction checks -------------------------------------------------------------------------


def test_working_modes_are_checked_and_static():
    p = pj.paper_params()
    assert p.replace(working_modes=[1, -1, 1]).working_modes == (1, -1, 1)
    assert p.replace(working_modes=np.array([-1, 1, 1])).working_modes == (-1, 1, 1)
    for bad in [(1, 0, 1), (1, 1), (True, 1, 1), "abc", (1, 2, -1)]:
        with pytest.raises((ValueError, TypeError), match="working_modes"):
            p.replace(working_modes=bad)
    with pytest.raises(TypeError, match="static"):
        p.replace(working_modes=jnp.array([1, 1, 1]))
    leaves = jax.tree_util.tree_leaves(p.replace(working_modes=(1, -1, 1)))
    assert len(leaves) == len(pj.PARAM_FIELDS)  # not a leaf


def test_platform_com_default_and_shape():
    p = pj.paper_params()
    np.testing.assert_array_equal(p.platform_com, [0.0, 0.0])
    fields = {
        k: np.stack([v, v]) for k, v in p.as_dict().items() if k not in ("platform_com", "working_modes")
    }
    assert pj.RobotParams(**fields).platform_com.shape == (2, 2)  # zeros of the design stack
    with pytest.raises(ValueError, match=r"platform_com: expected shape \(\.\.\., 2\) = \(cx, cy\)"):
        p.replace(platform_com=[0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="platform_com.*finite"):
        p.replace(platform_com=[0.0, np.nan])


def test_a_centre_of_mass_outside_its_body_is_refused_unless_allowed():
    p = pj.paper_params()
    with pytest.raises(ValueError, match=r"rod_com \(leg C\).*outside.*rod_length.*allow_outside_com=True"):
        p.replace(rod_com=[0.1, 0.1, 0.25])
    with pytest.raises(ValueError, match=r"slider_com \(leg A\).*outside"):
        p.replace(slider_com=[-0.01, 0.05, 0.05])
    with pytest.raises(ValueError, match=r"rod_com.*outside"):  # shortening the rod alone
        p.replace(rod_length=0.05)
    q = p.replace(rod_com=[0.1, 0.1, 0.25], allow_outside_com=True)
    assert q.allow_outside_com and q.replace(rod_mass=2.0).allow_outside_com  # kept by replace
    jax.jit(lambda c: p.replace(rod_com=c).rod_com)(jnp.full(3, 0.3))  # tracers are not checked


# -- parameters files ----------------------------------------------------------------------------


def _load(tmp_path, text):
    path = tmp_path / "robot.toml"
    path.write_text(text)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        params = formats.load_params(path)
    notes = [str(w.message) for w in caught if issubclass(w.category, formats.DerivedFieldsNote)]
    return params, notes


def test_params_file_re_derives_the_paper_s_derived_fields(tmp_path):
    params, notes = _load(tmp_path, "rod_length = 0.25\nslider_length = [0.2, 0.18, 0.2]\nrod_mass = 2.0\n")
    np.testing.assert_allclose(params.rod_com, 0.125)
    np.testing.assert_allclose(params.slider_com, [0.1, 0.09, 0.1])
    np.testing.assert_allclose(params.rod_inertia, 2.0 * 0.25**2 / 12)
    np.testing.assert_allclose(params.platform_inertia, pj.paper_params().platform_inertia)  # inputs kept
    assert len(notes) == 1
    assert all(k in notes[0] for k in ("robot.toml", "slider_com", "rod_com", "rod_inertia"))
    assert "platform_inertia" not in notes[0]
    # a field given in the file is used as given, and is not in the note
    params, notes = _load(tmp_path, "rod_length = 0.25\nrod_com = 0.2\nplatform_mass = 4.0\n")
    np.testing.assert_allclose(params.rod_com, 0.2)
    np.testing.assert_allclose(params.rod_inertia, 1.5 * 0.25**2 / 12)
    np.testing.assert_allclose(params.platform_inertia, 4.0 * 0.1**2 / 4)
    assert "rod_com" not in notes[0] and "rod_inertia" in notes[0] and "platform_inertia" in notes[0]
    # nothing derived, no note
    params, notes = _load(tmp_path, "gravity = [0.0, -9.0]\n")
    assert notes == [] and float(params.rod_com[0]) == 0.1


def test_params_file_platform_com_working_modes_and_outside_com(tmp_path):
    params, _ = _load(tmp_path, "platform_com = [0.01, -0.02]\nworking_modes = [1, -1, 1]\n")
    np.testing.assert_allclose(params.platform_com, [0.01, -0.02])
    assert params.working_modes == (1, -1, 1)
    for text, words in [
        ("working_modes = [1, 0, 1]\n", ["working_modes", "1 or -1"]),
        ("working_modes = 1\n", ["working_modes"]),
        ("platform_com = [0.0]\n", ["platform_com", "[cx, cy]"]),
        ("rod_com = 0.3\n", ["rod_com", "outside", "allow_outside_com"]),
        ("allow_outside_com = 1\n", ["allow_outside_com", "true or false"]),
    ]:
        with pytest.raises(formats.ParamsError) as err:
            _load(tmp_path, text)
        assert all(w in str(err.value) for w in words), (text, str(err.value))
    params, _ = _load(tmp_path, "rod_com = 0.3\nallow_outside_com = true\n")
    np.testing.assert_allclose(params.rod_com, 0.3)


# -- the command line ----------------------------------------------------------------------------

FAST = ["--samples", "11", "--figure-format", "none", "--example", "translation"]


def _run(argv, capsys):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_payload_and_wrench(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["simulate", "--payload", "1.5,0.02,-0.01,0.002", "--wrench", "3,-4,0.5", "--out", str(out)]
    code, stdout, stderr = _run(argv + FAST, capsys)
    assert code == 0, stderr
    assert "payload 1.5 kg" in stdout and "wrench" in stdout
    table = np.genfromtxt(out / "translation" / "loads.csv", delimiter=",", names=True)
    params = pj.with_payload(pj.paper_params(), 1.5, (0.02, -0.01), 0.002)
    motion = pj.paper_motion(np.linspace(0, 3, 11), "translation")
    loads = pj.paper_components(params, motion.pose, pj.inverse_dynamics(params, motion, wrench=[3, -4, 0.5]))
    for i, leg in enumerate("ABC"):
        np.testing.assert_allclose(table[f"f10_{leg}"], loads.f10[:, i], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(table[f"f32y_{leg}"], loads.f32y[:, i], rtol=1e-12, atol=1e-12)
    plain = pj.inverse_dynamics(pj.paper_params(), motion)
    assert not np.allclose(table["f10_A"], plain.actuator[:, 0])
    code, _, _ = _run(["simulate", "--payload", "2", "--out", str(tmp_path / "mass")] + FAST, capsys)
    assert code == 0


@pytest.mark.parametrize(
    "option, value",
    [
        ("--payload", "abc"),
        ("--payload", "1,2"),
        ("--payload", "-1"),
        ("--payload", "1,0,0,-0.1"),
        ("--payload", "1,nan,0"),
        ("--wrench", "1,2"),
        ("--wrench", "1,inf,2"),
        ("--wrench", "x,y,z"),
    ],
)
def test_cli_bad_payload_or_wrench_exits_2_with_one_line(tmp_path, capsys, option, value):
    out = tmp_path / "out"
    code, stdout, stderr = _run(["simulate", option, value, "--out", str(out)] + FAST, capsys)
    assert code == 2
    assert len(stderr.strip().splitlines()) == 1 and option in stderr and "Traceback" not in stderr
    assert stdout == "" and not out.exists()


def test_cli_prints_the_derived_fields_note(tmp_path, capsys):
    params_file = tmp_path / "robot.toml"
    params_file.write_text("rod_length = 0.22\n")
    code, _, stderr = _run(
        ["simulate", "--params", str(params_file), "--out", str(tmp_path / "o")] + FAST, capsys
    )
    assert code == 0
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "derived" in lines[0] and "rod_com" in lines[0] and "rod_inertia" in lines[0]
