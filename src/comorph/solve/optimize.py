"""Algorithm 1 of the paper: repeated edit steps, each retracted and checked, until a stop rule."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import numpy as np
from qpsolvers.exceptions import QPError

from comorph.errors import ComorphError, printable
from comorph.problem.problem import CoDesignProblem
from comorph.solve.edit_step import EditStep, Linearization
from comorph.solve.objective_step import broken_bound, measure_text, objective_name, objective_value, resolved_objective
from comorph.solve.options import EditMode, ForceStrategy, IterationRecord, ObjectiveOptions, OptimizeOptions, OptimizeResult, StopReason, effort_text
from comorph.solve.retraction import retract
from comorph.solve.strategies import make_strategy

# What a numerical failure inside one trial step raises (an SVD that does not converge, a
# factorisation with a zero pivot (SciPy's RuntimeError), a NaN handed to SciPy (ValueError), an
# overflow, a QP solver's own error): the step failed, and is halved like any other.
NUMERICAL_FAILURES = (np.linalg.LinAlgError, ArithmeticError, RuntimeError, ValueError, QPError)


def point_record(problem: CoDesignProblem, x: np.ndarray, iteration: int, request: str = "", fraction: float = 1.0, message: str = "", timings=None) -> IterationRecord:
    peak = problem.peak(x)
    return IterationRecord(
        iteration=iteration,
        request=request,
        fraction=fraction,
        status="full" if fraction >= 1.0 else "partial",
        message=message,
        peak_actuator_force=peak.force,
        peak_actuator=problem.robot.actuator_names[peak.actuator],
        peak_frame=peak.frame,
        constraint_error=problem.constraint_error(x),
        inequality_violation=problem.inequality_violation(x),
        design=problem.design_dict(x),
        timings=timings or {},
        objectives=problem.objective_values(x),
    )


def stop_message(request: str, why: str) -> str:
    """Why the last iteration found no step, as a sentence: what it asked for, and what happened."""
    return f"The last step asked for {request}; {why}."


def check_starting_point(problem: CoDesignProblem, x0: np.ndarray, options: OptimizeOptions) -> ObjectiveOptions:
    """Refuse a start off the manifold (every accepted point must be valid, the first one too) or,
    in force and motion modes, past a bound of the objective; returns the objective of the run."""
    objective = resolved_objective(problem, x0, options.objective)
    make_strategy(options.mode, problem, options.parameter, options.delta, options.rate, options.strategy, objective)  # options make sense
    error, violation = problem.constraint_error(x0), problem.inequality_violation(x0)
    if error > options.error_threshold or violation > options.inequality_tolerance:
        raise ComorphError(
            f"the starting point violates the constraints (E = {error:.3g}, worst: "
            f"{problem.tightest_inequality(x0)}); re-create it from the spec"
        )
    broken = broken_bound(problem, x0, objective) if options.mode is not EditMode.PARAMETER else ""
    if broken:
        term = next(t for t, b in objective.bounds.items() if not problem.measures.value(x0, t) <= b)
        raise ComorphError(f"objective.bounds.{term}: at the start {broken}; raise the bound, or start from a point within it (--from-run)")
    return objective


def optimize(
    problem: CoDesignProblem,
    x0: np.ndarray,
    options: OptimizeOptions = OptimizeOptions(),
    on_iteration: Callable[[IterationRecord, np.ndarray], None] | None = None,
    after: IterationRecord | None = None,
) -> OptimizeResult:
    """Run edit steps from x0; every accepted point is retracted and re-checked before it counts. In
    force and motion modes a step counts only if the objective (options.objective, else the spec's)
    falls and every bound of it holds. `after`: the last record of the run this one continues
    (a resumed run), whose step the first iteration starts from."""
    objective = check_starting_point(problem, x0, options)
    strategy = make_strategy(options.mode, problem, options.parameter, options.delta, options.rate, options.strategy, objective)
    x = x0.copy()
    history: list[IterationRecord] = []
    stiffness, scale = next_start(after.design_stiffness, after.scale) if after is not None else (1.0, 1.0)
    for iteration in range(1, options.iterations + 1):
        request = strategy.request(problem, x)
        outcome = take_step(problem, x, request, options, objective, design_stiffness=stiffness, start_scale=scale)
        if outcome.x is None:
            return OptimizeResult(x0, x, history, outcome.failure, stop_message(request.description, outcome.message))
        stiffness, scale = next_start(outcome.design_stiffness, outcome.scale)
        x = outcome.x
        record = point_record(problem, x, iteration, request.description, outcome.fraction, outcome.message, outcome.timings)
        record = dataclasses.replace(record, design_stiffness=outcome.design_stiffness, scale=outcome.scale)
        history.append(record)
        if on_iteration is not None:
            on_iteration(record, x)
        if outcome.fraction < options.min_fraction:
            return OptimizeResult(x0, x, history, StopReason.STALLED, stop_message(request.description, f"only {outcome.fraction:.1%} of it was possible, limited by {outcome.limit}"))
    return OptimizeResult(x0, x, history, StopReason.ITERATION_LIMIT, "")


@dataclasses.dataclass
class StepOutcome:
    """One iteration of Algorithm 1 from a point: the accepted point, or why there is none."""

    x: np.ndarray | None  # retracted and re-checked (E and inequalities); None when no step was accepted
    fraction: float  # share of the request made
    message: str  # the accepted step's message, or why no step was accepted
    failure: StopReason | None  # None when a step was accepted
    limit: str  # the tightest inequality after a partial step ('' after a full one)
    timings: dict
    design_stiffness: float = 1.0  # the design weights' multiplier of the accepted step (see take_step)
    scale: float = 1.0  # the share of the request the accepted step was solved for


# Design stiffness: how much dearer than the user's weights design changes are made in a step whose
# retraction failed. A least-norm step finds design changes cheap (a metre costs as much as 10 N of
# force with the default weights), so on a heavy robot it moves attachment points by centimetres
# for a 1 % cut, and the curvature of the dynamics in the design defeats the retraction; halving
# the step then shrinks the motion and force changes too, which were fine. A stiffer design keeps
# the step's share and moves the robot less (Levenberg-Marquardt on the design block); the
# stiffness is relaxed again after steps that need none.
STIFFNESS_FACTOR = 10.0
MAX_DESIGN_STIFFNESS = 1e4


def next_start(design_stiffness: float, scale: float) -> tuple[float, float]:
    """The stiffness and share the next iteration starts from, after a step accepted with these:
    a tenth of the stiffness (at least 1) and twice the share (up to all of it). A step that needed
    halving then costs one or two retractions, not a fresh descent from the full request."""
    return max(1.0, design_stiffness / STIFFNESS_FACTOR), min(1.0, 2.0 * scale)


def take_step(
    problem: CoDesignProblem, x: np.ndarray, request, options: OptimizeOptions, objective: ObjectiveOptions, lin: Linearization | None = None, design_stiffness: float = 1.0,
    start_scale: float = 1.0,
) -> StepOutcome:
    """One iteration of Algorithm 1 for `request` at x: the step, retracted, re-checked against
    the error threshold and the inequality tolerance; where the retraction fails, the same share
    is tried again with the design STIFFNESS_FACTOR times stiffer (up to MAX_DESIGN_STIFFNESS), and
    only then halved, until a step passes (a descent request must also lower the objective, and in
    force and motion modes keep its bounds). A rejected step never replaces x. `objective`:
    check_starting_point's; `lin`: the linearisation at x when the caller has it already (the
    editor computes it while the user looks); `design_stiffness` and `start_scale`: the design
    weights' multiplier and the share of the request to start from (optimize carries them over)."""
    lowered = options.mode is not EditMode.PARAMETER  # a parameter edit lowers nothing and keeps no bound
    t0 = time.perf_counter()
    lin = lin or Linearization.at(problem, x)
    timings = {"jacobian": time.perf_counter() - t0, "qp": 0.0, "retraction": 0.0}
    scale, accepted, failure = start_scale, None, StopReason.UNREACHABLE
    message = ""
    peak = problem.peak(x)
    unit = problem.robot.actuators[peak.actuator].unit
    before = objective_value(problem, x, objective)
    stiffness = design_stiffness
    while scale >= options.min_fraction:
        t0 = time.perf_counter()
        weights = dataclasses.replace(options.weights, design=options.weights.design * stiffness)
        try:
            step = request.solve(problem, lin, x, scale, weights, options.solver)
        except NUMERICAL_FAILURES as error:
            step = EditStep(None, 0.0, True, f"the QP failed ({_describe(error)})")
        timings["qp"] += time.perf_counter() - t0
        if not step.reachable:
            failure, message = StopReason.UNREACHABLE, f"{step.message}; the tightest limit now: {problem.tightest_inequality(x)}"
            break
        if step.dx is None:  # the QP solver failed on a reachable request: try half of it
            failure, message = StopReason.SOLVER_FAILED, f"{step.message}, down to {scale:.1%} of it"
            scale /= 2.0
            continue
        t0 = time.perf_counter()
        trial = _tried(problem, x, step.dx, options, objective, before, lowered, request.descent)
        corrected = False
        if not trial.accepted and not trial.failed and step.corrected is not None:  # rejected: the step corrected to second order, before a smaller one
            dx = step.corrected()
            if dx is not step.dx:
                trial, corrected = _tried(problem, x, dx, options, objective, before, lowered, request.descent), True
        timings["retraction"] += time.perf_counter() - t0
        candidate, error, violation, failed, valid, after, broken = trial.candidate, trial.error, trial.violation, trial.failed, trial.valid, trial.after, trial.broken
        if failed:
            failure, message = StopReason.ERROR_THRESHOLD, f"the retraction failed ({failed}) at {scale:.3g} of the request"
            scale, stiffness = _smaller_step(scale, stiffness, design_stiffness, problem, options)
            continue
        if trial.accepted:
            accepted = (candidate, scale * step.fraction, step.message + (" (corrected to second order)" if corrected else ""))
            break
        if valid:  # a descent request whose objective did not fall, or a bound broken: the steps shrink below use
            failure = StopReason.STALLED
            outcome = broken or _no_fall(problem, objective, before, after, unit)
            message = f"even {scale:.1%} of it (the smallest step tried) {outcome}"
        else:
            failure = StopReason.ERROR_THRESHOLD
            broken = f"a limit is exceeded by {violation:.2g}" if violation > options.inequality_tolerance else f"the dynamics and the task are off by E = {error:.2g} (at most {options.error_threshold:g} is allowed)"
            message = f"after even {scale:.1%} of it the motion could not be pulled back onto the constraints: {broken}; the tightest limit: {problem.tightest_inequality(candidate)}"
            scale, stiffness = _smaller_step(scale, stiffness, design_stiffness, problem, options)
            continue
        scale /= 2.0  # valid, but the objective did not fall or a bound broke: a stiffer design would not help
    if accepted is None:
        return StepOutcome(None, 0.0, message, failure, "", timings, stiffness, scale)
    candidate, fraction, step_message = accepted
    if scale < start_scale:
        step_message = f"retraction failed for larger steps (their motion could not be made valid again); took {fraction:.1%} of the requested change"
    elif start_scale < 1.0:
        step_message = f"took {fraction:.1%} of the requested change, twice the last iteration's share (it needed a smaller step)"
    if stiffness > 1.0:
        step_message += f" (design changes {stiffness:g}x dearer in the step, so its retraction holds)"
    limit = problem.tightest_inequality(candidate) if fraction < 1.0 else ""
    if limit:
        step_message += f"; limited by {limit}"
    return StepOutcome(candidate, fraction, step_message, None, limit, timings, stiffness, scale)


