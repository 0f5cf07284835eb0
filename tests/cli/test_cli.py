"""The ``prr3jax simulate`` command: files, values, summary and failure modes (issue 3).

Expected values are recomputed here through the public API (paper_motion, inverse_dynamics,
paper_components, inverse_kinematics), never through prr3jax.cli.simulate.
"""

from __future__ import annotations

import contextlib
import csv
import io
import os
import re
import subprocess
import sys
from pathlib import Path

import jax
import matplotlib.image
import numpy as np
import pytest

import prr3jax as pj
from prr3jax.cli import plots, simulate
from prr3jax.cli.main import main

LEG_COLUMNS = ["lam", "phi21", "phi32", "f10", "f10y", "m10", "f21x", "f21y", "f32x", "f32y"]
HEADER = ["t", "x", "y", "phi"] + [f"{name}_{leg}" for leg in "ABC" for name in LEG_COLUMNS]
PAPER_FIGURES = {
    "translation": ["fig02_f10y", "fig03_m10", "fig04_f21x", "fig05_f21y", "fig06_f32x", "fig07_f32y"],
    "rotation": ["fig08_f10y", "fig09_m10", "fig10_f21x", "fig11_f21y", "fig12_f32x", "fig13_f32y"],
}
EXTRA_FIGURES = ["actuator_forces", "actuator_powers", "overview"]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
FAST = ["--samples", "31", "--figure-format", "none"]


def run(argv: list[str]) -> tuple[int, str, str]:
    """``main(argv)`` in-process; returns (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


@jax.jit
def library_loads(params, motion):
    loads = pj.inverse_dynamics(params, motion)
    return pj.paper_components(params, motion.pose, loads), pj.inverse_kinematics(params, motion.pose)


def expected_columns(example: str, samples: int, params=None) -> dict[str, np.ndarray]:
    """The CSV's columns recomputed from the public API."""
    params = pj.paper_params() if params is None else params
    t = np.linspace(0.0, 3.0, samples)
    motion = pj.paper_motion(t, example)
    paper, legs = library_loads(params, motion)
    pose = np.asarray(motion.pose)
    cols = {"t": t, "x": pose[:, 0], "y": pose[:, 1], "phi": pose[:, 2]}
    for i, leg in enumerate("ABC"):
        for name in ("lam", "phi21", "phi32"):
            cols[f"{name}_{leg}"] = np.asarray(getattr(legs, name))[:, i]
        for name in ("f10", "f10y", "m10", "f21x", "f21y", "f32x", "f32y"):
            cols[f"{name}_{leg}"] = np.asarray(getattr(paper, name))[:, i]
    return cols


def assert_columns_match(actual, expected: dict[str, np.ndarray]) -> None:
    for name, want in expected.items():
        got = np.asarray(actual[name])
        assert got.shape == want.shape, name
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.max(np.abs(want)), err_msg=name)


def tree(path: Path) -> dict[str, bytes]:
    """Every file under ``path`` with its content, by relative name."""
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    """One full ``prr3jax simulate`` with no arguments, in a fresh working directory."""
    cwd = tmp_path_factory.mktemp("default")
    old = os.getcwd()
    os.chdir(cwd)
    try:
        code, stdout, stderr = run(["simulate"])
    finally:
        os.chdir(old)
    return code, stdout, stderr, cwd / "prr3jax-out"


# -- a default run --------------------------------------------------------------------------------


@pytest.mark.quick
def test_default_run_writes_both_paper_examples(default_run):
    code, _, stderr, out = default_run
    assert code == 0, stderr
    assert sorted(p.name for p in out.iterdir()) == ["rotation", "translation"]
    for example, figures in PAPER_FIGURES.items():
        names = {p.name for p in (out / example).iterdir()}
        assert names == {"loads.csv", "run.json"} | {f"{stem}.png" for stem in figures + EXTRA_FIGURES}
    assert not [p for p in out.parent.iterdir() if p.name != "prr3jax-out"]  # no temporary leftovers


def test_csv_has_exact_header_and_plain_format(default_run):
    out = default_run[3]
    text = (out / "translation" / "loads.csv").read_text()
    lines = text.splitlines()
    assert lines[0] == ",".join(HEADER)
    rows = list(csv.reader(io.StringIO(text)))
    assert len(rows) == 302 and all(len(row) == len(HEADER) for row in rows)
    assert all(" " not in cell for row in rows for cell in row)
    assert np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1).shape == (301, len(HEADER))


