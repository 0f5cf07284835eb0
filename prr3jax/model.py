"""Robot model: :class:`RobotParams` and the paper's defaults (docs/conventions.md, Frames).

``RobotParams`` is a JAX pytree of float arrays. Per-leg fields have shape ``(..., 3)`` (legs
A, B, C along the last axis, so legs may differ); the radii, platform mass and inertia have
shape ``(...)``; gravity has shape ``(..., 2)``. Leading dimensions are a stack of designs that
``jax.vmap`` maps over.

Values are checked when a ``RobotParams`` is built from concrete numbers (positive masses,
lengths and inertias, finite values, right shapes). Pytree reconstruction inside JAX
transformations (tracers, tangents, cotangents) bypasses the checks, following the equinox
pattern, so ``jax.grad`` may return a ``RobotParams`` of negative gradients.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["RobotParams", "paper_params", "LEG_NAMES", "PARAM_FIELDS"]

LEG_NAMES = ("A", "B", "C")

# field name -> (kind, physical requirement)
#   kind: "leg" (..., 3), "scalar" (...), "vec2" (..., 2)
#   requirement: "positive" or "finite"
_FIELD_SPECS: dict[str, tuple[str, str]] = {
    "base_radius": ("scalar", "positive"),
    "base_angles": ("leg", "finite"),
    "guide_angles": ("leg", "finite"),
    "platform_radius": ("scalar", "positive"),
    "platform_angles": ("leg", "finite"),
    "slider_length": ("leg", "positive"),
    "rod_length": ("leg", "positive"),
    "slider_mass": ("leg", "positive"),
    "slider_com": ("leg", "finite"),
    "rod_mass": ("leg", "positive"),
    "rod_com": ("leg", "finite"),
    "rod_inertia": ("leg", "positive"),
    "platform_mass": ("scalar", "positive"),
    "platform_inertia": ("scalar", "positive"),
    "gravity": ("vec2", "finite"),
}
PARAM_FIELDS = tuple(_FIELD_SPECS)


def _is_concrete(x: Any) -> bool:
    return not isinstance(x, jax.core.Tracer)


def _as_float_array(name: str, value: Any) -> jax.Array:
    if isinstance(value, jax.core.Tracer):
        return value
    try:
        arr = np.asarray(value) if not isinstance(value, jax.Array) else value
    except Exception as exc:  # pragma: no cover - exotic inputs
        raise TypeError(f"RobotParams.{name}: cannot convert {value!r} to an array") from exc
    if arr.dtype == object or not (
        np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)
    ):
        raise TypeError(f"RobotParams.{name}: expected real numbers (float array), got dtype {arr.dtype}")
    if np.issubdtype(arr.dtype, np.integer):
        return jnp.asarray(arr, dtype=jnp.zeros(()).dtype)
    return jnp.asarray(arr)


def _check_field(name: str, value: jax.Array) -> jax.Array:
    kind, requirement = _FIELD_SPECS[name]
    shape = tuple(value.shape)
    if kind == "leg":
        if shape == ():
            value = jnp.broadcast_to(value, (3,))
        elif shape[-1] != 3:
            raise ValueError(
                f"RobotParams.{name}: expected one value per leg, shape (..., 3), got shape {shape}"
            )
    elif kind == "vec2" and (shape == () or shape[-1] != 2):
        raise ValueError(f"RobotParams.{name}: expected shape (..., 2) = (gx, gy), got {shape}")
    if _is_concrete(value):
        arr = np.asarray(value)
        bad = ~np.isfinite(arr)
        if requirement == "positive":
            bad |= ~(arr > 0)
        if bad.any():
            idx = tuple(int(i) for i in np.argwhere(bad)[0])
            where = ""
            if kind == "leg":
                where = f" (leg {LEG_NAMES[idx[-1]]}" + (f", design {idx[:-1]}" if idx[:-1] else "") + ")"
            elif idx:
                where = f" (index {idx})"
            need = "finite and > 0" if requirement == "positive" else "finite"
            raise ValueError(
                f"RobotParams.{name}{where}: value {arr[idx].item():g} is not physical; it must be {need}"
            )
    return value


@dataclasses.dataclass(frozen=True)
class RobotParams:
    """Geometry, masses and inertias of a 3-PRR robot (docs/conventions.md, Frames; SI units).

    Leg ``i`` (A, B, C): base point ``A0 = base_radius (cos base_angles, sin base_angles)``,
    guide direction ``u = (cos guide_angles, sin guide_angles)``, slider length ``l1``, slider
    centre of mass at ``slider_com`` along ``u`` from A1, rod length ``l2`` with centre of mass at
    ``rod_com`` from A2 along the rod and ``rod_inertia`` about it. Platform vertex
    ``A3 = G + platform_radius (cos(phi + platform_angles), sin(phi + platform_angles))``.
    """

    base_radius: jax.Array
    base_angles: jax.Array
    guide_angles: jax.Array
    platform_radius: jax.Array
    platform_angles: jax.Array
    slider_length: jax.Array
    rod_length: jax.Array
    slider_mass: jax.Array
    slider_com: jax.Array
    rod_mass: jax.Array
    rod_com: jax.Array
    rod_inertia: jax.Array
    platform_mass: jax.Array
    platform_inertia: jax.Array
    gravity: jax.Array

    def __post_init__(self) -> None:
        for name in PARAM_FIELDS:
            value = _as_float_array(name, getattr(self, name))
            object.__setattr__(self, name, _check_field(name, value))
        _check_design_axes(self)

    def replace(self, **changes: Any) -> RobotParams:
        """A copy with some fields changed (checked like a new ``RobotParams``)."""
        unknown = set(changes) - set(PARAM_FIELDS)
        if unknown:
            raise TypeError(f"RobotParams has no field(s) {sorted(unknown)}; fields: {PARAM_FIELDS}")
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict[str, np.ndarray]:
        """Fields as NumPy arrays, by name."""
        return {name: np.asarray(getattr(self, name)) for name in PARAM_FIELDS}


def _check_design_axes(p: RobotParams) -> None:
    """Every field must have the same leading (design-stack) shape, so that ``jax.vmap`` maps
    over whole designs; a scalar field given three values is a likely mistake, named here."""
    batch = {}
    for name in PARAM_FIELDS:
        shape = tuple(getattr(p, name).shape)
        batch[name] = shape if _FIELD_SPECS[name][0] == "scalar" else shape[:-1]
    shapes = set(batch.values())
    if len(shapes) > 1:
        common = max(shapes, key=lambda s: list(batch.values()).count(s))
        odd = [n for n, s in batch.items() if s != common]
        details = ", ".join(f"{n} {batch[n]}" for n in odd)
        raise ValueError(
            f"RobotParams: every field must have the same design-stack shape (here {common}); "
            f"got {details}. base_radius, platform_radius, platform_mass and platform_inertia take "
            "one value per design, the per-leg fields 3, gravity 2."
        )


def _flatten(p: RobotParams):
    return tuple(getattr(p, n) for n in PARAM_FIELDS), None


def _flatten_with_keys(p: RobotParams):
    return tuple((jax.tree_util.GetAttrKey(n), getattr(p, n)) for n in PARAM_FIELDS), None


def _unflatten(_aux, children) -> RobotParams:
    # Bypass __init__/__post_init__: leaves may be tracers, tangents or sentinels.
    obj = object.__new__(RobotParams)
    for name, child in zip(PARAM_FIELDS, children, strict=True):
        object.__setattr__(obj, name, child)
    return obj


jax.tree_util.register_pytree_with_keys(RobotParams, _flatten_with_keys, _unflatten, _flatten)


def paper_params() -> RobotParams:
    """The paper's robot (Staicu, application section), with docs/conventions.md defaults for the rest.

    ``l0 = 0.3``, ``r = 0.1``, ``l1 = r sqrt(3)``, ``l2 = 0.2`` (m); ``m1 = 1``, ``m2 = 1.5``,
    ``m3 = 3`` (kg); ``c1 = l1/2``, ``c2 = l2/2``, ``J2 = m2 l2^2/12``, ``J3 = m3 r^2/4``;
    gravity ``(0, -9.81)``.
    """
    r, l0, l2 = 0.1, 0.3, 0.2
    l1 = r * math.sqrt(3.0)
    m1, m2, m3 = 1.0, 1.5, 3.0
    alpha = np.array([math.pi / 3, math.pi, -math.pi / 3])
    leg = np.ones(3)
    return RobotParams(
        base_radius=l0,
        base_angles=np.array([-math.pi / 2, math.pi / 6, 5 * math.pi / 6]),
        guide_angles=alpha,
        platform_radius=r,
        platform_angles=alpha - math.pi / 6,
        slider_length=l1 * leg,
        rod_length=l2 * leg,
        slider_mass=m1 * leg,
        slider_com=0.5 * l1 * leg,
        rod_mass=m2 * leg,
        rod_com=0.5 * l2 * leg,
        rod_inertia=m2 * l2**2 / 12 * leg,
        platform_mass=m3,
        platform_inertia=m3 * r**2 / 4,
        gravity=np.array([0.0, -9.81]),
    )
