"""A run directory read back as its problem and its initial and final points (design and motion)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from comorph.errors import ComorphError
from comorph.pipeline import problem_from_spec
from comorph.problem.multitask import MultiTaskProblem
from comorph.problem.problem import CoDesignProblem
from comorph.record.run_record import load_run
from comorph.spec import load_spec


def task_problems(problem) -> dict[str, CoDesignProblem]:
    """A run's tasks by name: {"": problem} for a single task, each task of a multi-task run (whose
    task problems index the shared x, so every per-task tool takes the run's x as it is)."""
    return dict(problem.task_problems) if isinstance(problem, MultiTaskProblem) else {"": problem}


@dataclass(frozen=True)
class RunPoints:
    directory: Path
    problem: CoDesignProblem
    points: dict[str, np.ndarray]  # "initial" and "final" -> x
    record: dict | None = None  # result.json as load_run read it (status as it is now)


def load_run_points(directory: str | Path) -> RunPoints:
    """Rebuild the run's problem from its spec.yaml and take x_initial and x_final from result.json."""
    directory = Path(directory)
    record = load_run(directory)
    problem = problem_from_spec(load_spec(directory / "spec.yaml"))
    points = {}
    for label in ("initial", "final"):
        x = np.asarray(record.get(f"x_{label}", []), dtype=float)
        if x.shape != (problem.layout.size,):
            raise ComorphError(f"{directory}/result.json: x_{label} does not match spec.yaml; re-run comorph optimize")
        points[label] = x
    return RunPoints(directory, problem, points, record)
