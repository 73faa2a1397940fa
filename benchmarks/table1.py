"""The paper's Table 1 for every bundled example: parameters by kind and the time of one iteration.

    python benchmarks/table1.py [--rounds 5] [--iterations 200] [--paper-iterations 2]

Counts come from the robot and the variable layout (design parameters by the kind of place the
spec uses them). Times are measured in this process: the symbolic set-up (spec to CasADi
functions and their first evaluation), the initial motion (IK and least-squares forces), and
the median force-driven iteration of comorph's edit loop split into Jacobian, QP and
retraction; then the same for the paper's pipeline (comorph.baselines.paper_pipeline, its
finite differences evaluated in batches: the paper's method as efficiently as it allows) on the
same problem from the same start, and the ratio. The two are interleaved (a block of comorph
iterations, then paper iterations, round after round) and their medians compared, so both see
the same load on a shared machine. Where it takes at most minutes, the paper pipeline's first
implementation (one call of a whole residual set per perturbed point) is timed too on the same
A1, which the batched evaluation must reproduce bitwise.
"""

from __future__ import annotations

# isort: off
import common  # noqa: F401  (first, before numpy: pins BLAS to one thread)
# isort: on

import argparse
import time

import numpy as np

import comorph
from common import fmt_time, interleaved, iteration_time, markdown_table, paper_spec, published
from comorph import OptimizeOptions
from comorph.baselines import Evaluation, PaperOptions, PaperPipeline
from comorph.examples import bundled_specs

# Above LARGE_PROBLEM variables: LARGE_ROUNDS rounds of LARGE_ITERATIONS comorph iterations and
# one paper iteration each (the paper's pipeline takes tens of seconds per iteration there).
LARGE_PROBLEM = 300
LARGE_ROUNDS = 2
LARGE_ITERATIONS = 25
REFERENCE_MAX_VARIABLES = 600  # the first implementation's finite differences: about a minute at 579 variables


def parameter_counts(problem) -> dict[str, int]:
    robot, layout = problem.robot, problem.layout
    kinds = [p.kind for p in robot.parameters]
    counts = {
        "lengths": kinds.count("length"),
        "actuator points": kinds.count("attachment"),
        "other design": kinds.count("other"),
        "joint positions": layout.frames * layout.nq,
        "actuator forces": layout.frames * layout.na,
        "contact forces": layout.n_contact_forces,
        "plan scale": len(layout.plan_scale_index),
    }
    assert sum(counts.values()) == layout.size, (counts, layout.size)
    counts["total"] = layout.size
    return counts


