"""`comorph examples`: list the bundled examples, one line each; `comorph examples copy NAME [DEST]`
copies one out to edit and run."""

from __future__ import annotations

from pathlib import Path

import typer

from comorph.cli.common import console, fail
from comorph.errors import ComorphError
from comorph.examples import copy_example, example_directory, example_names, example_summary


def register(app: typer.Typer) -> None:
    examples = typer.Typer(add_completion=False, help="List the bundled example robots, or copy one to edit (comorph examples copy NAME).")
    app.add_typer(examples, name="examples")

    @examples.callback(invoke_without_command=True)
    def list_command(context: typer.Context) -> None:
        """List the bundled examples: name, what it is, its specs."""
        if context.invoked_subcommand is not None:
            return
        names = example_names()
        width = max(map(len, names))
        for name in names:
            specs = sorted(p.name for p in example_directory(name).glob("*.yaml"))
            console.print(f"{name:<{width}}  {example_summary(name)} ({', '.join(specs) if specs else 'see its README'})", highlight=False, soft_wrap=True)
        console.print("copy one to edit: comorph examples copy NAME [DEST]; run one as is: comorph optimize SPEC", highlight=False, soft_wrap=True)

    @examples.command("copy")
    def copy_command(
        name: str = typer.Argument(..., metavar="NAME", help="A bundled example (comorph examples lists them)."),
        destination: Path | None = typer.Argument(None, metavar="[DEST]", help="The folder to create. Default: ./NAME."),
    ) -> None:
        """Copy a bundled example (its specs, side files and README) into a new folder."""
        try:
            target = copy_example(name, destination)
        except ComorphError as error:
            fail(str(error))
        specs = sorted(target.glob("*.yaml"))
        console.print(f"copied {name} to {target}/", highlight=False)
        if specs:
            console.print(f"run it: comorph optimize {specs[0]}", highlight=False)
