"""The comparison of runs (the paper's Table 2 style): a column per design, named by its run, and rows
of design parameters and peak force.

The rows are plain data (`comparison_rows`) so the terminal table (`comorph show`) and the HTML
report show the same values. Every value is kept exact (SI units, as in result.json); only its
display is rounded: lengths in mm, a linear actuator's force in N, a servo's torque in N m to three
significant digits (`effort_number`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from rich.table import Table

from comorph.record.run_record import load_run
from comorph.solve.options import effort_number
from comorph.spec import Spec, actuator_unit, load_spec

MM_PER_M = 1000.0  # design parameters are lengths in m; tables show them in mm


OBJECTIVE_LABELS = {"rms": "rms", "work": "positive work", "mass": "mass", "weighted": "weighted sum"}


def run_label(run: dict) -> str:
    """What a run did, in a few words: design optimised, motion optimised, or its length edit; with
    what it lowered when that is not the peak alone ("design optimised for rms", "... within bounds")."""
    if run["mode"] in ("force", "motion"):
        objective = run.get("objective") or {}
        kind = objective.get("kind", "peak")
        label = "design optimised" if run["mode"] == "force" else "motion optimised"
        label += f" for {OBJECTIVE_LABELS[kind]}" if kind in OBJECTIVE_LABELS else ""
        return label + (" within bounds" if objective.get("bounds") else "")
    return f"{run['parameter']} {MM_PER_M * run['delta']:+g} mm/step"


def actuator_units(spec: Spec) -> dict[str, str]:
    """Per actuator the unit of its effort: N for a linear actuator, N m for a servo."""
    return {a.name: actuator_unit(a) for a in spec.actuators}


@dataclass(frozen=True)
class ComparedRun:
    """A run as the comparison shows it: its name in the headers, its record, its actuators' units."""

    name: str  # "" for an unnamed run (the header is then only what the run did)
    result: dict  # its result.json
    units: dict[str, str] = field(default_factory=dict)  # actuator -> "N" or "N m"; empty: unknown


def unique_names(directories: list[Path]) -> list[str]:
    """Each run's directory name, with as many parent folders as it takes to tell them apart."""
    paths = [Path(d).resolve() for d in directories]
    depth = 1
    while True:
        names = ["/".join(p.parts[-depth:]) for p in paths]
        if len(set(names)) == len(names) or depth >= max(len(p.parts) for p in paths):
            return names
        depth += 1


def compared_runs(directories: list[Path]) -> list[ComparedRun]:
    """The runs in these directories, each named by its directory (raises ComorphError for one that
    is not a run)."""
    names = unique_names(directories)
    runs = []
    for name, directory in zip(names, directories):
        result = load_run(directory)
        spec_path = Path(directory) / "spec.yaml"
        units = actuator_units(load_spec(spec_path)) if spec_path.is_file() else {}
        runs.append(ComparedRun(name, result, units))
    return runs


def _compared(run: ComparedRun | dict) -> ComparedRun:
    return run if isinstance(run, ComparedRun) else ComparedRun("", run)


@dataclass(frozen=True)
class ComparisonColumn:
    label: str  # what the point is: "initial", "design optimised", "motion optimised", a length edit
    point: dict  # a point summary of result.json ("initial" or "final")
    run: dict | None  # the run whose final point this is; None for a starting point
    title: str = ""  # the column's header: the run's name and the label
    units: dict[str, str] = field(default_factory=dict)  # the run's actuator -> unit
    source: dict | None = None  # the run this column's point is from (a starting point's run too)

    @property
    def header(self) -> str:
        return self.title or self.label


def comparison_columns(runs: list[ComparedRun | dict]) -> list[ComparisonColumn]:
    """A starting point per robot (the first run of each), then each run's final point, named by its run."""
    runs = [_compared(r) for r in runs]
    robots = list(dict.fromkeys(r.result["spec_name"] for r in runs))
    columns, started = [], set()
    for run in runs:
        robot = run.result["spec_name"]
        if robot not in started:
            started.add(robot)
            start = "initial" if run.result.get("from_run") is None else "start (end of the run continued)"
            title = f"{robot}: {start}" if len(robots) > 1 else start
            columns.append(ComparisonColumn(start, run.result["initial"], None, title, run.units, run.result))
        title = f"{run.name}: {run_label(run.result)}" if run.name else run_label(run.result)
        columns.append(ComparisonColumn(run_label(run.result), run.result["final"], run.result, title, run.units, run.result))
    return columns


