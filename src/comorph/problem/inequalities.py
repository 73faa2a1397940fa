"""Inequality sets g(x) >= 0: joint limits, linear-actuator stroke (paper eq. 12), design bounds."""

from __future__ import annotations

import casadi as ca
import numpy as np

from comorph.model.actuator_limits import ActuatorLimit
from comorph.model.robot import Robot
from comorph.plan.motion_plan import MotionPlan
from comorph.problem.layout import VariableLayout
from comorph.problem.sets import ConstraintSet, block_pattern, frame_blocks


class _Bounds(ConstraintSet):
    """[v - lower; upper - v] >= 0 for variables v = x[index] (finite bounds only)."""

    def __init__(self, index: np.ndarray, lower: np.ndarray, upper: np.ndarray, names: np.ndarray):
        names = np.broadcast_to(names, index.shape).ravel()
        index, lower, upper = index.ravel(), np.broadcast_to(lower, index.shape).ravel(), np.broadcast_to(upper, index.shape).ravel()
        has_lower, has_upper = np.isfinite(lower), np.isfinite(upper)
        self.labels = [f"{n} at its lower bound" for n in names[has_lower]] + [f"{n} at its upper bound" for n in names[has_upper]]
        self.lower_index, self.lower = index[has_lower], lower[has_lower]
        self.upper_index, self.upper = index[has_upper], upper[has_upper]
        self.rows = len(self.lower_index) + len(self.upper_index)
        self.pattern = (np.arange(self.rows), np.concatenate([self.lower_index, self.upper_index]))
        self._entries = np.concatenate([np.ones(len(self.lower_index)), -np.ones(len(self.upper_index))])
        # lower == upper pins the variable (a plan scale held at 1 along z): no step can move it inward.
        pinned = (has_lower & has_upper) & (lower == upper)
        self.fixed_rows = np.concatenate([pinned[has_lower], pinned[has_upper]])

    def calc(self, x: np.ndarray) -> np.ndarray:
        return np.concatenate([x[self.lower_index] - self.lower, self.upper - x[self.upper_index]])

    def calc_diff(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.calc(x), self._entries


class JointLimits(_Bounds):
    name = "joint_limits"

    def __init__(self, robot: Robot, layout: VariableLayout):
        names = np.array([[f"{joint} at frame {f}" for joint in robot.coordinate_names] for f in range(layout.frames)])
        super().__init__(layout.q_index, robot.joint_lower, robot.joint_upper, names)


class DesignBounds(_Bounds):
    name = "design_bounds"

    def __init__(self, robot: Robot, layout: VariableLayout):
        super().__init__(layout.design_index, robot.design_lower, robot.design_upper, np.array(robot.parameter_names))


class PerFrameBounds(ConstraintSet):
    """[e(q_i, p) - lower; upper - e(q_i, p)] >= 0 at every frame, for an SX expression e of q and p."""

    def __init__(self, name: str, robot: Robot, plan: MotionPlan, layout: VariableLayout, expression: ca.SX, lower, upper, element_names: list[str], quantity: str):
        self.name = name
        self.labels = [
            f"{element} {quantity} at frame {f} at its {side} bound"
            for f in range(plan.frames) for side in ("lower", "upper") for element in element_names
        ]
        self.layout = layout
        self.frames = plan.frames
        self.lower, self.upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        k = expression.numel()
        self.rows = 2 * plan.frames * k
        q, p = robot.q, robot.p
        self.value_function = ca.Function(f"{name}_value", [q, p], [expression]).map(plan.frames)
        jacobians = [ca.densify(ca.jacobian(expression, q)), ca.densify(ca.jacobian(expression, p))]
        self._diff = ca.Function(f"{name}_diff", [q, p], [expression, *jacobians]).map(plan.frames)
        # Rows per frame: k lower-bound rows then k upper-bound rows.
        rows = np.arange(self.rows).reshape(plan.frames, 2 * k)
        design_cols = np.broadcast_to(layout.design_index, (plan.frames, layout.n_design))
        parts = [block_pattern(rows, layout.q_index), block_pattern(rows, design_cols)]
        self.pattern = (np.concatenate([r for r, _ in parts]), np.concatenate([c for _, c in parts]))

    def values(self, x: np.ndarray) -> np.ndarray:
        """(frames, k) values of the bounded expression."""
        return self.value_function(self.layout.q(x).T, self.layout.design(x)).full().T

    def _margins(self, values: np.ndarray) -> np.ndarray:
        return np.hstack([values - self.lower, self.upper - values]).ravel()

    def calc(self, x: np.ndarray) -> np.ndarray:
        return self._margins(self.values(x))

    def calc_diff(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        out = self._diff(self.layout.q(x).T, self.layout.design(x))
        values = out[0].full().T
        d_q, d_p = frame_blocks(out[1], self.frames), frame_blocks(out[2], self.frames)
        signed_q = np.concatenate([d_q, -d_q], axis=1)  # (frames, 2k, nq)
        signed_p = np.concatenate([d_p, -d_p], axis=1)
        return self._margins(values), np.concatenate([signed_q.ravel(), signed_p.ravel()])


class ActuatorLimitBounds(PerFrameBounds):
    """One actuator-side limit of the robot (model/actuator_limits.py) at every frame: linear
    strokes within [body, body + stroke] (paper eq. 12), four-bar servo ranges, toggle margins."""

    def __init__(self, robot: Robot, plan: MotionPlan, layout: VariableLayout, limit: ActuatorLimit):
        super().__init__(limit.set_name, robot, plan, layout, limit.expression, limit.lower, limit.upper, limit.element_names, limit.quantity)


class FrictionPyramid(ConstraintSet):
    """Every stance contact force inside its linearised friction pyramid, normal force >= 0."""

    name = "friction_pyramid"

    def __init__(self, plan: MotionPlan, layout: VariableLayout):
        from comorph.problem.forces import friction_pyramid

        index = layout.contact_force_index[layout.stance]  # (n_stance, 3)
        G = friction_pyramid(plan.friction_coefficient)
        self.index = index
        self.G = G
        self.rows = 5 * len(index)
        rows = np.arange(self.rows).reshape(len(index), 5)
        self.pattern = block_pattern(rows, index)
        self._entries = np.broadcast_to(G, (len(index), 5, 3)).ravel()
        frames, contacts = np.nonzero(layout.stance)
        names = plan.contact_names
        self.labels = [f"{names[c]} contact force at frame {f} ({side})" for f, c in zip(frames, contacts) for side in ("normal >= 0", "-x friction", "+x friction", "-y friction", "+y friction")]

    def calc(self, x: np.ndarray) -> np.ndarray:
        return np.einsum("ij,kj->ki", self.G, x[self.index]).ravel()

    def calc_diff(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.calc(x), self._entries


class PlanScaleBounds(_Bounds):
    name = "plan_scale_bounds"

    def __init__(self, plan: MotionPlan, layout: VariableLayout):
        super().__init__(layout.plan_scale_index, plan.plan_scale_lower, plan.plan_scale_upper, np.array(["kappa_x", "kappa_y", "kappa_z"]))
