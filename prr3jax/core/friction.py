"""Friction in the sliders' guides, computed from the internal forces of the paper's method.

Each slider bears on its guide at its two ends, ``A1`` and ``A2 = A1 + l1 u``. The guide's normal
force ``f10y`` and moment ``m10`` about ``A1`` (eqs. 12-13) are the resultant of two contact forces
along ``n``: ``N2 = m10 / l1`` at ``A2`` and ``N1 = f10y - N2`` at ``A1``. Coulomb friction at each
contact, of magnitude ``mu |N|``, and viscous friction ``b lam'`` oppose the slider's velocity; the
actuator must add

    ``f_friction = mu (|N1| + |N2|) tanh(lam' / v_s) + b lam'``

to its force (``v_s > 0`` smooths the Coulomb sign; ``v_s = 0`` is the exact sign). The friction
forces act along the guide's axis through ``A1`` and ``A2``, so they have no component along ``n``
and no moment about ``A1``: no other joint load changes.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .model import RobotParams
from .planar import keep_where
from .results import JointLoads

__all__ = ["Friction", "guide_contact_forces", "guide_friction", "add_guide_friction"]


class Friction(NamedTuple):
    """Guide friction (a pytree, so differentiable): Coulomb coefficient ``guide_coulomb`` (mu,
    dimensionless), viscous coefficient ``guide_viscous`` (b, N s/m) and the Coulomb smoothing
    velocity ``smoothing`` (v_s, m/s; 0 is the exact sign). Scalars or one value per leg (3,)."""

    guide_coulomb: jax.Array | float = 0.0
    guide_viscous: jax.Array | float = 0.0
    smoothing: jax.Array | float = 0.0


def check_friction(friction) -> Friction | None:
    """``friction`` as a :class:`Friction` of arrays, or a clear error; None stays None."""
    if friction is None:
        return None
    if not isinstance(friction, Friction):
        raise TypeError(f"friction: expected prr3jax.Friction(...), got {type(friction).__name__}")
    fields = []
    for name, value in zip(Friction._fields, friction, strict=True):
        arr = jnp.asarray(value)
        if not jnp.issubdtype(arr.dtype, jnp.floating) and not jnp.issubdtype(arr.dtype, jnp.integer):
            raise TypeError(f"Friction.{name}: expected real numbers, got dtype {arr.dtype}")
        if arr.shape not in ((), (3,)):
            raise ValueError(
                f"Friction.{name}: expected one number or one per leg (3,), got shape {arr.shape}"
            )
        if not isinstance(arr, jax.core.Tracer) and not bool(jnp.all(jnp.isfinite(arr) & (arr >= 0))):
            raise ValueError(f"Friction.{name}: must be finite and >= 0, got {value!r}")
        fields.append(arr.astype(jnp.result_type(float)) if jnp.issubdtype(arr.dtype, jnp.integer) else arr)
    return Friction(*fields)


def guide_contact_forces(params: RobotParams, guide_normal, guide_moment):
    """``(N1, N2)``, each ``(..., 3)``: the guide's contact forces on slider i at ``A1`` and ``A2``
    along ``n_i``, from ``f10y`` and ``m10`` about ``A1`` (eqs. 12-13)."""
    n2 = guide_moment / params.slider_length
    return guide_normal - n2, n2


def guide_friction(params: RobotParams, guide_normal, guide_moment, slider_speed, friction: Friction):
    """``(..., 3)``: the force the actuator adds along ``u_i`` to overcome guide friction,
    ``mu (|N1| + |N2|) tanh(lam' / v_s) + b lam'`` (module docstring), from the guide's normal
    force ``f10y`` and moment ``m10``; ``slider_speed`` is ``lam'`` (``relative_velocities(...).v10``)."""
    n1, n2 = guide_contact_forces(params, guide_normal, guide_moment)
    vs = jnp.asarray(friction.smoothing)
    smooth = vs > 0
    direction = jnp.where(smooth, jnp.tanh(slider_speed / keep_where(smooth, vs)), jnp.sign(slider_speed))
    coulomb = friction.guide_coulomb * (jnp.abs(n1) + jnp.abs(n2)) * direction
    return coulomb + friction.guide_viscous * slider_speed


def add_guide_friction(params: RobotParams, loads: JointLoads, slider_speed, friction) -> JointLoads:
    """``loads`` with the guide friction of :func:`guide_friction` added to the actuator forces
    (every other load is unchanged); ``friction=None`` returns ``loads``."""
    if friction is None:
        return loads
    extra = guide_friction(params, loads.guide_normal, loads.guide_moment, slider_speed, friction)
    return loads._replace(actuator=loads.actuator + extra)
