"""The loads in linear form: inertial parameters, the load regressor and the base parameters.

Every load of eqs. (10)-(17) is linear in the inertial parameters of the bodies once they are
written as masses, first moments and inertias about the joints (for a fixed geometry, gravity and
motion):

``loads(motion) = Y(motion) @ pi``, ``Y`` of shape ``(..., 21, P)``, ``P = 22``.

The parameter vector ``pi`` (:data:`INERTIAL_PARAMETER_NAMES`, SI units), per leg i = A, B, C
(index ``6 i + k``):

===========  =====================================================  ==========
name         meaning                                                unit
===========  =====================================================  ==========
``m1_i``     slider mass ``slider_mass``                            kg
``m1c1_i``   slider first moment ``m1 c1`` along ``u_i`` from A1    kg m
``m2_i``     rod mass ``rod_mass``                                  kg
``m2c2_i``   rod first moment ``m2 c2`` along the rod from A2       kg m
``m2d2_i``   rod first moment ``m2 d2`` across the rod (left of e)  kg m
``I2_i``     rod inertia about A2, ``J2 + m2 (c2^2 + d2^2)``        kg m^2
===========  =====================================================  ==========

(``c2``, ``d2``: :attr:`~prr3jax.RobotParams.rod_com_along`, ``rod_com_across``), then the
platform (indices 18-21): ``m3`` (``platform_mass``, kg), ``m3cx``, ``m3cy`` (first
moments ``m3 c`` of its centre of mass from G, in the platform frame, kg m) and ``I3`` (inertia
about G, ``J3 + m3 |c|^2``, kg m^2). Linearity, from eq. (10) with these parameters: the slider
wrench about A1 is ``m1 (gamma10 u - g)`` and ``m1c1 u x (gamma10 u - g)``; the rod's about A2
``m2 (gamma10 u - g) + m2c2 (eps21 e_perp - omega21^2 e) - m2d2 (eps21 e + omega21^2 e_perp)``
and ``I2 eps21 + (m2c2 e + m2d2 e_perp) x (gamma10 u - g)``; the platform's about G ``m3 (a_G -
g) + m3 (eps k x c - omega^2 c)`` and ``I3 eps + m3 c x (a_G - g)``; eqs. (11)-(17) are linear
in the wrenches.

:func:`load_regressor` computes ``Y`` exactly as ``jax.jacfwd`` of the loads with respect to
``pi`` (through the virtual-work solve's implicit derivative), at a fixed reference ``pi`` that
does not depend on the params' inertial fields, so ``Y`` depends on the geometry, gravity and
motion only.

Base parameters. Not every parameter changes the loads: the columns of ``Y`` are linearly
dependent, and only combinations (the base parameters) can be identified. Which ones depend on
the rows used:

- Actuator rows (``rows="actuator"``), three groupings per leg. (1) The slider translates along
  its guide and does not turn, so its first moment ``m1c1`` only makes a moment about A1, which
  the guide takes (``m10``): ``m1c1`` is absent from the actuator forces. (2) A point mass at
  A2 can be counted on the slider or on the rod (the two points move together): moving ``mu``
  from the rod to the slider changes ``(m1, m1c1, m2)`` by ``(mu, mu l1, -mu)`` and no actuator
  force, which with (1) leaves only ``m1_i + m2_i``. (3) Likewise a point mass at A3 belongs to
  the rod tip or to the platform: ``(m2, m2c2, I2)_i += mu (1, l2, l2^2)`` with ``(m3, m3 c,
  I3) -= mu (1, sigma_i, r^2)`` (``sigma_i`` the vertex in the platform frame; A3 is on the
  rod's axis, so ``m2d2`` does not change) leaves every actuator force unchanged, so the
  platform's four parameters are identifiable only together with those of the rods. Rank ``22 -
  3 x 3 = 13``: per leg ``m1 + m2``, ``m2c2``, ``m2d2`` and ``I2`` plus the platform's part (the
  numerical names show these groupings, with the platform's parameters added to the rods' with
  geometric coefficients, and ``m3`` with ``I3``).
- All 21 rows. The joint forces ``f21`` and ``f32`` tell on which body of a joint a mass sits
  (they are the forces between the two), and ``m10`` contains ``m1c1 u x g``: every parameter is
  identifiable when gravity is not zero (rank 22); without gravity the slider first moments act on
  no load (the slider does not rotate) and drop out (rank 19).
- Special motions lose more (a pure translation never excites ``I3`` and the platform's first
  moments act only through gravity; a symmetric design moved symmetrically couples the legs).

:func:`base_parameters` finds them numerically for the given rows and motion: the stacked
regressor (NaN samples dropped), its columns scaled to unit norm, an SVD, the rank = the number
of singular values above ``rtol`` times the largest (default ``1e-8``; the regressor is exact to
about 1e-14 relative, so unidentifiable directions sit at 1e-14..1e-16 and identifiable ones of a
real excitation far above 1e-8). The base parameters are the reduced row-echelon form of the row
space, with leading parameters taken in the order of ``pi`` (each parameter that is independent
of the earlier leading ones starts a base parameter; the later dependent ones are added to it
with their coefficients), so that ``Y = Y[..., leading] @ matrix`` and a base parameter reads
``"m1_A + m2_A"``.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from ..core import kinematics as kin
from ..core.compiled import entry
from ..core.dynamics import inverse_dynamics
from ..core.model import LEG_NAMES, RobotParams
from ..core.motion import PlatformMotion
from ..core.results import JointLoads

__all__ = [
    "INERTIAL_PARAMETER_NAMES",
    "INERTIAL_PARAMETER_UNITS",
    "LOAD_NAMES",
    "ROW_SETS",
    "BaseParameters",
    "inertial_parameters",
    "with_inertial_parameters",
    "load_vector",
    "load_regressor",
    "base_parameters",
    "base_parameters_from_regressor",
    "row_indices",
]

_LEG_PARAMS = ("m1", "m1c1", "m2", "m2c2", "m2d2", "I2")
_LEG_UNITS = ("kg", "kg m", "kg", "kg m", "kg m", "kg m^2")
_N_LEG = len(_LEG_PARAMS)
#: Names of the entries of :func:`inertial_parameters`, in order (see the module docstring).
INERTIAL_PARAMETER_NAMES: tuple[str, ...] = tuple(f"{p}_{leg}" for leg in LEG_NAMES for p in _LEG_PARAMS) + (
    "m3",
    "m3cx",
    "m3cy",
    "I3",
)
#: SI unit of each inertial parameter.
INERTIAL_PARAMETER_UNITS: tuple[str, ...] = _LEG_UNITS * 3 + ("kg", "kg m", "kg m", "kg m^2")
N_PARAMS = len(INERTIAL_PARAMETER_NAMES)

#: The 21 loads of :func:`load_vector` / the rows of :func:`load_regressor` (world components).
LOAD_NAMES: tuple[str, ...] = (
    tuple(f"actuator_{leg}" for leg in LEG_NAMES)
    + tuple(f"guide_normal_{leg}" for leg in LEG_NAMES)
    + tuple(f"guide_moment_{leg}" for leg in LEG_NAMES)
    + tuple(f"slider_rod_{leg}{c}" for leg in LEG_NAMES for c in "xy")
    + tuple(f"rod_platform_{leg}{c}" for leg in LEG_NAMES for c in "xy")
)
#: Named row sets for :func:`base_parameters` and :func:`~prr3jax.identify`.
ROW_SETS: dict[str, tuple[int, ...]] = {"actuator": (0, 1, 2), "all": tuple(range(21))}


def inertial_parameters(params: RobotParams) -> jax.Array:
    """The inertial parameter vector ``pi`` ``(..., 22)`` of :data:`INERTIAL_PARAMETER_NAMES`:
    per leg ``m1, m1 c1, m2, m2 c2, m2 d2, J2 + m2 (c2^2 + d2^2)``, then ``m3, m3 cx, m3 cy, J3 +
    m3 |c|^2``."""
    p = kin.check_params(params)
    m1, c1, m2, j2 = p.slider_mass, p.slider_com, p.rod_mass, p.rod_inertia
    c2, d2 = p.rod_com_along, p.rod_com_across
    i2 = j2 + m2 * (c2 * c2 + d2 * d2)
    leg = jnp.stack([m1, m1 * c1, m2, m2 * c2, m2 * d2, i2], axis=-1)  # (..., 3, 6)
    leg = leg.reshape(leg.shape[:-2] + (3 * _N_LEG,))
    m3, c = p.platform_mass, p.platform_com
    j3 = p.platform_inertia + m3 * jnp.sum(c * c, axis=-1)
    platform = jnp.stack([m3, m3 * c[..., 0], m3 * c[..., 1], j3], axis=-1)
    return jnp.concatenate([leg, platform], axis=-1)


def with_inertial_parameters(params: RobotParams, pi) -> RobotParams:
    """The inverse of :func:`inertial_parameters`: ``params`` with the masses, centres of mass and
    inertias that give ``pi`` ``(..., 22)`` (geometry and gravity kept; ``rod_com`` always
    along and across the rod, ``(..., 3, 2)``). Checked like any
    ``RobotParams`` when ``pi`` is concrete (a non-positive mass or inertia about a centre of
    mass raises ``ValueError`` naming the field); traced values pass unchecked."""
    pi = jnp.asarray(pi)
    if pi.shape[-1:] != (N_PARAMS,):
        raise ValueError(f"with_inertial_parameters: expected pi of shape (..., {N_PARAMS}), got {pi.shape}")
    n = 3 * _N_LEG
    leg = pi[..., :n].reshape(pi.shape[:-1] + (3, _N_LEG))
    m1, h1, m2, h2, k2, i2 = (leg[..., k] for k in range(_N_LEG))
    m3, h3, i3 = pi[..., n], pi[..., n + 1 : n + 3], pi[..., n + 3]
    c2, d2 = h2 / m2, k2 / m2
    c3 = h3 / m3[..., None]
    return params.replace(
        slider_mass=m1,
        slider_com=h1 / m1,
        rod_mass=m2,
        rod_com=jnp.stack([c2, d2], axis=-1),
        rod_inertia=i2 - m2 * (c2 * c2 + d2 * d2),
        platform_mass=m3,
        platform_inertia=i3 - m3 * jnp.sum(c3 * c3, axis=-1),
        platform_com=c3,
    )


def load_vector(loads: JointLoads) -> jax.Array:
    """The 21 loads of each pose as one vector ``(..., 21)``, in the order of :data:`LOAD_NAMES`."""
    return jnp.concatenate(
        [loads.actuator, loads.guide_normal, loads.guide_moment]
        + [loads.slider_rod.reshape(loads.slider_rod.shape[:-2] + (6,))]
        + [loads.rod_platform.reshape(loads.rod_platform.shape[:-2] + (6,))],
        axis=-1,
    )


def _reference_pi(dtype) -> jax.Array:
    """The point at which :func:`load_regressor` differentiates: unit masses and inertias, zero
    first moments (any point gives the same ``Y``; a fixed one makes ``Y`` independent of the
    params' inertial fields bit for bit)."""
    leg = np.array([1.0, 0.0, 1.0, 0.0, 0.0, 1.0])
    return jnp.asarray(np.concatenate([leg, leg, leg, [1.0, 0.0, 0.0, 1.0]]), dtype)


@entry(static_argnames=("method", "serial_tol", "parallel_tol"), params=kin.check_params)
def load_regressor(
    params: RobotParams,
    motion: PlatformMotion,
    *,
    method: str = "virtual_work",
    serial_tol: float = kin.SERIAL_TOL,
    parallel_tol: float = kin.PARALLEL_TOL,
) -> jax.Array:
    """The load regressor ``Y`` ``(..., 21, 22)``: ``Y @ inertial_parameters(params)`` equals the
    21 loads (:data:`LOAD_NAMES`, world components) of eqs. (10)-(17) with no external wrench.

    ``Y`` depends on the geometry, gravity and motion only (the params' masses, centres of mass
    and inertias are not used). It is the exact ``jax.jacfwd`` of the loads with respect to ``pi``
    (they are linear in ``pi``), by ``method`` (``"virtual_work"`` or ``"newton_euler"``); pure,
    batched over the motion's leading axes, jit-able and differentiable w.r.t. the geometry.
    Flagged poses (out of reach, singular, non-finite) give NaN rows.
    """
    params = kin.check_params(params)
    dtype = jnp.result_type(params.base_radius, jnp.asarray(motion[0]))
    pi0 = _reference_pi(dtype)

    def loads_of(pi):
        p = with_inertial_parameters(params, pi)
        loads = inverse_dynamics(p, motion, method=method, serial_tol=serial_tol, parallel_tol=parallel_tol)
        return load_vector(loads), loads.flags

    y, flags = jax.jacfwd(loads_of, has_aux=True)(pi0)
    ok = jnp.all(flags == 0, axis=-1)
    return jnp.where(ok[..., None, None], y, jnp.nan)


def row_indices(rows) -> tuple[int, ...]:
    """Row indices (into :data:`LOAD_NAMES`) for ``"actuator"``, ``"all"``, or a sequence of ints
    or load names."""
    if isinstance(rows, str):
        if rows not in ROW_SETS:
            raise ValueError(f"rows: expected 'actuator', 'all' or a list of row indices, got {rows!r}")
        return ROW_SETS[rows]
    out = []
    for r in rows:
        if isinstance(r, str):
            if r not in LOAD_NAMES:
                raise ValueError(f"rows: unknown load {r!r}; expected one of {LOAD_NAMES}")
            out.append(LOAD_NAMES.index(r))
        elif isinstance(r, int | np.integer) and 0 <= int(r) < len(LOAD_NAMES):
            out.append(int(r))
        else:
            raise ValueError(f"rows: expected row indices in 0..20, got {r!r}")
    if not out or len(set(out)) != len(out):
        raise ValueError(f"rows: expected a non-empty list of distinct rows, got {list(rows)}")
    return tuple(out)


@dataclasses.dataclass(frozen=True)
class BaseParameters:
    """Identifiable combinations of the inertial parameters for some rows over some motion.

    ``base = matrix @ pi``; ``matrix`` ``(rank, 22)`` has a 1 at each ``leading`` parameter (its
    reduced row-echelon form), ``names`` reads each row in words (``"m1_A + m2_A"``),
    ``singular_values`` are those of the column-scaled stacked regressor, ``rows`` the load rows.
    For the regressor ``Y`` of those rows, ``Y = Y[..., leading] @ matrix``.
    """

    rank: int
    matrix: np.ndarray
    names: tuple[str, ...]
    leading: tuple[int, ...]
    rows: tuple[int, ...]
    singular_values: np.ndarray
    rtol: float

    def __call__(self, params: RobotParams) -> np.ndarray:
        """The base parameter values of a design, ``matrix @ inertial_parameters(params)``."""
        return np.asarray(inertial_parameters(params)) @ self.matrix.T


def _term(coef: float, name: str, first: bool) -> str:
    sign = "-" if coef < 0 else "+"
    mag = abs(coef)
    text = name if math.isclose(mag, 1.0, rel_tol=1e-9) else f"{mag:.6g} {name}"
    if first:
        return f"-{text}" if sign == "-" else text
    return f" {sign} {text}"


def describe_combination(row: np.ndarray) -> str:
    """A base parameter's combination of inertial parameters as text, e.g. ``m1_A + m2_A``."""
    out = ""
    for k in np.flatnonzero(row):
        out += _term(float(row[k]), INERTIAL_PARAMETER_NAMES[k], not out)
    return out


def stacked_rows(y, rows) -> np.ndarray:
    """``Y[..., rows, :]`` of every sample stacked to ``(n, 22)``, samples with a NaN dropped."""
    y = np.asarray(y)[..., list(rows), :]
    y = y.reshape(-1, len(rows), y.shape[-1])
    keep = np.all(np.isfinite(y), axis=(-1, -2))
    return y[keep].reshape(-1, y.shape[-1])


def check_rtol(rtol) -> float:
    """``rtol`` as a float in (0, 1), or a ``ValueError`` naming it: 0 keeps every direction of a
    rank-deficient regressor (a condition number of ~1e31, estimates that are rounding noise),
    1 or more none."""
    ok = isinstance(rtol, (int, float, np.integer, np.floating)) and not isinstance(rtol, bool)
    if not (ok and math.isfinite(rtol) and 0 < rtol < 1):
        raise ValueError(
            f"rtol: expected a relative singular-value tolerance in (0, 1) (default 1e-8), got {rtol!r}"
        )
    return float(rtol)


def base_parameters_from_regressor(y, rows="actuator", *, rtol: float = 1e-8) -> BaseParameters:
    """:func:`base_parameters` from a regressor ``Y`` ``(..., 21, 22)`` already computed."""
    idx = row_indices(rows)
    rtol = check_rtol(rtol)
    a = stacked_rows(y, idx)
    if a.shape[0] == 0:
        raise ValueError("base_parameters: no finite sample (every pose is flagged)")
    norms = np.linalg.norm(a, axis=0)
    live = norms > rtol * norms.max()
    scale = np.where(live, norms, 1.0)
    _, s, vt = np.linalg.svd(np.where(live, a / scale, 0.0), full_matrices=False)
    rank = int(np.sum(s > rtol * s[0])) if s[0] > 0 else 0
    basis = vt[:rank]  # row space of the scaled regressor, orthonormal rows
    leading: list[int] = []
    for j in range(N_PARAMS):
        if len(leading) == rank:
            break
        trial = basis[:, leading + [j]]
        if np.linalg.svd(trial, compute_uv=False)[-1] > 1e-6:
            leading.append(j)
    rref = np.linalg.solve(basis[:, leading], basis)  # identity on the leading columns
    rref[np.abs(rref) < 1e-9] = 0.0
    rref[:, leading] = np.eye(rank)
    matrix = rref * scale[None, :] / scale[leading][:, None]
    return BaseParameters(
        rank=rank,
        matrix=matrix,
        names=tuple(describe_combination(row) for row in matrix),
        leading=tuple(leading),
        rows=idx,
        singular_values=s,
        rtol=rtol,
    )


def base_parameters(
    params: RobotParams, motion: PlatformMotion, rows="actuator", *, rtol: float = 1e-8
) -> BaseParameters:
    """The base parameters of ``rows`` (``"actuator"``, ``"all"``, or row indices / load names)
    over ``motion``: rank, ``matrix`` (``base = matrix @ pi``), ``names`` in words. Computed by
    an SVD of the stacked column-scaled regressor; singular values below ``rtol`` times the largest
    count as zero (module docstring: which groupings arise and why)."""
    return base_parameters_from_regressor(load_regressor(params, motion), rows, rtol=rtol)
