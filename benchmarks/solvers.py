"""Edit loop against the monolithic NLP (IPOPT), and the paper's force rule against minimax.

    python benchmarks/solvers.py [--iterations 1000] [--large-iterations 100] [--repeats 3]

For every bundled example, co-design (design free) and motion only (design fixed), all from
the spec's initial point, in this process:
- the edit loop with the paper's rule (pin the peak force, ask for -1 %), comorph.optimize;
- the edit loop with the minimax step (every force within 1 % below the peak), comorph.solve.minimax;
- IPOPT on the whole problem, minimising the peak in epigraph form (comorph.solve.nlp);
- IPOPT started from the minimax result ("polish").
Every final point is re-checked (E and the worst inequality). Time to a peak is wall-clock from
the start of the run to the first accepted iteration at or below it.

Fair terms: every method's time excludes building its problem (comorph's CasADi functions from
the spec, IPOPT's symbolic NLP and solver set-up), each shown in its own column; and IPOPT keeps
the edit loop's inequality margins (INEQUALITY_MARGIN inside every bound that is not an equal
pair, variable bounds included), so both search the same feasible set. The methods run in turn,
`--repeats` times (once above LARGE_PROBLEM variables), and the tables give median times.
"""

from __future__ import annotations

# isort: off
import common  # noqa: F401  (first, before numpy: pins BLAS to one thread)
# isort: on

import argparse
import dataclasses
import time
from contextlib import contextmanager
from unittest import mock

import numpy as np

import comorph
import comorph.solve.nlp as nlp_module
from common import fmt_time, markdown_table, paper_spec, timed
from comorph import EditMode, OptimizeOptions
from comorph.examples import bundled_specs
from comorph.solve.edit_step import INEQUALITY_MARGIN
from comorph.solve.nlp import NLPOptions, solve_peak_force_nlp
from comorph.solve.optimize import optimize_minimax

LARGE_PROBLEM = 300  # variables; above this the edit loops run --large-iterations, once
WITHIN = 0.02  # "within 2 % of IPOPT's peak"


@contextmanager
def edit_loop_margins(margin: float = INEQUALITY_MARGIN):
    """IPOPT with the edit step's inequality margins. The edit step keeps every linearised
    inequality `margin` inside its bound, except rows of a variable whose bounds coincide
    (edit_step.inequality_margins); NLPOptions.inequality_margin does the same for the NLP's
    constraint rows (strokes, servo ranges, friction pyramids), but its variable bounds (joint
    limits, design and plan-scale bounds) have none. Here they are tightened by the same margin,
    by wrapping nlp.symbolic_constraints, as solve_peak_force_nlp has no option for it."""
    original = nlp_module.symbolic_constraints

    def tightened(problem):
        c = original(problem)
        movable = c.variable_lower != c.variable_upper
        lower = np.where(np.isfinite(c.variable_lower) & movable, c.variable_lower + margin, c.variable_lower)
        upper = np.where(np.isfinite(c.variable_upper) & movable, c.variable_upper - margin, c.variable_upper)
        return dataclasses.replace(c, variable_lower=lower, variable_upper=upper)

    with mock.patch.object(nlp_module, "symbolic_constraints", tightened):
        yield


def compare(problem, setup: float, mode: EditMode, iterations: int, polish: bool, repeats: int) -> dict:
    x0 = problem.initial_guess()
    options = OptimizeOptions(mode=mode, iterations=iterations, strategy=comorph.ForceStrategy.PAPER)
    nlp_options = NLPOptions(pin_design=mode is EditMode.MOTION, inequality_margin=INEQUALITY_MARGIN)
    runs = {"paper_rule": [], "minimax": [], "ipopt": [], "polish": []}
    for _ in range(repeats):  # in turn, so every method sees the same load on a shared machine
        runs["paper_rule"].append(timed(comorph.optimize, problem, x0, options))
        runs["minimax"].append(timed(optimize_minimax, problem, x0, options))
        with edit_loop_margins():
            runs["ipopt"].append(solve_peak_force_nlp(problem, x0, nlp_options))
            if polish:
                runs["polish"].append(solve_peak_force_nlp(problem, runs["minimax"][-1].result.x, nlp_options))
    return {"name": problem.robot.name, "problem": problem, "setup": setup, "x0": x0, "iterations": iterations, "repeats": repeats, **runs}


def _median(values) -> float | None:
    """Median of run times; None (never) if any run never got there (the runs are deterministic)."""
    values = list(values)
    return None if any(v is None for v in values) else float(np.median(values))


def _check(problem, x) -> tuple[str, str]:
    return f"{problem.constraint_error(x):.1e}", f"{problem.inequality_violation(x):.1e}"


