"""What a new user tripped on (issue 32): the README's robot file, the near-singularity warning,
optimize's refusals. Expected values come from the public API (diagnostics, inverse_dynamics,
paper_components), not from the command's code."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import io
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

import prr3jax as pj
from prr3jax.analysis import design
from prr3jax.cli import formats, plots, simulate
from prr3jax.cli.main import build_parser, main
from prr3jax.cli.options import robot_params

ROOT = Path(__file__).resolve().parents[2]

#: The robot that drove the rotation example into a near-singularity (the README's old example).
NEAR_SINGULAR_TOML = """rod_length = [0.2, 0.2, 0.22]
platform_mass = 3.5
platform_com = [0.01, 0.0]
working_modes = [1, -1, 1]
"""
FORCES = ("f10", "f10y", "f21x", "f21y", "f32x", "f32y")


def readme_robot_file() -> str:
    """The TOML block of the README's "Your robot" section."""
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Your robot") :]
    return re.search(r"```toml\n(.*?)```", section, re.S).group(1)


def params_from(tmp_path, text: str) -> pj.RobotParams:
    path = tmp_path / "robot.toml"
    path.write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the note on re-derived fields
        return robot_params(str(path))


def test_readme_robot_file_keeps_the_examples_clear_of_singularities(tmp_path):
    params = params_from(tmp_path, readme_robot_file())
    for example in simulate.DEFAULT_EXAMPLES:
        with warnings.catch_warnings():
            warnings.simplefilter("error", pj.NearSingularityWarning)
            sim = simulate.simulate(params, example, 301)
        assert not sim.near_singular.any()
        diag = pj.diagnostics(params, pj.paper_motion(sim.t, example).pose)
        assert float(np.min(diag.parallel_margin)) > 0.2 and float(np.min(diag.serial_margin)) > 0.2


@pytest.fixture(scope="module")
def near_singular(tmp_path_factory):
    """The rotation example on the robot of NEAR_SINGULAR_TOML: the simulation, its one warning,
    and the margins and forces recomputed from the public API."""
    params = params_from(tmp_path_factory.mktemp("robot"), NEAR_SINGULAR_TOML)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sim = simulate.simulate(params, "rotation", 301)
    motion = pj.paper_motion(sim.t, "rotation")
    diag = pj.diagnostics(params, motion.pose)
    paper = pj.paper_components(params, motion.pose, pj.inverse_dynamics(params, motion))
    near = [w for w in caught if issubclass(w.category, pj.NearSingularityWarning)]
    return sim, near, diag, paper


def test_near_singular_samples_are_those_below_the_margin(near_singular):
    sim, _, diag, _ = near_singular
    expected = (np.asarray(diag.parallel_margin) < 0.05) | np.any(np.asarray(diag.serial_margin) < 0.05, -1)
    np.testing.assert_array_equal(sim.near_singular, expected)
    assert 0 < expected.sum() < expected.size


def test_the_warning_says_where_and_by_how_much(near_singular):
    sim, near, diag, paper = near_singular
    assert len(near) == 1, [str(w.message) for w in near]
    message = str(near[0].message)
    mask = sim.near_singular
    idx = np.flatnonzero(mask)
    assert np.all(np.diff(idx) == 1)  # one span here
    parallel = np.asarray(diag.parallel_margin)
    k = int(np.argmin(parallel))
    assert f"{idx.size} of 301 samples (t = {sim.t[idx[0]]:.3g}..{sim.t[idx[-1]]:.3g} s)" in message
    assert (
        f"parallel singularity (normalised det J_p down to {parallel[k]:.3g} at t = {sim.t[k]:.3g} s)"
        in message
    )
    forces = {n: np.abs(np.asarray(getattr(paper, n))) for n in FORCES}
    pairs = [(n, i) for n in forces for i in range(3)]
    name, leg = max(pairs, key=lambda ni: forces[ni[0]][mask, ni[1]].max())
    there, elsewhere = forces[name][mask, leg].max(), forces[name][~mask, leg].max()
    assert f"peak |{name}_{'ABC'[leg]}| {there:,.0f} N there against {elsewhere:,.0f} N" in message
    assert f"({there / elsewhere:.3g}x)" in message and there / elsewhere > 10
    assert "the figures shade those samples" in message


