"""Design sizing (issue 5): mass model, objective gradients, convergence, result.json, bad input.

Expected loads are recomputed here through the public API (paper_motion, inverse_dynamics).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import math
import threading
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import prr3jax as pj
from prr3jax.analysis import design
from prr3jax.analysis.design import optimisers
from prr3jax.cli.main import main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def problem():
    return design.make_problem()


def run_cli(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def with_default_payload(params):
    p = design.DEFAULT_PAYLOAD
    return pj.with_payload(params, p.mass, p.com, p.inertia)


def params_from_json(entry):
    """``RobotParams`` from result.json's ``params`` (every field, working modes included)."""
    fields = dict(entry)
    modes = tuple(int(m) for m in fields.pop("working_modes"))
    outside = bool(fields.pop("allow_outside_com"))
    arrays = {k: np.asarray(v) for k, v in fields.items()}
    return pj.RobotParams(**arrays, working_modes=modes, allow_outside_com=outside)


def task_peak(params, samples=61, examples=("translation", "rotation")):
    """max |actuator force| over the task, from the library directly."""
    t = np.linspace(0.0, 3.0, samples)
    peaks = [
        np.max(np.abs(np.asarray(pj.inverse_dynamics(params, pj.paper_motion(t, e)).actuator)))
        for e in examples
    ]
    return max(peaks)


# -- mass model ---------------------------------------------------------------------------------


def test_paper_design_reproduces_paper_params():
    got, want = pj.design_params(pj.paper_design()), pj.paper_params()
    for name in pj.PARAM_FIELDS:
        np.testing.assert_allclose(
            getattr(got, name), getattr(want, name), rtol=1e-12, atol=1e-15, err_msg=name
        )


def test_mass_model_bar_and_plate_formulas():
    d, l2, rho, r, t, rho3 = 0.03, 0.25, 2700.0, 0.12, 0.01, 1200.0
    dz = {**pj.paper_design(), "rod_outer_diameter": d, "rod_wall": d, "rod_length": l2, "rod_density": rho}
    dz.update(platform_radius=r, plate_thickness=t, plate_density=rho3)
    p = pj.design_params(dz)
    m2 = rho * math.pi * d**2 / 4 * l2  # solid bar
    np.testing.assert_allclose(p.rod_mass, m2, rtol=1e-12)
    np.testing.assert_allclose(p.rod_inertia, m2 * l2**2 / 12, rtol=1e-12)
    np.testing.assert_allclose(p.rod_com, l2 / 2, rtol=1e-12)
    a = r * math.sqrt(3)  # plate edge
    m3 = rho3 * t * math.sqrt(3) / 4 * a**2
    np.testing.assert_allclose(p.platform_mass, m3, rtol=1e-12)
    np.testing.assert_allclose(p.platform_inertia, m3 * a**2 / 12, rtol=1e-12)  # = m3 r^2 / 4
    area, inertia = design.rod_section({"rod_outer_diameter": 0.04, "rod_wall": 0.005})
    np.testing.assert_allclose(area, math.pi / 4 * (0.04**2 - 0.03**2), rtol=1e-12)
    np.testing.assert_allclose(inertia, math.pi / 64 * (0.04**4 - 0.03**4), rtol=1e-12)


# -- objective and gradient ---------------------------------------------------------------------


def test_loss_gradient_matches_central_differences(problem):
    def loss(z, p):  # the optimiser's own compiled value-and-gradient
        return design.value_and_grad(p, jnp.asarray(z))[0][0]

    def grad(z, p):
        return design.value_and_grad(p, jnp.asarray(z))[1]

    z0 = problem.to_unit(problem.initial)
    # the start, a point with an active penalty (serial margin violated) and one beyond reach
    for z in (z0, np.array([0.6, 0.3, 0.5, 0.4, 0.4]), np.array([1.0, 0.0, 0.5, 0.0, 0.5])):
        g = np.asarray(grad(jnp.asarray(z), problem))
        assert np.all(np.isfinite(g))
        h = 1e-6
        fd = [(loss(z + h * e, problem) - loss(z - h * e, problem)) / (2 * h) for e in np.eye(len(z))]
        np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-8 * np.max(np.abs(g)))
    m = design.evaluate_jit(problem, problem.from_unit(jnp.array([1.0, 0.0, 0.5, 0.0, 0.5])))
    assert not m["feasible"] and m["min_serial_margin"] < 0  # out of reach, and still finite
    assert all(np.isfinite(np.asarray(v)) for v in m.values())


