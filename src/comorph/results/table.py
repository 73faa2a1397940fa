"""The paper's Table-2 style comparison of runs: one column per design, rows of parameters and peak force."""

from __future__ import annotations

from rich.table import Table


def run_label(run: dict) -> str:
    if run["mode"] == "force":
        return "design optimised"
    if run["mode"] == "motion":
        return "motion optimised"
    return f"{run['parameter']} {run['delta']:+g}/step"


def comparison_table(runs: list[dict]) -> Table:
    """Columns: the first run's initial point, then each run's final point (as the paper's Table 2)."""
    columns = [("initial", runs[0]["initial"], None)] + [(run_label(r), r["final"], r) for r in runs]
    table = Table(title=f"{runs[0]['spec_name']}: design (m) and peak actuator force (N)")
    table.add_column("", style="bold")
    for label, _, _ in columns:
        table.add_column(label, justify="right")
    for name in runs[0]["initial"]["design"]:
        table.add_row(name, *[f"{point['design'].get(name, float('nan')):.4f}" for _, point, _ in columns])
    table.add_section()
    table.add_row("peak actuator force (N)", *[f"{point['peak_actuator_force']:.1f}" for _, point, _ in columns], style="bold")
    table.add_row("critical actuator", *[f"{point['peak_actuator']} @ frame {point['peak_frame']}" for _, point, _ in columns])
    table.add_row("constraint error E", *[f"{point['constraint_error']:.1e}" for _, point, _ in columns])
    table.add_row("total mass (kg)", *[f"{point['total_mass']:.3f}" for _, point, _ in columns])
    table.add_row("iterations", *["" if run is None else str(run["iterations"]) for _, _, run in columns])
    return table
