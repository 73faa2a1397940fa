"""Lowering an objective other than the plain peak: the rms force, the positive work, the mass, a
weighted sum of these and the peak, any of them with upper bounds on the others (an
epsilon-constraint). The measures themselves are problem/objectives.py's.

One step asks the linearised objective J to fall by `rate` of its value, and every bounded measure
B to stay below its bound, with the least change of x (in S), as the minimax step does for the peak:

    min |u|^2   (u = sqrt(S) [dz; e])   s.t.  A1 dz = -r,  A2 dz >= -g + margin,
                                              J(x) + dJ(dz, e) <= (1 - theta rate) J(x),
                                              B(x) + dB(dz, e) <= bound - margin,
                                              and each non-smooth measure's own rows in (dz, e).

Smooth measures (rms, mass) enter by their gradient. The non-smooth ones get extra variables e:

- the peak, an epigraph: one variable dp (the peak's change), rows sign(tau_i) dtau_i - dp <=
  peak - |tau_i| for every force within 10 % of the peak (as minimax's band), and dJ = dp;
- the positive work sum w_n max(0, P_n) (P a node's actuator power, w the trapezoid weights): a
  power clearly positive (above 10 % of the largest |P|) enters by its gradient, one clearly
  negative not at all, and each near zero gets a slack ds (its new positive part s0 + ds, s0 =
  max(0, P)) with s0 + ds >= 0 and s0 + ds >= P + dP: the linearisation of max(0, .) exact on
  both sides of its kink, so a step cannot buy a lower work by pushing a power across zero unseen.

The extra variables weigh as actuator forces in S. When the requested fall is out of reach, an LP
finds the largest share theta of it (as the edit step does). Accepted, as every step, only after the retraction,
if E and the inequalities hold, the objective fell and every bound holds exactly (solve/optimize.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import qpsolvers
import scipy.sparse as sp

from comorph.errors import ComorphError
from comorph.problem.between_forces import peak_candidates
from comorph.problem.problem import CoDesignProblem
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
from comorph.solve.options import ObjectiveOptions, effort_number, effort_text
from comorph.spec import OBJECTIVE_UNITS, ObjectiveKind

# Forces within this share of the peak get an epigraph row; powers within this share of the
# largest |power| get a slack (or 3 rates, if more: as minimax's band).
BAND_SHARE = 0.1
# Linearised bounds ask for this share of the bound inside it (a measure closer to its bound is
# asked to come back that far), so the retraction's second-order drift does not cross them.
BOUND_MARGIN = 1e-3

WORDS = {"peak": "peak", "rms": "rms", "work": "positive work", "mass": "total mass", "weighted": "weighted objective"}


# ---- the objective's value, bounds and words ---------------------------------------------------


def resolved_objective(problem: CoDesignProblem, x0: np.ndarray, objective: ObjectiveOptions | None) -> ObjectiveOptions:
    """The objective a run lowers: as given, else the spec's `objective`; a weighted sum's
    normalizers (each term's value at x0) filled in if they are not yet."""
    if objective is None:
        objective = ObjectiveOptions.from_spec(problem.robot.spec.objective)
    if objective.kind is not ObjectiveKind.WEIGHTED or objective.normalizers:
        return objective
    normalizers = {}
    for term in objective.terms:
        value = problem.measures.value(x0, term)
        if not value > 0.0:
            raise ComorphError(f"objective.weights.{term}: its value at the start is {value:g}, so it cannot divide the term; drop it or give it weight 0")
        normalizers[term] = value
    return ObjectiveOptions(objective.kind, objective.weights, objective.bounds, normalizers)


def objective_value(problem: CoDesignProblem, x: np.ndarray, objective: ObjectiveOptions) -> float:
    """The value lowered: the measure itself, or sum_k w_k m_k(x) / m_k(x0) for a weighted sum."""
    if objective.kind is ObjectiveKind.WEIGHTED:
        return sum(objective.weights[term] * problem.measures.value(x, term) / objective.normalizers[term] for term in objective.terms)
    return problem.measures.value(x, objective.kind.value)


def effort_unit(problem: CoDesignProblem) -> str:
    """The unit of the peak and rms: N (linear actuators), N m (servos), or both."""
    units = {a.unit for a in problem.robot.actuators}
    return units.pop() if len(units) == 1 else "N or N m"


def measure_text(problem: CoDesignProblem, term: str, value: float) -> str:
    """A measure's value for a person: "104.3 N", "0.163 N m", "12.3 J", "3.214 kg", "0.834"."""
    if term in ("peak", "rms"):
        unit = effort_unit(problem)
        return effort_text(value, unit) if unit in ("N", "N m") else f"{effort_number(value, 'N m')} (N or N m)"
    if term == "work":
        return f"{value:.4g} J"
    if term == "mass":
        return f"{value:.4g} kg"
    return f"{value:.4g}"


def objective_name(problem: CoDesignProblem, kind: ObjectiveKind | str) -> str:
    """The objective in words: "peak", "rms actuator force", "positive work", "total mass"..."""
    kind = ObjectiveKind(kind).value
    if kind == "rms":
        unit = effort_unit(problem)
        return "rms actuator force" if unit == "N" else "rms servo torque" if unit == "N m" else "rms actuator force and torque"
    return WORDS[kind]


def broken_bound(problem: CoDesignProblem, x: np.ndarray, objective: ObjectiveOptions) -> str:
    """The first bound x breaks, in words ('' when all hold): checked exactly, no margin."""
    for term, bound in objective.bounds.items():
        value = problem.measures.value(x, term)
        if not value <= bound:
            return f"the {objective_name(problem, term)} is {value:.6g}, above its bound {bound:.6g} ({OBJECTIVE_UNITS[term] if term != 'peak' and term != 'rms' else effort_unit(problem)})"
    return ""


# ---- the step -------------------------------------------------------------------------------


@dataclass
class LinearModel:
    """A measure near x: m(x + dx) ~ value + gradient . dz + extra_gradient . e, where the extra
    variables e obey rows_z dz + rows_e e <= rows_h (none for a smooth measure)."""

    value: float
    gradient: np.ndarray  # (free,)
    extra_gradient: np.ndarray  # (extras,)
    rows_z: sp.csr_matrix  # (rows, free)
    rows_e: sp.csr_matrix  # (rows, extras)
    rows_h: np.ndarray  # (rows,)
    likely_active: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))  # rows the active-set QP starts with

    @classmethod
    def smooth(cls, value: float, gradient: np.ndarray) -> LinearModel:
        free = len(gradient)
        return cls(value, gradient, np.zeros(0), sp.csr_matrix((0, free)), sp.csr_matrix((0, 0)), np.zeros(0))


