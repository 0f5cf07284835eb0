"""The same closed-chain inverse dynamics in Pinocchio, one pose at a time.

The robot is a kinematic tree embedded in 3D, moving in the plane z = 0: each leg i is a
prismatic joint along u_i placed at A0_i (its frame origin is A1_i, axes parallel to the base)
carrying the slider, then a revolute joint about z at A2_i (frame x axis along the rod, angle
theta_i = alpha_i + pi/6 + phi21_i) carrying the rod; the platform hangs from leg A's rod tip
A3_A by a revolute joint about z (frame origin A3_A, x axis at angle phi). Legs B and C close the
loop at A3_B, A3_C by planar point constraints (x, y rows). The joint coordinates are lam_i,
phi21_i and phi32_A.

Per pose, written independently of prr3jax: q from the closed-form inverse kinematics of docs/conventions.md
(Working mode); v and a from Pinocchio's Jacobians and drift accelerations (platform twist at G given,
closure points moving together); then ``rnea(q, v, a) = S^T f_act + J_c^T lambda`` (7 equations,
3 actuator forces and 4 closure force components), and a second ``rnea`` with the closure forces
applied as external forces, whose ``data.f`` gives every internal joint wrench.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pinocchio as pin

LOCAL_WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
PLANAR = [0, 1, 5]  # rows x, y (linear) and z (angular) of a spatial vector


class Robot(NamedTuple):
    """A Pinocchio model of the robot, its parameters and the ids :func:`loads_one_pose` needs."""

    model: pin.Model
    params: dict
    coords: np.ndarray  # (7,) index in q of lam_A..C, phi21_A..C, phi32_A
    actuated: np.ndarray  # (7, 3) S^T: where each actuator force enters the generalised forces
    slider: tuple[int, int, int]  # joint ids of the prismatic joints (legs A, B, C)
    rod: tuple[int, int, int]  # joint ids of the rod revolutes
    platform: int  # joint id of the platform revolute (on rod A)
    centre: int  # frame id: platform centre of mass G
    rod_tip: tuple[int, int]  # frame ids: A3 on rods B, C
    vertex: tuple[int, int]  # frame ids: A3_B, A3_C on the platform


def _xy(x, y) -> np.ndarray:
    return np.array([x, y, 0.0])


def _se3(angle, origin) -> pin.SE3:
    """Frame turned by ``angle`` about z, at ``origin``."""
    return pin.SE3(pin.utils.rotate("z", angle), origin)


def _body(model, parent, joint, placement, inertia, name) -> int:
    """Add ``joint`` at ``placement`` in the parent joint's frame, carrying a body of ``inertia``."""
    j = model.addJoint(parent, joint, placement, name)
    model.appendBodyToJoint(j, inertia, pin.SE3.Identity())
    return j


def _point(model, joint, point, name) -> int:
    return model.addFrame(pin.Frame(name, joint, _se3(0.0, point), pin.FrameType.OP_FRAME))


