"""The HTML report of a run: one self-contained file (images embedded as base64 PNG, styles inline,
no link to anything outside it) that opens offline.

It holds, first, the run's verification when it has one (verification.json: predicted, dense and
replayed peaks, the worst limit violation between frames, whether each point holds), then the
comparison of the designs (the rows `comorph show` prints, a column per run), the critical
actuator's profile, the design before and after (a table and a picture), every actuator's profile
and stroke, the design, peak force and constraint error over the iterations of the run and the runs
it continued, and, collapsed at the end, the spec (without its empty fields, paths relative to the
report). Lengths are shown in mm, a linear actuator's force in N, a servo's torque in N m to three
significant digits; every cell keeps its exact SI value in `data-value`. Every figure is also
written as PNG and SVG into a `figures/` folder beside it.
"""

from __future__ import annotations

import base64
import html
import os
from dataclasses import dataclass
from pathlib import Path

import yaml
from matplotlib.figure import Figure

from comorph.errors import ComorphError
from comorph.model.robot import Robot, build_robot
from comorph.plan.from_spec import plan_from_spec
from comorph.record.run_record import load_run
from comorph.record.table import MM_PER_M, ComparedRun, ComparisonRow, actuator_units, comparison_rows, comparison_title, effort_label, run_label, unique_names
from comorph.solve.options import effort_text
from comorph.spec import Spec, load_spec
from comorph.verify.verification import describe_violation, load_verification, replay_outcome
from comorph.version import __version__
from comorph.view.picture import design_picture
from comorph.view.plots import (
    RunStretch,
    actuator_profiles_figure,
    actuator_stroke_figure,
    constraint_error_figure,
    critical_actuator_figure,
    evolution_figure,
    run_chain,
    save_figure,
)

REPORT_FILE = "report.html"
FIGURES_FOLDER = "figures"


@dataclass(frozen=True)
class ReportFigure:
    name: str  # file stem in figures/
    caption: str
    png: bytes


def _cell(value, text: str) -> str:
    """A table cell that keeps the exact value next to the rounded text (for readers and tests)."""
    if value is None:
        return "<td></td>"
    exact = repr(value) if isinstance(value, float) else str(value)
    return f'<td data-value="{html.escape(exact)}">{html.escape(text)}</td>'


def _table(table_id: str, headers: list[str], rows: list[ComparisonRow]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in headers)
    body = "".join(f"<tr><th>{html.escape(r.label)}</th>{''.join(_cell(v, t) for v, t in zip(r.values, r.cells()))}</tr>" for r in rows)
    return f'<table id="{table_id}"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


@dataclass(frozen=True)
class ReportInputs:
    """Everything the report shows, read once from the run directories."""

    chain: list[RunStretch]  # the run reported on and the runs it continued, oldest first
    run_dirs: list[Path]  # the comparison's runs: the chain's, then the compared ones
    runs: list[dict]  # their result.json, in the same order
    spec: Spec  # the spec of the run reported on
    robot: Robot
    units: list[dict[str, str]]  # per run in run_dirs: its actuators' units (N or N m)

    @property
    def compared(self) -> list[ComparedRun]:
        """The runs of the comparison, each named by its directory."""
        return [ComparedRun(name, run, units) for name, run, units in zip(unique_names(self.run_dirs), self.runs, self.units)]

    @property
    def effort_units(self) -> dict[str, str]:
        """The reported robot's actuators' units."""
        return actuator_units(self.spec)

    @property
    def main(self) -> dict:
        return self.chain[-1].result

    @property
    def before(self) -> dict:
        """The start of the chain: the design before any of its runs."""
        return self.chain[0].result["initial"]

    @property
    def after(self) -> dict:
        return self.main["final"]


def load_report_inputs(run_dir: str | Path, compare: list[str | Path] = ()) -> ReportInputs:
    chain = run_chain(run_dir)
    run_dirs = [s.directory for s in chain]
    for directory in compare:
        if Path(directory).resolve() not in run_dirs:
            run_dirs.append(Path(directory).resolve())
    runs = [s.result for s in chain] + [load_run(d) for d in run_dirs[len(chain):]]
    spec = load_spec(chain[-1].directory / "spec.yaml")
    units = [actuator_units(load_spec(d / "spec.yaml")) if (d / "spec.yaml").is_file() else {} for d in run_dirs]
    return ReportInputs(chain, run_dirs, runs, spec, build_robot(spec), units)


def design_rows(inputs: ReportInputs) -> list[ComparisonRow]:
    """Per design parameter: bounds, value before and after, and the change (values in m, shown in mm)."""
    rows = []
    for name, before in inputs.before["design"].items():
        after = inputs.after["design"][name]
        bounds = inputs.spec.parameters[name]
        rows.append(ComparisonRow(name, [float(bounds.lower), float(bounds.upper), float(before), float(after), float(after - before)], ".1f", MM_PER_M))
    return rows


def peak_rows(inputs: ReportInputs) -> list[ComparisonRow]:
    """Per actuator: its peak |force| (N) or |torque| (N m) before and after, with the digits that fit it."""
    before, after = inputs.before["peak_per_actuator"], inputs.after["peak_per_actuator"]
    units = inputs.effort_units
    return [ComparisonRow(f"{name} ({units[name]})", [float(before[name]), float(after[name])], units=[units[name]] * 2) for name in inputs.main["actuators"]]


def task_view(inputs: ReportInputs, task: str) -> ReportInputs:
    """A multi-task run's report inputs seen as one task: each run's points become that task's."""

    def one_task(result: dict) -> dict:
        view = dict(result, times=result["times"][task])
        for label in ("initial", "final"):
            view[label] = result[label]["tasks"][task]
        return view

    chain = [RunStretch(s.directory, one_task(s.result), s.history) for s in inputs.chain]
    runs = [one_task(r) for r in inputs.runs]
    return ReportInputs(chain, inputs.run_dirs, runs, inputs.spec.single_task(task), inputs.robot, inputs.units)


def task_names(inputs: ReportInputs) -> list[str | None]:
    """The tasks of a multi-task run, or [None] for a single-task run."""
    return list(inputs.main.get("tasks") or [None])


def motion_figures(inputs: ReportInputs, frame: int | None = None, prefix: str = "") -> list[tuple[str, str, Figure]]:
    """(file stem, caption, figure) of the figures of one task's motion."""
    main, spec, before, after = inputs.main, inputs.spec, inputs.before, inputs.after
    frames = len(main["times"])
    if frame is not None and not 0 <= frame < frames:
        raise ComorphError(f"--frame: {frame} is not a frame of this run; use 0 to {frames - 1}")
    critical = after["peak_actuator"]
    targets = plan_from_spec(spec).targets
    shown = after["peak_frame"] if frame is None else frame
    figures = [
        ("critical_actuator", f"The profile of {critical}, the critical actuator at the end, for every design of the comparison (paper Figures 6 and 10).", critical_actuator_figure(inputs.compared, spec, critical)),
        ("design_picture", f"The design before and after, at frame {shown}.", design_picture(inputs.robot, targets, main["times"], before, after, frame)),
        ("actuator_profiles", "Every actuator's force or torque over the motion, before and after; the peak of each is starred.", actuator_profiles_figure(spec, main["times"], main["actuators"], before, after)),
    ]
    strokes = actuator_stroke_figure(spec, main["times"], before, after)
    if strokes is not None:
        figures.append(("actuator_strokes", "Every linear actuator's length over the motion, within its band [body length, body length + stroke] (grey).", strokes))
    if not prefix:
        return figures
    return [(f"{prefix}_{stem}", f"Task {prefix}: {caption}", figure) for stem, caption, figure in figures]


def report_figures(inputs: ReportInputs, frame: int | None = None) -> list[tuple[str, str, Figure]]:
    """(file stem, caption, figure) of every figure in the report (a multi-task run: the motion
    figures once per task, their stems prefixed with the task's name)."""
    figures = []
    for task in task_names(inputs):
        figures += motion_figures(inputs, frame) if task is None else motion_figures(task_view(inputs, task), frame, task)
    stretches = ", then ".join(s.label for s in inputs.chain)
    figures.append(("evolution", f"Design parameters and peak actuator force over the iterations ({stretches}; paper Figure 7).", evolution_figure(inputs.chain, inputs.robot)))
    figures.append(("constraint_error", "Constraint error E = sum of squared residuals after every accepted iteration.", constraint_error_figure(inputs.chain)))
    return figures


STYLE = """
body { font-family: sans-serif; max-width: 1100px; margin: 2em auto; color: #222; }
table { border-collapse: collapse; margin: 1em 0; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; }
td { text-align: right; font-variant-numeric: tabular-nums; }
thead th { background: #f2f2f2; }
tbody th { text-align: left; font-weight: normal; }
figure { margin: 1.5em 0; }
figure img { max-width: 100%; }
figcaption { color: #555; font-size: 0.9em; }
pre { background: #f7f7f7; padding: 1em; overflow-x: auto; font-size: 0.85em; }
details summary { cursor: pointer; color: #555; }
"""


