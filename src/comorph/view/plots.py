"""Plots of runs (the paper's Figures 6, 7 and 10), drawn with matplotlib's object API (no pyplot,
no display): the critical actuator's profile for several points, every actuator's profile with its
peak, the linear actuators' lengths against their stroke, and the evolution over iterations of a
chain of runs (`from_run`) with the mode of each stretch marked.

Every value plotted comes from the run record (result.json, history.jsonl, spec.yaml).
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from comorph.model.robot import Robot
from comorph.record.run_record import load_history, load_run
from comorph.record.table import MM_PER_M, ComparedRun, comparison_columns, effort_label, run_label
from comorph.solve.options import OptimizeOptions, effort_number, effort_text
from comorph.spec import LinearActuatorSpec, Spec, actuator_unit

# The paper's colours: initial red, motion optimised green, design optimised blue.
POINT_COLOURS = {"initial": "tab:red", "motion optimised": "tab:green", "design optimised": "tab:blue"}
OTHER_COLOURS = ["tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan"]
MODE_COLOURS = {"force": "tab:blue", "motion": "tab:green", "param": "tab:orange"}


# ---- reading runs ---------------------------------------------------------------------------


@dataclass(frozen=True)
class RunStretch:
    """One run of a chain: its record and its iterations."""

    directory: Path
    result: dict
    history: list[dict]

    @property
    def label(self) -> str:
        return run_label(self.result)


def run_chain(directory: str | Path) -> list[RunStretch]:
    """The run and the runs it continued (`from_run`), oldest first.

    A run whose predecessor is no longer on disk starts the chain; its own `from_run` still says
    where it came from (the report mentions it)."""
    chain: list[RunStretch] = []
    seen: set[Path] = set()
    current: Path | None = Path(directory).resolve()
    while current is not None and current not in seen and (current / "result.json").is_file():
        seen.add(current)
        result = load_run(current)
        chain.append(RunStretch(current, result, load_history(current, result["iterations"])))  # the committed rows only
        current = None if result.get("from_run") is None else Path(result["from_run"]).resolve()
    if not chain:
        load_run(directory)  # raises the one-line error for a directory that is not a run
    return chain[::-1]


def effort_unit(spec: Spec, actuator: str) -> tuple[str, str]:
    """(quantity, unit): a linear actuator's force in N, every servo's torque in N m."""
    act = next(a for a in spec.actuators if a.name == actuator)
    return ("force", "N") if actuator_unit(act) == "N" else ("torque", "N m")


def _point_colour(label: str, k: int) -> str:
    return POINT_COLOURS.get(label, OTHER_COLOURS[k % len(OTHER_COLOURS)])


# ---- figures ----------------------------------------------------------------------------------


def force_profile(point: dict, frame_times) -> tuple[np.ndarray, np.ndarray]:
    """(times, tau (times, actuators)) of a point summary: at every node when the run has
    collocation points between its frames (the peak lowered is over all of them), else per frame."""
    nodes = point.get("nodes")
    if nodes:
        return np.asarray(nodes["times"]), np.asarray(nodes["tau"])
    return np.asarray(frame_times), np.asarray(point["tau"])


def critical_actuator_figure(runs: list[ComparedRun | dict], spec: Spec, critical: str) -> Figure:
    """Figure 6/10: the profile of the critical actuator at each starting point and at each run's
    final point (the columns of the comparison). Each legend entry gives that actuator's own peak
    and, when another actuator is the design's critical one there, the design's peak too."""
    quantity, unit = effort_unit(spec, critical)
    figure = Figure(figsize=(6.4, 4.0), layout="constrained")
    axes = figure.add_subplot()
    columns = comparison_columns(runs)
    robot = columns[0].source["spec_name"]
    for k, column in enumerate(columns):
        run = column.source
        if critical not in run["actuators"] or run["spec_name"] != robot:
            continue  # a compared run of another robot
        times, tau = force_profile(column.point, run["times"])
        tau = tau[:, run["actuators"].index(critical)]
        own = f"{critical} {effort_text(float(np.abs(tau).max()), unit)}"
        design_peak, by = float(column.point["peak_actuator_force"]), column.point["peak_actuator"]
        peak_unit = column.units.get(by, unit)
        label = f"{column.header}: peak {own}" if by == critical else f"{column.header}: {own}; the design's peak {effort_text(design_peak, peak_unit)} ({by})"
        axes.plot(times, tau, marker="o" if len(times) == len(run["times"]) else None, color=_point_colour(column.label, k), label=label)
    axes.axhline(0.0, color="0.6", linewidth=0.8)
    axes.set_xlabel("time (s)")
    axes.set_ylabel(f"{critical} {quantity} ({unit})")
    axes.set_title(f"{robot}: critical actuator {critical}")
    figure.legend(fontsize=8, loc="outside lower center")  # below the axes: it never hides a curve
    return figure


def _grid(count: int) -> tuple[int, int]:
    columns = min(count, 2)
    return (count + columns - 1) // columns, columns


def _before_after(before: dict, after: dict) -> list[tuple[str, dict, str]]:
    return [("initial", before, "tab:red"), ("optimised", after, "tab:blue")]


def actuator_profiles_figure(spec: Spec, times: list[float], actuators: list[str], before: dict, after: dict) -> Figure:
    """Every actuator's force or torque over time, before and after (point summaries of
    result.json), with each peak starred and its value written beside it."""
    rows, columns = _grid(len(actuators))
    figure = Figure(figsize=(4.2 * columns, 2.8 * rows), layout="constrained")
    for k, name in enumerate(actuators):
        axes = figure.add_subplot(rows, columns, k + 1)
        quantity, unit = effort_unit(spec, name)
        for label, point, colour in _before_after(before, after):
            point_times, tau = force_profile(point, times)
            tau = tau[:, k]
            frame = int(np.argmax(np.abs(tau)))
            axes.plot(point_times, tau, marker="." if len(point_times) == len(times) else None, color=colour, label=label)
            axes.plot(point_times[frame], tau[frame], marker="*", markersize=12, color=colour, linestyle="none")
            right_half = frame > (len(point_times) - 1) / 2
            axes.annotate(effort_number(abs(float(tau[frame])), unit), (point_times[frame], tau[frame]), textcoords="offset points", xytext=(-8 if right_half else 8, 6 if label == "optimised" else -12),
                          ha="right" if right_half else "left", color=colour, fontsize=8)
        axes.axhline(0.0, color="0.6", linewidth=0.8)
        axes.set_title(name, fontsize=10)
        axes.set_xlabel("time (s)")
        axes.set_ylabel(f"{quantity} ({unit})")
        if k == 0:
            axes.legend(fontsize=8)
    figure.suptitle(f"{spec.name}: actuator profiles, peak |value| starred")
    return figure


def actuator_stroke_figure(spec: Spec, times: list[float], before: dict, after: dict) -> Figure | None:
    """Every linear actuator's length over time against its band [body, body + stroke]; None when
    the robot has no linear actuator."""
    linear = [a for a in spec.actuators if isinstance(a, LinearActuatorSpec)]  # order of actuator_lengths
    if not linear:
        return None
    rows, columns = _grid(len(linear))
    figure = Figure(figsize=(4.2 * columns, 2.8 * rows), layout="constrained")
    for k, act in enumerate(linear):
        axes = figure.add_subplot(rows, columns, k + 1)
        axes.axhspan(act.body_length, act.body_length + act.stroke, color="0.9", label="[body, body + stroke]")
        for label, point, colour in _before_after(before, after):
            axes.plot(times, np.asarray(point["actuator_lengths"])[:, k], marker=".", color=colour, label=label)
        margin = 0.1 * act.stroke
        axes.set_ylim(act.body_length - margin, act.body_length + act.stroke + margin)
        axes.set_title(act.name, fontsize=10)
        axes.set_xlabel("time (s)")
        axes.set_ylabel("length (m)")
        if k == 0:
            axes.legend(fontsize=8)
    figure.suptitle(f"{spec.name}: linear actuator lengths within their stroke")
    return figure


@dataclass(frozen=True)
class Evolution:
    """The iterations of a chain of runs on one axis: iteration 0 is the first run's start."""

    iterations: np.ndarray
    peak_actuator_force: np.ndarray
    constraint_error: np.ndarray
    design: dict[str, np.ndarray]
    stretches: list[tuple[int, int, str, str]]  # (first iteration, last iteration, label, mode)


