"""`comorph import-urdf ROBOT.urdf OVERLAY.yaml --out SPEC.yaml`: a spec from a URDF and an overlay.

The importer (comorph.model.urdf_import) is loaded only when the command runs.
"""

from __future__ import annotations

from pathlib import Path

import typer

from comorph.cli.common import console, fail
from comorph.errors import ComorphError


def register(app: typer.Typer) -> None:
    @app.command("import-urdf")
    def import_urdf_command(
        urdf: Path = typer.Argument(..., metavar="ROBOT.urdf", help="The robot: revolute, continuous and prismatic joints (fixed ones are merged, <mimic> ones folded onto their joint)."),
        overlay: Path = typer.Argument(..., metavar="OVERLAY.yaml", help="Design parameters, inertia scaling, base, actuators, end effectors and the task."),
        out: Path = typer.Option(..., "--out", help="The spec to write (YAML), for comorph optimize."),
        force: bool = typer.Option(False, "--force", help="Overwrite --out if it exists."),
    ) -> None:
        """Build a comorph spec from a URDF and a YAML overlay (see the README, "Start from a URDF")."""
        from comorph.model.urdf_import import write_imported_spec

        if out.exists() and not force:
            fail(f"--out: {out} exists; give another path or add --force")
        try:
            result = write_imported_spec(urdf, overlay, out)
        except ComorphError as error:
            fail(str(error))
        for note in result.notes:
            console.print(f"note: {note}", highlight=False, soft_wrap=True, markup=False)
        spec = result.spec
        console.print(f"wrote {out}: {len(spec.links)} links, {len(spec.parameters)} design parameters, {len(spec.actuators)} actuators", highlight=False, soft_wrap=True)