def _figure_html(figure: ReportFigure) -> str:
    data = base64.b64encode(figure.png).decode("ascii")
    return f'<figure id="{figure.name}"><img alt="{html.escape(figure.caption)}" src="data:image/png;base64,{data}"><figcaption>{html.escape(figure.caption)}</figcaption></figure>'


def _motion_html(inputs: ReportInputs, task: str | None, by_name: dict[str, ReportFigure]) -> str:
    """One task's motion: the critical actuator, the picture, the peaks and the profiles."""
    view, prefix, title = (inputs, "", "Motion") if task is None else (task_view(inputs, task), f"{task}_", f"Task {task}")
    table_id = "peaks" if task is None else f"peaks_{task}"
    units = set(inputs.effort_units.values())
    quantity = "force" if units == {"N"} else "torque" if units == {"N m"} else "force or torque"
    parts = [
        f"<h2>{html.escape(title)}</h2>",
        _figure_html(by_name[f"{prefix}critical_actuator"]),
        _figure_html(by_name[f"{prefix}design_picture"]),
        _table(table_id, ["actuator", f"peak {quantity} before", f"peak {quantity} after"], peak_rows(view)),
        *[_figure_html(by_name[prefix + n]) for n in ("actuator_profiles", "actuator_strokes") if prefix + n in by_name],
    ]
    return "\n".join(parts)


def verification_html(record: dict | None) -> str:
    """The verification of the run (verification.json), first in the report: per point the predicted,
    dense and replayed peaks, the worst limit violation between frames, the fall, and the verdict."""
    if record is None:
        return ""
    headers = ["point", "predicted peak", "dense peak", "replay peak", "replay 99th pct.", "worst violation", "replay", "holds"]
    rows = [(label, point) for label, point in record["points"].items()]
    for name, task in (record.get("tasks") or {}).items():
        rows += [(f"{label} ({name})", point) for label, point in task["points"].items()]

    def peak(value, unit: str) -> str:
        return _cell(value, "n/a" if value is None else effort_text(value, unit))

    body = []
    for label, point in rows:
        unit = point["peak_unit"]
        cells = [
            peak(point["predicted_peak"], unit), peak(point["dense_peak"], unit), peak(point["replay_peak"], unit), peak(point["replay_peak_p99"], unit),
            f"<td>{html.escape(describe_violation(point['worst_violation']))}</td>", f"<td>{replay_outcome(point)}</td>",
            f'<td data-value="{str(point["holds"]).lower()}">{"yes" if point["holds"] else "<strong>no</strong>"}</td>',
        ]
        body.append(f"<tr><th>{html.escape(label)}</th>{''.join(cells)}</tr>")
    verdict = "Every point holds in physics." if record["holds"] else "<strong>Not every point holds in physics</strong>: see the worst violations and the peaks below."
    head = "".join(f"<th>{html.escape(h)}</th>" for h in headers)
    options = record["options"]
    return "\n".join([
        "<h2>Verification</h2>",
        f"<p>{verdict} The motion curve sampled at {options['rate_hz']:g} Hz, its dynamics recomputed by {html.escape(record['dynamics'])}, every limit"
        f" checked between frames, and {'an open-loop MuJoCo replay' if options['replay'] else 'no MuJoCo replay (skipped)'} (verification.json). A point holds when the dense peak is within"
        f" {100 * options['peak_tolerance']:g} % of the predicted, no limit is exceeded by more than {1e3 * options['length_tolerance']:g} mm,"
        f" {1e3 * options['angle_tolerance']:g} mrad or {100 * options['relative_tolerance']:g} % of a force or speed bound, the replay does not fall and"
        f" its peak is within {100 * options['replay_peak_tolerance_fixed']:g} % of the predicted ({100 * options['replay_peak_tolerance_legged']:g} % for a legged robot).</p>",
        f'<table id="verification"><thead><tr>{head}</tr></thead><tbody>{"".join(body)}</tbody></table>',
    ])


def relative_path(path: str | Path, base: Path) -> str:
    """A path relative to the report's folder (absolute only across drives)."""
    try:
        return os.path.relpath(Path(path).resolve(), base.resolve())
    except ValueError:  # another drive (Windows)
        return str(path)


def shown_path(path: str | Path, base: Path) -> str:
    """A folder as the report names it: relative to the report's own."""
    relative = relative_path(path, base)
    return "this report's folder" if relative == "." else relative


def readable_spec(data, base: Path):
    """The spec as a reader wants it: no empty (null) fields, file paths relative to the report."""
    if isinstance(data, dict):
        return {key: readable_spec(value, base) for key, value in data.items() if value is not None}
    if isinstance(data, list):
        return [readable_spec(value, base) for value in data]
    if isinstance(data, str) and os.path.isabs(data):
        return relative_path(data, base)
    return data


