"""Robot model: :class:`RobotParams` and the paper's defaults (docs/conventions.md, Frames).

``RobotParams`` is a JAX pytree of float arrays. Per-leg fields have shape ``(..., 3)`` (legs
A, B, C along the last axis, so legs may differ; ``rod_com`` also ``(..., 3, 2)``, along and across
the rod); the radii, platform mass and inertia have
shape ``(...)``; gravity and ``platform_com`` have shape ``(..., 2)``. Leading dimensions are a
stack of designs that ``jax.vmap`` maps over.

Two fields are static (pytree auxiliary data, not leaves): ``working_modes``, a tuple of three
ints in {+1, -1} (the branch of eq. 5 per leg), and ``allow_outside_com`` (bool). They are not
differentiable: ``jax.grad`` over a ``RobotParams`` returns the same static values, ``jax.jit``
compiles once per value, and a stack of designs (``jax.tree_util.tree_map(jnp.stack, ...)``)
shares one working mode.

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

from .leg import Leg
from .prr import PRR

__all__ = ["RobotParams", "paper_params", "with_payload", "LEG_NAMES", "PARAM_FIELDS", "STATIC_FIELDS"]

LEG_NAMES = ("A", "B", "C")

# field name -> (kind, physical requirement)
#   kind: "leg" (..., 3), "scalar" (...), "vec2" (..., 2); "leg_com" (..., 3) or (..., 3, 2)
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
    "rod_com": ("leg_com", "finite"),
    "rod_inertia": ("leg", "positive"),
    "platform_mass": ("scalar", "positive"),
    "platform_inertia": ("scalar", "positive"),
    "gravity": ("vec2", "finite"),
    "platform_com": ("vec2", "finite"),
}
PARAM_FIELDS = tuple(_FIELD_SPECS)
#: Fields that are pytree auxiliary data (static under ``jax.jit``, not differentiable).
STATIC_FIELDS = ("working_modes", "allow_outside_com")
_VEC2_NAMES = {"gravity": "(gx, gy)", "platform_com": "(cx, cy)"}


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


def _off_axis(shape: tuple[int, ...]) -> bool:
    """A ``rod_com`` shape ``(..., 3, 2)`` (along and across the rod) rather than ``(..., 3)``."""
    return len(shape) >= 2 and shape[-1] == 2 and shape[-2] == 3


def _check_field(name: str, value: jax.Array) -> jax.Array:
    kind, requirement = _FIELD_SPECS[name]
    shape = tuple(value.shape)
    if kind == "leg_com" and _off_axis(shape):
        pass  # along and across the rod, (..., 3, 2)
    elif kind in ("leg", "leg_com"):
        if shape == ():
            value = jnp.broadcast_to(value, (3,))
        elif shape[-1] != 3:
            extra = " or (..., 3, 2) along and across the rod" if kind == "leg_com" else ""
            raise ValueError(
                f"RobotParams.{name}: expected one value per leg, shape (..., 3){extra}, got shape {shape}"
            )
    elif kind == "vec2" and (shape == () or shape[-1] != 2):
        raise ValueError(f"RobotParams.{name}: expected shape (..., 2) = {_VEC2_NAMES[name]}, got {shape}")
    if _is_concrete(value):
        arr = np.asarray(value)
        bad = ~np.isfinite(arr)
        if requirement == "positive":
            bad |= ~(arr > 0)
        if bad.any():
            idx = tuple(int(i) for i in np.argwhere(bad)[0])
            where = ""
            if kind == "leg_com" and _off_axis(shape):
                component = ("along", "across")[idx[-1]]
                design = f", design {idx[:-2]}" if idx[:-2] else ""
                where = f" (leg {LEG_NAMES[idx[-2]]}, {component}{design})"
            elif kind in ("leg", "leg_com"):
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
    ``rod_com`` from A2 along the rod and ``rod_inertia`` about it. ``rod_com`` may also be given
    as ``(..., 3, 2)``, along the rod and across it (``A2 + c2 e + d2 e_perp``, ``e_perp = (-e_y,
    e_x)`` to the left of ``e``), as parroblib's ``rSges``; :attr:`rod_com_along` and
    :attr:`rod_com_across` read either form. Platform vertex
    ``A3 = G + platform_radius (cos(phi + platform_angles), sin(phi + platform_angles))``.

    ``platform_com`` ``(..., 2)``: the platform's centre of mass C from G, in the platform frame
    (it turns with ``phi``: ``C = G + R(phi) platform_com``); default ``(0, 0)``.
    ``platform_inertia`` is about C. The pose is that of G, and an external wrench acts at G.

    ``working_modes``: three ints in {+1, -1} (default ``(1, 1, 1)``), the root of eq. (5) per
    leg: +1 is the paper's branch ``l1 + lam = d.u - sqrt((d.u)^2 - |d|^2 + l2^2)`` (``d = A3 -
    A0``), with ``u.e > 0``; -1 is the other root (``+ sqrt``, ``u.e < 0``). Static (pytree
    auxiliary data): not differentiable, ``jax.jit`` specialises on it, stacked designs share it.

    Every field is explicit: nothing is re-derived when another changes (``replace(rod_length=
    ...)`` keeps ``rod_com`` and ``rod_inertia``). The paper's derived values (``slider_com =
    l1/2``, ``rod_com = l2/2``, ``rod_inertia = m2 l2^2/12``, ``platform_inertia = m3 r^2/4``)
    are re-derived only by the TOML loader (:func:`prr3jax.cli.formats.load_params`), for the
    fields a file does not give. A centre of mass outside its body (``slider_com`` outside
    ``[0, slider_length]``, ``rod_com`` outside ``[0, rod_length]``, ``platform_com`` farther from
    G than ``platform_radius``; also a payload's, :func:`with_payload`) is refused unless
    ``allow_outside_com=True`` (static too; kept by :meth:`replace`).

    ``leg``: the leg type of all three legs (static; :mod:`prr3jax.core.leg`), the PRR leg by
    default. The kinematics and the loads reach the leg only through it.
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
    platform_com: jax.Array = None  # type: ignore[assignment]  # None: zeros of the design shape
    working_modes: tuple[int, int, int] = (1, 1, 1)
    allow_outside_com: bool = False
    leg: Leg = PRR  # the leg type, static (core/leg.py); not a field of params files

    def __post_init__(self) -> None:
        if self.platform_com is None:
            batch = np.shape(self.platform_mass)
            object.__setattr__(self, "platform_com", np.zeros(batch + (2,)))
        for name in PARAM_FIELDS:
            value = _as_float_array(name, getattr(self, name))
            object.__setattr__(self, name, _check_field(name, value))
        object.__setattr__(self, "working_modes", _check_working_modes(self.working_modes))
        if not isinstance(self.allow_outside_com, bool | np.bool_):
            raise TypeError(
                f"RobotParams.allow_outside_com: expected True or False, got {self.allow_outside_com!r}"
            )
        object.__setattr__(self, "allow_outside_com", bool(self.allow_outside_com))
        _check_design_axes(self)
        if not self.allow_outside_com:
            _check_com_inside(self)
            _check_platform_com_inside(self)

    @property
    def rod_com_off_axis(self) -> bool:
        """Whether ``rod_com`` is given along and across the rod, ``(..., 3, 2)`` (static: from
        the shape)."""
        return _off_axis(tuple(np.shape(self.rod_com)))

    @property
    def rod_com_along(self) -> jax.Array:
        """The rod's centre of mass along the rod from A2, ``c2`` ``(..., 3)``."""
        return self.rod_com[..., 0] if self.rod_com_off_axis else self.rod_com

    @property
    def rod_com_across(self) -> jax.Array:
        """The rod's centre of mass across the rod (to the left of ``e``), ``d2`` ``(..., 3)``;
        zeros when ``rod_com`` is on the axis."""
        return self.rod_com[..., 1] if self.rod_com_off_axis else jnp.zeros_like(self.rod_com)

    def replace(self, **changes: Any) -> RobotParams:
        """A copy with some fields changed (checked like a new ``RobotParams``)."""
        unknown = set(changes) - set(PARAM_FIELDS) - set(STATIC_FIELDS) - {"leg"}
        if unknown:
            raise TypeError(
                f"RobotParams has no field(s) {sorted(unknown)}; fields: {PARAM_FIELDS + STATIC_FIELDS}"
            )
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict[str, np.ndarray]:
        """Fields as NumPy arrays, by name (the array fields, then ``working_modes``)."""
        out = {name: np.asarray(getattr(self, name)) for name in PARAM_FIELDS}
        out["working_modes"] = np.asarray(self.working_modes)
        return out


