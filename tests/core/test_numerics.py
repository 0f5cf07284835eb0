"""Silent wrong answers (issue 13, items 1-3): overflow, the Newton-Euler gradient at a parallel
singularity, and tolerances that follow the dtype's precision."""

import math
import os
import pathlib
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import prr3jax as pj
from tests.helpers import load_vector, load_vector_jnp

PARAMS = pj.paper_params()
ZERO = jnp.zeros((1, 3))
#: a parallel-singular pose of the paper's robot (issue 13, item 2)
PARALLEL_POSE = jnp.array([[-0.225, -0.1, -1.2607523938353382]])


def _as32(tree):
    return jax.tree.map(lambda a: jnp.asarray(a).astype(jnp.float32), tree)


def _with_rod_length(value):
    fields = PARAMS.as_dict()
    fields["rod_length"] = np.full(3, value)
    return pj.RobotParams(**fields)


def _finite_grads(tree) -> bool:
    return all(bool(jnp.all(jnp.isfinite(g))) for g in jax.tree.leaves(tree))


@jax.jit
def _loads(params, motion):
    return pj.inverse_dynamics(params, motion)


_diagnostics = jax.jit(pj.diagnostics)


@jax.jit
def _loads_ne(params, motion):
    return pj.inverse_dynamics(params, motion, method="newton_euler")


def _eager(params, motion):
    """The loads computed op by op (``jax.disable_jit``), as eager calls ran before the library
    compiled its entry points (issue 9): a plain ``pj.inverse_dynamics`` call runs the library's
    own ``jax.jit``, the same program as ``_loads``, so only this one rounds differently."""
    with jax.disable_jit():
        return pj.inverse_dynamics(params, motion)


def _assert_non_finite_loads_are_flagged(values, flags):
    """Per pose (legs last, loads on the axes after the grid): any non-finite load => a flag."""
    values, flags = np.asarray(values), np.asarray(flags)
    bad = ~np.all(np.isfinite(values.reshape(flags.shape[:-1] + (-1,))), axis=-1)
    unflagged = bad & np.all(flags == 0, axis=-1)
    assert not np.any(unflagged), f"{int(unflagged.sum())} poses with non-finite loads and flags 0"


# -- item 1: overflow ---------------------------------------------------------------------------


def test_overflow_is_flagged_eagerly_under_jit_and_by_check_motion():
    """vel = 1e200 gave NaN loads with flags 0, valid True, and check_motion passed: op by op,
    through the entry point, and under a user's jit, for both methods."""
    motion = pj.PlatformMotion(ZERO, jnp.array([[1e200, 0.0, 0.0]]), ZERO)
    calls = (_eager, pj.inverse_dynamics, _loads, _loads_ne)
    for loads in (fn(PARAMS, motion) for fn in calls):
        np.testing.assert_array_equal(np.asarray(loads.flags), [[pj.FLAG_OVERFLOW] * 3])
        assert not bool(loads.valid[0]) and np.all(np.isnan(load_vector(loads)))
    assert "overflow" in pj.describe_flags(pj.FLAG_OVERFLOW)
    with pytest.raises(pj.WorkspaceError, match="overflow") as err:
        pj.check_motion(PARAMS, motion)
    assert err.value.sample == (0,)
    # large but representable rates stay valid and finite
    fine = pj.PlatformMotion(ZERO, jnp.array([[1e100, 0.0, 0.0]]), ZERO)
    assert bool(_loads(PARAMS, fine).valid[0]) and np.all(np.isfinite(load_vector(_loads(PARAMS, fine))))
    pj.check_motion(PARAMS, fine)


def test_every_non_finite_load_carries_a_flag_for_huge_rates_and_accelerations():
    scale = jnp.logspace(100, 308, 53)
    pose = jnp.zeros((53, 3))
    huge = scale[:, None] * jnp.array([1.0, -0.5, 0.9])
    for vel, acc in ((huge, pose), (pose, huge)):
        motion = pj.PlatformMotion(pose, vel, acc)
        for fn in (_loads, _loads_ne):
            loads = fn(PARAMS, motion)
            _assert_non_finite_loads_are_flagged(load_vector(loads), loads.flags)
            flagged = np.any(np.asarray(loads.flags) & pj.FLAG_OVERFLOW, axis=-1)
            assert flagged.any() and not flagged[0]  # the overflow is reached, the smallest fits


