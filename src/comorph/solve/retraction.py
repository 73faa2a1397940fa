"""Retraction onto the manifold with the design held fixed (paper section 4.6.2).

First joint positions from the kinematic residuals (end-effector and base tracking), frame by
frame, by Gauss-Newton with minimum-norm steps so a redundant limb moves as little as
possible; with the Hermite curve, then the knot velocities and accelerations so stance feet stay
put between frames; then actuator and contact forces from the equation of motion (problem.with_forces).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from comorph.problem.banded_kkt import VariableStages, compress_knot_rows, factorize_kkt, kkt_order, variable_stages
from comorph.problem.problem import CoDesignProblem
from comorph.solve.edit_step import StepWeights, weight_vector

TRACKING_TOLERANCE = 1e-12  # m (and rad for a tracked base orientation)
MAX_GAUSS_NEWTON_ITERATIONS = 20


def retract_joint_positions(problem: CoDesignProblem, x: np.ndarray) -> np.ndarray:
    layout = problem.layout
    design, kappa = layout.design(x), layout.kappa(x)
    q = layout.q(x).copy()
    sets = [s for s in problem.kinematic_sets if s.rows]
    if not sets:
        return q
    for _ in range(MAX_GAUSS_NEWTON_ITERATIONS):
        parts = [s.per_frame(q, design, kappa) for s in sets]
        residual = np.concatenate([r for r, _ in parts], axis=1)
        if np.abs(residual).max() < TRACKING_TOLERANCE:
            break
        jacobian = np.concatenate([j for _, j in parts], axis=1)
        q -= np.einsum("fjm,fm->fj", np.linalg.pinv(jacobian), residual)
    return q


def retract(problem: CoDesignProblem, x: np.ndarray) -> np.ndarray:
    """A point with x's design whose motion satisfies the residuals as well as it can."""
    x = x.copy()
    coupled = any(task.between_frame_sets for task in problem.task_problems.values())
    for task in problem.task_problems.values():  # each plan's joints follow the shared design
        x[task.layout.q_index] = retract_joint_positions(task, x)
    if coupled:  # the curve's dynamics between frames: move the motion and the forces together
        return project_motion(problem, x)
    return problem.with_forces(x)


PROJECTION_ITERATIONS = 8
PROJECTION_TOLERANCE = 1e-16  # E, the sum of squared residuals, at which the projection stops


def project_motion(problem: CoDesignProblem, x: np.ndarray, weights: StepWeights = StepWeights()) -> np.ndarray:
    """x moved onto every equality with its design held: Newton steps of least weighted norm on all
    residuals at once (joint positions, knot velocities and accelerations, forces). Where the
    motion between frames is coupled to the dynamics (stance feet held at collocation points), the
    paper's two passes, kinematics then forces, cannot rebalance a node: the forces alone may not
    be able to; moving the curve and the forces together can.
    An inequality that held at x and that the projection breaks is held where x had it, and the
    projection repeated from there (up to HOLD_ROUNDS times): the step put it on its margin, and the
    projection, which sees only the equalities, moved the knots past it (Tetrabot's continuous
    walk: a knee's curve hull 1e-3 rad past its limit, so from iteration 20 every step was halved
    to an eighth and an iteration took a minute)."""
    layout = problem.layout
    free = layout.motion_index if not hasattr(layout, "layouts") else np.arange(layout.n_design, layout.size)
    for task in problem.task_problems.values():  # a plan scale held by equal bounds stays put
        plan = task.plan
        if plan.has_plan_scale:
            held = task.layout.plan_scale_index[np.asarray(plan.plan_scale_lower) == np.asarray(plan.plan_scale_upper)]
            free = np.setdiff1d(free, held)
    w = weight_vector(problem, weights)
    for task in problem.task_problems.values():  # knot velocities and accelerations as dear as positions: the
        if task.layout.derivative_knots:  # forces take up what they can, and speed limits stay clear
            w[task.layout.v_index.ravel()] = weights.joint_position
            w[task.layout.a_index.ravel()] = weights.joint_position
    stages, weights_free = variable_stages(problem)[free], w[free]
    start = problem.inequalities.calc(x)
    held, targets = np.zeros(0, dtype=int), np.zeros(0)
    projected = _projected(problem, x, free, weights_free, stages, held, targets)
    for _ in range(HOLD_ROUNDS):
        with np.errstate(invalid="ignore"):
            broken = np.flatnonzero((problem.inequalities.calc(projected) < 0.0) & (start >= 0.0))
        broken = np.setdiff1d(broken, held)
        if not broken.size:
            break
        held = np.concatenate([held, broken])
        targets = start[held]
        projected = _projected(problem, projected, free, weights_free, stages, held, targets)
    return projected


