"""The `comorph` command: one Typer app, each command in its own module of this package, registered
here in the order `comorph --help` lists them."""

from __future__ import annotations

import importlib
import sys

import typer

from comorph.version import __version__

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False, help="Co-design a robot's parameters and motion so its task needs less actuator force.")

# Each module defines `register(app: typer.Typer) -> None`; a new command is one more line here.
COMMAND_MODULES: list[str] = [
    "comorph.cli.optimize",
    "comorph.cli.show",
    "comorph.cli.report",
    "comorph.cli.export",
    "comorph.cli.simulate",
    "comorph.cli.verify",
    "comorph.cli.sweep",
    "comorph.cli.view",
    "comorph.cli.edit",
    "comorph.cli.import_urdf",
    "comorph.cli.examples",
    "comorph.cli.new",
]

for _name in COMMAND_MODULES:
    importlib.import_module(_name).register(app)


def _print_version(value: bool) -> None:
    if value:
        typer.echo(f"comorph {__version__}")
        raise typer.Exit()


@app.callback()
def _main(version: bool = typer.Option(False, "--version", callback=_print_version, is_eager=True, help="Print the version and exit.")) -> None:
    """Co-design a robot's parameters and motion so its task needs less actuator force."""


def main() -> None:  # pragma: no cover - entry point
    app(sys.argv[1:])
