"""Workspace load maps (issue 4): values, masks, chunking, devices, designs, envelope, CLI.

Expected values come from the public per-pose API (``inverse_dynamics``, ``inverse_kinematics``),
jitted so that they are compiled like the map.
"""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
import textwrap
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import prr3jax as pj
from prr3jax.cli.main import main

# One grid shape for most tests, so the compiled chunk is reused.
X = np.linspace(-0.18, 0.18, 23)
Y = np.linspace(-0.14, 0.2, 19)
PHI = np.radians([-12.0, 0.0, 9.0])
VEL, ACC, WRENCH = np.array([0.1, -0.2, 0.5]), np.array([1.5, -2.0, 4.0]), np.array([3.0, -1.0, 0.2])
PARAMS = pj.paper_params()


@jax.jit
def reference(params, pose, vel, acc, wrench):
    motion = pj.PlatformMotion(pose, jnp.broadcast_to(vel, pose.shape), jnp.broadcast_to(acc, pose.shape))
    return pj.inverse_dynamics(params, motion, wrench=wrench), pj.inverse_kinematics(params, pose).reachable


@pytest.fixture(scope="module")
def dynamic_map():
    # margin 0: every pose above rounding noise, as the per-pose API flags them
    return pj.load_map(PARAMS, X, Y, PHI, vel=VEL, acc=ACC, wrench=WRENCH, progress=False, margin=0.0)


def grid_poses():
    return np.stack(np.meshgrid(X, Y, PHI, indexing="ij"), axis=-1)


def assert_maps_equal(a, b, rtol=1e-15, atol=0.0):
    for name, u, v in zip(a._fields, a, b, strict=True):
        for leaf_u, leaf_v in zip(jax.tree.leaves(u), jax.tree.leaves(v), strict=True):
            np.testing.assert_allclose(
                np.asarray(leaf_u), np.asarray(leaf_v), rtol=rtol, atol=0, err_msg=name
            )


def test_map_values_and_mask_equal_the_per_pose_api(dynamic_map):
    m = dynamic_map
    assert m.reachable.shape == (X.size, Y.size, PHI.size)
    assert m.loads.slider_rod.shape == (X.size, Y.size, PHI.size, 3, 2)
    loads, reach = reference(PARAMS, grid_poses(), VEL, ACC, WRENCH)
    np.testing.assert_array_equal(np.asarray(m.reachable), np.asarray(reach).all(-1))
    assert 0.2 < float(np.mean(m.reachable)) < 0.9  # both kinds of point are on the grid
    for i, j, k in [(11, 9, 1), (4, 3, 0), (20, 2, 2), (0, 0, 0), (13, 16, 1)]:  # exact indices
        pose = np.array([X[i], Y[j], PHI[k]])
        one = reference(PARAMS, pose, VEL, ACC, WRENCH)[0]
        for name, got, want in zip(loads._fields, m.loads, one, strict=True):
            np.testing.assert_allclose(np.asarray(got)[i, j, k], np.asarray(want), rtol=1e-12, err_msg=name)
    for name, got, want in zip(loads._fields, m.loads, loads, strict=True):
        np.testing.assert_allclose(np.asarray(got), np.asarray(want), rtol=1e-12, atol=1e-9, err_msg=name)


def test_invalid_points_are_nan_and_flagged(dynamic_map):
    m = dynamic_map
    bad = ~np.asarray(m.loads.valid)
    assert bad.any() and (~bad).any()
    assert np.all(np.isnan(np.asarray(m.loads.actuator)[bad]))
    assert np.all(np.isfinite(np.asarray(m.loads.rod_platform)[~bad]))
    assert np.all(np.asarray(m.diagnostics.flags)[~np.asarray(m.reachable)].any(-1))
    np.testing.assert_array_equal(np.asarray(m.diagnostics.flags), np.asarray(m.loads.flags))


