"""forward_kinematics_all: every assembly mode, against an independent dense scan and against the
inverse kinematics (round trip)."""

from __future__ import annotations

import jax
import numpy as np
import pytest

import prr3jax as pj
from prr3jax.core import assembly
from tests.helpers import random_params

_fk_all = jax.jit(pj.forward_kinematics_all)
N_CASES = 12


def geometry(params):
    p = params.as_dict()
    u = np.stack([np.cos(p["guide_angles"]), np.sin(p["guide_angles"])], -1)
    a0 = p["base_radius"] * np.stack([np.cos(p["base_angles"]), np.sin(p["base_angles"])], -1)
    s = p["platform_radius"] * np.stack([np.cos(p["platform_angles"]), np.sin(p["platform_angles"])], -1)
    return u, a0, s, p["slider_length"], p["rod_length"]


def rotate(s, phi):
    c, n = np.cos(phi)[..., None], np.sin(phi)[..., None]
    return np.concatenate([c * s[0] - n * s[1], n * s[0] + c * s[1]], -1)


def scan_modes(params, lam, points=400_000):
    """Independent reference: for each phi of a dense grid, the centre G lies on a circle for leg i
    and one for leg j; intersect them (two branches) and find the sign changes of leg k's closure
    residual along each branch. A root where the branches meet can slip through one pairing of the
    legs, so the roots of the three pairings are merged. Returns the phi of each root."""
    u, a0, s, l1, l2 = geometry(params)
    a2 = a0 + (l1 + lam)[:, None] * u
    phi = np.linspace(-np.pi, np.pi, points, endpoint=False)
    roots = []
    for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        ci, cj = a2[i] - rotate(s[i], phi), a2[j] - rotate(s[j], phi)  # circle centres for G
        d = cj - ci
        dist = np.linalg.norm(d, axis=-1)
        a = (l2[i] ** 2 - l2[j] ** 2 + dist**2) / (2 * dist)
        h = np.sqrt(np.where(l2[i] ** 2 - a**2 >= 0, l2[i] ** 2 - a**2, np.nan))
        for sign in (1.0, -1.0):
            off = sign * (h / dist)[:, None] * np.stack([-d[:, 1], d[:, 0]], -1)
            g = ci + (a / dist)[:, None] * d + off
            r = np.sum((g + rotate(s[k], phi) - a2[k]) ** 2, -1) - l2[k] ** 2
            nxt = np.roll(r, -1)
            change = np.flatnonzero(np.isfinite(r) & np.isfinite(nxt) & (r * nxt < 0))
            roots.extend(phi[change] + np.pi / points)
    roots = np.sort(np.asarray(roots))
    if roots.size == 0:
        return roots
    step = 1.01 * 2 * np.pi / points  # one root seen by several pairings (same or next cell) counts once
    merged = [roots[0]]
    for r in roots[1:]:
        if r - merged[-1] > step:
            merged.append(r)
    if len(merged) > 1 and merged[0] + 2 * np.pi - merged[-1] <= step:
        merged.pop()
    return np.asarray(merged)


def random_lam(rng, params):
    """Actuator positions of a random reachable pose plus a random offset, so that cases with
    none, two and six modes occur."""
    while True:
        pose = np.array([*rng.uniform(-0.05, 0.05, 2), rng.uniform(-0.6, 0.6)])
        legs = pj.inverse_kinematics(params, pose)
        if bool(np.all(legs.reachable)):
            return np.asarray(legs.lam) + rng.normal(0, 0.1, 3), pose


@pytest.fixture(scope="module")
def cases():
    rng = np.random.default_rng(15)
    out = []
    for _ in range(N_CASES):
        params = random_params(rng)
        lam, pose = random_lam(rng, params)
        out.append((params, lam, pose))
    return out


def wrapped(a):
    return np.abs(np.mod(a + np.pi, 2 * np.pi) - np.pi)


def test_every_mode_closes_the_rods_to_machine_precision(cases):
    for params, lam, _ in cases:
        modes = _fk_all(params, lam)
        n = int(modes.count)
        poses = np.asarray(modes.poses)
        assert np.all(np.isfinite(poses[:n])) and np.all(np.isnan(poses[n:]))
        for pose in poses[:n]:
            res = np.asarray(assembly.closure_residual(params, lam, pose))
            assert np.max(np.abs(res)) < 1e-14
        assert np.all(np.asarray(modes.residual)[:n] < 1e-14)


