"""`comorph report RUN`: the self-contained HTML report of a run (see comorph.results.report).

The report module (and matplotlib) is imported only when the command runs, so the CLI starts fast.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer


def register(app: typer.Typer) -> None:
    @app.command("report")
    def report_command(
        run: Path = typer.Argument(..., metavar="RUN", help="Run directory (the --out of comorph optimize)."),
        compare: list[Path] = typer.Option([], "--compare", help="Another run to compare with, as a column of the table (repeatable)."),
        out: Optional[Path] = typer.Option(None, "--out", help="The HTML file. Default: RUN/report.html. The figures go to figures/ beside it."),
        frame: Optional[int] = typer.Option(None, "--frame", help="Frame of the design picture. Default: the frame of the final peak force."),
    ) -> None:
        """Write one self-contained HTML report (opens offline) with the comparison, plots and spec."""
        from comorph.cli import _fail, console
        from comorph.errors import ComorphError
        from comorph.results.report import write_report

        try:
            path = write_report(run, compare, out, frame)
        except ComorphError as error:
            _fail(str(error))
        console.print(f"report: {path} (figures as PNG and SVG in {path.parent / 'figures'})")
