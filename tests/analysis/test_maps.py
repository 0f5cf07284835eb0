"""Trustworthy maps (issue 18): one margin rule, the usable region, orientation range, dexterity.

Every expected value is computed independently: the usable region by a breadth-first search
written here, the orientation range by a dense scan of ``phi`` with ``pj.diagnostics``, the
dexterity by NumPy's SVD of ``pj.inverse_jacobian``.
"""

from __future__ import annotations

import collections
import contextlib
import inspect
import io
import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import prr3jax as pj
from prr3jax.cli import plots
from prr3jax.cli.main import build_parser, main

PARAMS = pj.paper_params()
X = np.linspace(-0.2, 0.2, 41)
Y = np.linspace(-0.2, 0.2, 41)
PHI = np.radians([-20.0, -10.0, 0.0, 10.0, 20.0])


@pytest.fixture(scope="module")
def static_map():
    return pj.load_map(PARAMS, X, Y, PHI, progress=False)


def bfs_region(usable, seed):
    """Plain breadth-first flood fill of one boolean plane from ``seed``, 4-connectivity."""
    out = np.zeros_like(usable, dtype=bool)
    if not usable[seed]:
        return out
    queue = collections.deque([seed])
    out[seed] = True
    while queue:
        i, j = queue.popleft()
        for a, b in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
            if 0 <= a < usable.shape[0] and 0 <= b < usable.shape[1] and usable[a, b] and not out[a, b]:
                out[a, b] = True
                queue.append((a, b))
    return out


# -- the margin rule ----------------------------------------------------------------------------


def test_one_margin_rule_for_the_api_and_the_command(static_map):
    for fn in (pj.load_map, pj.peak_map, pj.dynamic_envelope, pj.orientation_range, pj.dexterity_map):
        assert inspect.signature(fn).parameters["margin"].default == pj.MARGIN, fn.__name__
    args = build_parser().parse_args(["loadmap"])
    assert args.margin == pj.MARGIN == 0.05
    np.testing.assert_array_equal(np.asarray(static_map.tolerances), [0.05, 0.05])
    assert pj.margin_tolerances(jnp.float64, 0.0) == pj.default_tolerances(jnp.float64)
    assert pj.margin_tolerances(jnp.float32, 0.0) == pj.default_tolerances(jnp.float32)
    assert pj.margin_tolerances(jnp.float64, 0.1, parallel_tol=0.02) == (0.1, 0.02)  # low-level override
    for bad in (-0.1, 1.0, math.nan, "0.1", True):
        with pytest.raises(ValueError, match="^margin:"):
            pj.load_map(PARAMS, X, Y, PHI, margin=bad)
    # the flags follow the margin: a usable pose has every |u.e| and the parallel margin above it
    usable = static_map.usable()
    diag = static_map.diagnostics
    assert np.all(np.nanmin(np.asarray(diag.serial_margin), axis=-1)[usable] > 0.05)
    assert np.all(np.asarray(diag.parallel_margin)[usable] > 0.05)
    loose = pj.load_map(PARAMS, X, Y, PHI, progress=False, margin=0.0)
    assert loose.usable().sum() > usable.sum()


def test_peak_map_margins_bound_the_coloured_region_at_every_orientation_count(static_map):
    """The curves of a multi-phi heatmap are contours of the peak map's margins at the
    tolerances. Before issue 18 the serial margin was the minimum over the orientations where
    every leg reaches, which jumps to near 0 just inside each orientation's reach boundary: points
    with a usable orientation had a serial margin below the level, and their contours were the
    scattered white dots and stripes."""
    peaks = static_map.peaks(region="all")
    s_tol, p_tol = np.asarray(peaks.tolerances)
    serial, parallel = np.asarray(peaks.serial_margin), np.asarray(peaks.parallel_margin)
    shown = np.asarray(peaks.reachable)
    assert shown.any() and (~shown).any()
    assert np.all(serial[shown] > s_tol) and np.all(parallel[shown] > p_tol)
    # independent: the best orientation's smallest |u.e|, a leg out of reach counting 0
    per_phi = np.nan_to_num(np.asarray(static_map.diagnostics.serial_margin), nan=0.0).min(-1)
    np.testing.assert_array_equal(serial, per_phi.max(-1))
    # the old reduction does put points of the coloured region below the level on this grid
    old = np.where(
        np.asarray(static_map.diagnostics.reachable).all(-1)[..., None],
        np.asarray(static_map.diagnostics.serial_margin),
        np.inf,
    ).min(axis=(-2, -1))
    assert np.any(old[shown] <= s_tol)


