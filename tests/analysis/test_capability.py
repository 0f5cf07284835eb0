"""Capability measures (issue 18): payload capacity and acceleration capability in closed form.

The references are independent of the closed forms: bisection on the payload mass with
:func:`prr3jax.inverse_dynamics` of :func:`prr3jax.with_payload` (only here, never in the library),
and a dense scan of acceleration directions with :func:`prr3jax.inverse_dynamics`.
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

import prr3jax as pj
from prr3jax.cli.main import main

PARAMS = pj.paper_params()
# valid poses of the paper's robot, then two out of reach
POSES = np.array(
    [
        [0.0, 0.0, 0.0],
        [-0.03, 0.02, 0.2],
        [0.04, -0.05, -0.1],
        [-0.06, -0.06, 0.05],
        [0.02, 0.08, 0.0],
        [0.08, -0.07, 0.15],
        [0.3, 0.3, 0.0],
        [0.0, -0.25, 0.0],
    ]
)
VALID = np.arange(6)
VEL, ACC, WRENCH = np.array([0.1, -0.2, 0.5]), np.array([1.5, -2.0, 4.0]), np.array([3.0, -1.0, 0.2])
ZERO3 = np.zeros(3)
# the grid of the map tests and of the command (tolerances as the command's --margin 0.05)
X, Y, PHI = np.linspace(-0.16, 0.16, 9), np.linspace(-0.09, 0.17, 7), np.radians([0.0, 10.0])
MARGIN = dict(serial_tol=0.05, parallel_tol=0.05)
LIMIT = 100.0


def capacity(params, pose, vel, acc, wrench, com, inertia, limit, joint_limit=None):
    """Every call with the same argument shapes and options, so one compiled program serves."""
    return pj.payload_capacity(
        params,
        pose,
        force_limit=jnp.broadcast_to(jnp.asarray(limit, float), (3,)),
        payload_com=np.asarray(com, float),
        payload_inertia=inertia,
        vel=vel,
        acc=acc,
        wrench=wrench,
        joint_force_limit=joint_limit,
        **MARGIN,
    )


@jax.jit
def _within(params, pose, vel, acc, wrench, com, inertia, mass, limit, joint_limit):
    """Every limit holds with ``mass`` (per pose) on the platform: ``inverse_dynamics`` itself."""

    def one(q, m):
        p = pj.with_payload(params, m, com, inertia)
        loads = pj.inverse_dynamics(p, pj.PlatformMotion(q, vel, acc), wrench=wrench)
        ok = jnp.all(jnp.abs(loads.actuator) <= limit)
        joints = jnp.concatenate([loads.slider_rod, loads.rod_platform], 0)  # (6, 2)
        return ok & jnp.all(jnp.linalg.norm(joints, axis=-1) <= joint_limit)

    return jax.vmap(one)(pose, mass)


def within(vel, acc, wrench, com, inertia, mass, limit, joint_limit=np.inf):
    args = (PARAMS, POSES[VALID], vel, acc, wrench, np.asarray(com, float), float(inertia))
    return np.asarray(_within(*args, np.asarray(mass, float), np.broadcast_to(limit, 3), joint_limit))


def bisection(vel, acc, wrench, com, inertia, limit, joint_limit=np.inf, hi=1e3, steps=64):
    """The largest mass with every limit held at the valid poses, by bisection on [0, hi] (the
    feasible set is an interval that contains 0 where the robot without payload is within the
    limits)."""
    lo = np.zeros(len(VALID))
    up = np.full(len(VALID), hi)
    args = (vel, acc, wrench, com, inertia)
    assert np.all(within(*args, lo, limit, joint_limit)) and not np.any(within(*args, up, limit, joint_limit))
    for _ in range(steps):
        mid = 0.5 * (lo + up)
        ok = within(*args, mid, limit, joint_limit)
        lo, up = np.where(ok, mid, lo), np.where(ok, up, mid)
    return 0.5 * (lo + up)


CASES = {
    # static, payload at G
    "static": (ZERO3, ZERO3, ZERO3, (0.0, 0.0), 0.0, LIMIT),
    # moving, payload off G with its own inertia, an external wrench, a limit per leg
    "dynamic": (VEL, ACC, WRENCH, (0.03, -0.02), 0.004, np.array([90.0, 120.0, 80.0])),
}


@pytest.mark.parametrize("case", CASES)
def test_capacity_in_closed_form_equals_bisection_on_inverse_dynamics(case):
    vel, acc, wrench, com, inertia, limit = CASES[case]
    got = capacity(PARAMS, POSES, vel, acc, wrench, com, inertia, limit)
    payload = np.asarray(got.payload)[VALID]
    assert np.all(np.asarray(got.feasible)[VALID]) and np.all(np.asarray(got.flags)[VALID] == 0)
    np.testing.assert_allclose(payload, bisection(vel, acc, wrench, com, inertia, limit), rtol=1e-9)
    # the binding limit is the one at its bound with that payload
    for k in VALID:
        p = pj.with_payload(PARAMS, payload[k], com, inertia)
        f = pj.inverse_dynamics(p, pj.PlatformMotion(POSES[k], vel, acc), wrench=wrench).actuator
        leg = int(got.binding[k])
        assert 0 <= leg < 3
        np.testing.assert_allclose(abs(float(f[leg])), np.broadcast_to(limit, 3)[leg], rtol=1e-9)


def test_joint_force_limit_equals_bisection_and_binds_on_a_joint():
    joint = 60.0
    got = capacity(PARAMS, POSES, ZERO3, ZERO3, ZERO3, (0.0, 0.0), 0.0, LIMIT, joint)
    want = bisection(ZERO3, ZERO3, ZERO3, (0.0, 0.0), 0.0, LIMIT, joint)
    np.testing.assert_allclose(np.asarray(got.payload)[VALID], want, rtol=1e-9)
    binding = np.asarray(got.binding)[VALID]
    assert np.any(binding >= 3), "the joint limit binds somewhere (else this case tests nothing)"
    assert {pj.CAPACITY_LIMITS[b].split()[0] for b in binding[binding >= 3]} <= {"slider_rod", "rod_platform"}
    loose = capacity(PARAMS, POSES, ZERO3, ZERO3, ZERO3, (0.0, 0.0), 0.0, LIMIT, 1e6)
    plain = capacity(PARAMS, POSES, ZERO3, ZERO3, ZERO3, (0.0, 0.0), 0.0, LIMIT)
    np.testing.assert_allclose(np.asarray(loose.payload), np.asarray(plain.payload), rtol=1e-12)


def test_zero_where_even_no_payload_is_within_the_limit_and_nan_outside_the_workspace():
    # leg A carries 44.6 N at the centre without payload (docs/conventions.md, reference values)
    got = capacity(PARAMS, POSES, ZERO3, ZERO3, ZERO3, (0.0, 0.0), 0.0, 30.0)
    payload, feasible = np.asarray(got.payload), np.asarray(got.feasible)
    assert payload[0] == 0.0 and not feasible[0] and int(got.binding[0]) == 0
    assert not within(ZERO3, ZERO3, ZERO3, (0.0, 0.0), 0.0, np.zeros(len(VALID)), 30.0)[0]
    # out of reach: NaN, flagged, no binding limit
    assert np.all(np.isnan(payload[6:])) and np.all(np.asarray(got.binding)[6:] == -1)
    assert np.all(np.asarray(got.flags)[6:].any(-1)) and not np.any(feasible[6:])
    assert np.all(payload[:6][~feasible[:6]] == 0.0)


def test_jit_and_vmap_equal_the_eager_call():
    args = (VEL, ACC, WRENCH, (0.03, -0.02), 0.004, LIMIT)
    eager = capacity(PARAMS, POSES, *args)
    batched = jax.jit(jax.vmap(lambda q: capacity(PARAMS, q, *args)))(POSES)
    for name, u, v in zip(eager._fields, eager, batched, strict=True):
        np.testing.assert_allclose(np.asarray(u), np.asarray(v), rtol=1e-13, err_msg=name)


@pytest.fixture(scope="module")
def cap_map():
    return pj.capacity_map(PARAMS, X, Y, PHI, force_limit=LIMIT, progress=False, **MARGIN)


GRID_POINTS = [(4, 3, 0), (4, 3, 1), (2, 1, 0), (6, 5, 1), (3, 0, 0), (0, 0, 0), (8, 6, 1), (5, 6, 0)]


def grid_poses():
    return np.array([[X[i], Y[j], PHI[k]] for i, j, k in GRID_POINTS])


def test_capacity_map_equals_the_per_pose_function(cap_map):
    m = cap_map
    assert m.payload.shape == (X.size, Y.size, PHI.size)
    want = capacity(PARAMS, grid_poses(), ZERO3, ZERO3, ZERO3, (0.0, 0.0), 0.0, LIMIT)
    at = tuple(np.array(GRID_POINTS).T)
    for name in ("payload", "binding", "feasible"):
        got = np.asarray(getattr(m, name))[at]
        np.testing.assert_allclose(got, np.asarray(getattr(want, name)), rtol=1e-13, err_msg=name)
    valid = np.all(np.asarray(m.diagnostics.flags) == 0, -1)
    assert valid.any() and (~valid).any() and np.isfinite(np.asarray(want.payload)).sum() >= 4
    np.testing.assert_array_equal(np.isnan(np.asarray(m.payload)), ~valid)
    assert np.any(np.asarray(m.payload)[valid] > 0)
    ref = np.where(valid, np.asarray(m.payload), np.inf).min(-1)
    every = np.where(valid.all(-1), ref, np.nan)  # a flagged orientation: not capable there
    np.testing.assert_array_equal(np.asarray(m.over_orientations()), every)
    partial = np.asarray(m.over_orientations(every=False))
    np.testing.assert_array_equal(partial, np.where(np.isinf(ref), np.nan, ref))
    assert np.sum(np.isfinite(partial)) > np.sum(np.isfinite(every))  # the two differ on this grid
    with pytest.raises(ValueError, match="force_limit"):
        pj.capacity_map(PARAMS, X, Y, PHI, force_limit=-1.0)
    with pytest.raises(ValueError, match="force_limit"):
        pj.capacity_map(PARAMS, X, Y, PHI, force_limit=np.nan)


# -- acceleration capability --------------------------------------------------------------------


def _sphere(n):
    """``n`` unit vectors spread over the sphere (Fibonacci lattice)."""
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    t = np.pi * (1 + 5**0.5) * k
    r = np.sqrt(1 - z * z)
    return np.stack([r * np.cos(t), r * np.sin(t), z], -1)


@jax.jit
def ray_lengths(params, pose, vel, directions, limit, length):
    """The largest ``t`` with ``|f(t d)| <= limit`` along each direction ``d`` of the scaled
    acceleration space, from ``inverse_dynamics`` at ``t = 0`` and ``t = 1`` (``f`` is affine)."""

    def force(s):
        acc = s * jnp.array([1.0, 1.0, 1.0 / length])
        return pj.inverse_dynamics(params, pj.PlatformMotion(pose, vel, acc)).actuator

    f0 = force(jnp.zeros(3))
    slope = jax.vmap(force)(directions) - f0
    ends = jnp.where(slope > 0, (limit - f0) / slope, jnp.where(slope < 0, (-limit - f0) / slope, jnp.inf))
    return jnp.min(ends, -1)


PAYLOAD = dict(payload_mass=1.5, payload_com=(0.02, 0.01), payload_inertia=0.002)


def acceleration(params, pose, limit, vel=VEL, payload=PAYLOAD):
    """Every call with the same argument shapes and options, so one compiled program serves."""
    return pj.acceleration_capability(
        params,
        pose,
        force_limit=limit,
        vel=vel,
        **{k: np.asarray(v, float) for k, v in payload.items()},
        **MARGIN,
    )


def test_acceleration_capability_equals_a_direction_scan():
    cap = acceleration(PARAMS, POSES, LIMIT)
    params = pj.with_payload(
        PARAMS, PAYLOAD["payload_mass"], PAYLOAD["payload_com"], PAYLOAD["payload_inertia"]
    )
    r = float(PARAMS.platform_radius)
    sphere = _sphere(20_000)
    angle = np.linspace(0, 2 * np.pi, 2001)[:-1]
    plane = np.stack([np.cos(angle), np.sin(angle), 0 * angle], -1)
    spin = np.array([[0, 0, 1.0], [0, 0, -1.0]])
    for k in (0, 1, 3, 5):
        found = np.stack([cap.worst_direction[k], cap.best_direction[k]])
        dirs = np.concatenate([sphere, plane, spin, found])  # one scan, one compiled program
        t = np.asarray(ray_lengths(params, POSES[k], VEL, dirs, LIMIT, r))
        t_sphere, t_plane, t_spin, t_found = np.split(t, np.cumsum([len(sphere), len(plane), len(spin)]))
        iso, best = float(cap.isotropic[k]), float(cap.best[k])
        assert 0 < iso < best
        # every direction reaches at least the isotropic radius, and the scan comes close to it
        assert iso * (1 - 1e-9) <= t_sphere.min() <= iso * (1 + 1e-3)
        assert best * (1 - 3e-2) <= t_sphere.max() <= best * (1 + 1e-9)
        np.testing.assert_allclose(t_found, [iso, best], rtol=1e-9)  # exactly at the directions returned
        trans = float(cap.translational[k])
        assert trans * (1 - 1e-9) <= t_plane.min() <= trans * (1 + 1e-5)
        np.testing.assert_allclose(t_spin.min() / r, float(cap.angular[k]), rtol=1e-9)


def test_acceleration_capability_zero_where_the_pose_cannot_be_held_and_nan_outside():
    weak = acceleration(PARAMS, POSES, 30.0)
    assert float(weak.isotropic[0]) == 0.0 and not bool(weak.feasible[0])
    assert np.all(np.isnan(np.asarray(weak.isotropic)[6:])) and np.all(np.asarray(weak.binding)[6:] == -1)


def test_gradients_equal_finite_differences():
    """Where the binding limit does not switch, the payload capacity and the acceleration
    capability are smooth in every field of the parameters and in the limits (one program for
    both). Forward mode: its compile takes half the time of reverse mode's here, and JAX's reverse
    mode is the transpose of the same linear map, so it holds no further check of this code."""

    def measures(params, limit):
        payload = capacity(params, POSES, VEL, ACC, WRENCH, (0.03, -0.02), 0.004, limit).payload[1]
        return jnp.stack([payload, acceleration(params, POSES, limit).isotropic[1]])

    limit = jnp.full(3, LIMIT)
    check_grads(jax.jit(measures), (PARAMS, limit), order=1, modes=("fwd",), eps=1e-6, atol=1e-7, rtol=1e-6)
    more, base = np.asarray(measures(PARAMS, limit + 1.0)), np.asarray(measures(PARAMS, limit))
    assert np.all(more > base) and np.all(base > 0)  # a larger limit carries and accelerates more


@pytest.fixture(scope="module")
def acc_map():
    return pj.acceleration_map(PARAMS, X, Y, PHI, force_limit=LIMIT, progress=False, **MARGIN)


def test_acceleration_map_equals_the_per_pose_function(acc_map):
    want = acceleration(
        PARAMS, grid_poses(), LIMIT, vel=ZERO3, payload={k: 0 * np.asarray(v) for k, v in PAYLOAD.items()}
    )
    at = tuple(np.array(GRID_POINTS).T)
    for name in ("isotropic", "best", "translational", "angular", "binding", "feasible"):
        got = np.asarray(getattr(acc_map, name))[at]
        np.testing.assert_allclose(got, np.asarray(getattr(want, name)), rtol=1e-12, err_msg=name)
    assert np.any(np.asarray(acc_map.isotropic) > 0)


# -- the command --------------------------------------------------------------------------------


def run_cli(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


GRID = ["--extent", "-0.16", "0.16", "-0.09", "0.17", "--grid", "9", "7", "--phi", "0", "10", "--dpi", "30"]


def test_cli_force_limit_adds_the_capability_maps(tmp_path, cap_map, acc_map):
    out = tmp_path / "maps"
    code, stdout, stderr = run_cli(["loadmap", *GRID, "--force-limit", "100", "--out", str(out)])
    assert code == 0, stderr
    names = sorted(p.name for p in out.iterdir())
    assert "capacity.png" in names and "acceleration_capability.png" in names
    data = np.load(out / "loadmap.npz")
    np.testing.assert_allclose(data["capacity"], np.asarray(cap_map.payload), rtol=1e-15)
    np.testing.assert_array_equal(data["capacity_binding"], np.asarray(cap_map.binding))
    np.testing.assert_allclose(data["capacity_over_phi"], np.asarray(cap_map.over_orientations()), rtol=1e-15)
    np.testing.assert_allclose(data["acc_capability"], np.asarray(acc_map.isotropic), rtol=1e-15)
    run = json.loads((out / "run.json").read_text())
    text = json.dumps(run)
    assert '"capacity": "kg"' in text and '"acc_capability": "m/s^2"' in text
    assert "min payload capacity" in stdout


@pytest.mark.parametrize(
    ("argv", "name"),
    [
        (["--force-limit", "-5"], "--force-limit"),
        (["--force-limit", "nan"], "--force-limit"),
        (["--force-limit", "heavy"], "--force-limit"),
        (["--force-limit", "1,2"], "--force-limit"),
        (["--force-limit", "100", "--payload-com", "0.1"], "--payload-com"),
        (["--force-limit", "100", "--joint-force-limit", "0"], "--joint-force-limit"),
        (["--force-limit", "100", "--payload-mass", "-1"], "--payload-mass"),
        (["--payload-com", "0,0"], "--payload-com"),
    ],
)
def test_cli_bad_capability_values_exit_2_in_one_line(tmp_path, argv, name):
    out = tmp_path / "maps"
    code, _, stderr = run_cli(["loadmap", "--grid", "5", "5", "--out", str(out), *argv])
    assert code == 2 and name in stderr and "Traceback" not in stderr
    assert len(stderr.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []
