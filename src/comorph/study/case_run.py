"""One case of a study, as a Dask worker runs it: a full run directory (comorph optimize's record,
then verification.json and report.html when the study asks for them), and beside the run's files
the case's own: `case.yaml`, the case's spec as the study made it, and `case.json`, what the study
reads back (its hash, inputs, status `done` or `failed`, the one-line error, the wall time, the
warnings it gave).

case.json is written last, atomically: a case without it (or with another hash) is not finished,
whatever its run directory holds, and runs again from the start. A case whose worker was killed
mid-run leaves a run that reads `killed` (its lock died with the process); it is started over
rather than resumed, since a case is short and its verification and report would be redone anyway.
"""

from __future__ import annotations

import json
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

from comorph.errors import ComorphError, printable
from comorph.record.run_directory import holds_run, process_identity
from comorph.record.run_record import load_run, write_atomically, yaml_text
from comorph.run import Run
from comorph.spec import parse_spec
from comorph.study.study_file import Case, RunOptions

CASE_RECORD = "case.json"
CASE_SPEC = "case.yaml"
ERROR_LIMIT = 600  # characters of an unexpected error's message kept in the one-line error
MAX_WARNINGS = 20  # different warnings of a case kept in its case.json


@dataclass(frozen=True)
class CaseTask:
    """What a worker needs to run one case: plain data, so it pickles to any worker."""

    directory: str
    case: Case
    spec_directory: str  # the base spec's folder, for paths in the spec relative to it
    options: dict  # RunOptions as JSON data


def run_case(task: CaseTask) -> dict:
    """Run one case into its directory and return its case.json. Any error of the case is caught
    and recorded as the case's one-line error: a failing case never stops the study."""
    directory, case = Path(task.directory), task.case
    started, cpu_started = time.perf_counter(), time.thread_time()
    previous = clear_case(directory)
    with warnings.catch_warnings(record=True) as caught:  # kept in case.json: a worker's stderr is nobody's to read
        warnings.simplefilter("always")
        try:
            if case.error:
                raise ComorphError(case.error)
            options = RunOptions.model_validate(task.options)
            run = Run.from_spec(parse_spec(case.spec_data, source=case.name, directory=task.spec_directory))
            run.optimize(options.optimize_options(), directory=directory, overwrite=True)  # the case's own earlier run, never one still running
            if options.verify:
                run.verify()
            if options.report:
                run.report()
            status, error = "done", ""
        except ComorphError as refused:
            status, error = "failed", str(refused)
        except Exception as crash:  # a bug or a numerical failure deep in a library: still one line, the study goes on
            status, error = "failed", printable(f"{type(crash).__name__}: {crash}", ERROR_LIMIT)
    said = list(dict.fromkeys(printable(" ".join(str(w.message).split()), 300) for w in caught))[:MAX_WARNINGS]
    return write_case_record(directory, case, task.options, status, error, time.perf_counter() - started, previous, said, time.thread_time() - cpu_started)


def clear_case(directory: Path) -> str:
    """Make a case's directory ready to run the case again: its case files removed (the run it holds
    is replaced by the run's own rules), and what it held said: `run`, `killed` (a run whose writer
    died, e.g. with its worker) or `none`."""
    for name in (CASE_RECORD, CASE_SPEC):
        (directory / name).unlink(missing_ok=True)
    if not directory.is_dir():
        return "none"
    if holds_run(directory):
        try:
            status = load_run(directory)["status"] if (directory / "result.json").is_file() else "killed"
        except ComorphError:  # a record cut short: nothing of it is kept
            status = "killed"
        return "killed" if status in ("killed", "running") else "run"
    return "none"


def write_case_record(directory: Path, case: Case, options: dict, status: str, error: str, wall_time: float, previous: str = "none", said: list[str] = (), cpu_time: float | None = None) -> dict:
    """case.yaml and then case.json, the record the study reads (written last: the case's commit)."""
    directory.mkdir(parents=True, exist_ok=True)
    write_atomically(directory / CASE_SPEC, yaml_text(case.spec_data))
    record = {
        "name": case.name,
        "index": case.index,
        "hash": case.hash,
        "inputs": case.inputs,
        "options": options,
        "status": status,
        "error": error,
        "wall_time": wall_time,
        "cpu_time": cpu_time,  # s of CPU the case's thread used: its wall time less what other processes took from it
        "worker": process_identity(),
        "previous": previous,  # what the directory held when the case started: none, run or killed
        "warnings": list(said),  # the different warnings the case gave (a spec's implausible value, a solver's note)
    }
    write_atomically(directory / CASE_RECORD, json.dumps(record, indent=1))
    return record


def read_case_record(directory: Path) -> dict | None:
    """case.json, or None when there is none yet (or it is unreadable: the case runs again)."""
    try:
        record = json.loads((directory / CASE_RECORD).read_text())
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        return None
    return record if isinstance(record, dict) and "hash" in record and "status" in record else None
