"""``prr3jax track``: computed-torque tracking of a paper example (in-process ``main`` calls).

One simulated run (module fixture: a payload the model does not know, guide friction, a start
error) is checked against independent routes: the reference against eq. (3), the applied forces
against the control law evaluated at the written states, the friction column against the guide
contact formula on the simulated motion, and the pieces of the solve against one uninterrupted
``simulate_forward``. The bad-input cases exit 2 with one line before anything is compiled, except
the singular start, which reuses the fixture's compiled solve.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import prr3jax as pj
from prr3jax.cli import track as track_command
from prr3jax.cli.main import main

DURATION, SAMPLES = 0.4, 21
PAYLOAD = (1.5, 0.02, -0.01, 0.002)
FRICTION = pj.Friction(0.1, 2.0, track_command.TRACK_SMOOTHING)
KP, KD = 100.0, 20.0
START_ERROR = (0.002, -0.001, 0.01)
OPTIONS = [
    "track", "--example", "rotation", "--duration", DURATION, "--samples", SAMPLES,
    "--payload", ",".join(map(str, PAYLOAD)), "--friction", "0.1,2", "--kp", KP, "--kd", KD,
    "--start-error", ",".join(map(str, START_ERROR)), "--dpi", 40,
]  # fmt: skip


def run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def tracked(tmp_path_factory):
    out = tmp_path_factory.mktemp("track") / "out"
    code, stdout, stderr = run([*OPTIONS, "--out", out])
    assert code == 0, stderr
    with open(out / "tracking.csv") as f:
        rows = list(csv.reader(f))
    table = dict(zip(rows[0], np.array(rows[1:], dtype=float).T, strict=True))
    return out, stdout, table, json.loads((out / "run.json").read_text()), stderr


def test_track_progress_bar_in_a_log_shows_100_percent_once(tracked):
    """stderr here is a StringIO, as a CI log: the bar's final line is kept, once (issue 32)."""
    stderr = tracked[-1]
    lines = [line for line in stderr.replace("\r", "\n").splitlines() if "prr3jax track:" in line]
    assert lines, stderr
    assert sum("100%" in line for line in lines) == 1, lines
    assert "100%" in lines[-1]


def _cols(table, names):
    return np.stack([table[n] for n in names], axis=-1)


def test_track_writes_the_table_figures_and_a_record_with_every_unit(tracked):
    out, stdout, table, record, _ = tracked
    assert sorted(p.name for p in out.iterdir()) == [
        "actuator_forces.png",
        "run.json",
        "tracking.csv",
        "tracking_error.png",
    ]
    assert list(record["columns"]) == list(table), "every column has its unit, in order"
    assert record["columns"]["x_err"] == "m" and record["columns"]["ffric_B"] == "N"
    assert record["payload"]["mass"] == PAYLOAD[0] and record["model_payload"] is None
    assert record["friction"]["guide_coulomb"] == 0.1 and record["controller"]["kp"] == [KP]
    assert record["params"]["platform_mass"]["value"] == pytest.approx(3.0 + PAYLOAD[0])
    assert record["controller"]["model_params"]["platform_mass"]["value"] == pytest.approx(3.0)
    assert table["t"].shape == (SAMPLES,) and table["t"][-1] == pytest.approx(DURATION)
    assert "largest tracking error" in stdout


def test_track_columns_agree_with_the_reference_and_the_control_law(tracked):
    _, _, table, _, _ = tracked
    t = table["t"]
    k = 3.0 / DURATION
    ref = pj.paper_motion(t * k, "rotation")  # eq. (3), stretched to DURATION
    np.testing.assert_allclose(_cols(table, ["x_ref", "y_ref", "phi_ref"]), ref.pose, atol=1e-15)
    pose = _cols(table, ["x", "y", "phi"])
    vel = _cols(table, ["vx", "vy", "vphi"])
    np.testing.assert_array_equal(_cols(table, ["x_err", "y_err", "phi_err"]), np.asarray(ref.pose) - pose)
    np.testing.assert_allclose(pose[0], START_ERROR, atol=1e-15)
    stretched = pj.PlatformMotion(ref.pose, ref.vel * k, ref.acc * k * k)
    model = pj.paper_params()
    feedforward = pj.inverse_dynamics(model, stretched).actuator
    np.testing.assert_allclose(_cols(table, ["f10ff_A", "f10ff_B", "f10ff_C"]), feedforward, rtol=1e-12)
    # the applied force is the control law of the model at the written states
    law = pj.computed_torque(model, track_command.TrackReference("rotation", DURATION), KP, KD)
    expected = jax.vmap(law)(jnp.asarray(t), jnp.asarray(pose), jnp.asarray(vel))
    applied = _cols(table, ["f10_A", "f10_B", "f10_C"])
    np.testing.assert_allclose(applied, expected, rtol=1e-10, atol=1e-10)
    # the payload the model misses shows as a tracking error the PD loop only reduces
    error = np.abs(_cols(table, ["x_err", "y_err", "phi_err"]))
    assert 1e-3 < error[-1, 1] < 0.05  # sags by about dm g / (kp m) = 16 mm


