"""The command line, one module per command (optimize, show, report, export, simulate, verify,
view, import-urdf, examples, new), thin over the Python API; `common` holds what they share.

May import every stage; nothing outside this package imports it."""

from comorph.cli.app import app, main

__all__ = ["app", "main"]
