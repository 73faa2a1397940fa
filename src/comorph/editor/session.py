"""An editing session, the paper's interactive mode (Algorithm 1, line 3: the user picks the change
any time): a current point, the starting point (drawn as a ghost), the accepted points with undo
and redo, and pinned design parameters. No UI here: the browser page (editor/page.py) and the
tests call these methods; editor/worker.py runs them off the UI thread.

Every step is one iteration of the driver (solve/optimize.take_step): the QP, the retraction and
the driver's own acceptance rules (E and the worst inequality violation within its thresholds,
halved until a step passes; a force-driven step must also lower the peak). A step that fails
leaves the last accepted point in place and says why.
"""

from __future__ import annotations

import dataclasses
import re
import threading
from dataclasses import dataclass
from enum import Enum
from pathlib import Path

import numpy as np

from comorph.editor.sensitivity import peak_sensitivities
from comorph.errors import ComorphError
from comorph.problem.problem import CoDesignProblem
from comorph.run import Run
from comorph.solve.edit_step import Linearization
from comorph.solve.minimax import Minimax
from comorph.solve.optimize import check_starting_point, point_record, take_step
from comorph.solve.options import EditMode, IterationRecord, ObjectiveOptions, OptimizeOptions, OptimizeResult, StopReason, effort_text
from comorph.solve.strategies import ParameterDriven


class EditKind(str, Enum):
    LENGTH = "length"  # one design parameter by a step the user sets, the rest follows
    FORCE = "force"  # lower the peak force, design and motion free (but for pinned parameters)
    MOTION = "motion"  # lower the peak force with the whole design pinned


@dataclass(frozen=True)
class AcceptedPoint:
    x: np.ndarray
    record: IterationRecord | None  # the step that reached it (None for the starting point)
    kind: EditKind | None
    options: OptimizeOptions | None  # the driver's options of that step (its mode, parameter, delta, rate)


@dataclass(frozen=True)
class StepReport:
    """What one request did: accepted or not, and why, in words."""

    accepted: bool
    request: str
    message: str


@dataclass(frozen=True)
class Explanation:
    """The 'why' panel: where the peak is and what limits the design now."""

    peak: float
    unit: str
    actuator: str
    time: float  # s
    task: str | None  # multi-task: the task of the peak
    tightest: str  # the inequality closest to its bound, in words
    last_step: str  # what the last request did

    @property
    def peak_text(self) -> str:
        where = f" in {self.task}" if self.task else ""
        return f"{effort_text(self.peak, self.unit)} ({self.actuator} at t = {self.time:.2f} s{where})"


def tightest_in_words(problem, x: np.ndarray) -> str:
    """The tightest inequality (problem.tightest_inequality), with the time of the frame it names."""
    text = problem.tightest_inequality(x)
    tasks = getattr(problem, "tasks", None)
    prefix = re.match(r"([^:]+): ", text)  # a multi-task problem names the task first
    plan = tasks[prefix[1]].plan if tasks and prefix and prefix[1] in tasks else getattr(problem, "plan", None)
    if plan is None:
        return text
    return re.sub(r"\bframe (\d+)\b", lambda m: f"frame {m[1]} (t = {plan.times[int(m[1])]:.2f} s)" if int(m[1]) < len(plan.times) else m[0], text)


