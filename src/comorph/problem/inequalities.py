"""Inequality sets g(x) >= 0: joint limits, linear-actuator stroke (paper eq. 12), design bounds."""

from __future__ import annotations

import casadi as ca
import numpy as np

from comorph.model.robot import Robot
from comorph.plan.motion_plan import MotionPlan
from comorph.problem.layout import VariableLayout
from comorph.problem.sets import ConstraintSet, block_pattern, frame_blocks


class _Bounds(ConstraintSet):
    """[v - lower; upper - v] >= 0 for variables v = x[index] (finite bounds only)."""

    def __init__(self, index: np.ndarray, lower: np.ndarray, upper: np.ndarray):
        index, lower, upper = index.ravel(), np.broadcast_to(lower, index.shape).ravel(), np.broadcast_to(upper, index.shape).ravel()
        has_lower, has_upper = np.isfinite(lower), np.isfinite(upper)
        self.lower_index, self.lower = index[has_lower], lower[has_lower]
        self.upper_index, self.upper = index[has_upper], upper[has_upper]
        self.rows = len(self.lower_index) + len(self.upper_index)
        self.pattern = (np.arange(self.rows), np.concatenate([self.lower_index, self.upper_index]))
        self._entries = np.concatenate([np.ones(len(self.lower_index)), -np.ones(len(self.upper_index))])

    def calc(self, x: np.ndarray) -> np.ndarray:
        return np.concatenate([x[self.lower_index] - self.lower, self.upper - x[self.upper_index]])

    def calc_diff(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.calc(x), self._entries


class JointLimits(_Bounds):
    name = "joint_limits"

    def __init__(self, robot: Robot, layout: VariableLayout):
        super().__init__(layout.q_index, robot.joint_lower, robot.joint_upper)


class DesignBounds(_Bounds):
    name = "design_bounds"

    def __init__(self, robot: Robot, layout: VariableLayout):
        super().__init__(layout.design_index, robot.design_lower, robot.design_upper)


class ActuatorStroke(ConstraintSet):
    """[l_k - body_k; body_k + stroke_k - l_k] >= 0 for every linear actuator k and frame."""

    name = "actuator_stroke"

    def __init__(self, robot: Robot, plan: MotionPlan, layout: VariableLayout):
        self.layout = layout
        self.frames = plan.frames
        linear = [robot.actuators[k] for k in robot.linear_actuator_indices]
        self.lower = np.array([a.length_lower for a in linear])
        self.upper = np.array([a.length_upper for a in linear])
        k = len(linear)
        self.rows = 2 * plan.frames * k
        q, p = robot.q, robot.p
        length = robot.actuator_length_expression
        self._value = ca.Function("stroke", [q, p], [length]).map(plan.frames)
        self._diff = ca.Function("stroke_diff", [q, p], [length, ca.densify(ca.jacobian(length, q)), ca.densify(ca.jacobian(length, p))]).map(plan.frames)
        # Rows per frame: k lower-bound rows then k upper-bound rows.
        rows = np.arange(self.rows).reshape(plan.frames, 2 * k)
        design_cols = np.broadcast_to(layout.design_index, (plan.frames, layout.n_design))
        parts = [block_pattern(rows, layout.q_index), block_pattern(rows, design_cols)]
        self.pattern = (np.concatenate([r for r, _ in parts]), np.concatenate([c for _, c in parts]))

    def lengths(self, x: np.ndarray) -> np.ndarray:
        """(frames, k) linear-actuator lengths."""
        return self._value(self.layout.q(x).T, self.layout.design(x)).full().T

    def _margins(self, lengths: np.ndarray) -> np.ndarray:
        return np.hstack([lengths - self.lower, self.upper - lengths]).ravel()

    def calc(self, x: np.ndarray) -> np.ndarray:
        return self._margins(self.lengths(x))

    def calc_diff(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        out = self._diff(self.layout.q(x).T, self.layout.design(x))
        lengths = out[0].full().T
        d_q, d_p = frame_blocks(out[1], self.frames), frame_blocks(out[2], self.frames)
        signed_q = np.concatenate([d_q, -d_q], axis=1)  # (frames, 2k, nq)
        signed_p = np.concatenate([d_p, -d_p], axis=1)
        return self._margins(lengths), np.concatenate([signed_q.ravel(), signed_p.ravel()])
