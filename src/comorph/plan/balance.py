"""Balance a gait: move the planned base horizontally, as little and as smoothly as it can, so the
whole robot's centre of mass stays a margin inside the support polygon at every frame.

This is the paper's "IK ... while restricting its COM position in the corresponding support
polygon" (section 5.5), solved as one nonlinear program over the whole plan (IPOPT): the
unknowns are the joint positions and a horizontal base offset per frame; every end effector
reaches its target, the joints stay a little inside their limits and every joint 1 cm above the
ground, and the robot's centre of mass (from its mass properties) is at least `margin` inside
every edge of the convex hull of the stance feet. The objective prefers small joint changes between frames, small offsets and small
changes of offset. The offsets go into the plan's base trajectory and the joint solution into
its joint path, which the inverse kinematics then reproduces, so the initial motion of the
problem is this balanced one. The base height and orientation stay as planned.
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
from scipy.spatial import ConvexHull, QhullError

from comorph.errors import TaskError
from comorph.model.actuator_limits import actuator_limits
from comorph.model.robot import Robot
from comorph.plan.inverse_kinematics import LIMIT_MARGIN, target_vector
from comorph.plan.motion_plan import MotionPlan

OFFSET_WEIGHT = 100.0  # per m^2, against joint changes in rad^2: 1 cm of offset costs as much as 0.1 rad
SEED_WEIGHT = 0.01  # pulls the first frame toward the spec's initial pose (which branch of the IK)
GROUND_CLEARANCE = 0.01  # m: every joint stays this far above the ground (z = 0)
JOINT_MARGIN = 0.01  # rad: the balanced motion keeps this far inside the joint limits, so the
# first edit steps have room (a plan scale starting on its bound must grow at once)


def support_halfplanes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(normals (m, 2), offsets (m,)) of the convex hull of ground points (k, 2): a point c is
    inside by at least d when normals @ c - offsets >= d on every row."""
    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError):
        raise ValueError("fewer than three feet that are not on one line") from None
    vertices = points[hull.vertices]  # counter-clockwise
    edges = np.roll(vertices, -1, axis=0) - vertices
    normals = np.column_stack([-edges[:, 1], edges[:, 0]]) / np.linalg.norm(edges, axis=1)[:, None]
    return normals, np.einsum("ij,ij->i", normals, vertices)


def stance_points(plan: MotionPlan, frame: int) -> np.ndarray:
    """Ground positions (k, 2) of the feet that support the robot at a frame (unscaled plan). In
    the frame transcription, the feet in stance at the frame. On the Hermite curve, only the feet
    in stance over both intervals next to it: a foot lifts off (or touches down) at the frame
    itself, and the collocation points just after (before) it must be balanced without that foot."""
    support = plan.stance() if plan.transcription != "hermite" else plan.continuous_support()
    return np.array([plan.targets[name][frame, :2] for c, name in enumerate(plan.contact_names) if support[frame, c]])


def centre_of_mass_margin(robot: Robot, plan: MotionPlan, q: np.ndarray, design: np.ndarray) -> np.ndarray:
    """Per frame, how far the robot's centre of mass is inside its support polygon (m; < 0 outside)."""
    margins = np.empty(plan.frames)
    for i in range(plan.frames):
        normals, offsets = support_halfplanes(stance_points(plan, i))
        com = robot.centre_of_mass(q[i], design).full().ravel()[:2]
        margins[i] = np.min(normals @ com - offsets)
    return margins


def zero_moment_points(com: ca.SX, plan: MotionPlan, gravity: float) -> ca.SX:
    """(2, N) the point the support polygon must hold at each frame when the body accelerates: the
    zero-moment point of the centre of mass, c_xy - (c_z / g) c''_xy, with c'' the central second
    difference over the frames (a point-mass model; the continuous curve then sees accelerations
    close to these). A cyclic plan wraps around its cycle (the last frame is the first one a
    cycle's travel later); the end frames of an open plan use the centre of mass itself."""
    N = com.shape[1]
    h = plan.dt
    travel = com[:, N - 1] - com[:, 0]
    points = []
    for i in range(N):
        if 0 < i < N - 1:
            before, after = com[:, i - 1], com[:, i + 1]
        elif plan.cyclic and N > 2:
            before = com[:, N - 2] - travel if i == 0 else com[:, N - 2]
            after = com[:, 1] if i == 0 else com[:, 1] + travel
        else:
            points.append(com[:2, i])
            continue
        acceleration = (after - 2 * com[:, i] + before) / h**2
        points.append(com[:2, i] - com[2, i] / gravity * acceleration[:2])
    return ca.horzcat(*points)