def test_smooth_peak_bounds_the_exact_peak(problem):
    m = design.evaluate_jit(problem, jnp.asarray(problem.initial))
    n = 2 * 61 * 3
    tau = problem.temperature * problem.scale
    assert m["objective"] <= m["smooth_objective"] <= m["objective"] + tau * math.log(n) + 1e-12
    np.testing.assert_allclose(m["objective"], task_peak(with_default_payload(pj.paper_params())), rtol=1e-12)


# -- optimiser ----------------------------------------------------------------------------------


def test_converges_to_the_lower_bound_of_plate_thickness():
    """The peak actuator force grows with the platform mass, so the optimum is the lower bound."""
    t0 = pj.paper_design()["plate_thickness"]
    prob = design.make_problem({"plate_thickness": (0.5 * t0, 1.5 * t0)}, samples=11)
    res = design.optimize(prob, steps=40, learning_rate=0.1, show_progress=False)
    np.testing.assert_allclose(res.optimized["x"], [0.5 * t0], rtol=1e-12)
    lower = with_default_payload(pj.design_params({**pj.paper_design(), "plate_thickness": 0.5 * t0}))
    np.testing.assert_allclose(res.optimized["objective"], task_peak(lower, samples=11), rtol=1e-12)
    assert res.optimized["objective"] < 0.9 * res.initial["objective"]


def test_optimize_keeps_the_best_feasible_iterate(problem):
    res = design.optimize(problem, steps=30, show_progress=False)
    h = res.history
    assert not h["feasible"].all(), "this run should visit infeasible iterates (the test would be vacuous)"
    assert res.optimized["feasible"]
    assert res.optimized["objective"] == np.min(h["objective"][h["feasible"]])
    assert res.optimized["objective"] < 0.85 * res.initial["objective"]
    assert list(h["evaluations"][:3]) == [1, 3, 5]


def test_sweep_matches_evaluate_and_de_respects_budget(problem):
    rng = np.random.default_rng(1)
    xs = problem.from_unit(rng.uniform(size=(16, 5)))
    s = pj.sweep(problem, xs)
    k = int(np.flatnonzero(s["valid"])[0])
    one = design.evaluate_jit(problem, jnp.asarray(xs[k]))
    np.testing.assert_allclose(s["objective"][k], one["objective"], rtol=1e-12)
    assert np.all(np.isnan(s["objective"][~s["valid"]]))  # no number for a design that cannot follow the task
    de = design.differential_evolution(problem, budget=70, population=16)
    assert de["evaluations"][-1] <= 70 and list(de["evaluations"]) == [16, 32, 48, 64]
    assert np.all(np.diff(de["best_objective"]) <= 0)


# -- CLI and result.json ------------------------------------------------------------------------


def test_cli_writes_result_matching_library_loads(tmp_path):
    out = tmp_path / "run"
    code, stdout, _ = run_cli(["optimize", "--steps", "5", "--out", str(out)])
    assert code == 0, stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no staging left behind
    assert (out / "convergence.png").read_bytes()[:8] == PNG_MAGIC
    text = (out / "result.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    result = json.loads(text)
    assert result["samples"] == 61 and result["task"]["examples"] == ["translation", "rotation"]
    assert result["task"]["workspace"] == {
        "center": [0.0, 0.0],
        "radius": 0.05,
        "phi": [-math.pi / 12, math.pi / 12],
    }
    assert result["task"]["payload"] == {"mass": 2.0, "com": [0.02, 0.0], "inertia": 0.005}
    assert (
        result["verification"]["satisfied"] is True
        and result["verification"]["grid"]["workspace_poses"] > 10**4
    )
    assert result["objective"] == "peak_actuator_force" and result["feasible"] is True
    assert set(result["bounds"]) == {
        "base_radius",
        "platform_radius",
        "slider_length",
        "rod_length",
        "rod_outer_diameter",
    }
    assert len(result["history"]["objective"]) == 6
    for key in ("initial", "optimized"):
        entry = result[key]
        params = params_from_json(entry["params"])  # the robot without its payload
        assert set(entry["params"]) == set(pj.PARAM_FIELDS) | set(pj.STATIC_FIELDS)
        assert entry["feasible"]
        np.testing.assert_allclose(
            entry["peak_actuator_force"], task_peak(with_default_payload(params)), rtol=1e-12
        )
        for name, (lo, hi) in result["bounds"].items():
            assert lo <= entry["variables"][name] <= hi
    initial = params_from_json(result["initial"]["params"])
    np.testing.assert_allclose(initial.rod_mass, pj.paper_params().rod_mass, rtol=1e-12)
    np.testing.assert_allclose(initial.platform_mass, pj.paper_params().platform_mass, rtol=1e-12)
    assert result["optimized"]["peak_actuator_force"] < result["initial"]["peak_actuator_force"]


# -- bad input ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"variables": {"rod_lenght": None}}, "rod_lenght"),
        ({"variables": {"rod_length": (0.3, 0.1)}}, "rod_length"),
        ({"variables": {"rod_length": (0.2, 0.2)}}, "empty or inverted"),
        ({"objective": "peak_torque"}, "peak_torque"),
        ({"design": {"rod_length": 0.15}}, "out of reach"),
        ({"variables": {"rod_length": (0.3, 0.4)}}, "outside the bounds of rod_length"),
    ],
)
def test_bad_problems_raise_value_error_naming_it(kwargs, words):
    with pytest.raises(ValueError, match=words):
        design.make_problem(**kwargs)


