"""Stiffness of the 3-PRR robot: how far the platform gives under a static wrench, in the loaded
mode (docs/conventions.md, Stiffness).

The commanded pose ``X0 = (x, y, phi)`` fixes each actuator at its rigid inverse-kinematics
position ``s0_i = lam_i`` (eq. 5). Each actuator is a linear spring along its guide (``k_a``, N/m)
about ``s0_i``, each rod an axial spring (``k_r``, N/m) of rest length ``l2_i`` between ``A2_i``
and ``A3_i``; the joints are ideal, the guides rigid across their axis, the bodies' weights left
out (add them to the wrench). Under a wrench ``W = (Fx, Fy, Mz about G)`` the platform moves to
``X`` and the sliders to ``s``, where the energy ``U = sum_i k_a/2 (s_i - s0_i)^2 + k_r/2 (L_i -
l2_i)^2`` less the work ``W . X`` is stationary:

- slider ``i``: ``k_a (s_i - s0_i) = T_i (e_i . u_i)``, with the rod tension ``T_i = k_r (L_i -
  l2_i)``, ``L_i = |A3_i - A2_i|`` and ``e_i`` the unit vector from ``A2_i`` to ``A3_i``;
- platform: ``W = sum_i T_i j_i``, ``j_i = (e_i, rho_i x e_i)``, ``rho_i = A3_i - G`` (the rows of
  the platform Jacobian ``J_p`` of eq. 7).

:func:`deflection` solves these six equations by Newton's method to rounding level, from ``(X0,
s0)``; its derivative is the implicit one of the balance (``jax.lax.custom_root``), not the
derivative of the iterations. The stiffness matrix is the tangent ``K = dW/dX`` with the sliders
in balance: the Schur complement of the Hessian ``H`` of ``U`` in ``(X, s)`` on the slider block.
Unloaded it is ``sum_i k_eff,i j_i j_i^T``, ``1/k_eff,i = 1/k_r + (e_i . u_i)^2 / k_a``; under load
``H`` gains the geometric terms of the tensions, ``(T_i / L_i) b_i b_i^T`` (the rod's transverse
stiffness, ``b_i`` the gradient of ``A3_i - A2_i`` along the rod's normal) and ``-T_i (e_i .
rho_i)`` on the rotation.

The geometry is computed here from the parameters (the same formulas as eq. 5 and the vertex
formula of ``RobotParams``) because it is needed away from the rigid closure, with rods of any
length; at ``X0`` it is the inverse kinematics' (tested against :func:`~prr3jax.platform_jacobian`).
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..core.arguments import check_batch_shapes, check_params, check_vector3
from ..core.compiled import entry
from ..core.kinematics import FLAG_NONFINITE, Diagnostics, diagnostics, inverse_kinematics
from ..core.model import RobotParams

__all__ = [
    "FLAG_NO_EQUILIBRIUM",
    "FLAG_UNSTABLE",
    "NEWTON_ITERATIONS",
    "NEAR",
    "Stiffness",
    "Deflection",
    "rod_stiffness",
    "check_stiffness",
    "deflection",
    "deflection_with_diagnostics",
    "stiffness_matrix",
    "softest",
]

#: Bit flags of a deflection, beyond those of :func:`~prr3jax.diagnostics` (set on every leg).
FLAG_NO_EQUILIBRIUM = 32  # Newton found no balance near X0 (NEAR), or one where a rod changed working mode
FLAG_UNSTABLE = 64  # the balance found is not a minimum of the energy: buckling-like loss of stiffness
#: Newton iterations at most; a load the robot carries converges in 3 to 6.
NEWTON_ITERATIONS = 40
#: "Near X0": the balance moves G and the platform's vertices (``r dphi``) by at most this fraction
#: of the shortest rod; one farther away is another configuration of the robot, not its deflection.
NEAR = 0.25
#: Newton stops when the residual forces (moments over ``r``) are within this many ``eps`` of
#: ``(max k_r + max k_a) * size + max |W|``, the rounding of the tensions (``size = l0 + r + max(l1 + l2)``).
RESIDUAL_TOL_FACTOR = 16.0


class Stiffness(NamedTuple):
    """Spring rates of the legs (a pytree, differentiable): ``actuator`` ``k_a`` of each slider
    along its guide and ``rod`` ``k_r`` of each rod along its axis, N/m, scalars or ``(3,)`` per
    leg (``(..., 3)`` for a batch)."""

    actuator: jax.Array
    rod: jax.Array


class Deflection(NamedTuple):
    """:func:`deflection`: the exact (nonlinear) balance under a static wrench, batch shape ``(...)``.

    ``displacement`` (..., 3): ``X - X0`` (m, m, rad); ``rod_tension`` (..., 3): ``T_i`` (N,
    positive in tension); ``actuator_force`` (..., 3): the actuator's force on its slider along
    ``u_i``, ``-k_a (s_i - s0_i)`` (the sign of ``JointLoads.actuator``); ``stiffness`` (..., 3,
    3): the tangent ``dW/dX`` at the balance; ``flags`` (..., 3) int32: the commanded pose's
    :func:`~prr3jax.diagnostics` flags and :data:`FLAG_NO_EQUILIBRIUM`, :data:`FLAG_UNSTABLE`
    (every leg). Flagged poses have NaN fields."""

    displacement: jax.Array
    rod_tension: jax.Array
    actuator_force: jax.Array
    stiffness: jax.Array
    flags: jax.Array


def _is_concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


def _positive(name: str, value, what: str) -> jax.Array:
    """``value`` as a float array, checked ``> 0`` and finite where it is concrete."""
    if isinstance(value, bool | str | bytes) or value is None:
        raise TypeError(f"{name}: expected {what}, got {value!r}")
    try:
        arr = jnp.asarray(value)
    except (TypeError, ValueError):
        raise TypeError(f"{name}: expected {what}, got {type(value).__name__}") from None
    if not (jnp.issubdtype(arr.dtype, jnp.floating) or jnp.issubdtype(arr.dtype, jnp.integer)):
        raise TypeError(f"{name}: expected {what}, got dtype {arr.dtype}")
    arr = arr.astype(jnp.result_type(float))
    if _is_concrete(arr):
        a = np.asarray(arr)
        bad = ~(np.isfinite(a) & (a > 0))
        if np.any(bad):
            raise ValueError(f"{name}: expected {what}, got {a[bad].flat[0]!r}")
    return arr


def check_stiffness(stiffness) -> Stiffness:
    """``stiffness`` as a :class:`Stiffness` of float arrays ``(..., 3)``, or an error naming the
    field (values ``> 0`` checked where concrete)."""
    if not isinstance(stiffness, Stiffness):
        raise TypeError(
            f"stiffness: expected prr3jax.Stiffness(actuator, rod) in N/m, got {type(stiffness).__name__}"
        )
    fields = {}
    for name in Stiffness._fields:
        k = _positive(f"stiffness.{name}", getattr(stiffness, name), "a spring rate > 0 [N/m]")
        if k.ndim == 0:
            k = jnp.broadcast_to(k, (3,))
        if k.shape[-1] != 3:
            raise ValueError(
                f"stiffness.{name}: expected a scalar or shape (..., 3) (one per leg), got shape {k.shape}"
            )
        fields[name] = k
    return Stiffness(**fields)


def rod_stiffness(params: RobotParams, youngs_modulus, diameter, wall=None) -> jax.Array:
    """Axial stiffness ``E A / l2`` of each rod (N/m, shape of ``params.rod_length``): a solid round
    rod of ``diameter`` [m] (``A = pi d^2 / 4``) or, with ``wall`` [m], a tube of that outer
    diameter (``A = pi (d^2 - (d - 2 wall)^2) / 4``, ``0 < 2 wall <= d``). ``youngs_modulus`` in Pa
    (steel about 2.1e11, aluminium 7e10)."""
    params = check_params(params)
    e = _positive("youngs_modulus", youngs_modulus, "a Young's modulus > 0 [Pa]")
    d = _positive("diameter", diameter, "a rod diameter > 0 [m]")
    if wall is None:
        area = math.pi * d * d / 4
    else:
        w = _positive("wall", wall, "a wall thickness > 0 [m]")
        if _is_concrete(w) and _is_concrete(d) and np.any(2 * np.asarray(w) > np.asarray(d)):
            raise ValueError(
                f"wall: a tube wall of {np.asarray(w)} m is over half its diameter {np.asarray(d)} m"
            )
        inner = d - 2 * w
        area = math.pi * (d * d - inner * inner) / 4
    return e * area / params.rod_length


# -- the model ----------------------------------------------------------------------------------


class _Legs(NamedTuple):
    """Each leg's points and directions, ``(3, 2)`` vectors and ``(3,)`` scalars, at ``(X, s)``."""

    u: jax.Array  # guide direction
    e: jax.Array  # unit vector A2 -> A3
    rho: jax.Array  # A3 - G
    length: jax.Array  # |A3 - A2|


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _legs(params: RobotParams, pose, s) -> _Legs:
    """``A2_i = A0_i + (s_i + l1_i) u_i`` (the slider at ``s``) and ``A3_i = G + rho_i``, ``rho_i =
    r (cos(phi + gamma_i), sin(phi + gamma_i))`` (eq. 5's points), one design and one pose."""
    alpha, psi = params.guide_angles, params.base_angles
    u = jnp.stack([jnp.cos(alpha), jnp.sin(alpha)], -1)
    a2 = params.base_radius * jnp.stack([jnp.cos(psi), jnp.sin(psi)], -1)
    a2 = a2 + (s + params.slider_length)[:, None] * u
    angle = pose[2] + params.platform_angles
    rho = params.platform_radius * jnp.stack([jnp.cos(angle), jnp.sin(angle)], -1)
    q = pose[:2] + rho - a2
    length = jnp.sqrt(jnp.sum(q * q, -1))
    return _Legs(u, q / length[:, None], rho, length)


