"""Newton-Euler per body on a geometry of the test's own (issue 34, item 5).

Every point comes from the tables of docs/conventions.md (Frames, Working mode) and the pose alone:
A0_i, u_i, the vertex A3_i, lambda_i from the working-mode root of eq. (5), A1_i = A0_i + lambda_i u_i,
A2_i = A1_i + l1_i u_i, the rod direction e_i = (A3_i - A2_i) / l2_i and the three centres of mass
(the rod's at A2_i + c2_i e_i + d2_i e_i⊥, e_i⊥ = e_i turned by +90°, when ``rod_com`` is (3, 2)).
Nothing is taken from prr3jax's kinematics, so a mistake in the geometry that the library's two
methods, its energies and its Jacobians share cannot pass here (a vertex angle off by 1e-3 rad
there leaves virtual work against Newton-Euler and the power balance at 1e-15, and gives 1e-4
here). The accelerations are the second time derivatives of these points along the motion
(``jax.jvp`` twice). The 21 loads of ``inverse_dynamics``, by either method, with the weights and
the external wrench, must then balance mass times acceleration of each body's centre of mass and,
about it, inertia times angular acceleration: two force rows and one moment row for each slider
(which does not turn), rod and the platform, 21 equations in all.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import prr3jax as pj
from tests.helpers import load_vector, random_case

N = 32  # one shape for every case: the residual program compiles once


def _unit(angle):
    return jnp.stack([jnp.cos(angle), jnp.sin(angle)])


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _positions(p: pj.RobotParams, pose):
    """``(legs (3, 5, 2): A1, A2, A3, slider and rod centres of mass; rod angles (3,); platform
    centre of mass (2,))`` of one pose, from docs/conventions.md's Frames table."""
    g = pose[:2]
    legs, angles = [], []
    for i in range(3):
        u = _unit(p.guide_angles[i])
        a0 = p.base_radius * _unit(p.base_angles[i])
        a3 = g + p.platform_radius * _unit(pose[2] + p.platform_angles[i])
        d = a3 - a0
        du = d @ u
        reach = du - p.working_modes[i] * jnp.sqrt(du**2 - d @ d + p.rod_length[i] ** 2)  # l1 + lambda
        a1 = a0 + (reach - p.slider_length[i]) * u
        a2 = a1 + p.slider_length[i] * u
        e = (a3 - a2) / p.rod_length[i]
        c2, d2 = (p.rod_com[i, 0], p.rod_com[i, 1]) if jnp.ndim(p.rod_com) == 2 else (p.rod_com[i], 0.0)
        rod_com = a2 + c2 * e + d2 * jnp.stack([-e[1], e[0]])
        legs.append(jnp.stack([a1, a2, a3, a1 + p.slider_com[i] * u, rod_com]))
        angles.append(jnp.arctan2(e[1], e[0]))
    c, s = jnp.cos(pose[2]), jnp.sin(pose[2])
    pc = p.platform_com
    com = g + jnp.stack([c * pc[0] - s * pc[1], s * pc[0] + c * pc[1]])
    return jnp.stack(legs), jnp.stack(angles), com


def _residuals_one(p: pj.RobotParams, pose, vel, acc, wrench, loads):
    """The 21 Newton-Euler residuals of one pose (N, N m)."""

    def along(t):  # the points along pose(t) = pose + vel t + acc t^2 / 2, at t = 0
        return _positions(p, pose + vel * t + 0.5 * acc * t * t)

    def rate(t):
        return jax.jvp(along, (t,), (jnp.ones_like(t),))

    (x, _), (_, a) = jax.jvp(rate, (jnp.zeros(()),), (jnp.ones(()),))
    (pts, _, com), (acc_pts, acc_angles, acc_com) = x, a
    g, force_w = p.gravity, wrench[:2]
    rows = []
    on_platform = force_w + p.platform_mass * g  # and the rods' forces, added below
    moment_platform = wrench[2] + _cross(pose[:2] - com, force_w)  # about the centre of mass
    for i in range(3):
        a1, a2, a3, c1, c2 = pts[i]
        u = _unit(p.guide_angles[i])
        n = jnp.stack([-u[1], u[0]])
        guide = loads.actuator[i] * u + loads.guide_normal[i] * n  # on the slider at A1
        f21, f32 = loads.slider_rod[i], loads.rod_platform[i]  # slider on rod at A2, rod on platform at A3
        m1, m2 = p.slider_mass[i], p.rod_mass[i]
        rows.append(m1 * acc_pts[i, 3] - (guide + m1 * g - f21))
        rows.append(jnp.stack([loads.guide_moment[i] + _cross(a1 - c1, guide) - _cross(a2 - c1, f21)]))
        rows.append(m2 * acc_pts[i, 4] - (f21 + m2 * g - f32))
        moment = _cross(a2 - c2, f21) - _cross(a3 - c2, f32)
        rows.append(jnp.stack([p.rod_inertia[i] * acc_angles[i] - moment]))
        on_platform = on_platform + f32
        moment_platform = moment_platform + _cross(a3 - com, f32)
    rows.append(p.platform_mass * acc_com - on_platform)
    rows.append(jnp.stack([p.platform_inertia * acc[2] - moment_platform]))
    return jnp.concatenate(rows)


@jax.jit
def _residuals(params, motion, wrench, loads):
    one = lambda *a: _residuals_one(params, *a)  # noqa: E731
    return jax.vmap(one)(*motion, wrench, loads)


def _cases():
    """The paper's robot on its rotation example, and two random designs (random gravity, an
    off-centre platform centre of mass, the rods' centres of mass off their axes) with random
    motions and wrenches."""
    yield "paper", pj.paper_params(), pj.paper_motion(np.linspace(0.0, 3.0, N), "rotation"), np.zeros((N, 3))
    for seed in (0, 1):
        params, motion, wrench = random_case(seed, N)
        rng = np.random.default_rng(seed)
        com = rng.uniform(-0.02, 0.02, 2)
        rod_com = np.column_stack([params.rod_com, rng.uniform(-0.04, 0.04, 3)])
        yield f"random {seed}", params.replace(platform_com=com, rod_com=rod_com), motion, wrench


@pytest.mark.quick
@pytest.mark.parametrize("method", pj.METHODS)
def test_loads_balance_every_body_on_the_tests_own_geometry(method):
    for name, params, motion, wrench in _cases():
        loads = pj.inverse_dynamics(params, motion, wrench=wrench, method=method)
        assert np.all(np.asarray(loads.valid)), name
        scale = np.max(np.abs(load_vector(loads)))
        res = np.asarray(_residuals(params, motion, jnp.asarray(wrench), loads))
        assert res.shape == (N, 21)
        assert np.max(np.abs(res)) < 1e-12 * scale, (name, np.max(np.abs(res)) / scale)