@dataclasses.dataclass(frozen=True)
class Trial:
    """A step's retracted point and its checks."""

    candidate: np.ndarray
    error: float  # E after the retraction
    violation: float  # worst inequality violation after it
    failed: str  # what failed numerically ('' if nothing)
    valid: bool  # E and violation within the run's tolerances
    after: float  # the objective there
    broken: str  # a bound of the objective it breaks ('' if none)
    accepted: bool


def _tried(problem: CoDesignProblem, x: np.ndarray, dx: np.ndarray, options: OptimizeOptions, objective: ObjectiveOptions, before: float, lowered: bool, descent: bool) -> Trial:
    """x + dx retracted and checked: accepted when valid, within the objective's bounds (force and
    motion modes) and, for a descent request, with a lower objective than `before`."""
    candidate, error, violation, failed = _retracted(problem, x + dx)
    if failed:
        return Trial(candidate, error, violation, failed, False, np.inf, "", False)
    valid = error <= options.error_threshold and violation <= options.inequality_tolerance
    after = objective_value(problem, candidate, objective)
    broken = broken_bound(problem, candidate, objective) if valid and lowered else ""
    return Trial(candidate, error, violation, "", valid, after, broken, valid and not broken and (not descent or after < before))


def _smaller_step(scale: float, stiffness: float, start_stiffness: float, problem: CoDesignProblem, options: OptimizeOptions) -> tuple[float, float]:
    """After a failed retraction: the same share with a stiffer design, or else half the share
    from the iteration's first stiffness again (a smaller step may need the design's freedom)."""
    # Only a descent moves the design at will; a parameter edit's share is the user's request.
    design_moves = problem.layout.n_design > 0 and options.mode not in (EditMode.MOTION, EditMode.PARAMETER)
    if design_moves and stiffness < MAX_DESIGN_STIFFNESS:
        return scale, stiffness * STIFFNESS_FACTOR
    return scale / 2.0, start_stiffness