def test_maps_flag_overflow():
    x = np.linspace(-0.1, 0.1, 9)
    phi = np.linspace(-0.5, 0.5, 5)
    m = pj.load_map(PARAMS, x, x, phi, vel=(1e200, 0, 0), progress=False)
    _assert_non_finite_loads_are_flagged(m.loads.actuator, m.diagnostics.flags)
    np.testing.assert_array_equal(np.asarray(m.loads.flags), np.asarray(m.diagnostics.flags))
    assert np.any(np.asarray(m.diagnostics.flags) & pj.FLAG_OVERFLOW)
    assert not np.any(np.isfinite(np.asarray(pj.peak_map(PARAMS, x, x, phi, vel=(1e200, 0, 0)).actuator)))
    env = pj.dynamic_envelope(PARAMS, x, x, phi, acc_magnitude=1e300, progress=False)
    _assert_non_finite_loads_are_flagged(env.actuator, env.diagnostics.flags)
    env = pj.dynamic_envelope(PARAMS, [0.0], [0.0], [0.0], acc_magnitude=1e308, directions=4, progress=False)
    np.testing.assert_array_equal(np.asarray(env.diagnostics.flags), [[[[pj.FLAG_OVERFLOW] * 3]]])
    assert np.all(np.isnan(np.asarray(env.actuator)))


# -- items 1 and 2: gradients at flagged poses ----------------------------------------------------


def _masked(method):
    def objective(params, motion):
        loads = pj.inverse_dynamics(params, motion, method=method)
        return jnp.sum(jnp.where(loads.valid[:, None], load_vector_jnp(loads), 0.0) ** 2)

    return objective


_MASKED = {m: _masked(m) for m in pj.METHODS}
_GRAD = {m: jax.jit(jax.grad(_MASKED[m], argnums=(0, 1))) for m in pj.METHODS}


def test_masked_gradients_are_finite_at_parallel_singular_and_overflowing_poses():
    """A parallel-singular pose (the Newton-Euler gradient was NaN for base_radius: the solve of a
    singular 21x21 matrix) and an overflowing one (vel = 1e200) beside a valid pose: the gradient
    of the objective masked by ``loads.valid`` is finite under jit for both methods, the same for
    both, and equal to that of the valid pose alone; also through summed_value_and_grad."""
    pose = jnp.concatenate([PARALLEL_POSE, jnp.array([[0.0, 0.0, 0.0], [0.01, -0.02, 0.1]])])
    vel = jnp.array([[0.1, 0.1, 0.1], [1e200, 0.0, 0.0], [0.1, -0.2, 0.5]])
    acc = jnp.array([[1.0, 1.0, 1.0], [0.0, 0.0, 0.0], [1.0, 2.0, -3.0]])
    motion = pj.PlatformMotion(pose, vel, acc)
    flags = np.asarray(_loads_ne(PARAMS, motion).flags)
    np.testing.assert_array_equal(flags, [[pj.FLAG_PARALLEL] * 3, [pj.FLAG_OVERFLOW] * 3, [0] * 3])
    vw, ne = (_GRAD[m](PARAMS, motion) for m in pj.METHODS)
    assert _finite_grads(vw) and _finite_grads(ne) and float(jnp.abs(ne[0].base_radius)) > 0
    np.testing.assert_array_equal(np.asarray(ne[1].vel[:2]), 0.0)
    for a, b in zip(jax.tree.leaves(ne), jax.tree.leaves(vw), strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-8, atol=1e-8)
    # the valid pose alone, three times (the compiled program of three poses): three times its gradient
    alone = _GRAD["virtual_work"](PARAMS, pj.PlatformMotion(*(jnp.repeat(a[2:], 3, axis=0) for a in motion)))
    for a, b in zip(jax.tree.leaves(vw[0]), jax.tree.leaves(alone[0]), strict=True):
        np.testing.assert_allclose(3 * np.asarray(a), np.asarray(b), rtol=1e-10, atol=3e-9)
    value, grads = pj.summed_value_and_grad(_MASKED["newton_euler"], PARAMS, motion, chunk_size=3)
    assert _finite_grads(grads)
    np.testing.assert_allclose(float(grads.base_radius), float(ne[0].base_radius), rtol=1e-10)


# -- item 3: tolerances from the dtype ------------------------------------------------------------


