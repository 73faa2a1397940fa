"""Read a motion plan made elsewhere: base and foot positions with the contact schedule.

YAML: {base_position: N x 3, base_rpy_deg: N x 3 (optional), feet: {name: N x 3},
contacts: {name: N of 0/1}}. CSV: one row per frame with columns base_x, base_y, base_z,
optionally base_roll_deg, base_pitch_deg, base_yaw_deg, and per foot <name>_x, <name>_y,
<name>_z and <name>_contact (1 stance, 0 swing).

Everything in the file is checked as a spec is: every error is one line naming the file, the
entry and the fix (`task.plan_file: walk.csv: row 3, column lf_foot_z: ...`).
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from comorph.errors import SpecError, shown
from comorph.plan.gaits import GeneratedPlan
from comorph.spec import MAX_LENGTH_M, read_text, read_yaml

FIELD = "task.plan_file"
MAX_ANGLE_DEG = 1.0e5


def read_plan_file(path: Path, frames: int) -> GeneratedPlan:
    if not path.is_file():
        raise SpecError(FIELD, f"no such file {shown(str(path))}", "give a path relative to the spec")
    name = shown(path.name)
    if path.suffix.lower() in (".yaml", ".yml"):
        data = read_yaml(path, FIELD)
    elif path.suffix.lower() == ".csv":
        data = _csv_to_plan(path, name)
    else:
        raise SpecError(FIELD, f"{name} is neither .yaml nor .csv", "convert the plan to one of them")
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise SpecError(FIELD, f"{name} is not a mapping of base_position, base_rpy_deg, feet and contacts", "write the plan as YAML key: value pairs")

    def fail(where: str, problem: str, fix: str):
        raise SpecError(FIELD, f"{name}: {where} {problem}", fix)

    def rows(value, where: str, limit: float, unit: str) -> np.ndarray:
        try:
            array = np.asarray(value, dtype=float)
        except (TypeError, ValueError, OverflowError):
            fail(where, "is not a table of numbers", f"give {frames} rows of 3 numbers")
        if array.shape != (frames, 3):
            fail(where, f"has shape {array.shape}, not ({frames}, 3)", "give one row of 3 numbers per frame")
        if not np.all(np.abs(array) <= limit):  # NaN fails this too
            frame, column = np.argwhere(~(np.abs(array) <= limit))[0]
            fail(f"{where}[{frame}][{column}]", f"= {shown(float(array[frame, column]))} is not a finite number within +-{limit:g} {unit}", f"give {'positions in m' if unit == 'm' else 'angles in degrees'}")
        return array

    def mapping(key: str) -> dict:
        value = data.get(key) or {}
        if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
            fail(key, "is not a mapping of foot names", f"write {key}: {{foot name: ...}}")
        return value

    if "base_position" not in data:
        fail("base_position", "is missing", "add the base position per frame")
    base = rows(data["base_position"], "base_position", MAX_LENGTH_M, "m")
    rpy = rows(data["base_rpy_deg"], "base_rpy_deg", MAX_ANGLE_DEG, "deg") if "base_rpy_deg" in data else np.zeros((frames, 3))
    feet = {foot: rows(v, f"feet.{shown(foot)}", MAX_LENGTH_M, "m") for foot, v in mapping("feet").items()}
    contacts = {}
    for foot, schedule in mapping("contacts").items():
        values = np.asarray(schedule if isinstance(schedule, list) else [schedule], dtype=object)
        if values.shape != (frames,) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and v in (0, 1) for v in values):
            fail(f"contacts.{shown(foot)}", f"needs {frames} entries of 0 or 1", "give one per frame")
        contacts[foot] = values.astype(float).astype(bool)
    return GeneratedPlan(feet, contacts, base, np.deg2rad(rpy)[:, ::-1].copy())


def _csv_to_plan(path: Path, name: str) -> dict:
    text = read_text(path, FIELD, subject=f"{name} ")
    try:
        table = list(csv.DictReader(io.StringIO(text, newline="")))
    except csv.Error as error:
        raise SpecError(FIELD, f"{name} is not valid CSV ({shown(str(error))})", "write one row per frame under a header") from None
    if not table:
        raise SpecError(FIELD, f"{name} has no rows", "write one row per frame under a header")
    columns = [c for c in table[0] if isinstance(c, str)]

    def column(key: str) -> list[float]:
        if key not in columns:
            raise SpecError(FIELD, f"{name} has no column {shown(key)}", f"add it to the header (columns: {shown(', '.join(columns))})")
        values = []
        for k, row in enumerate(table):
            try:
                value = float(row[key])
            except (TypeError, ValueError):
                cell = "missing" if row[key] is None else f"{shown(row[key])}, not a number"
                raise SpecError(FIELD, f"{name}: row {k + 1}, column {shown(key)} is {cell}", "give a number in every cell") from None
            if not math.isfinite(value):
                raise SpecError(FIELD, f"{name}: row {k + 1}, column {shown(key)} is {value}", "give a finite number in every cell")
            values.append(value)
        return values

    data = {"base_position": np.column_stack([column(f"base_{a}") for a in "xyz"]).tolist()}
    if "base_roll_deg" in columns:
        data["base_rpy_deg"] = np.column_stack([column(f"base_{a}_deg") for a in ("roll", "pitch", "yaw")]).tolist()
    feet = sorted({c[: -len("_contact")] for c in columns if c.endswith("_contact")} | {c[:-2] for c in columns if c.endswith("_x") and c != "base_x"})
    data["feet"] = {f: np.column_stack([column(f"{f}_{a}") for a in "xyz"]).tolist() for f in feet if f"{f}_x" in columns}
    data["contacts"] = {f: [int(round(v)) if v in (0.0, 1.0) else v for v in column(f"{f}_contact")] for f in feet if f"{f}_contact" in columns}
    return data
