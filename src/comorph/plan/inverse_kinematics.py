"""Initial joint positions: inverse kinematics at every frame, within joint and stroke limits."""

from __future__ import annotations

import casadi as ca
import numpy as np

from comorph.errors import TaskError
from comorph.model.actuator_limits import actuator_limits
from comorph.model.robot import Robot
from comorph.plan.motion_plan import MotionPlan

# Start the motion strictly inside the stroke and joint ranges, so the first edit step has room.
LIMIT_MARGIN = 1e-4


def target_vector(robot: Robot, plan: MotionPlan) -> np.ndarray:
    """(frames, 3 * n_end_effectors) targets in the order of robot.end_effector_names."""
    columns = []
    for name in robot.end_effector_names:
        columns.append(plan.targets[name] if name in plan.targets else None)
    if any(c is None for c in columns):
        missing = [n for n, c in zip(robot.end_effector_names, columns) if c is None]
        raise TaskError(f"task.targets: no target for end effector '{missing[0]}'; add one position per frame")
    targets = np.hstack(columns) if columns else np.zeros((plan.frames, 0))
    return targets


def check_fixed_rows(robot: Robot, plan: MotionPlan, design: np.ndarray) -> None:
    """Targets along directions the robot cannot move (a planar arm's normal) must already hold."""
    targets = target_vector(robot, plan)
    fixed = np.setdiff1d(np.arange(targets.shape[1]), robot.movable_end_effector_rows)
    if fixed.size == 0:
        return
    reached = robot.end_effector_positions(np.zeros(robot.nq), design).full().ravel()[fixed]
    for row in fixed:
        miss = np.abs(targets[:, row] - reached[list(fixed).index(row)])
        if miss.max() > 1e-9:
            name = robot.end_effector_names[row // 3]
            axis = "xyz"[row % 3]
            value = reached[list(fixed).index(row)]
            raise TaskError(f"task.targets.{name}: the robot cannot move this point along {axis}; set every {axis} to {value:.6g}")


def _worst_limit(robot: Robot, q: np.ndarray, values: np.ndarray, lower: np.ndarray, upper: np.ndarray, names: list[str]) -> str:
    """The limit an IK pose that reaches its target violates most, in words."""
    candidates = [(robot.joint_lower[j] - q[j], f"{robot.coordinate_names[j]} lower limit") for j in range(robot.nq)]
    candidates += [(q[j] - robot.joint_upper[j], f"{robot.coordinate_names[j]} upper limit") for j in range(robot.nq)]
    candidates += [(lower[k] - values[k], f"{names[k]} lower limit") for k in range(len(names))]
    candidates += [(values[k] - upper[k], f"{names[k]} upper limit") for k in range(len(names))]
    amount, name = max(candidates, key=lambda c: c[0] if np.isfinite(c[0]) else np.inf)
    return f"the {name} (by {amount:.3g})"


def inverse_kinematics(robot: Robot, plan: MotionPlan, design: np.ndarray) -> np.ndarray:
    """Joint positions (frames, nq) reaching every target, each frame closest to the previous one
    (or to the plan's joint path, when its generator made one)."""
    q = ca.SX.sym("q", robot.nq)
    target = ca.SX.sym("target", 3 * len(robot.end_effector_names))
    reference = ca.SX.sym("reference", robot.nq)
    p = ca.SX.sym("p", robot.np)
    rows = robot.movable_end_effector_rows
    tracking = (robot.end_effector_positions(q, p) - target)[rows.tolist()]
    listed = actuator_limits(robot, include_moment_arms=plan.transcription == "hermite")  # the limits the problem bounds at every frame
    limits = ca.Function("actuator_limits", [robot.q, robot.p], [ca.vertcat(*[l.expression for l in listed])])(q, p)
    limit_lower, limit_upper = np.concatenate([l.lower for l in listed]), np.concatenate([l.upper for l in listed])
    limit_names = [f"{name} {l.quantity}" for l in listed for name in l.element_names]
    nlp = {"x": q, "p": ca.vertcat(target, reference, p), "f": ca.sumsqr(q - reference), "g": ca.vertcat(tracking, limits)}
    # show_eval_warnings off: a linkage that cannot close at a trial pose gives NaN there, which
    # IPOPT handles by backtracking; the warning would only clutter the one-line error output.
    options = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-12, "ipopt.max_iter": 300, "show_eval_warnings": False}
    solver = ca.nlpsol("inverse_kinematics", "ipopt", nlp, options)
    limits_of = ca.Function("limits", [q, p], [limits])
    lower_g = np.concatenate([np.zeros(tracking.numel()), limit_lower + LIMIT_MARGIN])
    upper_g = np.concatenate([np.zeros(tracking.numel()), limit_upper - LIMIT_MARGIN])
    check_fixed_rows(robot, plan, design)
    targets = target_vector(robot, plan)
    joints = np.zeros(robot.nq - robot.n_base) if plan.initial_pose is None else np.asarray(plan.initial_pose, dtype=float)
    base = np.hstack([plan.base_position, plan.base_orientation]) if robot.floating else np.zeros((plan.frames, 0))
    solution = np.empty((plan.frames, robot.nq))
    previous = np.concatenate([base[0], joints])
    for i in range(plan.frames):
        lower, upper = robot.joint_lower + LIMIT_MARGIN, robot.joint_upper - LIMIT_MARGIN
        if robot.floating:  # the planned base pose, exactly (an optimised base starts there too)
            lower[:6] = upper[:6] = base[i]
        seed = np.concatenate([base[i], previous[robot.n_base :] if plan.joint_path is None else plan.joint_path[i]])
        if plan.cyclic and i == plan.frames - 1:
            seed[robot.n_base :] = solution[0, robot.n_base :]  # the last frame repeats the first
        result = solver(x0=seed, p=np.concatenate([targets[i], seed, design]), lbx=lower, ubx=upper, lbg=lower_g, ubg=upper_g)
        q_i = result["x"].full().ravel()
        error = np.abs(robot.end_effector_positions(q_i, design).full().ravel() - targets[i]).max(initial=0.0)
        values = limits_of(q_i, design).full().ravel()
        inside = np.all(q_i >= robot.joint_lower) and np.all(q_i <= robot.joint_upper)
        inside = inside and np.all(np.isfinite(values)) and np.all(values >= limit_lower - 1e-9) and np.all(values <= limit_upper + 1e-9)
        if not inside or error > 1e-8:
            blocking = "" if error > 1e-8 else f"; {_worst_limit(robot, q_i, values, limit_lower, limit_upper, limit_names)} blocks it"
            raise TaskError(
                f"task.targets: frame {i} is unreachable within the joint, stroke and linkage limits "
                f"(closest miss {error:.3g} m{blocking}); move the target closer or change the design"
            )
        solution[i] = q_i
        previous = q_i
    return solution
