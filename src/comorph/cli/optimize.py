"""`comorph optimize SPEC`: co-optimise design and motion, writing the run record as it goes, then
verify both points in physics (comorph verify) and write the report."""

from __future__ import annotations

import signal
import warnings
from contextlib import contextmanager
from pathlib import Path

import typer
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from comorph.cli.common import console, fail, new_run_directory, show_warning
from comorph.cli.verify import print_verification
from comorph.errors import ComorphError
from comorph.examples import bundled_spec
from comorph.record.run_directory import check_run_directory
from comorph.record.table import effort_label
from comorph.run import Run
from comorph.solve.nlp import NLPResult, OptimizeSolver, nlp_options_for
from comorph.solve.objective_step import measure_text, objective_name, objective_value
from comorph.solve.optimize import check_starting_point
from comorph.solve.options import EditMode, ForceStrategy, OptimizeOptions, OptimizeResult, StopReason, effort_text
from comorph.spec import OBJECTIVE_TERMS, ObjectiveKind, Transcription, load_spec, with_objective, with_transcription


def chosen_mode(mode: EditMode | None, parameter: str | None, delta: float | None) -> EditMode:
    """The edit mode: as given, or param when --param or --delta is given without --mode (a length
    edit must never silently run force co-design); --param with another --mode is refused."""
    edits = parameter is not None or delta is not None
    if mode is None:
        mode = EditMode.PARAMETER if edits else EditMode.FORCE
    if edits and mode is not EditMode.PARAMETER:
        given = "--param" if parameter is not None else "--delta"
        fail(f"{given} edits one design parameter, but --mode {mode.value} lowers the peak force; drop --mode (or give --mode param), or drop --param and --delta")
    if mode is EditMode.PARAMETER and (parameter is None or delta is None):
        fail("--mode param needs --param NAME and --delta VALUE (SI units, e.g. --param link1_length --delta 0.001 for +1 mm per step)")
    return mode


def stop_text(result: OptimizeResult | NLPResult, iterations: int, lowered: str = "peak") -> str:
    """Why the run stopped, for the robot's designer: what stopped it, then what the last step asked for."""
    if isinstance(result, NLPResult):  # one solve, not edit iterations
        return f"stopped: {result.stop_reason.value}. {result.message}".rstrip()
    text = f"stopped after {len(result.history)} of {iterations} iterations: {result.stop_reason.value}."
    if result.stop_reason is StopReason.ITERATION_LIMIT:
        return text + f" More iterations (--iterations) may lower the {lowered} further."
    return f"{text} {result.message}" if result.message else text

# What a run's options are made of (parameter: as written): --resume takes them from the run, so none may be given with it.
RUN_CHOICES = {
    "spec_path": "SPEC", "mode": "--mode", "parameter": "--param", "delta": "--delta", "iterations": "--iterations", "rate": "--rate", "strategy": "--strategy",
    "out": "--out", "from_run": "--from-run", "solver": "--solver", "overwrite": "--overwrite", "transcription": "--transcription", "collocation": "--collocation",
    "objective": "--objective",
}


class StopRequest:
    """Ctrl-C (SIGINT) or SIGTERM. While the edit steps iterate (`deferred`), the first one stops the
    run after the iteration in flight is committed, as `stopped` for --resume to continue: an
    interrupt raised inside a CasADi evaluation is lost or garbles its outputs. A second one, or
    one at any other time, interrupts at once."""

    def __init__(self):
        self.deferred, self.requested = False, False

    def handle(self, signum, frame) -> None:
        if self.deferred and not self.requested:
            self.requested = True
            return
        raise KeyboardInterrupt

    def check(self) -> None:
        """Called after each committed iteration."""
        if self.requested:
            raise KeyboardInterrupt


@contextmanager
def stop_requests():
    request = StopRequest()
    previous = {number: signal.signal(number, request.handle) for number in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield request
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)