def chain_evolution(chain: list[RunStretch]) -> Evolution:
    start = chain[0].result["initial"]
    rows = [{"peak_actuator_force": start["peak_actuator_force"], "constraint_error": start["constraint_error"], "design": start["design"]}]
    stretches = []
    for stretch in chain:
        first = len(rows) - 1
        rows += stretch.history
        stretches.append((first, len(rows) - 1, stretch.label, stretch.result["mode"]))
    names = list(start["design"])
    return Evolution(
        iterations=np.arange(len(rows)),
        peak_actuator_force=np.array([r["peak_actuator_force"] for r in rows]),
        constraint_error=np.array([r["constraint_error"] for r in rows]),
        design={n: np.array([r["design"].get(n, np.nan) for r in rows]) for n in names},
        stretches=stretches,
    )


def _mark_stretches(axes, evolution: Evolution, labelled: bool) -> None:
    for first, last, label, mode in evolution.stretches:
        axes.axvspan(first, max(last, first + 0.5), color=MODE_COLOURS.get(mode, "0.5"), alpha=0.08, linewidth=0)
        if first > 0:
            axes.axvline(first, color="0.4", linestyle="--", linewidth=0.8)
        if labelled:
            axes.text(first, 1.01, f" {label}", transform=axes.get_xaxis_transform(), fontsize=8, color=MODE_COLOURS.get(mode, "0.3"), va="bottom")


