"""A run, from Python: what `comorph optimize`, `verify`, `report`, `export`, `simulate` and `view` do
on the command line, for a notebook or a script.

    run = comorph.Run.from_spec("examples/manipulator_linear/spec.yaml")
    run.optimize(comorph.OptimizeOptions(iterations=50), directory="runs/manipulator")
    run.peak_actuator_force(), run.design
    run.verify(); run.report(); run.export(); run.simulate(); run.view()
    again = comorph.Run.load("runs/manipulator")
    comorph.Run.load("runs/killed").resume()  # a killed or stopped run, continued in place

A run with a directory commits its record there after every accepted iteration (a kill loses at
most the iteration in flight, record/run_record.py) and refuses a directory that holds another
run unless `overwrite=True`; `save` writes a finished in-memory run once. Verify, report, export,
simulate and view read or write the run directory, so they need one.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import numpy as np

from comorph.errors import ComorphError
from comorph.pipeline import problem_from_spec
from comorph.problem.multitask import MultiTaskProblem
from comorph.problem.problem import CoDesignProblem
from comorph.record.run_directory import lock_owner
from comorph.record.run_points import load_run_points
from comorph.record.run_record import RESUMABLE, RunRecorder, load_history, load_run, options_from_dict
from comorph.solve.nlp import NLP_SOLVER, NLPOptions, NLPResult, solve_peak_force_nlp
from comorph.solve.objective_step import objective_name
from comorph.solve.optimize import check_starting_point, optimize
from comorph.solve.options import EditMode, IterationRecord, ObjectiveOptions, OptimizeOptions, OptimizeResult, StopReason
from comorph.solve.restoration import restore_feasibility
from comorph.spec import Spec, load_spec

IterationCallback = Callable[[IterationRecord, np.ndarray], None]


class Run:
    """One spec's co-design problem, its starting point and (once optimised) its result."""

    def __init__(self, spec: Spec, problem: CoDesignProblem | MultiTaskProblem, x_initial: np.ndarray, directory: Path | None = None):
        self.spec = spec
        self.problem = problem
        self.x_initial = np.asarray(x_initial, dtype=float)
        self.x = self.x_initial.copy()  # the current point: the last accepted one
        self.result: OptimizeResult | NLPResult | None = None
        self.options: OptimizeOptions | None = None
        self.directory = None if directory is None else Path(directory)
        self.from_run: Path | None = None  # the run directory this one was loaded from
        self.record: dict | None = None  # the run directory's result.json, as last read or written

    @classmethod
    def from_spec(cls, spec: Spec | str | Path, say: Callable[[str], object] | None = None) -> Run:
        """A new run of a spec (a `Spec` or the path of its YAML), starting at the initial motion
        (IK at every frame, a smooth curve between them, forces from the dynamics) of the spec's
        design; with the Hermite transcription moved onto every constraint between frames too
        when it is not there already (solve/restoration.py: Newton QP steps, then if need be one
        IPOPT solve, design held)."""
        spec = spec if isinstance(spec, Spec) else load_spec(spec)
        problem = problem_from_spec(spec)
        return cls(spec, problem, restore_feasibility(problem, problem.initial_guess(), say=say))

    @classmethod
    def load(cls, directory: str | Path) -> Run:
        """A run directory read back: its spec, problem, initial point and last recorded point."""
        loaded = load_run_points(directory)
        run = cls(loaded.problem.robot.spec, loaded.problem, loaded.points["initial"], loaded.directory)
        run.x, run.from_run = loaded.points["final"], loaded.directory
        run.record = loaded.record
        if loaded.record.get("options"):
            run.options = options_from_dict(loaded.record["options"], loaded.directory)
        return run

    @property
    def status(self) -> str | None:
        """The run directory's status as it reads now: running, finished, killed, stopped or failed."""
        return None if self.record is None else self.record["status"]

    def optimize(self, options: OptimizeOptions = OptimizeOptions(), directory: str | Path | None = None, on_iteration: IterationCallback | None = None, overwrite: bool = False) -> OptimizeResult:
        """Run Algorithm 1 from the current point. With a directory (or the run's own), the record
        is written there after every accepted iteration; `on_iteration(record, x)` follows each.
        A directory holding another run is refused unless `overwrite` (which deletes it first)."""
        return self._run(options, directory, on_iteration, lambda callback: optimize(self.problem, self.x, options, on_iteration=callback), overwrite=overwrite)

    def resume(self, on_iteration: IterationCallback | None = None) -> OptimizeResult:
        """Continue a killed or stopped run (Run.load of its directory) in place, with the options it
        was started with: iterations numbered on from the last committed one, history appended, up
        to its iteration limit. The result's history is the whole run's."""
        record = load_run(self.directory) if self.directory is not None else None
        if record is None:
            raise ComorphError("resume continues a run directory: use Run.load(directory).resume()")
        status, done = record["status"], int(record["iterations"])
        if status == "running":
            raise ComorphError(f"{self.directory}: the run is still running ({lock_owner(self.directory)}); wait for it, or stop it first")
        if status not in RESUMABLE:
            advice = "continue from it into a new directory with --from-run" if status == "finished" else "start it again with --overwrite"
            raise ComorphError(f"{self.directory}: the run is {status} ({record.get('stop_reason') or record.get('message') or 'no reason recorded'}), not killed or stopped; {advice}")
        if record.get("options") is None:
            raise ComorphError(f"{self.directory}: an IPOPT run is one solve and cannot be resumed; start it again with --overwrite")
        options = options_from_dict(record["options"], self.directory)
        previous = [IterationRecord(**row) for row in load_history(self.directory, done)]
        recorder = RunRecorder.resume(self.directory, self.spec, self.problem, record)
        start = recorder.x.copy()

        def solve(callback: IterationCallback) -> OptimizeResult:
            if previous and previous[-1].fraction < options.min_fraction:  # it had stalled, killed before it said so
                return OptimizeResult(start, start, [], StopReason.STALLED, f"{previous[-1].request}: {previous[-1].message}")
            if done >= options.iterations:
                return OptimizeResult(start, start, [], StopReason.ITERATION_LIMIT, "")
            return optimize(
                self.problem, start, dataclasses.replace(options, iterations=options.iterations - done), on_iteration=lambda r, x: callback(dataclasses.replace(r, iteration=r.iteration + done), x),
                after=previous[-1] if previous else None,
            )

        def numbered_on(result: OptimizeResult) -> OptimizeResult:
            history = previous + [dataclasses.replace(r, iteration=r.iteration + done) for r in result.history]
            return OptimizeResult(self.x_initial, result.x, history, result.stop_reason, result.message)

        result = self._recorded(recorder, on_iteration, lambda callback: numbered_on(solve(callback)))
        self.x, self.result, self.options = result.x.copy(), result, options
        self.record = load_run(self.directory)
        return result

    def optimize_nlp(self, options: NLPOptions = NLPOptions(), directory: str | Path | None = None, overwrite: bool = False) -> NLPResult:
        """Minimise the peak force with one IPOPT NLP from the current point (the monolithic baseline,
        or a polish after edit steps; `pin_design` for motion only); recorded as one iteration."""
        objective = ObjectiveOptions.from_spec(self.spec.objective)
        if not objective.is_plain_peak:
            raise ComorphError(f"--solver ipopt minimises the peak force alone, and the spec's objective is the {objective_name(self.problem, objective.kind)}{' with bounds' if objective.bounds else ''}; use --solver edit")
        recorded = OptimizeOptions(mode=EditMode.MOTION if options.pin_design else EditMode.FORCE, objective=objective)

        def solve(callback: IterationCallback) -> NLPResult:
            nlp = solve_peak_force_nlp(self.problem, self.x, options)
            callback(nlp.history[0], nlp.x)
            return nlp

        return self._run(recorded, directory, None, solve, solver=NLP_SOLVER, overwrite=overwrite)

    def _run(self, options: OptimizeOptions, directory, on_iteration: IterationCallback | None, solve, solver: str | None = None, overwrite: bool = False):
        objective = check_starting_point(self.problem, self.x, options)  # before anything is written
        options = dataclasses.replace(options, objective=objective)  # recorded as run: the spec's, a weighted sum's normalizers
        if directory is not None:
            self.directory = Path(directory)
        if self.directory is not None and self.from_run is not None and self.directory.resolve() == self.from_run.resolve():
            raise ComorphError(f"directory: {self.directory} is the run this one continues; give another directory so that run is kept")
        recorder = None if self.directory is None else RunRecorder(self.directory, self.spec, self.problem, options, self.x, from_run=self.from_run, solver=solver, overwrite=overwrite)
        start = self.x.copy()
        result = self._recorded(recorder, on_iteration, solve)
        self.x_initial, self.x, self.result, self.options = start, result.x.copy(), result, options
        self.record = None if recorder is None else load_run(self.directory)
        return result

    @staticmethod
    def _recorded(recorder: RunRecorder | None, on_iteration: IterationCallback | None, solve):
        """solve(callback) with every accepted iteration committed to the recorder; an interrupt
        (Ctrl-C, or SIGTERM in the command line) ends the run as `stopped`, an error as `failed`."""

        def callback(record: IterationRecord, x: np.ndarray) -> None:
            if recorder is not None:
                recorder.record_iteration(record, x)
            if on_iteration is not None:
                on_iteration(record, x)

        try:
            result = solve(callback)
        except KeyboardInterrupt:
            if recorder is not None:
                recorder.close("stopped", f"interrupted after iteration {recorder.iterations}; comorph optimize --resume {recorder.directory} continues it")
            raise
        except BaseException as error:
            if recorder is not None:
                recorder.close("failed", f"{type(error).__name__}: {error}")
            raise
        if recorder is not None:
            recorder.finish(result)
        return result

    def save(self, directory: str | Path, overwrite: bool = False) -> Path:
        """Write this run's record (spec, result, design, history) to a directory, once."""
        options = self.options or OptimizeOptions()
        solver = NLP_SOLVER if isinstance(self.result, NLPResult) else None
        recorder = RunRecorder(directory, self.spec, self.problem, options, self.x_initial, from_run=self.from_run, solver=solver, overwrite=overwrite)
        history = self.result.history if self.result is not None else []
        recorder.record_history(history, self.x)
        if self.result is not None:
            recorder.finish(self.result)
        else:
            recorder.close("stopped", "saved before it was optimised; Run.load(directory).resume() optimises it")
        self.directory = Path(directory)
        self.record = load_run(self.directory)
        return self.directory

    # What a designer reads off a run.
    def peak_actuator_force(self, x: np.ndarray | None = None) -> float:
        """The peak actuator force (N or N m) of the current point, or of x."""
        return self.problem.peak_actuator_force(self.x if x is None else x)

    def objectives(self) -> dict[str, dict[str, float]]:
        """Every objective (peak, rms, work, mass; SI units) at the start and at the current point:
        {"initial": {...}, "final": {...}}, as result.json's `objectives`."""
        return {"initial": self.problem.objective_values(self.x_initial), "final": self.problem.objective_values(self.x)}

    @property
    def objective(self) -> ObjectiveOptions:
        """What the run lowers: its options' objective once optimised, else the spec's."""
        return self.options.objective if self.options is not None and self.options.objective is not None else ObjectiveOptions.from_spec(self.spec.objective)

    @property
    def design(self) -> dict[str, float]:
        """The current design parameters by name (SI units)."""
        return self.problem.design_dict(self.x)

    @property
    def initial_design(self) -> dict[str, float]:
        return self.problem.design_dict(self.x_initial)

    # What the other commands do, on the run directory.
    def _saved(self, what: str) -> Path:
        if self.directory is None or not (self.directory / "result.json").is_file():
            raise ComorphError(f"{what} reads the run directory: optimize with directory=..., or call run.save(directory) first")
        return self.directory

    def report(self, out: str | Path | None = None) -> Path:
        """Write the self-contained HTML report (default: <directory>/report.html); returns its path."""
        from comorph.view.report import write_report  # matplotlib loads only here

        return write_report(self._saved("report"), out=out)

    def export(self, out: str | Path | None = None, formats: list | None = None, rate_hz: float = 1000.0) -> list[Path]:
        """Write URDF, MJCF and motion CSV (the motion curve at `rate_hz` rows per second) of the initial
        and final points (default: <directory>/export)."""
        from comorph.export.run_export import ExportFormat, export_run

        directory = self._saved("export")
        return export_run(directory, Path(out) if out is not None else directory / "export", formats or list(ExportFormat), rate_hz)

    def simulate(self, options=None) -> dict:
        """Replay the initial and final motions in MuJoCo: {task: {"initial": report, "final": report}};
        their figures are written to <directory>/simulation.json."""
        from comorph.replay.simulate import SimulationOptions, simulate_run, write_simulation_json

        options = options or SimulationOptions()
        replays = simulate_run(self._points("simulate"), options)
        write_simulation_json(self.directory, replays, options)
        return replays

    def verify(self, options=None) -> dict:
        """Check that the initial and final points hold in physics (the dense check and the MuJoCo
        replay, comorph.verify); writes <directory>/verification.json and returns what it holds."""
        from comorph.verify.verification import VerifyOptions, verify_run

        return verify_run(self._points("verify"), options or VerifyOptions())

    def _points(self, what: str):
        """The run directory's points as this run holds them (no second read of the record)."""
        from comorph.record.run_points import RunPoints

        return RunPoints(self._saved(what), self.problem, {"initial": self.x_initial, "final": self.x})

    def view(self, port: int = 8080, open_browser: bool = True, block: bool = True):
        """Serve the 3-D viewer of both designs on 127.0.0.1 and print its URL. With block=False,
        return the Viewer (call .stop() to end it), e.g. in a notebook."""
        from comorph.view.scene import run_scenes
        from comorph.view.viewer import Viewer, serve

        scenes = run_scenes(self._saved("view"))
        if block:
            serve(scenes, port, open_browser=open_browser)
            return None
        viewer = Viewer(scenes, port)
        print(f"comorph viewer: {viewer.url}")
        return viewer

    def __repr__(self) -> str:
        where = f", directory={str(self.directory)!r}" if self.directory is not None else ""
        return f"Run({self.spec.name!r}, peak {self.peak_actuator_force():.4g}{where})"
