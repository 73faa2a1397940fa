"""The co-design problem: variables, equality residuals and inequalities, with sparse Jacobians."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import casadi as ca
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from comorph.model.actuator_limits import actuator_limits, actuator_rate_limits
from comorph.model.robot import Robot
from comorph.plan.inverse_kinematics import inverse_kinematics
from comorph.plan.motion_plan import MotionPlan
from comorph.plan.trajectory import MAX_POINTS_PER_INTERVAL, QuinticTrajectory, bernstein_weights
from comorph.problem.banded_kkt import compress_knot_rows, factorize_kkt, kkt_order, variable_stages
from comorph.problem.between_forces import ForcesBetweenPoints
from comorph.problem.contact_sets import StanceBetweenPoints, StanceContact, SwingClearance, foot_approach, has_contact_changes
from comorph.problem.forces import solve_forces
from comorph.problem.inequalities import (
    ActuatorForceLimits,
    ActuatorLimitBounds,
    DesignBounds,
    FrictionPyramid,
    JointLimits,
    LinearNodeBounds,
    NodeFunctionBounds,
    PlanScaleBounds,
    torque_speed_expression,
)
from comorph.problem.residuals import BaseTracking, CyclicDerivatives, CyclicMotion, EndEffectorTracking, EquationOfMotion
from comorph.problem.sets import ConstraintSet
from comorph.problem.transcription import motion_layout, plan_transcription

MAX_BETWEEN_FRAME_ITERATIONS = 20
CHECK_REFINEMENT = 3  # check points per node spacing for the actuators' geometric limits (Hermite)
FORCE_BOUND_MARGIN = 1e-9  # N or N m inside a rating, for the force solve (its QP tolerance is 1e-11)
BETWEEN_FRAME_TOLERANCE = 1e-9  # m: stance feet between frames (squared over all rows, far below the error threshold)


class Peak(NamedTuple):
    """The largest actuator force of a motion: its value (N or N m), node and actuator index. A peak
    between nodes (Hermite check points) is `offset` s after node `frame`, row `between` of
    `forces_between_points`."""

    force: float
    frame: int
    actuator: int
    offset: float = 0.0
    between: int = -1


@dataclass(frozen=True)
class StackedSets:
    """Several constraint sets stacked row-wise, with one global Jacobian pattern."""

    sets: tuple[ConstraintSet, ...]
    size: int

    @property
    def rows(self) -> int:
        return sum(s.rows for s in self.sets)

    @property
    def offsets(self) -> dict[str, slice]:
        out, start = {}, 0
        for s in self.sets:
            out[s.name] = slice(start, start + s.rows)
            start += s.rows
        return out

    @property
    def fixed_rows(self) -> np.ndarray:
        """Rows (inequalities) that bound a variable whose lower and upper bounds coincide."""
        parts = [np.zeros(s.rows, dtype=bool) if s.fixed_rows is None else s.fixed_rows for s in self.sets]
        return np.concatenate(parts) if parts else np.zeros(0, dtype=bool)

    def calc(self, x: np.ndarray) -> np.ndarray:
        return np.concatenate([s.calc(x) for s in self.sets]) if self.sets else np.zeros(0)

    def calc_diff(self, x: np.ndarray) -> tuple[np.ndarray, sp.csc_matrix]:
        values, rows, cols, entries, start = [], [], [], [], 0
        for s in self.sets:
            value, entry = s.calc_diff(x)
            values.append(value)
            rows.append(s.pattern[0] + start)
            cols.append(s.pattern[1])
            entries.append(entry)
            start += s.rows
        if not self.sets:
            return np.zeros(0), sp.csc_matrix((0, self.size))
        jacobian = sp.csc_matrix((np.concatenate(entries), (np.concatenate(rows), np.concatenate(cols))), shape=(start, self.size))
        return np.concatenate(values), jacobian


class ProblemEvaluation:
    """What solvers and reports read from a problem: errors, violations and peaks at a point x.
    Needs `robot`, `layout` (with tau_index over every frame), `equalities` and `inequalities`."""

    robot: Robot
    equalities: StackedSets
    inequalities: StackedSets

    def constraint_error(self, x: np.ndarray) -> float:
        """E = sum of squared equality residuals (paper eq. 24, with w = |r|^2); inf if undefined
        (for example a four-bar that cannot close)."""
        error = float(np.sum(self.equalities.calc(x) ** 2))
        return error if np.isfinite(error) else float("inf")

    def inequality_violation(self, x: np.ndarray) -> float:
        """Largest violation of any inequality (0 when all hold; inf if one is undefined)."""
        g = self.inequalities.calc(x)
        if not np.all(np.isfinite(g)):
            return float("inf")
        return float(max(0.0, -g.min(initial=0.0)))

    def inequality_label(self, constraint_set: ConstraintSet, row: int) -> str:
        return constraint_set.labels[row]

    def tightest_inequality(self, x: np.ndarray) -> str:
        """The inequality closest to (or furthest past) its bound, in words, for messages; a
        variable held by equal bounds (always on them) only if it is past them."""
        g = self.inequalities.calc(x)
        if g.size == 0:
            return "no inequality"
        g = np.where(np.isfinite(g), g, -np.inf)
        g = np.where(self.inequalities.fixed_rows & (g >= 0.0), np.inf, g)
        if np.all(g == np.inf):
            return "no inequality but bounds that hold a variable fixed"
        row = int(np.argmin(g))
        margin = "undefined (the linkage cannot close)" if not np.isfinite(g[row]) else f"{g[row]:.3g}"
        return f"{self.inequality_row_label(row)} (margin {margin})"

    def inequality_row_label(self, row: int) -> str:
        """Row `row` of the stacked inequalities, in words ("fb_thigh at its upper bound")."""
        for s in self.inequalities.sets:
            if row < s.rows:
                return self.inequality_label(s, row)
            row -= s.rows
        raise AssertionError("row outside the stacked inequality sets")

    def peak_actuator_force(self, x: np.ndarray) -> float:
        """The peak |tau| over the whole motion (N or N m, by the actuator); `peak` says where."""
        return self.peak(x).force

    def peak(self, x: np.ndarray) -> Peak:
        """The peak |actuator force| over the whole motion (nodes of all tasks, in order, and the
        check points between them), where it is and which actuator gives it."""
        tau = np.abs(self.layout.tau(x))
        frame, actuator = np.unravel_index(np.argmax(tau), tau.shape)
        peak = Peak(float(tau[frame, actuator]), int(frame), int(actuator))
        between = np.abs(self.forces_between_points(x))
        if between.size and between.max() > peak.force:
            row, actuator = np.unravel_index(np.argmax(between), between.shape)
            node, offset = self._between_place(int(row))
            return Peak(float(between[row, actuator]), node, int(actuator), offset, int(row))
        return peak

    def peak_gradient(self, x: np.ndarray, peak: Peak) -> np.ndarray:
        """d|F|/dx of the peak force F (dense over x): its own variable's sign at a node; between
        nodes, the signed row of `forces_between_points_jacobian`."""
        gradient = np.zeros(self.layout.size)
        if peak.between < 0:
            index = self.layout.tau_index[peak.frame, peak.actuator]
            gradient[index] = np.sign(x[index])
            return gradient
        values, jacobian = self.forces_between_points_jacobian(x)
        row = jacobian.getrow(peak.between * self.robot.na + peak.actuator).toarray().ravel()
        return np.sign(values[peak.between, peak.actuator]) * row

    def peak_time(self, peak: Peak) -> float:
        """When the peak is, in its task's time (s)."""
        task, node = self.task_frame(peak.frame) if hasattr(self, "task_frame") else ("task", peak.frame)
        return float(self.task_problems[task].node_times[node] + peak.offset)

    # ---- actuator forces between the force nodes (problem/between_forces.py) --------------

    def between_force_sets(self) -> list[tuple[object, int]]:
        """(ForcesBetweenPoints, the task's first node in the combined numbering) per task that has them."""
        sets, first = [], 0
        for task in self.task_problems.values():
            if task.between_forces is not None:
                sets.append((task.between_forces, first))
            first += task.layout.nodes
        return sets

    def _between_place(self, row: int) -> tuple[int, float]:
        """(node before, seconds after it) of row `row` of `forces_between_points`."""
        for between, first in self.between_force_sets():
            if row < between.count:
                return first + int(between.node_before[row]), float(between.times[row] - between.node_times[between.node_before[row]])
            row -= between.count
        raise IndexError("row outside the forces between points")

    def forces_between_points(self, x: np.ndarray) -> np.ndarray:
        """(points, na) the actuator forces the motion needs at the check points between nodes, all tasks."""
        parts = [between.values(x) for between, _ in self.between_force_sets()]
        return np.vstack(parts) if parts else np.zeros((0, self.robot.na))

    def forces_between_points_jacobian(self, x: np.ndarray) -> tuple[np.ndarray, sp.csr_matrix]:
        """(those forces (points, na), their Jacobian (points * na, size), rows point by point)."""
        parts = [between.jacobian(x) for between, _ in self.between_force_sets()]
        if not parts:
            return np.zeros((0, self.robot.na)), sp.csr_matrix((0, self.layout.size))
        return np.vstack([v for v, _ in parts]), sp.vstack([j for _, j in parts], format="csr")

    def peak_per_group(self, x: np.ndarray) -> dict[str, float]:
        """Peak |tau| of each actuator group of the spec (for example front and rear legs)."""
        peaks = self.peak_per_actuator(x)
        return {group: max(peaks[name] for name in members) for group, members in self.robot.spec.actuator_groups.items()}

    def peak_per_actuator(self, x: np.ndarray) -> dict[str, float]:
        tau = np.abs(np.vstack([self.layout.tau(x), self.forces_between_points(x)]))
        return {name: float(tau[:, k].max()) for k, name in enumerate(self.robot.actuator_names)}

    def design_dict(self, x: np.ndarray) -> dict[str, float]:
        return {name: float(v) for name, v in zip(self.robot.parameter_names, self.layout.design(x))}

    @cached_property
    def measures(self):
        """The objectives a run can lower or bound (peak, rms, work, mass) with their gradients
        (problem/objectives.py); built on first use."""
        from comorph.problem.objectives import Measures  # it reads this module's problems

        return Measures(self)

    def objective_values(self, x: np.ndarray) -> dict[str, float]:
        """{"peak", "rms", "work", "mass"} at x, SI units (N or N m, N or N m, J, kg)."""
        return self.measures.values(x)


