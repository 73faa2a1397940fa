"""Inequality sets g(x) >= 0: joint limits, linear-actuator stroke (paper eq. 12), design bounds,
friction pyramids; the motion's at every node (frames, and collocation points with the Hermite curve)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from comorph.model.actuator_limits import ActuatorLimit
from comorph.model.robot import Robot
from comorph.plan.motion_plan import MotionPlan
from comorph.problem.layout import VariableLayout
from comorph.problem.sets import ConstraintSet, block_pattern, frame_blocks
from comorph.problem.transcription import NodeStencil, weighted_sum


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

    def bounded_variables(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower-bounded, upper-bounded) variables of x."""
        return self.lower_index, self.upper_index

    def calc(self, x: np.ndarray) -> np.ndarray:
        return np.concatenate([x[self.lower_index] - self.lower, self.upper - x[self.upper_index]])

    def calc_diff(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.calc(x), self._entries


class LinearNodeBounds(ConstraintSet):
    """lower <= w . x[index] <= upper at every node, per coordinate: a joint's position, velocity or
    acceleration on the curve (constant Jacobian entries: the stencil's weights). Finite bounds only."""

    def __init__(self, name: str, index: np.ndarray, weights: np.ndarray, lower: np.ndarray, upper: np.ndarray, coordinate_names: list[str], quantity: str, node_labels: list[str]):
        self.name = name
        nodes, width, n = index.shape
        has_lower, has_upper = np.isfinite(lower), np.isfinite(upper)
        self.lower_columns, self.upper_columns = np.flatnonzero(has_lower), np.flatnonzero(has_upper)
        self.lower, self.upper = np.asarray(lower)[self.lower_columns], np.asarray(upper)[self.upper_columns]
        self.index, self.weights = index, weights
        k_lower, k_upper = len(self.lower_columns), len(self.upper_columns)
        per_node = k_lower + k_upper
        self.rows = nodes * per_node
        self.labels = [
            f"{coordinate_names[j]} {quantity} at {where} at its {side} bound"
            for where in node_labels for side, columns in (("lower", self.lower_columns), ("upper", self.upper_columns)) for j in columns
        ]
        rows = np.arange(self.rows).reshape(nodes, per_node)
        columns = np.concatenate([self.lower_columns, self.upper_columns])
        # Row r of a node bounds coordinate columns[r]: its entries are that coordinate's stencil.
        self.pattern = (np.repeat(rows.ravel(), width), index[:, :, columns].transpose(0, 2, 1).ravel())
        signs = np.concatenate([np.ones(k_lower), -np.ones(k_upper)])
        self._entries = (signs[None, :, None] * weights[:, None, :]).ravel()
        self._columns = columns

    @property
    def is_variable_bounds(self) -> bool:
        """True when every node reads one variable with weight 1 (positions in the frame transcription)."""
        return self.index.shape[1] == 1 and bool(np.all(self.weights == 1.0))

    def bounded_variables(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower-bounded, upper-bounded) variables of x, node by node, when `is_variable_bounds`."""
        return self.index[:, 0, self.lower_columns].ravel(), self.index[:, 0, self.upper_columns].ravel()

    def values(self, x: np.ndarray) -> np.ndarray:
        """(nodes, n) the bounded quantity of every coordinate at every node."""
        return np.einsum("ns,nsj->nj", self.weights, x[self.index])

    def calc(self, x: np.ndarray) -> np.ndarray:
        v = self.values(x)
        return np.hstack([v[:, self.lower_columns] - self.lower, self.upper - v[:, self.upper_columns]]).ravel()

    def calc_diff(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.calc(x), self._entries


class JointLimits(LinearNodeBounds):
    def __init__(self, robot: Robot, layout: VariableLayout, stencil: NodeStencil, node_labels: list[str]):
        super().__init__("joint_limits", stencil.position_index, stencil.position_weights, robot.joint_lower, robot.joint_upper, robot.coordinate_names, "position", node_labels)


class DesignBounds(_Bounds):
    name = "design_bounds"

    def __init__(self, robot: Robot, layout: VariableLayout):
        super().__init__(layout.design_index, robot.design_lower, robot.design_upper, np.array(robot.parameter_names))


class PerNodeBounds(ConstraintSet):
    """[e(q, p) - lower; upper - e(q, p)] >= 0 at every node, for an SX expression e of q and p,
    with q the node's position on the curve (a stencil of knot variables)."""

    def __init__(self, name: str, robot: Robot, layout: VariableLayout, stencil: NodeStencil, node_labels: list[str], expression: ca.SX, lower, upper, element_names: list[str], quantity: str):
        self.name = name
        self.labels = [f"{element} {quantity} at {where} at its {side} bound" for where in node_labels for side in ("lower", "upper") for element in element_names]
        self.layout = layout
        self.stencil = stencil
        self.nodes = len(node_labels)
        self.lower, self.upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        k = expression.numel()
        self.rows = 2 * self.nodes * k
        q, p = robot.q, robot.p
        self.value_function = ca.Function(f"{name}_value", [q, p], [expression]).map(self.nodes)
        jacobians = [ca.densify(ca.jacobian(expression, q)), ca.densify(ca.jacobian(expression, p))]
        self._diff = ca.Function(f"{name}_diff", [q, p], [expression, *jacobians]).map(self.nodes)
        # Rows per node: k lower-bound rows then k upper-bound rows; each reads the node's q stencil.
        rows = np.arange(self.rows).reshape(self.nodes, 2 * k)
        q_cols = stencil.position_index.reshape(self.nodes, -1)  # (nodes, width * nq)
        design_cols = np.broadcast_to(layout.design_index, (self.nodes, layout.n_design))
        parts = [block_pattern(rows, q_cols), block_pattern(rows, design_cols)]
        self.pattern = (np.concatenate([r for r, _ in parts]), np.concatenate([c for _, c in parts]))

    def values(self, x: np.ndarray) -> np.ndarray:
        """(nodes, k) values of the bounded expression."""
        return self.value_function(self.stencil.positions(x).T, self.layout.design(x)).full().T

    def _margins(self, values: np.ndarray) -> np.ndarray:
        return np.hstack([values - self.lower, self.upper - values]).ravel()

    def calc(self, x: np.ndarray) -> np.ndarray:
        return self._margins(self.values(x))

    def calc_diff(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        out = self._diff(self.stencil.positions(x).T, self.layout.design(x))
        values = out[0].full().T
        d_q, d_p = frame_blocks(out[1], self.nodes), frame_blocks(out[2], self.nodes)
        signed_q = np.concatenate([d_q, -d_q], axis=1)  # (nodes, 2k, nq)
        # Chain rule through the stencil: d/dx[index[n, s, j]] = w[n, s] * de/dq_j.
        d_stencil = signed_q[:, :, None, :] * self.stencil.position_weights[:, None, :, None]  # (nodes, 2k, width, nq)
        signed_p = np.concatenate([d_p, -d_p], axis=1)
        return self._margins(values), np.concatenate([d_stencil.ravel(), signed_p.ravel()])


class ActuatorLimitBounds(PerNodeBounds):
    """One actuator-side limit of the robot (model/actuator_limits.py) at every node: linear
    strokes within [body, body + stroke] (paper eq. 12), four-bar servo ranges, toggle margins."""

    def __init__(self, robot: Robot, layout: VariableLayout, stencil: NodeStencil, node_labels: list[str], limit: ActuatorLimit):
        super().__init__(limit.set_name, robot, layout, stencil, node_labels, limit.expression, limit.lower, limit.upper, limit.element_names, limit.quantity)


class FrictionPyramid(ConstraintSet):
    """Every stance contact force inside its linearised friction pyramid, normal force >= 0."""

    name = "friction_pyramid"

    def __init__(self, plan: MotionPlan, layout: VariableLayout, node_labels: list[str]):
        from comorph.problem.forces import friction_pyramid

        index = layout.contact_force_index[layout.stance]  # (n_stance, 3)
        G = friction_pyramid(plan.friction_coefficient)
        self.index = index
        self.G = G
        self.rows = 5 * len(index)
        rows = np.arange(self.rows).reshape(len(index), 5)
        self.pattern = block_pattern(rows, index)
        self._entries = np.broadcast_to(G, (len(index), 5, 3)).ravel()
        nodes, contacts = np.nonzero(layout.stance)
        names = plan.contact_names
        self.labels = [f"{names[c]} contact force at {node_labels[n]} ({side})" for n, c in zip(nodes, contacts) for side in ("normal >= 0", "-x friction", "+x friction", "-y friction", "+y friction")]

    def calc(self, x: np.ndarray) -> np.ndarray:
        return np.einsum("ij,kj->ki", self.G, x[self.index]).ravel()

    def calc_diff(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.calc(x), self._entries


class ActuatorForceLimits(_Bounds):
    """|tau| <= the actuator's force or torque limit at every node (its rating, where the spec gives one)."""

    name = "actuator_force_limits"

    def __init__(self, robot: Robot, layout: VariableLayout, limit: np.ndarray, node_labels: list[str]):
        names = np.array([[f"{a} force at {where}" for a in robot.actuator_names] for where in node_labels])
        super().__init__(layout.tau_index, -limit, limit, names)


class PlanScaleBounds(_Bounds):
    name = "plan_scale_bounds"

    def __init__(self, plan: MotionPlan, layout: VariableLayout):
        super().__init__(layout.plan_scale_index, plan.plan_scale_lower, plan.plan_scale_upper, np.array(["kappa_x", "kappa_y", "kappa_z"]))


class NodeFunctionBounds(ConstraintSet):
    """lower <= e(q, qd, tau, p) <= upper at every node, for an SX expression e of the robot's q, qd,
    the node's actuator forces `tau_symbol` and p: actuator and servo speeds, torque-speed lines.
    q and qd are the node's on the curve (its stencil). Infinite bounds give no rows."""

    def __init__(
        self, name: str, robot: Robot, layout: VariableLayout, stencil: NodeStencil, node_labels: list[str], expression: ca.SX, tau_symbol: ca.SX, lower, upper,
        element_names: list[str], quantity: str, reads_forces: bool = True,
    ):
        """`reads_forces=False`: e does not depend on tau, and the stencil's points need not be the
        nodes that carry forces (the check points of problem.check_stencil)."""
        self.name, self.layout, self.stencil = name, layout, stencil
        self.nodes = len(node_labels)
        self.reads_forces = reads_forces
        lower, upper = np.broadcast_to(np.asarray(lower, dtype=float), (expression.numel(),)), np.broadcast_to(np.asarray(upper, dtype=float), (expression.numel(),))
        self.lower_rows, self.upper_rows = np.flatnonzero(np.isfinite(lower)), np.flatnonzero(np.isfinite(upper))
        self.lower, self.upper = lower[self.lower_rows], upper[self.upper_rows]
        per_node = len(self.lower_rows) + len(self.upper_rows)
        self.rows = self.nodes * per_node
        self.labels = [
            f"{element_names[k]} {quantity} at {where} at its {side} bound"
            for where in node_labels for side, rows in (("lower", self.lower_rows), ("upper", self.upper_rows)) for k in rows
        ]
        q, qd, p = robot.q, robot.qd, robot.p
        inputs = [q, qd, tau_symbol, p]
        self._function = ca.Function(name, inputs, [expression])
        jacobians = [ca.densify(ca.jacobian(expression, v)) for v in inputs]
        self._diff = ca.Function(f"{name}_diff", inputs, [expression, *jacobians]).map(self.nodes)
        rows = np.arange(self.rows).reshape(self.nodes, per_node)
        design_cols = np.broadcast_to(layout.design_index, (self.nodes, layout.n_design))
        parts = [block_pattern(rows, stencil.index.reshape(self.nodes, -1)), *([block_pattern(rows, layout.tau_index)] if reads_forces else []), block_pattern(rows, design_cols)]
        self.pattern = (np.concatenate([r for r, _ in parts]), np.concatenate([c for _, c in parts]))
        self._selected = np.concatenate([self.lower_rows, self.upper_rows])
        self._signs = np.concatenate([np.ones(len(self.lower_rows)), -np.ones(len(self.upper_rows))])

    def expression(self, x: ca.SX) -> ca.SX:
        """The margins as SX of a symbolic x (for the NLP), row for row as calc."""
        layout, stencil = self.layout, self.stencil
        design = x[layout.design_index.tolist()]
        rows = []
        for n in range(self.nodes):
            q, qd = weighted_sum(stencil.index[n], stencil.position[n], x), weighted_sum(stencil.index[n], stencil.velocity[n], x)
            value = self._function(q, qd, x[layout.tau_index[n].tolist()] if self.reads_forces else ca.SX.zeros(layout.na), design)
            rows += [value[self.lower_rows.tolist()] - self.lower, self.upper - value[self.upper_rows.tolist()]]
        return ca.vertcat(*rows) if rows else ca.SX(0, 1)

    def _evaluate(self, x: np.ndarray):
        q, qd, _ = self.stencil.motion(x)
        tau = self.layout.tau(x).T if self.reads_forces else np.zeros((self.layout.na, self.nodes))
        return self._diff(q.T, qd.T, tau, self.layout.design(x))

    def _margins(self, values: np.ndarray) -> np.ndarray:
        return np.hstack([values[:, self.lower_rows] - self.lower, self.upper - values[:, self.upper_rows]]).ravel()

    def values(self, x: np.ndarray) -> np.ndarray:
        """(nodes, k) values of the bounded expression."""
        return self._evaluate(x)[0].full().T

    def calc(self, x: np.ndarray) -> np.ndarray:
        return self._margins(self.values(x))

    def calc_diff(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        out = self._evaluate(x)
        values = out[0].full().T
        d_q, d_qd, d_tau, d_p = (frame_blocks(o, self.nodes)[:, self._selected] * self._signs[None, :, None] for o in out[1:])
        stencil = self.stencil
        d_stencil = d_q[:, :, None, :] * stencil.position[:, None, :, None] + d_qd[:, :, None, :] * stencil.velocity[:, None, :, None]
        return self._margins(values), np.concatenate([d_stencil.ravel(), *([d_tau.ravel()] if self.reads_forces else []), d_p.ravel()])


def torque_speed_expression(robot: Robot, speed: ca.SX, actuators: tuple[int, ...], tau_symbol: ca.SX) -> ca.SX:
    """stall - |tau| - (stall / no_load) |speed| >= 0, written as its four sign combinations (smooth
    rows): the servo's torque-speed line in every quadrant."""
    rows = []
    for row, k in enumerate(actuators):
        stall, no_load = robot.stall_torque[k], robot.no_load_speed[k]
        for s_tau in (1.0, -1.0):
            for s_speed in (1.0, -1.0):
                rows.append(stall - s_tau * tau_symbol[k] - s_speed * (stall / no_load) * speed[row])
    return ca.vertcat(*rows)