def test_track_friction_column_is_the_guide_contact_formula_on_the_simulated_motion(tracked):
    _, _, table, _, _ = tracked
    robot = pj.with_payload(pj.paper_params(), PAYLOAD[0], PAYLOAD[1:3], PAYLOAD[3])
    pose = jnp.asarray(_cols(table, ["x", "y", "phi"]))
    vel = jnp.asarray(_cols(table, ["vx", "vy", "vphi"]))
    applied = jnp.asarray(_cols(table, ["f10_A", "f10_B", "f10_C"]))
    acc = pj.forward_dynamics(robot, pose, vel, applied, friction=FRICTION).acc
    plain = pj.inverse_dynamics(robot, pj.PlatformMotion(pose, vel, acc))
    n2 = np.asarray(plain.guide_moment) / np.asarray(robot.slider_length)
    n1 = np.asarray(plain.guide_normal) - n2
    v10 = np.asarray(pj.relative_velocities(robot, pose, vel).v10)
    mu, b, vs = FRICTION
    formula = mu * (np.abs(n1) + np.abs(n2)) * np.tanh(v10 / vs) + b * v10
    np.testing.assert_allclose(_cols(table, ["ffric_A", "ffric_B", "ffric_C"]), formula, atol=1e-9)
    assert np.max(np.abs(formula)) > 0.5  # friction matters in this run
    np.testing.assert_allclose(applied - np.asarray(plain.actuator), formula, atol=1e-8)  # force balance


def test_track_pieces_join_into_one_motion(tracked):
    """The solve runs in pieces of 2 intervals: a solve started at row 1 (it crosses the joint at
    row 2; same shape, so the compiled solve is reused) lands on rows 2 and 3."""
    _, _, table, _, _ = tracked
    assert track_command.track_pieces(SAMPLES) == 10
    robot = pj.with_payload(pj.paper_params(), PAYLOAD[0], PAYLOAD[1:3], PAYLOAD[3])
    law = pj.computed_torque(pj.paper_params(), track_command.TrackReference("rotation", DURATION), KP, KD)
    pose, vel = _cols(table, ["x", "y", "phi"]), _cols(table, ["vx", "vy", "vphi"])
    sim = pj.simulate_forward(robot, pose[1], vel[1], jnp.asarray(table["t"][1:4]), law, friction=FRICTION)
    np.testing.assert_allclose(sim.motion.pose[1:], pose[2:4], atol=1e-9)
    np.testing.assert_allclose(sim.motion.vel[1:], vel[2:4], atol=1e-7)


@pytest.mark.parametrize(
    "options, message",
    [
        (["--kp", "-1"], "--kp: gains must be >= 0"),
        (["--kd", "1,2"], "--kd: expected KD[,...,...]"),
        (["--friction", "0.1"], "--friction: expected MU,B[,VS]"),
        (["--friction", "0.1,-2"], "--friction: MU, B and VS must be >= 0"),
        (["--payload", "heavy"], "--payload: expected MASS[,CX,CY[,IZZ]]"),
        (["--model-payload", "-1"], "--model-payload: MASS and IZZ must be >= 0"),
        (["--duration", "0"], "--duration: expected a positive number of seconds"),
        (["--start-error", "0,0"], "--start-error: expected DX,DY,DPHI"),
        (["--samples", "1"], "--samples"),
    ],
)
def test_track_bad_values_exit_2_with_one_line_and_write_nothing(tmp_path, options, message):
    out = tmp_path / "out"
    code, stdout, stderr = run(["track", "--out", out, *options])
    assert code == 2
    lines = stderr.strip().splitlines()
    assert message in lines[-1]
    if "--samples" not in options:  # argparse prints its usage first; ours is one line
        assert len(lines) == 1, stderr
    assert not out.exists()


def test_track_reference_out_of_the_workspace_exits_2(tmp_path):
    params = tmp_path / "short.toml"
    params.write_text("rod_length = 0.05\nrod_com = 0.025\nrod_inertia = 3e-4\n")
    code, _, stderr = run(["track", "--params", params, "--out", tmp_path / "out"])
    assert code == 2 and len(stderr.strip().splitlines()) == 1, stderr
    assert "the reference leaves the workspace of the model" in stderr
    assert not (tmp_path / "out").exists()


def test_track_motion_that_meets_a_singularity_exits_2_naming_the_time(tmp_path):
    """The same options as the fixture (its compiled solve is reused) with a wild start."""
    argv = [*OPTIONS, "--out", tmp_path / "out"]
    argv[argv.index("--start-error") + 1] = "0.0,-0.098,0.0"  # 2 mm above the edge of the reach; it falls
    argv[argv.index("--kp") + 1] = "0"
    argv[argv.index("--kd") + 1] = "0"
    code, _, stderr = run(argv)
    assert code == 2, stderr
    assert "simulate_forward: the motion" in stderr and "at t = " in stderr
    assert not (tmp_path / "out").exists()
