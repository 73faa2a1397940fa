"""The monolithic NLP baseline: minimise the peak actuator force with IPOPT, design free or fixed.

The same residuals as equalities (equation of motion with contact forces, end-effector and base
tracking, cyclic motion), the same inequalities (joint limits, design and plan-scale bounds as
variable bounds; per-frame actuator limits such as strokes and the friction pyramids as
constraint rows), and the peak in epigraph form:

    min t   s.t.  r(x) = 0,  g(x) >= margin,  -t <= tau_ik <= t  for every node i and actuator k,

and, on the Hermite curve, -t <= u_jk <= t for the forces the dynamics need at the check points
between nodes (problem/between_forces.py), the peak the other strategies lower.

Built in CasADi SX from the robot's functions and the problem's finite-difference stencils, so
IPOPT gets exact Jacobians and Hessians (MUMPS as linear solver). It starts from the same point
as the edit loop and returns a result value; the problem is not changed.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from enum import Enum

import casadi as ca
import numpy as np

from comorph.errors import ComorphError
from comorph.problem.inequalities import ActuatorForceLimits, DesignBounds, FrictionPyramid, LinearNodeBounds, PerNodeBounds, PlanScaleBounds
from comorph.problem.problem import CoDesignProblem
from comorph.problem.residuals import BaseTracking, CyclicMotion, EndEffectorTracking, EquationOfMotion, contact_point_rows
from comorph.problem.transcription import weighted_sum
from comorph.solve.optimize import IterationRecord, point_record
from comorph.solve.options import EditMode

NLP_SOLVER = "IPOPT NLP (peak force, epigraph form)"  # how a run record names this solver


class OptimizeSolver(str, Enum):
    """Which solver `comorph optimize` runs."""

    EDIT = "edit"  # Algorithm 1: edit steps on the constraint manifold
    IPOPT = "ipopt"  # one monolithic NLP, minimising the peak force


class NLPStopReason(str, Enum):
    SOLVED = "IPOPT found a local optimum"
    ACCEPTABLE = "IPOPT stopped at an acceptable point (looser tolerances)"
    ITERATION_LIMIT = "IPOPT reached its iteration limit"
    FAILED = "IPOPT failed"


@dataclass(frozen=True)
class NLPOptions:
    pin_design: bool = False  # True: motion only, the design stays at the start's
    tolerance: float = 1e-9  # IPOPT's tol (scaled KKT error)
    constraint_tolerance: float = 1e-10  # IPOPT's constr_viol_tol (N m, m, rad)
    # Keep per-frame inequality rows this far inside their bounds (m or rad): IPOPT may leave an
    # active row violated by up to its constraint tolerance, and the check allows only 1e-9.
    inequality_margin: float = 1e-8
    max_iterations: int = 3000
    print_level: int = 0


@dataclass
class NLPResult:
    x: np.ndarray
    peak_actuator_force: float
    constraint_error: float  # E = sum r^2, re-evaluated by the problem
    inequality_violation: float  # re-evaluated by the problem
    build_time: float  # s: symbolic NLP and IPOPT set-up
    solve_time: float  # s: IPOPT itself
    status: str  # IPOPT's return status
    stop_reason: NLPStopReason
    iterations: int
    message: str
    history: list[IterationRecord] = field(default_factory=list)  # one record: the NLP's result

    @property
    def time(self) -> float:
        return self.build_time + self.solve_time

    @property
    def success(self) -> bool:
        return self.stop_reason in (NLPStopReason.SOLVED, NLPStopReason.ACCEPTABLE)


@dataclass(frozen=True)
class SymbolicConstraints:
    """The problem's constraints as SX of one symbol vector x (the problem's layout)."""

    x: ca.SX
    residuals: ca.SX  # in the order of problem.equalities
    bounded: ca.SX  # per-frame bounded expressions (strokes, servo angles, ...)
    bounded_lower: np.ndarray
    bounded_upper: np.ndarray
    variable_lower: np.ndarray  # joint limits and design bounds, -inf/inf elsewhere
    variable_upper: np.ndarray
    margins: ca.SX  # every inequality margin, in the order of problem.inequalities (for checks)


def _weighted(index: np.ndarray, weights: np.ndarray, x: ca.SX) -> list[ca.SX]:
    """Per node, sum_s w[n, s] x[index[n, s, :]]: a stencil's value at every node as SX."""
    return [weighted_sum(index[n], weights[n], x) for n in range(index.shape[0])]