HOLD_ROUNDS = 3


def _projected(problem: CoDesignProblem, x: np.ndarray, free: np.ndarray, weights: np.ndarray, stages: VariableStages, held: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """x moved onto the equalities and onto g[held] = targets (inequality rows held), by chord steps."""

    def residual(point: np.ndarray) -> np.ndarray:
        r = problem.equalities.calc(point)
        return np.concatenate([r, problem.inequalities.calc(point)[held] - targets]) if held.size else r

    def jacobian(point: np.ndarray) -> sp.csc_matrix:
        J = problem.equalities.calc_diff(point)[1]
        if held.size:
            J = sp.vstack([J, problem.inequalities.calc_diff(point)[1][held]])
        return sp.csc_matrix(J)[:, free].tocsc()

    x = x.copy()
    solve = None
    previous = fresh = np.inf  # E before the last step, and before the last step on a new Jacobian
    for _ in range(PROJECTION_ITERATIONS):
        r = residual(x)
        size = float(r @ r)
        if size <= PROJECTION_TOLERANCE:
            break
        # Chord steps: the factorisation is kept while the residual falls fast.
        if solve is None or size > CHORD_RATIO * previous:
            if size <= STALL_ERROR and size > STALL_RATIO * fresh:
                break  # a Newton step on a new Jacobian barely helped: nearly dependent rows, not curvature
            solve = least_norm_solver(jacobian(x), weights, stages)
            fresh = size
        previous = size
        x[free] += solve(r)
    return x


CHORD_RATIO = 0.01  # refresh the Jacobian unless the squared residual fell at least this much
# Stop when a step on a fresh Jacobian took E, already this small (1e-6 is what a step may leave),
# down by less than half: on a legged curve the rows of one stance interval are nearly dependent,
# and the regularised steps then creep along at 1e-13 for every factorisation left.
STALL_ERROR = 1e-10
STALL_RATIO = 0.5


def least_norm_solver(A: sp.csc_matrix, weights: np.ndarray, stages: VariableStages | None = None):
    """step(r): the least weighted-norm dx with A dx = -r, from the KKT system
    [W A'; A -d I] [dx; l] = [0; -r] factorised once (sparser than the normal matrix A W^-1 A'),
    in the time order of `stages` when given (banded_kkt: linear in the nodes).
    The tiny d: a cyclic plan repeats rows (its last frame's targets), which a consistent r keeps harmless."""
    n = A.shape[1]
    damping = 1e-12 * float((A.power(2) @ (1.0 / weights)).max(initial=1.0))  # relative to the normal matrix's diagonal
    A, basis = (A, sp.identity(A.shape[0], format="csr")) if stages is None else compress_knot_rows(A, stages)  # the same steps, fewer rows
    kkt = sp.bmat([[sp.diags(weights), A.T], [A, -damping * sp.eye(A.shape[0])]], format="csc")
    order = None if stages is None else kkt_order(A, stages, weights)
    lu = factorize_kkt(kkt, order, spla.splu)
    return lambda r: lu.solve(np.concatenate([np.zeros(n), -(basis @ r)]))[:n]
