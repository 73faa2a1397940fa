"""Actuators that share their joints keep a moment arm in every direction: the shared-drive limit
(det R / |R|_F of their moment-arm matrix R, between its least singular value over sqrt(2) and that
value for a pair) against numpy on the robot's own moment arms, the groups it finds,
a degenerate start refused in one line, and the continuous-time start of the linear quadruped, whose
hip actuator pairs the balance once put nearly parallel (forces of 9.4e4 N)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import comorph
from comorph.errors import SpecError
from comorph.examples import bundled_spec
from comorph.model.actuator_limits import MOMENT_ARM_CAP, actuator_limits, shared_drive_limit, shared_drives
from comorph.model.robot import build_robot

QUADRUPED_LINEAR = bundled_spec("quadruped_linear", "slow.yaml")


def names(robot, groups):
    return [([robot.actuator_names[k] for k in actuators], [robot.coordinate_names[j] for j in joints]) for actuators, joints in groups]


def test_shared_drives_are_the_actuator_groups_that_alone_drive_their_joints(manipulator):
    # actuator1 drives joint1 and the biarticular actuator2 joints 1 and 2: only the two together
    # reach every torque of those joints; actuators 3 and 4 each drive a joint of their own.
    assert names(manipulator.robot, shared_drives(manipulator.robot)) == [(["actuator1", "actuator2"], ["joint1", "joint2"])]
    quadruped = build_robot(comorph.load_spec(QUADRUPED_LINEAR))
    groups = names(quadruped, shared_drives(quadruped))
    assert [actuators for actuators, _ in groups] == [[f"{leg}_hip_a", f"{leg}_hip_b"] for leg in ("lf", "rf", "lh", "rh")]
    assert [joints for _, joints in groups] == [[f"{leg}_body_hip", f"{leg}_hip_thigh"] for leg in ("lf", "rf", "lh", "rh")]


def test_shared_drive_arm_is_det_over_frobenius_norm_of_the_moment_arms(manipulator):
    robot = manipulator.robot
    limit = shared_drive_limit(robot)
    ratio = ca.Function("ratio", [robot.q, robot.p], [limit.expression])
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = robot.moment_arm_reference_pose + rng.normal(scale=0.3, size=robot.nq)
        R = robot.moment_arms(q, robot.design_values).full()  # (joints, actuators), checked against length differences elsewhere
        block = R[np.ix_([0, 1], [0, 1])]
        expected = np.linalg.det(block) / np.linalg.norm(block)
        assert ratio(q, robot.design_values).full().ravel()[0] == pytest.approx(expected, rel=1e-9)
        least = np.linalg.svd(block, compute_uv=False).min()  # what it stands for: the weakest direction's moment arm
        assert least / np.sqrt(2) - 1e-12 <= abs(expected) <= least + 1e-12
    at_start = float(ratio(robot.moment_arm_reference_pose, robot.design_values))
    least = max(robot.actuators[0].min_moment_arm, robot.actuators[1].min_moment_arm)
    # kept on its starting side, at least min_moment_arm from zero
    assert (limit.lower[0], limit.upper[0]) == ((least, MOMENT_ARM_CAP) if at_start > 0 else (-MOMENT_ARM_CAP, -least))


def test_the_limit_is_bounded_in_continuous_time_only(manipulator):
    robot = manipulator.robot
    assert "shared_drive" in [limit.set_name for limit in actuator_limits(robot, include_moment_arms=True)]
    assert "shared_drive" not in [limit.set_name for limit in actuator_limits(robot)]  # the paper's transcription is left as it was
    hermite = comorph.problem_from_spec(comorph.with_transcription(comorph.load_spec(bundled_spec("manipulator_linear")), comorph.Transcription.HERMITE))
    assert "shared_drive" in [s.name for s in hermite.inequalities.sets]


def test_actuators_that_start_parallel_are_refused_in_one_line():
    spec = comorph.load_spec(bundled_spec("manipulator_linear"))
    # actuator1 made a copy of actuator2: the same two points, so their moment-arm vectors coincide
    actuators = list(spec.actuators)
    actuators[0] = actuators[1].model_copy(update={"name": "actuator1"})
    parameters = {name: value for name, value in spec.parameters.items() if not name.startswith("a1_")}
    with pytest.raises(SpecError, match=r"^actuators\[0\].*moment arms of actuator1, actuator2 \(joint1, joint2\) are parallel"):
        shared_drive_limit(build_robot(spec.model_copy(update={"actuators": actuators, "parameters": parameters})))


@pytest.mark.slow
def test_the_linear_quadrupeds_continuous_walk_starts_valid_and_away_from_a_singular_hip_pair():
    spec = comorph.load_spec(QUADRUPED_LINEAR)
    gait = spec.task.gait.model_copy(update={"four_foot_support": 1 / 3, "com_margin": 0.03})
    task = spec.task.model_copy(update={"transcription": comorph.Transcription.HERMITE, "duration": 4.0, "gait": gait})
    problem = comorph.problem_from_spec(spec.model_copy(update={"task": task}))
    x = problem.initial_guess()
    # On the equalities; the limits hold at the nodes, and the check points between them see the
    # right hip pair's shared-drive arm 0.65 mm short at one instant (Run.from_spec restores that)
    assert problem.constraint_error(x) < 1e-6 and problem.inequality_violation(x) <= 1e-3
    robot = problem.robot
    ratio = ca.Function("ratio", [robot.q, robot.p], [shared_drive_limit(robot).expression])
    def arms_at(times):
        return np.abs([ratio(q, robot.design_values).full().ravel() for q in problem.motion_curve(x).evaluate(times)[0]])

    assert arms_at(problem.node_times).min() >= 0.003 - 1e-6  # the default min_moment_arm, 3 mm, where the problem bounds it
    assert arms_at(np.linspace(0.0, 4.0, 801)).min() >= 0.003 - 0.001  # and between the nodes within the verification's 1 mm
    assert problem.peak_actuator_force(x) < 5000.0  # was 9.4e4 N with a hip pair near parallel
