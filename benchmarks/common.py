"""Shared helpers of the benchmarks: the machine they ran on, timed runs, Markdown tables.

Import this module before numpy: it pins BLAS to one thread (the paper's timings were on one
core, and on this shared 2-core machine a second BLAS thread only adds contention).
"""

from __future__ import annotations

import os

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


def iteration_time(record_timings: dict) -> float:
    """One iteration: the linearisation, the step's solve(s) and the retraction(s)."""
    return float(sum(record_timings.values()))


def fmt_time(seconds: float | None) -> str:
    if seconds is None:
        return "never"
    if seconds < 1.0:
        return f"{seconds * 1e3:.1f} ms"
    return f"{seconds:.2f} s"