@dataclass(frozen=True)
class ComparisonRow:
    label: str
    values: list  # one per column: a float (SI units), a string, or None for no value
    number_format: str = ""  # how a float value is shown (after `scale`)
    scale: float = 1.0  # display unit per SI unit (1000 for mm)
    units: list[str | None] | None = None  # per column, an actuator effort's unit: shown by effort_number

    def cells(self) -> list[str]:
        return [self.cell(k) for k in range(len(self.values))]

    def cell(self, k: int) -> str:
        value = self.values[k]
        if value is None:
            return ""
        if not isinstance(value, float):
            return str(value)
        unit = self.units[k] if self.units else None
        return effort_number(value, unit) if unit else format(value * self.scale, self.number_format)


def effort_label(units: set[str], with_unit: bool = True) -> str:
    """The name of a row of actuator efforts, with their unit (or without, when each value has its own)."""
    if units == {"N"}:
        return "peak actuator force (N)" if with_unit else "peak actuator force"
    if units == {"N m"}:
        return "peak servo torque (N m)" if with_unit else "peak servo torque"
    return "peak actuator force (N) or servo torque (N m)" if with_unit else "peak actuator force or torque"


def _peak_unit(column: ComparisonColumn) -> str | None:
    return column.units.get(column.point["peak_actuator"])


def comparison_rows(runs: list[ComparedRun | dict]) -> tuple[list[ComparisonColumn], list[ComparisonRow], list[ComparisonRow]]:
    """(columns, design rows, summary rows): every value straight from result.json; a parameter a
    column's robot does not have is blank."""
    columns = comparison_columns(runs)
    names = list(dict.fromkeys(name for c in columns for name in c.point["design"]))
    design = [ComparisonRow(f"{name} (mm)", [_number(c.point["design"].get(name)) for c in columns], ".1f", MM_PER_M) for name in names]
    peak_units = [_peak_unit(c) for c in columns]
    all_units = {u for c in columns for u in c.units.values()}
    tasks = list(dict.fromkeys(task for c in columns for task in c.point.get("peak_per_task", {})))
    task_units = [next(iter(set(c.units.values()))) if len(set(c.units.values())) == 1 else None for c in columns]
    summary = [
        ComparisonRow(effort_label(all_units), [float(c.point["peak_actuator_force"]) for c in columns], ".4g", units=peak_units if all(peak_units) else None),
        ComparisonRow("critical actuator", [_critical(c.point) for c in columns]),
        *[ComparisonRow(f"peak, task {task}", [_number(c.point.get("peak_per_task", {}).get(task)) for c in columns], ".4g", units=task_units if all(task_units) else None) for task in tasks],
        ComparisonRow(effort_label(all_units).replace("peak", "rms"), [_objective(c.point, "rms") for c in columns], ".4g", units=peak_units if all(peak_units) and len(all_units) == 1 else None),
        ComparisonRow("positive work (J)", [_objective(c.point, "work") for c in columns], ".4g"),
        ComparisonRow("constraint error E", [float(c.point["constraint_error"]) for c in columns], ".1e"),
        ComparisonRow("total mass (kg)", [float(c.point["total_mass"]) for c in columns], ".3f"),
        ComparisonRow("iterations", [None if c.run is None else int(c.run["iterations"]) for c in columns]),
    ]
    return columns, design, summary


def _objective(point: dict, term: str) -> float | None:
    """A point's objective (result.json's `objectives`), blank for a run recorded before them."""
    return _number(point.get("objectives", {}).get(term))


def _number(value) -> float | None:
    return None if value is None else float(value)


def _critical(point: dict) -> str:
    task = f"{point['peak_task']} " if "peak_task" in point else ""
    return f"{point['peak_actuator']} @ {task}frame {point['peak_frame']}"


def comparison_title(runs: list[ComparedRun | dict]) -> str:
    robots = list(dict.fromkeys(_compared(r).result["spec_name"] for r in runs))
    return f"{robots[0]}: designs compared" if len(robots) == 1 else f"{', '.join(robots)}: designs compared"


def comparison_table(runs: list[ComparedRun | dict]) -> Table:
    columns, design, summary = comparison_rows(runs)
    table = Table(title=comparison_title(runs))
    table.add_column("", style="bold")
    for column in columns:
        table.add_column(column.header, justify="right")
    for row in design:
        table.add_row(row.label, *row.cells())
    table.add_section()
    for row in summary:
        table.add_row(row.label, *row.cells(), style="bold" if row.label.startswith("peak") else None)
    return table
