"""The study report, study.html: one self-contained file (the styles of a run's report, the front as
inline SVG, no link outside the study's folder) with the counts, the Pareto front plotted (each
point's hover title names its case and values, and a click opens the case's own report), and the
study table with a link to each case's report.html."""

from __future__ import annotations

import html
from pathlib import Path

from comorph.record.run_record import write_atomically
from comorph.study.table import STUDY_REPORT
from comorph.version import __version__
from comorph.view.report import STYLE

WIDTH, HEIGHT, MARGIN = 640, 420, 64  # px of the front's plot


def _label(objective: str) -> str:
    return {"peak": "peak actuator force", "rms": "RMS actuator force", "work": "positive work", "mass": "total mass (kg)", "replay_peak": "replayed peak"}.get(objective, objective)


def _value(row: dict, objective: str) -> float | None:
    return row.get("replay_peak" if objective == "replay_peak" else f"{objective}_final")


def front_svg(rows: list[dict], objectives: list[str]) -> str:
    """The done cases over the first two objectives (the front's in red, joined in order), as SVG;
    with one objective, the cases along it by their order."""
    x_name, y_name = (objectives[0], objectives[1]) if len(objectives) > 1 else ("case", objectives[0])
    done = [(row, (row["case"] if x_name == "case" else _value(row, x_name)), _value(row, y_name)) for row in rows if row["status"] == "done"]
    points = [(row, k if x_name == "case" else x, y) for k, (row, x, y) in enumerate(done) if x is not None and y is not None]
    if not points:
        return "<p>No case is done yet, so there is nothing to plot.</p>"
    xs, ys = [p[1] for p in points], [p[2] for p in points]

    def scale(value: float, low: float, high: float, start: float, end: float) -> float:
        return (start + end) / 2 if high == low else start + (value - low) / (high - low) * (end - start)

    pad = 12  # px between the axes and the outermost points

    def at(x: float, y: float) -> tuple[float, float]:
        return scale(x, min(xs), max(xs), MARGIN + pad, WIDTH - MARGIN / 2 - pad), scale(y, min(ys), max(ys), HEIGHT - MARGIN - pad, MARGIN / 2 + pad)

    marks = []
    front = sorted((p for p in points if p[0]["pareto"]), key=lambda p: (p[1], p[2]))
    if len(front) > 1:
        marks.append('<polyline fill="none" stroke="#c0392b" stroke-width="1.5" points="' + " ".join("{:.1f},{:.1f}".format(*at(x, y)) for _, x, y in front) + '"/>')
    for row, x, y in points:
        cx, cy = at(x, y)
        values = ", ".join(f"{_label(name)} {_value(row, name):.4g}" for name in objectives if _value(row, name) is not None)
        title = html.escape(f"{row['case']}: {values}{' (on the front)' if row['pareto'] else ''}")
        dot = f'<circle cx="{cx:.1f}" cy="{cy:.1f}" r="5" fill="{"#c0392b" if row["pareto"] else "#7f8c8d"}"><title>{title}</title></circle>'
        marks.append(f'<a href="{html.escape(row["report"])}">{dot}</a>' if row.get("report") else dot)
    axes = [
        f'<line x1="{MARGIN}" y1="{HEIGHT - MARGIN}" x2="{WIDTH - MARGIN / 2}" y2="{HEIGHT - MARGIN}" stroke="#444"/>',
        f'<line x1="{MARGIN}" y1="{HEIGHT - MARGIN}" x2="{MARGIN}" y2="{MARGIN / 2}" stroke="#444"/>',
        f'<text x="{(WIDTH + MARGIN) / 2}" y="{HEIGHT - 20}" text-anchor="middle">{html.escape("case" if x_name == "case" else _label(x_name))}</text>',
        f'<text x="16" y="{HEIGHT / 2}" text-anchor="middle" transform="rotate(-90 16 {HEIGHT / 2})">{html.escape(_label(y_name))}</text>',
    ]
    if x_name != "case":
        axes += [f'<text x="{at(min(xs), 0)[0]:.1f}" y="{HEIGHT - MARGIN + 16}" text-anchor="middle" font-size="11">{min(xs):.4g}</text>', f'<text x="{at(max(xs), 0)[0]:.1f}" y="{HEIGHT - MARGIN + 16}" text-anchor="middle" font-size="11">{max(xs):.4g}</text>']
    axes += [f'<text x="{MARGIN - 6}" y="{at(0, min(ys))[1] + 4:.1f}" text-anchor="end" font-size="11">{min(ys):.4g}</text>', f'<text x="{MARGIN - 6}" y="{at(0, max(ys))[1] + 4:.1f}" text-anchor="end" font-size="11">{max(ys):.4g}</text>']
    return f'<svg id="front" xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{HEIGHT}" font-family="sans-serif" font-size="13">{"".join(axes + marks)}</svg>'