def _rows(g: _Legs):
    """``j_i = (e_i, rho_i x e_i)``, the rows of ``J_p`` (3, 3)."""
    return jnp.concatenate([g.e, _cross(g.rho, g.e)[:, None]], -1)


def _balance(params, k: Stiffness, s0, wrench, z):
    """The six equilibrium equations at ``z = (X, s)``: ``sum_i T_i j_i - W`` (platform) and
    ``k_a (s - s0) - T (e . u)`` (sliders); zero at the balance. ``z`` is the gradient of ``U - W.X``."""
    g = _legs(params, z[:3], z[3:])
    tension = k.rod * (g.length - params.rod_length)
    platform = tension @ _rows(g) - wrench
    slider = k.actuator * (z[3:] - s0) - tension * jnp.sum(g.e * g.u, -1)
    return jnp.concatenate([platform, slider])


def _hessian(params, k: Stiffness, z):
    """The Hessian of ``U`` in ``z = (X, s)`` (6, 6), in closed form: ``sum_i k_r a_i a_i^T +
    (T_i / L_i) b_i b_i^T``, plus ``k_a`` on the sliders and ``-sum_i T_i (e_i . rho_i)`` on
    ``phi``, with ``a_i = (e_i, rho_i x e_i, -e_i . u_i)``, ``b_i = (n_i, rho_i . e_i, -n_i . u_i)``
    (the slider entry in column ``3 + i``), ``n_i`` the left normal of ``e_i``: the derivatives of
    ``L_i`` and of the rod's direction."""
    g = _legs(params, z[:3], z[3:])
    tension = k.rod * (g.length - params.rod_length)
    n = jnp.stack([-g.e[:, 1], g.e[:, 0]], -1)
    a = jnp.concatenate([_rows(g), -jnp.diag(jnp.sum(g.e * g.u, -1))], -1)
    b = jnp.concatenate([n, jnp.sum(g.rho * g.e, -1)[:, None], -jnp.diag(jnp.sum(n * g.u, -1))], -1)
    h = (a.T * k.rod) @ a + (b.T * (tension / g.length)) @ b
    h = h + jnp.diag(jnp.concatenate([jnp.zeros(3, h.dtype), k.actuator]))
    return h.at[2, 2].add(-jnp.sum(tension * jnp.sum(g.e * g.rho, -1)))


