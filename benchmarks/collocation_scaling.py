"""Does an edit iteration grow linearly with the number of collocation points?

Two tables, measured in this one process with BLAS pinned to one thread:

1. Growth: the manipulator and the servo quadruped in the Hermite transcription at 1x, 2x, 4x and
   8x the default collocation points per interval (3, 6, 12, 24), each timed from a valid point
   (the initial motion after the restoration `Run.from_spec` does), interleaved in rounds (every
   size in turn), median per size, and time ~ nodes^k fitted over the sizes whose iterations were
   accepted. The servo quadruped walks its bundled continuous-time walk (spec.yaml: 4 s, a third
   of every foot's slot on four feet, com_margin 0.01), at the points per interval given here.
2. Before and after: every single-task bundled example in the paper's frame transcription and in
   the Hermite one (3 points per interval), interleaved, one iteration repeated at the initial
   motion; a legged example whose own task has no Hermite start gets the README's continuous-time
   task (HERMITE_TASKS; the table says which, and whether its start is valid).

An iteration is one of comorph.optimize's (minimax, the default): the linearisation, the QP
solve(s) and the retraction(s), from its record's timings. A size whose first iteration fails (no
step accepted) is timed once as a whole and named with its stop message.

    python benchmarks/collocation_scaling.py [growth|comparison] [--rounds 2] [--write]

`--write` puts each table's section into benchmarks/RESULTS.md in place of its old one (run_all.py
writes both along with every other section).
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

# isort: off
import common  # noqa: F401  (first, before numpy: pins BLAS to one thread)
# isort: on

import argparse
import dataclasses
import time
from datetime import UTC, datetime

import numpy as np
import yaml

import comorph
from common import BENCHMARKS, iteration_time, machine_description, markdown_table
from comorph import OptimizeOptions
from comorph.model.robot import build_robot
from comorph.plan.from_spec import plan_from_spec
from comorph.problem.problem import CoDesignProblem
from comorph.solve.edit_step import Linearization, StepWeights
from comorph.solve.minimax import solve_minimax_step
from comorph.solve.restoration import is_valid_start, restore_feasibility
from comorph.solve.retraction import retract
from comorph.spec import MAX_COLLOCATION

SECTION = "Iteration cost against collocation points (Hermite transcription)"
COMPARISON_SECTION = "Iteration time in the frame and the Hermite transcription, every example"
POINTS = [3, 6, 12, 24]
SCALING_EXAMPLES = {"manipulator": ("manipulator_linear", "spec.yaml"), "servo quadruped": ("quadruped_servo", "spec.yaml")}
PARTS = ("jacobian", "qp", "retraction")
# Iterations per round: many on the small problems, one above LARGE variables (a legged iteration
# at 24 points per interval takes minutes here).
SMALL_ITERATIONS, LARGE_ITERATIONS, LARGE = 10, 3, 1000


def problem_with(path: Path, transcription: str, points: int = 3) -> CoDesignProblem:
    """The example's problem in `transcription`. The plan gets `points` per interval directly:
    24 is above the spec's limit (MAX_COLLOCATION, which bounds what a spec may ask for, not what
    the problem can be built with)."""
    data = yaml.safe_load(path.read_text())
    data["task"].update(transcription=transcription, collocation=min(points, MAX_COLLOCATION))
    spec = comorph.parse_spec(data, directory=path.parent)
    robot = build_robot(spec)
    return CoDesignProblem(robot, dataclasses.replace(plan_from_spec(spec, robot=robot), collocation=points))


@dataclasses.dataclass
class Case:
    """One problem timed from one start: the iterations' timings, or the one failed attempt."""

    label: str
    problem: CoDesignProblem
    x0: np.ndarray
    iterations: int  # per round
    timings: list[dict] = dataclasses.field(default_factory=list)
    failure: str | None = None
    failure_seconds: float = 0.0

    def measure(self) -> None:
        if self.failure is not None:  # tried once: a failed first iteration is not timed again
            return
        start = time.perf_counter()
        result = comorph.optimize(self.problem, self.x0, OptimizeOptions(iterations=self.iterations))
        if not result.history:
            self.failure, self.failure_seconds = result.message, time.perf_counter() - start
        self.timings += [r.timings for r in result.history]
        print(f"  {self.label}: {len(result.history)} iterations in {time.perf_counter() - start:.1f} s", file=sys.stderr, flush=True)

    def median(self, part: str | None = None) -> float:
        return float(np.median([iteration_time(t) if part is None else t[part] for t in self.timings]))


def interleave(cases: list[Case], rounds: int) -> None:
    for _ in range(rounds):  # every case once per round, in turn: they see the same load
        for case in cases:
            case.measure()


def valid_start(problem: CoDesignProblem) -> tuple[np.ndarray, float]:
    """The start `Run.from_spec` gives (restored if the initial motion misses a constraint between
    frames) and the seconds the initial motion and the restoration took."""
    start = time.perf_counter()
    x = restore_feasibility(problem, problem.initial_guess())
    return x, time.perf_counter() - start