def test_the_figures_shade_the_near_singular_samples(near_singular):
    sim, *_ = near_singular
    for fig in (plots.quantity_figure(sim, "f10"), plots.overview_figure(sim)):
        ax = fig.axes[0]
        spans = [p for p in ax.patches if p.get_label() == "near a singularity"]
        assert len(spans) == 1
        x0, x1 = spans[0].get_x(), spans[0].get_x() + spans[0].get_width()
        idx = np.flatnonzero(sim.near_singular)
        assert x0 < sim.t[idx[0]] and sim.t[idx[-1]] < x1
        assert x0 > sim.t[idx[0] - 1] and x1 < sim.t[idx[-1] + 1]
        assert "near a singularity" in [t.get_text() for t in ax.get_legend().get_texts()]


def test_a_regular_motion_has_no_shading_and_no_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error", pj.NearSingularityWarning)
        sim = simulate.simulate(pj.paper_params(), "rotation", 31)
    assert not sim.near_singular.any()
    assert simulate.near_singular_note(sim, pj.diagnostics(pj.paper_params(), sim.pose)) is None
    fig = plots.quantity_figure(sim, "f10")
    assert not [p for p in fig.axes[0].patches if p.get_label() == "near a singularity"]


def run_command(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def test_readme_robot_file_is_a_feasible_start_for_optimize(tmp_path):
    problem = design.make_problem(params=params_from(tmp_path, readme_robot_file()))
    assert np.isfinite(problem.scale) and problem.scale > 0


def test_optimize_refuses_per_leg_values_saying_what_to_give(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_text(NEAR_SINGULAR_TOML)
    code, out, err = run_command(["optimize", "--params", str(path), "--out", str(tmp_path / "o")])
    assert code == 2 and out == "" and not (tmp_path / "o").exists()
    last = err.strip().splitlines()[-1]
    assert "rod_length = [0.2, 0.2, 0.22] differs between legs" in last
    assert f"give one number, e.g. rod_length = {np.mean([0.2, 0.2, 0.22]):.4g}" in last


def test_an_infeasible_start_names_the_requirement_and_a_feasible_start(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_text(NEAR_SINGULAR_TOML.replace("[0.2, 0.2, 0.22]", "0.22"))
    code, _, err = run_command(["optimize", "--params", str(path), "--out", str(tmp_path / "o")])
    assert code == 2 and not (tmp_path / "o").exists()
    last = err.strip().splitlines()[-1]
    assert re.search(r"misses the requirement: parallel_margin [0-9.e-]+ < 0.2", last), last
    assert f"{path} with working_modes = [1, 1, 1] is a feasible start for this requirement" in last
    # and that start is feasible indeed
    params = params_from(tmp_path, path.read_text()).replace(working_modes=(1, 1, 1))
    design.make_problem(params=params)
    with pytest.raises(pj.InfeasibleStartError, match="parallel_margin"):
        design.make_problem(params=params.replace(working_modes=(1, -1, 1)))


def test_readme_cache_paragraph_names_every_command():
    text = (ROOT / "README.md").read_text()
    paragraph = text[text.index("## Compiled programs and the cache") :].split("\n\n")[1]
    (subcommands,) = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    named = {n for n in subcommands.choices if f"`{n}`" in paragraph or f"prr3jax {n}`" in paragraph}
    missing = sorted(set(subcommands.choices) - named)
    assert missing == [], missing


# -- cosmetics (item 10) ------------------------------------------------------------------------


def test_no_negative_zero_in_tables(tmp_path):
    path = formats.write_csv_table(
        {"a": np.array([-0.0, 1.5]), "b": np.array([0.0, -0.0])}, tmp_path / "t.csv"
    )
    assert path.read_text() == "a,b\n0,0\n1.5,0\n"


def test_figures_name_the_motion_and_keep_their_legends_off_the_curves():
    sim = simulate.simulate(pj.paper_params(), "rotation", 31)
    own = dataclasses.replace(sim, example="my_move")
    assert plots.motion_name(sim) == "rotation example" and plots.motion_name(own) == "motion my_move"
    fig = plots.quantity_figure(own, "f10y")
    FigureCanvasAgg(fig).draw()
    ax = fig.axes[0]
    assert ax.get_title().endswith("\nmotion my_move")
    assert ax.get_legend().get_window_extent().x0 >= ax.get_window_extent().x1  # beside the axes
    assert plots.legs_coincide(sim.series["lam"]) and not plots.legs_coincide(sim.series["f10"])
    texts = [t.get_text() for a in plots.overview_figure(sim).axes for t in a.texts]
    assert texts.count("legs A, B, C coincide") == 1  # the lambda panel of the rotation example
    robot = plots.overview_figure(sim, pj.paper_params()).axes[0]
    assert [t.get_text() for t in robot.get_legend().get_texts()] == ["G (fixed: the platform only turns)"]
