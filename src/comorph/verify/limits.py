"""Every limit of the robot and its plan, checked on the dense samples of a motion (between frames too).

Each check gives the largest excess of any of its quantities past a bound over the samples, with
the tolerance allowed there: 1 mm for lengths, 1 mrad for angles, 1 % of the bound for forces and
speeds (VerifyOptions). An excess is ranked by excess / tolerance, so different units compare.

- `joint_limits`: q within robot.joint_lower / joint_upper (a floating base's pitch bound too);
- `joint_speed`, `joint_acceleration`: |qd|, |qdd| within robot.joint_velocity_limit /
  joint_acceleration_limit where the model has them (inf: no limit);
- the actuator-side limits of model/actuator_limits (`actuator_stroke`, `servo_range`,
  `fourbar_toggle_margin`, the last as the angle alpha away from the toggle), and the rate limits of
  `actuator_rate_limits` where the model has them;
- `actuator_speed`, `servo_speed`: linear actuators' rates (m/s) and servos' (rad/s), as the model's `actuator_rate_limits`;
  `torque_speed`: a servo's |force| under its torque-speed line, stall_torque (1 - |w| / no_load_speed)
  when it drives (force and speed of one sign), stall_torque when it brakes;
- contacts (forces as `problem.forces_at` interpolates them, world z the ground's normal):
  `friction_cone` |f_t| <= mu f_n (the Coulomb cone; the optimiser's pyramid is its linearisation),
  `unilateral_contact` f_n >= 0; feet from the robot's end-effector positions against the ground of
  the MJCF export (the mean planned stance height): on an interval between two nodes where a foot is
  loaded at both ends (a stance stretch) it stays on the ground (`stance_foot_height`) and where it
  is (`stance_foot_slip`, horizontal distance from the stretch's start); elsewhere a foot still
  carrying a force (above 1 % of the largest normal force of the motion: lifting off or touching
  down) must touch the ground (`loaded_foot_off_ground`); and no foot goes into it (`foot_clearance`).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from comorph.export.mjcf_export import contacts_of
from comorph.model import actuator_limits as actuator_limits_module
from comorph.model.actuator_limits import actuator_limits
from comorph.problem.problem import CoDesignProblem
from comorph.replay.dense_dynamics import DenseDynamics

TOGGLE_SET = "fourbar_toggle_margin"
ACTUATOR_LIMIT_UNITS = {"actuator_stroke": "m", "servo_range": "rad", TOGGLE_SET: "rad"}


@dataclass(frozen=True)
class Tolerances:
    length: float  # m
    angle: float  # rad
    relative: float  # share of a force or speed bound


@dataclass(frozen=True)
class LimitCheck:
    """One limit over the samples: its worst excess past a bound (negative: the smallest margin)."""

    name: str  # the limit, e.g. "joint_limits"
    unit: str  # of amount and tolerance
    elements: int  # bounded quantities checked
    amount: float  # largest excess past a bound, at `time` (inf: undefined there, a four-bar that cannot close)
    tolerance: float  # the excess allowed there
    element: str  # which bound, e.g. "j_elbow at its upper bound"
    time: float  # s

    @property
    def violated(self) -> bool:
        return bool(self.amount > self.tolerance)

    @property
    def ratio(self) -> float:
        """amount / tolerance: how the worst violations of different limits are ranked."""
        return float(self.amount / self.tolerance)

    def as_dict(self) -> dict:
        return {"name": self.name, "element": self.element, "amount": _finite(self.amount), "tolerance": self.tolerance, "unit": self.unit, "time": self.time, "elements": self.elements, "violated": self.violated}


def _finite(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


def worst(name: str, unit: str, times: np.ndarray, excess: np.ndarray, tolerance, labels: list[str]) -> LimitCheck | None:
    """The sample and quantity of `excess` (T, k) furthest past its `tolerance` (broadcast to it); None without quantities."""
    excess = np.where(np.isnan(excess), np.inf, np.asarray(excess, dtype=float))
    if excess.size == 0 or np.all(excess == -np.inf):  # nothing bounded, or never on the samples
        return None
    tolerance = np.broadcast_to(np.asarray(tolerance, dtype=float), excess.shape)
    ratio = excess / tolerance
    n, k = np.unravel_index(np.argmax(ratio), ratio.shape)
    return LimitCheck(name, unit, excess.shape[1], float(excess[n, k]), float(tolerance[n, k]), labels[k], float(times[n]))


def two_sided(name: str, unit: str, times: np.ndarray, values: np.ndarray, lower, upper, names: list[str], tolerance) -> LimitCheck | None:
    """lower <= values (T, k) <= upper, infinite bounds skipped; `tolerance` a number or a function of the bound."""
    lower, upper = np.broadcast_to(lower, values.shape[1:]), np.broadcast_to(upper, values.shape[1:])
    columns, margins, labels = [], [], []
    for side, bound, sign in (("lower", lower, -1.0), ("upper", upper, 1.0)):
        for k in np.flatnonzero(np.isfinite(bound)):
            columns.append(sign * (values[:, k] - bound[k]))
            margins.append(tolerance(bound[k]) if callable(tolerance) else tolerance)
            labels.append(f"{names[k]} at its {side} bound")
    if not columns:
        return None
    return worst(name, unit, times, np.column_stack(columns), np.array(margins), labels)


def model_limit(robot, attribute: str, size: int) -> np.ndarray:
    """A limit the model may have (`robot.<attribute>`, inf where none; all inf when the model has none)."""
    value = getattr(robot, attribute, None)
    return np.full(size, np.inf) if value is None else np.abs(np.broadcast_to(np.asarray(value, dtype=float), (size,)))


def check_limits(problem: CoDesignProblem, x: np.ndarray, dynamics: DenseDynamics, tolerances: Tolerances) -> list[LimitCheck]:
    """Every limit that applies to this robot and plan, on the dense samples of `dynamics`."""
    robot = problem.robot
    design = problem.layout.design(x)
    times, T = dynamics.times, len(dynamics.times)
    names = robot.coordinate_names

    def relative(bound: float) -> float:
        return tolerances.relative * abs(bound)

    checks = []
    joint_units = ["m" if is_length else "rad" for is_length in robot.coordinate_is_length]  # base x, y, z and prismatic joints: m
    for unit, coordinates in (("rad", [j for j, u in enumerate(joint_units) if u == "rad"]), ("m", [j for j, u in enumerate(joint_units) if u == "m"])):
        tolerance = tolerances.angle if unit == "rad" else tolerances.length
        checks.append(two_sided("joint_limits", unit, times, dynamics.q[:, coordinates], robot.joint_lower[coordinates], robot.joint_upper[coordinates], [names[j] for j in coordinates], tolerance))
    for name, attribute, values, unit in (("joint_speed", "joint_velocity_limit", dynamics.qd, "rad/s"), ("joint_acceleration", "joint_acceleration_limit", dynamics.qdd, "rad/s^2")):
        limit = model_limit(robot, attribute, robot.nq)
        checks.append(two_sided(name, unit, times, values, -limit, limit, names, relative))

    for limit in actuator_limits(robot):
        values = ca.Function(limit.set_name, [robot.q, robot.p], [limit.expression]).map(T)(dynamics.q.T, design).full().T
        unit = ACTUATOR_LIMIT_UNITS.get(limit.set_name, "")
        tolerance = tolerances.angle if unit == "rad" else tolerances.length
        if limit.set_name == TOGGLE_SET:  # |cos(alpha)| <= cos(margin) as the angle alpha stays from the toggle
            margin = np.arccos(np.clip(limit.upper, -1.0, 1.0))
            angle = np.arccos(np.clip(np.abs(values), 0.0, 1.0))
            checks.append(two_sided(limit.set_name, unit, times, np.where(np.isfinite(values), angle, np.nan), margin, np.inf, limit.element_names, tolerance))
        else:
            checks.append(two_sided(limit.set_name, unit, times, values, limit.lower, limit.upper, limit.element_names, tolerance))
    units = {"actuator_speed": "m/s", "servo_speed": "rad/s"}  # linear actuators' rate; servos' (the crank's for a four-bar)
    for limit in actuator_limits_module.actuator_rate_limits(robot):
        function = ca.Function(limit.set_name, [robot.q, robot.qd, robot.p], [limit.expression]).map(T)
        values = function(dynamics.q.T, dynamics.qd.T, design).full().T
        checks.append(two_sided(limit.set_name, units.get(limit.set_name, ""), times, values, limit.lower, limit.upper, limit.element_names, relative))
    checks.append(torque_speed(robot, dynamics, tolerances))
    checks += contact_checks(problem, x, dynamics, tolerances)
    return [c for c in checks if c is not None]


def torque_speed(robot, dynamics: DenseDynamics, tolerances: Tolerances) -> LimitCheck | None:
    """|u| under each servo's torque-speed line where the model gives stall torque and no-load speed."""
    stall, no_load = model_limit(robot, "stall_torque", robot.na), model_limit(robot, "no_load_speed", robot.na)
    rated = np.flatnonzero(np.isfinite(stall) & np.isfinite(no_load))
    if rated.size == 0:
        return None
    force, speed = dynamics.actuator_force[:, rated], dynamics.actuator_speed[:, rated]
    driving = force * speed > 0
    allowed = np.where(driving, stall[rated] * (1.0 - np.abs(speed) / no_load[rated]), stall[rated])
    return worst("torque_speed", "N m or N", dynamics.times, np.abs(force) - allowed, tolerances.relative * stall[rated], [robot.actuator_names[k] for k in rated])