def test_heatmaps_draw_their_curves_at_the_margin_used():
    m = pj.load_map(PARAMS, X, Y, PHI, progress=False, margin=0.12)
    peaks = m.peaks()
    assert plots.map_levels(peaks) == pytest.approx((0.12, 0.12))
    fig = plots.actuator_map_figure(peaks)
    levels = {float(v) for ax in fig.axes for c in ax.collections if hasattr(c, "levels") for v in c.levels}
    assert 0.12 in {round(v, 12) for v in levels} and 0.05 not in levels
    texts = [t.get_text() for legend in fig.legends for t in legend.get_texts()]
    assert "serial margin |u·e| = 0.12" in texts and "parallel margin = 0.12" in texts
    assert "usable region (home pose)" in texts
    assert "over the usable region" in fig.legends[0].get_title().get_text()


# -- the usable region --------------------------------------------------------------------------


def test_usable_region_equals_a_flood_fill_from_the_home_pose(static_map):
    usable, region = static_map.usable(), static_map.usable_region()
    seed = (int(np.argmin(np.abs(X))), int(np.argmin(np.abs(Y))))
    for k in range(PHI.size):
        np.testing.assert_array_equal(region[:, :, k], bfs_region(usable[:, :, k], seed))
    assert np.any(usable & ~region)  # islands beyond the parallel singularities are cut off
    # another home, and a random reference grid with many components
    other = static_map.usable_region(home=(0.1, -0.05))
    seed = (int(np.argmin(np.abs(X - 0.1))), int(np.argmin(np.abs(Y + 0.05))))
    np.testing.assert_array_equal(other[:, :, 2], bfs_region(usable[:, :, 2], seed))
    rng = np.random.default_rng(0)
    grid = rng.random((2, 30, 25, 3)) < 0.62
    grid[1, 15, 12, :] = True
    got = pj.usable_region(grid, np.arange(30.0), np.arange(25.0), home=(15.2, 11.8))
    for d in range(2):
        for k in range(3):
            np.testing.assert_array_equal(got[d, :, :, k], bfs_region(grid[d, :, :, k], (15, 12)))
    assert got[1].any() and (grid[1] & ~got[1]).any()
    with pytest.raises(ValueError, match="^home:"):
        pj.usable_region(grid, np.arange(30.0), np.arange(25.0), home=(np.nan, 0.0))


def test_peaks_are_over_the_region_by_default_and_the_whole_grid_on_request(static_map):
    region, usable = static_map.usable_region(), static_map.usable()
    act = np.abs(np.asarray(static_map.loads.actuator))
    inside, everywhere = static_map.peaks(), static_map.peaks(region="all")
    want = np.where(region[..., None], act, -np.inf).max(axis=2)
    want = np.where(np.isfinite(want), want, np.nan)
    np.testing.assert_array_equal(np.asarray(inside.actuator), want)
    np.testing.assert_array_equal(np.asarray(inside.region), region.any(-1))
    assert everywhere.region is None
    outside = usable.any(-1) & ~region.any(-1)
    assert outside.any()
    assert np.all(np.isnan(np.asarray(inside.actuator)[outside]))
    assert np.all(np.isfinite(np.asarray(everywhere.actuator)[outside]))
    assert np.nanmax(np.asarray(everywhere.actuator)) >= np.nanmax(np.asarray(inside.actuator))
    pk = pj.peak_map(PARAMS, X, Y, PHI, progress=False)
    for name in ("actuator", "joint_force", "region", "serial_margin", "parallel_margin", "tolerances"):
        np.testing.assert_allclose(
            np.asarray(getattr(pk, name), float),
            np.asarray(getattr(inside, name), float),
            rtol=1e-12,
            err_msg=name,
        )
    with pytest.raises(ValueError, match="^region:"):
        static_map.peaks(region="inside")