def _check_working_modes(value: Any) -> tuple[int, int, int]:
    """``working_modes`` as a tuple of three Python ints in {+1, -1}, or a clear error."""
    if isinstance(value, jax.core.Tracer) or isinstance(value, jax.Array):
        raise TypeError(
            "RobotParams.working_modes is static (not differentiable): give a tuple of ints such as "
            f"(1, -1, 1), not a JAX array ({value!r})"
        )
    try:
        modes = tuple(value)
    except TypeError:
        raise TypeError(
            f"RobotParams.working_modes: expected three values in {{+1, -1}}, e.g. (1, -1, 1), got {value!r}"
        ) from None
    ok = len(modes) == 3 and all(
        not isinstance(m, bool | np.bool_) and isinstance(m, int | float | np.number) and m in (1, -1)
        for m in modes
    )
    if not ok:
        raise ValueError(
            "RobotParams.working_modes: expected three values in {+1, -1} (legs A, B, C; +1 the paper's "
            f"branch u.e > 0, -1 the other root u.e < 0), got {value!r}"
        )
    return tuple(int(m) for m in modes)  # type: ignore[return-value]


def _check_com_inside(p: RobotParams) -> None:
    """Refuse a slider or rod centre of mass outside its body (concrete values only)."""
    for com, length in (("slider_com", "slider_length"), ("rod_com", "rod_length")):
        c, ell = (p.rod_com_along if com == "rod_com" else getattr(p, com)), getattr(p, length)
        if not (_is_concrete(c) and _is_concrete(ell)):
            continue
        c, ell = np.broadcast_arrays(np.asarray(c), np.asarray(ell))
        bad = (c < 0) | (c > ell)
        if bad.any():
            idx = tuple(int(i) for i in np.argwhere(bad)[0])
            design = f", design {idx[:-1]}" if idx[:-1] else ""
            design += ", along the rod" if com == "rod_com" and p.rod_com_off_axis else ""
            raise ValueError(
                f"RobotParams.{com} (leg {LEG_NAMES[idx[-1]]}{design}): {c[idx]:g} m is outside the body "
                f"[0, {length} = {ell[idx]:g} m]; pass allow_outside_com=True if this is meant"
            )