def run(iterations: int = 1000, large_iterations: int = 100, repeats: int = 3) -> str:
    runs = []
    for spec_path in bundled_specs():
        t0 = time.perf_counter()
        problem = comorph.problem_from_spec(paper_spec(spec_path))
        x_probe = np.zeros(problem.layout.size)
        x_probe[problem.layout.design_index] = problem.robot.design_values
        problem.equalities.calc_diff(x_probe)  # the first evaluation includes CasADi's lazy set-up
        problem.inequalities.calc_diff(x_probe)
        setup = time.perf_counter() - t0
        small = problem.layout.size <= LARGE_PROBLEM
        # Above LARGE_PROBLEM variables: fewer iterations, co-design only, no polish, once (time budget).
        for mode in (EditMode.FORCE, EditMode.MOTION) if small else (EditMode.FORCE,):
            runs.append((mode, compare(problem, setup, mode, iterations if small else large_iterations, polish=small, repeats=repeats if small else 1)))

    rows = []
    for mode, c in runs:
        problem, ipopt = c["problem"], c["ipopt"][0]
        reference = ipopt.peak_actuator_force
        start = problem.peak_actuator_force(c["x0"])

        def relative(peak, reference=reference):
            return f"{100 * (peak - reference) / reference:+.1f} %"

        for label, timed_runs in (("edit loop, paper's rule", c["paper_rule"]), ("edit loop, minimax", c["minimax"])):
            x = timed_runs[0].result.x
            peak = problem.peak_actuator_force(x)
            rows.append([
                c["name"], mode.value, label, f"{start:.4g}", f"{peak:.4g}", relative(peak), *_check(problem, x), len(timed_runs[0].result.history),
                fmt_time(_median(r.total for r in timed_runs)), fmt_time(c["setup"]), fmt_time(_median(r.time_to(reference * (1 + WITHIN)) for r in timed_runs)),
            ])
        nlp_rows = [("IPOPT", c["ipopt"], [0.0] * len(c["ipopt"]))]
        if c["polish"]:
            nlp_rows.append(("IPOPT from the minimax result", c["polish"], [r.total for r in c["minimax"]]))
        for label, results, before in nlp_rows:
            result = results[0]
            rows.append([
                c["name"], mode.value, label, f"{start:.4g}", f"{result.peak_actuator_force:.4g}", relative(result.peak_actuator_force), *_check(problem, result.x),
                f"{result.iterations} (IPOPT)", fmt_time(_median(r.solve_time + b for r, b in zip(results, before))), fmt_time(_median(r.build_time for r in results)), f"{result.status}",
            ])
    versus = markdown_table(
        ["example", "mode", "method", "initial peak", "final peak", "vs IPOPT", "E", "worst violation", "iterations", "time (median, without set-up)", "set-up", f"time to IPOPT's peak +{WITHIN:.0%} (IPOPT: status)"],
        rows,
    )

    rows = []
    for mode, c in runs:
        problem = c["problem"]
        paper_rule, minimax = c["paper_rule"], c["minimax"]
        paper_peak = problem.peak_actuator_force(paper_rule[0].result.x)
        minimax_peak = problem.peak_actuator_force(minimax[0].result.x)
        for label, timed_runs, peak in (("paper's rule", paper_rule, paper_peak), ("minimax", minimax, minimax_peak)):
            result = timed_runs[0].result
            rows.append([
                c["name"], mode.value, label, f"{peak:.4g}", f"{100 * (peak - paper_peak) / paper_peak:+.1f} %", len(result.history), fmt_time(_median(r.total for r in timed_runs)),
                fmt_time(_median(r.time_to(paper_peak) for r in timed_runs)), result.stop_reason.value,
            ])
    strategies = markdown_table(["example", "mode", "strategy", "final peak", "vs paper's rule", "iterations", "time", "time to the paper rule's final peak", "stop"], rows)
    limits = sorted({c["iterations"] for _, c in runs})
    note = (
        f"Iteration limits: {', '.join(str(n) for n in limits)} (the paper's 1000 on the arms; a reduced count above {LARGE_PROBLEM} variables, "
        "where only co-design runs, once, and IPOPT is not re-started from the minimax result, to keep the whole benchmark within budget). "
        f"Every method ran {repeats} times in turn on the arms (median times). Peaks in N (linear actuators) or N m (servos). E = sum of squared "
        "residuals, worst violation = largest inequality violation, both re-evaluated at the final point. "
        "Same terms for both: times exclude building the problem (set-up column: comorph's symbolic problem from the spec with its first "
        "evaluation, shared by both edit loops and modes; IPOPT's symbolic NLP and solver set-up); the polish row adds the minimax run's time. "
        f"IPOPT keeps the edit loop's inequality margins: every bound that is not an equal pair, joint limits and design bounds included, "
        f"{INEQUALITY_MARGIN:g} inside (m, rad or N), as the edit step keeps its linearised inequalities."
    )
    return f"{note}\n\n### IPOPT against the edit loop\n\n{versus}\n\n### Force-driven strategies: the paper's rule against minimax\n\n{strategies}\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=1000)
    parser.add_argument("--large-iterations", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(run(args.iterations, args.large_iterations, args.repeats))


if __name__ == "__main__":
    main()
