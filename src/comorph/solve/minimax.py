"""A minimax force-driven strategy: lower every actuator force near the peak at once.

The paper's rule pins the single largest force and asks for 1 % less; the other forces are
free, so the next-largest one often rises past it and the peak falls slowly or stalls (the
paper's section 6: "may require many iterations ... or even fall into sub-optimal solutions").
Here nothing is pinned. The step asks that every force, at every frame, end within a band
below the current peak:

    min dx' S dx   s.t.  A1 dx = -r,  A2 dx >= -g + margin,
                         |F + dF| <= (1 - rate) peak   (every force near the peak, any node)

F the actuator forces at the nodes (variables) and, on the Hermite curve, those the dynamics
need at the check points between nodes (problem/between_forces.py, linearised), so all forces within `rate` of the peak come down together and the peak falls by `rate` per
accepted step (forces more than 10 % below the peak get no row; see CANDIDATE_SHARE). When that band is out of reach, an LP finds the largest reachable share theta
of it (band (1 - theta rate) peak) and the step takes 0.99 theta, as the edit step does.
Retraction, acceptance (E and inequality check) and halving are those of Algorithm 1, with one
more condition: the peak after the retraction must be below the peak before (a descent check;
near a toggle or singular pose the linearisation can be poor enough that a step raises it).

Second-order correction (Nocedal & Wright, section 18.3, the remedy of the Maratos effect): a
step whose retracted point is rejected is solved again, before a smaller one is tried
(optimize.take_step, EditStep.corrected), with rows that expect what the equalities, the
inequalities and the forces near the peak did at x + dx beyond their linearisation,
c = f(x + dx) - f(x) - J dx, repeatedly, so the answer lands on them. Near a minimax point the
band's forces include those between nodes, which are the dynamics' residuals over moment arms:
curved in q, so a first-order step that asked for 0.02 N less raised them by 0.07 N, and its
retraction, which knows nothing of the peak, shifted the peak actuator's forces by 0.07 N more.
At the quick start's stall of the first-order steps (146.1 N, no share of the step lowering the
peak) a corrected full step lands on its 144.64 N band to 0.001 N.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import qpsolvers
import scipy.sparse as sp

from comorph.problem.between_forces import PeakCandidates, peak_candidates
from comorph.problem.problem import CoDesignProblem
from comorph.solve.active_set import LeastNormQP
from comorph.solve.edit_step import (
    REACHABLE_FRACTION_TIME_LIMIT,
    STEP_INEQUALITY_TOLERANCE,
    EditStep,
    Linearization,
    QPSolver,
    StepWeights,
    equality_miss_allowed,
    inequality_margins,
    largest_reachable_fraction,
    margin_give,
    solve_qp_quietly,
    weight_vector,
)
from comorph.solve.options import effort_text

# Forces within this share of the peak (or 3 rates, if more) get a band row.
CANDIDATE_SHARE = 0.1
# Second-order corrections of a step, at most (module docstring). At the quick start's stall point
# a full step landed on its band and stayed valid after its retraction with 6 (E 1.3e-9 before it).
SECOND_ORDER_CORRECTIONS = 8
CORRECTION_PROGRESS = 0.5  # a correction must shrink max |r(x + dx)| to this share, or they stop


def solve_minimax_step(
    problem: CoDesignProblem,
    lin: Linearization,
    x: np.ndarray,
    rate: float,
    pin_design: bool = False,
    weights: StepWeights = StepWeights(),
    solver: QPSolver = QPSolver.ACTIVE_SET,
    active_rows: set | None = None,
    held: tuple[int, ...] = (),
) -> EditStep:
    """The smallest step (in S) that brings every actuator force within (1 - rate) of the peak.
    `held`: design parameters (indices) kept where they are, besides all of them with `pin_design`.

    `active_rows` carries the active constraints from one iteration to the next (inequality rows
    by their index, band rows by the force they bound): the active-set QP starts from them, which
    near the optimum saves most of its passes, and the set is updated with this step's."""
    layout = problem.layout
    n = layout.size
    free = layout.motion_index if pin_design else np.setdiff1d(np.arange(n), layout.design_index[list(held)])
    free = np.setdiff1d(free, lin.fixed_columns)
    # Band rows only for forces near the peak (at the nodes and between them), on their own side
    # (+ or -): a force further below could not reach the band in one step of this size, and the
    # descent check after the retraction would reject the step if one did. Fewer, relevant rows
    # keep the QP well posed.
    near = peak_candidates(problem, x, max(CANDIDATE_SHARE, 3.0 * rate))
    peak = near.peak
    select = sp.diags(near.signs) @ near.rows.tocsc()[:, free]

    A1z, A2z = lin.A1[:, free], lin.A2[:, free]
    margins = inequality_margins(lin.g, A2z, lin.fixed)
    b_eq, h_in = -lin.r, lin.g - margins
    bound_in = h_in + margin_give(margins)  # where a row nothing can move may end: its real bound
    # Band rows as G dz <= h_band - theta * rate * peak:  sign * dF <= peak - sign * F.
    band = select.tocsc()
    h_band = near.margins
    shrink = np.full(len(near.values), rate * peak)

    scale = sp.diags(1.0 / np.sqrt(weight_vector(problem, weights)[free]), format="csc")
    A_eq = sp.csc_matrix(A1z @ scale)
    G_in = sp.vstack([-A2z @ scale, band @ scale], format="csc")
    P = sp.identity(len(free), format="csc") * 2.0
    # What each row of G_in bounds, stable across iterations (the band's candidates change).
    row_names = [("inequality", k) for k in range(A2z.shape[0])] + near.names

    def least_norm() -> LeastNormQP:
        key = ("minimax", pin_design, held, tuple(near.names), weights)  # G depends on these only (at this point)
        return lin.least_norm_qp(key, A_eq, G_in, free)

    def allowed(b: np.ndarray) -> float:
        """How far an answer may miss A dz = b (equality_miss_allowed)."""
        return equality_miss_allowed(lin.r, least_norm().unmeetable(b) if solver is QPSolver.ACTIVE_SET else 0.0)

    def solve(b: np.ndarray, h: np.ndarray, allowance: float, give: np.ndarray, fallback: bool = True) -> np.ndarray | None:
        """u = sqrt(S) dz by the chosen solver, falling back to Clarabel as the edit step does
        (unless not `fallback`); `allowance`: allowed(b); `give`: LeastNormQP.solve's."""
        if solver is QPSolver.ACTIVE_SET:
            least_norm_qp = least_norm()
            start = [k for k, name in enumerate(row_names) if name in active_rows] if active_rows else None
            u = least_norm_qp.solve(b, h, start=start, equality_slack=allowance, inequality_slack=STEP_INEQUALITY_TOLERANCE, give=give)
            if u is not None:
                if active_rows is not None:
                    active_rows.clear()
                    active_rows.update(row_names[k] for k in least_norm_qp.working)
                return u
            if not fallback:
                return None
        other = QPSolver.CLARABEL if solver is QPSolver.ACTIVE_SET else solver
        options = {"eps_abs": 1e-10, "eps_rel": 0.0} if other is QPSolver.PROXQP else {}
        solution = solve_qp_quietly(qpsolvers.Problem(P, np.zeros(len(free)), G_in, h, A_eq, b), other, **options)
        if not solution.found or solution.x is None or not np.all(np.isfinite(solution.x)):
            return None
        return solution.x

    missed = []  # answers found that missed the linearised rows (rejected below)

    def qp(theta: float, errors: SecondOrderErrors | None = None) -> np.ndarray | None:
        b, h, hb = b_eq, h_in, h_band - theta * shrink
        if errors is not None:  # rows that expect what the last answer's point did beyond them
            b, h, hb = b - errors.equalities, h + errors.inequalities, hb - near.signs * errors.forces
        # A correction the active-set QP cannot solve is not worth Clarabel's time: it only
        # refines a step already found (on Tetrabot's walk, 3616 variables, Clarabel took 69 s
        # per QP and an iteration whose corrections fell back to it ran over nine minutes), so
        # the corrections end there.
        allowance = allowed(b)
        give = bound_in - h_in
        u = solve(b, np.concatenate([h, hb]), allowance, np.concatenate([give, np.zeros(len(hb))]), fallback=errors is None)
        if u is None:
            return None
        dz = scale @ u
        # Accept only a solution that really satisfies the linearised constraints.
        if np.abs(A1z @ dz - b).max(initial=0.0) > allowance:
            missed.append(theta)
            return None
        if (-A2z @ dz - h - give).max(initial=0.0) > STEP_INEQUALITY_TOLERANCE or (band @ dz - hb).max(initial=0.0) > STEP_INEQUALITY_TOLERANCE:
            missed.append(theta)
            return None
        dx = np.zeros(n)
        dx[free] = dz
        return dx

    def corrected(theta: float, dx: np.ndarray) -> np.ndarray:
        """dx after second-order corrections (module docstring), until it lands or
        SECOND_ORDER_CORRECTIONS were made; an answer that misses its rows ends them."""
        target = (1.0 - theta * rate) * peak
        errors = second_order_errors(problem, lin, x, dx, near, target)
        for _ in range(SECOND_ORDER_CORRECTIONS):
            if errors.landed:
                break
            better = qp(theta, errors)
            if better is None:
                break
            after = second_order_errors(problem, lin, x, better, near, target)
            if not after.landed and after.residual > CORRECTION_PROGRESS * errors.residual:
                break  # the corrections stopped helping: keep the last answer that did
            dx, errors = better, after
        return dx

    dx = qp(1.0)
    kept_margins = np.minimum(margins, np.maximum(lin.g, 0.0))  # a row inside its margin only keeps its place
    if dx is None and missed and np.any(kept_margins < margins):
        # An answer that missed its rows, with rows that start inside their margin: those must then
        # only not get worse. Pushing them out to it can be ill-posed: with 12 points per interval
        # a swing foot is 0.08 mm up at the first collocation point after lift-off (0.1 mm asked),
        # which the curve cannot raise without changes that leave the KKT answer 2e-7 off its rows.
        # (The active set lets such rows give their margin itself, margin_give; an interior-point
        # answer meets every margin or misses.)
        h_in = lin.g - kept_margins
        dx = qp(1.0)
    if dx is not None:
        return EditStep(dx, 1.0, True, "full step", corrected=lambda: corrected(1.0, dx))
    # (A QP failure below is returned as reachable without dx: the caller tries a smaller band.
    # Near a minimax point many band rows are active at once and ProxQP can fail to converge.)
    # largest_reachable_fraction takes rows -A dz - in_y t <= h: band rows are G dz + shrink t <= h_band.
    theta = largest_reachable_fraction(A1z, np.zeros(len(b_eq)), b_eq, sp.vstack([A2z, -band], format="csc"), np.concatenate([np.zeros(len(h_in)), -shrink]), np.concatenate([h_in, h_band]))
    if theta is None:  # the LP gave no answer in its time limit: the caller tries a smaller band
        return EditStep(None, 0.0, True, f"the share of the cut the robot's limits allow could not be computed in time (its linear program's {REACHABLE_FRACTION_TIME_LIMIT:g} s limit)")
    if theta <= 0.0:
        return EditStep(None, 0.0, False, "the robot's limits let no actuator force near the peak come down from here")
    if theta >= 1.0:  # the whole band is feasible: the QP solver, not the constraints, failed
        return EditStep(None, 0.0, True, f"the step's quadratic program could not be solved ({solver.value}, then Clarabel) although the robot's limits allow it: a numerical failure")
    theta *= 0.99  # back off from the LP's vertex so the QP is strictly feasible
    dx = qp(theta)
    if dx is None:
        return EditStep(None, 0.0, True, f"the step's quadratic program could not be solved ({solver.value}, then Clarabel) for the largest possible cut: a numerical failure")
    return EditStep(dx, theta, True, f"only {theta:.1%} of the requested cut is reachable within the robot's limits; took that", corrected=lambda: corrected(theta, dx))