def register(app: typer.Typer) -> None:
    @app.command("optimize")
    def optimize_command(
        ctx: typer.Context,
        spec_path: Path | None = typer.Argument(None, metavar="SPEC", help="Robot and task spec (YAML). Default: the bundled manipulator."),
        mode: EditMode | None = typer.Option(None, "--mode", show_default=False, help="force (default): co-design; motion: design pinned; param: edit one parameter (the default when --param is given)."),
        parameter: str | None = typer.Option(None, "--param", help="Design parameter to edit (implies --mode param)."),
        delta: float | None = typer.Option(None, "--delta", help="Change of --param per iteration, SI units (0.001 = +1 mm)."),
        iterations: int = typer.Option(1000, "--iterations", min=1, help="Iteration limit (the paper used 1000)."),
        rate: float = typer.Option(0.01, "--rate", help="Share of the peak force removed per iteration (force and motion modes)."),
        strategy: ForceStrategy = typer.Option(ForceStrategy.MINIMAX, "--strategy", help="force and motion modes: minimax (lower every force near the peak at once; lower peaks on every bundled example, see benchmarks/RESULTS.md) or paper (pin the single peak force, the paper's rule)."),
        out: Path | None = typer.Option(None, "--out", help="Run directory. Default: runs/<spec name>-<mode>."),
        from_run: Path | None = typer.Option(None, "--from-run", help="Start from the final design and motion of an earlier run."),
        report: bool = typer.Option(True, "--report/--no-report", help="Write report.html into the run directory at the end."),
        verify: bool = typer.Option(True, "--verify/--no-verify", help="Check at the end that both points hold in physics (dense dynamics, limits between frames, MuJoCo replay; see comorph verify) and write verification.json."),
        solver: OptimizeSolver = typer.Option(OptimizeSolver.EDIT, "--solver", help="edit: edit steps (Algorithm 1); ipopt: one NLP minimising the peak force (force or motion mode), e.g. to polish a run with --from-run."),
        resume: Path | None = typer.Option(None, "--resume", metavar="RUN", help="Continue a killed or stopped run in place, with its own options, numbering iterations on."),
        overwrite: bool = typer.Option(False, "--overwrite", help="Replace the run already in --out (deleting that directory first)."),
        transcription: Transcription | None = typer.Option(None, "--transcription", show_default=False, help="Override the spec's task.transcription: hermite (one continuous curve, the physics at collocation points between frames too) or frames (the paper's: the motion at its frames only)."),
        collocation: int | None = typer.Option(None, "--collocation", show_default=False, help="Override the spec's task.collocation: collocation points inside every interval (hermite)."),
        objective: ObjectiveKind | None = typer.Option(None, "--objective", show_default=False, help="Override the spec's objective.kind (force and motion modes): peak (default), rms (actuator force over the motion), work (positive mechanical work), mass, or weighted (the spec's objective.weights); the spec's objective.bounds still hold."),
    ) -> None:
        """Co-optimise design and motion so the task needs less actuator force."""
        warnings.showwarning = show_warning
        mode = chosen_mode(mode, parameter, delta)
        try:
            if resume is not None:
                given = [written for name, written in RUN_CHOICES.items() if getattr(ctx.get_parameter_source(name), "name", "") == "COMMANDLINE"]
                if given:
                    fail(f"{given[0]}: --resume continues {resume} with its own options; drop {given[0]}")
                run = Run.load(resume)
                mode, out = EditMode(run.record["mode"]), resume
                iterations = run.options.iterations if run.options is not None else 1
            elif from_run is not None:
                if spec_path is not None:
                    fail("give either SPEC or --from-run, not both; --from-run uses the spec of that run")
                if transcription is not None or collocation is not None:
                    fail("--transcription and --collocation apply to a new run of a SPEC; --from-run keeps the motion of that run as it is")
                if objective is not None:
                    fail("--objective applies to a new run of a SPEC; --from-run lowers what the spec of that run says (its objective.kind)")
                if out is not None and out.resolve() == from_run.resolve():
                    fail(f"--out: {out} is the run this one continues; give another --out so that run is kept")
                if out is not None:
                    check_run_directory(out, overwrite, command_line=True)
                run = Run.load(from_run)
            else:
                if out is not None:
                    check_run_directory(out, overwrite, command_line=True)
                spec = with_objective(with_transcription(load_spec(spec_path or bundled_spec()), transcription, collocation), objective)
                run = Run.from_spec(spec, say=console.print)
            options = OptimizeOptions(mode=mode, iterations=iterations, parameter=parameter, delta=delta, rate=rate, strategy=strategy)
            out = out or new_run_directory(f"{run.spec.name}-{mode.value}")
            problem = run.problem
            x0 = run.x_initial.copy() if resume is not None else run.x.copy()  # a resumed run reports from its own start
            peak0 = problem.peak(x0)
            unit = {a.name: a.unit for a in problem.robot.actuators}  # N or N m, by the critical actuator
            resumed = f", resumed after iteration {run.record['iterations']}" if resume is not None else ""
            lowered = run.options.objective if resume is not None and run.options is not None and run.options.objective is not None else run.objective
            kind = lowered.kind.value
            lowering = "" if mode is EditMode.PARAMETER or lowered.is_plain_peak else f", lowering the {objective_name(problem, kind)}" + (" within bounds on " + ", ".join(objective_name(problem, t) for t in lowered.bounds) if lowered.bounds else "")
            console.print(f"[bold]{escape(run.spec.name)}[/]: {problem.layout.size} variables, mode {mode.value}{lowering}, initial peak {effort_text(peak0.force, problem.robot.actuators[peak0.actuator].unit)}{resumed}")
            if resume is None and solver is OptimizeSolver.EDIT:
                check_starting_point(problem, run.x, options)  # a bad objective or bound says so before the progress bar
            with stop_requests() as stop:
                if resume is None and solver is OptimizeSolver.IPOPT:
                    result = run.optimize_nlp(nlp_options_for(mode), directory=out, overwrite=overwrite)
                else:
                    columns = [TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn()]
                    with Progress(*columns, console=console, transient=False) as progress:
                        bar = progress.add_task("starting", total=iterations, completed=run.record["iterations"] if resume is not None else 0)

                        def on_iteration(record, x) -> None:
                            text = f"peak {effort_text(record.peak_actuator_force, unit[record.peak_actuator]):>10}  E {record.constraint_error:.1e}"
                            if kind != "peak" and mode is not EditMode.PARAMETER:
                                text = f"{objective_name(problem, kind)} {measure_text(problem, kind, objective_value(problem, x, lowered)):>10}  " + text
                            progress.update(bar, completed=record.iteration, description=text)
                            stop.check()

                        stop.deferred = True
                        result = run.resume(on_iteration) if resume is not None else run.optimize(options, directory=out, on_iteration=on_iteration, overwrite=overwrite)
            if stop.requested:  # it came after the last iteration: the run is complete
                fail(f"interrupted as the run finished; its record in {out} is complete, verification and report skipped")
        except ComorphError as error:
            fail(str(error))
        except KeyboardInterrupt:
            fail(f"interrupted; the accepted iterations so far are in {out}, and comorph optimize --resume {out} continues the run" if out else "interrupted before the run started")
        final = problem.peak(result.x)
        change = 100.0 * (final.force - peak0.force) / peak0.force
        console.print(stop_text(result, iterations, objective_name(problem, kind) if mode is not EditMode.PARAMETER else "peak"), highlight=False, soft_wrap=True)
        units = problem.robot.actuators[peak0.actuator].unit, problem.robot.actuators[final.actuator].unit
        console.print(f"{effort_label({a.unit for a in problem.robot.actuators}, with_unit=False)} {effort_text(peak0.force, units[0])} -> {effort_text(final.force, units[1])} ({change:+.1f} %), E = {problem.constraint_error(result.x):.1e}", highlight=False)
        if run.spec.multi_task:
            before, after = problem.peak_per_task(x0), problem.peak_per_task(result.x)
            task_unit = problem.robot.actuators[final.actuator].unit
            console.print("per task: " + ", ".join(f"{name} {effort_text(before[name], task_unit)} -> {effort_text(after[name], task_unit)}" for name in before), highlight=False)
        before, after = problem.objective_values(x0), problem.objective_values(result.x)
        console.print("objectives: " + ", ".join(f"{objective_name(problem, term)} {measure_text(problem, term, before[term])} -> {measure_text(problem, term, after[term])}" for term in OBJECTIVE_TERMS), highlight=False, soft_wrap=True)
        console.print(f"run record: {out}/result.json, history.jsonl, design.yaml", highlight=False, soft_wrap=True)
        try:
            if verify:  # before the report, which shows the verification first
                print_verification(run.verify())
                console.print(f"verification: {out}/verification.json", highlight=False)
            if report:
                console.print(f"report: {run.report()}", highlight=False, soft_wrap=True)
        except ComorphError as error:
            fail(f"{error} (the run record in {out} is complete)")
        look = f"open {out / 'report.html'} in a browser, or" if report else f"comorph report {out} writes the report;"
        console.print(f"look at it: {look} comorph view {out} for both designs in 3-D", highlight=False, soft_wrap=True)
