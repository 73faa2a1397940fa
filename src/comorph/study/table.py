"""The study table: one row per case, rebuilt from the case directories (case.json, result.json,
verification.json), with its Pareto front; written as study.json and study.csv, each atomically,
so a study killed at any moment leaves a whole table of what was finished when it was last written.

A row's `status` is `done` or `failed` (from case.json), `running` while a worker has the case, and
`pending` before that (not started yet, or its last attempt was killed: the next sweep runs it).
Objectives come from result.json's `objectives` when the run recorded them, and otherwise the
peak actuator force and the total mass of its initial and final points (which every run records).
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

from comorph.errors import ComorphError
from comorph.record.run_record import load_run, write_atomically
from comorph.study.case_run import read_case_record
from comorph.study.pareto import pareto_front
from comorph.study.study_file import OBJECTIVES, Case, Study

STUDY_JSON = "study.json"
STUDY_CSV = "study.csv"
STUDY_REPORT = "study.html"
CASE_REPORT = "report.html"  # a run's own report (view/report.py's REPORT_FILE, not imported: it loads the verification and matplotlib)
STATUSES = ("done", "failed", "running", "pending")
ALWAYS = ("peak", "mass")  # objectives every run records; rms and work only when a run has them


def recorded_objectives(result: dict, point: str) -> dict[str, float]:
    """The objectives of one point ("initial" or "final") of a run's result.json."""
    recorded = (result.get("objectives") or {}).get(point)
    values = {name: float(value) for name, value in recorded.items() if isinstance(value, int | float)} if isinstance(recorded, dict) else {}
    values.setdefault("peak", float(result[point]["peak_actuator_force"]))
    values.setdefault("mass", float(result[point]["total_mass"]))
    return values


def case_row(case: Case, directory: Path) -> dict:
    """A case's row as its directory holds it now (no row values for a case not finished)."""
    row = {"case": case.name, "status": "pending", "error": "", **{path: value for path, value in case.inputs.items()}}
    record = read_case_record(directory)
    if record is None or record["hash"] != case.hash:  # not run, killed, or run for another version of the study
        return row
    row.update(status=record["status"], error=record.get("error", ""), wall_time=record.get("wall_time"))
    if not (directory / "result.json").is_file():
        return row
    try:
        result = load_run(directory)
    except ComorphError:
        return row
    for point in ("initial", "final"):
        for name, value in recorded_objectives(result, point).items():
            row[f"{name}_{point}"] = value
    row.update(constraint_error=float(result["final"]["constraint_error"]), iterations=int(result["iterations"]), stop_reason=result.get("stop_reason"))
    from comorph.verify.verification import load_verification  # here: the verification stage loads Pinocchio and MuJoCo

    verification = load_verification(directory)
    if verification is not None:
        row.update(replay_peak=verification["points"]["final"].get("replay_peak"), holds=bool(verification["holds"]))
    if (directory / CASE_REPORT).is_file():
        row["report"] = f"{case.name}/{CASE_REPORT}"
    return row


class StudyTable:
    """The rows of a study's cases, read once from their directories and refreshed case by case."""

    def __init__(self, study: Study, out: Path):
        self.study, self.out = study, Path(out)
        self.rows = {case.name: case_row(case, self.out / case.name) for case in study.cases}

    def refresh(self, case: Case) -> None:
        self.rows[case.name] = case_row(case, self.out / case.name)

    def set_running(self, names: set[str]) -> None:
        """Cases a worker has now read `running`; the others not finished, `pending`."""
        for name, row in self.rows.items():
            if row["status"] in ("running", "pending"):
                row["status"] = "running" if name in names else "pending"

    def status(self, case: Case) -> str:
        return self.rows[case.name]["status"]

    def counts(self) -> dict[str, int]:
        counts = dict.fromkeys(STATUSES, 0)
        for row in self.rows.values():
            counts[row["status"]] += 1
        return counts

    def objectives(self) -> list[str]:
        """The objectives the table has columns for: peak and mass, then any other a run recorded."""
        found = {key.removesuffix("_final") for row in self.rows.values() for key in row if key.endswith("_final")}
        return [name for name in OBJECTIVES if name in ALWAYS or name in found]

    def table(self) -> list[dict]:
        """The rows in case order, every row with every column (None where a case has no value), and
        `pareto`: whether a done case is on the front of the study's objectives (None for the others)."""
        columns = self.columns()
        rows = [{column: row.get(column) for column in columns} for row in self.rows.values()]
        front = pareto_front([self.front_point(row) for row in rows])
        for row, on_front in zip(rows, front):
            row["pareto"] = on_front if row["status"] == "done" else None
        return rows

    def front_point(self, row: dict) -> list[float] | None:
        if row["status"] != "done":
            return None
        values = [row.get("replay_peak" if name == "replay_peak" else f"{name}_final") for name in self.study.file.pareto]
        return None if any(v is None or not math.isfinite(v) for v in values) else values

    def columns(self) -> list[str]:
        objectives = [f"{name}_{point}" for name in self.objectives() if name != "replay_peak" for point in ("initial", "final")]
        return ["case", "status", "error", *self.study.paths, *objectives, "constraint_error", "replay_peak", "holds", "iterations", "stop_reason", "wall_time", "pareto", "report"]

    def write(self) -> dict:
        """study.json and study.csv, each written then renamed into place; returns study.json's record."""
        rows = self.table()
        record = {
            "study": self.study.name,
            "study_file": str(self.study.path),
            "spec": str(self.study.spec_path),
            "varied": self.study.paths,
            "pareto_objectives": self.study.file.pareto,
            "run": self.study.file.run.model_dump(mode="json"),
            "counts": self.counts(),
            "columns": [*self.columns()],
            "rows": rows,
        }
        write_atomically(self.out / STUDY_JSON, json.dumps(record, indent=1))
        write_atomically(self.out / STUDY_CSV, csv_text(rows, record["columns"]))
        return record


def csv_text(rows: list[dict], columns: list[str]) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({column: _csv_value(row.get(column)) for column in columns})
    return buffer.getvalue()


def _csv_value(value):
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, dict | list):
        return json.dumps(value)
    return value