def spec_html(run_dir: Path, base: Path) -> str:
    """The run's spec, collapsed (it is long), without its empty fields and with relative paths."""
    data = readable_spec(yaml.safe_load((run_dir / "spec.yaml").read_text(encoding="utf-8")), base)
    text = yaml.safe_dump(data, sort_keys=False, allow_unicode=True)
    return (f'<details id="spec"><summary>The spec of this run ({html.escape(relative_path(run_dir / "spec.yaml", base))}, with every default filled in'
            f" and empty fields left out; click to show)</summary><pre>{html.escape(text)}</pre></details>")


def report_html(inputs: ReportInputs, figures: list[ReportFigure], verification: dict | None = None, base: Path | None = None) -> str:
    """The report's HTML; `base` is the folder it is written to (paths are shown relative to it)."""
    main, chain = inputs.main, inputs.chain
    base = base if base is not None else chain[-1].directory
    by_name = {f.name: f for f in figures}
    compared = inputs.compared
    columns, design, summary = comparison_rows(compared)
    run_rows = "".join(
        f"<tr><th>{html.escape(c.name)}</th><td>{html.escape(shown_path(d, base))}</td><td>{html.escape(run_label(c.result))}</td><td>{html.escape(str(c.result['status']))}</td>"
        f"<td>{c.result['iterations']}</td><td>{html.escape(str(c.result['stop_reason']))}</td><td>{html.escape(c.result.get('message') or '')}</td></tr>"
        for d, c in zip(inputs.run_dirs, compared)
    )
    first, last = compared[0].name, compared[len(chain) - 1].name
    efforts = effort_label({u for units in inputs.units for u in units.values()}).removeprefix("peak ")
    missing = chain[0].result.get("from_run")
    chain_note = f"<p>The first run shown continued {html.escape(missing)}, whose record is no longer there (moved, deleted or overwritten); its iterations are not shown.</p>" if missing else ""
    sections = [
        f"<h1>{html.escape(main['spec_name'])}: co-design report</h1>",
        verification_html(verification),
        "<p>The run reported on, the runs it continued, and the runs compared with it:</p>",
        f'<table id="runs"><thead><tr><th>run</th><th>folder</th><th>mode</th><th>status</th><th>iterations</th><th>stop reason</th><th>message</th></tr></thead><tbody>{run_rows}</tbody></table>',
        f"<h2>{html.escape(comparison_title(inputs.compared))}</h2>",
        f"<p>A column per design: the starting point, then the end of each run, named by its folder. Design parameters in mm; {html.escape(efforts)}.</p>",
        _table("comparison", [""] + [c.header for c in columns], design + summary),
        "<h2>Design before and after</h2>",
        f"<p>Before: the start of run {html.escape(first)}; after: the end of run {html.escape(last)}. Values in mm.</p>",
        _table("design", ["parameter", "lower (mm)", "upper (mm)", "before (mm)", "after (mm)", "change (mm)"], design_rows(inputs)),
        *[_motion_html(inputs, task, by_name) for task in task_names(inputs)],
        "<h2>Iterations</h2>",
        chain_note,
        _figure_html(by_name["evolution"]),
        _figure_html(by_name["constraint_error"]),
        "<h2>Spec</h2>",
        spec_html(chain[-1].directory, base),
        f"<footer><p>Written by comorph {html.escape(__version__)}.</p></footer>",
    ]
    body = "\n".join(s for s in sections if s)
    return f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{html.escape(main["spec_name"])} report</title><style>{STYLE}</style></head>\n<body>\n{body}\n</body></html>\n'


def write_report(run_dir: str | Path, compare: list[str | Path] = (), out: str | Path | None = None, frame: int | None = None) -> Path:
    """Write the report of run_dir (compared with `compare`) to `out` (default run_dir/report.html),
    and every figure as PNG and SVG into figures/ beside it. Returns the report's path."""
    inputs = load_report_inputs(run_dir, compare)
    out = Path(out) if out is not None else Path(run_dir) / REPORT_FILE
    out.parent.mkdir(parents=True, exist_ok=True)
    figures_dir = out.parent / FIGURES_FOLDER
    figures = [ReportFigure(name, caption, save_figure(figure, figures_dir / name)["png"]) for name, caption, figure in report_figures(inputs, frame)]
    out.write_text(report_html(inputs, figures, load_verification(inputs.chain[-1].directory), out.parent), encoding="utf-8")
    return out


def write_run_report(run_dir: str | Path) -> Path:
    """The report a run writes at its end: run_dir/report.html and run_dir/figures/."""
    return write_report(run_dir)