def test_default_tolerances_follow_the_dtype():
    for dtype in (jnp.float32, jnp.float64):
        root = math.sqrt(float(jnp.finfo(dtype).eps))
        assert pj.default_tolerances(dtype) == pytest.approx((64 * root, root))
    serial32, parallel32 = pj.default_tolerances(jnp.float32)
    assert 0.01 < serial32 < 0.05 and 1e-4 < parallel32 < 1e-3
    # None and the explicit rule flag the same poses, in float32 too
    pose = jnp.array([[0.0, 0.0, 0.0], [-0.15, -0.145, -0.7]])
    for p, q in ((PARAMS, pose), (_as32(PARAMS), pose.astype(jnp.float32))):
        serial, parallel = pj.default_tolerances(q.dtype)
        a = pj.diagnostics(p, q)
        b = pj.diagnostics(p, q, serial_tol=serial, parallel_tol=parallel)
        np.testing.assert_array_equal(np.asarray(a.flags), np.asarray(b.flags))


def test_near_serial_pose_of_the_issue_is_flagged_eagerly_and_under_jit():
    """rod_length = 0.15 + 1 ulp: the rotation example ends at u.e = 2.5e-8 (rounding noise; jit
    gave -2.2e6 N, eager -1.6e6 N, both with flags 0). Op by op and through the entry point."""
    params = _with_rod_length(0.15000000000000002)
    motion = pj.paper_motion(jnp.array([0.0, 3.0]), "rotation")
    assert float(jnp.min(pj.diagnostics(params, motion.pose[1]).serial_margin)) < 1e-7
    eager = _eager(params, motion)
    jitted = _loads(params, motion)
    for loads in (eager, pj.inverse_dynamics(params, motion)):
        np.testing.assert_array_equal(np.asarray(loads.flags), np.asarray(jitted.flags))
    assert bool(eager.valid[0]) and np.all(np.asarray(eager.flags[1]) & pj.FLAG_SERIAL)
    assert np.all(np.isnan(load_vector(jitted)[1]))
    with pytest.raises(pj.WorkspaceError, match="serial"):
        pj.check_motion(params, motion)


def _serial_path(n=400):
    """Poses (0, 0, phi) approaching the reach boundary phi* of rod_length 0.15 from inside, with
    u.e from about 0.5 down to 1e-8, and the paper's rotation rates (vel at t = 1.5 s, acc at 3 s)."""
    params = _with_rod_length(0.15)
    lo, hi = 0.4, 0.6
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        ok = bool(jnp.all(pj.inverse_kinematics(params, jnp.array([0.0, 0.0, mid])).reachable))
        lo, hi = (mid, hi) if ok else (lo, mid)
    pose = np.zeros((n, 3))
    pose[:, 2] = lo - np.logspace(-15, -1, n)
    rates = pj.paper_motion(jnp.array([1.5, 3.0]), "rotation")
    vel = np.broadcast_to(np.asarray(rates.vel[0]), pose.shape)
    acc = np.broadcast_to(np.asarray(rates.acc[1]), pose.shape)
    return params, pj.PlatformMotion(pose, vel, acc)


def _relative(a, b):
    """Per pose: max |a - b| over the 21 loads, relative to the largest load of ``b``."""
    return np.max(np.abs(a - b), axis=-1) / np.max(np.abs(b), axis=-1)


def test_rounding_noise_next_to_a_serial_singularity_is_flagged_in_float64_and_float32():
    """Unflagged poses keep their loads to 1 % (op by op against jit; float32 against float64 at
    the same poses), op by op and jit flag the same poses, and the flags are where u.e is at or below
    the dtype rule. The old default 1e-9 left poses with 40 % noise valid in float64."""
    params, motion = _serial_path()
    params32, motion32 = _as32(params), _as32(motion)
    ref32 = _loads(params, pj.PlatformMotion(*(np.asarray(a, np.float64) for a in motion32)))
    for p, m in ((params, motion), (params32, motion32)):
        eager, jitted = _eager(p, m), _loads(p, m)
        e_flags, j_flags = np.asarray(eager.flags), np.asarray(jitted.flags)
        # within rounding of the reach boundary (disc = 0 +- noise) one may call a leg out of
        # reach and the other serial-singular: both flag it; elsewhere the flags are identical
        np.testing.assert_array_equal(e_flags != 0, j_flags != 0)
        both = ((e_flags | j_flags) & pj.FLAG_UNREACHABLE) == 0
        np.testing.assert_array_equal(e_flags[both], j_flags[both])
        ok = np.asarray(jitted.valid)
        ue = np.asarray(_diagnostics(p, m.pose).serial_margin)
        serial = np.asarray(jitted.flags) & pj.FLAG_SERIAL > 0
        np.testing.assert_array_equal(serial, ue <= pj.default_tolerances(ue.dtype)[0])
        assert serial.any() and ok.sum() > 50
        a, b = load_vector(eager)[ok], load_vector(jitted)[ok]
        assert np.max(_relative(a, b)) < 1e-2
        if p is params32:
            assert np.max(_relative(b.astype(np.float64), load_vector(ref32)[ok])) < 1e-2


