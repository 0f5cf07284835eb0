"""Issue 31: silent wrong answers and unclear errors found by hostile inputs. Every command checks
the flags and the finiteness of what it writes, and names the input to blame; each test failed
before its fix."""

from __future__ import annotations

import contextlib
import io
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

import prr3jax as pj
from prr3jax.cli import design_files, formats
from prr3jax.cli import main as cli


def run(argv):
    """``cli.main(argv)`` in-process: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(argv)
    return code, out.getvalue(), err.getvalue()


def assert_one_line_error(code, stderr, *words):
    assert code == 2, stderr
    # a first run's compile notice (cli/notices.py), shown when compiling takes over a second,
    # may come before the error
    lines = [line for line in stderr.strip().splitlines() if ": compiling " not in line]
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    for word in words:
        assert word in lines[0], (word, lines[0])


# -- 1: simulate refuses loads that overflow, naming the input ------------------------------------


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--params", "{gravity}"], ["overflow", "gravity in", "g.toml", "1e+308"]),
        (["--payload=1e308"], ["overflow", "--payload", "1e+308"]),
        (["--duration", "1e-160"], ["--duration", "overflow"]),
    ],
)
def test_simulate_refuses_overflowing_loads_naming_the_cause(tmp_path, extra, words):
    gravity = tmp_path / "g.toml"
    gravity.write_text("gravity = [0.0, -1e308]\n")
    extra = [str(gravity) if a == "{gravity}" else a for a in extra]
    out = tmp_path / "o"
    argv = ["simulate", "--example", "rotation", "--samples", "31", "--figure-format", "none"]
    code, stdout, stderr = run(argv + extra + ["--out", str(out)])
    assert_one_line_error(code, stderr, *words)
    assert "sample index 0" in stderr or "--duration" in stderr
    assert not out.exists() and stdout == ""


# -- 2, 3, 9: loadmap: finite magnitudes of finite loads; overflow named, never an empty figure ----


def test_loadmap_joint_force_magnitude_of_huge_finite_loads_is_finite(tmp_path):
    out = tmp_path / "o"
    code, stdout, stderr = run(
        ["loadmap", "--grid", "21", "21", "--acc", "1e200", "0", "0", "--out", str(out)]
    )
    assert code == 0, stderr
    line = next(x for x in stdout.splitlines() if "max joint force" in x)
    assert "inf" not in line and "nan" not in line, line
    with np.load(out / "loadmap.npz") as f:
        peak = f["peak_joint_force"]
        rod = np.stack([f["slider_rod"], f["rod_platform"]])
    finite = np.isfinite(rod).all(-1)
    exact = np.where(finite, np.hypot(*np.moveaxis(np.where(finite[..., None], rod, 0.0), -1, 0)), 0.0)
    assert np.all(np.isfinite(exact[finite]))  # every magnitude fits float64
    assert np.nanmax(peak) == pytest.approx(np.max(exact.max(axis=(0, -1))[np.isfinite(peak)]), rel=1e-14)


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--acc", "1e308", "1e308", "0"], ["load map", "overflow", "--acc", "1e+308"]),
        (["--params", "{gravity}"], ["load map", "overflow", "gravity in", "g.toml"]),
        (
            ["--force-limit", "100", "--payload-mass", "1e308"],
            ["acceleration-capability map", "overflow", "--payload-mass", "1e+308"],
        ),
    ],
)
def test_loadmap_overflow_is_named_and_nothing_is_written(tmp_path, extra, words):
    gravity = tmp_path / "g.toml"
    gravity.write_text("gravity = [0.0, -1e308]\n")
    extra = [str(gravity) if a == "{gravity}" else a for a in extra]
    out = tmp_path / "o"
    code, stdout, stderr = run(["loadmap", "--grid", "21", "21", *extra, "--out", str(out)])
    assert_one_line_error(code, stderr, *words)
    assert "no pose of the grid is reachable" not in stderr
    assert not out.exists() and stdout == ""


# -- 5: rate columns are compared with the spline of the poses; accelerations need velocities -----

T31 = np.linspace(0.0, 3.0, 31)


def _rotation_file(path, vel=None, acc=None):
    m = pj.paper_motion(T31, "rotation")
    pose = np.asarray(m.pose)
    columns = {"t": T31, "x": pose[:, 0], "y": pose[:, 1], "phi": pose[:, 2]}
    for names, values in ((("vx", "vy", "vphi"), vel), (("ax", "ay", "aphi"), acc)):
        if values is not None:
            values = (
                np.asarray(m.vel if values == "exact" and names[0] == "vx" else m.acc)
                if isinstance(values, str)
                else np.broadcast_to(values, pose.shape)
            )
            columns.update(zip(names, values.T, strict=True))
    np.savetxt(
        path,
        np.column_stack(list(columns.values())),
        delimiter=",",
        header=", ".join(columns),
        comments="",
        fmt="%.17g",
    )
    return path


@pytest.mark.parametrize(
    "vel, acc, code, words",
    [
        ("exact", "exact", 0, []),
        (
            [100.0, 100.0, 100.0],
            None,
            0,
            [["column 'vx'", "differ by 100"], ["column 'vy'"], ["column 'vphi'"]],
        ),
        ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], 0, [["column 'vphi'", "row ", "100% of the largest"]]),
        (
            "exact",
            [0.0, 0.0, 5.0],
            0,
            [["column 'aphi'", "derivative of the cubic spline of the velocities"]],
        ),
        (None, "exact", 2, [["ax, ay, aphi given without vx, vy, vphi"]]),
    ],
)
def test_motion_file_rates_are_checked_against_the_poses(tmp_path, vel, acc, code, words):
    path = _rotation_file(tmp_path / "m.csv", vel, acc)
    out = tmp_path / "o"
    got, stdout, stderr = run(
        ["simulate", "--motion", str(path), "--figure-format", "none", "--out", str(out)]
    )
    assert got == code, stderr
    lines = stderr.strip().splitlines()
    if not words:
        assert stderr == ""
        return
    assert len(lines) == len(words), stderr  # one line per column that disagrees
    for line, line_words in zip(lines, words, strict=True):
        assert ("warning" in line) == (code == 0) and "m.csv" in line
        for word in line_words + (["row ", "tolerance 5%"] if code == 0 else []):
            assert word in line, (word, line)
    assert out.exists() == (code == 0)


def test_motion_from_samples_warns_names_the_sample_and_refuses_acc_alone():
    m = pj.paper_motion(T31, "rotation")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pj.motion_from_samples(T31, m.pose, m.vel, m.acc)  # the exact rates: no warning
    vel = np.asarray(m.vel).copy()
    vel[12, 2] *= 1.5  # one sample 50 % off
    with pytest.warns(pj.RateWarning) as caught:
        pj.motion_from_samples(T31, m.pose, vel)
    w = caught[0].message
    assert (w.name, w.sample, w.component) == ("vel", 12, 2) and "sample 12, component phi" in str(w)
    with pytest.raises(ValueError, match="acc: accelerations given without velocities"):
        pj.motion_from_samples(T31, m.pose, acc=m.acc)


# -- 10: negative values in their natural form; usage errors in one line -------------------------


@pytest.mark.parametrize(
    "argv, name, want",
    [
        (["simulate", "--wrench", "-1,0,0"], "wrench", "-1,0,0"),
        (["simulate", "--payload", "-1"], "payload", "-1"),  # parsed, then refused by its own check
        (["track", "--start-error", "-0.01,0,0"], "start_error", "-0.01,0,0"),
        (["track", "--friction", "-0.1,2"], "friction", "-0.1,2"),
        (["loadmap", "--extent", "-2e-1", "2e-1", "-2e-1", "2e-1"], "extent", [-0.2, 0.2, -0.2, 0.2]),
        (["loadmap", "--phi", "-10", "-.5", "20"], "phi", [-10.0, -0.5, 20.0]),
        (["loadmap", "--acc", "-inf", "0", "0"], "acc", [-np.inf, 0.0, 0.0]),
    ],
)
def test_negative_values_are_values(argv, name, want):
    args = cli.build_parser().parse_args(argv)
    assert getattr(args, name) == want if not isinstance(want, list) else list(getattr(args, name)) == want


@pytest.mark.parametrize(
    "argv, words",
    [
        (["simulate", "--samples", "x"], ["--samples", "expected an integer", "prr3jax simulate --help"]),
        (["simulate", "--wrench"], ["--wrench", "expected one argument"]),
        (["loadmap", "--extent", "1", "2"], ["--extent", "expected 4 arguments"]),
        (["simulate", "--nope"], ["unrecognized arguments: --nope", "--help"]),
        (["nope"], ["invalid choice", "prr3jax --help"]),
    ],
)
def test_usage_errors_are_one_line_pointing_to_help(tmp_path, argv, words):
    code, stdout, stderr = run(argv + ["--out", str(tmp_path / "o")])
    assert_one_line_error(code, stderr, *words)
    assert "usage:" not in stderr


# -- 13, 16, 17: a byte-order mark, an empty --out, --samples with --motion ----------------------


def test_a_utf8_byte_order_mark_is_accepted_in_params_config_and_data_files(tmp_path):
    bom = "\ufeff"
    params = tmp_path / "p.toml"
    params.write_text(bom + "gravity = [0.0, -9.0]\n", encoding="utf-8")
    assert list(np.asarray(formats.load_params(params).gravity)) == [0.0, -9.0]
    config = tmp_path / "c.toml"
    config.write_text(bom + "steps = 3\n[task]\nsamples = 5\n", encoding="utf-8")
    assert design_files.load_problem(config).task.t.shape == (5,)
    m = pj.paper_motion(np.linspace(0.0, 3.0, 6), "rotation")
    f10 = np.asarray(pj.inverse_dynamics(pj.paper_params(), m).actuator)
    rows = np.column_stack([np.linspace(0.0, 3.0, 6), np.asarray(m.pose), f10])
    text = "t,x,y,phi,f10_A,f10_B,f10_C\n" + "\n".join(",".join(f"{v:.17g}" for v in r) for r in rows) + "\n"
    (tmp_path / "plain.csv").write_text(text, encoding="utf-8")
    (tmp_path / "bom.csv").write_text(bom + text, encoding="utf-8")
    plain = formats.read_measurements(tmp_path / "plain.csv", pj.paper_params())
    marked = formats.read_measurements(tmp_path / "bom.csv", pj.paper_params())
    np.testing.assert_array_equal(marked.t, plain.t)
    np.testing.assert_array_equal(marked.measured, plain.measured)


@pytest.mark.parametrize(
    "argv, words",
    [
        (["simulate", "--out", ""], ["--out", "empty path", "--out ."]),
        (["loadmap", "--out", " "], ["--out", "empty path"]),
        (["simulate", "--motion", "{file}", "--samples", "7", "--out", "{out}"], ["--samples", "--motion"]),
    ],
)
def test_empty_out_and_samples_with_a_motion_file_are_refused(tmp_path, argv, words):
    path = _rotation_file(tmp_path / "m.csv")
    out = tmp_path / "o"
    argv = [str(path) if a == "{file}" else str(out) if a == "{out}" else a for a in argv]
    before = sorted(p.name for p in tmp_path.iterdir())
    code, stdout, stderr = run(argv)
    assert_one_line_error(code, stderr, *words)
    assert sorted(p.name for p in tmp_path.iterdir()) == before


# -- 11: motion-file times in another unit: a clear line naming the file, row and column 't' -------


def test_spline_rates_do_not_depend_on_the_time_unit_and_overflow_is_named():
    m = pj.paper_motion(T31, "rotation")
    ref = pj.motion_from_samples(T31, m.pose)
    for scale in (1e-100, 1e100, 1e300):
        got = pj.motion_from_samples(T31 * scale, m.pose)
        np.testing.assert_allclose(np.asarray(got.vel) * scale, ref.vel, rtol=0, atol=1e-14)
        if scale < 1e150:  # at 1e300 the accelerations (1e-600) underflow to 0, as they should
            np.testing.assert_allclose(np.asarray(got.acc) * scale**2, ref.acc, rtol=0, atol=1e-13)
        assert np.all(np.isfinite(got.acc))
    with pytest.raises(
        pj.TimeScaleError, match=r"t: the rates of the samples overflow float64 at sample 0"
    ) as info:
        pj.motion_from_samples(T31 * 1e-300, m.pose)
    assert info.value.sample == 0 and "seconds" in str(info.value)


def test_motion_file_times_too_close_name_the_file_row_and_time_column(tmp_path):
    path = tmp_path / "m.csv"
    pose = np.asarray(pj.paper_motion(T31, "rotation").pose)
    np.savetxt(
        path,
        np.column_stack([T31 * 1e-300, pose]),
        delimiter=",",
        header="t,x,y,phi",
        comments="",
        fmt="%.17g",
    )
    out = tmp_path / "o"
    code, stdout, stderr = run(
        ["simulate", "--motion", str(path), "--figure-format", "none", "--out", str(out)]
    )
    assert_one_line_error(code, stderr, "m.csv: row 2, column 't'", "overflow", "seconds")
    assert not out.exists()


# -- 9, 12: track names an overflowing payload; a zero smoothing velocity is refused up front -----


@pytest.mark.parametrize(
    "options, words",
    [
        (["--payload", "1e308"], ["robot's loads", "overflow", "--payload", "1e+308"]),
        (["--model-payload", "1e308"], ["model's loads", "overflow", "--model-payload"]),
        (["--friction", "0.1,2,0"], ["--friction", "VS", "> 0"]),
    ],
)
def test_track_overflow_and_zero_smoothing_are_named_up_front(tmp_path, options, words):
    out = tmp_path / "o"
    code, stdout, stderr = run(
        ["track", "--samples", "11", "--figure-format", "none", *options, "--out", str(out)]
    )
    assert_one_line_error(code, stderr, *words)
    assert "leaves the workspace" not in stderr and not out.exists()


# -- 7: a motion file has the limits of --samples ---------------------------------------------------


def test_motion_files_beyond_the_limits_are_refused_before_reading(tmp_path, monkeypatch):
    n = formats.MAX_MOTION_ROWS + 1
    t = np.arange(n) * 1e-3
    path = tmp_path / "long.csv"
    np.savetxt(
        path,
        np.column_stack([t, np.zeros((n, 3))]),
        delimiter=",",
        header="t,x,y,phi",
        comments="",
        fmt="%.6g",
    )
    out = tmp_path / "o"
    code, stdout, stderr = run(
        ["simulate", "--motion", str(path), "--figure-format", "none", "--out", str(out)]
    )
    assert_one_line_error(code, stderr, "long.csv", f"{n:,} data rows", "100,000")
    monkeypatch.setattr(formats, "MAX_MOTION_BYTES", 1000)
    with pytest.raises(formats.MotionFileError, match="MiB; a motion file may hold at most"):
        formats.read_motion_csv(path)
    assert not out.exists()


# -- 8: a payload or platform centre of mass beyond the platform ------------------------------------


def test_payload_and_platform_centre_beyond_the_platform_exit_2_naming_the_escape(tmp_path):
    out = tmp_path / "o"
    code, stdout, stderr = run(
        ["simulate", "--payload=1,1e10,0", "--figure-format", "none", "--out", str(out)]
    )
    assert_one_line_error(code, stderr, "--payload", "outside the platform", "allow_outside_com = true")
    far = tmp_path / "far.toml"
    far.write_text("platform_com = [10.0, 0.0]\n")
    code, stdout, stderr = run(
        ["simulate", "--params", str(far), "--figure-format", "none", "--out", str(out)]
    )
    assert_one_line_error(code, stderr, "far.toml", "platform_com", "allow_outside_com")
    assert not out.exists()
    far.write_text("platform_com = [10.0, 0.0]\nallow_outside_com = true\n")
    assert float(formats.load_params(far).platform_com[0]) == 10.0


# -- 15: python -m prr3jax handles Ctrl-C at start-up as the console script does ------------------


@pytest.mark.skipif(not hasattr(signal, "SIGINT") or os.name != "posix", reason="POSIX signals")
def test_python_dash_m_exits_130_with_one_line_at_any_moment_of_start_up(tmp_path):
    repo = Path(__file__).resolve().parents[2]
    env = dict(os.environ, PYTHONPATH=f"{repo}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    argv = [sys.executable, "-m", "prr3jax", "simulate", "--example", "rotation", "--samples", "31"]
    for delay in (0.5, 1.0, 1.5):
        proc = subprocess.Popen(
            argv + ["--dpi", "30", "--out", "o"], cwd=tmp_path, env=env, stderr=subprocess.PIPE, text=True
        )
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=120)
        assert proc.returncode == 130, (delay, stderr)
        lines = stderr.strip().splitlines()
        assert len(lines) == 1 and "interrupted" in lines[0] and "Traceback" not in stderr, (delay, stderr)
        assert "Exception ignored" not in stderr


@pytest.mark.parametrize(
    "options, words",
    [
        (["--kp", "1e12", "--kd", "2e6"], ["--kd", "solver steps", "smaller --kp/--kd"]),
        (["--friction", "1e6,1e6"], ["--friction MU", "solver steps"]),
        (["--friction", "0.1,1e8"], ["--friction B", "solver steps"]),
    ],
)
def test_track_refuses_a_closed_loop_too_stiff_for_the_solver_before_integrating(tmp_path, options, words):
    out = tmp_path / "o"
    start = time.perf_counter()
    argv = ["track", "--samples", "11", "--figure-format", "none", *options, "--out", str(out)]
    code, stdout, stderr = run(argv)
    assert_one_line_error(code, stderr, *words)
    assert "max_steps" not in stderr and "rtol" not in stderr and not out.exists()
    assert time.perf_counter() - start < 60  # refused up front, not after a long integration


# -- 9: optimize names an input that overflows, not a singular task pose ---------------------------


def test_optimize_names_an_overflowing_payload(tmp_path):
    out = tmp_path / "o"
    code, stdout, stderr = run(
        ["optimize", "--payload=1e308", "--steps", "1", "--samples", "8", "--out", str(out)]
    )
    # the first-run compile notice (cli/notices.py) may come first; the error is then one line
    error = "\n".join(line for line in stderr.splitlines() if "compiling the design problem" not in line)
    assert_one_line_error(code, error, "overflow", "--payload", "1e+308")
    assert "singular" not in stderr
    assert not out.exists()


# -- 8: force components at rounding level are named as such, not printed as loads -------------


def test_peak_table_names_components_that_are_rounding_noise():
    from prr3jax.cli import simulate as sim_cli
    from prr3jax.core.results import Simulation

    t = np.linspace(0.0, 1.0, 5)
    rng = np.random.default_rng(31)
    series = {n: 10.0 + rng.random((5, 3)) for n in sim_cli.LOADS + ("p10",)}
    series["f32y"] = 1e5 * np.ones((5, 3))
    plain = Simulation("x", t, np.zeros((5, 3)), dict(series))
    assert sim_cli.rounding_noise_note(plain) is None
    assert "rounding noise" not in sim_cli.peak_table(plain)
    series["f21x"] = 1e-6 * rng.random((5, 3))  # below 1e-9 of the 1e5 N of every sample
    series["f10"][:, 2] = 1e-7
    noisy = Simulation("x", t, np.zeros((5, 3)), series)
    note = sim_cli.rounding_noise_note(noisy)
    assert note is not None and "f21x_A, f21x_B, f21x_C" in note and "f10_C" in note
    assert "f10_A" not in note and note in sim_cli.peak_table(noisy)
