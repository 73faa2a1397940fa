"""`comorph export RUN`: the initial and the optimised design as URDF and MJCF, their motion as CSV.

Files (in --out, default RUN/export): initial_<spec>.urdf, final_<spec>.urdf, initial_<spec>.xml
and final_<spec>.xml (MJCF), initial_<spec>_motion.csv and final_<spec>_motion.csv.
Exporters are imported only when the command runs, so the CLI starts fast.
"""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Optional

import typer


class ExportFormat(str, Enum):
    URDF = "urdf"
    MJCF = "mjcf"
    CSV = "csv"


def export_run(run: str | Path, out: str | Path, formats: list[ExportFormat]) -> list[Path]:
    """Write the chosen formats for the run's initial and final points; returns the files written."""
    from comorph.results.csv_export import write_motion_csv
    from comorph.results.mjcf_export import write_mjcf
    from comorph.results.run_points import load_run_points
    from comorph.results.urdf_export import motion_ratings, write_urdf

    points = load_run_points(run)
    problem, robot = points.problem, points.problem.robot
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for label, x in points.points.items():
        design = problem.layout.design(x)
        stem = out / f"{label}_{robot.name}"
        if ExportFormat.URDF in formats:
            written.append(write_urdf(robot, design, stem.with_suffix(".urdf"), motion_ratings(problem, x)))
        if ExportFormat.MJCF in formats:
            written.append(write_mjcf(robot, design, stem.with_suffix(".xml")))
        if ExportFormat.CSV in formats:
            written.append(write_motion_csv(problem, x, out / f"{label}_{robot.name}_motion.csv"))
    return written


def register(app: typer.Typer) -> None:
    @app.command("export")
    def export_command(
        run: Path = typer.Argument(..., metavar="RUN", help="Run directory (the --out of comorph optimize)."),
        urdf: bool = typer.Option(False, "--urdf", help="URDF (Pinocchio, ROS); linear actuators in <comorph:linear_actuator> blocks."),
        mjcf: bool = typer.Option(False, "--mjcf", help="MJCF (MuJoCo); linear actuators as tendons with motors."),
        csv: bool = typer.Option(False, "--csv", help="The motion: time, joint positions, velocities, accelerations, forces, lengths."),
        out: Optional[Path] = typer.Option(None, "--out", help="Directory for the files. Default: RUN/export."),
    ) -> None:
        """Write the initial and optimised design as URDF and MJCF and their motion as CSV (all three if none is chosen)."""
        from comorph.cli import _fail, console
        from comorph.errors import ComorphError

        chosen = [f for f, on in ((ExportFormat.URDF, urdf), (ExportFormat.MJCF, mjcf), (ExportFormat.CSV, csv)) if on]
        try:
            written = export_run(run, out or run / "export", chosen or list(ExportFormat))
        except ComorphError as error:
            _fail(str(error))
        except OSError as error:
            _fail(f"--out: cannot write there ({error.strerror}); give a writable directory")
        for path in written:
            console.print(f"wrote {path}", highlight=False)