def _no_fall(problem: CoDesignProblem, objective: ObjectiveOptions, before: float, after: float, peak_unit: str) -> str:
    """What a step that did not lower the objective did, in words."""
    if objective.kind.value == "peak":
        was, now = effort_text(before, peak_unit), effort_text(after, peak_unit)
        return f"did not lower the {was} peak" if now == was else f"left the peak at {now} (it was {was})"
    name, kind = objective_name(problem, objective.kind), objective.kind.value
    was, now = measure_text(problem, kind, before), measure_text(problem, kind, after)
    return f"did not lower the {was} {name}" if now == was else f"left the {name} at {now} (it was {was})"


def _retracted(problem: CoDesignProblem, x: np.ndarray) -> tuple[np.ndarray, float, float, str]:
    """The retraction of x with its E and worst inequality violation, and what failed ('' if
    nothing): a numerical failure or a non-finite point is a failed step, not the end of the run."""
    try:
        with np.errstate(all="ignore"):
            candidate = retract(problem, x)
            error, violation = problem.constraint_error(candidate), problem.inequality_violation(candidate)
    except NUMERICAL_FAILURES as failure:
        return x, np.inf, np.inf, _describe(failure)
    if not (np.all(np.isfinite(candidate)) and np.isfinite(error) and np.isfinite(violation)):
        return candidate, np.inf, np.inf, "a value is not finite"
    return candidate, error, violation, ""


def _describe(error: Exception) -> str:
    return f"{type(error).__name__}: {printable(str(error))}"  # CasADi's messages run over several lines


def optimize_minimax(
    problem: CoDesignProblem,
    x0: np.ndarray,
    options: OptimizeOptions = OptimizeOptions(),
    on_iteration: Callable[[IterationRecord, np.ndarray], None] | None = None,
) -> OptimizeResult:
    """Algorithm 1 with minimax steps (the same loop as optimize, ForceStrategy.MINIMAX)."""
    if options.mode is EditMode.PARAMETER:
        raise ComorphError("the minimax strategy lowers the peak force; use it with mode force or motion")
    return optimize(problem, x0, dataclasses.replace(options, strategy=ForceStrategy.MINIMAX), on_iteration)
