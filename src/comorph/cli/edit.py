"""`comorph edit SPEC_OR_RUN`: the design editor in the browser (the paper's interactive mode).

viser and the editor are imported only when the command runs, so the CLI starts fast.
"""

from __future__ import annotations

from pathlib import Path

import typer

from comorph.cli.common import console, fail
from comorph.errors import ComorphError
from comorph.view.local_origin import HOST, LOOPBACK_NAMES


def register(app: typer.Typer) -> None:
    @app.command("edit")
    def edit_command(
        source: Path = typer.Argument(..., metavar="SPEC_OR_RUN", help="A spec YAML, or a run directory (editing starts from its final point)."),
        port: int = typer.Option(8080, "--port", min=0, max=65535, help="Port (the next free one if taken; 0: any free port)."),
        no_open: bool = typer.Option(False, "--no-open", help="Do not open a browser; just print the address."),
        host: str = typer.Option(HOST, "--host", help="Address to listen on: 127.0.0.1 (this machine only) unless you mean otherwise."),
    ) -> None:
        """Edit a design in the browser: change any parameter, lower the peak force, undo, save a run (on 127.0.0.1 only) until Ctrl-C."""
        from comorph.editor import EditorPage, EditSession
        from comorph.editor.page import serve

        if host.strip("[]") not in {name.strip("[]") for name in LOOPBACK_NAMES}:
            console.print(
                f"[bold yellow]warning:[/] --host {host}: the editor is open to every machine that can reach that address, and whoever reaches it can "
                "change designs and write run directories here; use it on a network you trust only",
                highlight=False,
            )
        try:
            page = EditorPage(EditSession.open(source), port, host=host)
        except ComorphError as error:
            fail(str(error))
        serve(page, open_browser=not no_open, say=console.print)