def _parallel_curve():
    """2001 float32 poses across the parallel-singular curve through PARALLEL_POSE."""
    pose = np.zeros((2001, 3), np.float32)
    pose[:, :2] = np.asarray(PARALLEL_POSE[0, :2])
    pose[:, 2] = float(PARALLEL_POSE[0, 2]) + np.linspace(-0.02, 0.02, 2001)
    vel = np.broadcast_to(np.float32([0.05, -0.05, 0.5]), pose.shape)
    acc = np.broadcast_to(np.float32([0.3, 0.2, 2.0]), pose.shape)
    return pj.PlatformMotion(pose, vel, acc)


def test_float32_parallel_singular_curve_is_flagged_and_both_methods_agree():
    """In float32 none of these poses was flagged; forces reached 1e8 N and the methods differed
    by 10 %. Now the poses within sqrt(eps) of the curve are flagged, op by op and jit agree on
    which, and the loads of the others agree with float64 and between the methods to 1 %."""
    motion32 = _parallel_curve()
    params32 = _as32(PARAMS)
    motion64 = pj.PlatformMotion(*(np.asarray(a, np.float64) for a in motion32))
    vw, ne = _loads(params32, motion32), _loads_ne(params32, motion32)
    eager = _eager(params32, motion32)
    np.testing.assert_array_equal(np.asarray(eager.flags), np.asarray(vw.flags))
    np.testing.assert_array_equal(np.asarray(ne.flags), np.asarray(vw.flags))
    ok = np.asarray(vw.valid)
    assert 0 < (~ok).sum() < 100
    assert np.all(np.asarray(vw.flags)[~ok] == pj.FLAG_PARALLEL)
    ref = load_vector(_loads(PARAMS, motion64))[ok]
    a, b = load_vector(vw)[ok].astype(np.float64), load_vector(ne)[ok].astype(np.float64)
    assert np.max(_relative(a, ref)) < 1e-2 and np.max(_relative(b, ref)) < 1e-2
    # float64 flags the singular pose too, eagerly and under jit
    still = pj.PlatformMotion(PARALLEL_POSE, ZERO, ZERO)
    for loads in (_eager(PARAMS, still), _loads(PARAMS, still)):
        np.testing.assert_array_equal(np.asarray(loads.flags), [[pj.FLAG_PARALLEL] * 3])


#: float32 as a user who never enables float64 runs it (JAX's default, float64 off): the loads of the
#: paper's translation example, the parallel-singular curve (both methods) and the serial path.
_FLOAT32_SCRIPT = textwrap.dedent(
    """
    import sys
    import warnings

    import jax
    import numpy as np

    import prr3jax as pj
    from tests.helpers import load_vector

    warnings.simplefilter("always")
    with warnings.catch_warnings(record=True) as caught:
        assert not jax.config.jax_enable_x64
        inp, out = np.load(sys.argv[1]), {}
        paper = pj.paper_params()
        translation = pj.paper_motion(np.linspace(0.0, 3.0, 61), "translation")
        serial = pj.RobotParams(**{k[7:]: inp[k] for k in inp.files if k.startswith("serial_")})
        curve = pj.PlatformMotion(*inp["curve"])
        path = pj.PlatformMotion(*inp["path"])
        loads = {
            "translation": pj.inverse_dynamics(paper, translation),
            "curve_vw": pj.inverse_dynamics(paper, curve),
            "curve_ne": pj.inverse_dynamics(paper, curve, method="newton_euler"),
            "path": pj.inverse_dynamics(serial, path),
        }
        for name, value in loads.items():
            out[name], out[name + "_flags"] = load_vector(value), np.asarray(value.flags)
            out[name + "_valid"] = np.asarray(value.valid)
        out["translation_motion"] = np.stack([np.asarray(a) for a in translation])
        out["path_margin"] = np.asarray(pj.diagnostics(serial, path.pose).serial_margin)
        out["tolerances"] = np.asarray(pj.default_tolerances(loads["path"].actuator.dtype))
        leaves = jax.tree.leaves((paper, translation, serial, list(loads.values())))
        out["float_dtypes"] = np.array(sorted({str(a.dtype) for a in leaves if a.dtype.kind == "f"}))
    out["warnings"] = np.array([str(w.message) for w in caught] + [""])
    np.savez(sys.argv[2], **out)
    """
)


