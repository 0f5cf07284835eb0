"""Identification: exact recovery from noise-free data, calibrated standard deviations on noisy
data, prediction of other motions, excitation trajectories, spline rates and the identify command."""

from __future__ import annotations

import csv
import json

import jax
import numpy as np
import pytest
from scipy.interpolate import CubicSpline

import prr3jax as pj
from prr3jax.analysis import identification as ident
from prr3jax.analysis import regressor as reg
from prr3jax.cli import formats
from prr3jax.cli import main as cli

T = 60  # samples of every motion here: one shape, one compile per function
DURATION = 3.0
COEF = np.random.default_rng(11).normal(0, 1, (3, 4, 2)) / 2.0

_LOADS = jax.jit(lambda p, m: reg.load_vector(pj.inverse_dynamics(p, m)))


@pytest.fixture(scope="module")
def data():
    params = pj.paper_params()
    t = np.linspace(0, DURATION, T, endpoint=False)
    motion = pj.PlatformMotion(*(np.asarray(a) for a in ident.fourier_motion(COEF, t, DURATION)))
    pj.check_motion(params, motion.pose)
    return params, t, motion, np.asarray(_LOADS(params, motion))


def test_noise_free_recovers_base_parameters_and_predicts(data):
    params, _, motion, loads = data
    for rows in ("actuator", "all"):
        idx = list(reg.row_indices(rows))
        res = pj.identify(params, motion, loads[:, idx], rows=rows)
        truth = res.basis(params)
        assert res.basis.rank == (13 if rows == "actuator" else 22)
        np.testing.assert_allclose(res.base, truth, rtol=1e-9, atol=1e-9 * np.abs(truth).max())
        assert res.residual_rms < 1e-9 * np.abs(loads[:, idx]).max()
        for example in ("translation", "rotation"):
            other = pj.paper_motion(np.linspace(0, 3, T), example)
            expected = np.asarray(_LOADS(params, other))[:, idx]
            np.testing.assert_allclose(res.predict(other), expected, atol=1e-9 * np.abs(expected).max())
    # the physically consistent design has the same base parameters
    consistent = res.params
    assert consistent is not None
    np.testing.assert_allclose(res.basis(consistent), res.base, rtol=1e-9, atol=1e-12)


def test_noisy_data_std_and_residual_are_calibrated(data):
    params, _, motion, loads = data
    # the period measured 5 times (900 equations): the rms of a residual estimates sigma to ~2.4 %
    motion = pj.PlatformMotion(*(np.tile(a, (5, 1)) for a in motion))
    loads = np.tile(loads, (5, 1))
    sigma, draws = 0.5, 30
    rng = np.random.default_rng(2026)
    z_scores, rms = [], []
    truth = None
    for _ in range(draws):
        noisy = loads[:, :3] + rng.normal(0, sigma, (5 * T, 3))
        res = pj.identify(params, motion, noisy)
        truth = res.basis(params) if truth is None else truth
        z_scores.append((res.base - truth) / res.std)
        rms.append(res.residual_rms)
        assert abs(res.residual_rms - sigma) < 0.1 * sigma
        assert abs(res.sigma - sigma) < 0.1 * sigma
    z = np.array(z_scores)  # (draws, 13)
    # each base parameter: the truth within 3 std in at least 29 of 30 draws (3-sigma events have
    # probability 0.27 %), and the std is the spread, not a loose bound (mean z^2 = 1 +- 0.08)
    assert np.all(np.sum(np.abs(z) < 3.0, axis=0) >= draws - 1), np.abs(z).max(axis=0)
    assert 0.7 < np.mean(z**2) < 1.35, np.mean(z**2)


def test_nan_samples_are_dropped_with_a_warning(data):
    params, _, motion, loads = data
    measured = loads[:, :3].copy()
    measured[5, 1] = np.nan
    with pytest.warns(UserWarning, match="1 of 60 samples dropped"):
        res = pj.identify(params, motion, measured)
    assert res.n_samples == T - 1 and res.dropped == 1
    np.testing.assert_allclose(res.base, res.basis(params), rtol=1e-9, atol=1e-9)
    with pytest.raises(ValueError, match="measured must have shape"):
        pj.identify(params, motion, loads[:, :4])


