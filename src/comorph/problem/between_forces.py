"""The actuator forces the motion needs between its force nodes (Hermite curve), and the peak over both.

Forces are variables at the nodes only. Between them the exports, the replay's feed-forward and the
dense check take the actuator and contact forces linear between the nodes (`forces_at`), and the
actuator forces the motion then needs are the equation of motion's:

    u(t) = tau(t) + pinv(R_j) r_j(q, qd, qdd, tau(t), f(t), p),

r_j the joint rows of the residual (residuals.EquationOfMotion), tau(t) and f(t) linear between the
two nodes around t; where the actuators span the joints, u = R_j^-1 (ID_j - J_j' f(t)) whatever
tau(t) is. That is the dense check's force (replay/dense_dynamics.py) at a point. The optimiser's
peak is the largest of the node forces and of u at the check points between nodes: late in legged
runs the force between nodes had risen 19-22 % above the peak at the nodes.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.sparse as sp

from comorph.problem.residuals import equation_of_motion_residual
from comorph.problem.sets import frame_blocks
from comorph.problem.transcription import weighted_sum


def least_squares_solve(R: ca.SX, b: ca.SX) -> ca.SX:
    """pinv(R) b for R of full rank, as SX (square: R^-1 b; more actuators than joints: the least-norm
    answer; fewer: the least-squares one), as the dense check's numerical pinv gives it."""
    rows, columns = R.shape
    if rows == columns:
        return ca.solve(R, b)
    if columns > rows:
        return R.T @ ca.solve(R @ R.T, b)
    return ca.solve(R.T @ R, R.T @ b)


class ForcesBetweenPoints:
    """u at the check points strictly between the force nodes of one task (module docstring)."""

    def __init__(self, robot, plan, layout, check_stencil, check_times: np.ndarray, node_times: np.ndarray):
        self.layout, self.node_times = layout, node_times
        self.na, self.nq = robot.na, robot.nq
        inside = np.abs(check_times[:, None] - node_times[None, :]).min(axis=1) > 1e-12
        self.points = np.flatnonzero(inside)  # rows of the check stencil
        self.times = check_times[self.points]
        self.count = len(self.points)
        self.node_before = np.searchsorted(node_times, self.times) - 1
        self.node_after = self.node_before + 1
        self.weight_after = (self.times - node_times[self.node_before]) / (node_times[self.node_after] - node_times[self.node_before])
        self.index = check_stencil.index[self.points]  # (count, width, nq)
        self.weights = tuple(w[self.points] for w in (check_stencil.position, check_stencil.velocity, check_stencil.acceleration))
        q, qd, qdd, p = robot.q, robot.qd, robot.qdd, robot.p
        residual, tau, forces = equation_of_motion_residual(robot, plan, layout.n_contacts)
        joints = slice(robot.n_base, robot.nv)
        u = tau + least_squares_solve(robot.moment_arms(q, p)[joints, :], residual[joints])
        inputs = [q, qd, qdd, tau, forces, p]
        if self.count:
            self._value = ca.Function("between_forces", inputs, [u]).map(self.count)
            self._diff = ca.Function("between_forces_diff", inputs, [u, *(ca.densify(ca.jacobian(u, v)) for v in inputs)]).map(self.count)

    def _inputs(self, x: np.ndarray):
        window = x[self.index]
        q, qd, qdd = (np.einsum("ns,nsj->nj", w, window) for w in self.weights)
        w = self.weight_after[:, None]
        tau = self.layout.tau(x)
        forces = self.layout.contact_forces(x).reshape(self.layout.nodes, -1)
        tau_t = (1 - w) * tau[self.node_before] + w * tau[self.node_after]
        forces_t = (1 - w) * forces[self.node_before] + w * forces[self.node_after]
        return q.T, qd.T, qdd.T, tau_t.T, forces_t.T, self.layout.design(x)

    def values(self, x: np.ndarray) -> np.ndarray:
        """(count, na) the actuator forces at the check points between nodes (N or N m)."""
        if not self.count:
            return np.zeros((0, self.na))
        return self._value(*self._inputs(x)).full().T

    def expression(self, x: ca.SX) -> ca.SX:
        """The forces as SX of a symbolic x (count * na, point by point): the NLP's form of `values`."""
        layout = self.layout
        if not self.count:
            return ca.SX(0, 1)
        q, qd, qdd = (ca.horzcat(*[weighted_sum(self.index[n], w[n], x) for n in range(self.count)]) for w in self.weights)
        tau = [x[row.tolist()] for row in layout.tau_index]
        forces = [ca.vertcat(*[x[int(k)] if k >= 0 else ca.SX(0) for k in row.ravel()], ca.SX(0, 1)) for row in layout.contact_force_index]
        w = self.weight_after
        tau_t = ca.horzcat(*[(1 - w[n]) * tau[a] + w[n] * tau[b] for n, (a, b) in enumerate(zip(self.node_before, self.node_after))])
        forces_t = ca.horzcat(*[(1 - w[n]) * forces[a] + w[n] * forces[b] for n, (a, b) in enumerate(zip(self.node_before, self.node_after))])
        return ca.vec(self._value(q, qd, qdd, tau_t, forces_t, x[layout.design_index.tolist()]))

    def jacobian(self, x: np.ndarray) -> tuple[np.ndarray, sp.csr_matrix]:
        """(values (count, na), their Jacobian (count * na, size), rows point by point)."""
        layout = self.layout
        if not self.count:
            return np.zeros((0, self.na)), sp.csr_matrix((0, layout.size))
        out = self._diff(*self._inputs(x))
        values = out[0].full().T
        d_q, d_qd, d_qdd, d_tau, d_f, d_p = (frame_blocks(o, self.count) for o in out[1:])  # (count, na, n)
        rows = np.arange(self.count * self.na).reshape(self.count, self.na)
        parts = []  # (rows (count, na, k), columns (count, k), entries (count, na, k))

        def add(columns: np.ndarray, entries: np.ndarray) -> None:
            parts.append((np.broadcast_to(rows[:, :, None], entries.shape), np.broadcast_to(columns[:, None, :], entries.shape), entries))

        width = self.index.shape[1]
        stencil = sum(w[:, :, None, None] * d[:, None] for w, d in zip(self.weights, (d_q, d_qd, d_qdd)))  # (count, width, na, nq)
        add(self.index.reshape(self.count, -1), stencil.transpose(0, 2, 1, 3).reshape(self.count, self.na, width * self.nq))
        w = self.weight_after[:, None, None]
        for node, share in ((self.node_before, 1 - w), (self.node_after, w)):
            add(layout.tau_index[node], share * d_tau)
            if layout.n_contacts:
                columns = layout.contact_force_index[node].reshape(self.count, -1)  # -1 where the foot is off the ground
                entries = np.where(columns[:, None, :] >= 0, share * d_f, 0.0)
                add(np.maximum(columns, 0), entries)
        add(np.broadcast_to(layout.design_index, (self.count, layout.n_design)), d_p)
        r, c, e = (np.concatenate([part[k].ravel() for part in parts]) for k in range(3))
        return values, sp.csr_matrix((e, (r, c)), shape=(self.count * self.na, layout.size))