def test_loadmap_command_reports_over_the_region_and_says_so(tmp_path):
    base = ["loadmap", "--grid", "41", "41", "--phi", "-20", "-10", "0", "10", "20", "--dpi", "30"]
    outs = {}
    for extra in ([], ["--whole-grid"]):
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(base + extra + ["--out", str(tmp_path / str(len(extra)))])
        assert code == 0, err.getvalue()
        outs[len(extra)] = out.getvalue()
    assert "peaks over the usable region of the home pose (0, 0) m" in outs[0]
    assert "peaks over every usable pose of the grid (--whole-grid)" in outs[1]
    m = pj.load_map(PARAMS, X, Y, PHI, progress=False)
    for key, region in ((0, "usable"), (1, "all")):
        peak = np.asarray(m.peaks(region=region).actuator)[..., 1]
        i, j = np.unravel_index(np.nanargmax(peak), peak.shape)
        assert f"{'|f10| leg B':<16}{peak[i, j]:12.4f} N at x = {X[i]:.4f} m, y = {Y[j]:.4f} m" in outs[key]
    data = np.load(tmp_path / "0" / "loadmap.npz")
    np.testing.assert_array_equal(data["usable_region"], m.usable_region())
    run = json.loads((tmp_path / "0" / "run.json").read_text())
    assert run["motion"]["margin"] == 0.05
    assert run["motion"]["peaks_over"] == "usable region of the home pose"


# -- orientation range --------------------------------------------------------------------------


@jax.jit
def _usable_at(pose):
    s, p = pj.margin_tolerances(jnp.float64, pj.MARGIN)
    return jnp.all(pj.diagnostics(PARAMS, pose, serial_tol=s, parallel_tol=p).flags == 0, axis=-1)


def test_orientation_range_against_a_dense_phi_scan():
    pts = np.array([[0.0, 0.0], [0.1, -0.05], [-0.05, 0.1], [0.12, -0.08], [0.0, 0.12], [0.19, 0.19]])
    rng = pj.orientation_range(PARAMS, pts[:, 0], pts[:, 1], chunk_size=6)
    dense = np.linspace(-np.pi, np.pi, 40_001)  # step 1.6e-4 rad; phi0 = 0 is a sample
    step = dense[1] - dense[0]
    poses = np.concatenate(
        [
            np.broadcast_to(pts[:, None, :], (len(pts), dense.size, 2)),
            np.broadcast_to(dense[None, :, None], (len(pts), dense.size, 1)),
        ],
        -1,
    )
    ok = np.asarray(_usable_at(poses))
    k0 = 20_000
    checked = 0
    for n in range(len(pts)):
        if not ok[n, k0]:
            assert np.isnan(rng.lo[n]) and np.isnan(rng.hi[n]) and rng.width[n] == 0
            continue
        hi = k0
        while hi + 1 < dense.size and ok[n, hi + 1]:
            hi += 1
        lo = k0
        while lo > 0 and ok[n, lo - 1]:
            lo -= 1
        assert dense[hi] - 1e-12 <= rng.hi[n] <= dense[hi] + step, n
        assert dense[lo] - step <= rng.lo[n] <= dense[lo] + 1e-12, n
        assert rng.width[n] == pytest.approx(rng.hi[n] - rng.lo[n], abs=1e-15)
        # the documented accuracy: usable at the edge, not 1e-12 rad beyond it
        for edge, beyond in ((rng.hi[n], rng.hi[n] + 1e-12), (rng.lo[n], rng.lo[n] - 1e-12)):
            assert bool(_usable_at(np.array([*pts[n], edge])))
            if abs(edge) < np.pi:
                assert not bool(_usable_at(np.array([*pts[n], beyond])))
        checked += 1
    assert checked == 5 and np.isnan(rng.lo[-1])
    # a grid, narrower limits and another phi0; shapes broadcast
    grid = pj.orientation_range(
        PARAMS, X[::8, None], Y[None, ::8], phi_limits=(-0.3, 0.5), phi0=0.1, chunk_size=6
    )
    assert grid.width.shape == (6, 6)
    w = grid.width[np.isfinite(grid.lo)]
    assert np.all((grid.lo[np.isfinite(grid.lo)] >= -0.3) & (grid.hi[np.isfinite(grid.hi)] <= 0.5))
    assert np.all(w <= 0.8 + 1e-15) and np.isclose(w, 0.8, rtol=0, atol=1e-15).any()
    with pytest.raises(ValueError, match="phi_limits"):
        pj.orientation_range(PARAMS, 0.0, 0.0, phi_limits=(0.1, 0.2))
    fig = plots.orientation_range_figure(X[::8], Y[::8], grid, phi0=0.1)
    assert len(fig.axes) >= 3


