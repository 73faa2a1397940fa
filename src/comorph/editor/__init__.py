"""The design editor in the browser (`comorph edit`, `comorph.edit`): the paper's interactive mode.

    editor = comorph.edit("examples/manipulator_linear/spec.yaml")  # prints its URL
    editor.session.design(); editor.stop()

session.py holds the state and the edits (no UI), sensitivity.py d peak / d p, worker.py the
thread the steps run on, page.py the viser page over them. This stage comes after run.py and
may import every stage before it (a Run loads a spec or a run directory and saves one); only the
command line imports it.
"""

from __future__ import annotations

import webbrowser
from pathlib import Path

from comorph.editor.page import EditorPage
from comorph.editor.session import EditSession
from comorph.run import Run
from comorph.solve.options import OptimizeOptions
from comorph.spec import Spec
from comorph.view.local_origin import HOST


def edit(source: str | Path | Spec | Run, port: int = 8080, open_browser: bool = False, host: str = HOST, options: OptimizeOptions = OptimizeOptions(), say=print) -> EditorPage:
    """Serve the editor on a spec (a path or a Spec), a run directory (from its final point) or a
    Run, print its URL and return it without blocking (`.url`, `.session`, `.stop()`)."""
    page = EditorPage(EditSession.open(source, options), port, host=host)
    say(f"comorph editor: {page.url}")
    if open_browser:
        webbrowser.open(page.url)
    return page


__all__ = ["EditSession", "EditorPage", "edit"]
