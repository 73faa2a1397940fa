"""A valid starting point: the spec's initial motion moved as little as possible onto the manifold.

The initial guess (IK at the frames, a smooth curve between them, forces from the dynamics) holds
at the frames, but with the Hermite transcription a legged robot may not be balanceable at every
collocation point between them (the body accelerates more than the feet can hold while a foot is
in the air). Then the motion is moved, design held, onto every equality and inequality: first by
the edit step's own QP with nothing requested (Newton steps of least weighted change toward the
residuals' zero, inside the linearised inequalities: a fraction of a second each), and if that
stalls, by one NLP (IPOPT) for the nearest valid motion, weighted as the edit step weighs its
changes (minutes on a quadruped: its symbolic Jacobian is large).
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np
import qpsolvers
import scipy.sparse as sp

from comorph.errors import ComorphError
from comorph.problem.problem import CoDesignProblem
from comorph.solve.edit_step import INEQUALITY_MARGIN, Linearization, QPSolver, StepWeights, inequality_margins, solve_qp_quietly, weight_vector
from comorph.solve.nlp import symbolic_constraints
from comorph.solve.retraction import retract

RESTORATION_MARGIN = 2 * INEQUALITY_MARGIN  # end well inside: every edit step asks its rows to end INEQUALITY_MARGIN inside
NEWTON_STEPS = 30  # QP steps tried before IPOPT


def is_valid_start(problem: CoDesignProblem, x: np.ndarray, error_threshold: float = 1e-6, tolerance: float = 1e-9) -> bool:
    return problem.constraint_error(x) <= error_threshold and problem.inequality_violation(x) <= tolerance


def restore_feasibility(problem: CoDesignProblem, x0: np.ndarray, weights: StepWeights = StepWeights(), max_iterations: int = 500, say: Callable[[str], object] | None = None) -> np.ndarray:
    """The point nearest x0 (design held) that satisfies every constraint; x0 itself if it does, or
    if x0 is in the paper's transcription (whose starts the IK makes valid at the frames)."""
    hermite = any(task.layout.derivative_knots for task in problem.task_problems.values())
    if not hermite or is_valid_start(problem, x0):
        return x0
    if say is not None:
        say(f"the initial motion does not hold between frames (E = {problem.constraint_error(x0):.3g}); moving it onto every constraint (design held)...")
    x = restore_by_qp_steps(problem, x0, weights)
    if is_valid_start(problem, x):
        return x
    if say is not None:
        say(f"  the QP steps stalled at E = {problem.constraint_error(x):.3g}; solving one NLP instead (IPOPT, minutes on a legged robot)...")
    return restore_by_nlp(problem, x0, weights, max_iterations)


def restore_by_qp_steps(problem: CoDesignProblem, x0: np.ndarray, weights: StepWeights = StepWeights()) -> np.ndarray:
    """Newton steps on every residual, design held: each the least weighted change (the edit step's
    weights) that zeroes the linearised residuals with the linearised inequalities INEQUALITY_MARGIN
    inside, a sparse QP solved by Clarabel (which copes with the dependent rows a cyclic plan has),
    halved until the merit (constraint error plus inequality violation) falls. Stops at a valid
    start, or when no step helps."""
    layout = problem.layout
    free = np.setdiff1d(np.arange(layout.size), layout.design_index)
    scale = sp.diags(1.0 / np.sqrt(weight_vector(problem, weights)[free]), format="csc")

    def merit(point: np.ndarray) -> float:
        return problem.constraint_error(point) + problem.inequality_violation(point)

    x, value = x0.copy(), merit(x0)
    for _ in range(NEWTON_STEPS):
        if is_valid_start(problem, x):
            break
        lin = Linearization.at(problem, x)
        A2z = lin.A2[:, free]
        margin = inequality_margins(lin.g, A2z, lin.fixed)
        qp = qpsolvers.Problem(2.0 * sp.identity(len(free), format="csc"), np.zeros(len(free)), sp.csc_matrix(-A2z @ scale), lin.g - margin, sp.csc_matrix(lin.A1[:, free] @ scale), -lin.r)
        solution = solve_qp_quietly(qp, QPSolver.CLARABEL)
        if not solution.found or solution.x is None or not np.all(np.isfinite(solution.x)):
            break
        dx = np.zeros(layout.size)
        dx[free] = scale @ solution.x
        for fraction in (1.0, 0.5, 0.25, 0.125):
            trial = x + fraction * dx
            trial_value = merit(trial)
            if np.isfinite(trial_value) and trial_value < value:
                x, value = trial, trial_value
                break
        else:
            break
    return x


def restore_by_nlp(problem: CoDesignProblem, x0: np.ndarray, weights: StepWeights = StepWeights(), max_iterations: int = 500) -> np.ndarray:
    """One IPOPT solve: the nearest point to x0 in the edit step's weights, design held, with every
    equality and every inequality RESTORATION_MARGIN inside."""
    layout = problem.layout
    c = symbolic_constraints(problem)
    w = weight_vector(problem, weights)
    objective = ca.sum1(ca.DM(w) * (c.x - ca.DM(x0)) ** 2)
    n_eq = c.residuals.numel()
    g = ca.vertcat(c.residuals, c.bounded)
    lbg = np.concatenate([np.zeros(n_eq), c.bounded_lower + RESTORATION_MARGIN])
    ubg = np.concatenate([np.zeros(n_eq), c.bounded_upper - RESTORATION_MARGIN])
    lbx, ubx = c.variable_lower.copy(), c.variable_upper.copy()
    design = layout.design(x0)
    lbx[layout.design_index], ubx[layout.design_index] = design, design
    ipopt = {"print_level": 0, "sb": "yes", "linear_solver": "mumps", "tol": 1e-10, "constr_viol_tol": 1e-10, "max_iter": max_iterations, "bound_relax_factor": 0.0}
    solver = ca.nlpsol("restoration", "ipopt", {"x": c.x, "f": objective, "g": g}, {"ipopt": ipopt, "print_time": False, "show_eval_warnings": False})
    solution = solver(x0=np.clip(x0, lbx, ubx), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    # IPOPT's own forces: they keep every row RESTORATION_MARGIN inside, which a re-solve of the
    # forces (the smallest change, onto the cones' boundaries) would undo, leaving the first edit
    # step to push thousands of rows back inside at once. Polished by the retraction only if
    # IPOPT's residuals are above its tolerance.
    x = solution["x"].full().ravel()
    if not is_valid_start(problem, x):
        x = retract(problem, x)
    if not is_valid_start(problem, x):
        raise ComorphError(
            f"task: the plan cannot be followed in continuous time by this design (after restoration E = {problem.constraint_error(x):.3g}, "
            f"worst: {problem.tightest_inequality(x)}); slow the plan down, add frames, or use task.transcription: frames"
        )
    return x
