"""One parameterised test per check that applies to every bundled robot (as MuJoCo Menagerie tests
every model): a new example folder is tested without new code."""

from __future__ import annotations

import numpy as np
import pytest

import comorph
from comorph.export.mjcf_export import contacts_of
from comorph.record.run_points import task_problems
from comorph.solve.restoration import is_valid_start
from test_exports import check_mjcf, check_urdf

SPECS = comorph.bundled_specs()


def example_id(path) -> str:
    return f"{path.parent.name}/{path.stem}"


# Bundled examples whose raw start misses a limit between the collocation points, so a run starts
# from its restoration (Run.from_spec), with how far the raw start may miss: the linear
# quadruped's continuous walk by a hair (a shared-drive moment arm 0.05 mm short at a check point;
# IK and balance see the frames only), the rolling Tetrabot's by a Bezier control point of a hip
# 0.123 rad past its limit (the curve hull that bounds the joint between points).
RESTORED = {"quadruped_linear/slow_continuous": 1e-4, "tetrabot/rolling_continuous": 0.2}


@pytest.fixture(scope="module", params=SPECS, ids=example_id)
def example(request):
    if example_id(request.param) in RESTORED:
        run = comorph.Run.from_spec(request.param)
        return request.param, run.problem, run.x_initial
    problem = comorph.problem_from_spec(request.param)
    return request.param, problem, problem.initial_guess()


def test_there_are_bundled_examples_and_each_folder_has_a_readme():
    assert len(SPECS) >= 8
    for path in SPECS:
        assert (path.parent / "README.md").is_file(), f"{path.parent}: every example folder has a README"


def test_every_bundled_example_is_valid_at_its_start(example):
    path, problem, x0 = example
    if example_id(path) in RESTORED:  # on the manifold as a run's points are; the raw start only a little off
        assert is_valid_start(problem, x0)
        raw = problem.initial_guess()
        assert 0.0 < problem.inequality_violation(raw) < RESTORED[example_id(path)]
        assert np.array_equal(problem.layout.design(raw), problem.layout.design(x0))
    else:
        assert problem.constraint_error(x0) <= 1e-12 and problem.inequality_violation(x0) == 0.0


def test_every_bundled_example_exports(example):
    _, problem, x0 = example
    robot = problem.robot
    check_urdf(robot, robot.design_values)
    for task in task_problems(problem).values():  # each task of a multi-task spec
        check_mjcf(robot, robot.design_values, contacts_of(task, x0))


def test_every_bundled_example_lowers_its_peak_in_a_few_valid_steps(example):
    path, problem, x0 = example
    accepted = []
    result = comorph.optimize(problem, x0, comorph.OptimizeOptions(iterations=3), on_iteration=lambda record, x: accepted.append(x.copy()))
    assert accepted, f"{example_id(path)}: no step accepted ({result.stop_reason.value}: {result.message})"
    assert problem.peak_actuator_force(result.x) < problem.peak_actuator_force(x0)
    for x in accepted:  # every accepted point is on the manifold and inside every bound
        assert problem.constraint_error(x) <= 1e-6 and problem.inequality_violation(x) <= 1e-9
        design = problem.layout.design(x)
        assert np.all(design >= problem.robot.design_lower - 1e-12) and np.all(design <= problem.robot.design_upper + 1e-12)
