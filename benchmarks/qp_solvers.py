"""The edit step's QP solved by each solver on the same steps, side by side in one process.

    python benchmarks/qp_solvers.py [--steps 20]

For every bundled example: run a short force-driven optimisation, and at each accepted point
time solve_edit_step with the active-set solver (sparse KKT, the default) and with ProxQP,
Clarabel and OSQP through qpsolvers; report median times, their ratio to ProxQP and the
largest difference of the steps to the active-set one (they solve the same strictly convex QP).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import comorph
from comorph.examples import bundled_specs
from comorph.solve import ForceDriven, Linearization, QPSolver, solve_edit_step


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20)
    args = parser.parse_args()
    solvers = [QPSolver.ACTIVE_SET, QPSolver.PROXQP, QPSolver.CLARABEL, QPSolver.OSQP]
    print("| example | variables | " + " | ".join(f"{s.value} median (ms)" for s in solvers) + " | ProxQP / active-set | max step difference |")
    print("|---" * (len(solvers) + 4) + "|")
    for path in bundled_specs():
        problem = comorph.problem_from_spec(comorph.with_transcription(comorph.load_spec(path), comorph.Transcription.FRAMES))
        x = problem.initial_guess()
        times = {s: [] for s in solvers}
        failures = {s: 0 for s in solvers}
        difference = 0.0
        for _ in range(args.steps):
            lin = Linearization.at(problem, x)
            request = ForceDriven().request(problem, x)
            steps = {}
            for solver in solvers:
                t0 = time.perf_counter()
                steps[solver] = solve_edit_step(problem, lin, request, solver=solver)
                times[solver].append(time.perf_counter() - t0)
            reference = steps[QPSolver.ACTIVE_SET]
            if reference.dx is None:
                break
            for solver in solvers:  # a solver that found less of the step than the active set failed it
                failures[solver] += int(steps[solver].dx is None or steps[solver].fraction < reference.fraction)
            for solver in (QPSolver.PROXQP, QPSolver.CLARABEL):
                if steps[solver].dx is not None and steps[solver].fraction == reference.fraction:
                    difference = max(difference, float(np.abs(steps[solver].dx - reference.dx).max()))
            x = comorph.retract(problem, x + reference.dx)
        medians = {s: 1e3 * float(np.median(t)) for s, t in times.items()}
        cells = " | ".join(f"{medians[s]:.2f}" + (f" ({failures[s]} failed)" if failures[s] else "") for s in solvers)
        print(f"| {path.parent.name}/{path.name} | {problem.layout.size} | {cells} | {medians[QPSolver.PROXQP] / medians[QPSolver.ACTIVE_SET]:.1f}x | {difference:.1e} |")


if __name__ == "__main__":
    main()