def balance_plan(robot: Robot, plan: MotionPlan, design: np.ndarray, margin: float, last_offset_map: np.ndarray | None = None) -> MotionPlan:
    """The plan with its base shifted horizontally and a joint path, so the centre of mass stays
    `margin` inside the support polygon. `last_offset_map` (2 x 2) ties the last frame's offset to
    the first's (identity for a cyclic gait, a mirror for the roll); a cyclic plan also repeats
    its first joint positions at its last frame."""
    if not robot.floating or plan.base_position is None:
        raise TaskError("task.gait.com_margin: only a floating-base robot with a planned base can be balanced; remove com_margin")
    N, n_joints = plan.frames, robot.nq - robot.n_base
    joints, offsets = ca.SX.sym("joints", n_joints, N), ca.SX.sym("offsets", 2, N)
    base = np.hstack([plan.base_position, plan.base_orientation]).T  # (6, N)
    q = ca.vertcat(ca.DM(base[:2]) + offsets, ca.DM(base[2:]), joints)
    rows = robot.movable_end_effector_rows.tolist()
    targets = target_vector(robot, plan)[:, rows].T
    constraints = [ca.vec(robot.end_effector_positions.map(N)(q, design)[rows, :] - targets)]
    lower, upper = [np.zeros(targets.size)], [np.zeros(targets.size)]
    com = robot.centre_of_mass.map(N)(q, design)
    supported = zero_moment_points(com, plan, float(np.linalg.norm(robot.spec.gravity))) if plan.transcription == "hermite" else com[:2, :]
    for i in range(N):
        try:
            normals, edge_offsets = support_halfplanes(stance_points(plan, i))
        except ValueError as error:
            hint = "; on the continuous curve a frame where one foot lands and the next lifts has only the feet down on both sides: give the gait four_foot_support (e.g. 0.25)" if plan.transcription == "hermite" else ""
            raise TaskError(f"task.gait.com_margin: frame {i} has {error} on the ground, so no support polygon{hint}; remove com_margin or change the gait") from None
        constraints.append(ca.DM(normals) @ supported[:, i])
        lower.append(edge_offsets + margin)
        upper.append(np.full(len(edge_offsets), np.inf))
    # No joint below the ground: the problem has no such constraint, so the initial motion must not start there.
    heights = ca.vertcat(*[robot.point_in_world(name, "start", (0.0, 0.0, 0.0))[2] for name in robot.link_names])
    constraints.append(ca.vec(ca.Function("heights", [robot.q, robot.p], [heights]).map(N)(q, design)))
    lower.append(np.full(len(robot.link_names) * N, GROUND_CLEARANCE))
    upper.append(np.full(len(robot.link_names) * N, np.inf))
    for limit in actuator_limits(robot, include_moment_arms=plan.transcription == "hermite"):  # as the IK keeps them
        if limit.lower.size:
            expression = ca.Function("limit", [robot.q, robot.p], [limit.expression]).map(N)(q, design)
            constraints.append(ca.vec(expression))
            lower.append(np.tile(limit.lower + LIMIT_MARGIN, N))
            upper.append(np.tile(limit.upper - LIMIT_MARGIN, N))
    if last_offset_map is not None:
        constraints.append(offsets[:, N - 1] - ca.DM(last_offset_map) @ offsets[:, 0])
        lower.append(np.zeros(2))
        upper.append(np.zeros(2))
    if plan.cyclic:
        constraints.append(joints[:, N - 1] - joints[:, 0])
        lower.append(np.zeros(n_joints))
        upper.append(np.zeros(n_joints))
    seed = np.zeros(n_joints) if plan.initial_pose is None else np.asarray(plan.initial_pose, dtype=float)
    objective = (
        ca.sumsqr(joints[:, 1:] - joints[:, :-1])
        + SEED_WEIGHT * ca.sumsqr(joints[:, 0] - seed)
        + OFFSET_WEIGHT * (ca.sumsqr(offsets) + ca.sumsqr(offsets[:, 1:] - offsets[:, :-1]))
    )
    variables = ca.vertcat(ca.vec(joints), ca.vec(offsets))
    lowest, highest = robot.joint_lower[robot.n_base :], robot.joint_upper[robot.n_base :]
    inside = np.minimum(JOINT_MARGIN, (highest - lowest) / 4)  # a narrow range keeps its middle
    joint_lower, joint_upper = np.tile(lowest + inside, N), np.tile(highest - inside, N)
    options = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-12, "ipopt.max_iter": 3000}
    solver = ca.nlpsol("balance", "ipopt", {"x": variables, "f": objective, "g": ca.vertcat(*constraints)}, options)
    start = np.concatenate([np.tile(np.clip(seed, lowest + inside, highest - inside), N), np.zeros(2 * N)])
    result = solver(
        x0=start, lbx=np.concatenate([joint_lower, np.full(2 * N, -np.inf)]), ubx=np.concatenate([joint_upper, np.full(2 * N, np.inf)]),
        lbg=np.concatenate(lower), ubg=np.concatenate(upper),
    )
    status = solver.stats()["return_status"]
    if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
        raise TaskError(
            f"task.gait: no motion reaches every foot target within the joint limits with the centre of mass {margin} m inside "
            f"the support polygon (IPOPT: {status}); lower com_margin, change the gait's geometry or initial_pose_deg"
        )
    solution = result["x"].full().ravel()
    joint_path = solution[: n_joints * N].reshape(N, n_joints)
    base_position = plan.base_position.copy()
    base_position[:, :2] += solution[n_joints * N :].reshape(N, 2)
    return dataclasses.replace(plan, base_position=base_position, joint_path=joint_path)