def linear_model(problem: CoDesignProblem, x: np.ndarray, term: str, free: np.ndarray, rate: float) -> LinearModel:
    """The linear model of one measure over the free variables (module docstring)."""
    measures = problem.measures
    share = max(BAND_SHARE, 3.0 * rate)
    if term in ("rms", "mass"):
        measure = measures.gradient(x, term)
        return LinearModel.smooth(measure.value, measure.gradient[free])
    if term == "peak":  # the forces at the nodes and between them (problem/between_forces.py)
        near = peak_candidates(problem, x, share)
        rows_z = (sp.diags(near.signs) @ near.rows.tocsc()[:, free]).tocsr()
        rows_e = sp.csr_matrix(-np.ones((len(near.values), 1)))
        return LinearModel(near.peak, np.zeros(len(free)), np.ones(1), rows_z, rows_e, near.margins)
    if term == "work":
        parts = [task.power_jacobian(x) + (task.weights,) for task in measures.tasks.values()]
        largest = max(float(np.abs(powers).max(initial=0.0)) for powers, _, _ in parts)
        value, gradient, near_rows, near_weights, near_powers = 0.0, np.zeros(len(free)), [], [], []
        for powers, jacobian, weights in parts:
            node_weights = np.broadcast_to(weights[:, None], powers.shape).ravel()
            flat = powers.ravel()
            value += float(node_weights @ np.maximum(flat, 0.0))
            jacobian = jacobian.tocsc()[:, free]
            positive = flat > share * largest
            gradient += jacobian.T @ (node_weights * positive)
            near = np.abs(flat) <= share * largest
            near_rows.append(jacobian[np.flatnonzero(near)])
            near_weights.append(node_weights[near])
            near_powers.append(flat[near])
        jacobian, weights, powers = sp.vstack(near_rows, format="csr"), np.concatenate(near_weights), np.concatenate(near_powers)
        count = len(powers)
        s0 = np.maximum(powers, 0.0)
        identity = sp.identity(count, format="csr")
        rows_z = sp.vstack([sp.csr_matrix((count, len(free))), jacobian], format="csr")
        rows_e = sp.vstack([-identity, -identity], format="csr")
        rows_h = np.concatenate([s0, s0 - powers])
        # Each slack ends on one of its two rows (a step lowering the work pulls every slack down):
        # s >= 0 for a power at or below zero, s >= P + dP above. Starting from them saves the
        # active-set QP a pass per slack.
        likely_active = np.where(powers > 0.0, count + np.arange(count), np.arange(count))
        return LinearModel(value, gradient, weights, rows_z, rows_e, rows_h, likely_active)
    raise ValueError(f"unknown measure {term!r}")


