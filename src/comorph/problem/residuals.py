"""Equality residual sets r(x) = 0: the equation of motion, tracking of the plan, cyclic motion."""

from __future__ import annotations

import casadi as ca
import numpy as np

from comorph.model.robot import Robot
from comorph.plan.inverse_kinematics import target_vector
from comorph.plan.motion_plan import MotionPlan
from comorph.problem.layout import VariableLayout
from comorph.problem.sets import ConstraintSet, block_pattern, frame_blocks
from comorph.problem.transcription import NodeStencil


def contact_point_rows(robot: Robot, plan: MotionPlan) -> list[int]:
    """Rows of robot.end_effector_expression that are the contact points, in plan.contact_names order."""
    return [3 * robot.end_effector_names.index(name) + a for name in plan.contact_names for a in range(3)]


def equation_of_motion_residual(robot: Robot, plan: MotionPlan, n_contacts: int) -> tuple[ca.SX, ca.SX, ca.SX]:
    """(M qdd + c - R tau - sum_j J_j' f_j as SX of the robot's q, qd, qdd, p and the returned
    symbols tau (na) and f (3 per contact, the plan's contact names in order), tau, f)."""
    q, qd, qdd, p = robot.q, robot.qd, robot.qdd, robot.p
    tau = ca.SX.sym("tau", robot.na)
    forces = ca.SX.sym("f", 3 * n_contacts)
    residual = robot.inverse_dynamics(q, qd, qdd, p) - robot.moment_arms(q, p) @ tau
    if n_contacts:
        contact_points = robot.end_effector_expression[contact_point_rows(robot, plan)]
        residual = residual - ca.jacobian(contact_points, q).T @ forces
    return residual, tau, forces


class EquationOfMotion(ConstraintSet):
    """M(q,p) qdd + c(q,qd,p) - R(q,p) tau - sum_j J_j(q,p)^T f_j at every node (paper eq. 5), with
    (q, qd, qdd) the node's stencil of knot variables (the curve's exact derivatives, or the paper's
    finite differences) and f_j the contact forces of the feet in stance at that node."""

    name = "equation_of_motion"

    def __init__(self, robot: Robot, plan: MotionPlan, layout: VariableLayout, stencil: NodeStencil):
        self.layout = layout
        self.stencil = stencil
        self.nodes = layout.nodes
        self.nv = robot.nv
        self.rows = self.nodes * robot.nv
        width = stencil.index.shape[1]
        q, qd, qdd, p = robot.q, robot.qd, robot.qdd, robot.p
        n_contacts = layout.n_contacts
        residual, tau, forces = equation_of_motion_residual(robot, plan, n_contacts)
        blocks = [ca.densify(ca.jacobian(residual, v)) for v in (q, qd, qdd, tau, forces, p)]
        self._value = ca.Function("eom", [q, qd, qdd, tau, forces, p], [residual]).map(self.nodes)
        self._diff = ca.Function("eom_diff", [q, qd, qdd, tau, forces, p], [residual, *blocks]).map(self.nodes)
        # The forces enter affinely: the residual and these two blocks give it for any forces.
        self._force_terms = ca.Function("eom_forces", [q, qd, qdd, tau, forces, p], [residual, blocks[3], blocks[4]]).map(self.nodes)

        rows = np.arange(self.rows).reshape(self.nodes, robot.nv)
        force_index = layout.contact_force_index  # (nodes, contacts, 3)
        stance = layout.stance
        force_rows = np.broadcast_to(rows[:, None, :], (self.nodes, n_contacts, robot.nv))[stance] if n_contacts else np.zeros((0, robot.nv), int)
        parts = [
            block_pattern(np.broadcast_to(rows[:, None, :], (self.nodes, width, robot.nv)), stencil.index),
            block_pattern(rows, layout.tau_index),
            block_pattern(force_rows, force_index[stance]) if n_contacts else (np.zeros(0, int), np.zeros(0, int)),
            block_pattern(rows, np.broadcast_to(layout.design_index, (self.nodes, layout.n_design))),
        ]
        self.pattern = (np.concatenate([r for r, _ in parts]), np.concatenate([c for _, c in parts]))

    def motion_derivatives(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd) at every node, each (nodes, nq)."""
        return self.stencil.motion(x)

    def _inputs(self, x: np.ndarray):
        q, qd, qdd = self.motion_derivatives(x)
        forces = self.layout.contact_forces(x).reshape(self.nodes, -1)
        return q.T, qd.T, qdd.T, self.layout.tau(x).T, forces.T, self.layout.design(x)

    def calc(self, x: np.ndarray) -> np.ndarray:
        return self._value(*self._inputs(x)).full().T.ravel()

    def calc_diff(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        out = self._diff(*self._inputs(x))
        value = out[0].full().T.ravel()
        d_q, d_qd, d_qdd, d_tau, d_f, d_p = (frame_blocks(o, self.nodes) for o in out[1:])
        stencil = self.stencil
        d_stencil = (
            stencil.position[:, :, None, None] * d_q[:, None]
            + stencil.velocity[:, :, None, None] * d_qd[:, None]
            + stencil.acceleration[:, :, None, None] * d_qdd[:, None]
        )
        n_contacts = self.layout.n_contacts
        d_stance = d_f.reshape(self.nodes, self.nv, n_contacts, 3).transpose(0, 2, 1, 3)[self.layout.stance] if n_contacts else np.zeros(0)
        return value, np.concatenate([d_stencil.ravel(), d_tau.ravel(), d_stance.ravel(), d_p.ravel()])

    def linear_in_forces(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(residual (nodes, nv), dr/dtau (nodes, nv, na), dr/df (nodes, nv, 3 * contacts)):
        the residual is affine in the forces, so these give it exactly for any other forces."""
        out = self._force_terms(*self._inputs(x))
        return out[0].full().T, frame_blocks(out[1], self.nodes), frame_blocks(out[2], self.nodes)