@dataclass(frozen=True)
class SecondOrderErrors:
    """What the constraints and the forces near the peak do at x + dx beyond their linearisation at
    x (the equalities, the inequalities, the band's candidate forces, signed as in `near`), and
    whether x + dx already lands on them."""

    equalities: np.ndarray
    inequalities: np.ndarray
    forces: np.ndarray
    landed: bool
    residual: float  # max |r(x + dx)| of the equalities


# A step has landed when x + dx is this close to the equalities (max |r|: the retraction then moves
# it by about as much) and to its band (a share of the cut asked for).
LANDING_RESIDUAL = 1e-9
LANDING_SHARE = 1e-3


def second_order_errors(problem: CoDesignProblem, lin: Linearization, x: np.ndarray, dx: np.ndarray, near: PeakCandidates, target: float) -> SecondOrderErrors:
    """The errors of dx, and whether it landed: x + dx within LANDING_RESIDUAL of the equalities,
    on the right side of every inequality, every candidate force below `target` (the band) to
    within LANDING_SHARE of the cut."""
    moved = x + dx
    forces = near.values_at(problem, moved)
    r, g = problem.equalities.calc(moved), problem.inequalities.calc(moved)
    cut = near.peak - target
    landed = (
        np.abs(r).max(initial=0.0) <= max(LANDING_RESIDUAL, np.abs(lin.r).max(initial=0.0))
        and (-g).max(initial=0.0) <= STEP_INEQUALITY_TOLERANCE
        and (near.signs * forces - target).max(initial=-np.inf) <= LANDING_SHARE * cut
    )
    return SecondOrderErrors(r - lin.r - lin.A1 @ dx, g - lin.g - lin.A2 @ dx, forces - near.values - near.rows @ dx, bool(landed), float(np.abs(r).max(initial=0.0)))


