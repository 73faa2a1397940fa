"""Four-bar linkages: closure, h = dq_servo/dq and its derivatives, torques against Pinocchio, limits, errors."""

import copy

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
import scipy.optimize
import yaml

import comorph
from comorph import EditMode, OptimizeOptions, SpecError, optimize
from comorph.examples import bundled_spec
from comorph.model.fourbar import plane_basis
from conftest import TRANSCRIPTIONS, problem_in
from pinocchio_reference import assert_physical

FOURBAR = bundled_spec("fourbar_arm")
BASE = yaml.safe_load(FOURBAR.read_text())


@pytest.fixture(scope="module")
def arm():
    return comorph.problem_from_spec(comorph.load_spec(FOURBAR))


@pytest.fixture(scope="module")
def arm_x0(arm):
    return arm.initial_guess()


def loop_points(robot, q, design):
    """Servo S, crank tip C, rocker point P and joint O of the shoulder four-bar, in world."""
    points = robot.fourbar_points(q, design).full()
    return points[:, 0], points[:, 1], points[:, 2], points[:, 3]


def numeric_servo_angle(robot, q, design, branch):
    """The closure solved by root finding from the points alone (independent of the closed form)."""
    spec = robot.spec.actuators[robot.fourbar_indices[0]]
    servo, _, rocker, _ = loop_points(robot, q, design)
    crank = design[robot.parameter_names.index(spec.crank_length)]
    coupler = design[robot.parameter_names.index(spec.coupler_length)]
    axis = robot.joint_axis[robot.joint_names.index(spec.joint)]
    u, v = plane_basis(axis)

    def gap(angle):
        tip = servo + crank * (np.cos(angle) * u + np.sin(angle) * v)
        d = tip - rocker
        return np.hypot(d @ u, d @ v) - coupler

    grid = np.linspace(-np.pi, 3 * np.pi, 4001)
    values = np.array([gap(a) for a in grid])
    roots = [scipy.optimize.brentq(gap, a, b, xtol=1e-15) for a, b, fa, fb in zip(grid, grid[1:], values, values[1:]) if fa * fb < 0]
    for root in roots:
        tip = servo + crank * (np.cos(root) * u + np.sin(root) * v)
        if np.sign(np.cross(tip - servo, rocker - servo) @ axis) == -branch:
            return root
    raise AssertionError("no closure on the requested branch")


def test_servo_angle_and_h_match_the_numeric_closure_over_the_range_of_motion(arm):
    robot = arm.robot
    design = robot.design_values
    h = ca.Function("h", [robot.q, robot.p], [robot.moment_arm_expression[0, 0]])
    step = 1e-6
    for q1 in np.deg2rad(np.linspace(40, 150, 12)):
        q = np.array([q1, -0.5, -0.3])
        ours = robot.servo_angles(q, design).full().item()
        numeric = numeric_servo_angle(robot, q, design, branch=1)
        assert np.isclose(np.mod(ours - numeric + np.pi, 2 * np.pi) - np.pi, 0.0, atol=1e-9)
        forward = numeric_servo_angle(robot, q + [step, 0, 0], design, 1)
        backward = numeric_servo_angle(robot, q - [step, 0, 0], design, 1)
        assert np.isclose(h(q, design).full().item(), (forward - backward) / (2 * step), rtol=1e-6)


def test_derivatives_of_h_against_finite_differences(arm):
    """dh/dq and dh/dp enter the Jacobian of the equation of motion: check them too."""
    robot = arm.robot
    h = ca.Function("h", [robot.q, robot.p], [robot.moment_arm_expression[0, 0]])
    dh = ca.Function("dh", [robot.q, robot.p], [ca.jacobian(robot.moment_arm_expression[0, 0], ca.vertcat(robot.q, robot.p))])
    rng = np.random.default_rng(1)
    design = robot.design_values
    step = 1e-6
    for q1 in np.deg2rad(np.linspace(45, 145, 6)):
        q = np.array([q1, rng.uniform(-1, 1), rng.uniform(-1, 1)])
        analytic = dh(q, design).full().ravel()
        z = np.concatenate([q, design])
        numeric = []
        for k in range(len(z)):
            e = np.zeros(len(z))
            e[k] = step
            plus, minus = z + e, z - e
            numeric.append((h(plus[:3], plus[3:]).full().item() - h(minus[:3], minus[3:]).full().item()) / (2 * step))
        assert np.allclose(analytic, numeric, rtol=1e-5, atol=1e-7)


