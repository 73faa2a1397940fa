"""`comorph export RUN`: the initial and the optimised design as URDF and MJCF, their motion as CSV.

Files (in --out, default RUN/export): initial_<spec>.urdf, final_<spec>.urdf, initial_<spec>.xml
and final_<spec>.xml (MJCF), initial_<spec>_motion.csv and final_<spec>_motion.csv. A multi-task
run has one URDF per point (rated for the most demanding task) and an MJCF (its own ground and
feet) and a motion CSV per task: <label>_<spec>_<task>.xml, <label>_<spec>_<task>_motion.csv.
Exporters are imported only when the command runs, so the CLI starts fast.
"""

from __future__ import annotations

from enum import Enum
from pathlib import Path

import numpy as np
import typer


class ExportFormat(str, Enum):
    URDF = "urdf"
    MJCF = "mjcf"
    CSV = "csv"


def export_run(run: str | Path, out: str | Path, formats: list[ExportFormat]) -> list[Path]:
    """Write the chosen formats for the run's initial and final points; returns the files written."""
    from comorph.results.csv_export import write_motion_csv
    from comorph.results.mjcf_export import contacts_of, write_mjcf
    from comorph.results.run_points import load_run_points, task_problems
    from comorph.results.urdf_export import JointRatings, motion_ratings, write_urdf

    points = load_run_points(run)
    robot, tasks = points.problem.robot, task_problems(points.problem)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for label, x in points.points.items():
        design = points.problem.layout.design(x)
        if ExportFormat.URDF in formats:
            needs = [motion_ratings(task, x) for task in tasks.values()]
            ratings = JointRatings(np.max([r.effort for r in needs], axis=0), np.max([r.velocity for r in needs], axis=0))
            written.append(write_urdf(robot, design, out / f"{label}_{robot.name}.urdf", ratings))
        for name, task in tasks.items():
            stem = f"{label}_{robot.name}" + (f"_{name}" if name else "")
            if ExportFormat.MJCF in formats:
                written.append(write_mjcf(robot, design, out / f"{stem}.xml", contacts=contacts_of(task, x)))
            if ExportFormat.CSV in formats:
                written.append(write_motion_csv(task, x, out / f"{stem}_motion.csv"))
    return written


def register(app: typer.Typer) -> None:
    @app.command("export")
    def export_command(
        run: Path = typer.Argument(..., metavar="RUN", help="Run directory (the --out of comorph optimize)."),
        urdf: bool = typer.Option(False, "--urdf", help="URDF (Pinocchio, ROS); linear actuators and four-bars in <comorph:...> blocks, a floating base as the root link."),
        mjcf: bool = typer.Option(False, "--mjcf", help="MJCF (MuJoCo); linear actuators as tendons with motors, four-bars as linkages, a floating base on a free joint, feet and ground for contacts."),
        csv: bool = typer.Option(False, "--csv", help="The motion: time, positions, velocities, accelerations, forces, lengths, servo angles, contact forces."),
        out: Path | None = typer.Option(None, "--out", help="Directory for the files. Default: RUN/export."),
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