def fmt_ms(seconds: float) -> str:
    return f"{1e3 * seconds:.1f}"


def growth(rounds: int, examples: list[str] | None = None) -> str:
    rows, notes = [], []
    for name, (folder, file) in SCALING_EXAMPLES.items():
        if examples and name not in examples:
            continue
        path = comorph.bundled_spec(folder, file)
        cases, setup = [], {}
        for m in POINTS:
            problem = problem_with(path, "hermite", m)
            x0, setup[m] = valid_start(problem)
            print(f"{name}, {m} points: start in {setup[m]:.1f} s", file=sys.stderr, flush=True)
            cases.append(Case(f"{name} {m}", problem, x0, SMALL_ITERATIONS if problem.layout.size < LARGE else LARGE_ITERATIONS))
        interleave(cases, rounds)
        timed = [(m, case) for m, case in zip(POINTS, cases) if case.timings]
        exponent = None
        if len(timed) >= 2:
            nodes = np.array([case.problem.layout.nodes for _, case in timed])
            exponent = float(np.polyfit(np.log(nodes), np.log([case.median() for _, case in timed]), 1)[0])
        first = timed[0][1].median() if timed else None
        for m, case in zip(POINTS, cases):
            layout = case.problem.layout
            label = f"{m} ({m // POINTS[0]}x)"
            common_cells = [name, label, layout.nodes, layout.size, case.problem.equalities.rows, case.problem.inequalities.rows, f"{setup[m]:.1f}"]
            if case.timings:
                split = " / ".join(fmt_ms(case.median(part)) for part in PARTS)
                last = m == timed[-1][0]
                fit = f"{exponent:.2f} ({timed[0][0]}-{timed[-1][0]})" if last and exponent is not None else ""
                rows.append(common_cells + [fmt_ms(case.median()), split, len(case.timings), f"{case.median() / first:.2f}", fit])
            else:
                rows.append(common_cells + [f"failed ({case.failure_seconds:.0f} s)", "—", 0, "—", ""])
                notes.append(f"- {name}, {label}: the first iteration found no step in {case.failure_seconds:.0f} s: {case.failure}")
    headers = ["example", "points per interval", "nodes", "variables", "equality rows", "inequality rows", "start: IK + restoration (s)", "iteration (ms, median)", "split J / QP / R (ms)", "iterations timed", "ratio to 1x", "fitted exponent (points)"]
    return markdown_table(headers, rows) + ("\n\n" + "\n".join(notes) if notes else "")


def one_iteration(problem: CoDesignProblem, x: np.ndarray) -> tuple[float, bool]:
    """One edit iteration at x, from any start (optimize refuses one that misses a constraint):
    the linearisation, the minimax QP for a 1 % cut, the retraction and its checks. Returns the
    seconds and whether the QP gave a step."""
    start = time.perf_counter()
    lin = Linearization.at(problem, x)
    step = solve_minimax_step(problem, lin, x, 0.01, False, StepWeights())
    if step.dx is not None:
        candidate = retract(problem, x + step.dx)
        problem.constraint_error(candidate), problem.inequality_violation(candidate), problem.peak_actuator_force(candidate)
    return time.perf_counter() - start, step.dx is not None


# The Hermite task of a legged example whose own task has no valid start between frames (or is
# refused): the README's walks for continuous time ("Motion in continuous time").
HERMITE_TASKS = {
    "tetrabot/walking": ("17 frames, four-foot support 0.25", {"frames": 17}, {"four_foot_support": 0.25}),
}


def hermite_problem(path: Path) -> tuple[CoDesignProblem, str]:
    name = f"{path.parent.name}/{path.stem}"
    data = yaml.safe_load(path.read_text())
    data["task"].update(transcription="hermite", collocation=3)
    label = "as bundled"
    if name in HERMITE_TASKS:
        label, task, gait = HERMITE_TASKS[name]
        data["task"].update(task)
        data["task"]["gait"].update(gait)
    return comorph.problem_from_spec(comorph.parse_spec(data, directory=path.parent)), label


