"""The co-design problem: variables, equality residuals and inequalities, with sparse Jacobians."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from comorph.model.robot import Robot
from comorph.plan.inverse_kinematics import inverse_kinematics
from comorph.plan.motion_plan import MotionPlan
from comorph.problem.forces import solve_forces
from comorph.problem.inequalities import ActuatorStroke, DesignBounds, FourBarToggleMargin, FrictionPyramid, JointLimits, PlanScaleBounds, ServoRange
from comorph.problem.layout import VariableLayout
from comorph.problem.residuals import BaseTracking, CyclicMotion, EndEffectorTracking, EquationOfMotion
from comorph.problem.sets import ConstraintSet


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


class CoDesignProblem:
    """Design and motion of one robot performing one plan (paper section 4.2).

    Immutable: solvers read it and return new points x; nothing here changes after set-up.
    """

    def __init__(self, robot: Robot, plan: MotionPlan):
        self.robot = robot
        self.plan = plan
        _check_contacts(robot, plan)
        self.layout = VariableLayout(robot.np, plan.frames, robot.nq, robot.na, plan.stance(), plan.has_plan_scale)
        self.equation_of_motion = EquationOfMotion(robot, plan, self.layout)
        self.tracking = EndEffectorTracking(robot, plan, self.layout)
        self.stroke = ActuatorStroke(robot, plan, self.layout)
        # Kinematic sets: residuals of q alone at each frame, which the retraction solves for q.
        self.kinematic_sets = [self.tracking]
        if robot.floating and not robot.spec.base.optimize_trajectory:
            self.kinematic_sets.append(BaseTracking(robot, plan, self.layout))
        equalities = [self.equation_of_motion, *self.kinematic_sets]
        if plan.cyclic:
            equalities.append(CyclicMotion(robot, plan, self.layout))
        self.equalities = StackedSets(tuple(equalities), self.layout.size)
        inequalities = [JointLimits(robot, self.layout), self.stroke, DesignBounds(robot, self.layout)]
        if robot.fourbar_indices:
            inequalities += [ServoRange(robot, plan, self.layout), FourBarToggleMargin(robot, plan, self.layout)]
        if self.layout.n_contacts:
            inequalities.append(FrictionPyramid(plan, self.layout))
        if plan.has_plan_scale:
            inequalities.append(PlanScaleBounds(plan, self.layout))
        self.inequalities = StackedSets(tuple(inequalities), self.layout.size)

    # ---- evaluation -------------------------------------------------------------------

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

    def tightest_inequality(self, x: np.ndarray) -> str:
        """The inequality closest to (or furthest past) its bound, in words, for messages."""
        g = self.inequalities.calc(x)
        if g.size == 0:
            return "no inequality"
        row = int(np.argmin(np.where(np.isfinite(g), g, -np.inf)))
        margin = "undefined (the linkage cannot close)" if not np.isfinite(g[row]) else f"{g[row]:.3g}"
        for s in self.inequalities.sets:
            if row < s.rows:
                return f"{s.labels[row]} (margin {margin})"
            row -= s.rows
        raise AssertionError("row outside the stacked inequality sets")

    def peak_actuator_force(self, x: np.ndarray) -> tuple[float, int, int]:
        """(peak |tau|, frame, actuator) over the whole motion."""
        tau = np.abs(self.layout.tau(x))
        frame, actuator = np.unravel_index(np.argmax(tau), tau.shape)
        return float(tau[frame, actuator]), int(frame), int(actuator)

    def peak_per_group(self, x: np.ndarray) -> dict[str, float]:
        """Peak |tau| of each actuator group of the spec (for example front and rear legs)."""
        peaks = self.peak_per_actuator(x)
        return {group: max(peaks[name] for name in members) for group, members in self.robot.spec.actuator_groups.items()}

    def peak_per_actuator(self, x: np.ndarray) -> dict[str, float]:
        tau = np.abs(self.layout.tau(x))
        return {name: float(tau[:, k].max()) for k, name in enumerate(self.robot.actuator_names)}

    def design_dict(self, x: np.ndarray) -> dict[str, float]:
        return {name: float(v) for name, v in zip(self.robot.parameter_names, self.layout.design(x))}

    # ---- the starting point ---------------------------------------------------------------

    def initial_guess(self) -> np.ndarray:
        """x0: the spec's design, joint positions by IK at every frame, forces from the equation of
        motion (least squares; with contacts a small QP per frame inside the friction cones)."""
        design = self.robot.design_values
        q = inverse_kinematics(self.robot, self.plan, design)
        x = self.layout.pack(design, q, np.zeros((self.plan.frames, self.robot.na)))
        return self.with_forces(x)

    def with_forces(self, x: np.ndarray) -> np.ndarray:
        """x with its actuator and contact forces re-solved from the equation of motion (paper eq. 28)."""
        tau, forces = solve_forces(self, x)
        return self.layout.pack(self.layout.design(x), self.layout.q(x), tau, forces, self.layout.kappa(x))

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