def test_weights_scale_the_equations(data):
    params, _, motion, loads = data
    res = pj.identify(params, motion, loads[:, :3], weights=[1.0, 2.0, 0.5])
    np.testing.assert_allclose(res.base, res.basis(params), rtol=1e-9, atol=1e-9)
    with pytest.raises(ValueError, match="weights"):
        pj.identify(params, motion, loads[:, :3], weights=[1.0, 0.0, 1.0])


def test_excitation_lowers_the_condition_number_and_stays_in_the_workspace():
    params = pj.paper_params()
    exc = pj.excitation_trajectory(params, duration=DURATION, harmonics=2, samples=40, steps=10, seed=1)
    assert exc.condition_after < 0.8 * exc.condition_before
    assert np.all(np.diff(exc.history) <= 0)
    d = pj.check_motion(params, exc.motion.pose)
    assert np.nanmin(np.asarray(d.serial_margin)) >= 0.3
    assert np.nanmin(np.asarray(d.parallel_margin)) >= 0.2
    assert np.all(np.abs(exc.motion.vel) <= np.array([0.3, 0.3, 2.0]))
    assert np.all(np.abs(exc.motion.acc) <= np.array([3.0, 3.0, 20.0]))
    # the reported number is the identification's condition number on that motion
    loads = np.asarray(_LOADS(params, pj.PlatformMotion(*exc.motion)))
    res = pj.identify(params, exc.motion, loads[:, :3])
    assert res.condition == pytest.approx(exc.condition_after, rel=1e-6)


def test_the_excitation_gradient_equals_central_differences_of_its_objective():
    """The exact gradient (a forward derivative of each sample's regressor rows in its motion,
    carried back through the Fourier series) against central differences of the objective's
    value, at a start where the soft barrier is active on some limits and not on others."""
    params = pj.paper_params()
    t = np.linspace(0, DURATION, 40, endpoint=False)
    limits = (0.55, 0.2, np.array([0.3, 0.3, 2.0]), np.array([3.0, 3.0, 20.0]))  # the serial one active
    idx = reg.row_indices("actuator")

    def motion_of(c):
        return ident.fourier_motion(c, t, DURATION)

    basis = reg.base_parameters_from_regressor(np.asarray(pj.load_regressor(params, motion_of(COEF))), idx)
    value, value_and_grad = ident.excitation_objective(params, motion_of, idx, basis.leading, limits)
    (v, (cond, m)), g = jax.jit(value_and_grad)(COEF)
    v0, (cond0, m0) = jax.jit(value)(COEF)
    np.testing.assert_allclose([v, cond], [v0, cond0], rtol=1e-13)
    np.testing.assert_allclose(m, m0, rtol=1e-13)
    assert np.any(np.asarray(m) < 1.2) and np.any(np.asarray(m) > 1.2), m  # the barrier is partly active
    h = 1e-6
    steps = h * np.eye(COEF.size).reshape(COEF.size, *COEF.shape)
    values = jax.jit(jax.vmap(lambda c: value(c)[0]))(np.concatenate([COEF + steps, COEF - steps]))
    fd = ((values[: COEF.size] - values[COEF.size :]) / (2 * h)).reshape(COEF.shape)
    np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())


def test_the_spline_for_data_without_rates_is_exact_for_cubics():
    """Data without rate columns get the rates of :func:`pj.motion_from_samples` (the package's one
    spline), which must be exact for cubic polynomials, at uneven sample times."""
    t = np.sort(np.random.default_rng(0).uniform(0, 1, 40))
    poly = np.stack([1 + 2 * t - t**2 + 0.5 * t**3, -(t**3), 3 * t**2], axis=-1)
    dpoly = np.stack([2 - 2 * t + 1.5 * t**2, -3 * t**2, 6 * t], axis=-1)
    ddpoly = np.stack([-2 + 3 * t, -6 * t, 6 + 0 * t], axis=-1)
    m = pj.motion_from_samples(t, poly)  # exact for cubics
    np.testing.assert_allclose(m.vel, dpoly, atol=1e-9)
    np.testing.assert_allclose(m.acc, ddpoly, atol=1e-8)
    ts = np.linspace(0, 3, 3001)
    m = pj.motion_from_samples(ts, np.stack([np.sin(ts), np.cos(ts), ts], -1))
    assert np.abs(m.vel[:, 0] - np.cos(ts)).max() < 1e-8
    assert np.abs(m.acc[10:-10, 1] + np.cos(ts[10:-10])).max() < 1e-5
    with pytest.raises(ValueError, match="strictly increasing"):
        pj.motion_from_samples(ts[::-1], np.zeros((3001, 3)))