def build_model(p: dict) -> Robot:
    """The tree of the module docstring from ``RobotParams.as_dict()`` values (NumPy arrays)."""
    model = pin.Model()
    model.gravity = pin.Motion(_xy(*p["gravity"]), np.zeros(3))
    r = float(p["platform_radius"])
    corner = [r * _xy(math.cos(g), math.sin(g)) for g in p["platform_angles"]]  # sigma_i at phi = 0
    slider, rod, tip = [], [], []
    for i, name in enumerate("ABC"):
        alpha, psi = float(p["guide_angles"][i]), float(p["base_angles"][i])
        u = _xy(math.cos(alpha), math.sin(alpha))
        a0 = float(p["base_radius"]) * _xy(math.cos(psi), math.sin(psi))
        # the slider does not rotate: its rotational inertia plays no part
        inertia = pin.Inertia(float(p["slider_mass"][i]), p["slider_com"][i] * u, np.zeros((3, 3)))
        prismatic = pin.JointModelPrismaticUnaligned(u)
        slider.append(_body(model, 0, prismatic, _se3(0.0, a0), inertia, f"slider_{name}"))
        # rod: frame x axis along e; a thin rod, J2 about its centre of mass
        j2 = np.diag([0.0, 1.0, 1.0]) * p["rod_inertia"][i]
        inertia = pin.Inertia(float(p["rod_mass"][i]), _xy(p["rod_com"][i], 0.0), j2)
        at_a2 = _se3(alpha + math.pi / 6, p["slider_length"][i] * u)
        rod.append(_body(model, slider[i], pin.JointModelRZ(), at_a2, inertia, f"rod_{name}"))
        tip.append(_point(model, rod[i], _xy(p["rod_length"][i], 0.0), f"tip_{name}"))
    # platform frame: origin A3_A, x axis at angle phi (rod A's is at alpha_A + pi/6 + phi21_A)
    plate = np.diag([0.5, 0.5, 1.0]) * p["platform_inertia"]  # a plate in the x-y plane, J3 about G
    inertia = pin.Inertia(float(p["platform_mass"]), -corner[0], plate)
    at_a3 = _se3(-float(p["guide_angles"][0]) - math.pi / 6, _xy(p["rod_length"][0], 0.0))
    j3 = _body(model, rod[0], pin.JointModelRZ(), at_a3, inertia, "platform")
    centre = _point(model, j3, -corner[0], "G")
    vertex = tuple(_point(model, j3, corner[i] - corner[0], f"vertex_{n}") for i, n in ((1, "B"), (2, "C")))
    coords = np.array([model.joints[j].idx_q for j in (*slider, *rod, j3)])  # nq = nv = 1 each
    actuated = np.zeros((model.nv, 3))
    actuated[coords[:3], range(3)] = 1.0
    return Robot(model, p, coords, actuated, tuple(slider), tuple(rod), j3, centre, tuple(tip[1:]), vertex)


def joint_positions(p: dict, pose) -> np.ndarray:
    """``(lam_A..C, phi21_A..C, phi32_A)`` for a platform pose (docs/conventions.md, Working mode);
    NaN out of reach."""
    x, y, phi = pose
    lam, phi21 = np.empty(3), np.empty(3)
    for i in range(3):
        alpha, psi = p["guide_angles"][i], p["base_angles"][i]
        u = np.array([math.cos(alpha), math.sin(alpha)])
        a0 = p["base_radius"] * np.array([math.cos(psi), math.sin(psi)])
        g = phi + p["platform_angles"][i]
        d = np.array([x, y]) + p["platform_radius"] * np.array([math.cos(g), math.sin(g)]) - a0
        du, l2 = d @ u, p["rod_length"][i]
        s = du - np.sqrt(du * du - d @ d + l2 * l2)  # l1 + lam
        e = d - s * u
        lam[i] = s - p["slider_length"][i]
        phi21[i] = math.atan2(u[0] * e[1] - u[1] * e[0], u @ e) - math.pi / 6
    return np.concatenate([lam, phi21, [phi - phi21[0]]])


def _force_at(data: pin.Data, joint: int, force, point, moment=0.0) -> pin.Force:
    """A world force ``(x, y)`` at the world ``point`` plus a moment about z, as a wrench in the
    frame of ``joint`` about its origin."""
    moment += point[0] * force[1] - point[1] * force[0]
    return data.oMi[joint].actInv(pin.Force(_xy(*force), np.array([0.0, 0.0, moment])))


def joint_motion(robot: Robot, data: pin.Data, pose, vel, acc):
    """``(q, v, a, J_c)`` of the tree for a platform motion; ``J_c`` (4, 7): the x, y rows of the
    velocity of each platform vertex A3_B, A3_C relative to its rod tip.

    ``v`` and ``a`` solve ``K v = (vel, 0)`` and ``K a + drift = (acc, 0)``, with ``K`` the planar
    rows of the platform Jacobian at G on top of ``J_c``.
    """
    model = robot.model
    q = np.empty(model.nq)
    q[robot.coords] = joint_positions(robot.params, pose)
    pin.computeJointJacobians(model, data, q)

    def jac(frame):
        return pin.getFrameJacobian(model, data, frame, LOCAL_WORLD)

    closure = np.vstack([(jac(pv) - jac(rt))[:2] for pv, rt in zip(robot.vertex, robot.rod_tip, strict=True)])
    k = np.vstack([jac(robot.centre)[PLANAR], closure])
    v = np.linalg.solve(k, np.concatenate([vel, np.zeros(4)]))
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))

    def drift(frame):
        return pin.getFrameClassicalAcceleration(model, data, frame, LOCAL_WORLD).vector

    rhs = [np.asarray(acc) - drift(robot.centre)[PLANAR]]
    rhs += [(drift(rt) - drift(pv))[:2] for pv, rt in zip(robot.vertex, robot.rod_tip, strict=True)]
    return q, v, np.linalg.solve(k, np.concatenate(rhs)), closure