def before_and_after(rounds: int) -> str:
    rows = []
    for path in comorph.bundled_specs():
        if comorph.load_spec(path).multi_task:
            continue
        frames = comorph.problem_from_spec(comorph.with_transcription(comorph.load_spec(path), comorph.Transcription.FRAMES))
        hermite, label = hermite_problem(path)
        cases = [(frames, frames.initial_guess()), (hermite, hermite.initial_guess())]
        valid = is_valid_start(hermite, cases[1][1])
        iterations = SMALL_ITERATIONS if max(p.layout.size for p, _ in cases) < LARGE else LARGE_ITERATIONS
        samples: list[list[tuple[float, bool]]] = [[], []]
        for _ in range(rounds):
            for k, (problem, x) in enumerate(cases):
                samples[k] += [one_iteration(problem, x) for _ in range(iterations)]
        medians = [float(np.median([t for t, _ in s])) for s in samples]
        print(f"{path.parent.name}/{path.stem}: {[f'{m:.3f}' for m in medians]} s", file=sys.stderr, flush=True)
        steps = ["" if all(ok for _, ok in s) else " (no step)" for s in samples]
        rows.append([f"{path.parent.name}/{path.stem}", frames.layout.size, fmt_ms(medians[0]) + steps[0], hermite.layout.size, hermite.layout.nodes, fmt_ms(medians[1]) + steps[1], len(samples[1]), f"{medians[1] / medians[0]:.1f}x", label, "valid" if valid else "not valid between frames (not restored)"])
    headers = ["example", "variables, frames", "iteration, frames (ms)", "variables, hermite", "nodes, hermite", "iteration, hermite (ms)", "iterations timed (each)", "hermite / frames", "hermite task", "hermite start"]
    return markdown_table(headers, rows)


def run_growth(rounds: int = 2, examples: list[str] | None = None) -> str:
    """The growth section's body, every figure measured here."""
    t0 = time.perf_counter()
    table = growth(rounds, examples)
    return (
        f"`python benchmarks/collocation_scaling.py growth --rounds {rounds} --write`, {datetime.now(UTC).strftime('%Y-%m-%d %H:%M UTC')}; {machine_description()}. "
        f"Iterations of `comorph.optimize` (minimax, the default), from the start `Run.from_spec` gives, interleaved in {rounds} rounds "
        f"(every size once per round; {SMALL_ITERATIONS} iterations per round below {LARGE} variables, {LARGE_ITERATIONS} above); medians of the iterations' "
        "own timings (linearisation J, QP solve(s), retraction(s) R, the halved retries included). "
        "The servo quadruped walks its bundled continuous-time walk (examples/quadruped_servo/spec.yaml: 4 s, four-foot support 1/3, com_margin 0.01); "
        f"1x is the default 3 points per interval; 24 points exceed a spec's limit of {MAX_COLLOCATION}, so the plans are built with them directly. "
        f"The exponent is fitted (numpy.polyfit, log-log) on the median iteration against the nodes over the sizes whose iterations were accepted "
        f"({time.perf_counter() - t0:.0f} s).\n\n{table}\n"
    )


def run_comparison(rounds: int = 2) -> str:
    """The before-and-after section's body, every figure measured here."""
    t0 = time.perf_counter()
    table = before_and_after(rounds)
    return (
        f"`python benchmarks/collocation_scaling.py comparison --rounds {rounds} --write`, {datetime.now(UTC).strftime('%Y-%m-%d %H:%M UTC')}; {machine_description()}. "
        "Each single-task bundled example in the paper's frame transcription and in the Hermite one (3 points per interval), "
        "each from its initial motion (IK at the frames; not restored, since a legged restoration is one IPOPT solve of minutes), one iteration "
        "repeated at that point (linearisation, the minimax QP for a 1 % cut, retraction and checks: what `optimize` does per iteration, also from "
        f"a start it would refuse), {SMALL_ITERATIONS} per round below {LARGE} variables, {LARGE_ITERATIONS} above, the two transcriptions in turn, "
        f"{rounds} rounds, medians ({time.perf_counter() - t0:.0f} s). '(no step)': the QP found none there, so the time is that of a failed step.\n\n{table}\n"
    )


SECTIONS = {"growth": (SECTION, run_growth), "comparison": (COMPARISON_SECTION, run_comparison)}


def write_section(title: str, body: str, seconds: float) -> Path:
    """Replace the section `title` of RESULTS.md (up to the next `## ` heading), or append it."""
    path = BENCHMARKS / "RESULTS.md"
    text = path.read_text()
    section = f"## {title}\n\n{body}\n_(section measured in {seconds:.0f} s)_\n"
    heading = f"## {title}\n"
    if heading in text:
        start = text.index(heading)
        end = text.find("\n## ", start + len(heading))
        text = text[:start] + section + ("" if end < 0 else text[end:])
    else:
        text = text.rstrip("\n") + "\n\n" + section
    path.write_text(text)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("table", choices=list(SECTIONS), nargs="?", help="one of the two tables (default: both)")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--example", choices=list(SCALING_EXAMPLES), action="append", help="the growth for this example only (repeatable; default: all)")
    parser.add_argument("--write", action="store_true", help="put the section(s) into benchmarks/RESULTS.md (replacing the old ones)")
    args = parser.parse_args()
    for name in [args.table] if args.table else list(SECTIONS):
        start = time.perf_counter()
        title, measure = SECTIONS[name]
        body = measure(args.rounds, args.example) if name == "growth" else measure(args.rounds)
        print(f"## {title}\n\n{body}")
        if args.write:
            print(f"wrote {write_section(title, body, time.perf_counter() - start)}")


if __name__ == "__main__":
    main()
