"""Sizing by stiffness (issue 29): the ``max_deflection`` constraint and the ``peak_deflection``
objective of a design problem, against :func:`prr3jax.deflection` called directly, their
gradient against central differences, and an optimisation under the constraint checked on a
dense grid. Small grids throughout: the point is the wiring, the deflection itself is tested in
test_stiffness.py."""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

import prr3jax as pj
from prr3jax.analysis import design
from prr3jax.analysis.stiffness import RESIDUAL_TOL_FACTOR
from prr3jax.cli.design_files import load_problem, result_json

SAMPLING = {"rings": 1, "points": 6, "phis": 3}


def direct_deflection(problem, x, poses):
    """max |(dx, dy)| of G under the payload's weight at ``poses``, from the public API only."""
    d = problem.full_design(np.asarray(x))
    params = pj.design_params(d, problem.base)
    solid = 2 * d["rod_wall"] >= d["rod_outer_diameter"]  # the design model's solid bar
    wall = None if solid else d["rod_wall"]
    k = pj.Stiffness(
        actuator=float(d["actuator_stiffness"]),
        rod=pj.rod_stiffness(params, d["rod_modulus"], d["rod_outer_diameter"], wall=wall),
    )
    p = problem.payload
    g = np.asarray(params.gravity)
    phi = np.asarray(poses)[:, 2]
    cx = np.cos(phi) * p.com[0] - np.sin(phi) * p.com[1]
    cy = np.sin(phi) * p.com[0] + np.cos(phi) * p.com[1]
    f = p.mass * g
    wrench = np.stack([np.full_like(phi, f[0]), np.full_like(phi, f[1]), cx * f[1] - cy * f[0]], -1)
    out = pj.deflection(params, np.asarray(poses), wrench, k)
    assert np.all(np.asarray(out.flags) == 0)
    return np.max(np.hypot(*np.moveaxis(np.asarray(out.displacement)[:, :2], -1, 0)))


def assert_same_deflection(actual, problem, x, poses):
    """``actual`` equals :func:`direct_deflection` to 1e-10 relative, or to the rounding of the
    positions whose difference a deflection is (the two come from different programs): Newton
    stops within ``RESIDUAL_TOL_FACTOR eps`` of the robot's size (the library's floor)."""
    params = pj.design_params(problem.full_design(np.asarray(x)), problem.base)
    size = float(
        params.base_radius + params.platform_radius + np.max(params.rod_length + params.slider_length)
    )
    atol = RESIDUAL_TOL_FACTOR * np.finfo(float).eps * size
    np.testing.assert_allclose(actual, direct_deflection(problem, x, poses), rtol=1e-10, atol=atol)


@pytest.fixture(scope="module")
def bent():
    return design.make_problem(
        constraints=design.Constraints(max_deflection=1e-4), samples=11, workspace_sampling=SAMPLING
    )


def test_deflection_constraint_is_the_deflection_of_the_payload_weight(bent):
    poses = np.asarray(bent.task.workspace.pose)
    for scale in (1.0, 1.2):  # the start and a design with every variable 20 % larger
        x = scale * bent.initial
        m = design.evaluate_jit(bent, jnp.asarray(x))
        assert_same_deflection(m["peak_deflection"], bent, x, poses)
        assert m["feasible"]
    # the limit below the peak: the normalised violation is the deflection's, and it is named
    peak = float(m["peak_deflection"])
    tight = dataclasses.replace(
        bent, constraints=dataclasses.replace(bent.constraints, max_deflection=peak / 2)
    )
    m = design.evaluate_jit(tight, jnp.asarray(x))
    assert not m["feasible"]
    np.testing.assert_allclose(m["violation"], 1.0, rtol=1e-10)
    assert "max_deflection: peak_deflection" in design.problem.describe_infeasible(tight, m)


def test_springs_too_soft_for_the_payload_make_the_start_infeasible(bent):
    with pytest.raises(design.InfeasibleStartError, match="no stable balance under the payload's weight"):
        design.make_problem(
            constraints=design.Constraints(max_deflection=1.0),
            design={"actuator_stiffness": 1.0},  # N/m: the payload's weight runs the sliders off
            samples=11,
            workspace_sampling=SAMPLING,
        )


def test_deflection_needs_a_workspace_and_a_payload():
    with pytest.raises(pj.DesignError, match="max_deflection needs a workspace and a payload"):
        design.make_problem(constraints=design.Constraints(max_deflection=1e-4), payload=None)
    with pytest.raises(pj.DesignError, match="objective peak_deflection needs a workspace"):
        design.make_problem(objective="peak_deflection", workspace=None)