def _residual_expressions(problem: CoDesignProblem, x: ca.SX) -> list[ca.SX]:
    """Every equality residual set as SX of x, row for row as problem.equalities computes it."""
    robot, layout, plan = problem.robot, problem.layout, problem.plan
    design = x[layout.design_index.tolist()]
    q = [x[row.tolist()] for row in layout.q_index]
    tau = [x[row.tolist()] for row in layout.tau_index]
    kappa = x[layout.plan_scale_index.tolist()] if layout.plan_scale else ca.DM.ones(3)
    forces = [ca.vertcat(*[x[int(k)] if k >= 0 else ca.SX(0) for k in row.ravel()]) for row in layout.contact_force_index]
    if layout.n_contacts:
        points = robot.end_effector_expression[contact_point_rows(robot, plan)]
        contact_jacobian = ca.Function("contact_jacobian", [robot.q, robot.p], [ca.jacobian(points, robot.q)])
    parts = []
    for s in problem.equalities.sets:
        if isinstance(s, EquationOfMotion):
            stencil = s.stencil
            q_nodes, qd_nodes, qdd_nodes = (_weighted(stencil.index, w, x) for w in (stencil.position, stencil.velocity, stencil.acceleration))
            for i in range(layout.nodes):
                residual = robot.inverse_dynamics(q_nodes[i], qd_nodes[i], qdd_nodes[i], design) - robot.moment_arms(q_nodes[i], design) @ tau[i]
                if layout.n_contacts:
                    residual = residual - contact_jacobian(q_nodes[i], design).T @ forces[i]
                parts.append(residual)
        elif isinstance(s, EndEffectorTracking):
            scale = ca.vertcat(*[kappa[int(a)] for a in s.axes]) if len(s.axes) else ca.SX(0, 1)
            for i in range(layout.frames):
                parts.append(robot.end_effector_positions(q[i], design)[s.tracked_rows.tolist()] - scale * s.targets[i])
        elif isinstance(s, BaseTracking):
            for i in range(layout.frames):
                parts.append(q[i][:6] - ca.vertcat(kappa * s.targets[i, :3], s.targets[i, 3:]))
        elif isinstance(s, CyclicMotion):  # and CyclicDerivatives
            parts.append(x[s.first.tolist()] - x[s.last.tolist()])
        elif hasattr(s, "expression"):  # a set that writes itself as SX (contacts between frames)
            parts.append(s.expression(x))
        else:
            raise ComorphError(f"the NLP baseline does not know the residual set '{s.name}'; add it to comorph.solve.nlp")
    return parts


def symbolic_constraints(problem: CoDesignProblem) -> SymbolicConstraints:
    layout = problem.layout
    x = ca.SX.sym("x", layout.size)
    # Task by task, in the order of problem.equalities (one task unless it is a multi-task problem).
    residuals = ca.vertcat(*[r for task in problem.task_problems.values() for r in _residual_expressions(task, x)])
    design = x[layout.design_index.tolist()]
    variable_lower, variable_upper = np.full(layout.size, -np.inf), np.full(layout.size, np.inf)
    bounded, lower, upper, margins = [], [], [], []
    for s in problem.inequalities.sets:
        if isinstance(s, (DesignBounds, PlanScaleBounds, ActuatorForceLimits)):
            variable_lower[s.lower_index] = s.lower
            variable_upper[s.upper_index] = s.upper
            margins += [x[s.lower_index.tolist()] - s.lower, s.upper - x[s.upper_index.tolist()]]
        elif isinstance(s, LinearNodeBounds):
            for value in _weighted(s.index, s.weights, x):  # row for row as the set: per node, lower then upper
                margins += [value[s.lower_columns.tolist()] - s.lower, s.upper - value[s.upper_columns.tolist()]]
            if s.is_variable_bounds:  # positions of the frame transcription: plain variable bounds for IPOPT
                lower_index, upper_index = s.bounded_variables()
                variable_lower[lower_index] = np.tile(s.lower, len(s.index))
                variable_upper[upper_index] = np.tile(s.upper, len(s.index))
                continue
            for value in _weighted(s.index, s.weights, x):
                bounded.append(ca.vertcat(value[s.lower_columns.tolist()], value[s.upper_columns.tolist()]))
                lower.append(np.concatenate([s.lower, np.full(len(s.upper_columns), -np.inf)]))
                upper.append(np.concatenate([np.full(len(s.lower_columns), np.inf), s.upper]))
        elif isinstance(s, PerNodeBounds):
            positions = _weighted(s.stencil.position_index, s.stencil.position_weights, x)
            values = s.value_function(ca.horzcat(*positions), design)  # k x nodes: the set's own expression of (q, p)
            for i in range(s.nodes):
                bounded.append(values[:, i])
                lower.append(s.lower)
                upper.append(s.upper)
                margins += [values[:, i] - s.lower, s.upper - values[:, i]]
        elif hasattr(s, "expression"):  # a set that writes itself as SX: margins >= 0
            rows = s.expression(x)
            bounded.append(rows)
            lower.append(np.zeros(rows.numel()))
            upper.append(np.full(rows.numel(), np.inf))
            margins.append(rows)
        elif isinstance(s, FrictionPyramid):
            for index in s.index:  # one stance contact force: G f >= 0
                rows = ca.mtimes(ca.DM(s.G), x[index.tolist()])
                bounded.append(rows)
                lower.append(np.zeros(rows.numel()))
                upper.append(np.full(rows.numel(), np.inf))
                margins.append(rows)
        else:
            raise ComorphError(f"the NLP baseline does not know the inequality set '{s.name}'; add it to comorph.solve.nlp")
    return SymbolicConstraints(
        x, residuals, ca.vertcat(*bounded) if bounded else ca.SX(0, 1),
        np.concatenate(lower) if lower else np.zeros(0), np.concatenate(upper) if upper else np.zeros(0),
        variable_lower, variable_upper, ca.vertcat(*margins) if margins else ca.SX(0, 1),
    )