def contact_checks(problem: CoDesignProblem, x: np.ndarray, dynamics: DenseDynamics, tolerances: Tolerances) -> list[LimitCheck]:
    """Friction cones, unilateral contact, and feet on (stance) and above (swing) the ground."""
    plan, robot = problem.plan, problem.robot
    feet = plan.contact_names
    if not feet:
        return []
    times, forces = dynamics.times, dynamics.contact_force  # (T, feet, 3)
    normal, tangential = forces[..., 2], np.hypot(forces[..., 0], forces[..., 1])
    peak_normal = max(float(normal.max(initial=0.0)), 1e-12)
    mu = plan.friction_coefficient
    checks = [
        worst("friction_cone", "N", times, tangential - mu * normal, tolerances.relative * mu * np.maximum(normal, 0.0) + 1e-9 * peak_normal, feet),
        worst("unilateral_contact", "N", times, -normal, tolerances.relative * peak_normal, feet),
    ]
    ground = contacts_of(problem, x).ground_height
    positions = robot.end_effector_positions.map(len(times))(dynamics.q.T, problem.layout.design(x)).full().T.reshape(len(times), -1, 3)
    feet_positions = positions[:, [robot.end_effector_names.index(foot) for foot in feet]]  # (T, feet, 3)
    height = feet_positions[..., 2] - ground
    stance = stance_stretches(problem, x, times)  # (T, feet)
    slip = np.zeros_like(height)
    for c in range(len(feet)):
        start = 0
        for n in range(len(times)):
            if stance[n, c] and (n == 0 or not stance[n - 1, c]):
                start = n
            if stance[n, c]:
                slip[n, c] = np.linalg.norm(feet_positions[n, c, :2] - feet_positions[start, c, :2])
    loaded_elsewhere = ~stance & (normal > tolerances.relative * peak_normal)
    never = -np.inf
    checks += [
        worst("stance_foot_height", "m", times, np.where(stance, np.abs(height), never), tolerances.length, feet),
        worst("stance_foot_slip", "m", times, np.where(stance, slip, never), tolerances.length, feet),
        worst("loaded_foot_off_ground", "m", times, np.where(loaded_elsewhere, height, never), tolerances.length, feet),
        worst("foot_clearance", "m", times, -height, tolerances.length, feet),
    ]
    return checks


def stance_stretches(problem: CoDesignProblem, x: np.ndarray, times: np.ndarray) -> np.ndarray:
    """(T, feet) bools: the sample lies on an interval between force nodes where the foot is loaded at both ends."""
    nodes = problem.node_times
    _, node_forces = problem.forces_at(x, nodes)
    loaded = node_forces[..., 2] > 0.0  # (nodes, feet)
    interval = np.clip(np.searchsorted(nodes, times, side="right") - 1, 0, len(nodes) - 2)
    return loaded[interval] & loaded[interval + 1]