# -- dexterity ----------------------------------------------------------------------------------


def test_dexterity_map_against_numpy_svd():
    xs, ys, phis = X[::5], Y[::5], PHI[1:4]
    dex = pj.dexterity_map(PARAMS, xs, ys, phis, chunk_size=100)
    assert dex.condition.shape == (xs.size, ys.size, phis.size) and dex.length == 0.1
    poses = np.stack(np.meshgrid(xs, ys, phis, indexing="ij"), -1)
    np.testing.assert_array_equal(dex.usable, np.asarray(_usable_at(poses)))
    assert dex.usable.any() and (~dex.usable).any()
    jac = np.asarray(pj.inverse_jacobian(PARAMS, poses)) * np.array([1.0, 1.0, 1.0 / 0.1])
    for idx in map(tuple, np.argwhere(dex.usable)):
        sv = np.linalg.svd(jac[idx], compute_uv=False)
        assert dex.condition[idx] == pytest.approx(sv[0] / sv[-1], rel=1e-10)
        assert dex.min_singular[idx] == pytest.approx(sv[-1], rel=1e-10)
    assert np.all(np.isnan(dex.condition[~dex.usable]))
    centre = pj.dexterity_map(PARAMS, [0.0], [0.0], [0.0])
    assert float(centre.condition[0, 0, 0]) == pytest.approx(math.sqrt(1.5), rel=1e-12)  # 3-fold symmetry
    other = pj.dexterity_map(PARAMS, [0.0], [0.0], [0.0], length=0.2)
    assert float(other.condition[0, 0, 0]) != pytest.approx(float(centre.condition[0, 0, 0]))
    fig = plots.dexterity_figure(dex, phi_index=1)
    assert len(fig.axes) >= 2


def test_peak_map_over_the_region_of_each_design_of_a_stack():
    l2 = 1.2 * np.asarray(PARAMS.rod_length)
    stacked = jax.tree.map(
        lambda a, b: np.stack([a, b]), PARAMS, PARAMS.replace(rod_length=l2, rod_com=l2 / 2)
    )
    xs, phis = X[::2], PHI[1:4]
    pk = pj.peak_map(stacked, xs, xs, phis, progress=False)
    want = pj.load_map(stacked, xs, xs, phis, progress=False).peaks()
    for name in ("actuator", "joint_force", "region", "serial_margin", "parallel_margin"):
        np.testing.assert_allclose(
            np.asarray(getattr(pk, name), float),
            np.asarray(getattr(want, name), float),
            rtol=1e-12,
            err_msg=name,
        )
    share = np.asarray(pk.region).mean(axis=(1, 2))
    assert share[1] > share[0] > 0  # longer rods: a larger region of its own