def test_float32_checks_hold_with_float64_off(tmp_path):
    """The float32 checks above, in a process with float64 off (JAX's default, which the test
    session switches on): every float is float32, no float64 request is truncated with a warning,
    and the translation example (1e-4), the parallel-singular curve and the serial path (flags by
    the dtype rule, unflagged loads to 1 %) hold against float64 here at the same inputs."""
    params, path = _serial_path()
    params32, path32, curve32 = _as32(params), _as32(path), _parallel_curve()
    inputs = {"serial_" + k: np.asarray(v) for k, v in params32.as_dict().items()}
    inputs["curve"] = np.stack([np.asarray(a) for a in curve32])
    inputs["path"] = np.stack([np.asarray(a) for a in path32])
    np.savez(tmp_path / "in.npz", **inputs)
    env = dict(os.environ, JAX_ENABLE_X64="0")
    root = pathlib.Path(__file__).resolve().parents[2]
    proc = subprocess.run(
        [sys.executable, "-c", _FLOAT32_SCRIPT, str(tmp_path / "in.npz"), str(tmp_path / "out.npz")],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = np.load(tmp_path / "out.npz")
    assert list(out["float_dtypes"]) == ["float32"]
    assert not [w for w in out["warnings"] if "float64" in w or "x64" in w], out["warnings"]
    as64 = lambda a: pj.PlatformMotion(*np.asarray(a, np.float64))  # noqa: E731
    # the paper's translation example
    ref = load_vector(_loads(PARAMS, as64(out["translation_motion"])))
    assert np.max(np.abs(out["translation"] - ref)) / np.max(np.abs(ref)) < 1e-4
    # the parallel-singular curve: flagged near the curve, the same flags for both methods
    flags = out["curve_vw_flags"]
    np.testing.assert_array_equal(out["curve_ne_flags"], flags)
    ok = out["curve_vw_valid"]
    np.testing.assert_array_equal(out["curve_ne_valid"], ok)
    assert 0 < (~ok).sum() < 100 and np.all(flags[~ok] == pj.FLAG_PARALLEL)
    ref = load_vector(_loads(PARAMS, as64(inputs["curve"])))[ok]
    for method in ("vw", "ne"):
        assert np.max(_relative(out["curve_" + method][ok].astype(np.float64), ref)) < 1e-2
    # the serial path: flags where u.e is at or below float32's rule
    assert tuple(out["tolerances"]) == pytest.approx(pj.default_tolerances(jnp.float32))
    serial = (out["path_flags"] & pj.FLAG_SERIAL) > 0
    np.testing.assert_array_equal(serial, out["path_margin"] <= out["tolerances"][0])
    ok = out["path_valid"]
    assert serial.any() and ok.sum() > 50
    ref = load_vector(_loads(params, as64(inputs["path"])))[ok]
    assert np.max(_relative(out["path"][ok].astype(np.float64), ref)) < 1e-2


def test_maps_and_checks_use_the_dtype_rule():
    """load_map, peak_map and check_motion flag what inverse_dynamics flags by default."""
    params = _with_rod_length(0.15000000000000002)
    pose = pj.paper_motion(jnp.array([3.0]), "rotation").pose
    x, y, phi = (np.asarray(pose[0, k : k + 1]) for k in range(3))
    m = pj.load_map(params, x, y, phi, progress=False, margin=0.0)  # margin 0: the dtype rule
    assert np.all(np.asarray(m.diagnostics.flags) & pj.FLAG_SERIAL)
    assert not bool(np.asarray(pj.peak_map(params, x, y, phi, margin=0.0).reachable).any())
    with pytest.raises(pj.WorkspaceError, match="serial"):
        pj.check_motion(params, pose)