def _schur(h):
    """``K = H_XX - H_Xs H_ss^-1 H_sX``: the sliders' block ``H_ss`` is diagonal (a slider moves
    only its own rod)."""
    h_xs = h[:3, 3:]
    return h[:3, :3] - (h_xs / jnp.diagonal(h[3:, 3:])) @ h_xs.T


def _adjugate3(m):
    """The adjugate of 3x3 matrices ``(..., 3, 3)`` (``m adj(m) = det(m) I``), in closed form: XLA
    on a CPU runs small batched LAPACK calls one matrix at a time."""
    c = [[None] * 3 for _ in range(3)]
    for i in range(3):
        for j in range(3):
            a, b = [r for r in range(3) if r != i], [q for q in range(3) if q != j]
            minor = m[..., a[0], b[0]] * m[..., a[1], b[1]] - m[..., a[0], b[1]] * m[..., a[1], b[0]]
            c[j][i] = (-1) ** (i + j) * minor  # transposed cofactor
    return jnp.stack([jnp.stack(row, -1) for row in c], -2)


def _inv3(m):
    adj = _adjugate3(m)
    det = jnp.sum(m[..., 0, :] * adj[..., :, 0], -1)
    return adj / det[..., None, None]


def _solve(h, r):
    """``H^-1 r`` for the Hessian of :func:`_hessian` by its diagonal slider block: ``K dX = r_X -
    H_Xs H_ss^-1 r_s``, then ``ds = H_ss^-1 (r_s - H_sX dX)``."""
    h_xs, d = h[:3, 3:], jnp.diagonal(h[3:, 3:])
    dx = _inv3(_schur(h)) @ (r[:3] - h_xs @ (r[3:] / d))
    return jnp.concatenate([dx, (r[3:] - h_xs.T @ dx) / d])


