"""The MuJoCo export (issue 30): ``to_mjcf``, ``mjcf_state`` and ``prr3jax export --mjcf``.

The independent formulation is MuJoCo's own: its mass matrix, bias forces (gravity included) and
constraint Jacobians of the exported model at a state of ``mjcf_state``; the actuator and loop
forces are solved exactly from ``M qacc + bias = B f10 + J^T f`` (not by MuJoCo's soft solver),
with ``B`` found by applying unit controls, and must equal ``inverse_dynamics``' loads on random
designs (working modes -1, payload, ``platform_com``, gravity in any direction). MuJoCo is
imported only here; the tests skip, saying why, where it is not installed.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

import prr3jax as pj
from tests.helpers import random_motion, random_params, well_posed

mujoco = pytest.importorskip(
    "mujoco", reason="MuJoCo is not installed (pip install '.[mujoco]', or the test extra)"
)

REPO = Path(__file__).resolve().parents[2]
N = 12  # poses per design: one shape, so that each working mode compiles once
#: (seed, working modes, payload (mass, com, inertia) or None, platform_com, the rods' centres of
#: mass across the rods or None); two working modes, for the compile time (the model does not
#: depend on them, the state does, leg by leg)
DESIGNS = (
    (30, (1, 1, 1), None, (0.0, 0.0), None),
    (31, (-1, -1, -1), (1.2, (0.015, -0.01), 0.003), (0.01, 0.02), (0.01, -0.015, 0.02)),
    (32, (-1, -1, -1), None, (-0.02, 0.005), None),
    (33, (1, 1, 1), (0.5, (-0.01, 0.02), 0.0), (0.0, -0.01), (-0.02, 0.0, 0.012)),
)


def _design(seed, modes, payload, platform_com, across):
    rng = np.random.default_rng(seed)
    params = random_params(rng).replace(working_modes=modes, platform_com=np.array(platform_com))
    if across is not None:  # rod_com (3, 2): along and across the rod
        params = params.replace(rod_com=np.column_stack([params.rod_com, across]))
    if payload is not None:
        params = pj.with_payload(params, payload[0], payload[1], payload[2])
    kept = []
    while sum(len(m.pose) for m in kept) < N:
        motion = random_motion(rng, 4 * N)
        keep = well_posed(params, motion.pose)
        kept.append(pj.PlatformMotion(*(np.asarray(a)[keep] for a in motion)))
    motion = pj.PlatformMotion(*(np.concatenate(parts)[:N] for parts in zip(*kept, strict=True)))
    motion = motion._replace(acc=motion.acc.copy())
    motion.vel[:2] = 0.0  # two poses standing still: the loads of gravity alone
    motion.acc[:2] = 0.0
    return params, motion


def _model(params, **options):
    model = mujoco.MjModel.from_xml_string(pj.to_mjcf(params, **options))
    return model, mujoco.MjData(model)


def _name(model, kind, i):
    return mujoco.mj_id2name(model, kind, i)


def _solve_loads(model, data, qpos, qvel, qacc):
    """Actuator forces ``f10`` (3,) and connect forces (3, 2) (on the rod at its tip) from
    ``M qacc + bias = B f10 + J^T f``, exactly; and the Jacobian rows along z (all zero)."""
    data.qpos[:], data.qvel[:] = qpos, qvel
    mujoco.mj_forward(model, data)
    rhs = np.zeros(model.nv)
    mujoco.mj_mulM(model, data, rhs, qacc)
    rhs += data.qfrc_bias
    actuation = np.zeros((model.nv, model.nu))
    for k in range(model.nu):  # the actuators' generalised forces per unit control
        data.ctrl[:] = 0.0
        data.ctrl[k] = 1.0
        mujoco.mj_fwdActuation(model, data)
        actuation[:, k] = data.qfrc_actuator
    data.ctrl[:] = 0.0
    jac = np.zeros((data.nefc, model.nv))
    if mujoco.mj_isSparse(model):
        mujoco.mju_sparse2dense(jac, data.efc_J, data.efc_J_rownnz, data.efc_J_rowadr, data.efc_J_colind)
    else:
        jac[:] = np.asarray(data.efc_J).reshape(data.nefc, model.nv)
    rows = {}
    for row in range(data.nefc):
        assert data.efc_type[row] == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        rows.setdefault(int(data.efc_id[row]), []).append(row)
    loops = [_name(model, mujoco.mjtObj.mjOBJ_EQUALITY, e) for e in sorted(rows)]
    assert loops == ["loop_A", "loop_B", "loop_C"]
    planar = [r for e in sorted(rows) for r in rows[e][:2]]  # x and y of each connect
    along_z = jac[[rows[e][2] for e in sorted(rows)]]
    solution = np.linalg.solve(np.column_stack([actuation, jac[planar].T]), rhs)
    return solution[:3], solution[3:].reshape(3, 2), along_z


@pytest.fixture(scope="module")
def cases():
    """Per design: params, motion, the library's loads and state, MuJoCo's solved loads."""
    out = []
    for design in DESIGNS:
        params, motion = _design(*design)
        loads = pj.inverse_dynamics(params, motion)
        state = pj.mjcf_state(params, motion)
        model, data = _model(params)
        solved = [_solve_loads(model, data, *(np.asarray(s[k]) for s in state)) for k in range(N)]
        out.append((params, motion, loads, state, model, data, solved))
    return out


def _relative(a, b):
    return np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(np.asarray(b)))


@pytest.mark.quick
def test_mujoco_loads_equal_inverse_dynamics(cases):
    """Actuator forces and rod-platform forces, MuJoCo's against the paper's virtual work."""
    for params, _, loads, _, _, _, solved in cases:
        assert np.all(np.isfinite(np.asarray(loads.actuator)))
        for k, (f10, connect, along_z) in enumerate(solved):
            assert np.all(along_z == 0.0)  # the model is planar
            assert _relative(f10, loads.actuator[k]) < 1e-12, (params.working_modes, k)
            # the connect force acts on the rod at its tip; rod_platform is the rod's on the platform
            assert _relative(-connect, loads.rod_platform[k]) < 1e-12, (params.working_modes, k)


def test_mjcf_state_joint_order_and_closed_loops(cases):
    for params, motion, _, state, model, data, _ in cases:
        joints = tuple(_name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt))
        assert joints == pj.MJCF_JOINTS
        assert list(model.jnt_qposadr) == list(range(9)) and list(model.jnt_dofadr) == list(range(9))
        actuators = [_name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in range(model.nu)]
        assert actuators == ["f10_A", "f10_B", "f10_C"]
        assert [model.joint(f"slide_{leg}").id for leg in "ABC"] == list(model.actuator_trnid[:, 0])
        legs = pj.inverse_kinematics(params, motion.pose)
        rates = pj.relative_velocities(params, motion.pose, motion.vel)
        for k in range(N):
            qpos, qvel = np.asarray(state.qpos[k]), np.asarray(state.qvel[k])
            np.testing.assert_array_equal(qpos[0:6:2], legs.lam[k])
            np.testing.assert_array_equal(qpos[1:6:2], legs.phi21[k])
            np.testing.assert_array_equal(qvel[0:6:2], rates.v10[k])
            np.testing.assert_array_equal(qpos[6:], motion.pose[k])
            np.testing.assert_array_equal(qvel[6:], motion.vel[k])
            np.testing.assert_array_equal(np.asarray(state.qacc[k])[6:], motion.acc[k])
            data.qpos[:], data.qvel[:] = qpos, qvel
            mujoco.mj_forward(model, data)
            x, y, phi = motion.pose[k]
            gamma = np.asarray(params.platform_angles)
            vertex = np.column_stack([x + params.platform_radius * np.cos(phi + gamma),
                                      y + params.platform_radius * np.sin(phi + gamma)])  # fmt: skip
            for i, leg in enumerate("ABC"):
                tip, vert = data.site(f"tip_{leg}").xpos, data.site(f"vert_{leg}").xpos
                assert np.max(np.abs(tip - vert)) < 1e-12  # the loops close in MuJoCo
                np.testing.assert_allclose(vert[:2], vertex[i], rtol=0, atol=1e-15)
            np.testing.assert_allclose(data.efc_pos, 0.0, atol=1e-12)
            # ... and stay closed: the equality rows' velocity J qvel vanishes
            np.testing.assert_allclose(data.efc_vel, 0.0, atol=1e-12)


def test_model_takes_every_value_exactly():
    """Masses, centres of mass, inertias about z, gravity and the options, bit for bit."""
    params = pj.with_payload(
        random_params(np.random.default_rng(3)).replace(platform_com=np.array([0.01, -0.02])),
        0.7, (0.02, 0.01), 0.001,
    )  # fmt: skip
    model, _ = _model(params, timestep=2e-4, integrator="implicitfast", constraint_timeconst=1e-3)
    for i, leg in enumerate("ABC"):
        slider, rod = model.body(f"slider_{leg}"), model.body(f"rod_{leg}")
        assert slider.mass[0] == params.slider_mass[i] and rod.mass[0] == params.rod_mass[i]
        assert list(slider.ipos) == [params.slider_com[i], 0.0, 0.0]
        assert list(rod.ipos) == [params.rod_com[i], 0.0, 0.0]
        assert rod.inertia[2] == params.rod_inertia[i]
        assert np.all(np.isclose(rod.iquat, [1, 0, 0, 0], rtol=0, atol=1e-15))  # principal axes kept
        assert list(model.site(f"tip_{leg}").pos) == [params.rod_length[i], 0.0, 0.0]
        assert list(rod.pos) == [params.slider_length[i], 0.0, 0.0]
    platform = model.body("platform")
    assert platform.mass[0] == params.platform_mass and platform.inertia[2] == params.platform_inertia
    assert list(platform.ipos[:2]) == list(params.platform_com) and platform.ipos[2] == 0.0
    assert list(model.opt.gravity) == [*params.gravity, 0.0]
    assert model.opt.timestep == 2e-4 and model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert np.all(model.eq_solref[:, 0] == 1e-3) and np.all(model.eq_solimp[:, :2] == 0.9999)
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert mujoco.mj_getTotalmass(model) == pytest.approx(
        float(np.sum(params.slider_mass) + np.sum(params.rod_mass) + params.platform_mass), rel=1e-15
    )


def test_rod_centre_of_mass_off_its_axis_is_written(cases):
    """A ``rod_com`` of shape (3, 2), along and across the rod (to the left of e): the rod's
    centre of mass in MuJoCo is there, in the world too; an offset of 0 across is the (3,) model."""
    params, _, _, state, _, _, _ = cases[0]
    com = np.array([[0.08, 0.01], [0.1, -0.02], [0.12, 0.0]])
    model, data = _model(params.replace(rod_com=com))
    on_axis = params.replace(rod_com=np.column_stack([params.rod_com, np.zeros(3)]))
    assert pj.to_mjcf(on_axis) == pj.to_mjcf(params)
    data.qpos[:] = np.asarray(state.qpos[0])
    mujoco.mj_kinematics(model, data)
    for i, leg in enumerate("ABC"):
        assert list(model.body(f"rod_{leg}").ipos) == [com[i, 0], com[i, 1], 0.0]
        a2 = data.body(f"rod_{leg}").xpos[:2]
        e = (data.site(f"tip_{leg}").xpos[:2] - a2) / params.rod_length[i]
        expected = a2 + com[i, 0] * e + com[i, 1] * np.array([-e[1], e[0]])
        np.testing.assert_allclose(data.body(f"rod_{leg}").xipos[:2], expected, rtol=0, atol=1e-15)


def test_bad_arguments():
    params = pj.paper_params()
    with pytest.raises(ValueError, match="timestep must be finite and > 0"):
        pj.to_mjcf(params, timestep=0.0)
    with pytest.raises(ValueError, match="constraint_timeconst must be finite and > 0"):
        pj.to_mjcf(params, constraint_timeconst=float("nan"))
    with pytest.raises(ValueError, match="integrator must be one of"):
        pj.to_mjcf(params, integrator="rk4")
    stack = jax.tree_util.tree_map(lambda a: np.stack([a, a]), params)
    with pytest.raises(ValueError, match="stack of designs"):
        pj.to_mjcf(stack)
    with pytest.raises(TypeError, match="RobotParams"):
        pj.to_mjcf({"rod_mass": 1.0})


def test_prr3jax_imports_no_mujoco(tmp_path):
    """Neither ``import prr3jax``, nor ``to_mjcf``, nor the command imports MuJoCo."""
    code = (
        "import sys, prr3jax as pj; from prr3jax.cli.main import main; pj.to_mjcf(pj.paper_params()); "
        f"assert main(['export', '--mjcf', {str(tmp_path / 'robot.xml')!r}]) == 0; "
        "assert 'mujoco' not in sys.modules, 'mujoco imported'"
    )
    result = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "robot.xml").read_text() == pj.to_mjcf(pj.paper_params())


def _feedforward_run(params, forces, dt, steps, every, **options):
    """MuJoCo from the rotation example's start under the forces ``forces[k]`` held over step
    ``k``: the platform pose every ``every`` steps and the largest loop opening at any step."""
    model, data = _model(params, timestep=dt, **options)
    start = pj.mjcf_state(params, pj.paper_motion(np.array(0.0), "rotation"))
    data.qpos[:], data.qvel[:] = np.asarray(start.qpos), np.asarray(start.qvel)
    tips = [model.site(f"tip_{leg}").id for leg in "ABC"]
    vertices = [model.site(f"vert_{leg}").id for leg in "ABC"]
    poses, opening = [], 0.0
    for k in range(steps):
        data.ctrl[:] = forces[k]
        mujoco.mj_step(model, data)
        opening = max(opening, np.max(np.abs(data.site_xpos[tips] - data.site_xpos[vertices])))
        if (k + 1) % every == 0:
            poses.append(data.qpos[6:].copy())
    return np.array(poses), opening


def test_feedforward_in_mujoco_follows_the_motion():
    """The library's actuator forces along the rotation example (eq. 3), applied in MuJoCo for
    0.5 s from its start (RK4, the defaults), give back the motion they were computed for; the
    loops' opening grows as the constraint time constant squared (MuJoCo's soft constraints)."""
    params, dt, steps, every = pj.paper_params(), 1e-4, 5000, 500
    midpoints = (np.arange(steps) + 0.5) * dt  # forces held over a step: its midpoint's
    forces = np.asarray(pj.inverse_dynamics(params, pj.paper_motion(midpoints, "rotation")).actuator)
    reference = np.asarray(pj.paper_motion(np.arange(1, steps // every + 1) * every * dt, "rotation").pose)
    scale = np.array([1.0, 1.0, float(params.platform_radius)])  # phi as the vertices' arc, m
    poses, opening = _feedforward_run(params, forces, dt, steps, every)
    assert np.max(np.abs(poses - reference) * scale) < 1e-9  # m; measured 7.6e-11
    assert opening < 1e-10  # m; measured 5.4e-11
    openings = [
        _feedforward_run(params, forces, dt, steps, steps, constraint_timeconst=tc)[1] for tc in (4e-3, 8e-3)
    ]
    assert 3.5 < openings[1] / openings[0] < 4.5  # measured 4.0