def _write_csv(path, t, motion, loads, params, rates=True, rows="actuator"):
    paper = pj.paper_components(params, motion.pose, pj.inverse_dynamics(params, motion))
    cols = {"t": t, "x": motion.pose[:, 0], "y": motion.pose[:, 1], "phi": motion.pose[:, 2]}
    if rates:
        for k, name in enumerate(("vx", "vy", "vphi")):
            cols[name] = motion.vel[:, k]
        for k, name in enumerate(("ax", "ay", "aphi")):
            cols[name] = motion.acc[:, k]
    names = ("f10",) + (formats.PAPER_LOAD_COLUMNS if rows == "all" else ())
    for name in names:
        for i, leg in enumerate("ABC"):
            cols[f"{name}_{leg}"] = np.asarray(getattr(paper, name))[:, i]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        w.writerows(np.column_stack(list(cols.values())).tolist())


@pytest.mark.parametrize("rows", ["actuator", "all"])
def test_identify_command(data, tmp_path, capsys, rows):
    params, t, motion, loads = data
    path = tmp_path / "measured.csv"
    _write_csv(path, t, motion, loads, params, rows=rows)
    out = tmp_path / "out"
    assert cli.main(["identify", "--data", str(path), "--rows", rows, "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["fit.png", "identified.json"]
    result = json.loads((out / "identified.json").read_text())
    basis = pj.base_parameters(params, motion, rows)
    assert result["names"] == list(basis.names)
    np.testing.assert_allclose(result["values"], basis(params), rtol=1e-8, atol=1e-9)
    assert {"std", "condition", "residual_rms", "rows"} <= set(result)
    assert "condition number" in capsys.readouterr().out


def test_identify_command_without_rates_uses_the_spline(data, tmp_path, capsys):
    params, t, motion, loads = data
    path = tmp_path / "measured.csv"
    _write_csv(path, t, motion, loads, params, rates=False)
    out = tmp_path / "out"
    assert cli.main(["identify", "--data", str(path), "--out", str(out)]) == 0
    assert "cubic spline" in capsys.readouterr().out
    values = np.asarray(json.loads((out / "identified.json").read_text())["values"])
    # the identification on the rates of the poses' not-a-knot cubic spline (the library's spline
    # is SciPy's too: this holds the command's use of it, the next check the values)
    spline = CubicSpline(t, motion.pose, axis=0, bc_type="not-a-knot")
    splined = pj.identify(params, pj.PlatformMotion(motion.pose, spline(t, 1), spline(t, 2)), loads[:, :3])
    scale = np.abs(splined.base).max()
    np.testing.assert_allclose(values, splined.base, rtol=0, atol=1e-10 * scale)
    # and the exact rates' to the spline's error at 20 samples per second (2.5e-3 of the largest)
    exact = pj.identify(params, motion, loads[:, :3])
    assert values.shape == exact.base.shape == (13,)
    np.testing.assert_allclose(values, exact.base, rtol=0, atol=1e-2 * scale)


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda rows: [r[:3] + r[4:] for r in rows], "missing column"),
        (lambda rows: rows[:3] + [rows[3][:1] + ["oops"] + rows[3][2:]] + rows[4:], "is not a number"),
        (lambda rows: rows[:1] + rows[1:][::-1], "increase strictly"),
        (lambda rows: rows[:2] + [rows[2][:1] + ["nan"] + rows[2][2:]] + rows[3:], "not finite"),
    ],
    ids=["missing-column", "text", "time-order", "nan-pose"],
)
def test_identify_command_bad_file(data, tmp_path, capsys, edit, message):
    params, t, motion, loads = data
    path = tmp_path / "measured.csv"
    _write_csv(path, t, motion, loads, params)
    rows = list(csv.reader(open(path)))
    with open(path, "w", newline="") as f:
        csv.writer(f).writerows(edit(rows))
    out = tmp_path / "out"
    assert cli.main(["identify", "--data", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and str(path) in err[0]
    assert not out.exists()