class EndEffectorTracking(ConstraintSet):
    """e_j(q_i, p) - kappa * target_ij for every tracked end-effector coordinate and frame (paper eq. 9)."""

    name = "end_effector_tracking"

    def __init__(self, robot: Robot, plan: MotionPlan, layout: VariableLayout):
        self.layout = layout
        self.frames = plan.frames
        self.tracked_rows = robot.movable_end_effector_rows
        self.targets = target_vector(robot, plan)[:, self.tracked_rows]  # (frames, m)
        self.axes = self.tracked_rows % 3  # which kappa component scales each row
        m = len(self.tracked_rows)
        self.rows = plan.frames * m
        q, p = robot.q, robot.p
        position = robot.end_effector_expression[self.tracked_rows.tolist()] if m else ca.SX(0, 1)
        self._diff = ca.Function("ee_diff", [q, p], [position, ca.densify(ca.jacobian(position, q)), ca.densify(ca.jacobian(position, p))]).map(plan.frames)
        rows = np.arange(self.rows).reshape(plan.frames, m)
        parts = [
            block_pattern(rows, layout.q_index),
            block_pattern(rows, np.broadcast_to(layout.design_index, (plan.frames, layout.n_design))),
        ]
        if layout.plan_scale:
            parts.append((rows.ravel(), np.broadcast_to(layout.plan_scale_index[self.axes], rows.shape).ravel()))
        self.pattern = (np.concatenate([r for r, _ in parts]), np.concatenate([c for _, c in parts]))

    def per_frame(self, q: np.ndarray, design: np.ndarray, kappa: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residual (frames, m) and its q-Jacobian (frames, m, nq) for joint positions q (frames, nq)."""
        out = self._diff(q.T, design)
        return out[0].full().T - kappa[self.axes] * self.targets, frame_blocks(out[1], self.frames)

    def calc(self, x: np.ndarray) -> np.ndarray:
        return self.calc_diff(x)[0]

    def calc_diff(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        layout = self.layout
        out = self._diff(layout.q(x).T, layout.design(x))
        value = (out[0].full().T - layout.kappa(x)[self.axes] * self.targets).ravel()
        entries = [frame_blocks(out[1], self.frames).ravel(), frame_blocks(out[2], self.frames).ravel()]
        if layout.plan_scale:
            entries.append(-self.targets.ravel())
        return value, np.concatenate(entries)


class BaseTracking(ConstraintSet):
    """A floating base follows its planned trajectory: position kappa * planned, orientation as planned."""

    name = "base_tracking"

    def __init__(self, robot: Robot, plan: MotionPlan, layout: VariableLayout):
        self.layout = layout
        self.frames = plan.frames
        self.targets = np.hstack([plan.base_position, plan.base_orientation])  # (frames, 6)
        self.rows = plan.frames * 6
        rows = np.arange(self.rows).reshape(plan.frames, 6)
        parts = [(rows.ravel(), layout.q_index[:, :6].ravel())]
        if layout.plan_scale:
            parts.append((rows[:, :3].ravel(), np.broadcast_to(layout.plan_scale_index, (plan.frames, 3)).ravel()))
        self.pattern = (np.concatenate([r for r, _ in parts]), np.concatenate([c for _, c in parts]))
        self.nq = robot.nq

    def _scaled_targets(self, kappa: np.ndarray) -> np.ndarray:
        return self.targets * np.concatenate([kappa, np.ones(3)])

    def per_frame(self, q: np.ndarray, design: np.ndarray, kappa: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        jacobian = np.broadcast_to(np.eye(6, self.nq), (self.frames, 6, self.nq))
        return q[:, :6] - self._scaled_targets(kappa), jacobian

    def calc(self, x: np.ndarray) -> np.ndarray:
        return (self.layout.q(x)[:, :6] - self._scaled_targets(self.layout.kappa(x))).ravel()

    def calc_diff(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        entries = [np.ones(self.rows)]
        if self.layout.plan_scale:
            entries.append(-self.targets[:, :3].ravel())
        return self.calc(x), np.concatenate(entries)


class CyclicMotion(ConstraintSet):
    """q_1 = q_N for the joints of a cyclic plan (paper eq. 11); the base travels, so it is left out."""

    name = "cyclic_motion"

    def __init__(self, robot: Robot, plan: MotionPlan, layout: VariableLayout):
        joints = np.arange(robot.n_base, robot.nq)
        self._set_rows(layout.q_index[0, joints], layout.q_index[-1, joints])

    def _set_rows(self, first: np.ndarray, last: np.ndarray) -> None:
        self.first, self.last = first, last
        self.rows = len(first)
        self.pattern = (np.concatenate([np.arange(self.rows)] * 2), np.concatenate([first, last]))
        self._entries = np.concatenate([np.ones(self.rows), -np.ones(self.rows)])

    def calc(self, x: np.ndarray) -> np.ndarray:
        return x[self.first] - x[self.last]

    def calc_diff(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.calc(x), self._entries


class CyclicDerivatives(CyclicMotion):
    """The Hermite curve of a cyclic plan repeats smoothly: v_1 = v_N and a_1 = a_N for every
    coordinate (a travelling base too: its velocity repeats, its position drifts)."""

    name = "cyclic_derivatives"

    def __init__(self, robot: Robot, plan: MotionPlan, layout: VariableLayout):
        self._set_rows(np.concatenate([layout.v_index[0], layout.a_index[0]]), np.concatenate([layout.v_index[-1], layout.a_index[-1]]))