def _positive_definite(h):
    """Whether ``H`` is positive definite, beyond rounding: its diagonal slider block positive and
    the leading minors of ``K`` scaled by its diagonal above ``64 eps`` (Sylvester's criterion)."""
    floor = 64 * jnp.finfo(h.dtype).eps
    k = _schur(h)
    diag = jnp.diagonal(k)
    scale = 1.0 / jnp.sqrt(jnp.abs(diag))
    ks = k * scale[:, None] * scale[None, :]
    minor2 = ks[0, 0] * ks[1, 1] - ks[0, 1] * ks[1, 0]
    det = jnp.sum(ks[0, :] * _adjugate3(ks)[:, 0])
    return jnp.all(jnp.diagonal(h[3:, 3:]) > 0) & jnp.all(diag > 0) & (minor2 > floor) & (det > floor)


def _newton(params, k, s0, wrench, z0, active):
    """Newton's method on :func:`_balance` with the Hessian of :func:`_hessian`, from ``z0``, until
    the residual is at rounding level (:data:`RESIDUAL_TOL_FACTOR`); returns the state and its
    residual, NaN where it did not converge (a float: ``custom_root`` gives its auxiliary output
    a tangent). A pose not ``active`` (flagged) takes no step, so that under ``vmap`` it does not
    hold the others back."""
    size = params.base_radius + params.platform_radius + jnp.max(params.rod_length + params.slider_length)
    # T = k_r (L - l2) keeps L's rounding, eps L, times k_r; each balance sums a few such terms
    floor = (
        RESIDUAL_TOL_FACTOR
        * jnp.finfo(z0.dtype).eps
        * ((jnp.max(k.rod) + jnp.max(k.actuator)) * size + jnp.max(jnp.abs(wrench)))
    )
    scale = jnp.concatenate([jnp.ones(2), params.platform_radius[None] ** -1, jnp.ones(3)])

    def size_of(r):  # moments per platform radius: forces
        return jnp.max(jnp.abs(r * scale))

    def body(carry):
        z, r, i = carry
        z = z - _solve(_hessian(params, k, z), r)
        return z, _balance(params, k, s0, wrench, z), i + 1

    def going(carry):
        _, r, i = carry
        return (i < NEWTON_ITERATIONS) & (size_of(r) > floor)  # a NaN residual stops

    r0 = jnp.where(active, _balance(params, k, s0, wrench, z0), 0.0)
    z, r, _ = jax.lax.while_loop(going, body, (z0, r0, 0))
    residual = size_of(r)
    return z, jnp.where(residual <= floor, residual, jnp.nan)


