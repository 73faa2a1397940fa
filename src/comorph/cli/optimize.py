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
from comorph.run import Run
from comorph.solve.nlp import OptimizeSolver, nlp_options_for
from comorph.solve.options import EditMode, ForceStrategy, OptimizeOptions

# What a run's options are made of (parameter: as written): --resume takes them from the run, so none may be given with it.
RUN_CHOICES = {"spec_path": "SPEC", "mode": "--mode", "parameter": "--param", "delta": "--delta", "iterations": "--iterations", "rate": "--rate", "strategy": "--strategy", "out": "--out", "from_run": "--from-run", "solver": "--solver", "overwrite": "--overwrite"}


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
        mode: EditMode = typer.Option(EditMode.FORCE, "--mode", help="force: co-design; motion: design pinned; param: edit one parameter."),
        parameter: str | None = typer.Option(None, "--param", help="Design parameter to edit (--mode param)."),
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
    ) -> None:
        """Co-optimise design and motion so the task needs less actuator force."""
        warnings.showwarning = show_warning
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
                if out is not None and out.resolve() == from_run.resolve():
                    fail(f"--out: {out} is the run this one continues; give another --out so that run is kept")
                if out is not None:
                    check_run_directory(out, overwrite, command_line=True)
                run = Run.load(from_run)
            else:
                if out is not None:
                    check_run_directory(out, overwrite, command_line=True)
                run = Run.from_spec(spec_path or bundled_spec(), say=console.print)
            options = OptimizeOptions(mode=mode, iterations=iterations, parameter=parameter, delta=delta, rate=rate, strategy=strategy)
            out = out or new_run_directory(f"{run.spec.name}-{mode.value}")
            problem = run.problem
            x0 = run.x_initial.copy() if resume is not None else run.x.copy()  # a resumed run reports from its own start
            peak0 = problem.peak(x0)
            unit = {a.name: a.unit for a in problem.robot.actuators}  # N or N m, by the critical actuator
            resumed = f", resumed after iteration {run.record['iterations']}" if resume is not None else ""
            console.print(f"[bold]{escape(run.spec.name)}[/]: {problem.layout.size} variables, mode {mode.value}, initial peak {peak0.force:.4g} {problem.robot.actuators[peak0.actuator].unit}{resumed}")
            with stop_requests() as stop:
                if resume is None and solver is OptimizeSolver.IPOPT:
                    result = run.optimize_nlp(nlp_options_for(mode), directory=out, overwrite=overwrite)
                else:
                    columns = [TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn()]
                    with Progress(*columns, console=console, transient=False) as progress:
                        bar = progress.add_task("starting", total=iterations, completed=run.record["iterations"] if resume is not None else 0)

                        def on_iteration(record, x) -> None:
                            text = f"peak {record.peak_actuator_force:8.4g} {unit[record.peak_actuator]}  E {record.constraint_error:.1e}"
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
        console.print(f"stopped after {len(result.history)} iterations: {result.stop_reason.value}" + (f" ({result.message})" if result.message else ""))
        units = problem.robot.actuators[peak0.actuator].unit, problem.robot.actuators[final.actuator].unit
        console.print(f"peak actuator force {peak0.force:.4g} {units[0]} -> {final.force:.4g} {units[1]} ({change:+.1f} %), E = {problem.constraint_error(result.x):.1e}")
        if run.spec.multi_task:
            before, after = problem.peak_per_task(x0), problem.peak_per_task(result.x)
            console.print("per task: " + ", ".join(f"{name} {before[name]:.3g} -> {after[name]:.3g}" for name in before))
        console.print(f"run record: {out}/result.json, history.jsonl, design.yaml")
        try:
            if verify:  # before the report, which shows the verification first
                print_verification(run.verify())
                console.print(f"verification: {out}/verification.json", highlight=False)
            if report:
                console.print(f"report: {run.report()}")
        except ComorphError as error:
            fail(f"{error} (the run record in {out} is complete)")
