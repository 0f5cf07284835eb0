"""The Pinocchio baseline (benchmarks/pinocchio_baseline.py) against prr3jax: the one check against a
library written elsewhere. Pinocchio (``pin``) is in the ``test`` extra, so these tests run, never skip,
wherever the suite does; a missing install is an import error, not a quiet skip."""

import numpy as np
import pytest

import prr3jax as pj
from benchmarks import pinocchio_baseline as pb
from tests.helpers import load_vector, random_case

pytestmark = pytest.mark.quick


def _params_dict(params: pj.RobotParams) -> dict:
    return {k: np.asarray(v) for k, v in params.as_dict().items()}


def _rel_diff(params, motion, wrench=None) -> float:
    """Largest difference over poses and the 21 loads, relative to the largest load (or 1 N)."""
    mine = pb.loads(_params_dict(params), *motion, wrench)
    ref = load_vector(pj.inverse_dynamics(params, motion, wrench=wrench))
    got = load_vector(pj.JointLoads(**mine, flags=None))
    return float(np.max(np.abs(got - ref) / np.maximum(np.max(np.abs(ref), axis=-1, keepdims=True), 1.0)))


@pytest.mark.parametrize("example", ["rotation", "translation"])
def test_paper_examples(example):
    motion = pj.paper_motion(np.linspace(0.0, 3.0, 7), example)
    assert _rel_diff(pj.paper_params(), motion) < 1e-12


@pytest.mark.parametrize("seed", range(3))
def test_random_design_with_wrench(seed):
    params, motion, wrench = random_case(seed, n=32)
    assert _rel_diff(params, motion, wrench) < 1e-12


def test_joint_motion_is_prr3jax_kinematics():
    """q, v, a from Pinocchio's Jacobians are prr3jax's eqs. (5), (6) and (9)."""
    params, motion, _ = random_case(3, n=32)
    robot = pb.build_model(_params_dict(params))
    data = robot.model.createData()
    for pose, vel, acc in zip(*motion, strict=True):
        q, v, a, _ = pb.joint_motion(robot, data, pose, vel, acc)
        ik = pj.inverse_kinematics(params, pose)
        rates = pj.relative_velocities(params, pose, vel)
        accs = pj.relative_accelerations(params, pose, vel, acc)
        for got, want in ((q, ik[:3]), (v, rates), (a, accs)):
            want = np.concatenate([want[0], want[1], want[2][:1]])  # lam or rate of each, phi32_A
            np.testing.assert_allclose(got[robot.coords], want, rtol=0, atol=1e-12)
