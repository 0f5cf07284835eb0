"""Capability over several orientations (issue 32, item 4): a point where a required orientation
is flagged counts as not capable, so the minimum over the orientations has no upward jumps where
one of them drops out. The grid is that of the report: phi = -10, 0, 10 degrees, 100 N actuators,
80 N joints, the payload 2 cm off G."""

from __future__ import annotations

import matplotlib.colors
import numpy as np
import pytest
from matplotlib.collections import QuadMesh

import prr3jax as pj
from prr3jax.analysis.capability import CAPACITY_LIMITS
from prr3jax.cli import plots

PARAMS = pj.paper_params()
X, Y, PHI = np.linspace(-0.1, 0.1, 11), np.linspace(-0.16, 0.12, 29), np.radians([-10.0, 0.0, 10.0])
LIMITS = dict(force_limit=100.0, joint_force_limit=80.0, payload_com=(0.02, 0.0), progress=False)


@pytest.fixture(scope="module")
def maps():
    return (
        pj.capacity_map(PARAMS, X, Y, PHI, **LIMITS),
        pj.acceleration_map(PARAMS, X, Y, PHI, force_limit=100.0, progress=False),
    )


def lipschitz_violations(measure, per_phi) -> int:
    """Neighbouring grid points (along x and along y) where both have a value and it changes by
    more than the largest change of a single orientation valid at both: the minimum over the same
    orientations cannot (|min f - min g| <= max |f_k - g_k|), so each is a jump."""
    bad = 0
    for axis in (0, 1):
        a = np.moveaxis(measure, axis, 0)
        f = np.moveaxis(per_phi, axis, 0)
        both = np.isfinite(a[1:]) & np.isfinite(a[:-1])
        step = np.abs(f[1:] - f[:-1])
        bound = np.where(np.isfinite(step), step, -np.inf).max(-1)  # -inf: no orientation in common
        bad += int(np.sum(both & ~(np.abs(a[1:] - a[:-1]) <= bound * (1 + 1e-12) + 1e-12)))
    return bad


def test_a_flagged_orientation_makes_the_point_not_capable(maps):
    cap, acc = maps
    valid = np.all(np.asarray(cap.diagnostics.flags) == 0, -1)
    assert valid.any(-1).any() and not valid.all(-1).all()
    for m, values in ((cap, cap.payload), (acc, acc.isotropic)):
        values = np.asarray(values)
        want = np.where(valid.all(-1), np.where(valid, values, np.inf).min(-1), np.nan)
        np.testing.assert_array_equal(np.asarray(m.over_orientations()), want)


@pytest.mark.parametrize("which", ["payload", "isotropic"])
def test_the_minimum_over_the_orientations_has_no_jumps(maps, which):
    cap, acc = maps
    m = cap if which == "payload" else acc
    per_phi = np.asarray(getattr(m, which))
    assert lipschitz_violations(np.asarray(m.over_orientations()), per_phi) == 0
    # the minimum over the valid orientations only jumps on this grid (the report's bands)
    assert lipschitz_violations(np.asarray(m.over_orientations(every=False)), per_phi) > 0


def test_capacity_figure_labels_every_colour_and_no_colour_is_a_curve_colour(maps):
    cap, _ = maps
    peaks = pj.load_map(PARAMS, X, Y, PHI, progress=False).peaks()
    payload = np.asarray(cap.payload)
    k = np.argmin(np.where(np.isnan(payload), np.inf, payload), axis=-1)
    binding = np.take_along_axis(np.asarray(cap.binding), k[..., None], -1)[..., 0]
    over_phi = np.asarray(cap.over_orientations())
    fig = plots.capacity_map_figure(peaks, over_phi, binding, limits=CAPACITY_LIMITS)
    shown = binding[np.isfinite(over_phi) & (binding >= 0)]
    used = sorted(set(shown.tolist()))
    assert len(used) >= 2
    bar = fig.axes[-1]  # the binding limit's colour bar
    assert [t.get_text() for t in bar.get_yticklabels()] == [CAPACITY_LIMITS[u] for u in used]
    (mesh,) = [c for c in fig.axes[1].collections if isinstance(c, QuadMesh)]
    assert mesh.cmap.N == len(used)
    # each cell's colour is its limit's
    slots = np.ma.filled(mesh.get_array(), -1).reshape(Y.size, X.size).T
    for i, j in zip(*np.nonzero(np.isfinite(over_phi) & (binding >= 0)), strict=True):
        got = matplotlib.colors.to_hex(mesh.cmap(int(slots[i, j])))
        assert got == plots.binding_colour(int(binding[i, j]))
    curves = {
        matplotlib.colors.to_hex(c) for c in ("k", "w", "tab:red", plots.REGION_STYLE["colors"], "0.75")
    }
    colours = {plots.binding_colour(k) for k in range(len(CAPACITY_LIMITS))}
    assert len(colours) == len(CAPACITY_LIMITS) and not colours & curves