def test_modes_match_an_independent_dense_scan(cases):
    counts = []
    for params, lam, _ in cases:
        modes = _fk_all(params, lam)
        n = int(modes.count)
        counts.append(n)
        reference = scan_modes(params, lam)
        assert n == reference.size, (n, reference)
        phi = np.sort(np.asarray(modes.poses)[:n, 2])
        assert np.all(wrapped(phi - reference) < 2 * np.pi / 400_000)
    assert len(set(counts)) >= 2  # the cases are not all alike


def test_round_trip_through_inverse_kinematics(cases):
    """The pose that gave lam is among the modes, in working mode (+1, +1, +1), and every mode of
    working mode (+1, +1, +1) maps back to lam."""
    for params, _, pose in cases:
        lam = np.asarray(pj.inverse_kinematics(params, pose).lam)
        modes = _fk_all(params, lam)
        n = int(modes.count)
        poses, wm = np.asarray(modes.poses)[:n], np.asarray(modes.working_modes)[:n]
        err = np.max(np.abs(poses[:, :2] - pose[:2]), -1) + wrapped(poses[:, 2] - pose[2])
        k = int(np.argmin(err))
        assert err[k] < 1e-12
        assert np.all(wm[k] == 1)
        for q, w in zip(poses, wm, strict=True):
            if np.all(w == 1):
                np.testing.assert_allclose(pj.inverse_kinematics(params, q).lam, lam, atol=1e-14)


def test_working_modes_are_signs_of_u_dot_e(cases):
    for params, lam, _ in cases:
        modes = _fk_all(params, lam)
        u, a0, s, l1, l2 = geometry(params)
        a2 = a0 + (l1 + lam)[:, None] * u
        n = int(modes.count)
        for q, w in zip(np.asarray(modes.poses)[:n], np.asarray(modes.working_modes)[:n], strict=True):
            a3 = q[:2] + np.stack([rotate(s[i], q[2]) for i in range(3)])
            ue = np.sum((a3 - a2) * u, -1)
            np.testing.assert_array_equal(w, np.sign(ue))


@pytest.mark.parametrize(
    "lam, near",
    [
        (np.array([0.172412, -0.171716, -0.237882]), -2.087),
        (np.array([0.157754, -0.020896, 0.27347]), -1.229),
    ],
)
def test_two_modes_closer_than_the_scan_grid_are_both_found(lam, near):
    """Two modes a fraction of the scan's grid spacing apart (no sign change of F between grid
    points): both are found, as a very fine independent scan confirms."""
    params = pj.paper_params()
    modes = _fk_all(params, lam)
    n = int(modes.count)
    phi = np.sort(np.asarray(modes.poses)[:n, 2])
    close = phi[np.abs(phi - near) < 0.01]
    assert close.size == 2, phi
    assert 0 < np.diff(close)[0] < 2 * np.pi / assembly.SCAN_POINTS  # closer than the grid
    reference = scan_modes(params, lam, points=2_000_000)
    assert n == reference.size
    assert np.all(wrapped(phi - reference) < 2 * np.pi / 2_000_000)


def test_six_modes_of_the_paper_robot():
    """The paper's robot has six assembly modes at these actuator positions, in several working
    modes; each is found and closes the rods."""
    params, lam = pj.paper_params(), np.array([-0.033, 0.048, 0.188])
    modes = _fk_all(params, lam)
    assert int(modes.count) == 6 == scan_modes(params, lam).size
    assert len({tuple(w) for w in np.asarray(modes.working_modes)}) > 1
    res = [assembly.closure_residual(params, lam, q) for q in np.asarray(modes.poses)]
    assert np.max(np.abs(res)) < 1e-15


def test_batches_equal_single_calls(cases):
    params, lam, _ = cases[0]
    lams = np.stack([lam, lam + 0.01, lam - 0.01, lam * 0.5]).reshape(2, 2, 3)
    batch = _fk_all(params, lams)
    assert batch.poses.shape == (2, 2, 6, 3) and batch.count.shape == (2, 2)
    for idx in np.ndindex(2, 2):
        single = _fk_all(params, lams[idx])
        np.testing.assert_array_equal(batch.count[idx], single.count)
        np.testing.assert_allclose(batch.poses[idx], single.poses, atol=1e-15, equal_nan=True)


def test_no_modes_for_unreachable_lam():
    modes = _fk_all(pj.paper_params(), np.array([0.5, 0.5, 0.5]))
    assert int(modes.count) == 0 and np.all(np.isnan(modes.poses))


def test_bad_lam_shape_is_named():
    with pytest.raises(ValueError, match="lam must have shape"):
        pj.forward_kinematics_all(pj.paper_params(), np.zeros(2))