def _check_platform_com_inside(p: RobotParams) -> None:
    """Refuse a platform centre of mass farther from G than the platform's joints
    (``|platform_com| > platform_radius``; concrete values only)."""
    c, r = p.platform_com, p.platform_radius
    if not (_is_concrete(c) and _is_concrete(r)):
        return
    c, r = np.asarray(c), np.asarray(r)
    d = np.hypot(c[..., 0], c[..., 1])
    bad = d > r
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        design = f" (design {idx})" if idx else ""
        cx, cy = c[idx]
        raise ValueError(
            f"RobotParams.platform_com{design}: ({cx:g}, {cy:g}) m is {d[idx]:g} m from G, outside the "
            f"platform (platform_radius = {np.broadcast_to(r, d.shape)[idx]:g} m); pass "
            "allow_outside_com=True if this is meant"
        )


def _check_design_axes(p: RobotParams) -> None:
    """Every field must have the same leading (design-stack) shape, so that ``jax.vmap`` maps
    over whole designs; a scalar field given three values is a likely mistake, named here."""
    batch = {}
    for name in PARAM_FIELDS:
        shape = tuple(getattr(p, name).shape)
        kind = _FIELD_SPECS[name][0]
        trailing = 0 if kind == "scalar" else 2 if kind == "leg_com" and _off_axis(shape) else 1
        batch[name] = shape[: len(shape) - trailing]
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


def _aux(p: RobotParams):
    return (*(getattr(p, n) for n in STATIC_FIELDS), p.leg)


def _flatten(p: RobotParams):
    return tuple(getattr(p, n) for n in PARAM_FIELDS), _aux(p)


def _flatten_with_keys(p: RobotParams):
    return tuple((jax.tree_util.GetAttrKey(n), getattr(p, n)) for n in PARAM_FIELDS), _aux(p)


