"""The PRR leg (docs/conventions.md, Frames): an actuated slider on a fixed guide, a revolute
joint A2 on the slider, a rod A2 -> A3, and a revolute joint A3 on the platform.

Leg ``i`` of :class:`~prr3jax.core.model.RobotParams`: guide direction ``u = (cos alpha_i,
sin alpha_i)`` through ``A0_i``, slider frame origin ``A1 = A0 + lam u``, ``A2 = A1 + l1 u``,
rod direction ``e`` (A2 -> A3). Its joint coordinates are ``lam`` (eq. 5), ``phi21`` and
``phi32`` (eq. 4); its loads ``f10`` (actuator), ``f10y``, ``m10`` (guide), ``f21`` (slider on
rod at A2) and ``f32`` (rod on platform at A3). This is the leg behind :class:`~prr3jax.core.leg.Leg`
that :mod:`prr3jax.core.kinematics` and :mod:`prr3jax.core.dynamics` use by default.

Planar vectors are kept as separate x and y arrays (struct of arrays), in world components.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp

from .planar import cross, dot, keep_where

__all__ = ["PRR", "PRRLeg", "LegGeometry", "LegWrench", "RelativeRates", "RelativeAccelerations"]


class LegGeometry(NamedTuple):
    """Positions and directions of one leg at a pose; each field has the batch shape ``(...)``."""

    ux: jax.Array  # guide direction u
    uy: jax.Array
    ex: jax.Array  # rod direction e (A2 -> A3)
    ey: jax.Array
    sx: jax.Array  # sigma = A3 - G (platform vertex from the centre)
    sy: jax.Array
    a1x: jax.Array  # slider frame origin A1
    a1y: jax.Array
    lam: jax.Array  # actuated displacement lambda_10
    l1: jax.Array
    l2: jax.Array
    ue: jax.Array  # u . e (its sign is the leg's working mode; 0 at a serial singularity)
    reachable: jax.Array  # bool: the leg's inverse kinematics has a real root


class RelativeRates(NamedTuple):
    """Eq. (6): slider speed ``v10``, rod rate ``omega21``, platform-rod rate ``omega32``."""

    v10: jax.Array
    omega21: jax.Array
    omega32: jax.Array


class RelativeAccelerations(NamedTuple):
    """Eq. (9): ``gamma10``, ``eps21``, ``eps32`` (``eps21 + eps32 = phi''``)."""

    gamma10: jax.Array
    eps21: jax.Array
    eps32: jax.Array


class LegWrench(NamedTuple):
    """Eq. (10)'s ``F_k0``, ``M_k0`` of the slider (about A1) and the rod (about A2)."""

    slider_fx: jax.Array
    slider_fy: jax.Array
    slider_m: jax.Array  # about A1
    rod_fx: jax.Array
    rod_fy: jax.Array
    rod_m: jax.Array  # about A2


def _solve_leg(g: LegGeometry, rhs_x, rhs_y):
    """Solve ``a u + b l2 e_perp = rhs`` for one leg (the 2x2 block of eqs. 6, 7 and 9): ``e .``
    of both sides gives ``a (u . e) = e . rhs``, then ``e x`` of the rest gives ``b``."""
    a = dot(g.ex, g.ey, rhs_x, rhs_y) / keep_where(g.ue != 0, g.ue)  # either working mode
    b = cross(g.ex, g.ey, rhs_x - a * g.ux, rhs_y - a * g.uy) / g.l2
    return a, b


