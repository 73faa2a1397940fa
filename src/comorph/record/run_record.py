"""The run record: history.jsonl, result.json and design.yaml, committed together per iteration.

One accepted iteration N is committed in this order, so a kill at any moment leaves a consistent run:

1. history.jsonl gets line N (appended; until step 3 readers do not trust it);
2. design.yaml.tmp gets the design after N (its first line names N);
3. result.json is replaced (write-then-rename) with `iterations: N`: the commit;
4. design.yaml.tmp is renamed to design.yaml.

Readers trust result.json and the first `iterations` lines of history.jsonl (`load_history`).
When the writer is gone (its lock is free, record/run_directory.py) but result.json says
`running`, the run reads as `killed` and `load_run` finishes the commit on disk: history.jsonl
cut to `iterations` lines, a design.yaml.tmp of that iteration renamed into place, stale temporary
files removed, and `killed` written into result.json. A run interrupted from inside (Ctrl-C, SIGTERM, an exception) records `stopped` or
`failed` itself. `Run.resume` continues a killed or stopped run with the options result.json holds.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
from enum import Enum
from pathlib import Path

import numpy as np
import yaml

from comorph.errors import ComorphError
from comorph.problem.multitask import MultiTaskProblem
from comorph.problem.problem import CoDesignProblem
from comorph.record.run_directory import RunLock, lock_owner, prepare_run_directory, process_identity
from comorph.solve.options import IterationRecord, ObjectiveOptions, OptimizeOptions, OptimizeResult
from comorph.spec import Spec, joint_pose_in_spec_units, spec_to_dict
from comorph.version import __version__

# Files that later stages write into a run directory about its points (verify/, replay/).
DERIVED_FILES = ("verification.json", "simulation.json")
# Statuses a reader sees: `running` only while the writing process lives.
RESUMABLE = ("killed", "stopped")
_DESIGN_HEADER = "# comorph: the design after iteration {} of the run in this directory\n"


def yaml_text(data: dict) -> str:
    """YAML of plain data, through libyaml's emitter when PyYAML has it: the pure-Python one took
    80 % of a commit (50 ms of 70 ms on the manipulator). The same representer, so the same values."""
    return yaml.dump(data, Dumper=getattr(yaml, "CSafeDumper", yaml.SafeDumper), sort_keys=False)


def write_atomically(path: Path, text: str) -> None:
    """Write-then-rename: a reader (or a crash of this process) never sees a half-written file.
    No fsync: it tripled the time per iteration and only guards against an OS crash."""
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(text)
    os.replace(temporary, path)


def options_to_dict(options: OptimizeOptions) -> dict:
    """Every field of the options as JSON data (enums by value), so a resumed run uses them all."""
    data = {}
    for field in dataclasses.fields(options):
        value = getattr(options, field.name)
        data[field.name] = value.value if isinstance(value, Enum) else dataclasses.asdict(value) if dataclasses.is_dataclass(value) else value
    return data


def options_from_dict(data: dict, directory: Path) -> OptimizeOptions:
    defaults, values = OptimizeOptions(), {}
    for field in dataclasses.fields(OptimizeOptions):
        if field.name == "objective":  # None (the spec's) in a record from before objectives: the peak
            values["objective"] = ObjectiveOptions(**data["objective"]) if data.get("objective") else None
            continue
        if field.name not in data:
            raise ComorphError(f"{directory}/result.json: has no option '{field.name}' (recorded by an older comorph); start the run again with --overwrite")
        default, value = getattr(defaults, field.name), data[field.name]
        values[field.name] = type(default)(value) if isinstance(default, Enum) else type(default)(**value) if dataclasses.is_dataclass(default) else value
    return OptimizeOptions(**values)


def point_summary(problem: CoDesignProblem | MultiTaskProblem, x: np.ndarray) -> dict:
    """Everything a report needs about one design-and-motion point, in SI units. A multi-task
    point has the peaks over all tasks, each task's peak, and each task's own summary."""
    if isinstance(problem, MultiTaskProblem):
        return multi_task_summary(problem, x)
    peak = problem.peak(x)
    frames = problem.transcription.node_of_frame  # the frame nodes, in order
    tau, lengths, forces = problem.layout.tau(x), problem.stroke.values(x), problem.layout.contact_forces(x)
    summary = {
        "peak_actuator_force": peak.force,
        "peak_actuator": problem.robot.actuator_names[peak.actuator],
        "peak_frame": problem.nearest_frame(peak.frame),  # where a picture of the peak is drawn
        "peak_time": problem.peak_time(peak),
        "peak_per_actuator": problem.peak_per_actuator(x),
        "peak_per_group": problem.peak_per_group(x),
        "peak_contact_force": problem.peak_contact_force(x),
        "kappa": problem.layout.kappa(x).tolist(),
        "constraint_error": problem.constraint_error(x),
        "inequality_violation": problem.inequality_violation(x),
        "design": problem.design_dict(x),
        "total_mass": problem.robot.total_mass(problem.layout.design(x)),
        "objectives": problem.objective_values(x),
        # Per frame, as the plan's frames (the forces at the frame nodes)...
        "q": problem.layout.q(x).tolist(),
        "tau": tau[frames].tolist(),
        "actuator_lengths": lengths[frames].tolist(),
        "contact_forces": forces[frames].tolist(),
        "servo_angles": [problem.robot.servo_angles(q, problem.layout.design(x)).full().ravel().tolist() for q in problem.layout.q(x)],
        "loop_closure_error": loop_closure_error(problem, x),
    }
    if problem.layout.nodes > problem.plan.frames:  # ...and at every node (frames and collocation points)
        summary["nodes"] = {"times": problem.node_times.tolist(), "tau": tau.tolist(), "actuator_lengths": lengths.tolist(), "contact_forces": forces.tolist()}
    return summary


def multi_task_summary(problem: MultiTaskProblem, x: np.ndarray) -> dict:
    peak = problem.peak(x)
    task, task_node = problem.task_frame(peak.frame)
    tasks = {name: point_summary(task_problem, x) for name, task_problem in problem.tasks.items()}
    return {
        "peak_actuator_force": peak.force,
        "peak_actuator": problem.robot.actuator_names[peak.actuator],
        "peak_task": task,
        "peak_frame": problem.tasks[task].nearest_frame(task_node),
        "peak_time": problem.peak_time(peak),
        "peak_per_task": {name: summary["peak_actuator_force"] for name, summary in tasks.items()},
        "peak_per_actuator": problem.peak_per_actuator(x),
        "peak_per_group": problem.peak_per_group(x),
        "peak_contact_force": problem.peak_contact_force(x),
        "constraint_error": problem.constraint_error(x),
        "inequality_violation": problem.inequality_violation(x),
        "design": problem.design_dict(x),
        "total_mass": problem.robot.total_mass(problem.layout.design(x)),
        "objectives": problem.objective_values(x),  # over all tasks: the largest peak, rms of all motions, summed work
        "tasks": tasks,
    }


def loop_closure_error(problem: CoDesignProblem, x: np.ndarray) -> float:
    """Largest |closure residual| of any four-bar at any frame (0 without four-bars)."""
    design = problem.layout.design(x)
    residuals = [np.abs(problem.robot.loop_closure_residuals(q, design).full()).max(initial=0.0) for q in problem.layout.q(x)]
    return float(max(residuals, default=0.0))


def portable_spec_dict(spec: Spec) -> dict:
    """The spec as data that reads back from any directory: plan files become absolute paths."""
    data = spec_to_dict(spec)
    tasks = data["tasks"] if data.get("tasks") is not None else {"task": data["task"]}
    for name, task in tasks.items():
        if task.get("plan_file") is not None:
            directory = spec.single_task(name).directory if spec.multi_task else spec.directory
            task["plan_file"] = str((Path(directory or ".") / task["plan_file"]).resolve())
    return data


def design_spec(spec: Spec, problem: CoDesignProblem | MultiTaskProblem, x: np.ndarray) -> dict:
    """The spec with the design of x, and each task's first pose as IK seed, so a new run starts there."""
    data = portable_spec_dict(spec)
    for name, value in problem.design_dict(x).items():
        bounds = data["parameters"][name]
        bounds["value"] = float(np.clip(value, bounds["lower"], bounds["upper"]))
    tasks = data["tasks"] if spec.multi_task else {"task": data["task"]}
    for name, task_problem in problem.task_problems.items():
        tasks[name]["initial_pose_deg"] = joint_pose_in_spec_units(spec, task_problem.layout.q(x)[0, task_problem.robot.n_base :]).round(9).tolist()
    return data