class CoDesignProblem(ProblemEvaluation):
    """Design and motion of one robot performing one plan (paper section 4.2).

    Immutable: solvers read it and return new points x; nothing here changes after set-up.
    `motion_start` and `total_size` place its motion block inside a larger x (multi-task).
    """

    def __init__(self, robot: Robot, plan: MotionPlan, motion_start: int | None = None, total_size: int | None = None):
        self.robot = robot
        self.plan = plan
        _check_contacts(robot, plan)
        self.transcription = plan_transcription(plan)
        self._servo_speeds = None  # (servo speed set, [(row, actuator)]) of servos with a torque-speed line
        self.layout = motion_layout(robot, plan, motion_start, total_size)
        self.stencil = self.transcription.stencil(self.layout.q_index, self.layout.v_index, self.layout.a_index)
        labels = [self.transcription.node_label(n) for n in range(self.layout.nodes)]
        self.equation_of_motion = EquationOfMotion(robot, plan, self.layout, self.stencil)
        self.tracking = EndEffectorTracking(robot, plan, self.layout)
        # Strokes first (always there, maybe empty; `stroke.values` gives the lengths), then four-bar limits.
        # The Hermite curve also keeps every actuator away from a dead centre (least moment arms).
        limits = actuator_limits(robot, include_moment_arms=self.layout.derivative_knots)
        # Strokes at the nodes: the records' actuator lengths (and the limit itself for frames).
        self.stroke = ActuatorLimitBounds(robot, self.layout, self.stencil, labels, limits[0])
        # Limits of the actuators' geometry (strokes, moment arms, four-bar margins, actuator speeds)
        # are not linear in the knots, so no hull bounds them between points: they hold at the
        # check points, CHECK_REFINEMENT times as dense as the nodes (a smooth function's excess
        # between points falls with the square of their spacing).
        self.check_stencil, check_labels = self.stencil, labels
        self.check_refinement = 1  # check points per node spacing
        check = self.transcription
        if self.layout.derivative_knots:
            # (fewer where the nodes are already nearly as dense as a curve's points may be)
            factor = max(1, min(CHECK_REFINEMENT, (MAX_POINTS_PER_INTERVAL + 1) // (self.transcription.points_per_interval + 1)))
            check = self.transcription.refined(factor)
            self.check_refinement = factor
            self.check_stencil = check.stencil(self.layout.q_index, self.layout.v_index, self.layout.a_index)
            check_labels = [check.node_label(n) for n in range(check.nodes)]
            checked_limits = [ActuatorLimitBounds(robot, self.layout, self.check_stencil, check_labels, limit) for limit in limits]
        else:
            checked_limits = [self.stroke, *(ActuatorLimitBounds(robot, self.layout, self.stencil, labels, limit) for limit in limits[1:])]
        self._check_labels = check_labels
        # The actuator forces between the nodes, where the check points are denser than them.
        self.between_forces = ForcesBetweenPoints(robot, plan, self.layout, self.check_stencil, check.node_times, self.node_times) if self.check_refinement > 1 else None
        # Kinematic sets: residuals of q alone at each frame, which the retraction solves for q.
        self.kinematic_sets = [self.tracking]
        if robot.floating and not robot.spec.base.optimize_trajectory:
            self.kinematic_sets.append(BaseTracking(robot, plan, self.layout))
        # Rows of the knot velocities and accelerations alone (Hermite): stance feet held where they
        # stand between frames, a cyclic curve repeating smoothly; the retraction's second pass.
        self.between_frame_sets = []
        if self.layout.derivative_knots and self.layout.n_contacts:
            self.between_frame_sets.append(StanceContact(robot, plan, self.layout, self.stencil, self.transcription))
        if self.layout.derivative_knots and plan.cyclic:
            self.between_frame_sets.append(CyclicDerivatives(robot, plan, self.layout))
        equalities = [self.equation_of_motion, *self.kinematic_sets, *self.between_frame_sets]
        if plan.cyclic:
            equalities.append(CyclicMotion(robot, plan, self.layout))
        self.equalities = StackedSets(tuple(equalities), self.layout.size)
        if self.layout.derivative_knots:  # the joint limits on the whole curve, through its Bezier hull
            index, weights, hull_labels = self.curve_hull(0)
            joint_limits = LinearNodeBounds("joint_limits", index, weights, robot.joint_lower, robot.joint_upper, robot.coordinate_names, "position", hull_labels)
        else:
            joint_limits = JointLimits(robot, self.layout, self.stencil, labels)
        inequalities = [joint_limits, checked_limits[0], DesignBounds(robot, self.layout), *checked_limits[1:]]
        if self.layout.n_contacts:
            inequalities.append(FrictionPyramid(plan, self.layout, labels))
            if self.layout.derivative_knots:
                # Swing feet at the nodes: at the check points, the rows of a foot nearing the
                # ground are so nearly dependent that the active set walks along them for hundreds
                # of passes (the dense check still judges the curve between them).
                inequalities.append(SwingClearance(robot, plan, self.layout, self.stencil, self.transcription, plan.swing_clearance, labels, plan.swing_approach_jerk))
                if has_contact_changes(plan):
                    inequalities.append(foot_approach(robot, plan, self.layout, self.stencil, self.transcription))
                if self.check_refinement > 1:
                    inequalities.append(StanceBetweenPoints(robot, plan, self.layout, self.check_stencil, check, self.transcription.node_times, check_labels))
        if plan.has_plan_scale:
            inequalities.append(PlanScaleBounds(plan, self.layout))
        if self.layout.derivative_knots:
            inequalities += self._rate_limits(labels)
        self.inequalities = StackedSets(tuple(inequalities), self.layout.size)

    def actuator_force_bounds(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper), each (nodes, na): what each actuator may give at each node of x's motion,
        from its rating and (Hermite) its servo's torque-speed line at the node's speed; +-inf where
        unrated. The force solve keeps the forces inside them, as the inequalities do."""
        if not self.layout.derivative_knots:
            return np.full((self.layout.nodes, self.robot.na), -np.inf), np.full((self.layout.nodes, self.robot.na), np.inf)
        limit = np.broadcast_to(self.robot.effort_limit, (self.layout.nodes, self.robot.na)).copy()
        if self._servo_speeds is not None:
            speed_set, rated = self._servo_speeds
            speeds = speed_set.values(x)
            for row, k in rated:
                line = self.robot.stall_torque[k] * (1.0 - np.abs(speeds[:, row]) / self.robot.no_load_speed[k])
                limit[:, k] = np.minimum(limit[:, k], line - FORCE_BOUND_MARGIN)
        return -limit, limit

    def _rate_limits(self, labels: list[str]) -> list[ConstraintSet]:
        """The curve's speed, acceleration and actuator ratings at every node (Hermite): joint
        speed and acceleration limits, linear-actuator and servo speeds, servo torque-speed
        lines, actuator force and torque limits; each only where the spec rates it."""
        robot, layout, stencil = self.robot, self.layout, self.stencil
        sets: list[ConstraintSet] = []
        for name, derivative, limit, quantity in (
            ("joint_speed", 1, robot.joint_velocity_limit, "speed"),
            ("joint_acceleration", 2, robot.joint_acceleration_limit, "acceleration"),
        ):
            if np.isfinite(limit).any():  # on the whole curve, through its Bezier hull
                index, weights, hull_labels = self.curve_hull(derivative)
                sets.append(LinearNodeBounds(name, index, weights, -limit, limit, robot.coordinate_names, quantity, hull_labels))
        tau = ca.SX.sym("tau", robot.na)
        for limit in actuator_rate_limits(robot):
            sets.append(NodeFunctionBounds(limit.set_name, robot, layout, self.check_stencil, self._check_labels, limit.expression, tau, limit.lower, limit.upper, limit.element_names, limit.quantity, reads_forces=False))
            rated = [row for row, k in enumerate(limit.actuator_indices) if limit.set_name == "servo_speed" and np.isfinite(robot.stall_torque[k])]
            if rated:  # the speeds at the nodes, where the torque-speed line meets the forces
                at_nodes = NodeFunctionBounds(limit.set_name, robot, layout, stencil, labels, limit.expression, tau, limit.lower, limit.upper, limit.element_names, limit.quantity, reads_forces=False)
                self._servo_speeds = (at_nodes, [(row, limit.actuator_indices[row]) for row in rated])
                actuators = tuple(limit.actuator_indices[row] for row in rated)
                line = torque_speed_expression(robot, limit.expression[rated], actuators, tau)
                names = [robot.actuator_names[k] for k in actuators for _ in range(4)]
                sets.append(NodeFunctionBounds("torque_speed", robot, layout, stencil, labels, line, tau, 0.0, np.inf, names, "torque-speed margin"))
        if np.isfinite(robot.effort_limit).any():
            sets.append(ActuatorForceLimits(robot, layout, robot.effort_limit, labels))
        return sets

    def curve_hull(self, derivative: int) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """(index (rows, 6, nq), weights (rows, 6), labels): the Bezier control points of the Hermite
        curve's position (0), velocity (1) or acceleration (2), 6 - derivative per interval, as rows
        over each interval's knot variables. A joint-space bound on all of them holds on the whole
        curve (its convex hull), between collocation points too; the first and last of an interval
        are the curve at its frames."""
        frames = self.transcription.node_of_frame[:-1]  # frame k's node reads interval k's knot variables
        index = self.stencil.index[frames]
        weights = bernstein_weights(np.diff(self.plan.times), derivative)  # (intervals, points, 6)
        points = weights.shape[1]
        times = self.plan.times
        labels = [f"t = {times[k] + i / (points - 1) * (times[k + 1] - times[k]):.3f} s (curve hull)" for k in range(len(frames)) for i in range(points)]
        return np.repeat(index, points, axis=0), weights.reshape(-1, 6), labels

    @property
    def task_problems(self) -> dict[str, CoDesignProblem]:
        """The single-plan problems inside this one (retraction and forces work per plan)."""
        return {"task": self}

    # ---- the starting point ---------------------------------------------------------------

    def initial_guess(self, x: np.ndarray | None = None) -> np.ndarray:
        """x0: the spec's design, joint positions by IK at every frame, forces from the equation of
        motion (least squares; with contacts a small QP per frame inside the friction cones).
        Given x, only this plan's motion block of x is filled in."""
        design = self.robot.design_values
        x = np.zeros(self.layout.size) if x is None else x.copy()
        x[self.layout.design_index] = design
        q = inverse_kinematics(self.robot, self.plan, design)
        x[self.layout.q_index] = q
        x[self.layout.plan_scale_index] = 1.0
        if self.layout.derivative_knots:
            x = self._smooth_knot_derivatives(x, q)
        return self.with_forces(x)

    def _smooth_knot_derivatives(self, x: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Knot velocities and accelerations of a C2 cubic spline through the IK frames (stance feet
        then held in place between frames), scaled toward zero (a monotone blend between frames)
        until every limit holds between the frames too; if none does, the scale whose curve misses
        the limits least (the restoration starts from it)."""
        spline = QuinticTrajectory.from_positions(self.plan.times, q, cyclic=self.plan.cyclic)
        best, best_violation = x, np.inf
        for scale in (1.0, 0.75, 0.5, 0.25, 0.125, 0.0):
            x = x.copy()
            x[self.layout.v_index], x[self.layout.a_index] = scale * spline.v, scale * spline.a
            x = self.retract_between_frames(x)
            violation = self.inequality_violation(x)
            if violation <= 0.0:
                return x
            if violation < best_violation:
                best, best_violation = x, violation
        return best

    def retract_between_frames(self, x: np.ndarray) -> np.ndarray:
        """x with its knot velocities and accelerations changed as little as possible so the rows
        of `between_frame_sets` hold (stance feet stay put, a cyclic curve repeats), q at the frames
        and the design held: damped Gauss-Newton (Levenberg-Marquardt) with minimum-norm steps in
        the curve's own scale (a velocity change times the frame interval h, an acceleration
        change times h^2, is the position it moves), each accepted only if the residual falls.
        Such rows are often nearly dependent (three points of one stance interval), so undamped
        minimum-norm steps can be huge for a tiny residual."""
        sets = [s for s in self.between_frame_sets if s.rows]
        if not sets:
            return x
        x = x.copy()
        columns = np.concatenate([self.layout.v_index.ravel(), self.layout.a_index.ravel()])
        h = self.plan.dt
        scale = sp.diags(np.concatenate([np.full(self.layout.v_index.size, 1.0 / h), np.full(self.layout.a_index.size, 1.0 / h**2)]))

        def residual_of(point: np.ndarray) -> np.ndarray:
            return np.concatenate([s.calc(point) for s in sets])

        residual, damping = residual_of(x), 1e-12
        stages = variable_stages(self)[columns]
        for _ in range(MAX_BETWEEN_FRAME_ITERATIONS):
            if np.abs(residual).max() < BETWEEN_FRAME_TOLERANCE:
                break
            jacobian = (sp.vstack([s.jacobian(x, self.layout.size) for s in sets]).tocsc()[:, columns] @ scale).tocsc()
            size = float(np.asarray(jacobian.power(2).sum(axis=1)).max(initial=1.0))  # the normal matrix's largest diagonal entry
            jacobian, basis = compress_knot_rows(jacobian, stages)  # the same steps, fewer rows
            order = kkt_order(jacobian, stages)
            n, m = jacobian.shape[1], jacobian.shape[0]
            while damping < 1.0:
                # J' (J J' + c I)^-1 r as the upper part of [[I, J'], [J, -c I]]^-1 [0; r], in the
                # time order (the normal matrix is dense over each interval's rows).
                kkt = sp.bmat([[sp.identity(n), jacobian.T], [jacobian, -damping * size * sp.identity(m)]], format="csc")
                lu = factorize_kkt(kkt, order, spla.splu)
                step = scale @ lu.solve(np.concatenate([np.zeros(n), basis @ residual]))[:n]
                trial = x.copy()
                trial[columns] -= step
                trial_residual = residual_of(trial)
                if np.linalg.norm(trial_residual) < np.linalg.norm(residual):
                    x, residual, damping = trial, trial_residual, max(damping / 10.0, 1e-14)
                    break
                damping *= 10.0
            else:
                break  # no step lowers the residual: leave it to the error check
        return x

    def with_forces(self, x: np.ndarray) -> np.ndarray:
        """x with its actuator and contact forces re-solved from the equation of motion (paper eq. 28)."""
        tau, forces = solve_forces(self, x)
        x = x.copy()
        x[self.layout.tau_index] = tau
        x[self.layout.contact_force_columns] = forces[self.layout.stance].ravel()
        return x

    # ---- the motion in continuous time ----------------------------------------------------

    @property
    def node_times(self) -> np.ndarray:
        """Times (s) of the nodes: where actuator and contact forces are variables and where the
        equation of motion and the per-node limits hold (the frames, and with the Hermite curve the
        collocation points inside every interval)."""
        return self.transcription.node_times

    def nearest_frame(self, node: int) -> int:
        """The frame nearest a node in time (the node itself in the frame transcription)."""
        return int(np.argmin(np.abs(self.plan.times - self.node_times[node])))

    def motion_curve(self, x: np.ndarray) -> QuinticTrajectory:
        """The motion as one smooth curve q(t) over the plan: what the exports, the views, the dense
        check and the replay read. The Hermite transcription's own curve; with the frame
        transcription (velocities and accelerations finite differences of q), a C2 cubic spline
        through the frames (periodic when cyclic)."""
        layout = self.layout
        if layout.derivative_knots:
            return QuinticTrajectory(self.plan.times, layout.q(x), layout.v(x), layout.a(x))
        return QuinticTrajectory.from_positions(self.plan.times, layout.q(x), cyclic=self.plan.cyclic)

    def forces_at(self, x: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(actuator forces (T, na), contact forces (T, contacts, 3)) at times t, linear between
        nodes (a foot's force ramps to zero over the interval in which it lifts off)."""
        t = np.clip(np.asarray(t, dtype=float), self.node_times[0], self.node_times[-1])
        tau = self.layout.tau(x)
        forces = self.layout.contact_forces(x)

        def interpolate(values: np.ndarray) -> np.ndarray:  # (nodes, ...) -> (T, columns)
            return np.stack([np.interp(t.ravel(), self.node_times, column) for column in values.reshape(len(self.node_times), -1).T], axis=-1)

        tau_t = interpolate(tau).reshape(t.shape + (tau.shape[1],))
        forces_t = interpolate(forces).reshape(t.shape + forces.shape[1:]) if forces.size else np.zeros(t.shape + (0, 3))
        return tau_t, forces_t

    def peak_contact_force(self, x: np.ndarray) -> float:
        forces = self.layout.contact_forces(x)
        return float(np.linalg.norm(forces, axis=-1).max(initial=0.0))


def _check_contacts(robot: Robot, plan: MotionPlan) -> None:
    from comorph.errors import SpecError

    for name in plan.contacts:
        if name not in robot.end_effector_names:
            raise SpecError(f"task.contacts.{name}", "names an unknown end effector", f"use one of {robot.end_effector_names}")
    if robot.floating and plan.base_position is None:
        raise SpecError("task.base_position", "a floating base needs a planned base trajectory", "give base_position, a gait or a plan_file")
    if robot.floating and plan.contacts:
        grounded = plan.stance().any(axis=1)
        if not grounded.all():
            frame = int(np.flatnonzero(~grounded)[0])
            raise SpecError("task.contacts", f"no foot is on the ground at frame {frame}", "a gait without flight phases needs a stance foot at every frame")
