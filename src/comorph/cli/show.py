"""`comorph show RUN...`: the comparison table of one or more runs, a column per run named by its
directory (a starting point per robot)."""

from __future__ import annotations

from pathlib import Path

import typer

from comorph.cli.common import console, fail
from comorph.errors import ComorphError
from comorph.record.table import compared_runs, comparison_table


def register(app: typer.Typer) -> None:
    @app.command("show")
    def show_command(runs: list[Path] = typer.Argument(..., metavar="RUN...", help="Run directories to compare.")) -> None:
        """Compare runs: design (mm) and peak force of each, a column per run named by its directory."""
        try:
            records = compared_runs(runs)
        except ComorphError as error:
            fail(str(error))
        console.print(comparison_table(records))
