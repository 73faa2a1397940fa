"""Median time of one Algorithm-1 iteration on a bundled example, split by part.

    python benchmarks/iteration_timing.py [--iterations 200] [--spec examples/fourbar_arm/spec.yaml] [--paper-rounds 0]

Prints the symbolic set-up time (spec to CasADi functions), the initial-motion time (IK and
forces), and per iteration the median Jacobian, QP and retraction times with their shares,
all measured in this one process. With --paper-rounds N, the comorph iterations are split into
N rounds interleaved with one iteration of the paper's pipeline each (comorph.baselines, its
finite differences in batches), and the ratio of the medians is printed.
"""

from __future__ import annotations

# isort: off
import common  # noqa: F401  (first, before numpy: pins BLAS to one thread)
# isort: on

import argparse
import platform
import resource
import time

import numpy as np

import comorph
from common import PUBLISHED_SECONDS_PER_ITERATION, interleaved, iteration_time, paper_spec
from comorph.baselines import PaperPipeline
from comorph.examples import bundled_spec


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=200)
    parser.add_argument("--spec", default=str(bundled_spec("manipulator_linear")))
    parser.add_argument("--paper-rounds", type=int, default=0, help="interleave this many paper-pipeline iterations (0: none)")
    args = parser.parse_args()

    t0 = time.perf_counter()
    spec = paper_spec(args.spec)
    problem = comorph.problem_from_spec(spec)
    x = np.zeros(problem.layout.size)
    problem.equalities.calc_diff(x)  # first evaluation includes CasADi's lazy set-up
    problem.inequalities.calc_diff(x)
    setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    x0 = problem.initial_guess()
    initial = time.perf_counter() - t0

    rounds = max(1, args.paper_rounds)
    pipeline = PaperPipeline(problem) if args.paper_rounds else None
    options = comorph.OptimizeOptions(iterations=max(1, args.iterations // rounds), strategy=comorph.ForceStrategy.PAPER)
    totals = []

    def ours():
        t0 = time.perf_counter()
        result = comorph.optimize(problem, x0, options)
        totals.append((time.perf_counter() - t0, len(result.history)))
        return [r.timings for r in result.history]

    def paper():
        return [h.timings for h in pipeline.run(x0, 1)]

    samples = interleaved({"ours": ours, "paper": paper} if pipeline else {"ours": ours}, rounds)
    history = samples["ours"]
    n, total = sum(count for _, count in totals), sum(seconds for seconds, _ in totals)
    parts = {k: np.array([t[k] for t in history]) for k in ("jacobian", "qp", "retraction")}
    per_iteration = np.array([iteration_time(t) for t in history])

    print(f"machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}")
    print(f"problem: {spec.name}, {problem.layout.size} variables, {problem.equalities.rows} equality rows, {problem.inequalities.rows} inequality rows")
    print(f"symbolic set-up: {setup * 1e3:.1f} ms   initial motion (IK + forces): {initial * 1e3:.1f} ms")
    print(f"{n} iterations in {total:.3f} s ({total / n * 1e3:.2f} ms per iteration including strategy and bookkeeping)")
    median = np.median(per_iteration)
    entry = PUBLISHED_SECONDS_PER_ITERATION.get(spec.name)
    context = f"  (the paper reported {entry[1]} s for its {entry[0]} on its own 3.4 GHz core; not a same-machine ratio)" if entry else ""
    print(f"median iteration: {median * 1e3:.2f} ms{context}")
    for name, values in parts.items():
        print(f"  {name:<11} median {np.median(values) * 1e3:6.2f} ms  ({np.median(values) / median:5.1%} of the iteration)")
    if pipeline:
        theirs = samples["paper"]
        if theirs:
            paper_median = float(np.median([iteration_time(t) for t in theirs]))
            split = ", ".join(f"{k} {np.median([t[k] for t in theirs]) * 1e3:.1f} ms" for k in ("jacobian", "svd", "qp", "retraction"))
            print(f"paper pipeline (batched finite differences), median of {len(theirs)} interleaved: {paper_median * 1e3:.1f} ms ({split}); "
                  f"ratio to comorph {paper_median / median:.1f}x")
        else:
            print(f"paper pipeline: its first step failed: {pipeline.failure[0]}")
    peak_memory = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # kB on Linux
    print(f"peak memory of this process: {peak_memory:.0f} MiB")


if __name__ == "__main__":
    main()
