"""Property-based tests (hypothesis) over random designs and motions.

120 designs x 128 poses (> 10^4 poses in total), drawn over a box that is partly out of reach and
crosses singularities: no exception escapes; where a pose is reachable and away from singularities
every load is finite and the two methods agree; elsewhere the flags say why and the loads are NaN.

Each hypothesis example is a batch of designs (each with its own motion), checked in one call of a
jitted ``vmap``: one program compiled for the whole test, not one call per design.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import prr3jax as pj
from tests.helpers import load_vector

POSES = 128

positive = st.floats(0.05, 20.0, allow_nan=False)
leg_factor = st.tuples(*(st.floats(0.5, 1.6) for _ in range(3)))


#: Working modes of the designs: one per hypothesis example (a stack of designs shares it), two
#: in all, so that the program compiles twice.
MODES = ((1, 1, 1), (-1, 1, -1))


@st.composite
def designs(draw, modes=MODES[0]):
    p = pj.paper_params().as_dict()
    f = lambda: np.array(draw(leg_factor))  # noqa: E731
    g = draw(st.floats(0, 2 * np.pi))
    l1, l2 = p["slider_length"] * f(), p["rod_length"] * f()
    return pj.RobotParams(
        base_radius=p["base_radius"] * draw(st.floats(0.7, 1.3)),
        base_angles=p["base_angles"] + 0.2 * (f() - 1),
        guide_angles=p["guide_angles"] + 0.2 * (f() - 1),
        platform_radius=p["platform_radius"] * draw(st.floats(0.6, 1.5)),
        platform_angles=p["platform_angles"] + 0.2 * (f() - 1),
        slider_length=l1,
        rod_length=l2,
        slider_mass=p["slider_mass"] * f() * draw(positive),
        slider_com=l1 * (f() - 0.5),
        rod_mass=p["rod_mass"] * f() * draw(positive),
        rod_com=np.column_stack([l2 * (f() - 0.5), 0.2 * l2 * (f() - 1)]),  # along, across
        rod_inertia=p["rod_inertia"] * f() * draw(positive),
        platform_mass=draw(positive),
        platform_inertia=p["platform_inertia"] * draw(positive),
        gravity=draw(st.floats(0, 20)) * np.array([np.cos(g), np.sin(g)]),
        platform_com=0.05 * np.array([draw(st.floats(-1, 1)), draw(st.floats(-1, 1))]),
        working_modes=modes,
        allow_outside_com=True,  # centres of mass up to 0.1 l beyond the body
    )


@st.composite
def motions(draw):
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    pose = np.column_stack([rng.uniform(-0.2, 0.2, (POSES, 2)), rng.uniform(-1.2, 1.2, POSES)])
    vel = rng.normal(0, 1, (POSES, 3)) * np.array([0.3, 0.3, 2.0])
    acc = rng.normal(0, 1, (POSES, 3)) * np.array([3.0, 3.0, 20.0])
    wrench = rng.normal(0, 1, (POSES, 3)) * np.array([30.0, 30.0, 3.0])
    return pj.PlatformMotion(pose, vel, acc), wrench


# a batch is one large example: hypothesis' size checks are expected to fire
BATCH_HEALTH = [HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.large_base_example]
DESIGNS_PER_EXAMPLE = 12  # 10 examples x 12 designs: the 120 designs x 128 poses of the docstring


def stack(trees):
    """A list of pytrees with the same structure as one pytree with a leading batch axis."""
    return jax.tree.map(lambda *xs: np.stack(xs), *trees)


@jax.jit
@jax.vmap
def evaluate(params, motion, wrench):
    vw = pj.inverse_dynamics(params, motion, wrench=wrench)
    ne = pj.inverse_dynamics(params, motion, wrench=wrench, method="newton_euler")
    return vw, ne, pj.diagnostics(params, motion.pose), pj.inverse_kinematics(params, motion.pose)


@settings(max_examples=10, deadline=None, suppress_health_check=BATCH_HEALTH, derandomize=True)
@given(
    cases=st.sampled_from(MODES).flatmap(
        lambda modes: st.lists(
            st.tuples(designs(modes), motions()), min_size=DESIGNS_PER_EXAMPLE, max_size=DESIGNS_PER_EXAMPLE
        )
    )
)
def test_loads_are_right_or_flagged(cases):
    params = stack([p for p, _ in cases])
    motion, wrench = stack([m for _, (m, _) in cases]), np.stack([w for _, (_, w) in cases])
    vw, ne, diag, legs = jax.device_get(evaluate(params, motion, wrench))
    assert np.asarray(vw.flags).shape == (DESIGNS_PER_EXAMPLE, POSES, 3)
    flags = np.asarray(vw.flags)
    valid = np.all(flags == 0, axis=-1)
    a, b = load_vector(vw), load_vector(ne)
    # the flags say why: unreachable legs carry the bit, and only those
    np.testing.assert_array_equal((flags & pj.FLAG_UNREACHABLE) > 0, ~np.asarray(legs.reachable))
    # flagged poses are NaN in every load of both methods; valid ones are finite
    assert np.all(np.isnan(a[~valid])) and np.all(np.isnan(b[~valid]))
    assert np.all(np.isfinite(a[valid]))
    # away from singularities the paper's method equals Newton-Euler
    serial = np.nan_to_num(np.asarray(diag.serial_margin), nan=0.0).min(-1)
    well = valid & (serial > 0.05) & (np.nan_to_num(np.asarray(diag.parallel_margin)) > 0.05)
    rel = np.max(np.abs(a - b), -1) / np.maximum(np.max(np.abs(b), -1), 1.0)
    assert well.any(), f"no well-posed pose among {well.size}: the comparison would check nothing"
    assert np.all(rel[well] < 1e-9), f"max relative difference {rel[well].max():.2e}"


ANGLES = {"base_angles", "guide_angles", "platform_angles"}


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    field=st.sampled_from([f for f in pj.PARAM_FIELDS if f != "gravity"]),  # any finite gravity is physical
    value=st.one_of(st.floats(max_value=0.0), st.just(np.nan), st.just(np.inf), st.just(-np.inf)),
    index=st.integers(0, 5),
)
def test_non_physical_parameters_raise_naming_the_field(field, value, index):
    """A shape-correct value of each field with one entry replaced: refused for the right reason,
    naming the field (and the leg); a value that is physical (an angle, a centre of mass at 0, a
    platform centre of mass inside the platform) is taken."""
    params = pj.paper_params()
    bad = np.array(getattr(params, field), dtype=float)
    flat = bad.reshape(-1)
    k = index % flat.size
    flat[k] = value
    leg = f"leg {'ABC'[k]}" if bad.shape == (3,) else None
    if not np.isfinite(value):
        may_be_negative = ANGLES | {"slider_com", "rod_com", "platform_com"}
        reason = "it must be finite" + ("" if field in may_be_negative else " and > 0")
    elif field in ANGLES or (field in ("slider_com", "rod_com") and value == 0.0):
        params.replace(**{field: bad})  # physical
        return
    elif field in ("slider_com", "rod_com"):
        reason = "outside the body"
    elif field == "platform_com":
        if abs(value) <= float(params.platform_radius):
            params.replace(**{field: bad})  # inside the platform
            return
        reason, leg = "outside the platform", None
    else:
        reason = "it must be finite and > 0"
    with pytest.raises(ValueError) as caught:
        params.replace(**{field: bad})
    message = str(caught.value)
    assert message.startswith(f"RobotParams.{field}") and reason in message, message
    assert leg is None or leg in message, message


GRAD_MOTION = pj.paper_motion(np.linspace(0.0, 3.0, 16), "translation")
GRAD_DESIGNS_PER_EXAMPLE = 10  # 3 examples x 10 designs


@jax.jit
@jax.vmap
def masked_objective_grad(params):
    ok = pj.inverse_dynamics(params, GRAD_MOTION).valid  # reachable poses only

    def objective(p):
        loads = pj.inverse_dynamics(p, GRAD_MOTION)
        return jnp.sum(jnp.where(ok[:, None], loads.actuator, 0.0) ** 2)

    return jax.grad(objective)(params)


@settings(max_examples=3, deadline=None, suppress_health_check=BATCH_HEALTH, derandomize=True)
@given(batch=st.lists(designs(), min_size=GRAD_DESIGNS_PER_EXAMPLE, max_size=GRAD_DESIGNS_PER_EXAMPLE))
def test_gradients_finite_for_reachable_designs(batch):
    grads = masked_objective_grad(stack(batch))
    leaves = jax.tree_util.tree_leaves(grads)
    assert len(leaves) == len(pj.PARAM_FIELDS) and all(g.shape[0] == len(batch) for g in leaves)
    assert all(np.all(np.isfinite(np.asarray(g))) for g in leaves)


def test_the_pose_box_exercises_both_branches():
    """The motions drawn above are partly valid and partly flagged (about 1/3 valid for the paper's
    robot), so both branches of the property are exercised."""
    rng = np.random.default_rng(0)
    pose = np.column_stack([rng.uniform(-0.2, 0.2, (4096, 2)), rng.uniform(-1.2, 1.2, 4096)])
    valid = np.all(np.asarray(jax.jit(pj.diagnostics)(pj.paper_params(), pose).flags) == 0, -1)
    assert 0.1 < valid.mean() < 0.9
