"""Every residual and inequality set's Jacobian, design columns included, against central differences."""

import numpy as np
import pytest

from conftest import MANIPULATOR, perturbed_point, problem_in


def central_differences(function, x, step=1e-6):
    columns = []
    for k in range(len(x)):
        e = np.zeros_like(x)
        e[k] = step
        columns.append((function(x + e) - function(x - e)) / (2 * step))
    return np.column_stack(columns)


def all_sets(problem):
    return list(problem.equalities.sets) + list(problem.inequalities.sets)


@pytest.mark.parametrize("seed", range(3))
def test_each_set_jacobian_matches_central_differences(any_problem, seed):
    problem = any_problem
    x = perturbed_point(problem, np.random.default_rng(seed))
    for constraint_set in all_sets(problem):
        analytic = constraint_set.jacobian(x, problem.layout.size).toarray()
        numeric = central_differences(constraint_set.calc, x)
        scale = max(1.0, np.abs(numeric).max(initial=0.0))
        assert np.abs(analytic - numeric).max(initial=0.0) <= 1e-6 * scale, constraint_set.name
        # The design columns are where co-design lives: check them on their own too.
        design = problem.layout.design_index
        assert np.abs(analytic[:, design] - numeric[:, design]).max(initial=0.0) <= 1e-6 * scale, constraint_set.name


def test_calc_and_calc_diff_agree(any_problem):
    problem = any_problem
    x = perturbed_point(problem, np.random.default_rng(11))
    for constraint_set in all_sets(problem):
        value, _ = constraint_set.calc_diff(x)
        assert np.array_equal(value, constraint_set.calc(x)), constraint_set.name


def test_stacked_jacobian_is_the_sets_jacobians_stacked(any_problem):
    problem = any_problem
    x = perturbed_point(problem, np.random.default_rng(5))
    r, A1 = problem.equalities.calc_diff(x)
    blocks = [s.jacobian(x, problem.layout.size).toarray() for s in problem.equalities.sets]
    assert np.array_equal(A1.toarray(), np.vstack(blocks))
    assert np.array_equal(r, problem.equalities.calc(x))


def test_equation_of_motion_jacobian_is_sparse_in_frames():
    """In the frame transcription, frame i's equation of motion sees only q of frames i-1..i+1 and
    tau of frame i (the Hermite curve's banded pattern is test_hermite's)."""
    manipulator = problem_in(MANIPULATOR, "frames")
    x = manipulator.initial_guess()
    A = manipulator.equation_of_motion.jacobian(x, manipulator.layout.size).toarray()
    layout, nv = manipulator.layout, manipulator.robot.nv
    for i in range(layout.frames):
        rows = A[i * nv : (i + 1) * nv]
        seen_q = {f for f in range(layout.frames) if np.any(rows[:, layout.q_index[f]])}
        seen_tau = {f for f in range(layout.frames) if np.any(rows[:, layout.tau_index[f]])}
        assert seen_q <= {max(0, min(i, layout.frames - 3)) + k for k in range(3)} | {i - 1, i, i + 1}
        assert seen_tau == {i}