def closed_chain_in_pinocchio(robot, design):
    """Main chain plus crank and coupler as a tree (massless bars); the loop is closed by the
    constraint tip(coupler) = rocker point, handled with its Jacobian (virtual work)."""
    spec = robot.spec.actuators[robot.fourbar_indices[0]]

    def value(s):
        return design[robot.parameter_names.index(s)] if isinstance(s, str) else float(s)

    axis = robot.joint_axis[0]
    model = pin.Model()
    shoulder = model.addJoint(0, pin.JointModelRevoluteUnaligned(axis), pin.SE3.Identity(), "joint1")
    servo_at = np.array([value(v) for v in spec.servo.offset])
    crank = model.addJoint(0, pin.JointModelRevoluteUnaligned(axis), pin.SE3(np.eye(3), servo_at), "servo")
    coupler = model.addJoint(crank, pin.JointModelRevoluteUnaligned(axis), pin.SE3(np.eye(3), np.array([value(spec.crank_length), 0, 0])), "coupler")
    for joint in (shoulder, crank, coupler):
        model.appendBodyToJoint(joint, pin.Inertia.Zero(), pin.SE3.Identity())
    rocker_at = np.array([value(v) for v in spec.rocker.offset])
    tip = model.addFrame(pin.Frame("coupler_tip", coupler, 0, pin.SE3(np.eye(3), np.array([value(spec.coupler_length), 0, 0])), pin.FrameType.OP_FRAME))
    rocker = model.addFrame(pin.Frame("rocker", shoulder, 0, pin.SE3(np.eye(3), rocker_at), pin.FrameType.OP_FRAME))
    return model, tip, rocker


@pytest.mark.parametrize("seed", range(3))
def test_shoulder_torque_matches_virtual_work_on_the_closed_chain_in_pinocchio(arm, seed):
    robot = arm.robot
    rng = np.random.default_rng(seed)
    design = robot.design_values.copy()
    model, tip, rocker = closed_chain_in_pinocchio(robot, design)
    data = model.createData()
    u, v = plane_basis(robot.joint_axis[0])
    for q1 in rng.uniform(np.deg2rad(45), np.deg2rad(145), 4):
        q = np.array([q1, *rng.uniform(-1, 1, 2)])
        servo_angle = robot.servo_angles(q, design).full().item()
        servo, crank_tip, rocker_point, _ = loop_points(robot, q, design)
        d = rocker_point - crank_tip
        coupler_angle = np.arctan2(d @ v, d @ u) - servo_angle
        chain_q = np.array([q1, servo_angle, coupler_angle])
        pin.forwardKinematics(model, data, chain_q)
        pin.updateFramePlacements(model, data)
        # Pinocchio's own kinematics confirm the closed form closes the loop.
        assert np.allclose(data.oMf[tip].translation, data.oMf[rocker].translation, atol=1e-12)
        pin.computeJointJacobians(model, data, chain_q)
        J = (pin.getFrameJacobian(model, data, tip, pin.LOCAL_WORLD_ALIGNED) - pin.getFrameJacobian(model, data, rocker, pin.LOCAL_WORLD_ALIGNED))[:3]
        J = np.vstack([u @ J, v @ J])  # the loop's two in-plane constraint rows
        servo_torque = rng.uniform(-5, 5)
        # Massless bars: the servo torque and the constraint force balance on the bar joints.
        multipliers = np.linalg.solve(J[:, 1:].T, -np.array([servo_torque, 0.0]))
        shoulder_torque = J[:, 0] @ multipliers
        R = robot.moment_arms(q, design).full()
        torque = R @ np.array([servo_torque, 0.0, 0.0])
        assert np.isclose(torque[0], shoulder_torque, rtol=1e-9, atol=1e-12)
        assert np.allclose(torque[1:], 0.0)