def solve_objective_step(
    problem: CoDesignProblem,
    lin: Linearization,
    x: np.ndarray,
    objective: ObjectiveOptions,
    rate: float,
    pin_design: bool = False,
    weights: StepWeights = StepWeights(),
    solver: QPSolver = QPSolver.ACTIVE_SET,
) -> EditStep:
    """The least change (in S) that lowers the linearised objective by `rate` of its value while the
    bounded measures stay below their bounds (module docstring)."""
    layout = problem.layout
    n = layout.size
    free = np.setdiff1d(layout.motion_index if pin_design else np.arange(n), lin.fixed_columns)
    terms = list(dict.fromkeys(objective.terms + list(objective.bounds)))
    models = {term: linear_model(problem, x, term, free, rate) for term in terms}
    extras = {term: len(model.extra_gradient) for term, model in models.items()}
    total_extras = sum(extras.values())
    starts = dict(zip(terms, np.concatenate([[0], np.cumsum([extras[t] for t in terms])]).astype(int)))

    def full_row(term: str, coefficient: float = 1.0) -> np.ndarray:
        """A measure's linear change over [dz; e] (the extras of the other measures zero)."""
        row = np.zeros(len(free) + total_extras)
        row[: len(free)] = coefficient * models[term].gradient
        start = len(free) + starts[term]
        row[start : start + extras[term]] = coefficient * models[term].extra_gradient
        return row

    def extra_block(term: str, block: sp.csr_matrix) -> sp.csr_matrix:
        before, after = starts[term], total_extras - starts[term] - extras[term]
        return sp.hstack([sp.csr_matrix((block.shape[0], before)), block, sp.csr_matrix((block.shape[0], after))], format="csr")

    A1z, A2z = lin.A1[:, free], lin.A2[:, free]
    no_extras = lambda matrix: sp.hstack([matrix, sp.csr_matrix((matrix.shape[0], total_extras))], format="csr")  # noqa: E731
    b_eq = -lin.r
    margins = inequality_margins(lin.g, A2z, lin.fixed)
    G_parts, h_parts, theta_parts = [no_extras(-A2z)], [lin.g - margins], [np.zeros(A2z.shape[0])]
    start_rows, offset = [], A2z.shape[0]
    for term, model in models.items():
        if model.rows_h.size:
            start_rows += (offset + model.likely_active).tolist()
            offset += model.rows_h.size
            G_parts.append(sp.hstack([model.rows_z, extra_block(term, model.rows_e)], format="csr"))
            h_parts.append(model.rows_h)
            theta_parts.append(np.zeros(model.rows_h.size))
    # The fall asked of the objective: sum_k c_k dm_k <= -theta rate J.
    if objective.kind is ObjectiveKind.WEIGHTED:
        coefficients = {term: objective.weights[term] / objective.normalizers[term] for term in objective.terms}
    else:
        coefficients = {objective.kind.value: 1.0}
    value = sum(c * models[term].value for term, c in coefficients.items())
    G_parts.append(sp.csr_matrix(sum(full_row(term, c) for term, c in coefficients.items()).reshape(1, -1)))
    h_parts.append(np.zeros(1))
    theta_parts.append(np.array([rate * value]))
    for term, bound in objective.bounds.items():
        room = bound - models[term].value
        G_parts.append(sp.csr_matrix(full_row(term).reshape(1, -1)))
        h_parts.append(np.array([room - BOUND_MARGIN * bound]))
        theta_parts.append(np.zeros(1))
    G, h, shrink = sp.vstack(G_parts, format="csc"), np.concatenate(h_parts), np.concatenate(theta_parts)
    give = np.concatenate([margin_give(margins), np.zeros(len(h) - A2z.shape[0])])
    A = no_extras(A1z).tocsc()

    w = np.concatenate([weight_vector(problem, weights)[free], np.full(total_extras, weights.actuator_force)])
    scale = sp.diags(1.0 / np.sqrt(w), format="csc")
    A_eq, G_in = sp.csc_matrix(A @ scale), sp.csc_matrix(G @ scale)
    size = len(w)

    def solve(theta: float) -> np.ndarray | None:
        bound = h - theta * shrink
        u, allowed = None, equality_miss_allowed(lin.r)
        if solver is QPSolver.ACTIVE_SET:
            key = ("objective", pin_design, objective.kind.value, tuple(terms), G.shape, G.indices.tobytes(), G.data.tobytes())
            least_norm = lin.least_norm_qp(key, A_eq, G_in, free, total_extras)
            allowed = equality_miss_allowed(lin.r, least_norm.unmeetable(b_eq))
            u = least_norm.solve(b_eq, bound, start=start_rows or None, equality_slack=allowed, inequality_slack=STEP_INEQUALITY_TOLERANCE, give=give)
        if u is None:
            fallback = QPSolver.CLARABEL if solver is QPSolver.ACTIVE_SET else solver
            options = {"eps_abs": 1e-10, "eps_rel": 0.0} if fallback is QPSolver.PROXQP else {}
            solution = solve_qp_quietly(qpsolvers.Problem(sp.identity(size, format="csc") * 2.0, np.zeros(size), G_in, bound, A_eq, b_eq), fallback, **options)
            if not solution.found or solution.x is None or not np.all(np.isfinite(solution.x)):
                return None
            u = solution.x
        step = scale @ u
        # Accept only a solution that really satisfies the linearised constraints.
        if np.abs(A @ step - b_eq).max(initial=0.0) > allowed or (G @ step - bound - give).max(initial=0.0) > STEP_INEQUALITY_TOLERANCE:
            return None
        dx = np.zeros(n)
        dx[free] = step[: len(free)]
        return dx

    dx = solve(1.0)
    if dx is not None:
        return EditStep(dx, 1.0, True, "full step")
    # largest_reachable_fraction takes rows -A2 dz - in_y t <= h: here G [dz; e] + shrink t <= h.
    theta = largest_reachable_fraction(A, np.zeros(len(b_eq)), b_eq, -G, -shrink, h)
    what = f"lower {objective_name(problem, objective.kind)}" + (" within the bounds" if objective.bounds else "")
    if theta is None:
        return EditStep(None, 0.0, True, f"the share of the fall the robot's limits allow could not be computed in time (its linear program's {REACHABLE_FRACTION_TIME_LIMIT:g} s limit)")
    if theta <= 0.0:
        return EditStep(None, 0.0, False, f"the robot's limits allow no {what} from here")
    if theta >= 1.0:
        return EditStep(None, 0.0, True, f"the step's quadratic program could not be solved ({solver.value}, then Clarabel) although the robot's limits allow it: a numerical failure")
    theta *= 0.99  # back off from the LP's vertex so the QP is strictly feasible
    dx = solve(theta)
    if dx is None:
        return EditStep(None, 0.0, True, f"the step's quadratic program could not be solved ({solver.value}, then Clarabel) for the largest possible fall: a numerical failure")
    return EditStep(dx, theta, True, f"only {theta:.1%} of the requested fall is reachable within the robot's limits; took that")


