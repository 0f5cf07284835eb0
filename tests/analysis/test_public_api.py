"""Every public function of prr3jax, called once at small sizes (the quick tier, README.md): the
core's compiled entry points are tests/core/test_eager.py's table, every other public function
is called here, and the last test checks that the two lists together are the whole public API.

Each call asserts only what needs no reference (shapes, finiteness, a sign, a round trip); the
values are checked against independent references in the full suite (tests/README.md).
"""

from __future__ import annotations

import inspect
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import prr3jax as pj
from tests.core.test_eager import _calls

pytestmark = pytest.mark.quick

PARAMS = pj.paper_params()
T = np.linspace(0.0, 3.0, 7)
MOTION = pj.paper_motion(T, "rotation")
X = Y = np.linspace(-0.02, 0.02, 3)
PHI = np.array([0.0, 0.1])
STIFF = pj.Stiffness(np.full(3, 1e6), np.full(3, 1e7))
FAST_PROBLEM = dict(variables={"rod_length": [0.15, 0.25]}, samples=5)


def finite(tree) -> bool:
    return all(
        np.all(np.isfinite(np.asarray(a))) for a in jax.tree.leaves(tree) if np.asarray(a).dtype.kind == "f"
    )


def _model():
    assert pj.paper_params().rod_length.shape == (3,)
    d = pj.paper_design()
    assert pj.design_params(d).rod_length.shape == (3,)
    assert pj.design_from_params(PARAMS)["rod_length"] == pytest.approx(d["rod_length"])
    p = pj.with_payload(PARAMS, 1.0, (0.01, 0.0), 0.001)
    assert float(pj.moving_mass(p)) > float(pj.moving_mass(PARAMS))
    pi = pj.inertial_parameters(PARAMS)
    back = pj.with_inertial_parameters(PARAMS, pi)
    np.testing.assert_allclose(pj.inertial_parameters(back), pi, rtol=1e-12)
    assert pj.default_tolerances(jnp.float64)[0] > 0 and pj.margin_tolerances(jnp.float64)[0] > 0
    assert float(np.max(pj.rod_stiffness(PARAMS, 2.1e11, 0.01))) > 0
    assert "reach" in pj.describe_flags(pj.FLAG_UNREACHABLE)


def _motions():
    m = pj.motion_from_function(lambda t: jnp.stack([0.01 * t, 0 * t, 0.1 * t], -1), T)
    np.testing.assert_allclose(m.vel[:, 2], 0.1, rtol=1e-12)
    s = pj.motion_from_samples(T, np.asarray(MOTION.pose))
    assert s.pose.shape == (7, 3) and finite(s)
    w = pj.motion_from_waypoints([0.0, 1.0], [[0, 0, 0], [0.01, 0, 0.1]], np.linspace(0, 1, 5))
    assert finite(w) and float(w.pose[-1, 0]) == pytest.approx(0.01)
    assert pj.check_motion(PARAMS, MOTION.pose).serial_margin.shape == (7, 3)


def _maps():
    loads = pj.load_map(PARAMS, X, Y, PHI, progress=False)
    assert loads.loads.actuator.shape[:3] == (3, 3, 2) and finite(loads.loads.actuator)
    assert finite(pj.peak_map(PARAMS, X, Y, PHI, progress=False).actuator)
    assert pj.usable_region(np.ones((3, 3, 2), bool), X, Y).all()
    assert finite(pj.dexterity_map(PARAMS, X, Y, PHI, progress=False).condition)
    r = pj.orientation_range(PARAMS, X, Y, samples=16, bisections=8, progress=False)
    assert np.all(np.asarray(r.lo) < np.asarray(r.hi))
    env = pj.dynamic_envelope(PARAMS, X, Y, PHI, acc_magnitude=1.0, directions=4, progress=False)
    assert finite(env.worst)


def _capability():
    cap = pj.payload_capacity(PARAMS, MOTION.pose[:3], force_limit=100.0)
    assert np.all(np.asarray(cap.payload) > 0)
    acc = pj.acceleration_capability(PARAMS, MOTION.pose[:3], force_limit=100.0)
    assert np.all(np.asarray(acc.isotropic) > 0)
    assert finite(pj.capacity_map(PARAMS, X, Y, PHI, force_limit=100.0, progress=False).payload)
    assert finite(pj.acceleration_map(PARAMS, X, Y, PHI, force_limit=100.0, progress=False).isotropic)


def _stiffness():
    k = pj.stiffness_matrix(PARAMS, MOTION.pose[:2], STIFF)
    assert k.shape == (2, 3, 3) and finite(k)
    w = np.tile([1.0, 0.0, 0.0], (2, 1))
    assert finite(pj.deflection(PARAMS, MOTION.pose[:2], w, STIFF).displacement)
    assert finite(pj.stiffness_map(PARAMS, X, Y, PHI, STIFF, progress=False).displacement)


