"""The paper's result tables: Table 2 (manipulator), Table 3 (four-bar arm), Table 5 (small quadruped).

    python benchmarks/paper_tables.py [--example manipulator_linear|fourbar_arm|quadruped_servo|all] [--iterations 1000]

Rows: initial; motion optimised (design pinned); design optimised (force-driven co-design),
each from the spec's initial point; for the manipulator also the length edit of Table 2,
which starts from the co-designed result and lengthens link 1 by 1 mm per step until a stop
rule (the second half of the paper's Figure 7). Every row is re-checked against all
constraints before it is printed. Prints Markdown tables.
"""

from __future__ import annotations

import argparse
import time

import comorph
from comorph import EditMode, ForceStrategy, OptimizeOptions
from comorph.examples import bundled_spec
from comorph.record.run_record import loop_closure_error

EXAMPLES = ["manipulator_linear", "fourbar_arm", "quadruped_servo"]
LENGTH_EDITS = {"manipulator_linear": ("link1_length", 0.001)}
# The spec of the paper's own task where the example's default is another (the servo quadruped's
# default walk is made for continuous time: 4 s, four-foot support; the paper's takes 2 s).
PAPER_TASKS = {"quadruped_servo": "paper.yaml"}


def table(example: str, iterations: int) -> str:
    problem = comorph.problem_from_spec(comorph.with_transcription(comorph.load_spec(bundled_spec(example, PAPER_TASKS.get(example, "spec.yaml"))), comorph.Transcription.FRAMES))
    x0 = problem.initial_guess()
    rows = [("Initial", x0, 0, "", 0.0)]
    runs = [
        ("Motion optimised", OptimizeOptions(mode=EditMode.MOTION, iterations=iterations, strategy=ForceStrategy.PAPER), None),
        ("Design optimised", OptimizeOptions(mode=EditMode.FORCE, iterations=iterations, strategy=ForceStrategy.PAPER), None),
    ]
    if example in LENGTH_EDITS:
        name, delta = LENGTH_EDITS[example]
        runs.append((f"Length edited ({name} {1000 * delta:+g} mm/step)", OptimizeOptions(mode=EditMode.PARAMETER, parameter=name, delta=delta, iterations=iterations), "Design optimised"))
    for label, options, start in runs:
        x_start = x0 if start is None else next(r[1] for r in rows if r[0] == start)
        t0 = time.perf_counter()
        result = comorph.optimize(problem, x_start, options)
        rows.append((label, result.x, len(result.history), result.stop_reason.value, time.perf_counter() - t0))

    names = problem.robot.parameter_names
    lines = [f"### {example}", "", "| design | " + " | ".join(names) + " | peak (N or N·m) | critical | change | iterations | stop | time (s) |", "|---" * (len(names) + 7) + "|"]
    peak0 = problem.peak_actuator_force(x0)
    for label, x, count, stop, seconds in rows:
        assert problem.constraint_error(x) <= 1e-6 and problem.inequality_violation(x) <= 1e-9 and loop_closure_error(problem, x) <= 1e-9
        design = problem.design_dict(x)
        peak, _, actuator = problem.peak(x)
        cells = " | ".join(f"{100 * design[n]:.1f}" for n in names)
        change = f"{100 * (peak - peak0) / peak0:+.1f} %"
        lines.append(f"| {label} | {cells} | {peak:.2f} | {problem.robot.actuator_names[actuator]} | {change} | {count} | {stop} | {seconds:.1f} |")
    groups = problem.robot.spec.actuator_groups
    if groups:
        lines += ["", "| design | " + " | ".join(f"peak {g}" for g in groups) + " |", "|---" * (len(groups) + 1) + "|"]
        lines += [f"| {label} | " + " | ".join(f"{v:.3f}" for v in problem.peak_per_group(x).values()) + " |" for label, x, *_ in rows]
    lines += ["", "Design parameters in cm. Every row re-checked: E <= 1e-6, no inequality violated, every loop closed to 1e-9.", ""]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--example", default="all", choices=["all", *EXAMPLES])
    parser.add_argument("--iterations", type=int, default=1000)
    args = parser.parse_args()
    examples = EXAMPLES if args.example == "all" else [args.example]
    for example in examples:
        print(table(example, args.iterations))


if __name__ == "__main__":
    main()