@dataclass(frozen=True)
class MinimaxRequest:
    """One minimax request: every force near the peak within (1 - rate * scale) of it."""

    rate: float
    pin_design: bool
    description: str
    descent: bool = True  # accepted only if the peak falls
    active_rows: set | None = None  # the strategy's active constraints, kept between iterations
    held: tuple[int, ...] = ()  # design parameters (indices) kept where they are

    def solve(self, problem: CoDesignProblem, lin: Linearization, x: np.ndarray, scale: float, weights: StepWeights, solver: QPSolver) -> EditStep:
        return solve_minimax_step(problem, lin, x, self.rate * scale, self.pin_design, weights, solver, self.active_rows, self.held)


@dataclass(frozen=True)
class Minimax:
    """The minimax force-driven strategy (module docstring); FORCE mode moves design and motion,
    MOTION mode only the motion."""

    rate: float = 0.01
    pin_design: bool = False
    active_rows: set = dataclasses.field(default_factory=set, compare=False)  # warm start of the next QP

    def request(self, problem: CoDesignProblem, x: np.ndarray) -> MinimaxRequest:
        peak = problem.peak(x)
        unit = problem.robot.actuators[peak.actuator].unit
        band = effort_text((1.0 - self.rate) * peak.force, unit)
        units = {a.unit for a in problem.robot.actuators}
        efforts = "every actuator force" if units == {"N"} else "every servo torque" if units == {"N m"} else "every actuator force and torque"
        return MinimaxRequest(self.rate, self.pin_design, f"{efforts} within {band} ({self.rate:.0%} below the {effort_text(peak.force, unit)} peak)", active_rows=self.active_rows)