def measure(spec_path, rounds: int, iterations: int, paper_iterations: int) -> dict:
    t0 = time.perf_counter()
    spec = paper_spec(spec_path)
    problem = comorph.problem_from_spec(spec)
    x_probe = np.zeros(problem.layout.size)
    x_probe[problem.layout.design_index] = problem.robot.design_values
    problem.equalities.calc_diff(x_probe)  # the first evaluation includes CasADi's lazy set-up
    problem.inequalities.calc_diff(x_probe)
    setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    x0 = problem.initial_guess()
    initial = time.perf_counter() - t0

    large = problem.layout.size > LARGE_PROBLEM
    if large:
        rounds, per_round, paper_per_round = LARGE_ROUNDS, LARGE_ITERATIONS, 1
    else:
        per_round, paper_per_round = max(1, iterations // rounds), paper_iterations
    t0 = time.perf_counter()
    pipeline = PaperPipeline(problem)
    paper_setup = time.perf_counter() - t0
    failure = []

    def ours():
        result = comorph.optimize(problem, x0, OptimizeOptions(iterations=per_round, strategy=comorph.ForceStrategy.PAPER))
        return [r.timings for r in result.history]

    def paper():
        if failure:
            return []
        history = pipeline.run(x0, paper_per_round)
        if not history:  # its first step failed: report why and what that attempt cost
            failure.append(pipeline.failure)
        return [h.timings for h in history]

    samples = interleaved({"ours": ours, "paper": paper}, rounds)
    parts = {"ours": ("jacobian", "qp", "retraction"), "paper": ("jacobian", "svd", "qp", "retraction")}
    medians = {}
    for name, timings in samples.items():
        if timings:
            medians[name] = {k: float(np.median([t[k] for t in timings])) for k in parts[name]}
            medians[name]["iteration"] = float(np.median([iteration_time(t) for t in timings]))
    paper_result = medians.get("paper")
    if paper_result is None:
        message, timings = failure[0]
        paper_result = {"failed": message, "attempt": iteration_time(timings)}

    reference = None
    if problem.layout.size <= REFERENCE_MAX_VARIABLES:
        # The first implementation on the same A1, between two batched evaluations (median of those).
        slow = PaperPipeline(problem, PaperOptions(evaluation=Evaluation.REFERENCE))
        batched_times, a1 = [], None
        for label in ("batched", "reference", "batched"):
            t0 = time.perf_counter()
            matrix = (pipeline if label == "batched" else slow).equality_matrix(x0)
            seconds = time.perf_counter() - t0
            if label == "batched":
                batched_times.append(seconds)
                a1 = matrix
            else:
                reference_seconds, reference_a1 = seconds, matrix
        assert np.array_equal(a1, reference_a1), "the batched finite differences must reproduce the reference loop's A1"
        reference = {"reference": reference_seconds, "batched": float(np.median(batched_times))}

    actuation = sorted({a.kind for a in problem.robot.actuators})
    return {
        "name": spec.name, "actuation": ", ".join(actuation), "actuators": problem.robot.na, "frames": problem.layout.frames,
        "counts": parameter_counts(problem), "setup": setup, "initial": initial, "ours": medians["ours"], "our_iterations": len(samples["ours"]),
        "paper": paper_result, "paper_setup": paper_setup, "paper_iterations": len(samples["paper"]), "rounds": rounds, "reference": reference,
        "nq": problem.robot.nq, "n_base": problem.robot.n_base,
    }


def run(rounds: int = 5, iterations: int = 200, paper_iterations: int = 2) -> str:
    measured = [measure(path, rounds, iterations, paper_iterations) for path in bundled_specs()]
    kinds = list(measured[0]["counts"])
    rows = [[m["name"], m["actuation"], m["actuators"], m["frames"], *[m["counts"][k] for k in kinds]] for m in measured]
    counts = markdown_table(["robot", "actuation", "# actuators", "# frames", *kinds], rows)

    rows = []
    for m in measured:
        ours = m["ours"]
        split = " / ".join(f"{ours[k] / ours['iteration']:.0%}" for k in ("jacobian", "qp", "retraction"))
        rows.append([m["name"], fmt_time(ours["iteration"]), fmt_time(ours["jacobian"]), fmt_time(ours["qp"]), fmt_time(ours["retraction"]), split, m["our_iterations"], fmt_time(m["setup"]), fmt_time(m["initial"])])
    ours_table = markdown_table(["robot", "iteration (median)", "Jacobian", "QP", "retraction", "split J / QP / R", "iterations timed", "symbolic set-up", "initial motion (IK + forces)"], rows)

    rows = []
    for m in measured:
        paper, ours = m["paper"], m["ours"]
        if "failed" in paper:
            rows.append([m["name"], fmt_time(ours["iteration"]), f"first step failed after {fmt_time(paper['attempt'])}: {paper['failed']}", "—", "—", 0, fmt_time(m["paper_setup"]), published(m["name"])])
            continue
        rows.append([
            m["name"], fmt_time(ours["iteration"]), fmt_time(paper["iteration"]), f"{paper['iteration'] / ours['iteration']:.0f}x",
            f"{fmt_time(paper['jacobian'])} / {fmt_time(paper['svd'])} / {fmt_time(paper['qp'])} / {fmt_time(paper['retraction'])}",
            f"{m['paper_iterations']} in {m['rounds']} rounds", fmt_time(m["paper_setup"]), published(m["name"]),
        ])
    paper_table = markdown_table(
        ["robot", "comorph iteration", "paper pipeline iteration", "speed-up", "paper split: finite differences / SVD / SLSQP / retraction", "paper iterations timed", "paper set-up", "published (paper's Table 1, its machine)"],
        rows,
    )
    rows = [
        [m["name"], fmt_time(m["reference"]["batched"]), fmt_time(m["reference"]["reference"]), f"{m['reference']['reference'] / m['reference']['batched']:.0f}x", "bitwise"]
        for m in measured if m["reference"]
    ]
    reference_table = markdown_table(["robot", "finite differences, batched (the baseline above)", "finite differences, first implementation", "ratio", "same A1"], rows)
    floating = [m["name"] for m in measured if m["n_base"]]
    note = (
        f"Iterations from the spec's start, interleaved in {rounds} rounds: per round {iterations // rounds} comorph iterations and "
        f"{paper_iterations} of the paper's pipeline ({LARGE_ROUNDS} rounds of {LARGE_ITERATIONS} and 1 above {LARGE_PROBLEM} variables, "
        "where one paper iteration takes tens of seconds); medians over all rounds, the count is in the tables. "
        "Design parameters are counted by where the spec uses them (robot.parameters[k].kind): link and bar lengths, actuator "
        "attachment points, other offsets."
        + (f" Joint positions of {', '.join(floating)} include the six floating-base coordinates per frame." if floating else "")
    )
    paper_note = (
        "The paper's pipeline: squared objectives, their gradients' Jacobians D_h by central finite differences (eq. 13), "
        "a dense SVD null space and SLSQP (eqs. 22-23), then comorph's retraction; its finite differences evaluated in batches "
        "(each objective's perturbed points in one call of its residual set's own CasADi functions, each point of a symmetric "
        "pair once, no rebuilt Jacobians), with the same steps, rank tolerance, SVD and SLSQP as a point-by-point loop would use. "
        "The speed-up is the ratio of the two medians measured side by side. The published column is the paper's own time per "
        "iteration on its machine (Python, PyDART and SciPy on one core of a 3.4 GHz i7), quoted for scale: its problems have "
        "other sizes (its four-bar arm 117 variables, ours 73), so it is not a same-machine ratio."
    )
    reference_note = (
        f"The paper pipeline's first implementation (`PaperOptions(evaluation=\"reference\")`: one call of the whole residual "
        f"set per perturbed point, colour group by colour group, the full sparse Jacobian rebuilt at every point of an analytic "
        f"gradient) against the batched evaluation on the same A1 at the start, up to {REFERENCE_MAX_VARIABLES} variables; "
        "the two A1 are checked equal bit for bit. It is kept as the check of the batched one, not as a baseline."
    )
    return f"{note}\n\n{counts}\n\n{ours_table}\n\n{paper_note}\n\n{paper_table}\n\n{reference_note}\n\n{reference_table}\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--iterations", type=int, default=200, help="comorph iterations in all (split over the rounds)")
    parser.add_argument("--paper-iterations", type=int, default=2, help="paper pipeline iterations per round")
    args = parser.parse_args()
    print(run(args.rounds, args.iterations, args.paper_iterations))


if __name__ == "__main__":
    main()
