"""Each objective lowered on one example from the same start, with what the others did meanwhile.

    python benchmarks/objectives.py [--spec SPEC] [--iterations 100]

Runs force-driven co-design (default strategy) once per objective: the peak (minimax), the rms
force, the positive work, the mass, a weighted sum (peak + 10 x mass, each divided by its start)
and an epsilon-constraint (the rms lowered with the mass and the peak held at most their start),
and prints a Markdown table of every objective's start and end, the iterations, why it stopped
and the wall-clock time of the run (this machine, whatever else runs on it).
"""

from __future__ import annotations

# isort: off
import common  # (first, before numpy: pins BLAS to one thread)
# isort: on

import argparse
import time

import comorph
from comorph import ObjectiveKind, ObjectiveOptions, OptimizeOptions
from comorph.solve.objective_step import measure_text

TERMS = ("peak", "rms", "work", "mass")


def objectives_of(start: dict) -> dict[str, ObjectiveOptions]:
    return {
        "peak": ObjectiveOptions(ObjectiveKind.PEAK),
        "rms": ObjectiveOptions(ObjectiveKind.RMS),
        "work": ObjectiveOptions(ObjectiveKind.WORK),
        "mass": ObjectiveOptions(ObjectiveKind.MASS),
        "peak + 10 mass": ObjectiveOptions(ObjectiveKind.WEIGHTED, weights={"peak": 1.0, "mass": 10.0}),
        "rms, mass and peak at most their start": ObjectiveOptions(ObjectiveKind.RMS, bounds={"mass": start["mass"], "peak": start["peak"]}),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spec", default=str(comorph.bundled_spec("manipulator_linear")))
    parser.add_argument("--iterations", type=int, default=100)
    arguments = parser.parse_args()
    run = comorph.Run.from_spec(arguments.spec)
    problem, x0 = run.problem, run.x.copy()
    start = problem.objective_values(x0)
    print(common.machine_description())
    print(f"{problem.robot.name}: {problem.layout.size} variables; start: " + ", ".join(f"{t} {measure_text(problem, t, start[t])}" for t in TERMS))
    rows = []
    for name, objective in objectives_of(start).items():
        began = time.perf_counter()
        result = comorph.optimize(problem, x0, OptimizeOptions(iterations=arguments.iterations, objective=objective))
        seconds = time.perf_counter() - began
        end = problem.objective_values(result.x)
        cells = [f"{measure_text(problem, t, start[t])} → {measure_text(problem, t, end[t])} ({100 * (end[t] / start[t] - 1):+.0f} %)" for t in TERMS]
        rows.append([name, *cells, len(result.history), result.stop_reason.value, f"{seconds:.1f} s"])
    print(common.markdown_table(["lowered", "peak", "rms", "positive work", "mass", "iterations", "stopped", "time"], rows))


if __name__ == "__main__":
    main()