def branch_and_closure(robot, x_design, q_frames):
    worst, branches = 0.0, set()
    axis = robot.joint_axis[0]
    for q in q_frames:
        worst = max(worst, np.abs(robot.loop_closure_residuals(q, x_design).full()).max())
        servo, tip, rocker, _ = loop_points(robot, q, x_design)
        branches.add(int(-np.sign(np.cross(tip - servo, rocker - servo) @ axis)))
    return worst, branches


@pytest.mark.parametrize("transcription", TRANSCRIPTIONS)
@pytest.mark.parametrize("mode", [EditMode.FORCE, EditMode.MOTION])
def test_every_returned_result_keeps_the_loop_closed_on_its_branch(mode, transcription):
    arm = problem_in(FOURBAR, transcription)
    arm_x0 = arm.initial_guess()
    checked = []

    def check(record, x):
        design, q = arm.layout.design(x), arm.layout.q(x)
        worst, branches = branch_and_closure(arm.robot, design, q)
        assert worst <= 1e-9 and branches == {1}
        servo = np.array([arm.robot.servo_angles(qi, design).full().item() for qi in q])
        actuator = arm.robot.actuators[0]
        assert np.all(servo >= actuator.servo_lower - 1e-9) and np.all(servo <= actuator.servo_upper + 1e-9)
        # From the spec alone: servo ranges and toggle margins from the loop solved in the test, and the
        # dynamics balanced through h = d(servo angle)/dq by finite differences of that loop, at
        # every node (with the Hermite curve, between the frames too, and the servo's ratings).
        assert_physical(arm, x)
        checked.append(record.iteration)

    result = optimize(arm, arm_x0, OptimizeOptions(mode=mode, iterations=20), on_iteration=check)
    assert len(checked) == len(result.history) > 0
    assert arm.peak_actuator_force(result.x) < arm.peak_actuator_force(arm_x0)


def test_a_step_toward_the_toggle_is_cut_short_and_names_the_linkage(arm, arm_x0):
    """Shrinking the rocker arm drives the loop toward its toggle: the step must stop there."""
    result = optimize(arm, arm_x0, OptimizeOptions(mode=EditMode.PARAMETER, parameter="bar1_length", delta=-0.05, iterations=8))
    limited = [h for h in result.history if h.fraction < 1.0]
    assert limited, "the toggle margin never limited the step"
    assert any("shoulder_servo linkage" in h.message or "bar1_length" in h.message for h in limited)
    worst, branches = branch_and_closure(arm.robot, arm.layout.design(result.x), arm.layout.q(result.x))
    assert worst <= 1e-9 and branches == {1}


def edited(edit):
    data = copy.deepcopy(BASE)
    edit(data)
    return data


def test_the_coupler_longer_than_the_other_three_bars_is_an_error():
    data = edited(lambda d: d["parameters"].update(bar2_length={"value": 0.46, "lower": 0.05, "upper": 0.6}))
    with pytest.raises(SpecError, match=r"actuators\[0\]\.coupler_length: the loop cannot close"):
        comorph.parse_spec(data)


def test_a_servo_on_a_link_outside_the_loop_is_an_error():
    data = edited(lambda d: d["actuators"][0]["servo"].__setitem__("link", "link2"))
    with pytest.raises(SpecError, match=r"actuators\[0\]\.servo\.link: 'link2' is not in the loop of joint1; mount the servo on 'base'"):
        comorph.parse_spec(data)


def test_a_rocker_on_a_link_outside_the_loop_is_an_error():
    data = edited(lambda d: d["actuators"][0]["rocker"].__setitem__("link", "link3"))
    with pytest.raises(SpecError, match=r"actuators\[0\]\.rocker\.link: 'link3' is not in the loop of joint1"):
        comorph.parse_spec(data)


def test_bars_that_cannot_close_over_the_motion_are_a_task_error():
    """Bars that close somewhere but not at the task's poses: IK says which frame."""
    def short_crank_long_coupler(d):
        d["parameters"].update(bar1_length={"value": 0.06, "lower": 0.05, "upper": 0.45}, bar2_length={"value": 0.30, "lower": 0.05, "upper": 0.45})

    data = edited(short_crank_long_coupler)
    problem = comorph.problem_from_spec(comorph.parse_spec(data))
    with pytest.raises(comorph.TaskError, match=r"frame \d+ is unreachable within the joint, stroke and linkage limits"):
        problem.initial_guess()