class EditSession:
    """The state of one editor: thread-safe (one lock around every read and change)."""

    def __init__(self, run: Run, options: OptimizeOptions = OptimizeOptions()):
        self.run = run
        self.problem: CoDesignProblem = run.problem
        # "Lower the peak force" lowers the peak (the paper's objective), whatever else the spec's `objective` says.
        self.options = options if options.objective is not None else dataclasses.replace(options, objective=ObjectiveOptions())
        self.objective = check_starting_point(self.problem, run.x, self.options)
        self.points = [AcceptedPoint(run.x.copy(), None, None, None)]
        self.position = 0  # index of the current point; later ones are the redo stack
        self.pinned: set[str] = set()
        self.last_step = "no step yet"
        self._minimax = Minimax(options.rate)  # keeps the QP's active set between force steps
        # Per point (by id, with the point itself to tell a reused id): its linearisation, computed
        # once for the sensitivities and reused by the next step from there, and its sensitivities.
        self._linearizations: dict[int, tuple[np.ndarray, Linearization]] = {}
        self._sensitivities: dict[int, tuple[np.ndarray, dict[str, float]]] = {}
        self._lock = threading.RLock()

    @classmethod
    def open(cls, source: str | Path | Run, options: OptimizeOptions = OptimizeOptions()) -> EditSession:
        """A session on a spec (its path, a Spec), a run directory (from its final point) or a Run."""
        if isinstance(source, Run):
            return cls(source, options)
        path = Path(source) if isinstance(source, (str, Path)) else None
        if path is not None and path.is_dir():
            run = Run.load(path)
            run.x_initial = run.x.copy()  # the ghost is where this session starts
            return cls(run, options)
        if path is not None and not path.is_file():
            raise ComorphError(f"SPEC_OR_RUN: {path} is neither a spec file nor a run directory; give a spec YAML or the --out of comorph optimize")
        return cls(Run.from_spec(source), options)

    # What the page reads.
    @property
    def x(self) -> np.ndarray:
        with self._lock:
            return self.points[self.position].x

    @property
    def start(self) -> np.ndarray:
        return self.points[0].x

    @property
    def parameter_names(self) -> list[str]:
        return self.problem.robot.parameter_names

    def design(self) -> dict[str, float]:
        return self.problem.design_dict(self.x)

    def bounds(self, name: str) -> tuple[float, float]:
        k = self.parameter_names.index(name)
        return float(self.problem.robot.design_lower[k]), float(self.problem.robot.design_upper[k])

    def history(self) -> list[AcceptedPoint]:
        """The accepted points from the start to the current one (undone ones excluded)."""
        with self._lock:
            return self.points[: self.position + 1]

    @property
    def can_undo(self) -> bool:
        return self.position > 0

    @property
    def can_redo(self) -> bool:
        return self.position < len(self.points) - 1

    def explanation(self) -> Explanation:
        with self._lock:
            x, last = self.x, self.last_step
        peak = self.problem.peak(x)
        task = self.problem.task_frame(peak.frame)[0] if hasattr(self.problem, "task_frame") else None
        time = self.problem.peak_time(peak)
        actuator = self.problem.robot.actuators[peak.actuator]
        return Explanation(peak.force, actuator.unit, actuator.name, time, task, tightest_in_words(self.problem, x), last)

    def linearization(self, x: np.ndarray) -> Linearization:
        """r, A1, g, A2 at the accepted point x, computed once (the page asks for the sensitivities
        right after a step, so the next step from there starts warm)."""
        with self._lock:
            held = self._linearizations.get(id(x))
        if held is not None and held[0] is x:
            return held[1]
        lin = Linearization.at(self.problem, x)
        with self._lock:
            live = {id(p.x) for p in self.points}
            self._linearizations = {k: v for k, v in self._linearizations.items() if k in live} | {id(x): (x, lin)}
        return lin

    def sensitivities(self) -> dict[str, float]:
        """d peak / d p of the current point for every design parameter (editor/sensitivity.py), cached per point."""
        with self._lock:
            x = self.x
            held = self._sensitivities.get(id(x))
        if held is not None and held[0] is x:
            return held[1]
        values = peak_sensitivities(self.problem, x, self.linearization(x), weights=self.options.weights)
        with self._lock:
            self._sensitivities[id(x)] = (x, values)
        return values

    # The edits.
    def pin(self, name: str, pinned: bool = True) -> None:
        """Hold a design parameter where it is in every later step (or release it)."""
        if name not in self.parameter_names:
            raise ComorphError(f"parameter: unknown design parameter '{name}'; use one of {self.parameter_names}")
        with self._lock:
            (self.pinned.add if pinned else self.pinned.discard)(name)

    def change_parameter(self, name: str, delta: float) -> StepReport:
        """Length-driven mode: `name` changed by `delta` (SI units, 0.001 is +1 mm), the rest follows
        (pinned parameters stay where they are)."""
        if name not in self.parameter_names:
            raise ComorphError(f"parameter: unknown design parameter '{name}'; use one of {self.parameter_names}")
        if not np.isfinite(delta) or delta == 0.0:
            raise ComorphError(f"step: {delta!r} is not a change; give a non-zero step (e.g. 1 mm)")
        with self._lock:
            x, held = self.x, self._held(exclude=name)
            if name in self.pinned:
                raise ComorphError(f"parameter: {name} is pinned; unpin it to change it")
        request = ParameterDriven(name, delta).request(self.problem, x)
        design = np.asarray(self.problem.layout.design_index)
        request = dataclasses.replace(request, pinned=np.concatenate([request.pinned, design[list(held)]]), delta=np.concatenate([request.delta, np.zeros(len(held))]))
        return self._step(x, request, EditKind.LENGTH, OptimizeOptions(mode=EditMode.PARAMETER, parameter=name, delta=delta))

    def lower_peak(self, rate: float = 0.01, motion_only: bool = False) -> StepReport:
        """Force-driven mode (the minimax step, `rate` of the peak per step), or motion only with the design pinned."""
        if not 0.0 < rate < 1.0:
            raise ComorphError(f"rate: {rate} is not a fraction in (0, 1); use e.g. 0.01 for -1 % per step")
        with self._lock:
            x, held = self.x, self._held()
            if self._minimax.rate != rate:
                self._minimax = Minimax(rate)
            strategy = self._minimax
        request = dataclasses.replace(strategy.request(self.problem, x), pin_design=motion_only, held=held)
        kind = EditKind.MOTION if motion_only else EditKind.FORCE
        return self._step(x, request, kind, OptimizeOptions(mode=EditMode.MOTION if motion_only else EditMode.FORCE, rate=rate))

    def undo(self) -> bool:
        with self._lock:
            if not self.can_undo:
                return False
            self.position -= 1
            self.last_step = "undone"
            return True

    def redo(self) -> bool:
        with self._lock:
            if not self.can_redo:
                return False
            self.position += 1
            self.last_step = "redone"
            return True

    def _held(self, exclude: str | None = None) -> tuple[int, ...]:
        return tuple(sorted(self.parameter_names.index(n) for n in self.pinned if n != exclude))

    def _step(self, x: np.ndarray, request, kind: EditKind, options: OptimizeOptions) -> StepReport:
        options = dataclasses.replace(self.options, mode=options.mode, parameter=options.parameter, delta=options.delta, rate=options.rate)
        outcome = take_step(self.problem, x, request, options, self.objective, self.linearization(x))
        with self._lock:
            if self.x is not x:  # the point changed meanwhile (an undo): this step started elsewhere
                return StepReport(False, request.description, "the current point changed while the step ran; ask again")
            if outcome.x is None:
                self.last_step = f"not taken: {request.description}: {outcome.message}"
                return StepReport(False, request.description, outcome.message)
            record = point_record(self.problem, outcome.x, self.position + 1, request.description, outcome.fraction, outcome.message, outcome.timings)
            del self.points[self.position + 1 :]  # a new step drops the redo stack
            self.points.append(AcceptedPoint(outcome.x, record, kind, options))
            self.position += 1
            self.last_step = f"{request.description}: {outcome.message}"
            return StepReport(True, request.description, outcome.message)

    # Save.
    def save(self, directory: str | Path, overwrite: bool = False, verify: bool = True, report: bool = True) -> Path:
        """The current point as a normal run directory (result.json, history.jsonl, design.yaml,
        spec.yaml; verification.json and report.html unless told not to), so `comorph show`,
        `verify`, `report` and `view` work on it. The history is the accepted steps up to here."""
        with self._lock:
            path = self.history()
        records = [p.record for p in path[1:]]
        # result.json's mode and options: the last step's (a saved session is finished, never resumed).
        options = dataclasses.replace(path[-1].options or self.options, iterations=max(1, len(records)))
        run = Run(self.run.spec, self.problem, path[0].x, directory=None)
        run.x, run.from_run, run.options = path[-1].x.copy(), self.run.from_run, options
        run.result = OptimizeResult(path[0].x, path[-1].x, records, StopReason.EDITED, f"{len(records)} accepted edit steps in comorph edit")
        run.save(directory, overwrite=overwrite)
        if verify:
            run.verify()
        if report:
            run.report()
        return Path(directory)