def test_peak_deflection_objective_and_its_gradient():
    problem = design.make_problem(
        ("rod_length", "base_radius", "actuator_stiffness"),
        objective="peak_deflection",
        samples=5,
        workspace_sampling=SAMPLING,
    )
    poses = np.asarray(problem.task.workspace.pose)
    assert_same_deflection(problem.scale, problem, problem.initial, poses)

    def loss(z):
        return float(design.value_and_grad(problem, jnp.asarray(z))[0][0])

    z = np.asarray(problem.to_unit(problem.initial)) + np.array([0.05, -0.1, 0.1])
    g = np.asarray(design.value_and_grad(problem, jnp.asarray(z))[1])
    assert np.all(np.isfinite(g)) and g[2] < 0  # a stiffer actuator bends less
    # h = 1e-4: Newton stops at rounding level of the spring forces, which leaves the loss a noise
    # near 1e-11 that smaller steps amplify (1e-6 already departs by 1e-5)
    h = 1e-4
    fd = [(loss(z + h * e) - loss(z - h * e)) / (2 * h) for e in np.eye(3)]
    np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-8 * np.max(np.abs(g)))


def test_sizing_meets_the_deflection_limit_on_a_dense_grid():
    # stiff actuators, so the rods' section sets the deflection; the lightest rods bend most
    loose = design.make_problem(
        {"rod_outer_diameter": [0.02, 0.04]},
        objective="moving_mass",
        design={"actuator_stiffness": 1e9},
        constraints=design.Constraints(max_deflection=1.0),
        samples=5,
        workspace_sampling=SAMPLING,
    )
    limit = 1.3 * float(design.evaluate_jit(loose, jnp.asarray(loose.initial))["peak_deflection"])
    problem = dataclasses.replace(
        loose, constraints=dataclasses.replace(loose.constraints, max_deflection=limit)
    )
    res = design.optimize(problem, steps=25, show_progress=False, dense_check=False)
    x = res.optimized["x"]
    assert res.optimized["feasible"] and res.optimized["moving_mass"] < res.initial["moving_mass"]
    assert res.optimized["peak_deflection"] > 0.9 * limit  # the limit is what stopped it
    grid = {"rings": 4, "points": 24, "phis": 9, "samples": 21}
    check = design.verify_design(problem, x, **grid)
    assert check["satisfied"], check
    assert check["peak_deflection"] <= limit
    dense = design.verification.dense_problem(problem, {**design.DENSE_GRID, **grid})
    poses = np.asarray(dense.task.workspace.pose)
    assert len(poses) > len(problem.task.workspace.pose) * 10
    assert_same_deflection(check["peak_deflection"], problem, x, poses)
    assert "deflection under the payload" in design.describe_verification(check)
    assert f"deflection under the payload's weight <= {limit:g} m (actuators 1e+09 N/m)" in (
        design.describe_requirement(problem)
    )


def test_problem_file_reads_the_deflection_limit_and_result_json_reports_it(tmp_path):
    config = tmp_path / "problem.toml"
    config.write_text(
        'objective = "moving_mass"\n[variables]\nrod_outer_diameter = [0.01, 0.04]\n'
        "[design]\nactuator_stiffness = 1e8\n[constraints]\nmax_deflection = 0.5e-6\n"
    )
    problem = load_problem(config, samples=5, workspace_sampling=SAMPLING)
    assert problem.constraints.max_deflection == 0.5e-6 and problem.design["actuator_stiffness"] == 1e8
    res = design.optimize(problem, steps=0, show_progress=False, dense_check=False)
    out = result_json(res)
    assert out["constraints"]["max_deflection"] == 0.5e-6 and out["design"]["actuator_stiffness"] == 1e8
    poses = np.asarray(problem.task.workspace.pose)
    assert_same_deflection(out["initial"]["peak_deflection"], problem, problem.initial, poses)
    config.write_text("[constraints]\nmax_deflection = 1e-6\n[payload]\nmass = 0\n")
    assert load_problem(config, samples=5, workspace_sampling=SAMPLING).payload.mass == 0
    config.write_text("payload = false\n[constraints]\nmax_deflection = 1e-6\n")
    with pytest.raises(pj.DesignError, match="problem.toml: constraint max_deflection needs a workspace"):
        load_problem(config)