class RunRecorder:
    """Writes one run's directory as the optimisation goes (the commit order is in the module
    docstring), holding the directory's lock from start to finish."""

    def __init__(self, directory: str | Path, spec: Spec, problem: CoDesignProblem | MultiTaskProblem, options: OptimizeOptions, x_initial: np.ndarray, from_run: str | Path | None = None, solver: str | None = None, overwrite: bool = False):
        self._setup(directory, spec, problem, options, x_initial, from_run, solver)
        prepare_run_directory(self.directory, overwrite)
        self.lock = RunLock(self.directory).claim()
        self.history_path.write_text("")
        write_atomically(self.directory / "spec.yaml", yaml_text(portable_spec_dict(spec)))
        self._commit(x_initial, 0, "running")

    @classmethod
    def resume(cls, directory: str | Path, spec: Spec, problem: CoDesignProblem | MultiTaskProblem, record: dict) -> RunRecorder:
        """Take over a killed or stopped run (`record` is its load_run) to append to it in place."""
        self = cls.__new__(cls)
        directory = Path(directory)
        options = options_from_dict(record["options"], directory)
        self._setup(directory, spec, problem, options, np.asarray(record["x_initial"], dtype=float), record.get("from_run"), record["solver"])
        self.lock = RunLock(directory).claim()
        now = _read_result(directory)  # as it is now that nobody else can write it; `running` means killed too
        if now.get("status") not in ("running", *RESUMABLE) or now.get("iterations") != record["iterations"]:
            self.lock.release(remove=False)
            raise ComorphError(f"{directory}: changed while it was being resumed (now {now.get('status')} at iteration {now.get('iterations')}); try again")
        _settle(directory, record["iterations"])
        for name in DERIVED_FILES:  # verdicts on the points before the resume
            (directory / name).unlink(missing_ok=True)
        self._commit(np.asarray(now["x_final"], dtype=float), record["iterations"], "running")
        return self

    def _setup(self, directory, spec, problem, options, x_initial, from_run, solver) -> None:
        # How the points were found: edit steps with their QP solver, or the IPOPT NLP.
        self.solver = solver or f"edit steps ({options.solver.value} QP)"
        self.resumable = solver is None or solver.startswith("edit steps")
        self.from_run = None if from_run is None else str(Path(from_run).resolve())
        self.directory = Path(directory)
        self.spec, self.problem, self.options, self.x_initial = spec, problem, options, x_initial
        self.history_path = self.directory / "history.jsonl"
        self.started = process_identity()
        self.iterations, self.x = 0, x_initial
        self.initial_summary = point_summary(problem, x_initial)  # once: it is in every commit

    def record_iteration(self, record: IterationRecord, x: np.ndarray) -> None:
        self.record_history([record], x)

    def record_history(self, records: list[IterationRecord], x: np.ndarray) -> None:
        """Commit accepted iterations (a finished run's whole history at once), with x the last point."""
        with open(self.history_path, "a") as handle:
            handle.writelines(json.dumps(dataclasses.asdict(record)) + "\n" for record in records)
        self._commit(x, records[-1].iteration if records else self.iterations, "running")

    def finish(self, result: OptimizeResult) -> None:
        self._commit(result.x, self.iterations, "finished", stop_reason=result.stop_reason.value, message=result.message)
        self.lock.release()

    def close(self, status: str, message: str) -> None:
        """End the run without finishing it (`stopped` by an interrupt, `failed` by an error) at its
        last committed iteration, which a resume continues from."""
        trim_history(self.history_path, self.iterations)
        self._commit(self.x, self.iterations, status, message=message)
        self.lock.release()

    def _commit(self, x: np.ndarray, iterations: int, status: str, stop_reason: str | None = None, message: str = "") -> None:
        options = self.options
        final = point_summary(self.problem, x)
        objective = options.objective or ObjectiveOptions.from_spec(self.spec.objective)
        result = {
            "comorph_version": __version__,
            "spec_name": self.spec.name,
            "mode": options.mode.value,
            "solver": self.solver,
            "parameter": options.parameter,
            "error_threshold": options.error_threshold,
            "delta": options.delta,
            "options": options_to_dict(options) if self.resumable else None,  # what a resume runs with
            "from_run": self.from_run,  # the run this one continued, for chained histories
            "status": status,
            "process": self.started,  # who wrote it last (pid and host)
            "stop_reason": stop_reason,
            "message": message,
            "iterations": iterations,
            "times": {name: task.plan.times.tolist() for name, task in self.problem.task_problems.items()} if self.spec.multi_task else self.problem.plan.times.tolist(),
            "tasks": self.spec.task_names if self.spec.multi_task else None,
            "actuators": self.problem.robot.actuator_names,
            "joints": self.problem.robot.coordinate_joint_names,
            "objective": {"kind": objective.kind.value, "weights": objective.weights, "bounds": objective.bounds, "normalizers": objective.normalizers},
            "objectives": {"initial": self.initial_summary["objectives"], "final": final["objectives"]},
            "initial": self.initial_summary,
            "final": final,
            "design": self.problem.design_dict(x),
            "x_initial": self.x_initial.tolist(),
            "x_final": x.tolist(),
        }
        design = self.directory / "design.yaml"
        pending = design.with_name(design.name + ".tmp")
        pending.write_text(_DESIGN_HEADER.format(iterations) + yaml_text(design_spec(self.spec, self.problem, x)))
        write_atomically(self.directory / "result.json", json.dumps(result, indent=1))  # the commit
        os.replace(pending, design)
        self.x, self.iterations = x, iterations


