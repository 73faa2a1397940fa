"""`comorph simulate RUN`: replay the initial and the optimised motion in MuJoCo and report tracking.

MuJoCo and the exporter are imported only when the command runs, so the CLI starts fast.
"""

from __future__ import annotations

from pathlib import Path

import typer


def register(app: typer.Typer) -> None:
    @app.command("simulate")
    def simulate_command(
        run: Path = typer.Argument(..., metavar="RUN", help="Run directory (the --out of comorph optimize)."),
        frequency: float = typer.Option(50.0, "--pd-frequency", min=0.1, help="Natural frequency of the PD loop (rad/s)."),
        timestep: float = typer.Option(0.001, "--max-timestep", min=1e-5, help="Largest physics step (s); it is shrunk so frames fall on steps."),
        no_feed_forward: bool = typer.Option(False, "--no-feed-forward", help="PD tracking alone, without the optimised forces."),
    ) -> None:
        """Replay the motion in MuJoCo physics: PD tracking plus the optimised forces as feed-forward."""
        from comorph.cli import _fail, console
        from comorph.errors import ComorphError
        from comorph.results.run_points import load_run_points
        from comorph.results.simulate import SimulationOptions, simulate, simulation_table

        options = SimulationOptions(max_timestep=timestep, natural_frequency=frequency, feed_forward=not no_feed_forward)
        try:
            points = load_run_points(run)
            reports = {label: simulate(points.problem, x, options) for label, x in points.points.items()}
        except ComorphError as error:
            _fail(str(error))
        console.print(simulation_table(points.problem.robot.spec.name, reports, options))
