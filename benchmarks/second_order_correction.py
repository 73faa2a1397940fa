"""The minimax step with and without its second-order correction, side by side in one process.

    python benchmarks/second_order_correction.py [--iterations 1000] [--rounds 1] [--example manipulator] [--write]

For each example (the arms: the quick start's manipulator, the four-bar arm, the UR5 from its
URDF with a 3 kg payload), `comorph.optimize` (minimax, the default) runs from the start
`Run.from_spec` gives, once with the correction (solve/minimax.py, SECOND_ORDER_CORRECTIONS) and
once without it (0 corrections: a failed step is only shrunk, as before), in turn, `--rounds`
times. Reported: the final peak (the run's own measure, the peak over the nodes and the check
points between them), the iterations until the run stopped, the whole run's time, the time per
iteration and the time each run took to reach the uncorrected run's final peak.

`--write` puts the section into benchmarks/RESULTS.md in place of its old one.
"""

from __future__ import annotations

# isort: off
import common  # noqa: F401  (first, before numpy: pins BLAS to one thread)
# isort: on

import argparse
import statistics
import time
from datetime import UTC, datetime
from pathlib import Path

import comorph
import comorph.solve.minimax as minimax
from collocation_scaling import write_section
from common import fmt_time, machine_description, markdown_table, timed
from comorph.examples import bundled_spec

ROOT = Path(__file__).resolve().parent.parent
SECTION = "Second-order correction of the minimax step"


def ur5_spec() -> comorph.Spec:
    """The UR5 example's spec, imported from its URDF and overlay (`comorph import-urdf`)."""
    from comorph.model.urdf_import import imported

    folder = ROOT / "examples" / "ur5_payload" / "ur5"
    return imported(folder / "ur5_robot.urdf", folder / "overlay.yaml").spec


EXAMPLES = {
    "manipulator": lambda: bundled_spec("manipulator_linear"),
    "four-bar arm": lambda: bundled_spec("fourbar_arm"),
    "UR5, 3 kg": ur5_spec,
}


def run(example: str, iterations: int, rounds: int) -> list[list]:
    start = comorph.Run.from_spec(EXAMPLES[example]())
    problem, x0 = start.problem, start.x
    options = comorph.OptimizeOptions(iterations=iterations)
    default = minimax.SECOND_ORDER_CORRECTIONS
    runs = {"corrected": [], "first order": []}
    for _ in range(rounds):
        for label, corrections in (("corrected", default), ("first order", 0)):
            minimax.SECOND_ORDER_CORRECTIONS = corrections
            try:
                runs[label].append(timed(comorph.optimize, problem, x0, options))
            finally:
                minimax.SECOND_ORDER_CORRECTIONS = default
    reference = statistics.median(float(r.peaks[-1]) if r.peaks.size else problem.peak(x0).force for r in runs["first order"])
    rows = []
    for label, timed_runs in runs.items():
        r = timed_runs[len(timed_runs) // 2]  # a middle run of each, whole
        count = len(r.result.history)
        final = float(r.peaks[-1]) if r.peaks.size else problem.peak(x0).force
        rows.append([
            example, label, f"{problem.peak(x0).force:.4g} → {final:.4g}", count,
            fmt_time(r.total), fmt_time(r.total / max(1, count)), fmt_time(r.time_to(reference * (1 + 1e-9))), r.result.stop_reason.value,
        ])
    return rows


def body(iterations: int, rounds: int, examples: list[str]) -> str:
    rows = [row for example in examples for row in run(example, iterations, rounds)]
    header = (
        f"`python benchmarks/second_order_correction.py --iterations {iterations} --rounds {rounds} --write`, "
        f"{datetime.now(UTC).strftime('%Y-%m-%d %H:%M UTC')}; {machine_description()}. {__doc__.split(chr(10) + chr(10))[2].replace(chr(10), ' ')}\n\n"
    )
    table = markdown_table(
        ["example", "step", "peak, start → final", "iterations", "run", "per iteration", "time to the first-order run's final peak", "stop"], rows
    )
    return header + table + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=1000)
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--example", choices=list(EXAMPLES), action="append", help="this example only (repeatable; default: all)")
    parser.add_argument("--write", action="store_true", help="put the section into benchmarks/RESULTS.md (replacing the old one)")
    args = parser.parse_args()
    t0 = time.perf_counter()
    text = body(args.iterations, args.rounds, args.example or list(EXAMPLES))
    print(f"## {SECTION}\n\n{text}")
    if args.write:
        print(f"wrote {write_section(SECTION, text, time.perf_counter() - t0)}")


if __name__ == "__main__":
    main()