def design_iteration(path: Path) -> int | None:
    """The iteration a design.yaml (or its pending .tmp) holds, from its first line; None if unnamed."""
    try:
        with open(path) as handle:
            match = re.fullmatch(_DESIGN_HEADER.format(r"(\d+)").rstrip("\n"), handle.readline().rstrip("\n"))
    except (OSError, UnicodeDecodeError):
        return None
    return int(match.group(1)) if match else None


def trim_history(path: Path, iterations: int) -> None:
    """Cut history.jsonl to its first `iterations` lines (the committed ones), on disk."""
    if not path.is_file():
        return
    lines = path.read_text().splitlines(keepends=True)
    if len(lines) != iterations or (lines and not lines[-1].endswith("\n")):
        write_atomically(path, "".join(line if line.endswith("\n") else line + "\n" for line in lines[:iterations]))


def settle_killed_run(directory: Path, run: dict) -> None:
    """Finish on disk what a dead writer left half done (`_settle`) and, for a run read as killed,
    write that status into result.json; under the run's lock, so never while a resume starts. A
    read-only directory is left as it is (readers still trim)."""
    lock = RunLock(directory)
    try:
        if lock.acquire(wait=0.0, identify=False):
            _settle(directory, int(run.get("iterations", 0)))
            now = _read_result(directory)
            if run["status"] == "killed" and now.get("status") == "running" and now.get("iterations") == run.get("iterations"):
                now["status"], now["message"] = run["status"], run["message"]
                write_atomically(directory / "result.json", json.dumps(now, indent=1))
    except (OSError, ComorphError):
        pass
    finally:
        lock.release(remove=False)


