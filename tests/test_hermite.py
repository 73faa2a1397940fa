"""The Hermite (continuous-time) transcription: one quintic curve, forces and constraints at
collocation points between the frames, and derivatives that hold on the curve itself."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

import comorph
from comorph.model.actuator_limits import actuator_rate_limits
from comorph.model.robot import build_robot
from comorph.plan.from_spec import plan_from_spec
from comorph.problem.problem import CoDesignProblem
from comorph.problem.transcription import Transcription, TranscriptionKind
from comorph.solve.retraction import project_motion
from conftest import FOURBAR_ARM, MANIPULATOR, QUADRUPED_SERVO, perturbed_point
from test_jacobians import all_sets, central_differences


def hermite_problem(path, points: int = 3) -> CoDesignProblem:
    spec = comorph.load_spec(path)
    robot = build_robot(spec)
    plan = dataclasses.replace(plan_from_spec(spec, robot=robot), transcription="hermite", collocation=points)
    return CoDesignProblem(robot, plan)


@pytest.fixture(scope="module", params=[MANIPULATOR, FOURBAR_ARM, QUADRUPED_SERVO], ids=["manipulator", "fourbar_arm", "quadruped_servo"])
def problem(request):
    return hermite_problem(request.param, points=2 if request.param == QUADRUPED_SERVO else 3)


def test_the_layout_has_knot_derivatives_and_forces_at_every_node(problem):
    layout, frames, m = problem.layout, problem.plan.frames, problem.plan.collocation
    assert layout.nodes == (frames - 1) * (m + 1) + 1 and layout.tau_index.shape == (layout.nodes, problem.robot.na)
    blocks = [layout.q_index, layout.v_index, layout.a_index, layout.tau_index, layout.contact_force_index[layout.stance]]
    every = np.concatenate([b.ravel() for b in blocks] + [layout.design_index, layout.plan_scale_index])
    assert np.array_equal(np.sort(every), np.arange(layout.size))  # disjoint blocks filling x


def test_each_set_jacobian_matches_central_differences(problem):
    x = perturbed_point(problem, np.random.default_rng(3), scale=0.02)
    x[problem.layout.v_index] += np.random.default_rng(4).normal(scale=0.1, size=problem.layout.v_index.shape)
    for constraint_set in all_sets(problem):
        analytic = constraint_set.jacobian(x, problem.layout.size).toarray()
        numeric = central_differences(constraint_set.calc, x)
        scale = max(1.0, np.abs(numeric).max(initial=0.0))
        assert np.abs(analytic - numeric).max(initial=0.0) <= 1e-6 * scale, constraint_set.name


def test_the_equation_of_motion_at_every_node_is_the_dynamics_of_the_curve(problem):
    """The stencil's (q, qd, qdd) at the nodes are the curve's, so the rows are the robot's
    inverse dynamics evaluated on the very curve the exports and the replay read."""
    x = perturbed_point(problem, np.random.default_rng(5), scale=0.02)
    robot, layout = problem.robot, problem.layout
    q, qd, qdd = problem.motion_curve(x).evaluate(problem.node_times)
    design = layout.design(x)
    forces = layout.contact_forces(x)
    expected = []
    feet = [robot.end_effector_names.index(name) for name in problem.plan.contact_names]
    points = ca.vertcat(*[robot.end_effector_expression[3 * e : 3 * e + 3] for e in feet]) if feet else None
    contact_jacobian = ca.Function("J", [robot.q, robot.p], [ca.jacobian(points, robot.q)]) if feet else None
    for n in range(layout.nodes):
        row = robot.inverse_dynamics(q[n], qd[n], qdd[n], design) - robot.moment_arms(q[n], design) @ layout.tau(x)[n]
        if feet:
            row = row - contact_jacobian(q[n], design).T @ forces[n].ravel()
        expected.append(np.asarray(ca.DM(row)).ravel())
    assert np.allclose(problem.equation_of_motion.calc(x), np.concatenate(expected), rtol=1e-10, atol=1e-9)


def test_a_contact_changes_only_at_frame_nodes():
    stance = np.array([[1, 1], [1, 0], [0, 0], [1, 1]], dtype=bool)
    transcription = Transcription(TranscriptionKind.HERMITE, frames=4, dt=0.1, points_per_interval=2)
    nodes = transcription.node_stance(stance)
    assert np.array_equal(nodes[transcription.node_of_frame], stance)
    inside = transcription.frame_of_node < 0
    k = transcription.node_interval
    assert np.array_equal(nodes[inside], (stance[k] & stance[k + 1])[inside])


@pytest.mark.parametrize("path", [MANIPULATOR, FOURBAR_ARM], ids=["manipulator", "fourbar_arm"])
def test_an_arm_starts_valid_between_frames(path):
    problem = hermite_problem(path)
    x0 = problem.initial_guess()
    assert problem.constraint_error(x0) <= 1e-12 and problem.inequality_violation(x0) == 0.0


def test_a_limit_overrun_only_between_frames_is_caught():
    problem = hermite_problem(MANIPULATOR)
    x = problem.initial_guess()
    layout = problem.layout
    # Every frame stays where it is (inside its limits); fast knot velocities make the curve
    # swing past a joint limit between two frames.
    x[layout.v_index[2, 3]] += 40.0
    joint_limits = next(s for s in problem.inequalities.sets if s.name == "joint_limits")
    # Rows per Bezier control point of each interval's position (6), each its lower then upper rows;
    # an interval's first and last control points are the curve at its frames.
    margins = joint_limits.calc(x).reshape(problem.plan.frames - 1, 6, -1)
    assert margins[:, [0, -1]].min() >= 0.0 and margins[:, 1:-1].min() < -0.01
    assert " at t = " in problem.tightest_inequality(x)  # the worst row is between frames and says when


@pytest.mark.parametrize("derivative, name", [(0, "joint_limits"), (1, "joint_speed"), (2, "joint_acceleration")])
def test_joint_limit_rows_bound_the_whole_curve(derivative, name):
    """The Hermite problem bounds a joint's position, speed and acceleration through the Bezier
    control points of each interval: wherever those rows hold with a margin, the dense curve holds
    with at least that margin, between collocation points too."""
    problem = hermite_problem(FOURBAR_ARM)
    rng = np.random.default_rng(derivative)
    limits = next(s for s in problem.inequalities.sets if s.name == name)
    for _ in range(5):
        x = perturbed_point(problem, rng, scale=0.2)
        t = np.linspace(problem.plan.times[0], problem.plan.times[-1], 4001)
        dense = problem.motion_curve(x).evaluate(t)[derivative]
        lower = np.broadcast_to(limits.lower, (len(t), len(limits.lower)))
        upper = np.broadcast_to(limits.upper, (len(t), len(limits.upper)))
        dense_margin = min((dense[:, limits.lower_columns] - lower).min(), (upper - dense[:, limits.upper_columns]).min())
        assert dense_margin >= limits.calc(x).min() - 1e-9


def test_co_design_lowers_the_peak_over_the_dense_curve_too():
    """A designer's figure: the optimised motion's actuator forces, recomputed from the curve at
    1 kHz (not at the nodes), peak within 5 % of the predicted peak, and no stroke or joint limit
    is overrun between the nodes."""
    problem = hermite_problem(MANIPULATOR)
    x0 = problem.initial_guess()
    result = comorph.optimize(problem, x0, comorph.OptimizeOptions(iterations=60))
    x, robot = result.x, problem.robot
    predicted = problem.peak_actuator_force(x)
    assert predicted < 0.7 * problem.peak_actuator_force(x0)
    t, q, qd, qdd = problem.motion_curve(x).sample(1000)
    design = problem.layout.design(x)
    torque = ca.Function("id", [robot.q, robot.qd, robot.qdd, robot.p], [robot.inverse_dynamics(robot.q, robot.qd, robot.qdd, robot.p)]).map(len(t))(q.T, qd.T, qdd.T, design).full().T
    arms = [robot.moment_arms(qi, design).full() for qi in q]
    dense = np.array([np.linalg.lstsq(R, b, rcond=None)[0] for R, b in zip(arms, torque)])
    assert np.abs(dense).max() <= 1.05 * predicted
    lengths = ca.Function("l", [robot.q, robot.p], [robot.actuator_length_expression]).map(len(t))(q.T, design).full().T
    linear = [robot.actuators[k] for k in robot.linear_actuator_indices]
    assert np.all(lengths >= np.array([a.length_lower for a in linear]) - 1e-3) and np.all(lengths <= np.array([a.length_upper for a in linear]) + 1e-3)
    assert np.all(q >= robot.joint_lower - 1e-3) and np.all(q <= robot.joint_upper + 1e-3)


def test_speed_and_actuator_ratings_hold_at_every_node():
    """The spec's joint speed and acceleration limits, actuator speeds and force ratings are rows
    of the Hermite problem, and a motion past them is caught at the node where it happens."""
    problem = hermite_problem(MANIPULATOR)
    names = {s.name for s in problem.inequalities.sets}
    assert {"joint_speed", "joint_acceleration", "actuator_speed", "actuator_force_limits", "moment_arm"} <= names
    x = problem.initial_guess()
    speed = next(s for s in problem.inequalities.sets if s.name == "joint_speed")
    assert speed.calc(x).min() > 0.0
    times = problem.plan.times
    _, qd, _ = problem.motion_curve(x).evaluate(times)
    control = speed.values(x).reshape(len(times) - 1, 5, -1)  # each interval's Bezier control points of the speed
    assert np.allclose(control[:, 0], qd[:-1]) and np.allclose(control[:, -1], qd[1:])  # the curve's speed at the frames
    x[problem.layout.v_index[3, 1]] = 1.2 * problem.robot.joint_velocity_limit[1]
    labels = [speed.labels[r] for r in np.flatnonzero(speed.calc(x) < 0.0)]
    assert labels and all(label.startswith("joint2 speed at") for label in labels)
    assert f"joint2 speed at t = {times[3]:.3f} s (curve hull) at its upper bound" in labels  # frame 3, where it is


def test_a_servo_torque_speed_line_bounds_force_and_speed_together():
    """Each rated servo's four rows are stall - (+/-tau) - (stall / no_load)(+/-speed): their least
    is the margin to the torque-speed line, |tau| + stall |speed| / no_load <= stall."""
    problem = hermite_problem(FOURBAR_ARM)
    robot = problem.robot
    x = problem.initial_guess()
    line = next(s for s in problem.inequalities.sets if s.name == "torque_speed")
    servo_speed = next(s for s in problem.inequalities.sets if s.name == "servo_speed")
    limit = next(l for l in actuator_rate_limits(robot) if l.set_name == "servo_speed")
    rated = [row for row, k in enumerate(limit.actuator_indices) if np.isfinite(robot.stall_torque[k])]
    # The speed limit holds at the check points, problem.check_refinement per node spacing; every node is one.
    speeds, tau = servo_speed.values(x)[:: problem.check_refinement], problem.layout.tau(x)
    assert speeds.shape[0] == problem.layout.nodes
    for j, row in enumerate(rated):
        k = limit.actuator_indices[row]
        stall, no_load = robot.stall_torque[k], robot.no_load_speed[k]
        expected = stall - np.abs(tau[:, k]) - stall / no_load * np.abs(speeds[:, row])
        assert np.allclose(line.values(x)[:, 4 * j : 4 * j + 4].min(axis=1), expected, rtol=1e-12, atol=1e-12)
    assert line.calc(x).min() > 0.0  # the bundled four-bar's servos work inside their lines


def test_the_motion_projection_balances_a_legged_plan_between_frames():
    """A legged plan's spline start is not balanced at the collocation points; moving the curve and
    the forces together (the retraction of a coupled problem) brings it most of the way, design
    held. (From this far it stalls near E = 1e-6 instead of converging: an open issue of the
    legged Hermite problem, whose cyclic plan repeats rows; a retraction starts much closer.)"""
    problem = hermite_problem(QUADRUPED_SERVO, points=2)
    x0 = problem.initial_guess()
    assert problem.constraint_error(x0) > 1.0
    x = project_motion(problem, x0)
    assert problem.constraint_error(x) < 1e-4
    assert np.array_equal(problem.layout.design(x), problem.layout.design(x0))
