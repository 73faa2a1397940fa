"""The actuator-side limits of a robot, listed once: linear strokes, four-bar servo ranges,
four-bar toggle margins and (on request) the least moment arms, of each actuator and of actuators
sharing their joints (`actuator_limits`, expressions
of q and p); and the actuators' speed limits (`actuator_rate_limits`, expressions of q, qd and
p). The co-design problem bounds each at every frame and the inverse kinematics keeps the
initial motion inside the position-level ones, both from these lists."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from comorph.errors import SpecError
from comorph.model.robot import LENGTH_EPSILON, Robot

# m: the open side of a moment-arm bound. An inequality set here takes finite bounds on both
# sides (an infinite one would read as an undefined margin), and no moment arm comes near this.
MOMENT_ARM_CAP = 10.0
DEAD_CENTRE_TOLERANCE = 1e-9  # m: a moment arm this small at the reference pose has no sign


@dataclass(frozen=True)
class ActuatorLimit:
    set_name: str  # the inequality set's name in the problem
    quantity: str  # what is bounded, for messages ("length", "servo angle", ...)
    expression: ca.SX  # of robot.q and robot.p, one row per element
    lower: np.ndarray
    upper: np.ndarray
    element_names: list[str]  # what each row is about: its actuator (with the joint or side, for moment arms)
    actuator_indices: tuple[int, ...] = ()  # index in robot.actuators of each row's actuator


@dataclass(frozen=True)
class RateLimit:
    """A bound on a rate of the motion: `expression` is an SX of (robot.q, robot.qd, robot.p),
    one row per element, lower <= expression <= upper (SI: m/s or rad/s)."""

    set_name: str
    quantity: str
    expression: ca.SX
    lower: np.ndarray
    upper: np.ndarray
    element_names: list[str]  # the actuator of each row
    actuator_indices: tuple[int, ...] = ()  # index in robot.actuators of each row


def actuator_limits(robot: Robot, include_moment_arms: bool = False) -> list[ActuatorLimit]:
    """Strokes (always listed, possibly empty), then servo ranges and toggle margins if the robot
    has four-bars, then, with `include_moment_arms`, the least moment arms ("moment_arm",
    `moment_arm_limit`) if it has linear actuators or four-bars, and those of linear actuators
    that share their joints ("shared_drive", `shared_drive_limit`) if any do.

    `include_moment_arms` is off by default for now, like the spec's `transcription: frames`:
    the problem and the inverse kinematics take this list as it is, and some motions they make
    today pass an actuator through its dead centre (the bundled fast quadruped walk's knees, a
    test's floating-base manipulator), so switching it on changes them; the default flips when
    the continuous-time constraints are in."""
    linear = [robot.actuators[k] for k in robot.linear_actuator_indices]
    fourbars = [robot.actuators[k] for k in robot.fourbar_indices]
    linear_names = [robot.actuator_names[k] for k in robot.linear_actuator_indices]
    fourbar_names = [robot.actuator_names[k] for k in robot.fourbar_indices]
    linear_rows, fourbar_rows = tuple(robot.linear_actuator_indices), tuple(robot.fourbar_indices)
    limits = [ActuatorLimit("actuator_stroke", "length", robot.actuator_length_expression, _array(a.length_lower for a in linear), _array(a.length_upper for a in linear), linear_names, linear_rows)]
    if fourbars:
        toggle = _array(a.toggle_cosine for a in fourbars)
        limits += [
            ActuatorLimit("servo_range", "servo angle", robot.servo_angle_expression, _array(a.servo_lower for a in fourbars), _array(a.servo_upper for a in fourbars), fourbar_names, fourbar_rows),
            # |cos(alpha)| <= cos(margin): the loop closes, stays on its branch and away from the toggle.
            ActuatorLimit("fourbar_toggle_margin", "linkage (toggle margin)", robot.toggle_cosine_expression, -toggle, toggle, fourbar_names, fourbar_rows),
        ]
    if include_moment_arms:
        for limit in (moment_arm_limit(robot), shared_drive_limit(robot)):
            if limit.lower.size:
                limits.append(limit)
    return limits


def moment_arm_limit(robot: Robot) -> ActuatorLimit:
    """No actuator passes a dead centre, where it cannot move what it drives: its moment arm
    stays at least `min_moment_arm` away from zero.

    Rows, one per element, linear actuators first (in `robot.linear_actuator_indices` order):

    - a linear actuator spanning one joint j: its moment arm dl/dq_j, named "<actuator> (<joint>)",
      kept on the side it is on at the robot's `moment_arm_reference_pose` (the first task's
      `initial_pose_deg`, else the zero pose), at the spec's design values: a positive one within
      [min_moment_arm, MOMENT_ARM_CAP], a negative one within [-MOMENT_ARM_CAP, -min_moment_arm];
    - a linear actuator spanning several joints (biarticular): the length of its moment-arm
      vector, sqrt(sum_j (dl/dq_j)^2 + eps^2) over the joints it spans, named "<actuator>
      (<joint>, <joint>)", within [min_moment_arm, MOMENT_ARM_CAP]. Its arm about one of them may
      change sign (its line crossing that joint's axis) while it still drives the others; its dead
      centre is where it drives none. The per-joint arms are `robot.linear_moment_arm_expression`;
    - each four-bar: the transmission's two moment arms (`robot.fourbar_moment_arm_expression`),
      "<actuator> (servo side)" and "<actuator> (<joint> side)", each kept on its side as above.

    A four-bar that cannot close at the reference pose is read at the nearest pose of its driven
    joint where it does. Raises SpecError if a moment arm is zero at the reference pose, where
    the side it works on is undefined."""
    pairs = robot.linear_moment_arm_pairs
    per_pair = robot.linear_moment_arm_expression
    rows, names, indices, kept_on_side = [], [], [], []
    for k in robot.linear_actuator_indices:
        mine = [row for row, (actuator, _) in enumerate(pairs) if actuator == k]
        joints = ", ".join(robot.coordinate_names[pairs[row][1]] for row in mine)
        if len(mine) == 1:
            rows.append(per_pair[mine[0]])
        else:
            rows.append(ca.sqrt(ca.sumsqr(per_pair[mine]) + LENGTH_EPSILON**2))
        names.append(f"{robot.actuator_names[k]} ({joints})")
        indices.append(k)
        kept_on_side.append(len(mine) == 1)
    fourbar = robot.fourbar_moment_arm_expression
    for n, k in enumerate(robot.fourbar_indices):
        joint = robot.coordinate_names[robot.actuators[k].joint_index]
        rows += [fourbar[2 * n], fourbar[2 * n + 1]]
        names += [f"{robot.actuator_names[k]} (servo side)", f"{robot.actuator_names[k]} ({joint} side)"]
        indices += [k, k]
        kept_on_side += [True, True]
    expression = ca.vertcat(*rows) if rows else ca.SX(0, 1)
    minimum = np.array([robot.actuators[k].min_moment_arm for k in indices], dtype=float)
    if not indices:
        return ActuatorLimit("moment_arm", "moment arm", expression, minimum, minimum, names, ())
    arms_at = ca.Function("moment_arms_at", [robot.q, robot.p], [expression])
    reference = arms_at(robot.moment_arm_reference_pose, robot.design_values).full().ravel()
    if not np.all(np.isfinite(reference)):
        reference = _closing_side(robot, arms_at, reference, indices)
    for row, value in enumerate(reference):
        if abs(value) < DEAD_CENTRE_TOLERANCE:
            raise SpecError(f"actuators[{indices[row]}]", f"at the initial pose the moment arm {names[row]} is zero (a dead centre), so the side it works on is undefined", "give task.initial_pose_deg a pose where it works, or move an attachment point off the joint axis")
    positive = (reference > 0) | ~np.array(kept_on_side)
    lower = np.where(positive, minimum, -MOMENT_ARM_CAP)
    upper = np.where(positive, MOMENT_ARM_CAP, -minimum)
    return ActuatorLimit("moment_arm", "moment arm", expression, lower, upper, names, tuple(indices))


def shared_drives(robot: Robot) -> list[tuple[list[int], list[int]]]:
    """(actuators, joints) of every group of two or more linear actuators that alone drive as many
    joints, each spanning only those: the connected parts of the graph joining each linear
    actuator to the joints it spans, keeping those with as many actuators as joints and no other
    actuator on any of their joints. Only then must the actuators' moment-arm matrix stay
    invertible for every joint torque to be reachable."""
    pairs = robot.linear_moment_arm_pairs
    others = {a.joint_index for a in robot.actuators if a.kind != "linear"}
    spans = {k: sorted({j for actuator, j in pairs if actuator == k}) for k in robot.linear_actuator_indices}
    groups, seen = [], set()
    for start in spans:
        if start in seen:
            continue
        actuators, joints, frontier = {start}, set(spans[start]), [start]
        while frontier:
            frontier = [k for k in spans if k not in actuators and joints.intersection(spans[k])]
            actuators.update(frontier)
            for k in frontier:
                joints.update(spans[k])
        seen.update(actuators)
        if 2 <= len(actuators) == len(joints) and not joints & others:
            groups.append((sorted(actuators), sorted(joints)))
    return groups


def shared_drive_limit(robot: Robot) -> ActuatorLimit:
    """Actuators that share their joints (`shared_drives`) keep a moment arm in every direction: each
    can keep its own arm long and the group still lose a direction, when their moment-arm vectors
    turn parallel (a hip pair of two biarticular actuators), and then no force of theirs gives some
    torque. Per group, det(R) / |R|_F^(n - 1) (m; R the n x n block of the moment arms of the
    group's actuators about its joints, |R|_F its Frobenius norm): between the least singular value
    of R divided by sqrt(n) and that value itself, smooth, and the moment arm itself for one
    actuator. Kept on the side it is on at the robot's `moment_arm_reference_pose` (see
    moment_arm_limit), at least the largest `min_moment_arm` of the group's actuators from zero.
    Row names: "<actuator>, <actuator> (<joint>, <joint>)"."""
    jacobian = robot.actuator_length_jacobian
    rows, names, indices, minimum = [], [], [], []
    for actuators, joints in shared_drives(robot):
        block = ca.horzcat(*[jacobian[robot.linear_actuator_indices.index(k), joints].T for k in actuators])
        rows.append(ca.det(block) / (ca.sumsqr(block) + LENGTH_EPSILON**2) ** ((len(actuators) - 1) / 2))
        names.append(f"{', '.join(robot.actuator_names[k] for k in actuators)} ({', '.join(robot.coordinate_names[j] for j in joints)})")
        indices.append(actuators[0])
        minimum.append(max(robot.actuators[k].min_moment_arm for k in actuators))
    if not rows:
        return ActuatorLimit("shared_drive", "moment arm (shared drive)", ca.SX(0, 1), np.zeros(0), np.zeros(0), [], ())
    expression = ca.vertcat(*rows)
    reference = ca.Function("shared_drive_arms_at", [robot.q, robot.p], [expression])(robot.moment_arm_reference_pose, robot.design_values).full().ravel()
    for row, value in enumerate(reference):
        if abs(value) < DEAD_CENTRE_TOLERANCE:
            raise SpecError(f"actuators[{indices[row]}]", f"at the initial pose the moment arms of {names[row]} are parallel (a dead centre of the group), so the side they work on is undefined", "give task.initial_pose_deg a pose where they point apart, or move their attachment points")
    positive = reference > 0
    lower = np.where(positive, minimum, -MOMENT_ARM_CAP)
    upper = np.where(positive, MOMENT_ARM_CAP, -np.array(minimum))
    return ActuatorLimit("shared_drive", "moment arm (shared drive)", expression, lower, upper, names, tuple(indices))


def _closing_side(robot: Robot, arms_at: ca.Function, reference: np.ndarray, indices: list[int]) -> np.ndarray:
    """Moment arms where a four-bar cannot close at the reference pose: read at the nearest pose
    (turning only its driven joint, over the joint's range) where it closes. With none, the servo
    side takes the sign its branch gives it and the joint side +1: the inverse kinematics then
    reports that the linkage cannot close."""
    reference = reference.copy()
    pose = robot.moment_arm_reference_pose
    for row in np.flatnonzero(~np.isfinite(reference)):
        actuator = robot.actuators[indices[row]]
        j = actuator.joint_index
        angles = np.linspace(robot.joint_lower[j], robot.joint_upper[j], 361)
        angles = angles[np.argsort(np.abs(angles - pose[j]))]  # nearest first
        for angle in angles:
            q = pose.copy()
            q[j] = angle
            value = float(arms_at(q, robot.design_values).full().ravel()[row])
            if np.isfinite(value) and abs(value) >= DEAD_CENTRE_TOLERANCE:
                reference[row] = value
                break
        else:
            servo_side = row == 0 or indices[row - 1] != indices[row]
            branch = robot.spec.actuators[indices[row]].branch
            reference[row] = -branch if servo_side else 1.0
    return reference


def actuator_rate_limits(robot: Robot) -> list[RateLimit]:
    """Speed limits of the actuators that have one; a set is listed only if it has rows:

    - "actuator_speed": dl/dt = (dl/dq) qd (m/s) of every linear actuator, and the joint speed of
      every prismatic joint's motor, with a max_speed, within [-max_speed, max_speed];
    - "servo_speed": the servo's speed (rad/s) of every rotary actuator (its joint's qd) and
      four-bar (the crank's, (d servo angle/dq) qd) with a no_load_speed, within
      [-no_load_speed, no_load_speed]. The torque-speed line itself couples this speed with
      the actuator's force variable: |tau| <= stall_torque (1 - |speed| / no_load_speed)."""
    limits = []
    linear = [k for k, a in enumerate(robot.actuators) if a.exerts_force and np.isfinite(robot.max_speed[k])]
    if linear:
        jacobian = robot.actuator_length_jacobian
        # A prismatic joint's motor moves at its joint's speed; a linear actuator at dl/dt.
        rows = [robot.qd[robot.actuators[k].joint_index] if robot.actuators[k].kind == "prismatic" else jacobian[robot.linear_actuator_indices.index(k), :] @ robot.qd for k in linear]
        speed = robot.max_speed[linear]
        limits.append(RateLimit("actuator_speed", "speed", ca.vertcat(*rows), -speed, speed, [robot.actuator_names[k] for k in linear], tuple(linear)))
    servos = [k for k, a in enumerate(robot.actuators) if a.kind in ("rotary", "fourbar") and np.isfinite(robot.no_load_speed[k])]
    if servos:
        servo_jacobian = ca.jacobian(robot.servo_angle_expression, robot.q) if robot.fourbar_indices else None
        rows = []
        for k in servos:
            if robot.actuators[k].kind == "rotary":
                rows.append(robot.qd[robot.actuators[k].joint_index])
            else:
                rows.append(servo_jacobian[robot.fourbar_indices.index(k), :] @ robot.qd)
        speed = robot.no_load_speed[servos]
        limits.append(RateLimit("servo_speed", "speed", ca.vertcat(*rows), -speed, speed, [robot.actuator_names[k] for k in servos], tuple(servos)))
    return limits


def _array(values) -> np.ndarray:
    return np.array(list(values), dtype=float)