def _unflatten(aux, children) -> RobotParams:
    # Bypass __init__/__post_init__: leaves may be tracers, tangents or sentinels.
    obj = object.__new__(RobotParams)
    for name, child in zip(PARAM_FIELDS, children, strict=True):
        object.__setattr__(obj, name, child)
    for name, value in zip((*STATIC_FIELDS, "leg"), aux, strict=True):
        object.__setattr__(obj, name, value)
    return obj


jax.tree_util.register_pytree_with_keys(RobotParams, _flatten_with_keys, _unflatten, _flatten)


def paper_params() -> RobotParams:
    """The paper's robot (Staicu, application section), with the defaults of docs/conventions.md.

    ``l0 = 0.3``, ``r = 0.1``, ``l1 = r sqrt(3)``, ``l2 = 0.2`` (m); ``m1 = 1``, ``m2 = 1.5``,
    ``m3 = 3`` (kg); ``c1 = l1/2``, ``c2 = l2/2``, ``J2 = m2 l2^2/12``, ``J3 = m3 r^2/4``;
    gravity ``(0, -9.81)``; platform centre of mass at G, working modes ``(1, 1, 1)``.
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


def _is_real_array(value) -> bool:
    """``value`` is a (nested sequence of) real number(s) or a real array (no text, None, bools)."""
    if isinstance(value, (str, bytes)) or value is None:
        return False
    try:
        return np.asarray(value).dtype.kind in "iuf"
    except (TypeError, ValueError):
        return False


def with_payload(params: RobotParams, mass, com=(0.0, 0.0), inertia=0.0) -> RobotParams:
    """``params`` with a rigid payload fixed to the platform (parallel-axis theorem).

    ``mass`` (kg), ``com`` (m, the payload's centre of mass from G in the platform frame, like
    ``platform_com``) and ``inertia`` (kg m^2, about the payload's own centre of mass) combine
    with the platform into ``m = m3 + mp``, ``c = (m3 c3 + mp cp) / m`` and ``J = J3 + m3 |c3 -
    c|^2 + Jp + mp |cp - c|^2`` (about the new centre ``c``). Differentiable in all three
    arguments and in ``params``; they broadcast against a stack of designs. Concrete values must
    be finite with ``mass >= 0`` and ``inertia >= 0``.
    """
    for name, value in (("mass", mass), ("com", com), ("inertia", inertia)):
        concrete = not any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree.leaves(value))
        if concrete and not _is_real_array(value):
            raise TypeError(f"with_payload: {name} must be real numbers, got {value!r}")
    com = jnp.asarray(com)
    if com.ndim == 0 or com.shape[-1] != 2:
        raise ValueError(f"with_payload: com must have shape (..., 2) = (cx, cy), got {com.shape}")
    for name, value, nonneg in (("mass", mass, True), ("com", com, False), ("inertia", inertia, True)):
        if _is_concrete(value):
            arr = np.asarray(value, dtype=float)
            if not np.all(np.isfinite(arr)) or (nonneg and np.any(arr < 0)):
                need = "finite and >= 0" if nonneg else "finite"
                raise ValueError(f"with_payload: {name} = {value!r} is not physical; it must be {need}")
    r = params.platform_radius
    if not params.allow_outside_com and _is_concrete(com) and _is_concrete(r):
        d = np.hypot(np.asarray(com)[..., 0], np.asarray(com)[..., 1])
        if np.any(d > np.asarray(r)):
            raise ValueError(
                f"with_payload: com = {np.asarray(com).tolist()} m is {np.max(d):g} m from G, outside the "
                f"platform (platform_radius = {np.max(np.asarray(r)):g} m); a payload reaching beyond the "
                "platform needs params with allow_outside_com=True"
            )
    m3, c3, j3 = params.platform_mass, params.platform_com, params.platform_inertia
    mp, jp = jnp.asarray(mass), jnp.asarray(inertia)
    m = m3 + mp
    c = (m3[..., None] * c3 + mp[..., None] * com) / m[..., None]
    d3, dp = c3 - c, com - c
    j = j3 + m3 * jnp.sum(d3 * d3, -1) + jp + mp * jnp.sum(dp * dp, -1)
    return params.replace(platform_mass=m, platform_com=c, platform_inertia=j)