def test_reductions(dynamic_map):
    m = dynamic_map
    act = np.abs(np.asarray(m.loads.actuator))
    peaks = m.peaks(region="all")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN slices: points out of reach
        want = np.nanmax(act, axis=2)
    np.testing.assert_array_equal(np.asarray(peaks.actuator), want)
    np.testing.assert_array_equal(np.asarray(m.over_orientations(m.loads.actuator)), want)
    np.testing.assert_array_equal(np.asarray(peaks.reachable), np.asarray(m.loads.valid).any(-1))
    np.testing.assert_array_equal(np.asarray(m.over_legs(m.loads.actuator)), act.max(-1))
    f21, f32 = (np.linalg.norm(np.asarray(f), axis=-1) for f in (m.loads.slider_rod, m.loads.rod_platform))
    jf = np.maximum(f21, f32).max(-1)
    np.testing.assert_allclose(np.asarray(m.joint_force()), jf, rtol=1e-15)
    i, j = np.argwhere(np.asarray(peaks.reachable))[5]
    k = int(np.nanargmax(jf[i, j]))
    assert float(peaks.joint_force[i, j]) == pytest.approx(jf[i, j, k], rel=1e-15)
    assert float(peaks.joint_force_phi[i, j]) == PHI[k]
    one = m.peaks(phi_index=1, region="all")  # the map at one orientation
    np.testing.assert_array_equal(np.asarray(one.actuator), act[:, :, 1])


def test_chunked_equals_unchunked_and_peak_map(dynamic_map):
    kw = dict(vel=VEL, acc=ACC, wrench=WRENCH, progress=False, margin=0.0)
    chunked = pj.load_map(PARAMS, X, Y, PHI, chunk_size=50, **kw)
    assert_maps_equal(chunked, dynamic_map)
    for region in ("usable", "all"):  # another compiled program
        peaks = pj.peak_map(PARAMS, X, Y, PHI, chunk_size=100, region=region, **kw)
        assert_maps_equal(peaks, dynamic_map.peaks(region=region), rtol=1e-12, atol=1e-12)


def test_one_and_four_devices_agree(dynamic_map, tmp_path):
    script = textwrap.dedent(
        f"""
        import jax, numpy as np
        jax.config.update("jax_enable_x64", True)
        import prr3jax as pj
        assert len(jax.devices()) == 4, jax.devices()
        X, Y = np.linspace(-0.18, 0.18, 23), np.linspace(-0.14, 0.2, 19)
        PHI = np.radians([-12.0, 0.0, 9.0])
        m = pj.load_map(pj.paper_params(), X, Y, PHI, vel={VEL.tolist()}, acc={ACC.tolist()},
                        wrench={WRENCH.tolist()}, chunk_size=100, progress=False, margin=0.0)
        assert len(m.loads.actuator.sharding.device_set) == 4
        np.savez({str(tmp_path / "four.npz")!r}, *[np.asarray(a) for a in jax.tree.leaves(m)])
        """
    )
    # the environment's XLA flags kept: the one-device map in this process compiled with them too
    flags = f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count=4"
    env = dict(os.environ, XLA_FLAGS=flags.strip(), JAX_PLATFORMS="cpu")
    proc = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    four = np.load(tmp_path / "four.npz")
    one = jax.tree.leaves(dynamic_map)
    assert len(four.files) == len(one)
    for k, leaf in enumerate(one):
        np.testing.assert_allclose(four[f"arr_{k}"], np.asarray(leaf), rtol=1e-15, atol=0)


def test_stacked_designs_equal_per_design_maps(dynamic_map):
    other = PARAMS.replace(rod_length=np.array([0.21, 0.2, 0.23]), platform_mass=4.0)
    stacked = jax.tree.map(lambda a, b: np.stack([a, b]), PARAMS, other)
    kw = dict(vel=VEL, acc=ACC, wrench=WRENCH, progress=False, margin=0.0)
    maps = pj.load_map(stacked, X, Y, PHI, **kw)
    assert maps.loads.actuator.shape == (2, X.size, Y.size, PHI.size, 3)
    single = pj.load_map(other, X, Y, PHI, **kw)
    for k, want in enumerate((dynamic_map, single)):
        got = jax.tree.map(lambda a, k=k: a[k] if a.ndim > 1 else a, maps)
        np.testing.assert_array_equal(np.asarray(got.reachable), np.asarray(want.reachable))
        for name, u, v in zip(want.loads._fields, got.loads, want.loads, strict=True):
            np.testing.assert_allclose(np.asarray(u), np.asarray(v), rtol=1e-10, atol=1e-9, err_msg=name)
    assert not np.array_equal(np.asarray(maps.reachable[0]), np.asarray(maps.reachable[1]))
    assert maps.peaks().actuator.shape == (2, X.size, Y.size, 3)


