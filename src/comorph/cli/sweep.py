"""`comorph sweep STUDY.yaml`: run a design study's cases on Dask (comorph.study), with a progress
bar of done / running / failed cases, then print where the table and the report are."""

from __future__ import annotations

import warnings
from pathlib import Path

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from comorph.cli.common import console, fail, show_warning
from comorph.errors import ComorphError
from comorph.study.study_file import load_study
from comorph.study.sweep import check_cluster_choice, sweep
from comorph.study.table import STUDY_CSV, STUDY_JSON, STUDY_REPORT


def counts_text(counts: dict) -> str:
    skipped = f", {counts['skipped']} finished before" if counts["skipped"] else ""
    return f"done {counts['done']}  running {counts['running']}  failed {counts['failed']}  pending {counts['pending']}{skipped}"


def register(app: typer.Typer) -> None:
    @app.command("sweep")
    def sweep_command(
        study_path: Path = typer.Argument(..., metavar="STUDY", help="Study file (YAML): a base spec, what varies in it, how the cases run."),
        workers: int | None = typer.Option(None, "--workers", show_default=False, help="Worker processes of the local Dask cluster (default: one per core)."),
        scheduler: str | None = typer.Option(None, "--scheduler", help="Run on an existing Dask cluster, e.g. tcp://HOST:8786 (its workers must see --out)."),
        out: Path | None = typer.Option(None, "--out", help="The study's folder. Default: runs/<study name>."),
        iterations: int | None = typer.Option(None, "--iterations", show_default=False, help="Iteration limit of every case (replaces the study's run.iterations)."),
    ) -> None:
        """Run a design study: one run per case on Dask, the study table and its Pareto front."""
        warnings.showwarning = show_warning
        try:
            check_cluster_choice(workers, scheduler)
            study = load_study(study_path, iterations=iterations)
            folder = out or study.default_out
            console.print(f"[bold]{study.name}[/]: {len(study.cases)} case{'s' if len(study.cases) != 1 else ''} of {study.spec_path.name}, varying {', '.join(study.paths)}; into {folder}", highlight=False, soft_wrap=True)
            columns = [TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn()]
            with Progress(*columns, console=console, transient=False) as progress:
                bar = progress.add_task("starting", total=len(study.cases))

                def on_progress(counts: dict) -> None:
                    progress.update(bar, completed=counts["done"] + counts["failed"], description=counts_text(counts))

                rows = sweep(study, workers=workers, scheduler=scheduler, out=folder, on_progress=on_progress)
        except ComorphError as error:
            fail(str(error))
        except KeyboardInterrupt:
            fail("interrupted; every finished case is kept, and the same comorph sweep runs the others")
        for row in rows:
            if row["status"] == "failed":
                console.print(f"[red]failed[/] {row['case']}: {row['error']}", highlight=False, soft_wrap=True)
        front = [row["case"] for row in rows if row["pareto"]]
        missing = [name for name in study.file.pareto if any(row["status"] == "done" for row in rows) and all(row.get("replay_peak" if name == "replay_peak" else f"{name}_final") is None for row in rows)]
        why = f" (no case recorded {', '.join(missing)})" if missing and not front else ""
        console.print(f"Pareto front over {', '.join(study.file.pareto)}: {', '.join(front) or 'no case'}{why}", highlight=False, soft_wrap=True)
        console.print(f"study table: {folder / STUDY_CSV}, {folder / STUDY_JSON}; report: {folder / STUDY_REPORT}", highlight=False, soft_wrap=True)
        if any(row["status"] == "failed" for row in rows):
            raise typer.Exit(code=1)
