"""The command line: `comorph optimize` and `comorph show`, thin over the Python API."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path
from typing import Optional

import numpy as np
import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from comorph import problem_from_spec
from comorph.errors import ComorphError, SpecWarning
from comorph.examples import bundled_spec
from comorph.results.record import RunRecorder, load_run
from comorph.results.table import comparison_table
from comorph.solve import EditMode, OptimizeOptions, optimize
from comorph.solve.optimize import check_starting_point
from comorph.solve.strategies import ForceStrategy
from comorph.solve.nlp import OptimizeSolver, nlp_options_for, solve_peak_force_nlp
from comorph.spec import load_spec

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False, help="Co-design a robot's parameters and motion so its task needs less actuator force.")
console = Console()
errors = Console(stderr=True)


def _fail(message: str) -> None:
    errors.print(f"[bold red]error:[/] {message}", highlight=False, soft_wrap=True)
    raise typer.Exit(code=2)


def _new_run_directory(default: Path) -> Path:
    """The default run directory, or default-2, -3, ... so an earlier run is never overwritten."""
    candidate, k = default, 1
    while (candidate / "result.json").exists():
        k += 1
        candidate = default.with_name(f"{default.name}-{k}")
    return candidate


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    prefix = "warning" if issubclass(category, SpecWarning) else category.__name__
    errors.print(f"[yellow]{prefix}:[/] {message}", highlight=False, soft_wrap=True)


@app.command("optimize")
def optimize_command(
    spec_path: Optional[Path] = typer.Argument(None, metavar="SPEC", help="Robot and task spec (YAML). Default: the bundled manipulator."),
    mode: EditMode = typer.Option(EditMode.FORCE, "--mode", help="force: co-design; motion: design pinned; param: edit one parameter."),
    parameter: Optional[str] = typer.Option(None, "--param", help="Design parameter to edit (--mode param)."),
    delta: Optional[float] = typer.Option(None, "--delta", help="Change of --param per iteration, SI units (0.001 = +1 mm)."),
    iterations: int = typer.Option(1000, "--iterations", min=1, help="Iteration limit (the paper used 1000)."),
    rate: float = typer.Option(0.01, "--rate", help="Share of the peak force removed per iteration (force and motion modes)."),
    strategy: ForceStrategy = typer.Option(ForceStrategy.MINIMAX, "--strategy", help="force and motion modes: minimax (lower every force near the peak at once; lower peaks on every bundled example, see benchmarks/RESULTS.md) or paper (pin the single peak force, the paper's rule)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Run directory. Default: runs/<spec name>-<mode>."),
    from_run: Optional[Path] = typer.Option(None, "--from-run", help="Start from the final design and motion of an earlier run."),
    report: bool = typer.Option(True, "--report/--no-report", help="Write report.html into the run directory at the end."),
    solver: OptimizeSolver = typer.Option(OptimizeSolver.EDIT, "--solver", help="edit: edit steps (Algorithm 1); ipopt: one NLP minimising the peak force (force or motion mode), e.g. to polish a run with --from-run."),
) -> None:
    """Co-optimise design and motion so the task needs less actuator force."""
    warnings.showwarning = _show_warning
    requested_out = out
    try:
        if from_run is not None:
            if spec_path is not None:
                _fail("give either SPEC or --from-run, not both; --from-run uses the spec of that run")
            spec = load_spec(from_run / "spec.yaml")
            problem = problem_from_spec(spec)
            x0 = np.asarray(load_run(from_run)["x_final"], dtype=float)
            if x0.shape != (problem.layout.size,):
                _fail(f"--from-run: {from_run} does not match its spec.yaml; start again from the spec")
        else:
            spec = load_spec(spec_path or bundled_spec())
            problem = problem_from_spec(spec)
            x0 = problem.initial_guess()
        options = OptimizeOptions(mode=mode, iterations=iterations, parameter=parameter, delta=delta, rate=rate, strategy=strategy)
        nlp_options = nlp_options_for(mode) if solver is OptimizeSolver.IPOPT else None
        out = requested_out or _new_run_directory(Path("runs") / f"{spec.name}-{mode.value}")
        if from_run is not None and out.resolve() == from_run.resolve():
            _fail(f"--out: {out} is the run this one continues; give another --out so that run is kept")
        check_starting_point(problem, x0, options)  # before anything is written
        recorder = RunRecorder(out, spec, problem, options, x0, from_run=from_run, solver="IPOPT NLP (peak force, epigraph form)" if nlp_options is not None else None)
        peak0, _, critical0 = problem.peak_actuator_force(x0)
        unit = {a.name: a.unit for a in problem.robot.actuators}  # N or N m, by the critical actuator
        console.print(f"[bold]{spec.name}[/]: {problem.layout.size} variables, mode {mode.value}, initial peak {peak0:.4g} {problem.robot.actuators[critical0].unit}")
        if nlp_options is not None:  # one record: the NLP's result
            result = solve_peak_force_nlp(problem, x0, nlp_options)
            recorder.record_iteration(result.history[0], result.x)
        else:
            columns = [TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn()]
            with Progress(*columns, console=console, transient=False) as progress:
                task = progress.add_task("starting", total=iterations)

                def on_iteration(record, x) -> None:
                    recorder.record_iteration(record, x)
                    text = f"peak {record.peak_actuator_force:8.4g} {unit[record.peak_actuator]}  E {record.constraint_error:.1e}"
                    progress.update(task, completed=record.iteration, description=text)

                result = optimize(problem, x0, options, on_iteration=on_iteration)
        recorder.finish(result)
    except ComorphError as error:
        _fail(str(error))
    except KeyboardInterrupt:
        _fail(f"interrupted; the accepted iterations so far are in {out}" if out else "interrupted before the run started")
    final, _, critical = problem.peak_actuator_force(result.x)
    change = 100.0 * (final - peak0) / peak0
    console.print(f"stopped after {len(result.history)} iterations: {result.stop_reason.value}" + (f" ({result.message})" if result.message else ""))
    units = problem.robot.actuators[critical0].unit, problem.robot.actuators[critical].unit
    console.print(f"peak actuator force {peak0:.4g} {units[0]} -> {final:.4g} {units[1]} ({change:+.1f} %), E = {problem.constraint_error(result.x):.1e}")
    if spec.multi_task:
        before, after = problem.peak_per_task(x0), problem.peak_per_task(result.x)
        console.print("per task: " + ", ".join(f"{name} {before[name]:.3g} -> {after[name]:.3g}" for name in before))
    console.print(f"run record: {out}/result.json, history.jsonl, design.yaml")
    if report:
        from comorph.results.report import write_run_report  # matplotlib loads only here

        console.print(f"report: {write_run_report(out)}")


@app.command("show")
def show_command(runs: list[Path] = typer.Argument(..., metavar="RUN...", help="Run directories to compare.")) -> None:
    """Print the paper's Table-2 style comparison of one or more runs."""
    try:
        records = [load_run(run) for run in runs]
    except ComorphError as error:
        _fail(str(error))
    console.print(comparison_table(records))


# Commands that live beside the stage they serve register themselves here, one line each:
# a module defines `register(app: typer.Typer) -> None` and is listed below.
COMMAND_MODULES: list[str] = ["comorph.results.report_command", "comorph.results.export_command", "comorph.results.simulate_command", "comorph.results.view_command", "comorph.model.import_command"]


def _register_commands() -> None:
    import importlib

    for name in COMMAND_MODULES:
        importlib.import_module(name).register(app)


_register_commands()


def main() -> None:  # pragma: no cover - entry point
    app(sys.argv[1:])