def test_infeasible_start_names_the_constraint():
    with pytest.raises(ValueError, match=r"serial_margin 0.1003 < 0.3"):  # at a workspace pose
        design.make_problem(design={"rod_length": 0.175})


@pytest.mark.parametrize(
    "config, words",
    [
        ("[variables]\nbase_radus = [0.2, 0.4]\n", "base_radus"),
        ('objective = "weight"\n', "weight"),
        ("[variables]\nbase_radius = [0.4, 0.2]\n", "base_radius"),
        ("[constraints]\ntwist = 1.0\n", "twist"),
        ("objective = \n", "not valid TOML"),
    ],
)
def test_cli_bad_config_exits_2_with_one_message(tmp_path, config, words):
    path = tmp_path / "problem.toml"
    path.write_text(config)
    code, stdout, stderr = run_cli(["optimize", "--config", str(path), "--out", str(tmp_path / "o")])
    assert code == 2
    assert words in stderr and "Traceback" not in stderr and len(stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_config_values_of_the_wrong_kind_are_named():
    with pytest.raises(pj.DesignError, match="serial_margin is always imposed"):
        pj.make_problem(constraints=pj.Constraints(serial_margin=None))
    with pytest.raises(pj.DesignError, match="design field 'rod_modulus'"):
        pj.make_problem(design={"rod_modulus": "x"})
    with pytest.raises(pj.DesignError, match="bounds of design variable 'rod_length'"):
        pj.make_problem({"rod_length": [0.1, "a"]})
    with pytest.raises(pj.DesignError, match="samples must be a whole number"):
        pj.make_problem(samples=1.5)
    with pytest.raises(pj.DesignError, match="steps must be a whole number"):
        pj.optimize(pj.make_problem(samples=5), steps=2.5)


def test_sweep_rejects_non_physical_designs_and_gives_nan_for_unreachable_ones():
    problem = pj.make_problem({"rod_length": [0.05, 0.4]}, samples=5)
    with pytest.raises(pj.DesignError, match="design 1: rod_length = -0.1"):
        pj.sweep(problem, [[0.2], [-0.1]])
    out = pj.sweep(problem, [[0.2], [0.01]])  # a 1 cm rod cannot reach the platform
    assert bool(out["valid"][0]) and not bool(out["valid"][1])
    assert np.isfinite(out["objective"][0]) and np.isnan(out["objective"][1])
    assert not bool(out["feasible"][1])


# -- the sizing requirement (issue 18) and designs on a given robot (issue 15) --------------------


def dense_requirement_check(problem, x):
    """The requirement checked through the public API alone, on grids of its own (not the
    optimiser's rings): a 41 x 41 square grid clipped to the disc plus 360 points on its rim, at
    25 orientations, held still with the payload; the task's motions at 301 instants."""
    ws, c = problem.workspace, problem.constraints
    g = np.linspace(-ws.radius, ws.radius, 41)
    gx, gy = np.meshgrid(g, g)
    inside = gx**2 + gy**2 <= ws.radius**2
    a = np.linspace(0, 2 * np.pi, 360, endpoint=False)
    xy = np.concatenate(
        [np.stack([gx[inside], gy[inside]], -1), ws.radius * np.stack([np.cos(a), np.sin(a)], -1)]
    )
    xy = xy + np.asarray(ws.center)
    phi = np.linspace(*ws.phi, 25)
    pose = np.concatenate([np.repeat(xy, len(phi), 0), np.tile(phi, len(xy))[:, None]], -1)
    robot = problem.robot(jnp.asarray(x))
    loaded = pj.with_payload(robot, problem.payload.mass, problem.payload.com, problem.payload.inertia)
    t = np.linspace(0, 3, 301)
    motions = [pj.paper_motion(t, e) for e in ("translation", "rotation")]
    still = pj.PlatformMotion(pose, np.zeros_like(pose), np.zeros_like(pose))
    out = {"poses": len(pose)}
    for name, m in (("still", still), *zip(("translation", "rotation"), motions, strict=True)):
        d = pj.diagnostics(robot, m.pose)
        loads = pj.inverse_dynamics(loaded, m)
        out[name] = {
            "reachable": bool(np.all(d.reachable)),
            "serial": float(np.min(d.serial_margin)),
            "parallel": float(np.min(d.parallel_margin)),
            "force": float(np.max(np.abs(loads.actuator))),
        }
    ok = all(
        v["reachable"]
        and v["serial"] >= c.serial_margin
        and v["parallel"] >= c.parallel_margin
        and v["force"] <= c.force_limit
        for k, v in out.items()
        if k != "poses"
    )
    return ok, out


def test_default_optimisation_meets_its_requirement_on_a_dense_grid(problem):
    res = design.optimize(problem, steps=40, show_progress=False)
    x = res.optimized["x"]
    ok, found = dense_requirement_check(problem, x)
    assert ok, found
    assert found["poses"] > 30_000
    assert res.verification["satisfied"] and res.verification["grid"]["workspace_poses"] > 20_000
    # the dense check compiled in a thread while the steps ran; it is the same check, and the
    # thread is gone once optimize returns
    assert res.verification == design.verify_design(problem, x)
    assert not _compile_threads()
    # the optimiser's own dense check agrees with the independent one on the worst still load
    np.testing.assert_allclose(res.verification["peak_workspace_force"], found["still"]["force"], rtol=0.02)
    assert res.optimized["objective"] < 0.7 * res.initial["objective"]
    # not "everything at its lower bound": the requirement holds base radius and rod length inside
    z = problem.to_unit(x)
    inside = [n for n, v in zip(problem.variables, z, strict=True) if 0.02 < v < 0.98]
    assert {"base_radius", "rod_length"} <= set(inside), dict(zip(problem.variables, z, strict=True))


def dense_grid_poses(ws, rings=20, points=120, phis=21):
    """DENSE_GRID's workspace poses as its docstring defines them, written out here: the centre and
    ring k of radius k R / rings with 6 k points (points k / rings), at ``phis`` orientations."""
    xy = [(0.0, 0.0)]
    for k in range(1, rings + 1):
        n = points * k // rings
        xy += [
            (
                k * ws.radius / rings * math.cos(2 * math.pi * j / n),
                k * ws.radius / rings * math.sin(2 * math.pi * j / n),
            )
            for j in range(n)
        ]
    phi = np.linspace(*ws.phi, phis)
    return np.array([(x + ws.center[0], y + ws.center[1], f) for x, y in xy for f in phi])


@pytest.mark.parametrize("rod_length", [None, 0.18])
def test_verify_design_equals_a_dense_evaluation_of_the_same_poses_written_here(problem, rod_length):
    """verify_design's numbers against the public API on DENSE_GRID's poses built by this test:
    serial and parallel margins from diagnostics, the condition number of the slider rates per
    (x', y', r phi') from forward-mode derivatives of the inverse kinematics, the loads with the
    payload, and the verdict from the constraints' definitions. An 18 cm rod breaks the serial
    margin (0.25 < 0.3)."""
    x = problem.initial.copy()
    if rod_length is not None:
        x[problem.variables.index("rod_length")] = rod_length
    v = design.verify_design(problem, x)
    c, ws = problem.constraints, problem.workspace
    robot = problem.robot(jnp.asarray(x))
    loaded = with_default_payload(robot)
    still = dense_grid_poses(ws)
    t = np.linspace(0, 3, 301)
    motions = [pj.paper_motion(t, e) for e in ("translation", "rotation")]
    assert v["grid"]["workspace_poses"] == len(still) == 1261 * 21
    pose = np.concatenate([still, *[np.asarray(m.pose) for m in motions]])
    d = pj.diagnostics(robot, pose)
    assert np.all(d.reachable), "the check below assumes every pose in reach"
    lam = lambda q: pj.inverse_kinematics(robot, q).lam  # noqa: E731
    k = np.asarray(jax.vmap(jax.jacfwd(lam))(jnp.asarray(pose))) / np.array(
        [1, 1, float(robot.platform_radius)]
    )
    s = np.linalg.svd(k, compute_uv=False)
    f_motion = max(float(np.max(np.abs(pj.inverse_dynamics(loaded, m).actuator))) for m in motions)
    zero = np.zeros_like(still)
    f_still = float(
        np.max(np.abs(pj.inverse_dynamics(loaded, pj.PlatformMotion(still, zero, zero)).actuator))
    )
    found = {
        "min_serial_margin": float(np.min(d.serial_margin)),
        "min_parallel_margin": float(np.min(d.parallel_margin)),
        "max_condition_number": float(np.max(s[:, 0] / s[:, -1])),
        "peak_actuator_force": f_motion,
        "peak_workspace_force": f_still,
    }
    for name, value in found.items():
        np.testing.assert_allclose(v[name], value, rtol=1e-9, err_msg=name)
    violation = max(
        1 - found["min_serial_margin"] ** 2 / c.serial_margin**2,
        1 - found["min_parallel_margin"] / c.parallel_margin,
        max(f_motion, f_still) / c.force_limit - 1,
        0.0,
    )
    np.testing.assert_allclose(v["violation"], violation, rtol=1e-9, atol=1e-12)
    assert v["satisfied"] == (violation == 0.0)
    assert v["satisfied"] == (rod_length is None), v


def _compile_threads():
    return [t for t in threading.enumerate() if t.name == "prr3jax-compile-ahead"]


def test_optimize_waits_for_its_compile_thread_when_the_steps_raise(problem, monkeypatch):
    """An error in the steps (here a stand-in for Ctrl-C) leaves no compile thread running."""

    def interrupted(*args):
        assert _compile_threads(), "the dense check should be compiling (the test would be vacuous)"
        raise KeyboardInterrupt

    monkeypatch.setattr(optimisers, "evaluate_jit", lambda *args: time.sleep(0.5))  # a slow compile
    monkeypatch.setattr(optimisers, "descend", interrupted)
    with pytest.raises(KeyboardInterrupt):
        design.optimize(problem, steps=3, show_progress=False)
    assert not _compile_threads()


def test_designs_keep_the_base_robot_and_carry_the_payload(problem):
    base = pj.paper_params().replace(platform_com=np.array([0.01, -0.005]), gravity=np.array([0.0, -9.7]))
    d = design.design_from_params(pj.paper_params())
    for name, value in pj.paper_design().items():
        np.testing.assert_allclose(d[name], value, rtol=1e-12, err_msg=name)
    robot = pj.design_params(pj.paper_design(), base)
    np.testing.assert_array_equal(robot.platform_com, base.platform_com)
    np.testing.assert_array_equal(robot.gravity, base.gravity)
    np.testing.assert_allclose(robot.rod_mass, pj.paper_params().rod_mass, rtol=1e-12)
    on_base = pj.make_problem(params=base)  # same structure as the default: no recompilation
    m = design.evaluate_jit(on_base, jnp.asarray(on_base.initial))
    np.testing.assert_allclose(m["peak_actuator_force"], task_peak(with_default_payload(robot)), rtol=1e-12)
    np.testing.assert_allclose(m["moving_mass"], 3 * 1.0 + 3 * 1.5 + 3.0, rtol=1e-12)
    unequal = pj.paper_params().replace(rod_length=np.array([0.2, 0.21, 0.2]))
    with pytest.raises(pj.DesignError, match="rod_length .* differs between legs"):
        design.design_from_params(unequal)


def test_toolbox_measures_match_their_formulas(problem):
    """Guide bearings, condition number, footprint, speed and energy against the public API, and
    each limit's normalised violation (evaluated eagerly: no new program to compile)."""
    x = jnp.asarray(problem.initial)
    m = design.evaluate_jit(problem, x)
    params = with_default_payload(pj.paper_params())
    t = np.linspace(0, 3, 61)
    guide, cond, extent, speed, energy = [], [], [], [], 0.0
    still = problem.task.workspace
    motions = [pj.paper_motion(t, e) for e in ("translation", "rotation")]
    for mo in (*motions, still):
        loads = pj.inverse_dynamics(params, mo)
        n2 = np.asarray(loads.guide_moment) / np.asarray(params.slider_length)
        guide.append(np.maximum(np.abs(np.asarray(loads.guide_normal) - n2), np.abs(n2)))
        k = np.asarray(pj.inverse_jacobian(params, mo.pose)) @ np.diag([1, 1, 1 / 0.1])
        cond.append(np.linalg.cond(k))
        lam = np.asarray(pj.inverse_kinematics(params, mo.pose).lam)
        p0 = pj.paper_params()
        a0 = 0.3 * np.stack([np.cos(p0.base_angles), np.sin(p0.base_angles)], -1)
        u = np.stack([np.cos(p0.guide_angles), np.sin(p0.guide_angles)], -1)
        a1 = a0 + lam[..., None] * u
        a2 = a1 + np.asarray(p0.slider_length)[:, None] * u
        extent.append(np.maximum(np.linalg.norm(a1, axis=-1), np.linalg.norm(a2, axis=-1)))
    for mo in motions:
        loads = pj.inverse_dynamics(params, mo)
        v10 = np.asarray(pj.relative_velocities(params, mo.pose, mo.vel).v10)
        speed.append(np.max(np.abs(v10)))
        energy += np.sum(np.trapezoid(np.abs(np.asarray(loads.actuator) * v10), t, axis=0))
    np.testing.assert_allclose(m["peak_guide_force"], max(np.max(g) for g in guide), rtol=1e-10)
    np.testing.assert_allclose(m["max_condition_number"], max(np.max(c) for c in cond), rtol=1e-8)
    np.testing.assert_allclose(m["footprint"], max(0.3, max(np.max(e) for e in extent)), rtol=1e-10)
    np.testing.assert_allclose(m["peak_actuator_speed"], max(speed), rtol=1e-10)
    np.testing.assert_allclose(m["actuator_energy"], energy, rtol=1e-10)
    limits = {
        "max_guide_force": "peak_guide_force",
        "max_condition": "max_condition_number",
        "max_footprint": "footprint",
        "max_actuator_speed": "peak_actuator_speed",
        "max_energy": "actuator_energy",
        "max_slider_rod_force": "peak_slider_rod_force",
        "max_rod_platform_force": "peak_rod_platform_force",
        "max_moving_mass": "moving_mass",
    }
    for name, metric in limits.items():  # a limit at half the value is violated by exactly 1
        tight = dataclasses.replace(problem, constraints=pj.Constraints(**{name: 0.5 * float(m[metric])}))
        got = design.evaluate(tight, x)
        np.testing.assert_allclose(got["violation"], 1.0, rtol=1e-9, err_msg=name)
        assert not bool(got["feasible"])


def test_cli_pareto_on_a_params_file_with_a_payload(tmp_path):
    robot = tmp_path / "robot.toml"
    robot.write_text("platform_com = [0.005, 0.0]\nrod_length = 0.21\n")
    out = tmp_path / "front"
    argv = ["optimize", "--params", str(robot), "--payload", "1.5,0.01,0", "--pareto", "3", "--steps", "6"]
    code, stdout, stderr = run_cli(argv + ["--out", str(out)])
    assert code == 0, stderr
    assert "pareto front (3 designs)" in stdout and "dense check" in stdout
    assert (out / "pareto.png").read_bytes()[:8] == PNG_MAGIC
    result = json.loads((out / "result.json").read_text())
    assert result["task"]["payload"] == {"mass": 1.5, "com": [0.01, 0.0], "inertia": 0.0}
    initial = params_from_json(result["initial"]["params"])
    np.testing.assert_allclose(initial.platform_com, [0.005, 0.0])  # the file's robot, kept
    np.testing.assert_allclose(initial.rod_length, 0.21)
    loaded = pj.with_payload(initial, 1.5, (0.01, 0.0), 0.0)
    np.testing.assert_allclose(result["initial"]["peak_actuator_force"], task_peak(loaded), rtol=1e-12)
    front = result["pareto"]["designs"]
    assert len(front) == 3 and all(d["feasible"] and d["verified"] for d in front)
    assert [d["moving_mass"] for d in front] == sorted(d["moving_mass"] for d in front)
    assert front[0]["moving_mass"] < result["initial"]["moving_mass"]
    bounded = [d for d in front if d["mass_bound"] is not None]
    assert len(bounded) == 1 and bounded[0]["moving_mass"] <= bounded[0]["mass_bound"] * (1 + 1e-12)