@dataclass(frozen=True)
class PeakCandidates:
    """The actuator forces within a share of the peak, at the nodes and between them, as linear
    rows over x: |F_k| = sign_k F_k with F_k(x + dx) ~ values_k + rows_k dx (a node force's row is
    its own variable). `names` are stable across iterations (an active set's warm start)."""

    peak: float
    values: np.ndarray  # (k,) signed forces
    signs: np.ndarray  # (k,)
    rows: sp.csr_matrix  # (k, size)
    names: list

    @property
    def margins(self) -> np.ndarray:
        """peak - |F_k| >= 0."""
        return self.peak - self.signs * self.values

    def values_at(self, problem, x: np.ndarray) -> np.ndarray:
        """The same forces F_k (signed, in this order) at another point x, exactly."""
        tau = x[problem.layout.tau_index.ravel()]
        between = problem.forces_between_points(x).ravel() if any(kind == "between" for kind, _, _ in self.names) else None
        return np.array([tau[k] if kind == "force" else between[k] for kind, k, _ in self.names])


def peak_candidates(problem, x: np.ndarray, share: float) -> PeakCandidates:
    """Every actuator force, at a node or between nodes, of magnitude >= (1 - share) * peak."""
    size = problem.layout.size
    tau_index = problem.layout.tau_index.ravel()
    tau = x[tau_index]
    between = problem.forces_between_points(x).ravel()
    peak = float(max(np.abs(tau).max(initial=0.0), np.abs(between).max(initial=0.0)))
    at_nodes = np.flatnonzero(np.abs(tau) >= (1.0 - share) * peak)
    node_rows = sp.csr_matrix((np.ones(len(at_nodes)), (np.arange(len(at_nodes)), tau_index[at_nodes])), shape=(len(at_nodes), size))
    rows, values, names = [node_rows], [tau[at_nodes]], [("force", int(k)) for k in at_nodes]
    near = np.flatnonzero(np.abs(between) >= (1.0 - share) * peak)
    if near.size:
        _, jacobian = problem.forces_between_points_jacobian(x)
        rows.append(jacobian[near])
        values.append(between[near])
        names += [("between", int(k)) for k in near]
    values = np.concatenate(values)
    signs = np.where(values >= 0.0, 1.0, -1.0)
    return PeakCandidates(peak, values, signs, sp.vstack(rows, format="csr"), [(*name, float(s)) for name, s in zip(names, signs)])