def _tangent_solve(g, y):
    return jnp.linalg.solve(jax.jacobian(g)(y), y)


def _one(params, pose, wrench, k, serial_tol, parallel_tol, loaded: bool):
    """One design, one pose: the balance (``loaded``) or the commanded state, the tangent and flags."""
    diag = diagnostics(params, pose, serial_tol=serial_tol, parallel_tol=parallel_tol)
    finite = jnp.all(jnp.isfinite(pose)) & jnp.all(jnp.isfinite(wrench))
    s0 = inverse_kinematics(params, pose).lam
    ok = jnp.all(diag.flags == 0) & finite
    safe_s0 = jnp.where(ok, s0, 0.0)
    z0 = jnp.concatenate([jnp.where(ok, pose, 0.0), safe_s0])
    flags = diag.flags | jnp.where(finite, 0, FLAG_NONFINITE)  # a bad wrench too
    if loaded:

        def solve(f, z):
            return _newton(params, k, safe_s0, wrench, z, ok)

        z, residual = jax.lax.custom_root(
            lambda z: _balance(params, k, safe_s0, wrench, z), z0, solve, _tangent_solve, has_aux=True
        )
        # the same working mode as the commanded pose: no rod snapped through its guide
        g = _legs(params, z[:3], z[3:])
        same_mode = jnp.all(jnp.sign(jnp.sum(g.e * g.u, -1)) == jnp.asarray(params.working_modes, z.dtype))
        moved = jnp.abs((z[:3] - z0[:3]) * jnp.asarray([1.0, 1.0, 1.0]).at[2].set(params.platform_radius))
        near = jnp.max(moved) <= NEAR * jnp.min(params.rod_length)
        found = ~jnp.isnan(jax.lax.stop_gradient(residual)) & same_mode & near & jnp.all(jnp.isfinite(z))
        flags = flags | jnp.where(ok & ~found, FLAG_NO_EQUILIBRIUM, 0)
    else:
        z = z0
    h = _hessian(params, k, z)
    # a stable balance is a minimum of U - W.X: H positive definite
    unstable = ~_positive_definite(h)
    flags = flags | jnp.where((flags == 0) & unstable, FLAG_UNSTABLE, 0)
    g = _legs(params, z[:3], z[3:])
    tension = k.rod * (g.length - params.rod_length)
    good = jnp.all(flags == 0)
    nan = lambda a: jnp.where(good, a, jnp.nan)  # noqa: E731
    result = Deflection(
        displacement=nan(z[:3] - pose),
        rod_tension=nan(tension),
        actuator_force=nan(-k.actuator * (z[3:] - safe_s0)),
        stiffness=nan(_schur(h)),
        flags=flags.astype(jnp.int32),
    )
    return result, diag._replace(flags=flags.astype(jnp.int32))


def _check_wrench(wrench):
    if wrench is None:
        return None
    return check_vector3("wrench", wrench)


