"""Result types shared by the stages: :class:`JointLoads` (inverse dynamics), :class:`PaperLoads`
(the paper's local-frame components) and :class:`Simulation` (one sampled example motion).

They sit below every module that produces or reads them (dynamics, newton_euler, simulate,
plots), so no two of those modules import each other.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["JointLoads", "PaperLoads", "Simulation"]


class JointLoads(NamedTuple):
    """Actuator force and every joint reaction of each leg (world components, N and N m).

    ``actuator`` (..., 3): force of the actuator on the slider along ``u_i`` (paper ``f10``);
    ``guide_normal`` (..., 3): force of the guide on the slider along ``n_i`` (``f10y``);
    ``guide_moment`` (..., 3): moment of the guide on the slider about ``A1_i`` (``m10``);
    ``slider_rod`` (..., 3, 2): force of the slider on the rod at ``A2_i``, (x0, y0);
    ``rod_platform`` (..., 3, 2): force of the rod on the platform at ``A3_i``, (x0, y0);
    ``flags`` (..., 3) int32: 0 where the pose is fine, else ``kinematics.FLAG_*`` bits (the
    loads of a flagged pose are NaN).
    """

    actuator: jax.Array
    guide_normal: jax.Array
    guide_moment: jax.Array
    slider_rod: jax.Array
    rod_platform: jax.Array
    flags: jax.Array

    @property
    def valid(self) -> jax.Array:
        """``(...)`` bool: the pose is reachable and away from singularities."""
        return jnp.all(self.flags == 0, axis=-1)


class PaperLoads(NamedTuple):
    """The paper's components, each ``(..., 3)``: ``f21`` in the slider frame T1 ``(u, n)``,
    ``f32`` in the rod frame T2 (along the rod ``e`` and its left normal)."""

    f10: jax.Array
    f10y: jax.Array
    m10: jax.Array
    f21x: jax.Array
    f21y: jax.Array
    f32x: jax.Array
    f32y: jax.Array


@dataclasses.dataclass(frozen=True)
class Simulation:
    """One example motion sampled in time: ``t`` (N,), ``pose`` (N, 3) = (x, y, phi), and
    ``series`` with ``(N, 3)`` arrays (legs A, B, C) named ``lam``, ``phi21``, ``phi32``, the
    paper's loads ``f10 ... f32y`` (:class:`~prr3jax.PaperLoads`), and the actuator power ``p10``
    = ``f10 v10`` [W]. ``near_singular`` (N,) bool, when known: the samples within the warning
    margin of a serial or parallel singularity, whose loads the singularity dominates (the
    figures shade them)."""

    example: str
    t: np.ndarray
    pose: np.ndarray
    series: dict[str, np.ndarray]
    near_singular: np.ndarray | None = None
