"""What every command shares: the consoles, the one-line error exit, warnings as one-liners, numbers
read with a one-line error, and choosing a run directory that never overwrites an earlier run."""

from __future__ import annotations

import math
from pathlib import Path
from typing import NoReturn

import typer
from rich.console import Console
from rich.markup import escape

from comorph.errors import SpecWarning
from comorph.record.run_directory import default_run_directory

console = Console()
errors = Console(stderr=True)


def fail(message: str) -> NoReturn:
    """Print `error: message` on stderr and exit with status 2 (no traceback)."""
    errors.print(f"[bold red]error:[/] {escape(message)}", highlight=False, soft_wrap=True)  # a name may hold '[/]'
    raise typer.Exit(code=2)


def new_run_directory(name: str, parent: Path = Path("runs")) -> Path:
    """The default run directory runs/<name>, or <name>-2, -3, ... so an earlier run is never
    overwritten; always inside runs/, whatever the name (`../x` or `/abs` become harmless names)."""
    return default_run_directory(parent, name)


def show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """warnings.showwarning for the CLI: one `warning:` line on stderr. A spec's own warning is
    shown as it is; another library's (which comorph did not handle) says where it came from,
    on one line and cut short."""
    text = " ".join(str(message).split())
    if not issubclass(category, SpecWarning):
        source = Path(filename).parent.name if Path(filename).name == "__init__.py" else Path(filename).stem
        text = f"{text[:300]}{'...' if len(text) > 300 else ''} (from {source}; the run goes on)"
    errors.print(f"[yellow]warning:[/] {escape(text)}", highlight=False, soft_wrap=True)


def number_option(text: str, option: str, example: str, zero: bool = False) -> float:
    """A positive (with `zero`, non-negative) finite number given as text on the command line, or a
    one-line error naming the option (Typer's own parse errors take several lines)."""
    try:
        value = float(text)
    except ValueError:
        fail(f"{option}: {text!r} is not a number; give e.g. {option} {example}")
    if not (math.isfinite(value) and (value >= 0 if zero else value > 0)):
        fail(f"{option}: {text} must be a {'non-negative' if zero else 'positive'} finite number; give e.g. {option} {example}")
    return value
