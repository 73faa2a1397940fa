"""The paper's Table 2 on the bundled manipulator: initial, motion-, design-optimised, length-edited.

    python benchmarks/table2_manipulator.py [--iterations 1000]

Motion-only and force-driven co-design each run from the spec's initial point; the length
edit starts from the co-designed result and lengthens link 1 by 1 mm per step until a stop
rule (as the second half of the paper's Figure 7). Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import time

import comorph
from comorph import EditMode, OptimizeOptions
from comorph.examples import bundled_spec


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=1000)
    args = parser.parse_args()
    problem = comorph.problem_from_spec(comorph.load_spec(bundled_spec("manipulator_linear")))
    x0 = problem.initial_guess()
    rows = [("Initial", x0, 0, "", 0.0)]
    for label, options, start in [
        ("Motion optimised", OptimizeOptions(mode=EditMode.MOTION, iterations=args.iterations), "initial"),
        ("Design optimised", OptimizeOptions(mode=EditMode.FORCE, iterations=args.iterations), "initial"),
        ("Length edited (link 1 +1 mm/step)", OptimizeOptions(mode=EditMode.PARAMETER, parameter="link1_length", delta=0.001, iterations=args.iterations), "design"),
    ]:
        x_start = x0 if start == "initial" else rows[2][1]
        t0 = time.perf_counter()
        result = comorph.optimize(problem, x_start, options)
        rows.append((label, result.x, len(result.history), result.stop_reason.value, time.perf_counter() - t0))

    names = problem.robot.parameter_names
    print("| design | " + " | ".join(names) + " | peak force (N) | critical | change | iterations | stop | time (s) |")
    print("|---" * (len(names) + 7) + "|")
    peak0 = problem.peak_actuator_force(x0)[0]
    for label, x, iterations, stop, seconds in rows:
        design = problem.design_dict(x)
        peak, frame, actuator = problem.peak_actuator_force(x)
        assert problem.constraint_error(x) <= 1e-6 and problem.inequality_violation(x) <= 1e-9
        cells = " | ".join(f"{100 * design[n]:.1f}" for n in names)
        change = f"{100 * (peak - peak0) / peak0:+.1f} %"
        print(f"| {label} | {cells} | {peak:.1f} | {problem.robot.actuator_names[actuator]} | {change} | {iterations} | {stop} | {seconds:.1f} |")
    print("\nDesign parameters in cm. Every row re-checked: E <= 1e-6, no inequality violated.")


if __name__ == "__main__":
    main()