@pytest.mark.parametrize("example", ["translation", "rotation"])
def test_csv_values_equal_library_loads(default_run, example):
    table = np.genfromtxt(default_run[3] / example / "loads.csv", delimiter=",", names=True)
    assert list(table.dtype.names) == HEADER
    expected = expected_columns(example, 301)
    np.testing.assert_array_equal(table["t"], np.linspace(0.0, 3.0, 301))
    assert_columns_match(table, expected)


def test_figures_are_valid_pngs(default_run):
    out = default_run[3]
    for example, figures in PAPER_FIGURES.items():
        for stem in figures + EXTRA_FIGURES:
            path = out / example / f"{stem}.png"
            assert path.read_bytes()[:8] == PNG_MAGIC, path
            height, width, _ = matplotlib.image.imread(path).shape
            assert height >= 300 and width >= 400, path


def test_paper_figure_captions():
    assert (
        plots.caption("f10y", "translation") == "Fig. 2 – Joint forces $f_{10y}^A$, $f_{10y}^B$, $f_{10y}^C$"
    )
    assert plots.caption("m10", "rotation") == "Fig. 9 – Joint torques $m_{10}^A$, $m_{10}^B$, $m_{10}^C$"
    assert plots.caption("f32y", "general") == "Joint forces $f_{32y}^A$, $f_{32y}^B$, $f_{32y}^C$"


def test_summary_table_gives_peaks_and_times(default_run):
    code, stdout, _, _ = default_run
    assert code == 0
    for example in ("translation", "rotation"):
        section = stdout.split(f"\n{example}:")[1].split("\n\n")[0]
        cols = expected_columns(example, 301)
        t = cols["t"]
        rows = {line.split()[0]: line for line in section.splitlines()[1:] if line[:1].isalpha()}
        for name in ("f10", "f10y", "m10", "f21x", "f21y", "f32x", "f32y"):
            cells = re.findall(r"(\d+\.\d+) @ (\d+\.\d+) s", rows[name])
            assert len(cells) == 3, rows[name]
            for (value, at), leg in zip(cells, "ABC", strict=True):
                values = np.abs(cols[f"{name}_{leg}"])
                k = int(np.argmax(values))
                assert float(value) == pytest.approx(values[k], abs=1e-4), (example, name, leg)
                assert float(at) == pytest.approx(t[k], abs=0.005), (example, name, leg)
        assert "p10" in rows
        assert f"prr3jax-out{os.sep}{example}" in section


# -- other options ----------------------------------------------------------------------------------


def test_npz_format(tmp_path):
    code, stdout, stderr = run(
        ["simulate", "--example", "rotation", "--format", "npz", "--out", str(tmp_path)] + FAST
    )
    assert code == 0, stderr
    assert sorted(p.name for p in (tmp_path / "rotation").iterdir()) == ["loads.npz", "run.json"]
    with np.load(tmp_path / "rotation" / "loads.npz") as data:
        assert sorted(data.files) == sorted(HEADER)
        assert_columns_match(data, expected_columns("rotation", 31))
    assert "rotation" in stdout


def test_params_file_changes_the_robot(tmp_path):
    params_file = tmp_path / "robot.toml"
    params_file.write_text(
        "# heavier platform, longer rod on leg C\nplatform_mass = 4.5\nrod_length = [0.2, 0.2, 0.21]\n"
    )
    out = tmp_path / "out"
    code, _, stderr = run(
        ["simulate", "--example", "translation", "--params", str(params_file), "--out", str(out)] + FAST
    )
    assert code == 0, stderr
    l2 = np.array([0.2, 0.2, 0.21])  # rod_com, rod_inertia, platform_inertia re-derived (load_params)
    params = pj.paper_params().replace(
        platform_mass=4.5,
        rod_length=l2,
        rod_com=l2 / 2,
        rod_inertia=1.5 * l2**2 / 12,
        platform_inertia=4.5e-2 / 4,
    )
    table = np.genfromtxt(out / "translation" / "loads.csv", delimiter=",", names=True)
    assert_columns_match(table, expected_columns("translation", 31, params))
    paper = expected_columns("translation", 31)
    assert not np.allclose(table["f10_A"], paper["f10_A"])