def nlp_options_for(mode: EditMode) -> NLPOptions:
    """The NLP that matches an edit mode: co-design (force) or motion only."""
    if mode is EditMode.PARAMETER:
        raise ComorphError("--solver ipopt minimises the peak actuator force; use it with --mode force or --mode motion")
    return NLPOptions(pin_design=mode is EditMode.MOTION)


def _stop_reason(status: str) -> NLPStopReason:
    if status == "Solve_Succeeded":
        return NLPStopReason.SOLVED
    if status == "Solved_To_Acceptable_Level":
        return NLPStopReason.ACCEPTABLE
    if status == "Maximum_Iterations_Exceeded":
        return NLPStopReason.ITERATION_LIMIT
    return NLPStopReason.FAILED


def solve_peak_force_nlp(problem: CoDesignProblem, x0: np.ndarray, options: NLPOptions = NLPOptions()) -> NLPResult:
    """Minimise the peak actuator force over the whole motion with IPOPT, from x0."""
    layout = problem.layout
    t_build = time.perf_counter()
    c = symbolic_constraints(problem)
    peak0 = problem.peak_actuator_force(x0)
    scale = max(peak0, 1e-9)  # objective t / peak0: order one at the start
    t = ca.SX.sym("t")
    # The forces at the nodes and those the dynamics need between them (problem/between_forces.py).
    tau = ca.vertcat(c.x[layout.tau_index.ravel().tolist()], *[between.expression(c.x) for between, _ in problem.between_force_sets()])
    n_tau, n_eq = tau.numel(), c.residuals.numel()
    g = ca.vertcat(c.residuals, c.bounded, tau - t, tau + t)
    margin = options.inequality_margin
    lbg = np.concatenate([np.zeros(n_eq), c.bounded_lower + margin, np.full(n_tau, -np.inf), np.zeros(n_tau)])
    ubg = np.concatenate([np.zeros(n_eq), c.bounded_upper - margin, np.zeros(n_tau), np.full(n_tau, np.inf)])
    lbx = np.concatenate([c.variable_lower, [0.0]])
    ubx = np.concatenate([c.variable_upper, [np.inf]])
    if options.pin_design:
        design = layout.design(x0)
        lbx[layout.design_index] = design
        ubx[layout.design_index] = design
    ipopt = {
        "print_level": options.print_level, "sb": "yes", "linear_solver": "mumps",
        "tol": options.tolerance, "constr_viol_tol": options.constraint_tolerance,
        "max_iter": options.max_iterations, "bound_relax_factor": 0.0,
    }
    solver = ca.nlpsol("peak_force", "ipopt", {"x": ca.vertcat(c.x, t), "f": t / scale, "g": g}, {"ipopt": ipopt, "print_time": False, "show_eval_warnings": False})
    # (Evaluation warnings off: IPOPT backs off from points where, e.g., a four-bar cannot close.)
    build_time = time.perf_counter() - t_build

    t_solve = time.perf_counter()
    start = np.concatenate([x0, [peak0]])
    solution = solver(x0=np.clip(start, lbx, ubx), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    solve_time = time.perf_counter() - t_solve
    stats = solver.stats()
    x = solution["x"].full().ravel()[: layout.size]
    status = str(stats.get("return_status", "unknown"))
    reason = _stop_reason(status)
    iterations = int(stats.get("iter_count", 0))
    message = f"IPOPT: {status} after {iterations} iterations in {solve_time:.3g} s"
    record = point_record(problem, x, 1, request="minimise the peak actuator force (IPOPT, epigraph form)", message=message, timings={"ipopt": solve_time, "set-up": build_time})
    return NLPResult(
        x=x, peak_actuator_force=record.peak_actuator_force, constraint_error=record.constraint_error,
        inequality_violation=record.inequality_violation, build_time=build_time, solve_time=solve_time,
        status=status, stop_reason=reason, iterations=iterations, message=message, history=[record],
    )
