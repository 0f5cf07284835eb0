"""The robot as a MuJoCo model (MJCF, issue 30): :func:`to_mjcf` and :func:`mjcf_state`.

A file format, so it sits in the command layer; it imports no MuJoCo (the text is written here, a
user or a test loads it). The model, per leg ``L`` in A, B, C (docs/conventions.md, Frames):

- body ``slider_L`` at ``A0_L``, its frame turned by ``alpha_L`` (the paper's T1, eq. 1), on the
  slide joint ``slide_L`` along ``u_L``: its value is ``lam_L``, so the frame's origin is ``A1_L``;
- body ``rod_L`` at ``A2_L = A1_L + l1 u_L``, its frame turned by a further ``pi/6`` (T2, eq. 2),
  on the hinge ``hinge_L``: its value is ``phi21_L``, so the frame's x axis is ``e_L``; the site
  ``tip_L`` is at ``A3_L`` (``l2`` along the rod);
- the body ``platform`` on ``px``, ``py`` (slides along x0, y0) and ``pphi`` (a hinge about z0):
  its frame is ``G`` turned by ``phi``; the site ``vert_L`` at each vertex (eq. 5);
- the equality ``loop_L`` (a ``connect`` of ``tip_L`` and ``vert_L``) closes each leg's loop, and
  the motor ``f10_L`` (gear 1) on ``slide_L`` applies the actuator force ``f10``.

The joint order of ``qpos``/``qvel``/``qacc`` is :data:`MJCF_JOINTS`. Forces in MuJoCo's terms:
the actuator's control is the load ``actuator``; the ``connect`` force of ``loop_L`` (``efc_force``,
on the rod at ``tip_L``, minus it on the platform) is minus the load ``rod_platform``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..core.kinematics import inverse_kinematics, relative_accelerations, relative_velocities
from ..core.model import LEG_NAMES, RobotParams
from ..core.motion import PlatformMotion

__all__ = ["MJCF_INTEGRATORS", "MJCF_JOINTS", "MjcfState", "to_mjcf", "mjcf_state"]

#: The model's joints in MuJoCo's order (its ``qpos``, ``qvel`` and ``qacc``).
MJCF_JOINTS = tuple(f"{kind}_{leg}" for leg in LEG_NAMES for kind in ("slide", "hinge")) + (
    "px",
    "py",
    "pphi",
)
#: MuJoCo's integrators (``<option integrator=...>``).
MJCF_INTEGRATORS = ("Euler", "RK4", "implicit", "implicitfast")
#: The loop closures' impedance: MuJoCo's largest (it caps ``solimp`` at 0.9999), so the
#: constraint is as stiff as the time constant lets it be.
_SOLIMP = "0.9999 0.9999 0.001 0.5 2"


class MjcfState(NamedTuple):
    """The state of the exported model, each ``(..., 9)`` in the order of :data:`MJCF_JOINTS`."""

    qpos: jax.Array
    qvel: jax.Array
    qacc: jax.Array


def _num(value) -> str:
    """A float as MJCF text that reads back exactly (shortest round-trip repr)."""
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"to_mjcf: {value!r} is not a finite number")
    return repr(value + 0.0)  # + 0.0: no "-0.0"


def _vec(*values) -> str:
    return " ".join(_num(v) for v in values)


def _quat_z(angle: float) -> str:
    """The unit quaternion (w, x, y, z) of a turn by ``angle`` about z."""
    return _vec(math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2))


def _single_design(params: RobotParams) -> dict[str, np.ndarray]:
    if not isinstance(params, RobotParams):
        raise TypeError(f"to_mjcf: params must be a prr3jax.RobotParams, got {type(params).__name__}")
    fields = params.as_dict()
    if np.shape(fields["platform_mass"]) != ():
        raise ValueError(
            f"to_mjcf: params is a stack of designs (shape {np.shape(fields['platform_mass'])}); "
            "export one design at a time"
        )
    return fields


def _positive(name: str, value) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"to_mjcf: {name} must be a number, got {value!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"to_mjcf: {name} must be finite and > 0, got {value!r}")
    return value


def to_mjcf(
    params: RobotParams,
    *,
    timestep: float = 1e-4,
    integrator: str = "RK4",
    constraint_timeconst: float = 2e-4,
) -> str:
    """The MJCF text of the robot (module docstring): every length, mass, centre of mass and
    inertia of ``params`` exactly (written to round-trip), gravity in the x0-y0 plane, contacts
    off, MuJoCo's ``timestep`` and ``integrator``, and loop closures of time constant
    ``constraint_timeconst`` (s) at MuJoCo's largest impedance ``d = 0.9999``. MuJoCo's
    constraints are soft: a loop stays open by about ``(1 - d) timeconst^2`` times the
    acceleration it would have without its closure, so keep the time constant small (MuJoCo
    raises it to ``2 timestep`` at least).

    A ``rod_com`` of shape ``(3, 2)`` (along the rod, across it) puts the rod's centre of mass off
    its axis. The inertias about x and y that MuJoCo needs are set equal to the one about z (the
    sliders, which do not turn, get ``m1 l1^2 / 12`` about each axis): the bodies turn about z
    only, so these cannot affect the motion.
    """
    p = _single_design(params)
    timestep = _positive("timestep", timestep)
    constraint_timeconst = _positive("constraint_timeconst", constraint_timeconst)
    if integrator not in MJCF_INTEGRATORS:
        raise ValueError(f"to_mjcf: integrator must be one of {MJCF_INTEGRATORS}, got {integrator!r}")
    along, across = np.asarray(params.rod_com_along, float), np.asarray(params.rod_com_across, float)
    l0, r = float(p["base_radius"]), float(p["platform_radius"])
    gx, gy = p["gravity"]
    lines = [
        '<mujoco model="prr3jax 3-PRR">',
        "  <!-- Written by prr3jax.to_mjcf from a RobotParams (SI units). The robot moves in the",
        "       x-y plane; z is out of it. Masses, centres of mass and the inertias about z are the",
        "       params' exactly. MuJoCo needs inertias about x and y too: for the rods and the",
        "       platform they are set equal to the one about z; the sliders, which do not turn, get",
        "       m1 l1^2 / 12 about each axis. These are valid values that cannot affect the planar",
        "       motion (the bodies turn about z only). The geoms only draw the robot: they have no",
        "       mass and no contacts. -->",
        '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
        f'  <option timestep="{_num(timestep)}" integrator="{integrator}" gravity="{_vec(gx, gy, 0.0)}">',
        '    <flag contact="disable"/>',
        "  </option>",
        '  <default><geom contype="0" conaffinity="0" group="1"/></default>',
        "  <worldbody>",
    ]
    for i, leg in enumerate(LEG_NAMES):
        psi, alpha = float(p["base_angles"][i]), float(p["guide_angles"][i])
        l1, l2 = float(p["slider_length"][i]), float(p["rod_length"][i])
        m1, c1 = float(p["slider_mass"][i]), float(p["slider_com"][i])
        m2, j2 = float(p["rod_mass"][i]), float(p["rod_inertia"][i])
        j1 = m1 * l1**2 / 12  # the slider does not turn: any valid value
        lines += [
            f"    <!-- leg {leg}: guide at A0 along u (alpha = {_num(alpha)}) -->",
            f'    <body name="slider_{leg}" pos="{_vec(l0 * math.cos(psi), l0 * math.sin(psi), 0.0)}" '
            f'quat="{_quat_z(alpha)}">',
            f'      <joint name="slide_{leg}" type="slide" axis="1 0 0"/>',
            f'      <inertial pos="{_vec(c1, 0.0, 0.0)}" mass="{_num(m1)}" '
            f'diaginertia="{_vec(j1, j1, j1)}"/>',
            f'      <geom type="box" pos="{_vec(l1 / 2, 0.0, 0.0)}" size="{_vec(l1 / 2, l1 / 8, l1 / 8)}"/>',
            f'      <body name="rod_{leg}" pos="{_vec(l1, 0.0, 0.0)}" quat="{_quat_z(math.pi / 6)}">',
            f'        <joint name="hinge_{leg}" type="hinge" axis="0 0 1"/>',
            f'        <inertial pos="{_vec(along[i], across[i], 0.0)}" mass="{_num(m2)}" '
            f'diaginertia="{_vec(j2, j2, j2)}"/>',
            f'        <geom type="capsule" fromto="0 0 0 {_vec(l2, 0.0, 0.0)}" size="{_num(l2 / 40)}"/>',
            f'        <site name="tip_{leg}" pos="{_vec(l2, 0.0, 0.0)}"/>',
            "      </body>",
            "    </body>",
        ]
    m3, j3 = float(p["platform_mass"]), float(p["platform_inertia"])
    cx, cy = p["platform_com"]
    gamma = [float(a) for a in p["platform_angles"]]
    vertices = [(r * math.cos(a), r * math.sin(a)) for a in gamma]
    lines += [
        "    <!-- the platform: the frame of G turned by phi -->",
        '    <body name="platform">',
        '      <joint name="px" type="slide" axis="1 0 0"/>',
        '      <joint name="py" type="slide" axis="0 1 0"/>',
        '      <joint name="pphi" type="hinge" axis="0 0 1"/>',
        f'      <inertial pos="{_vec(cx, cy, 0.0)}" mass="{_num(m3)}" diaginertia="{_vec(j3, j3, j3)}"/>',
    ]
    for k in range(3):
        (ax, ay), (bx, by) = vertices[k], vertices[(k + 1) % 3]
        lines.append(
            f'      <geom type="capsule" fromto="{_vec(ax, ay, 0.0, bx, by, 0.0)}" size="{_num(r / 20)}"/>'
        )
    for leg, (vx, vy) in zip(LEG_NAMES, vertices, strict=True):
        lines.append(f'      <site name="vert_{leg}" pos="{_vec(vx, vy, 0.0)}"/>')
    lines += ["    </body>", "  </worldbody>", "  <equality>"]
    solref = _vec(constraint_timeconst, 1.0)
    for leg in LEG_NAMES:
        lines.append(
            f'    <connect name="loop_{leg}" site1="tip_{leg}" site2="vert_{leg}" solref="{solref}" '
            f'solimp="{_SOLIMP}"/>'
        )
    lines += ["  </equality>", "  <actuator>"]
    for leg in LEG_NAMES:
        lines.append(f'    <motor name="f10_{leg}" joint="slide_{leg}" gear="1"/>')
    lines += ["  </actuator>", "</mujoco>", ""]
    return "\n".join(lines)


def mjcf_state(params: RobotParams, motion: PlatformMotion) -> MjcfState:
    """``qpos``, ``qvel``, ``qacc`` of the exported model (:func:`to_mjcf`) for a platform motion,
    ``(..., 9)`` each in the order of :data:`MJCF_JOINTS`: per leg ``lam``, ``phi21`` (eqs. 4-5)
    and their rates (eq. 6) and accelerations (eq. 9), then the pose ``(x, y, phi)`` of ``G`` and
    its derivatives. NaN for a leg out of reach. JAX arrays (traceable: ``jit``/``vmap`` compose);
    ``np.asarray`` them for MuJoCo's ``MjData``."""
    pose, vel, acc = (jnp.asarray(a) for a in motion)
    legs = inverse_kinematics(params, pose)
    rates = relative_velocities(params, pose, vel)
    accs = relative_accelerations(params, pose, vel, acc)

    def ordered(lam, phi21, platform):
        per_leg = jnp.stack([lam, phi21], axis=-1)  # (..., 3, 2): leg, then slide and hinge
        return jnp.concatenate([per_leg.reshape(per_leg.shape[:-2] + (6,)), platform], -1)

    return MjcfState(
        qpos=ordered(legs.lam, legs.phi21, pose),
        qvel=ordered(rates.v10, rates.omega21, vel),
        qacc=ordered(accs.gamma10, accs.eps21, acc),
    )