def deflection_with_diagnostics(
    params, pose, wrench, stiffness, *, serial_tol=None, parallel_tol=None, loaded: bool = True
) -> tuple[Deflection, Diagnostics]:
    """:func:`deflection` (``loaded``) or the unloaded state, with the commanded pose's
    :class:`~prr3jax.Diagnostics` (its flags carrying the stiffness flags), for any batch: ``pose``,
    ``wrench``, the designs (``params.base_radius.shape``) and the spring rates broadcast together.
    Unchecked: the public routines and the maps check first."""
    wrench = jnp.zeros(3, pose.dtype) if wrench is None else wrench.astype(pose.dtype)
    design = jnp.shape(params.base_radius)
    batch = check_batch_shapes("pose", pose.shape[:-1], "wrench", wrench.shape[:-1])
    batch = check_batch_shapes("params (a stack of designs)", design, "pose and wrench", batch)
    for name in Stiffness._fields:
        batch = check_batch_shapes(
            f"stiffness.{name}", getattr(stiffness, name).shape[:-1], "the poses", batch
        )
    one = functools.partial(_one, serial_tol=serial_tol, parallel_tol=parallel_tol, loaded=loaded)
    if not batch:
        return one(params, pose, wrench, stiffness)
    count = math.prod(batch)
    spread = lambda a, lead: jnp.broadcast_to(a, batch + a.shape[lead:]).reshape((count,) + a.shape[lead:])  # noqa: E731
    flat_params = jax.tree.map(lambda a: spread(a, len(design)), params)
    flat_k = jax.tree.map(lambda a: spread(a, a.ndim - 1), stiffness)
    out = jax.vmap(one)(flat_params, spread(pose, pose.ndim - 1), spread(wrench, wrench.ndim - 1), flat_k)
    return jax.tree.map(lambda a: a.reshape(batch + a.shape[1:]), out)


_CHECKS = dict(params=check_params, pose=functools.partial(check_vector3, "pose"), stiffness=check_stiffness)


@entry(
    static_argnames=("serial_tol", "parallel_tol"),
    wrench=functools.partial(check_vector3, "wrench"),
    **_CHECKS,
)
def deflection(
    params: RobotParams, pose, wrench, stiffness: Stiffness, *, serial_tol=None, parallel_tol=None
) -> Deflection:
    """How far the platform gives under the static wrench ``W = (Fx, Fy, Mz about G)`` [N, N m]
    at the commanded pose ``X0`` (docs/conventions.md, Stiffness): the exact balance of the springs
    ``stiffness`` (:class:`Stiffness`) by Newton's method to rounding level, batched over ``pose``,
    ``wrench``, stacked designs and spring rates (broadcast together). Differentiable in every
    argument by the implicit function theorem. Flags (:data:`FLAG_NO_EQUILIBRIUM`,
    :data:`FLAG_UNSTABLE` and those of :func:`~prr3jax.diagnostics` at ``X0``, tolerances as
    there) make the pose's fields NaN."""
    return deflection_with_diagnostics(
        params, pose, wrench, stiffness, serial_tol=serial_tol, parallel_tol=parallel_tol
    )[0]


@entry(static_argnames=("serial_tol", "parallel_tol"), wrench=_check_wrench, **_CHECKS)
def stiffness_matrix(
    params: RobotParams, pose, stiffness: Stiffness, wrench=None, *, serial_tol=None, parallel_tol=None
) -> jax.Array:
    """The stiffness ``K = dW/dX`` (..., 3, 3) [N/m, N/rad; N m/m, N m/rad] at the commanded pose
    (``wrench`` None: unloaded, ``sum_i k_eff,i j_i j_i^T``) or at the balance under ``wrench``
    (:func:`deflection`); NaN at flagged poses. Symmetric: ``W`` is the gradient of the energy."""
    out = deflection_with_diagnostics(
        params,
        pose,
        wrench,
        stiffness,
        serial_tol=serial_tol,
        parallel_tol=parallel_tol,
        loaded=wrench is not None,
    )[0]
    return out.stiffness


def softest(k):
    """From ``K`` (..., 3, 3): the translational stiffness (the smallest eigenvalue of the inverse
    of the compliance's translational block, N/m), its direction (..., 2) (unit, ``x >= 0``), and
    the rotational stiffness ``1 / C_phiphi`` (N m/rad), ``C = K^-1``; in closed form."""
    c = _inv3(k)
    a, b, d = c[..., 0, 0], c[..., 0, 1], c[..., 1, 1]
    # the softest direction is the compliance block's largest eigenvector, at angle theta
    theta = 0.5 * jnp.arctan2(2 * b, a - d)
    largest = 0.5 * (a + d) + jnp.sqrt(0.25 * (a - d) ** 2 + b * b)
    direction = jnp.stack([jnp.cos(theta), jnp.sin(theta)], -1)
    sign = jnp.where(direction[..., :1] < 0, -1.0, 1.0)
    return 1.0 / largest, direction * sign, 1.0 / c[..., 2, 2]
