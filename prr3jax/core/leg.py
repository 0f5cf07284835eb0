"""The leg seam: what the platform closure needs from one leg of a planar three-leg robot.

Every robot of the family (3-PRR today; 3-RPR and 3-RRR are planned) joins three legs, each a
serial chain from the base, to the platform by a revolute joint at the vertex ``A3_i``. The last
link of each leg, called the rod here, runs from a joint ``A2_i`` to ``A3_i``. With the leg's
actuator locked, ``A2_i`` stays still and the rod can only turn about it, so the platform
closure (the platform Jacobian's rows ``(e_i, sigma_i x e_i)``, eq. 7 by Cramer's rule, and the
virtual powers of eqs. 11-17 summed over the platform) needs only the rod of each leg: its unit
direction ``e`` (A2 -> A3), its length ``l2``, the vertex ``sigma = A3 - G``, the actuator's
transmission factor ``ue`` (``ue * q' = e . v_A3``; 0 at a serial singularity), whether the
leg reaches, and the rod's body wrench.

Everything else is the leg's own, behind :class:`Leg`: its joint coordinates and inverse
kinematics (eq. 5), its rates and accelerations (eqs. 6, 9), its body wrenches (eq. 10), the
recursion of its loads along its own bodies (eqs. 11-17) and their names. The kinematics
(:mod:`prr3jax.core.kinematics`) and the loads (:mod:`prr3jax.core.dynamics`) reach a leg only
through these methods, as ``params.leg``; the analysis and command layers reach it only through
those two modules. :mod:`prr3jax.core.prr` is the PRR leg, the default.
"""

from __future__ import annotations

from typing import Any, NamedTuple, Protocol

import jax

__all__ = ["Leg", "RodState", "RodWrench"]


class RodState(Protocol):
    """The fields of the legs' geometry at a pose that the closure reads (each ``(..., 3)``, the
    legs A, B, C on the last axis)."""

    ex: jax.Array  # rod direction e (A2 -> A3), a unit vector
    ey: jax.Array
    sx: jax.Array  # sigma = A3 - G
    sy: jax.Array
    l2: jax.Array  # rod length
    ue: jax.Array  # transmission factor: ue * q' = e . v_A3; its sign is the working mode
    reachable: jax.Array  # bool: the leg's inverse kinematics has a real root


class RodWrench(Protocol):
    """The fields of a leg's body wrenches that the closure reads: the rod's ``F_20`` and its
    ``M_20`` about A2 (eq. 10)."""

    rod_fx: jax.Array
    rod_fy: jax.Array
    rod_m: jax.Array


class Leg(Protocol):
    """One leg type: every method acts on the three legs of ``params`` at once, at a batch of
    poses. Written once for all legs: the per-leg arrays (the geometry's fields, the per-leg
    fields of ``params``, the results) have the legs on their last axis, ``(..., 3)``; the
    platform's quantities (``x``, ``y``, the twist and acceleration components, the platform
    wrench) come with a leg axis of 1, ``(..., 1)``, and broadcast against them. A leg's
    ``working_modes`` are static (a tuple), so a method may branch on them in Python.

    ``coordinate_names``: the leg's joint coordinates (columns of the loads table);
    ``load_names``: the paper's names of its loads, in the order of :meth:`loads`.
    """

    name: str
    coordinate_names: tuple[str, ...]
    load_names: tuple[str, ...]

    def geometry(self, params: Any, x, y, sx, sy) -> RodState:
        """Inverse kinematics (eq. 5) of the legs with their vertices at ``A3 = (x, y) + (sx, sy)``."""

    def coordinates(self, params: Any, g: RodState) -> tuple[jax.Array, ...]:
        """The joint coordinates of :attr:`coordinate_names` but the last (``phi32 = phi - phi21``)."""

    def rates(self, g: RodState, vel) -> NamedTuple:
        """Eq. (6): the leg's joint rates for the platform twist ``vel = (vx, vy, phi')``."""

    def accelerations(self, g: RodState, acc, rates) -> NamedTuple:
        """Eq. (9): the leg's joint accelerations."""

    def body_wrenches(self, params: Any, g: RodState, vel, acc) -> RodWrench:
        """Eq. (10): ``F_k0``, ``M_k0`` of the leg's bodies (inertia and weight)."""

    def loads(self, g: RodState, w: RodWrench, rod, virtual, platform) -> tuple[jax.Array, ...]:
        """Eqs. (11)-(17): the leg's loads, given the recursion down to the rod (``rod = (F2x,
        F2y, M2)``, rod and platform about A2), the closure's virtual-power vector ``virtual =
        (Wx, Wy)`` and the platform's force ``platform = (F3x, F3y)``."""

    def residual(self, g: RodState, w: RodWrench, loads) -> tuple[RodWrench, tuple]:
        """The Newton-Euler balance of the leg's bodies under ``loads`` (a ``JointLoads``): the
        bodies' residual wrenches, and the force ``(fx, fy)`` of the rod on the platform at A3."""