def test_general_example_with_reachable_robot_uses_unnumbered_figure_names(tmp_path):
    params_file = tmp_path / "long_rods.toml"
    params_file.write_text("rod_length = 0.26\n")
    out = tmp_path / "out"
    argv = ["simulate", "--example", "general", "--params", str(params_file), "--out", str(out)]
    code, _, stderr = run(argv + ["--samples", "31", "--dpi", "50"])
    assert code == 0, stderr
    names = {p.stem for p in (out / "general").glob("*.png")}
    assert names == {"f10y", "m10", "f21x", "f21y", "f32x", "f32y"} | set(EXTRA_FIGURES)


@pytest.mark.parametrize("bad", ["1", "0", "-3", "many"])
def test_samples_must_be_an_integer_of_at_least_two(tmp_path, bad):
    code, _, stderr = run(["simulate", "--samples", bad, "--out", str(tmp_path / "out")])
    assert code == 2
    assert "--samples" in stderr and "Traceback" not in stderr
    assert not list(tmp_path.iterdir())


def test_two_samples_are_the_ends_of_the_motion(tmp_path):
    code, _, stderr = run(
        [
            "simulate",
            "--example",
            "rotation",
            "--samples",
            "2",
            "--figure-format",
            "none",
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 0, stderr
    table = np.genfromtxt(tmp_path / "rotation" / "loads.csv", delimiter=",", names=True)
    np.testing.assert_array_equal(table["t"], [0.0, 3.0])


# -- failures -------------------------------------------------------------------------------------


def first_unreachable_sample(samples: int) -> tuple[int, int]:
    """(sample index, leg index) where the general motion first leaves the workspace."""
    t = np.linspace(0.0, 3.0, samples)
    flags = np.asarray(pj.inverse_dynamics(pj.paper_params(), pj.paper_motion(t, "general")).flags)
    k = int(np.flatnonzero(flags.any(axis=-1))[0])
    return k, int(np.flatnonzero(flags[k])[0])


def test_general_example_fails_with_leg_sample_and_pose(tmp_path):
    out = tmp_path / "out"
    code, stdout, stderr = run(["simulate", "--example", "general", "--samples", "31", "--out", str(out)])
    k, leg = first_unreachable_sample(31)
    t = np.linspace(0.0, 3.0, 31)[k]
    pose = np.asarray(pj.paper_motion(t, "general").pose)
    assert code == 2
    assert (k, leg) == (23, 0)  # leg A leaves its reach between t = 2.2 and 2.3 s
    assert len(stderr.strip().splitlines()) == 1 and "Traceback" not in stderr
    assert f"leg {'ABC'[leg]}" in stderr and f"sample index {k} " in stderr and f"t = {t:.6g} s" in stderr
    assert f"x = {pose[0]:.6g} m" in stderr and f"phi = {pose[2]:.6g} rad" in stderr
    assert pj.describe_flags(pj.FLAG_UNREACHABLE) in stderr
    assert stdout == ""
    assert not list(tmp_path.iterdir())


def test_debug_shows_the_traceback(tmp_path):
    code, _, stderr = run(["simulate", "--example", "general", "--debug", "--out", str(tmp_path)] + FAST)
    assert code == 2 and "Traceback" in stderr and "leg A" in stderr


@pytest.mark.parametrize(
    "content, needles",
    [
        ("rod_mass = [1.5, 1.5\n", ["not valid TOML"]),
        ("rod_mas = 2.0\n", ["unknown field 'rod_mas'", "did you mean 'rod_mass'"]),
        ("slider_mass = -1.0\n", ["slider_mass", "not physical", "> 0"]),
        ("platform_inertia = nan\n", ["platform_inertia", "finite"]),
        ("gravity = [0.0, inf]\n", ["gravity", "finite"]),
        ("rod_length = [0.2, 0.2]\n", ["rod_length", "3 numbers"]),
        ("platform_mass = 'heavy'\n", ["platform_mass", "expected numbers"]),
    ],
)
def test_bad_params_file_fails_cleanly(tmp_path, content, needles):
    params_file = tmp_path / "bad.toml"
    params_file.write_text(content)
    out = tmp_path / "out"
    code, stdout, stderr = run(["simulate", "--params", str(params_file), "--out", str(out)] + FAST)
    assert code == 2
    assert "Traceback" not in stderr and len(stderr.strip().splitlines()) == 1
    assert str(params_file) in stderr
    for needle in needles:
        assert needle in stderr
    assert stdout == "" and not out.exists()


def test_warnings_are_one_line_each(tmp_path, monkeypatch):
    def near_singular(sim, diag):
        return "leg B: close to a serial singularity at sample 7"

    monkeypatch.setattr(simulate, "near_singular_note", near_singular)
    code, _, stderr = run(["simulate", "--example", "rotation", "--out", str(tmp_path)] + FAST)
    assert code == 0
    assert stderr == "prr3jax simulate: warning: leg B: close to a serial singularity at sample 7\n"


def test_missing_params_file(tmp_path):
    code, _, stderr = run(
        ["simulate", "--params", str(tmp_path / "none.toml"), "--out", str(tmp_path / "o")] + FAST
    )
    assert code == 2 and "none.toml" in stderr and "Traceback" not in stderr


def test_unwritable_out(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    for out in (blocker, blocker / "sub"):
        code, _, stderr = run(["simulate", "--example", "rotation", "--out", str(out)] + FAST)
        assert code == 2 and "cannot write" in stderr and "Traceback" not in stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]


def test_failed_runs_leave_earlier_results_untouched(tmp_path, monkeypatch):
    out = tmp_path / "out"
    assert (
        run(["simulate", "--example", "rotation", "--out", str(out), "--samples", "31", "--dpi", "50"])[0]
        == 0
    )
    before = tree(out)
    assert "rotation/loads.csv" in before and "rotation/overview.png" in before

    # the motion leaves the workspace: nothing is written at all
    assert run(["simulate", "--example", "general", "--out", str(out)] + FAST)[0] == 2
    assert tree(out) == before

    # writing fails half-way (a figure half-written, then the disk is full)
    def disk_full(jobs, worker=None):
        assert jobs[0].path.name == "fig08_f10y.png"
        jobs[0].path.write_bytes(b"\x89PNG half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(simulate, "save_figures", disk_full)
    code, _, stderr = run(["simulate", "--example", "rotation", "--out", str(out), "--samples", "31"])
    assert code == 2 and "No space left on device" in stderr and "Traceback" not in stderr
    assert tree(out) == before

    # interrupted while writing: exit 130, temporary files removed
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(simulate, "save_figures", interrupted)
    code, _, stderr = run(["simulate", "--example", "rotation", "--out", str(out), "--samples", "31"])
    assert code == 130 and "interrupted" in stderr
    assert tree(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]

    # a successful run replaces the earlier result as a whole
    monkeypatch.undo()
    assert run(["simulate", "--example", "rotation", "--out", str(out), "--format", "npz"] + FAST)[0] == 0
    assert sorted(tree(out)) == ["rotation/loads.npz", "rotation/run.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


# -- the real entry point -------------------------------------------------------------------------


def test_help_explains_every_option():
    code, stdout, stderr = run(["simulate", "--help"])  # the parser itself: no process needed
    assert code == 0, stderr
    for option in (
        "--example",
        "--samples",
        "--params",
        "--out",
        "--format",
        "--figure-format",
        "--dpi",
        "--debug",
    ):
        assert option in stdout
    assert "TOML" in stdout and "0..3 s" in stdout


def test_module_entry_point_runs_in_float64(tmp_path):
    """A fresh process (no test conftest) must enable float64 itself."""
    proc = subprocess.run(
        [sys.executable, "-m", "prr3jax", "simulate", "--example", "translation", "--out", "res"] + FAST,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    table = np.genfromtxt(tmp_path / "res" / "translation" / "loads.csv", delimiter=",", names=True)
    assert_columns_match(table, expected_columns("translation", 31))


@pytest.mark.parametrize("environment", [None, "0"])
def test_simulate_compiles_quickly_unless_the_environment_says(monkeypatch, environment):
    """simulate's programs run once on few samples: XLA's quick compilation for the command
    (restored after it), unless JAX_DISABLE_MOST_OPTIMIZATIONS is set in the environment."""
    name = "jax_disable_most_optimizations"
    seen = []

    def record(*args, **kwargs):
        seen.append(jax.config.read(name))
        raise simulate.SimulationError("stop here")

    monkeypatch.setattr(simulate, "simulate", record)
    if environment is None:
        monkeypatch.delenv("JAX_DISABLE_MOST_OPTIMIZATIONS", raising=False)
    else:
        monkeypatch.setenv("JAX_DISABLE_MOST_OPTIMIZATIONS", environment)
    before = jax.config.read(name)
    jax.config.update(name, False)
    try:
        code, _, stderr = run(["simulate", "--example", "rotation", "--out", "unused"] + FAST)
        after = jax.config.read(name)
    finally:
        jax.config.update(name, before)
    assert code == 2 and "stop here" in stderr
    assert seen == [environment is None] and after is False
