"""Actuator forces between the force nodes (problem/between_forces.py): what the dynamics need at the
check points between nodes, the peak over nodes and those points, and the steps that lower it."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import comorph
from comorph.examples import bundled_spec
from comorph.problem.between_forces import peak_candidates
from comorph.solve.edit_step import Linearization
from comorph.solve.minimax import solve_minimax_step
from comorph.verify import dense_dynamics
from conftest import MANIPULATOR, MIXED_ARM, perturbed_point

LINEAR_WALK = bundled_spec("quadruped_linear", "slow_continuous.yaml")
LINEAR_WALK_POINT = Path(__file__).parent / "data" / "linear_continuous_walk_at_1351N.npy"


@pytest.fixture(scope="module")
def linear_walk():
    """The linear quadruped's continuous-time walk at a point 82 iterations into a run."""
    problem = comorph.problem_from_spec(comorph.load_spec(LINEAR_WALK))
    return problem, np.load(LINEAR_WALK_POINT)


@pytest.fixture(scope="module", params=[MANIPULATOR, MIXED_ARM], ids=["manipulator", "mixed_arm"])
def arm(request):
    problem = comorph.problem_from_spec(comorph.load_spec(request.param))
    return problem, problem.initial_guess()


def test_the_forces_between_nodes_are_the_dense_checks_pinocchio_forces(linear_walk, arm):
    """At every check point between nodes, the forces are Pinocchio's RNEA (with the contact forces
    linear between nodes) through the moment arms, as the dense check computes them."""
    for problem, x in (linear_walk, arm):
        between = problem.between_forces
        assert between.count >= 2 * (problem.layout.nodes - 1)  # check points 3x as dense as the nodes
        assert not np.isin(between.times, problem.node_times).any()
        dense = dense_dynamics(problem, x, between.times)
        values = problem.forces_between_points(x)
        assert np.abs(values - dense.actuator_force).max() <= 1e-8 * (1.0 + np.abs(values).max())
        # ...and they are not the forces linear between nodes (what the peak at the nodes alone saw).
        assert np.abs(values - dense.planned_force).max() > 1e-5 * np.abs(values).max()


def test_their_jacobian_is_their_finite_differences_and_their_sx_form_their_values(linear_walk, arm):
    rng = np.random.default_rng(3)
    for problem, x in (linear_walk, arm):
        point = x + (perturbed_point(problem, rng, scale=0.01) - problem.initial_guess()) * 0.01
        values, jacobian = problem.forces_between_points_jacobian(point)
        assert np.allclose(values, problem.forces_between_points(point))
        for _ in range(3):  # directional
            dx = rng.normal(size=point.size)
            dx *= 1e-6 / np.abs(dx).max()
            fd = (problem.forces_between_points(point + dx) - problem.forces_between_points(point - dx)).ravel() / 2.0
            assert np.abs(jacobian @ dx - fd).max() <= 1e-6 * np.abs(fd).max() + 1e-9
        for k in problem.layout.design_index:  # every design column alone
            dx = np.zeros(point.size)
            dx[k] = 1e-7
            fd = (problem.forces_between_points(point + dx) - problem.forces_between_points(point - dx)).ravel() / 2e-7
            assert np.abs(jacobian[:, k].toarray().ravel() - fd).max() <= 1e-5 * (1.0 + np.abs(fd).max())
        symbol = ca.SX.sym("x", point.size)
        expression = ca.Function("between", [symbol], [problem.between_forces.expression(symbol)])
        assert np.allclose(expression(point).full().ravel(), values.ravel(), rtol=1e-10, atol=1e-9)


def test_a_peak_between_nodes_is_the_peak_with_its_place_and_gradient(arm):
    """Node forces far below what the motion needs between nodes: the peak is found between nodes,
    at its time, and its gradient is that of |F| there."""
    problem, x = arm
    x = x.copy()
    x[problem.layout.tau_index] *= 0.5  # the fixed-base arm's forces between nodes do not read them
    between = np.abs(problem.forces_between_points(x))
    peak = problem.peak(x)
    assert peak.between >= 0 and peak.force == pytest.approx(between.max())
    assert problem.node_times[peak.frame] < problem.peak_time(peak) < problem.node_times[peak.frame + 1]
    assert problem.peak_time(peak) == pytest.approx(problem.between_forces.times[peak.between])
    assert problem.peak_per_actuator(x)[problem.robot.actuator_names[peak.actuator]] == pytest.approx(peak.force)
    gradient = problem.peak_gradient(x, peak)
    dx = np.random.default_rng(4).normal(size=x.size) * 1e-7
    assert gradient @ dx == pytest.approx((problem.peak_actuator_force(x + dx) - problem.peak_actuator_force(x - dx)) / 2.0, rel=1e-4)
    assert problem.measures.gradient(x, "peak").gradient @ dx == pytest.approx(gradient @ dx)


def test_the_minimax_band_holds_the_forces_between_nodes_too(linear_walk):
    """A minimax step's band rows include the forces near the peak between nodes, and its
    linearised step keeps every one of them below the band (to first order: the step is small)."""
    problem, x = linear_walk
    rate = 0.01
    near = peak_candidates(problem, x, 0.1)
    assert any(name[0] == "between" for name in near.names)
    lin = Linearization.at(problem, x)
    step = solve_minimax_step(problem, lin, x, rate)
    assert step.dx is not None, step.message
    cut = (1.0 - step.fraction * rate) * near.peak
    predicted = near.signs * (near.values + near.rows @ step.dx)
    assert predicted.max() <= cut + 1e-6 * near.peak
    # The forces between nodes after the step, to first order, are as the band asked.
    after = np.abs(problem.forces_between_points(x + step.dx)).max()
    assert after <= cut + 0.02 * near.peak
