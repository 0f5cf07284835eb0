"""``prr3jax simulate --motion FILE.csv``, ``--duration``/``--scale``, ``--animate`` and the
``run.json`` of every command (in-process ``main`` calls)."""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import json

import jax
import numpy as np
import pytest

import prr3jax as pj
from prr3jax.cli import simulate
from prr3jax.cli.main import main

N = 31
T = np.linspace(0.0, 3.0, N)
SCALE = 0.6  # the general example shrunk to fit the paper's robot


def run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


def exact_motion():
    m = pj.paper_motion(T, "general")
    return pj.PlatformMotion(*(SCALE * np.asarray(a) for a in m))


def write_csv(path, columns: dict):
    np.savetxt(
        path,
        np.column_stack(list(columns.values())),
        delimiter=",",
        header=", ".join(columns),
        comments="",
        fmt="%.17g",
    )
    return path


def pose_columns(motion):
    return {"t": T, "x": motion.pose[:, 0], "y": motion.pose[:, 1], "phi": motion.pose[:, 2]}


def read_table(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


@jax.jit
def paper_loads(params, motion, wrench):
    loads = pj.inverse_dynamics(params, motion, wrench=wrench)
    return pj.paper_components(params, motion.pose, loads)


def f10_of(table_header, table):
    return table[:, [table_header.index(f"f10_{leg}") for leg in "ABC"]]


@pytest.fixture(scope="module")
def pose_only_run(tmp_path_factory):
    """A file with poses only: figures, animation and run.json."""
    tmp = tmp_path_factory.mktemp("motion")
    path = write_csv(tmp / "my_move.csv", pose_columns(exact_motion()))
    code, stdout, stderr = run(["simulate", "--motion", path, "--out", tmp / "out", "--animate", "--dpi", 40])
    assert code == 0, stderr
    return tmp, path, stdout


def test_motion_file_writes_the_paper_columns_one_row_per_sample(pose_only_run):
    tmp, path, stdout = pose_only_run
    directory = tmp / "out" / "my_move"
    header, table = read_table(directory / "loads.csv")
    paper = simulate.simulate(pj.paper_params(), "translation", 2)
    assert header == list(simulate.load_columns(paper))  # exactly the paper examples' columns
    assert table.shape == (N, len(header))
    np.testing.assert_array_equal(table[:, 0], T)  # times as in the file
    for name in ("actuator_forces.png", "overview.png", "f10y.png", "motion.gif", "run.json"):
        assert (directory / name).stat().st_size > 0
    assert "my_move: peak |value| per leg" in stdout and "motion file" in stdout


@pytest.mark.parametrize("example", ["rotation", "translation"])
def test_animation_text_covers_no_part_of_the_robot(example):
    """Issue 32: the force labels sat on the sliders. No text of a frame (the leg names; the
    values are in the title) may hold a point of the sliders, rods, platform or path of G."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from prr3jax.cli import plots

    params = pj.paper_params()
    sim = simulate.simulate(params, example, 31)
    fig = Figure(figsize=(5.5, 5.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for k in (0, 10, 20, 30):
        plots.draw_motion_frame(ax, sim, params, k, newton_per_m=plots.motion_force_scale(sim, params))
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        boxes = [t.get_window_extent(renderer) for t in ax.texts if t.get_text()]
        assert len(boxes) == 3 and all(leg in ax.get_title() for leg in ("A ", "B ", "C "))
        for line in ax.lines:
            if line.get_color() == "0.6":  # the base triangle (guides), not a moving part
                continue
            xy = np.asarray(line.get_xydata())
            dense = np.concatenate(
                [xy[:1]] + [np.linspace(a, b, 25) for a, b in zip(xy[:-1], xy[1:], strict=True)]
            )
            points = ax.transData.transform(dense)
            for box in boxes:
                inside = (points >= [box.x0, box.y0]).all(1) & (points <= [box.x1, box.y1]).all(1)
                assert not inside.any(), (k, box)


def test_pose_only_file_gives_the_spline_rates_loads(pose_only_run):
    tmp, _, _ = pose_only_run
    header, table = read_table(tmp / "out" / "my_move" / "loads.csv")
    motion = pj.motion_from_samples(T, exact_motion().pose)
    want = paper_loads(pj.paper_params(), motion, np.zeros(3))
    np.testing.assert_allclose(f10_of(header, table), want.f10, rtol=1e-12, atol=1e-12)


def test_run_json_describes_the_run(pose_only_run):
    tmp, path, _ = pose_only_run
    record = json.loads((tmp / "out" / "my_move" / "run.json").read_text())
    assert record["prr3jax_version"] == pj.__version__
    assert record["argv"][:3] == ["simulate", "--motion", str(path)]
    assert record["command"].startswith("prr3jax simulate --motion ")
    assert set(pj.PARAM_FIELDS) <= set(record["params"])
    assert record["params"]["rod_length"] == {"value": [0.2, 0.2, 0.2], "unit": "m"}
    assert all(v["unit"] != "unknown" for v in record["params"].values())
    assert record["motion"]["kind"] == "file"
    assert record["motion"]["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert record["payload"] is None and record["wrench"] is None
    header, _ = read_table(tmp / "out" / "my_move" / "loads.csv")
    assert list(record["columns"]) == header
    assert record["columns"]["m10_A"] == "N m" and record["columns"]["phi21_B"] == "rad"


def test_rate_columns_are_used_as_given(tmp_path):
    m = exact_motion()
    cols = pose_columns(m)
    cols.update(zip(("vx", "vy", "vphi"), m.vel.T, strict=True))
    cols.update(zip(("ax", "ay", "aphi"), m.acc.T, strict=True))
    path = write_csv(tmp_path / "rates.csv", cols)
    code, _, stderr = run(["simulate", "--motion", path, "--out", tmp_path / "o", "--figure-format", "none"])
    assert code == 0, stderr
    header, table = read_table(tmp_path / "o" / "rates" / "loads.csv")
    want = paper_loads(pj.paper_params(), m, np.zeros(3))
    np.testing.assert_allclose(f10_of(header, table), want.f10, rtol=1e-13, atol=1e-13)


def test_wrench_columns_act_on_the_platform(tmp_path):
    m = exact_motion()
    wrench = np.column_stack([np.full(N, 5.0), -3.0 * T, np.full(N, 0.2)])
    cols = pose_columns(m) | {"Fx": wrench[:, 0], "Fy": wrench[:, 1], "Mz": wrench[:, 2]}
    path = write_csv(tmp_path / "pushed.csv", cols)
    code, _, stderr = run(["simulate", "--motion", path, "--out", tmp_path / "o", "--figure-format", "none"])
    assert code == 0, stderr
    header, table = read_table(tmp_path / "o" / "pushed" / "loads.csv")
    motion = pj.motion_from_samples(T, m.pose)
    want = paper_loads(pj.paper_params(), motion, wrench).f10
    without = paper_loads(pj.paper_params(), motion, np.zeros(3)).f10
    np.testing.assert_allclose(f10_of(header, table), want, rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(want - without)) > 1.0
    record = json.loads((tmp_path / "o" / "pushed" / "run.json").read_text())
    assert record["wrench"]["frame"] == "base" and record["wrench"]["point"] == "G"


BAD_FILES = {
    "missing column": ("t, x, y\n0, 0, 0\n1, 0, 0\n", ["row 1", "missing column phi"]),
    "unknown column": ("t, x, y, phi, Mzz\n0, 0, 0, 0, 0\n1, 0, 0, 0, 0\n", ["column 5", "'Mzz'", "'Mz'"]),
    "partial group": ("t, x, y, phi, vx\n0, 0, 0, 0, 0\n1, 0, 0, 0, 0\n", ["missing column vy, vphi"]),
    "non-monotonic time": ("t,x,y,phi\n0,0,0,0\n0.2,0,0,0\n0.1,0,0,0\n", ["row 4", "column 't'"]),
    "nan": ("t,x,y,phi\n0,0,0,0\n0.1,nan,0,0\n", ["row 3", "column 'x'", "not finite"]),
    "text": ("t,x,y,phi\n0,0,0,0\n0.1,0,abc,0\n", ["row 3", "column 'y'", "not a number: 'abc'"]),
    "short row": ("t,x,y,phi\n0,0,0,0\n0.1,0,0\n", ["row 3", "3 values for 4 columns"]),
    "one sample": ("t,x,y,phi\n0,0,0,0\n", ["1 data rows"]),
    "empty": ("", ["empty motion file"]),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_motion_file_exits_2_with_one_line(tmp_path, case):
    text, needles = BAD_FILES[case]
    path = tmp_path / "bad.csv"
    path.write_text(text)
    code, stdout, stderr = run(["simulate", "--motion", path, "--out", tmp_path / "o"])
    assert code == 2
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0], stderr
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    assert not (tmp_path / "o").exists()


def test_motion_leaving_the_workspace_names_row_time_pose_and_leg(tmp_path):
    m = pj.paper_motion(T, "general")  # full size: leaves the paper robot's workspace
    path = write_csv(tmp_path / "far.csv", pose_columns(pj.PlatformMotion(*(np.asarray(a) for a in m))))
    code, _, stderr = run(["simulate", "--motion", path, "--out", tmp_path / "o"])
    assert code == 2
    line = stderr.strip()
    assert len(line.splitlines()) == 1
    for needle in (f"motion file {path}", "leaves the workspace at row", "t = ", "pose x = ", "leg "):
        assert needle in line, line
    assert not (tmp_path / "o").exists()


def test_duration_and_scale_shape_the_paper_example(tmp_path):
    argv = ["simulate", "--example", "general", "--scale", SCALE, "--duration", 6, "--samples", N]
    code, stdout, stderr = run(argv + ["--out", tmp_path / "o", "--figure-format", "none"])
    assert code == 0, stderr
    header, table = read_table(tmp_path / "o" / "general" / "loads.csv")
    t = np.linspace(0, 6, N)
    np.testing.assert_allclose(table[:, 0], t, rtol=0, atol=1e-15)
    # eq. (3) with T = 6 s: rates slowed by 2 and 4; x* scaled
    base = pj.paper_motion(t / 2, "general")
    motion = pj.PlatformMotion(SCALE * base.pose, SCALE * base.vel / 2, SCALE * base.acc / 4)
    want = paper_loads(pj.paper_params(), motion, np.zeros(3)).f10
    np.testing.assert_allclose(f10_of(header, table), want, rtol=1e-12, atol=1e-12)
    record = json.loads((tmp_path / "o" / "general" / "run.json").read_text())
    assert record["motion"]["duration_s"] == 6 and record["motion"]["scale"] == SCALE
    assert "0..6 s" in stdout


@pytest.mark.parametrize(
    "extra, needle",
    [
        (["--motion", "x.csv", "--example", "rotation"], "--motion: give either"),
        (["--duration", "-1"], "--duration: expected a positive"),
        (["--scale", "0"], "--scale: expected a positive"),
    ],
)
def test_bad_motion_options(tmp_path, extra, needle):
    code, _, stderr = run(["simulate", "--out", tmp_path / "o"] + extra)
    assert code == 2 and needle in stderr and len(stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_loadmap_and_optimize_write_run_json(tmp_path):
    code, _, stderr = run(["loadmap", "--grid", 5, 5, "--out", tmp_path / "map"])
    assert code == 0, stderr
    record = json.loads((tmp_path / "map" / "run.json").read_text())
    assert record["command"].startswith("prr3jax loadmap") and record["motion"]["kind"] == "static"
    assert record["columns"]["guide_moment"] == "N m" and record["columns"]["x"] == "m"
    assert set(pj.PARAM_FIELDS) <= set(record["params"])
    code, _, stderr = run(["optimize", "--steps", 2, "--samples", 5, "--out", tmp_path / "opt"])
    assert code == 0, stderr
    record = json.loads((tmp_path / "opt" / "run.json").read_text())
    assert record["command"].startswith("prr3jax optimize") and set(pj.PARAM_FIELDS) <= set(record["params"])
    assert set(pj.PARAM_FIELDS) <= set(record["initial_params"])
