"""LoadMap.peak (issue 32, item 6): the one number a user asks for, and where it sits: on the
usable region's edge (where the margin sets it, so it moves with the grid) or inside."""

from __future__ import annotations

import contextlib
import io

import numpy as np
import pytest

import prr3jax as pj
from prr3jax.cli.main import main

PARAMS = pj.paper_params()
X, Y, PHI_DEG = np.linspace(-0.2, 0.2, 41), np.linspace(-0.2, 0.2, 41), [0.0, 10.0]


@pytest.fixture(scope="module")
def lm():
    return pj.load_map(PARAMS, X, Y, np.radians(PHI_DEG), progress=False)


def neighbours_outside(mask, i, j, k):
    nx, ny, _ = mask.shape
    cells = [(i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)]
    return any(0 <= a < nx and 0 <= b < ny and not mask[a, b, k] for a, b in cells)


def test_peak_is_the_peak_maps_maximum_and_says_where_it_sits(lm):
    region = lm.usable_region() & np.all(np.asarray(lm.diagnostics.flags) == 0, -1)
    peaks = lm.peaks()
    for leg in range(3):
        p = lm.peak("actuator", leg)
        values = np.where(region, np.abs(np.asarray(lm.loads.actuator[..., leg])), -np.inf)
        i, j, k = np.unravel_index(np.argmax(values), values.shape)
        assert p.value == values[i, j, k] == np.nanmax(np.asarray(peaks.actuator[..., leg]))
        assert p.index == (i, j, k) and (p.x, p.y, p.phi) == (X[i], Y[j], np.radians(PHI_DEG)[k])
        assert p.on_edge == neighbours_outside(region, i, j, k)
        np.testing.assert_allclose(p.serial_margin, np.min(np.asarray(lm.diagnostics.serial_margin)[i, j, k]))
        np.testing.assert_allclose(p.parallel_margin, np.asarray(lm.diagnostics.parallel_margin)[i, j, k])
    jf = lm.peak("joint_force")
    assert jf.value == np.nanmax(np.asarray(peaks.joint_force)) and jf.leg is None
    overall = lm.peak()
    assert overall.value == max(lm.peak("actuator", leg).value for leg in range(3))


def test_the_paper_robots_peaks_sit_on_the_edge_set_by_the_parallel_margin(lm):
    """The report's grid dependence (leg B 771 N on 201 x 201, 658 N on 101 x 101): the peak sits
    where the parallel margin cuts the region, just above the margin."""
    p = lm.peak("actuator", 1)
    assert p.on_edge and not p.on_grid_edge and p.depends_on == "parallel"
    assert 0.05 < p.parallel_margin < 0.1 and p.tolerances == (0.05, 0.05)
    assert "on the usable region's edge (the parallel margin there is" in p.describe()


def test_a_peak_on_the_grids_edge_and_bad_arguments():
    small = pj.load_map(
        PARAMS, np.linspace(-0.02, 0.02, 5), np.linspace(-0.02, 0.02, 5), [0.0], progress=False
    )
    p = small.peak("actuator", 0)
    assert p.on_grid_edge and not p.on_edge and p.depends_on is None
    assert "on the grid's edge" in p.describe()
    with pytest.raises(ValueError, match="load"):
        small.peak("force")
    with pytest.raises(ValueError, match="leg"):
        small.peak("actuator", 3)
    with pytest.raises(ValueError, match="leg"):
        small.peak("joint_force", 0)


def test_loadmap_command_says_where_its_peaks_sit(lm, tmp_path):
    argv = ["loadmap", "--extent", "-0.2", "0.2", "-0.2", "0.2", "--grid", "41", "41", "--phi", "0", "10"]
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        assert main([*argv, "--out", str(tmp_path / "o")]) == 0, err.getvalue()
    (line,) = [s for s in out.getvalue().splitlines() if s.startswith("  peaks on the usable region's edge")]
    p = lm.peak("actuator", 1)
    assert f"|f10| leg B (parallel margin {p.parallel_margin:.3g})" in line
    assert "they move with --margin and --grid" in line