def loads_one_pose(robot: Robot, data: pin.Data, pose, vel, acc, wrench=None) -> dict:
    """All 21 loads of one pose as a dict of ``JointLoads`` fields (world components).

    ``wrench``: external ``(Fx, Fy, Mz about G)`` on the platform. Closure: ``lambda_k`` is the
    force of rod k on the platform at A3_k (so ``-lambda_k`` acts on the rod), whose generalised
    force is ``J_c^T lambda``. ``data.f[j]`` is the wrench that the parent body exerts on the child
    body through joint j, in joint j's frame about its origin: A1_i for a slider (so its linear
    part along u_i is the actuator force, along n_i the guide force, its moment the guide moment),
    A2_i for a rod (slider on rod), A3_A for the platform (rod A on platform). Pinocchio applies
    gravity as a base acceleration ``-g``, so these wrenches carry the weights of the subtree.
    """
    model = robot.model
    q, v, a, closure = joint_motion(robot, data, pose, vel, acc)
    fext = pin.StdVec_Force()
    for _ in range(model.njoints):
        fext.append(pin.Force.Zero())
    if wrench is not None:
        centre = pin.updateFramePlacement(model, data, robot.centre).translation
        fext[robot.platform] = _force_at(data, robot.platform, wrench[:2], centre, wrench[2])
    tau = pin.rnea(model, data, q, v, a, fext)
    x = np.linalg.solve(np.hstack([robot.actuated, closure.T]), tau)
    lam = x[3:].reshape(2, 2)  # force of rod B, C on the platform
    for k, (pv, rod) in enumerate(zip(robot.vertex, robot.rod[1:], strict=True)):
        point = pin.updateFramePlacement(model, data, pv).translation
        fext[robot.platform] += _force_at(data, robot.platform, lam[k], point)
        fext[rod] += _force_at(data, rod, -lam[k], point)
    pin.rnea(model, data, q, v, a, fext)

    def world(j):  # data.f[j] with world axes: (force, moment about the joint origin)
        rot = data.oMi[j].rotation
        return rot @ data.f[j].linear, rot @ data.f[j].angular

    guide = [world(j) for j in robot.slider]
    u = [np.array([math.cos(al), math.sin(al), 0.0]) for al in robot.params["guide_angles"]]
    return dict(
        actuator=np.array([f @ ui for (f, _), ui in zip(guide, u, strict=True)]),
        guide_normal=np.array([f[1] * ui[0] - f[0] * ui[1] for (f, _), ui in zip(guide, u, strict=True)]),
        guide_moment=np.array([m[2] for _, m in guide]),
        slider_rod=np.array([world(j)[0][:2] for j in robot.rod]),
        rod_platform=np.vstack([world(robot.platform)[0][:2], lam]),
    )


def loads(p: dict, poses, vels, accs, wrenches=None) -> dict:
    """Loop over poses: a dict of ``JointLoads`` fields, each ``(N, 3)`` or ``(N, 3, 2)``."""
    robot = build_model(p)
    data = robot.model.createData()
    wrenches = [None] * len(poses) if wrenches is None else wrenches
    out = [
        loads_one_pose(robot, data, *m)
        for m in zip(np.asarray(poses), np.asarray(vels), np.asarray(accs), wrenches, strict=True)
    ]
    return {k: np.stack([o[k] for o in out]) for k in out[0]}
