"""Equality residual sets r(x) = 0: the equation of motion and end-effector tracking."""

from __future__ import annotations

import casadi as ca
import numpy as np

from comorph.model.robot import Robot
from comorph.plan.inverse_kinematics import target_vector
from comorph.plan.motion_plan import MotionPlan, finite_difference_stencils
from comorph.problem.layout import VariableLayout
from comorph.problem.sets import ConstraintSet, block_pattern, frame_blocks


class EquationOfMotion(ConstraintSet):
    """M(q,p) qdd + c(q,qd,p) - R(q,p) tau at every frame (paper eq. 5), qd and qdd by finite differences."""

    name = "equation_of_motion"

    def __init__(self, robot: Robot, plan: MotionPlan, layout: VariableLayout):
        self.layout = layout
        self.frames = plan.frames
        self.nv = robot.nv
        self.rows = plan.frames * robot.nv
        self.stencil, self.velocity_weights, self.acceleration_weights = finite_difference_stencils(plan.frames, plan.dt)
        q, qd, qdd, p = robot.q, robot.qd, robot.qdd, robot.p
        tau = ca.SX.sym("tau", robot.na)
        residual = robot.inverse_dynamics(q, qd, qdd, p) - robot.moment_arms(q, p) @ tau
        blocks = [ca.densify(ca.jacobian(residual, v)) for v in (q, qd, qdd, tau, p)]
        self._value = ca.Function("eom", [q, qd, qdd, tau, p], [residual]).map(plan.frames)
        self._diff = ca.Function("eom_diff", [q, qd, qdd, tau, p], [residual, *blocks]).map(plan.frames)
        # Whether frame i's own q appears at stencil slot s (adds the dr/dq block there).
        self._is_own_frame = (self.stencil == np.arange(plan.frames)[:, None]).astype(float)

        rows = np.arange(self.rows).reshape(plan.frames, robot.nv)
        q_cols = layout.q_index[self.stencil]  # (frames, 3, nq)
        parts = [
            block_pattern(np.broadcast_to(rows[:, None, :], (plan.frames, 3, robot.nv)), q_cols),
            block_pattern(rows, layout.tau_index),
            block_pattern(rows, np.broadcast_to(layout.design_index, (plan.frames, layout.n_design))),
        ]
        self.pattern = (np.concatenate([r for r, _ in parts]), np.concatenate([c for _, c in parts]))

    def motion_derivatives(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd), each (frames, nq)."""
        q = self.layout.q(x)
        window = q[self.stencil]  # (frames, 3, nq)
        qd = np.einsum("fs,fsj->fj", self.velocity_weights, window)
        qdd = np.einsum("fs,fsj->fj", self.acceleration_weights, window)
        return q, qd, qdd

    def _inputs(self, x: np.ndarray):
        q, qd, qdd = self.motion_derivatives(x)
        return q.T, qd.T, qdd.T, self.layout.tau(x).T, self.layout.design(x)

    def calc(self, x: np.ndarray) -> np.ndarray:
        return self._value(*self._inputs(x)).full().T.ravel()

    def calc_diff(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        out = self._diff(*self._inputs(x))
        value = out[0].full().T.ravel()
        d_q, d_qd, d_qdd, d_tau, d_p = (frame_blocks(o, self.frames) for o in out[1:])
        d_stencil = (
            self._is_own_frame[:, :, None, None] * d_q[:, None]
            + self.velocity_weights[:, :, None, None] * d_qd[:, None]
            + self.acceleration_weights[:, :, None, None] * d_qdd[:, None]
        )
        return value, np.concatenate([d_stencil.ravel(), d_tau.ravel(), d_p.ravel()])

    def moment_arm_blocks(self, x: np.ndarray) -> np.ndarray:
        """R at every frame, (frames, nv, na): the negated tau block of the Jacobian."""
        out = self._diff(*self._inputs(x))
        return -frame_blocks(out[4], self.frames)

    def least_squares_forces(self, x: np.ndarray) -> np.ndarray:
        """Actuator forces (frames, na) that best satisfy the equation of motion for x's motion.

        The residual is affine in tau, so one least-squares correction from x's forces is exact;
        starting from the current forces keeps the change minimal where R has a null space."""
        out = self._diff(*self._inputs(x))
        residual = out[0].full().T  # (frames, nv)
        moment_arms = -frame_blocks(out[4], self.frames)
        correction = np.einsum("fan,fn->fa", np.linalg.pinv(moment_arms), residual)
        return self.layout.tau(x) + correction


class EndEffectorTracking(ConstraintSet):
    """e_j(q_i, p) - target_ij for every tracked end-effector coordinate and frame (paper eq. 9)."""

    name = "end_effector_tracking"

    def __init__(self, robot: Robot, plan: MotionPlan, layout: VariableLayout):
        self.layout = layout
        self.frames = plan.frames
        self.tracked_rows = robot.movable_end_effector_rows
        self.targets = target_vector(robot, plan)[:, self.tracked_rows]  # (frames, m)
        m = len(self.tracked_rows)
        self.rows = plan.frames * m
        q, p = robot.q, robot.p
        position = robot.end_effector_expression[self.tracked_rows.tolist()] if m else ca.SX(0, 1)
        self._value = ca.Function("ee", [q, p], [position]).map(plan.frames)
        self._diff = ca.Function("ee_diff", [q, p], [position, ca.densify(ca.jacobian(position, q)), ca.densify(ca.jacobian(position, p))]).map(plan.frames)
        rows = np.arange(self.rows).reshape(plan.frames, m)
        parts = [
            block_pattern(rows, layout.q_index),
            block_pattern(rows, np.broadcast_to(layout.design_index, (plan.frames, layout.n_design))),
        ]
        self.pattern = (np.concatenate([r for r, _ in parts]), np.concatenate([c for _, c in parts]))

    def calc(self, x: np.ndarray) -> np.ndarray:
        position = self._value(self.layout.q(x).T, self.layout.design(x)).full().T
        return (position - self.targets).ravel()

    def calc_diff(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        out = self._diff(self.layout.q(x).T, self.layout.design(x))
        value = (out[0].full().T - self.targets).ravel()
        d_q, d_p = frame_blocks(out[1], self.frames), frame_blocks(out[2], self.frames)
        return value, np.concatenate([d_q.ravel(), d_p.ravel()])

    def per_frame(self, q: np.ndarray, design: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residual (frames, m) and its q-Jacobian (frames, m, nq) for joint positions q (frames, nq)."""
        out = self._diff(q.T, design)
        return out[0].full().T - self.targets, frame_blocks(out[1], self.frames)