def evolution_figure(chain: list[RunStretch], robot: Robot) -> Figure:
    """Figure 7: design parameters (lengths, then the others) and the peak force over iterations."""
    evolution = chain_evolution(chain)
    kinds = {p.name: p.kind for p in robot.parameters}
    groups = [("link lengths (mm)", [n for n in evolution.design if kinds.get(n) == "length"]), ("other parameters (mm)", [n for n in evolution.design if kinds.get(n) != "length"])]
    groups = [(title, names) for title, names in groups if names]
    figure = Figure(figsize=(8.0, 2.6 * (len(groups) + 1)), layout="constrained")
    axes_list = figure.subplots(len(groups) + 1, 1, sharex=True, squeeze=False)[:, 0]
    for axes, (title, names) in zip(axes_list, groups):
        for name in names:
            axes.plot(evolution.iterations, MM_PER_M * evolution.design[name], label=name)
        axes.set_ylabel(title)
        axes.legend(fontsize=7, ncol=2, loc="center left", bbox_to_anchor=(1.0, 0.5))
    force = axes_list[-1]
    force.plot(evolution.iterations, evolution.peak_actuator_force, color="black")
    force.set_ylabel(effort_label({a.unit for a in robot.actuators}).replace(" (N) or servo torque (N m)", " (N, N m)"))
    force.set_xlabel("iteration")
    for k, axes in enumerate(axes_list):
        _mark_stretches(axes, evolution, labelled=k == 0)
    figure.suptitle(f"{chain[-1].result['spec_name']}: design and peak force over iterations")
    return figure


def constraint_error_figure(chain: list[RunStretch]) -> Figure:
    """E = sum r^2 after every accepted iteration, with the acceptance threshold of the runs."""
    evolution = chain_evolution(chain)
    figure = Figure(figsize=(8.0, 3.0), layout="constrained")
    axes = figure.add_subplot()
    # An exact zero has no place on a log axis; show it at the smallest double instead.
    axes.semilogy(evolution.iterations, np.maximum(evolution.constraint_error, np.finfo(float).tiny), marker=".", color="black")
    # result.json does not record the threshold a run used; the default is the paper's 1e-6.
    threshold = chain[-1].result.get("error_threshold", OptimizeOptions().error_threshold)
    axes.axhline(threshold, color="tab:red", linestyle=":", label=f"acceptance threshold {threshold:g}")
    axes.set_xlabel("iteration")
    axes.set_ylabel("constraint error E")
    axes.legend(fontsize=8, loc="center right")
    _mark_stretches(axes, evolution, labelled=True)
    figure.suptitle(f"{chain[-1].result['spec_name']}: constraint error after each iteration")
    return figure


# ---- files ------------------------------------------------------------------------------------


def figure_bytes(figure: Figure, file_format: str) -> bytes:
    buffer = io.BytesIO()
    # No Software metadata: it holds the matplotlib web address, and a report must link nowhere.
    metadata = {"Software": None} if file_format == "png" else {"Creator": None}
    figure.savefig(buffer, format=file_format, dpi=110, metadata=metadata)
    return buffer.getvalue()


def save_figure(figure: Figure, stem: Path) -> dict[str, bytes]:
    """Write stem.png and stem.svg; returns the bytes of each, by format."""
    stem.parent.mkdir(parents=True, exist_ok=True)
    out = {}
    for file_format in ("png", "svg"):
        out[file_format] = figure_bytes(figure, file_format)
        stem.with_suffix(f".{file_format}").write_bytes(out[file_format])
    return out