def _cell(column: str, value) -> str:
    if value is None:
        return "<td></td>"
    if column == "report":
        return f'<td><a href="{html.escape(value)}">report</a></td>'
    if column == "case":
        return f"<th>{html.escape(value)}</th>"
    text = f"{value:.4g}" if isinstance(value, float) else "yes" if value is True else "no" if value is False else str(value)
    exact = repr(value) if isinstance(value, float) else str(value)
    return f'<td data-value="{html.escape(exact)}">{html.escape(text)}</td>'


def study_report_html(record: dict) -> str:
    """The report of a study.json record."""
    rows, objectives, counts = record["rows"], record["pareto_objectives"], record["counts"]
    columns = [c for c in record["columns"] if c != "error"] + ["error"]
    head = "".join(f"<th>{html.escape(c)}</th>" for c in columns)
    body = "".join(f'<tr class="{html.escape(row["status"])}{" front" if row.get("pareto") else ""}">{"".join(_cell(c, row.get(c)) for c in columns)}</tr>' for row in rows)
    on_front = [row["case"] for row in rows if row.get("pareto")]
    plotted = " against ".join(_label(o) for o in reversed(objectives[:2])) if len(objectives) > 1 else _label(objectives[0])
    extra = f" The front is over {', '.join(_label(o) for o in objectives)}; the plot shows the first two." if len(objectives) > 2 else ""
    summary = ", ".join(f"{counts[s]} {s}" for s in ("done", "failed", "running", "pending") if counts.get(s))
    sections = [
        f"<h1>{html.escape(record['study'])}: design study</h1>",
        f"<p>{len(rows)} cases of {html.escape(Path(record['spec']).name)}, varying {html.escape(', '.join(record['varied']))}: {html.escape(summary)}.</p>",
        "<h2>Pareto front</h2>",
        f"<p>{html.escape(plotted)}, every objective minimised, over the done cases; {len(on_front)} {'case' if len(on_front) == 1 else 'cases'} on the front, in red"
        f" ({html.escape(', '.join(on_front)) or 'none'}).{html.escape(extra)} Hover over a point for its case; click it for the case's report.</p>",
        front_svg(rows, objectives),
        "<h2>Cases</h2>",
        "<p>One row per case (study.csv holds the same, study.json with every value exact). Forces in N (servo torques in N m), masses in kg, wall times in s.</p>",
        f'<div style="overflow-x: auto"><table id="cases"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table></div>',
        f"<footer><p>Written by comorph {html.escape(__version__)}.</p></footer>",
    ]
    style = STYLE + "tr.front th { color: #c0392b; font-weight: bold; }\ntr.failed td { color: #888; }\n"
    return f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{html.escape(record["study"])} study</title><style>{style}</style></head>\n<body>\n' + "\n".join(sections) + "\n</body></html>\n"


def write_study_report(out: Path, record: dict) -> Path:
    path = Path(out) / STUDY_REPORT
    write_atomically(path, study_report_html(record))
    return path