def test_envelope_equals_a_loop_over_directions():
    env = pj.dynamic_envelope(PARAMS, X, Y, PHI, acc_magnitude=6.0, directions=8, vel=VEL, progress=False)
    assert env.actuator.shape == (X.size, Y.size, PHI.size, 3) and env.accelerations.shape == (8, 3)
    valid = np.argwhere(np.all(np.asarray(env.diagnostics.flags) == 0, axis=-1))
    at = tuple(valid[[0, len(valid) // 2, -1]].T)  # three valid points, exact indices
    poses = grid_poses()[at]
    per_direction = []
    for k in range(8):
        a = 6.0 * np.array([np.cos(2 * np.pi * k / 8), np.sin(2 * np.pi * k / 8), 0.0])
        per_direction.append(np.abs(np.asarray(reference(PARAMS, poses, VEL, a, np.zeros(3))[0].actuator)))
    per_direction = np.stack(per_direction)
    got = np.asarray(env.actuator)[at]
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got, per_direction.max(0), rtol=1e-12)
    np.testing.assert_array_equal(np.asarray(env.worst)[at], per_direction.argmax(0))
    static = pj.load_map(PARAMS, X, Y, PHI, vel=VEL, progress=False)
    worst, still = np.asarray(env.peaks().actuator), np.asarray(static.peaks().actuator)
    np.testing.assert_array_equal(np.isnan(worst), np.isnan(still))
    assert np.all(worst[~np.isnan(still)] >= still[~np.isnan(still)] - 1e-9)  # +-a pairs: never below
    angular = pj.dynamic_envelope(
        PARAMS, X, Y, PHI, acc_magnitude=2.0, directions=[[0, 0, 1.0], [0, 0, -1.0]]
    )
    both = [
        reference(PARAMS, poses, np.zeros(3), np.array([0, 0, s]), np.zeros(3))[0].actuator
        for s in (2.0, -2.0)
    ]
    want = np.abs(np.asarray(both)).max(0)
    np.testing.assert_allclose(np.asarray(angular.actuator)[at], want, rtol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"x": []}, "x"),
        ({"y": [0.0, np.nan]}, "y"),
        ({"phi": [0.1, 0.0]}, "phi"),
        ({"x": np.zeros((2, 2))}, "x"),
        ({"vel": [1.0, 2.0]}, "vel"),
        ({"acc": np.zeros((1, 3))}, "acc"),
        ({"wrench": [0.0, np.inf, 0.0]}, "wrench"),
        ({"chunk_size": 0}, "chunk_size"),
        ({"devices": []}, "devices"),
    ],
)
def test_bad_inputs_name_the_argument(kwargs, name):
    args = {"x": X, "y": Y, "phi": PHI} | kwargs
    with pytest.raises(ValueError, match=f"^{name}:"):
        pj.load_map(PARAMS, args.pop("x"), args.pop("y"), args.pop("phi"), **args)


def test_bad_envelope_inputs_and_huge_grids():
    with pytest.raises(ValueError, match="^directions:"):
        pj.dynamic_envelope(PARAMS, X, Y, PHI, acc_magnitude=1.0, directions=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="^acc_magnitude:"):
        pj.dynamic_envelope(PARAMS, X, Y, PHI, acc_magnitude=np.nan)
    big = np.linspace(-0.1, 0.1, 10_000)
    with pytest.raises(ValueError, match="peak_map"):  # 10^8 poses: refused before any work
        pj.load_map(PARAMS, big, big, [0.0])


