"""Shared helpers of the benchmarks: the machine they ran on, timed runs, Markdown tables.

Import this module before numpy: it pins BLAS to one thread (the paper's timings were on one
core, and on this shared 2-core machine a second BLAS thread only adds contention: with two,
a 200 x 73 SVD took 0.07-0.8 s instead of 1.5 ms while other jobs ran). Imported after numpy it
raises, since the pin would then do nothing.
"""

from __future__ import annotations

import os
import sys

if "numpy" in sys.modules:  # OpenBLAS reads its thread count once, when numpy loads it
    raise ImportError("import common before numpy (or anything that imports it): it pins BLAS to one thread")
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

import platform  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402

import casadi  # noqa: E402
import numpy as np  # noqa: E402
import scipy  # noqa: E402

import comorph  # noqa: E402

BENCHMARKS = Path(__file__).resolve().parent


def paper_spec(path) -> comorph.Spec:
    """A spec in the paper's transcription (the motion at its frames only, finite differences
    between them), whatever its own: the paper's tables and the measurements made beside them
    are of that transcription; comorph's default is the continuous-time one."""
    return comorph.with_transcription(comorph.load_spec(path), comorph.Transcription.FRAMES)


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_description() -> str:
    return (
        f"{platform.platform()}; CPU: {cpu_model()}, {os.cpu_count()} logical cores; Python {platform.python_version()}, "
        f"numpy {np.__version__}, scipy {scipy.__version__}, casadi {casadi.__version__}, comorph {comorph.__version__}; "
        f"BLAS threads: {os.environ.get('OPENBLAS_NUM_THREADS')}"
    )


def markdown_table(headers: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    return "\n".join(lines)


@dataclass
class TimedRun:
    """An edit-loop run with the wall-clock time at which each iteration was accepted."""

    result: object  # OptimizeResult
    elapsed: np.ndarray  # s since the start, per accepted iteration
    peaks: np.ndarray  # peak force after each accepted iteration
    total: float  # s, the whole run

    def time_to(self, peak: float) -> float | None:
        """Seconds until the peak first fell to `peak` or below (None: never)."""
        reached = np.flatnonzero(self.peaks <= peak)
        return float(self.elapsed[reached[0]]) if reached.size else None


def timed(run, problem, x0, options) -> TimedRun:
    """Run an edit loop (comorph.optimize or a variant with its signature), timing every iteration."""
    stamps, peaks = [], []
    start = time.perf_counter()

    def on_iteration(record, x) -> None:
        stamps.append(time.perf_counter() - start)
        peaks.append(record.peak_actuator_force)

    result = run(problem, x0, options, on_iteration=on_iteration)
    return TimedRun(result, np.array(stamps), np.array(peaks), time.perf_counter() - start)


# The paper's Table 1 "time per iteration" (its Python + PyDART on one core of a 3.4 GHz i7),
# by our example of the same robot: quoted for scale beside our measurements, never divided by them.
PUBLISHED_SECONDS_PER_ITERATION = {
    "manipulator_linear": ("Manipulator", 0.8),
    "fourbar_arm": ("Four-bar arm", 1.5),
    "quadruped_linear_fast": ("Large quadruped", 40.2),
    "quadruped_linear_slow": ("Large quadruped", 40.2),
    "quadruped_servo": ("Small quadruped", 32.1),
    "tetrabot_rolling": ("Tetrabot, rolling", 4.3),
    "tetrabot_walking": ("Tetrabot, walking", 9.9),
    "tetrabot_both": ("Tetrabot, both", 15.1),
}


def published(name: str) -> str:
    entry = PUBLISHED_SECONDS_PER_ITERATION.get(name)
    return f"{entry[1]} s ({entry[0]})" if entry else "—"


def interleaved(measurements: dict, rounds: int) -> dict[str, list]:
    """Run every measurement once per round, in turn (a, b, a, b, ...), and collect what each
    returns (a list of samples) over the rounds: on a shared machine the methods then see the
    same load, so the ratio of their medians is a same-conditions ratio."""
    samples: dict[str, list] = {name: [] for name in measurements}
    for _ in range(rounds):
        for name, measure in measurements.items():
            samples[name] += list(measure())
    return samples


def iteration_time(record_timings: dict) -> float:
    """One iteration: the linearisation, the step's solve(s) and the retraction(s)."""
    return float(sum(record_timings.values()))


def fmt_time(seconds: float | None) -> str:
    if seconds is None:
        return "never"
    if seconds < 1.0:
        return f"{seconds * 1e3:.1f} ms"
    return f"{seconds:.2f} s"