def _settle(directory: Path, iterations: int) -> None:
    """history.jsonl cut to the committed iterations, design.yaml of the committed iteration, no
    temporary files."""
    trim_history(directory / "history.jsonl", iterations)
    design, pending = directory / "design.yaml", directory / "design.yaml.tmp"
    if pending.exists():
        if design_iteration(pending) == iterations and design_iteration(design) != iterations:
            os.replace(pending, design)
        else:
            pending.unlink()
    for name in ("result.json.tmp", "history.jsonl.tmp", "spec.yaml.tmp"):
        (directory / name).unlink(missing_ok=True)


def _read_result(directory: Path) -> dict:
    path = directory / "result.json"
    if not path.is_file():
        raise ComorphError(f"{directory}: no result.json here; give the --out directory of a comorph optimize run")
    try:
        run = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise ComorphError(f"{path}: is not valid JSON; re-run comorph optimize to rewrite it") from None
    missing = [key for key in ("initial", "final", "x_final", "mode", "spec_name") if not isinstance(run, dict) or key not in run]
    if missing:
        raise ComorphError(f"{path}: is not a comorph run record (no '{missing[0]}'); re-run comorph optimize to rewrite it")
    return run


def load_run(directory: str | Path) -> dict:
    """result.json, with `status` as it is now: `running` only while its writer holds the run's
    lock, `killed` when the writer died without saying. What a dead writer left half done is then
    finished on disk (settle_killed_run)."""
    directory = Path(directory)
    run = _read_result(directory)
    if run.get("status") == "running" and lock_owner(directory) is None:
        run = _read_result(directory)  # the writer may have finished between the two reads
        if run.get("status") == "running" and lock_owner(directory) is None:
            run["status"] = "killed"
            owner = run.get("process") or {}
            run["message"] = f"the process writing it (pid {owner.get('pid', '?')} on {owner.get('host', '?')}) ended without finishing after iteration {run.get('iterations', 0)}"
    if run["status"] == "killed" or (run["status"] != "running" and any(directory.glob("*.tmp"))):
        settle_killed_run(directory, run)  # also a run killed while it wrote its last status
    return run


def load_history(directory: str | Path, iterations: int | None = None) -> list[dict]:
    """The committed rows of a run's history.jsonl, one per accepted iteration: the first
    `iterations` of them (default: result.json's count), so a line written ahead of its commit is not read."""
    directory = Path(directory)
    if iterations is None:
        iterations = int(load_run(directory).get("iterations", 0))
    path = directory / "history.jsonl"
    if not path.is_file():
        raise ComorphError(f"{directory}: no history.jsonl here; give the --out directory of a comorph optimize run")
    lines = path.read_text().splitlines()[:iterations]
    if len(lines) < iterations:
        raise ComorphError(f"{path}: has {len(lines)} lines but result.json counts {iterations} iterations; re-run comorph optimize to rewrite it")
    try:
        return [json.loads(line) for line in lines]
    except json.JSONDecodeError:
        raise ComorphError(f"{path}: is not valid JSON lines; re-run comorph optimize to rewrite it") from None