@dataclass(frozen=True)
class ObjectiveRequest:
    """One request: the objective `rate * scale` lower, the bounds kept."""

    objective: ObjectiveOptions
    rate: float
    pin_design: bool
    description: str
    descent: bool = True  # accepted only if the objective falls

    def solve(self, problem: CoDesignProblem, lin: Linearization, x: np.ndarray, scale: float, weights: StepWeights, solver: QPSolver) -> EditStep:
        return solve_objective_step(problem, lin, x, self.objective, self.rate * scale, self.pin_design, weights, solver)


@dataclass(frozen=True)
class ObjectiveDescent:
    """The strategy of any objective but the plain peak: FORCE mode moves design and motion,
    MOTION mode only the motion."""

    objective: ObjectiveOptions
    rate: float = 0.01
    pin_design: bool = False

    def request(self, problem: CoDesignProblem, x: np.ndarray) -> ObjectiveRequest:
        kind = self.objective.kind.value
        value = objective_value(problem, x, self.objective)
        target = measure_text(problem, kind, (1.0 - self.rate) * value)
        description = f"the {objective_name(problem, kind)} {self.rate:.0%} lower (to {target} from {measure_text(problem, kind, value)})"
        if self.objective.bounds:
            description += ", with " + ", ".join(f"the {objective_name(problem, term)} at most {measure_text(problem, term, bound)}" for term, bound in self.objective.bounds.items())
        return ObjectiveRequest(self.objective, self.rate, self.pin_design, description)
