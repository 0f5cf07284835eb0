"""Capability over several orientations (issue 32, item 4): a point where a required orientation
is flagged counts as not capable, so the minimum over the orientations has no upward jumps where
one of them drops out. The grid is that of the report: phi = -10, 0, 10 degrees, 100 N actuators,
80 N joints, the payload 2 cm off G."""

from __future__ import annotations

import numpy as np
import pytest

import prr3jax as pj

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