class PRRLeg:
    """The PRR leg; :data:`PRR` is its one instance (the default ``RobotParams.leg``)."""

    name = "PRR"
    coordinate_names = ("lam", "phi21", "phi32")
    load_names = ("f10", "f10y", "m10", "f21x", "f21y", "f32x", "f32y")

    def __repr__(self) -> str:
        return "PRR"

    # a leg type has no state: legs of one type are equal (jit caches, pickled copies)
    def __eq__(self, other) -> bool:
        return type(other) is type(self)

    def __hash__(self) -> int:
        return hash(type(self))

    def geometry(self, params, i: int, x, y, sx, sy) -> LegGeometry:
        """Eq. (5) solved in closed form for leg ``i``, with the points and directions dynamics needs.

        The leg takes the root of ``params.working_modes[i]`` (+1: ``l1 + lam = d.u - sqrt(...)``,
        the paper's, ``u.e > 0``; -1: ``d.u + sqrt(...)``, ``u.e < 0``), ``d = A3 - A0``. An
        unreachable leg gets placeholder finite values and ``reachable = False``; callers mask it.
        """
        alpha, psi = (a[..., i] for a in (params.guide_angles, params.base_angles))
        l0 = params.base_radius
        l1, l2 = params.slider_length[..., i], params.rod_length[..., i]
        ux, uy = jnp.cos(alpha), jnp.sin(alpha)
        a0x, a0y = l0 * jnp.cos(psi), l0 * jnp.sin(psi)
        dx, dy = x + sx - a0x, y + sy - a0y  # d = A3 - A0
        du = dot(dx, dy, ux, uy)
        disc = du * du - (dx * dx + dy * dy) + l2 * l2
        reachable = disc > 0
        root = jnp.sqrt(keep_where(reachable, disc))
        mode = params.working_modes[i]  # static: +1 the paper's root, -1 the other
        s = du - root if mode > 0 else du + root  # l1 + lambda
        ue = root / l2 if mode > 0 else -root / l2  # u . e = (du - s) / l2
        ex, ey = (dx - s * ux) / l2, (dy - s * uy) / l2
        lam = s - l1
        ux, uy, l1, l2 = (jnp.broadcast_to(v, s.shape) for v in (ux, uy, l1, l2))
        return LegGeometry(ux, uy, ex, ey, sx, sy, a0x + lam * ux, a0y + lam * uy, lam, l1, l2, ue, reachable)

    def coordinates(self, params, i: int, g: LegGeometry):
        """Eq. (4): ``lam`` and ``phi21``, the rod's angle from the slider frame turned by pi/6."""
        c0 = params.guide_angles[..., i] + math.pi / 6
        cx, cy = jnp.cos(c0), jnp.sin(c0)
        return g.lam, jnp.arctan2(cross(cx, cy, g.ex, g.ey), dot(cx, cy, g.ex, g.ey))

    def rates(self, g: LegGeometry, vel) -> RelativeRates:
        """Eq. (6) for one leg: the vertex A3 moves as a platform point, vG + phi' k x sigma."""
        vx, vy, w = vel[..., 0], vel[..., 1], vel[..., 2]
        v10, omega21 = _solve_leg(g, vx - w * g.sy, vy + w * g.sx)
        return RelativeRates(v10, omega21, w - omega21)

    def accelerations(self, g: LegGeometry, acc, rates: RelativeRates) -> RelativeAccelerations:
        """Eq. (9) for one leg, with its misprints corrected (gamma10 multiplies u1, and
        eps21 + eps32 = phi''); p = G - A2 = l2 e - sigma, q = G - A3 = -sigma."""
        ax, ay, wd = acc[..., 0], acc[..., 1], acc[..., 2]
        w21, w32 = rates.omega21, rates.omega32
        px, py = g.l2 * g.ex - g.sx, g.l2 * g.ey - g.sy
        cq = w32 * w32 + 2 * w21 * w32
        rx = ax + w21 * w21 * px - cq * g.sx - wd * g.sy
        ry = ay + w21 * w21 * py - cq * g.sy + wd * g.sx
        gamma10, eps21 = _solve_leg(g, rx, ry)
        return RelativeAccelerations(gamma10, eps21, wd - eps21)

    def body_wrenches(self, params, i: int, g: LegGeometry, vel, acc) -> LegWrench:
        """Eq. (10)'s ``F_k0``, ``M_k0`` of slider i (about A1) and rod i (about A2)."""
        rates = self.rates(g, vel)
        accs = self.accelerations(g, acc, rates)
        gx, gy = params.gravity[..., 0], params.gravity[..., 1]
        # slider: translation gamma10 along u; centre of mass c1 u from A1
        m1, c1 = params.slider_mass[..., i], params.slider_com[..., i]
        f1x = m1 * (accs.gamma10 * g.ux - gx)
        f1y = m1 * (accs.gamma10 * g.uy - gy)
        # rod: rotation omega21, eps21 (the slider does not turn); centre of mass c2 e from A2,
        # and d2 e_perp across it when given (e_perp = (-e_y, e_x); e_perp x f = -e . f)
        m2, c2, j2 = params.rod_mass[..., i], params.rod_com_along[..., i], params.rod_inertia[..., i]
        w2, e2 = rates.omega21, accs.eps21
        ax2 = accs.gamma10 * g.ux - c2 * (e2 * g.ey + w2 * w2 * g.ex)
        ay2 = accs.gamma10 * g.uy + c2 * (e2 * g.ex - w2 * w2 * g.ey)
        if params.rod_com_off_axis:
            d2 = params.rod_com_across[..., i]
            ax2, ay2 = ax2 - d2 * (e2 * g.ex - w2 * w2 * g.ey), ay2 - d2 * (e2 * g.ey + w2 * w2 * g.ex)
        f2x, f2y = m2 * (ax2 - gx), m2 * (ay2 - gy)
        m2_a2 = j2 * e2 + c2 * cross(g.ex, g.ey, f2x, f2y)
        if params.rod_com_off_axis:
            m2_a2 = m2_a2 - d2 * dot(g.ex, g.ey, f2x, f2y)
        return LegWrench(f1x, f1y, c1 * cross(g.ux, g.uy, f1x, f1y), f2x, f2y, m2_a2)

    def loads(self, g: LegGeometry, w: LegWrench, rod, virtual, platform):
        """Eqs. (12)-(17) for the leg: with ``F1 = F_slider + F2`` and ``M1 = M_slider + M2 + l1 u
        x F2`` (eq. 11, about A1), ``f10 = u . (W + F1)``, ``f10y = n . (W + F1)`` (12), ``m10 = l1
        n . W + M1 - M2`` (13), ``f21 = W + F2`` (14, 15) and ``f32 = W + F3`` (16, 17)."""
        F2x, F2y, M2 = rod
        wx, wy = virtual
        p3x, p3y = platform
        F1x, F1y = w.slider_fx + F2x, w.slider_fy + F2y  # slider + rod + platform, about A1
        M1 = w.slider_m + M2 + g.l1 * cross(g.ux, g.uy, F2x, F2y)
        return (
            dot(g.ux, g.uy, wx + F1x, wy + F1y),
            cross(g.ux, g.uy, wx + F1x, wy + F1y),
            g.l1 * cross(g.ux, g.uy, wx, wy) + M1 - M2,
            wx + F2x,
            wy + F2y,
            wx + p3x,
            wy + p3y,
        )

    def residual(self, g: LegGeometry, w: LegWrench, loads, i: int):
        """The slider's and the rod's balance under ``loads``: the rod on the slider is ``-f21`` at
        ``A2 = A1 + l1 u``, the platform on the rod ``-f32`` at ``A3 = A2 + l2 e``; the guide acts
        by ``f10 u + f10y n`` and ``m10`` at A1. Returns the residual wrenches and ``f32``."""
        f10, f10y, m10 = loads.actuator[..., i], loads.guide_normal[..., i], loads.guide_moment[..., i]
        f21x, f21y = loads.slider_rod[..., i, 0], loads.slider_rod[..., i, 1]
        f32x, f32y = loads.rod_platform[..., i, 0], loads.rod_platform[..., i, 1]
        balance = LegWrench(
            w.slider_fx - (f10 * g.ux - f10y * g.uy - f21x),
            w.slider_fy - (f10 * g.uy + f10y * g.ux - f21y),
            w.slider_m - (m10 - g.l1 * cross(g.ux, g.uy, f21x, f21y)),
            w.rod_fx - (f21x - f32x),
            w.rod_fy - (f21y - f32y),
            w.rod_m + g.l2 * cross(g.ex, g.ey, f32x, f32y),
        )
        return balance, (f32x, f32y)


#: The PRR leg (the default of ``RobotParams.leg``).
PRR = PRRLeg()
