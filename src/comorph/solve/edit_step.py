"""One edit step on the constraint manifold (paper eqs. 20-21), solved as a sparse QP.

Pin variables y and ask for a change dy; the rest dz follows from the linearised residuals
and inequalities:  min dz' S dz  s.t.  A1z dz = -r - A1y dy,  A2z dz >= -g - A2y dy + margin.
The -r term (zero on the manifold) also pulls back any drift. When dy is out of reach, an
LP finds the largest reachable fraction t of dy and the step says so.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum
from functools import cached_property

import numpy as np
import qpsolvers
import scipy.optimize
import scipy.sparse as sp

from comorph.errors import ComorphError
from comorph.problem.banded_kkt import VariableStages, variable_stages
from comorph.problem.problem import CoDesignProblem
from comorph.solve.active_set import LeastNormQP

# Keep linearised inequalities this far inside their bounds (m or rad), so that the
# retraction's second-order drift does not cross them.
INEQUALITY_MARGIN = 1e-4
MINIMUM_EDIT_SHARE = 1e-6  # of the requested change: less than this counts as none of it
# How far a QP answer may miss the linearised rows. Equalities: the dependent rows of a cyclic plan
# leave the regularised KKT solve about 1e-7 off, and the retraction after the step removes it.
STEP_EQUALITY_TOLERANCE = 1e-6
STEP_INEQUALITY_TOLERANCE = 1e-7


def equality_miss_allowed(r: np.ndarray, unmeetable: float = 0.0) -> float:
    """How far a step may leave the linearised equalities A dx = -r: STEP_EQUALITY_TOLERANCE, or
    no further than the point already is off them (max |r|), whichever is larger. A point accepted
    with residuals of 1e-5 (a legged curve near its optimum, whose KKT solves no longer refine
    below that) would otherwise reject every step however small; the retraction removes both.
    `unmeetable` (LeastNormQP.unmeetable) adds the part of the right-hand side that lies along
    dependent rows: no step meets it, and its largest entry can exceed max |r| (on Tetrabot's
    continuous walk 8.5e-7 of a 9.5e-7 residual, with 335 singular values of A below 1e-5)."""
    return max(STEP_EQUALITY_TOLERANCE, float(np.abs(r).max(initial=0.0))) + unmeetable


@dataclass(frozen=True)
class StepWeights:
    """Diagonal of S (paper section 4.4): a large weight makes a variable reluctant to change."""

    actuator_force: float = 0.01
    contact_force: float = 10.0
    joint_position: float = 1.0
    design: float = 1.0
    plan_scale: float = 1.0


class QPSolver(Enum):
    ACTIVE_SET = "active-set"  # sparse KKT active set (solve/active_set.py), Clarabel as fallback
    PROXQP = "proxqp"
    CLARABEL = "clarabel"
    OSQP = "osqp"


@dataclass(frozen=True)
class EditRequest:
    """Pinned variables (indices into x) and the change asked of each."""

    pinned: np.ndarray
    delta: np.ndarray
    description: str = ""
    descent: bool = False  # accept a step only if the peak actuator force falls

    @classmethod
    def for_parameter(cls, problem, name: str, delta: float) -> EditRequest:
        """Change the design parameter `name` by `delta` (SI units: 0.001 is +1 mm), the rest free."""
        names = problem.robot.parameter_names
        if name not in names:
            raise ComorphError(f"parameter: unknown design parameter '{name}'; use one of {names}")
        return cls(np.array([names.index(name)]), np.array([float(delta)]), f"{name} {1000 * abs(delta):.4g} mm {'longer' if delta >= 0 else 'shorter'}")

    def solve(self, problem, lin: Linearization, x: np.ndarray, scale: float, weights: StepWeights, solver: QPSolver) -> EditStep:
        """The edit step for `scale` times the requested change."""
        scaled = EditRequest(self.pinned, self.delta * scale, self.description)
        return solve_edit_step(problem, lin, scaled, weights, solver)


@dataclass
class EditStep:
    dx: np.ndarray | None
    fraction: float  # share of the requested change this step makes (1 = all of it)
    reachable: bool  # False when no change at all can be made
    message: str
    timings: dict = field(default_factory=dict)
    # The same step corrected to second order, on demand (None when the request has no such
    # correction): tried when this one fails its checks, before a smaller step (solve/minimax.py).
    corrected: Callable[[], np.ndarray] | None = field(default=None, repr=False, compare=False)


def inequality_margins(g: np.ndarray, A2z: sp.spmatrix, fixed: np.ndarray | None = None, margin: float = INEQUALITY_MARGIN) -> np.ndarray:
    """How far inside its bound each linearised inequality must end. A row that no free variable
    enters (a pinned design parameter on its bound in motion mode) cannot move: it must only not
    get worse. The two rows that bound a variable with equal lower and upper bounds (`fixed`)
    cannot both be pushed inside: they end on the bound, which pins the variable there. (Asking one
    only not to get worse and the other to be repaired contradicts them once the variable has
    drifted: Tetrabot's fixed plan scale at 1 + 1.4e-11 made every step's QP infeasible by 1.4e-11,
    the active set cycled and Clarabel gave up after 26 s.)"""
    entered = rows_entered(A2z)
    pinned = np.zeros_like(entered) if fixed is None else fixed & entered
    return np.where(~entered, np.minimum(margin, g), np.where(pinned, 0.0, margin))


def margin_give(margins: np.ndarray) -> np.ndarray:
    """How much of its margin each linearised inequality may give up if nothing can move it
    (LeastNormQP's `give`: the equalities fix it, as they nearly fix a swing foot's height at the
    first collocation points after lift-off, 0.08 mm up where 0.1 mm is asked): all of it, so the
    row ends within its real bound (or, if it starts past it, no further past). Asked only to keep
    its place, such a row ended 1.6e-7 past it, pushed by the other working rows (24 points an
    interval), and the step had no answer."""
    return np.maximum(margins, 0.0)


def rows_entered(A2z: sp.spmatrix) -> np.ndarray:
    """Which rows of A2z some (free) variable enters."""
    return np.diff(sp.csr_matrix(A2z).indptr) > 0


def weight_vector(problem: CoDesignProblem, weights: StepWeights) -> np.ndarray:
    w = np.full(problem.layout.size, np.nan)  # every block is set below
    w[problem.layout.design_index] = weights.design
    w[problem.layout.q_index.ravel()] = weights.joint_position
    w[problem.layout.tau_index.ravel()] = weights.actuator_force
    w[problem.layout.contact_force_columns] = weights.contact_force
    w[problem.layout.plan_scale_index] = weights.plan_scale
    for task in problem.task_problems.values():
        layout = task.layout
        if layout.derivative_knots:
            # Knot velocities and accelerations weighed by what they move the curve over a frame
            # interval h (a change dv moves q by about h dv, da by about h^2 da).
            h = task.plan.dt
            w[layout.v_index.ravel()] = weights.joint_position * h**2
            w[layout.a_index.ravel()] = weights.joint_position * h**4
    return w


@dataclass
class Linearization:
    """r, A1, g, A2 at a point: computed once per iteration and reused by every solve there."""

    r: np.ndarray
    A1: sp.csc_matrix
    g: np.ndarray
    A2: sp.csc_matrix
    fixed: np.ndarray | None = None  # inequality rows of variables with equal bounds
    stages: VariableStages | None = None  # where each variable sits in time: the KKT's order
    # Factorised QPs of this point, by request kind: the halved retries of a step reuse them.
    qp_cache: dict = field(default_factory=dict, repr=False, compare=False)

    @cached_property
    def fixed_columns(self) -> np.ndarray:
        """Variables whose lower and upper bounds coincide (Tetrabot's plan scale along z): no step
        moves them. Left to the QP, their two rows pin them only to its tolerance, and Tetrabot's
        walk drifted 7e-10 off its plan scale's bound in 60 iterations, until every step failed the
        1e-9 inequality tolerance and the steps shrank to 6 % of the request."""
        if self.fixed is None or not self.fixed.any():
            return np.zeros(0, dtype=int)
        return np.unique(sp.csr_matrix(self.A2)[self.fixed].indices)

    def least_norm_qp(self, key, A: sp.csc_matrix, G: sp.csc_matrix, columns: np.ndarray | None = None, extra: int = 0) -> LeastNormQP:
        """The QP over x's `columns` (and `extra` timeless variables after them), factorised once."""
        if key not in self.qp_cache:
            stages = None if self.stages is None or columns is None else self.stages[columns].extended(extra)
            self.qp_cache[key] = LeastNormQP(A, G, stages)
        return self.qp_cache[key]

    @classmethod
    def at(cls, problem: CoDesignProblem, x: np.ndarray) -> Linearization:
        r, A1 = problem.equalities.calc_diff(x)
        g, A2 = problem.inequalities.calc_diff(x)
        return cls(r, A1, g, A2, problem.inequalities.fixed_rows, variable_stages(problem))


def solve_edit_step(
    problem: CoDesignProblem,
    lin: Linearization,
    request: EditRequest,
    weights: StepWeights = StepWeights(),
    solver: QPSolver = QPSolver.ACTIVE_SET,
) -> EditStep:
    n = problem.layout.size
    pinned = np.asarray(request.pinned, dtype=int)
    delta = np.asarray(request.delta, dtype=float)
    free = np.setdiff1d(np.arange(n), np.concatenate([pinned, lin.fixed_columns]))
    A1z, A1y = lin.A1[:, free], lin.A1[:, pinned]
    A2z, A2y = lin.A2[:, free], lin.A2[:, pinned]
    margin = inequality_margins(lin.g, A2z, lin.fixed)
    # Equalities A1z dz = b_eq - A1y dy*t ; inequalities -A2z dz <= h_in + A2y dy*t.
    b_eq, h_in = -lin.r, lin.g - margin
    give = margin_give(margin)
    eq_y, in_y = A1y @ delta, A2y @ delta

    # Solve in scaled variables u = sqrt(S) dz, so the objective is |u|^2: with forces in N and
    # lengths in m the unscaled problem is badly conditioned and ProxQP reports it infeasible.
    scale = sp.diags(1.0 / np.sqrt(weight_vector(problem, weights)[free]), format="csc")
    A_eq, G_in = sp.csc_matrix(A1z @ scale), sp.csc_matrix(-A2z @ scale)
    P = sp.identity(len(free), format="csc") * 2.0

    def allowed(t: float) -> float:
        """How far an answer may miss the linearised equalities at share t (equality_miss_allowed)."""
        if solver is not QPSolver.ACTIVE_SET:
            return equality_miss_allowed(lin.r)
        return equality_miss_allowed(lin.r, lin.least_norm_qp(("edit", pinned.tobytes(), weights), A_eq, G_in, free).unmeetable(b_eq - eq_y * t))

    def satisfies(u: np.ndarray, t: float, allowance: float) -> bool:
        """Whether scaled step u really satisfies the linearised constraints."""
        if np.abs(A_eq @ u - (b_eq - eq_y * t)).max(initial=0.0) > allowance:
            return False
        return (G_in @ u - (h_in + in_y * t + give)).max(initial=0.0) <= STEP_INEQUALITY_TOLERANCE

    def solve(t: float) -> np.ndarray | None:
        """u = sqrt(S) dz at share t, checked against the linearised constraints (satisfies)."""
        allowance = allowed(t)
        if solver is QPSolver.ACTIVE_SET:
            u = lin.least_norm_qp(("edit", pinned.tobytes(), weights), A_eq, G_in, free).solve(
                b_eq - eq_y * t, h_in + in_y * t, equality_slack=allowance, inequality_slack=STEP_INEQUALITY_TOLERANCE, give=give
            )
            if u is not None and satisfies(u, t, allowance):
                return u
        # Clarabel as the fallback: unlike ProxQP it copes with the dependent equality rows of
        # planar legs on a planned base (examples/quadruped_linear).
        fallback = QPSolver.CLARABEL if solver is QPSolver.ACTIVE_SET else solver
        problem_qp = qpsolvers.Problem(P, np.zeros(len(free)), G_in, h_in + in_y * t, A_eq, b_eq - eq_y * t)
        options = {"eps_abs": 1e-10, "eps_rel": 0.0} if fallback is QPSolver.PROXQP else {}
        solution = solve_qp_quietly(problem_qp, fallback, **options)
        if not solution.found or solution.x is None or not np.all(np.isfinite(solution.x)):
            return None
        return solution.x if satisfies(solution.x, t, allowance) else None

    def qp(t: float) -> np.ndarray | None:
        u = solve(t)
        if u is None:
            return None
        dx = np.zeros(n)
        dx[free] = scale @ u  # solve() checked it against the linearised constraints (satisfies)
        dx[pinned] = delta * t
        return dx

    # Rows only the pinned variables enter (their own bounds, say) cap the share before any QP:
    # -in_y t <= h_in. Without this a parameter on its bound cost a reachability LP and five
    # failing QPs to learn that none of the change is possible (50 s on Tetrabot's continuous walk).
    own = ~rows_entered(A2z) & (in_y < 0.0)
    cap = 1.0
    if own.any():
        shares = np.maximum(h_in[own], 0.0) / -in_y[own]
        cap = min(1.0, float(shares.min()))
        if cap < MINIMUM_EDIT_SHARE:
            blocking = problem.inequality_row_label(int(np.flatnonzero(own)[np.argmin(shares)]))
            return EditStep(None, 0.0, False, f"the robot's limits allow none of it: {blocking} (a step stays {INEQUALITY_MARGIN:g} m or rad inside every limit)")
    dx = qp(cap)
    if dx is not None:
        return EditStep(dx, cap, True, "full step") if cap == 1.0 else EditStep(dx, cap, True, f"only {cap:.1%} of the requested change is reachable within its own bounds; took that")
    fraction = largest_reachable_fraction(A1z, eq_y, b_eq, A2z, in_y, h_in)
    if fraction is None:  # the LP gave no answer: try shorter steps instead
        for fraction in (0.5 * cap, 0.25 * cap, 0.125 * cap, 0.0625 * cap):
            dx = qp(fraction)
            if dx is not None:
                return EditStep(dx, fraction, True, f"only {fraction:.1%} of the requested change is reachable within the robot's limits; took that")
        return EditStep(None, 0.0, False, "the robot's limits allow none of it from here (no step of 1/16 of it or more is possible)")
    if fraction <= 0.0:
        return EditStep(None, 0.0, False, "the robot's limits allow none of it from here")
    # Back off slightly from the LP's vertex so the QP is strictly feasible.
    fraction *= 0.99
    dx = qp(fraction)
    if dx is None:
        return EditStep(None, 0.0, False, "the step's quadratic program could not be solved even for the largest possible share of it: a numerical failure")
    return EditStep(dx, fraction, True, f"only {fraction:.1%} of the requested change is reachable within the robot's limits; took that")


def solve_qp_quietly(problem_qp: qpsolvers.Problem, solver: QPSolver, **options) -> qpsolvers.Solution:
    """qpsolvers' solve without its warnings ("Clarabel.rs terminated with status
    PrimalInfeasible"): every caller checks `solution.found` and handles a failure (a smaller
    step, then a stop reason in words), so the raw warning would only alarm."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return qpsolvers.solve_problem(problem_qp, solver=solver.value, **options)


REACHABLE_FRACTION_TIME_LIMIT = 2.0  # s: an accelerator only (without an answer, shorter steps are tried)


def largest_reachable_fraction(A1z, eq_y, b_eq, A2z, in_y, h_in) -> float | None:
    """max t in [0, 1] s.t. A1z dz + eq_y t = b_eq and -A2z dz - in_y t <= h_in (an LP): 0 when
    infeasible, None when the LP solver gave no answer (its time limit)."""
    nz = A1z.shape[1]
    cost = np.zeros(nz + 1)
    cost[-1] = -1.0
    A_eq = sp.hstack([A1z, sp.csc_matrix(eq_y.reshape(-1, 1))], format="csc")
    A_ub = sp.hstack([-A2z, sp.csc_matrix(-in_y.reshape(-1, 1))], format="csc")
    bounds = [(None, None)] * nz + [(0.0, 1.0)]
    # HiGHS can stall on a degenerate LP for many minutes: past the limit the step counts as blocked.
    result = scipy.optimize.linprog(cost, A_ub=A_ub, b_ub=h_in, A_eq=A_eq, b_eq=b_eq, bounds=bounds, method="highs", options={"time_limit": REACHABLE_FRACTION_TIME_LIMIT})
    if result.status == 0:
        return float(result.x[-1])
    return 0.0 if result.status == 2 else None  # 2: infeasible