def _identification():
    motion = pj.paper_motion(np.linspace(0, 3, 40), "translation")
    loads = pj.inverse_dynamics(PARAMS, motion)
    basis = pj.base_parameters(PARAMS, motion)
    res = pj.identify(PARAMS, motion, np.asarray(loads.actuator))
    assert res.basis.rank == basis.rank and res.residual_rms < 1e-6
    exc = pj.excitation_trajectory(
        PARAMS, duration=3.0, harmonics=2, samples=20, steps=2, show_progress=False
    )
    assert exc.condition_after <= exc.condition_before


def _forward():
    law = pj.computed_torque(PARAMS, lambda t: pj.paper_motion(t, "rotation"), 100.0, 20.0)
    sim = pj.simulate_forward(PARAMS, MOTION.pose[0], MOTION.vel[0], jnp.asarray(T[:3]), law)
    assert finite(sim.motion.pose) and bool(np.all(sim.ok))


def _gradients():
    def objective(params, motion):
        return jnp.sum(pj.inverse_dynamics(params, motion).actuator ** 2)

    value, grad = pj.summed_value_and_grad(objective, PARAMS, MOTION, chunk_size=4, progress=False)
    assert float(value) > 0 and finite(grad)


def _design():
    problem = pj.make_problem(**FAST_PROBLEM)
    res = pj.optimize(problem, steps=2, show_progress=False, dense_check=False)
    assert res.optimized["objective"] <= res.initial["objective"] * 1.5
    v = pj.verify_design(problem, problem.initial, rings=2, points=12, phis=3, samples=11)
    assert v["grid"]["workspace_poses"] > 0
    out = pj.sweep(problem, [[0.2], [0.22]])
    assert np.all(np.isfinite(out["objective"]))
    front = pj.pareto_front(problem, 2, steps=2, show_progress=False)
    assert len(front["x"]) == 2


def _export_and_hosts():
    assert "<mujoco" in pj.to_mjcf(PARAMS)
    assert finite(pj.mjcf_state(PARAMS, MOTION).qpos)
    assert list(pj.process_share(5, 0, 1)) == [0, 1, 2, 3, 4]
    assert pj.gather_shares({"a": np.arange(3.0)}, [3])["a"].shape == (3,)
    folder = pj.enable_compilation_cache(os.environ["JAX_COMPILATION_CACHE_DIR"])
    assert folder == os.environ["JAX_COMPILATION_CACHE_DIR"]


GROUPS = {
    "model": (
        _model,
        "paper_params paper_design design_params design_from_params with_payload moving_mass "
        "inertial_parameters with_inertial_parameters default_tolerances margin_tolerances rod_stiffness "
        "describe_flags",
    ),
    "motions": (_motions, "motion_from_function motion_from_samples motion_from_waypoints check_motion"),
    "maps": (_maps, "load_map peak_map usable_region dexterity_map orientation_range dynamic_envelope"),
    "capability": (_capability, "payload_capacity acceleration_capability capacity_map acceleration_map"),
    "stiffness": (_stiffness, "stiffness_matrix deflection stiffness_map"),
    "identification": (_identification, "paper_motion base_parameters identify excitation_trajectory"),
    "forward": (_forward, "computed_torque simulate_forward"),
    "gradients": (_gradients, "summed_value_and_grad"),
    "design": (_design, "make_problem optimize verify_design sweep pareto_front"),
    "export_and_hosts": (
        _export_and_hosts,
        "to_mjcf mjcf_state process_share gather_shares enable_compilation_cache",
    ),
}


@pytest.mark.parametrize("group", GROUPS)
def test_public_functions_run(group):
    GROUPS[group][0]()


def test_every_public_function_is_called_here_or_in_the_eager_table():
    """The groups above, with the entries of tests/core/test_eager.py (compiled and compared with
    the unjitted core there), name every public function exactly."""
    here = {name for _, names in GROUPS.values() for name in names.split()}
    eager = {fn.__name__ for fn, _, _ in _calls(*_eager_case())} & set(pj.__all__)
    public = {n for n in pj.__all__ if callable(getattr(pj, n)) and not inspect.isclass(getattr(pj, n))}
    assert here | eager == public, (public - here - eager, (here | eager) - public)
    for group, (fn, names) in GROUPS.items():  # each group calls what it names
        source = inspect.getsource(fn)
        assert all(f"pj.{n}(" in source for n in names.split()), group


def _eager_case():
    m = pj.PlatformMotion(*(np.asarray(a)[:2] for a in MOTION))
    return PARAMS, m, np.zeros((2, 3))