def run_cli(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def test_cli_writes_npz_and_heatmaps(tmp_path):
    out = tmp_path / "maps"
    argv = [
        "loadmap",
        "--extent",
        "-0.18",
        "0.18",
        "-0.14",
        "0.2",
        "--grid",
        "23",
        "19",
        "--phi",
        "-12",
        "0",
        "9",
    ]
    code, stdout, stderr = run_cli(argv + ["--acc", "1.5", "-2", "4", "--out", str(out), "--dpi", "40"])
    assert code == 0, stderr
    assert sorted(p.name for p in out.iterdir()) == [
        "actuator_peak.png",
        "joint_force_peak.png",
        "loadmap.npz",
        "run.json",
    ]
    assert all(
        (out / n).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        for n in ("actuator_peak.png", "joint_force_peak.png")
    )
    data = np.load(out / "loadmap.npz")
    # the CLI masks poses within --margin (default 0.05) of a singularity
    want = pj.load_map(PARAMS, X, Y, PHI, acc=ACC, progress=False, serial_tol=0.05, parallel_tol=0.05)
    assert_maps_equal(want, pj.load_map(PARAMS, X, Y, PHI, acc=ACC, progress=False))  # the same rule
    np.testing.assert_allclose(data["actuator"], np.asarray(want.loads.actuator), rtol=1e-15)
    np.testing.assert_array_equal(data["reachable"], np.asarray(want.reachable))
    peaks = np.asarray(want.peaks().actuator)[..., 0]
    i, j = np.unravel_index(np.nanargmax(peaks), peaks.shape)
    assert f"{peaks[i, j]:12.4f} N at x = {X[i]:.4f} m, y = {Y[j]:.4f} m" in stdout
    assert "leg A" in stdout and "max joint force" in stdout


@pytest.mark.parametrize(
    ("argv", "name"),
    [
        (["--extent", "0.1", "-0.1", "-0.1", "0.1"], "--extent"),
        (["--extent", "-0.1", "0.1", "nan", "0.1"], "--extent"),
        (["--grid", "1", "10"], "--grid"),
        (["--phi", "10", "0"], "--phi"),
        (["--acc", "1", "inf", "0"], "--acc"),
        (["--acc", "1", "2"], "--acc"),
        (["--extent", "2", "3", "2", "3"], "--extent"),  # nowhere reachable
        (["--margin", "1"], "--margin"),
        (["--home", "nan", "0"], "--home"),
        (["--home", "0.2", "0.2"], "--home"),  # the home point is not usable
    ],
)
def test_cli_bad_input_fails_cleanly(tmp_path, argv, name):
    out = tmp_path / "maps"
    code, _, stderr = run_cli(["loadmap", "--grid", "5", "5", "--out", str(out)] + argv)
    assert code == 2 and name in stderr and "Traceback" not in stderr
    assert list(tmp_path.iterdir()) == []


def test_singularity_tolerances_mask_near_singular_poses():
    """Raising serial_tol / parallel_tol only removes poses, the near-singular ones."""
    loose = pj.load_map(PARAMS, X, Y, PHI, progress=False, margin=0.0)
    strict = pj.load_map(PARAMS, X, Y, PHI, progress=False, serial_tol=0.2, parallel_tol=0.2)
    kept, before = np.asarray(strict.loads.valid), np.asarray(loose.loads.valid)
    assert kept.sum() < before.sum() and not np.any(kept & ~before)
    serial = np.nanmin(np.asarray(loose.diagnostics.serial_margin), axis=-1)
    dropped = before & ~kept
    assert np.all((serial[dropped] <= 0.2) | (np.asarray(loose.diagnostics.parallel_margin)[dropped] <= 0.2))
    np.testing.assert_array_equal(
        np.asarray(strict.loads.actuator)[kept], np.asarray(loose.loads.actuator)[kept]
    )
    with pytest.raises(ValueError, match="serial_tol"):
        pj.load_map(PARAMS, X, Y, PHI, serial_tol=-1.0)
