"""`comorph.sweep(study)`: run a study's cases on Dask and return its table.

dask.distributed does the scheduling: a LocalCluster of `workers` processes with one thread each
by default (BLAS pinned to one thread in each, Dask's own default for a worker process), or the
scheduler of an existing cluster (`scheduler="tcp://HOST:PORT"`); the same code path, one task per
case. The workers write the case directories themselves, so on a real cluster the study's folder
must be on a file system they all see. A lost worker's case is scheduled again on another worker
by Dask (up to `distributed.scheduler.allowed-failures` times, then the case is recorded failed);
`retries` resubmits a case whose task itself failed outside the case (its deserialisation, say).

A rerun of the same study skips every case whose directory holds a case.json of the same hash with
status `done`, and runs the others (failed, killed, never started, or changed since). The table is
rewritten after every case (study/table.py), so a study killed at any moment loses no finished case.
From a script, call sweep under `if __name__ == "__main__":`: the local cluster starts processes.
"""

from __future__ import annotations

import logging
import os
import uuid
import warnings
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

from comorph.errors import ComorphError, SpecError, printable
from comorph.record.run_directory import RunLock
from comorph.study.case_run import CaseTask, run_case, write_case_record
from comorph.study.study_file import Study, load_study
from comorph.study.table import StudyTable

RETRIES = 2
POLL_SECONDS = 0.5  # how often the progress is refreshed while no case finishes
STUDY_LOCK = "study.lock"
ProgressCallback = Callable[[dict], object]


def default_workers() -> int:
    """One worker per core this process may use."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def check_cluster_choice(workers: int | None, scheduler: str | None) -> None:
    if scheduler is not None and workers is not None:
        raise SpecError("--workers", "is for the local cluster; the scheduler's cluster has its own workers", "drop --workers or --scheduler")
    if workers is not None and workers < 1:
        raise SpecError("--workers", f"must be at least 1 (got {workers})", "give e.g. --workers 2")


@contextmanager
def study_client(workers: int | None = None, scheduler: str | None = None):
    """A Dask client: of an existing scheduler, or of a LocalCluster of `workers` processes."""
    from distributed import Client, LocalCluster  # imported here: a study's planning and table need no Dask

    check_cluster_choice(workers, scheduler)
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError, ValueError) as error:
            raise SpecError("--scheduler", f"cannot reach {printable(scheduler)} ({printable(str(error), 200)})", "start one with `dask scheduler` and `dask worker ADDRESS`, or drop --scheduler for a local cluster") from None
        with client:
            yield client
        return
    workers = default_workers() if workers is None else workers
    import dask

    # One case at a time per worker (no case waiting on a busy worker while another is idle), and
    # no dashboard: a study does not need one. The scheduler's HTTP server (health checks) takes
    # another port when 8787 is taken, which is nothing to warn a study's user about; and the
    # cluster's own logs are silenced below CRITICAL: closing it can log a comm's traceback at
    # ERROR, and everything a case says is in its case.json.
    with dask.config.set({"distributed.scheduler.worker-saturation": 1.0}), warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Port .* is already in use", category=UserWarning)
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=logging.CRITICAL) as cluster, Client(cluster) as client:
            yield client


def sweep(study: Study | str | Path, workers: int | None = None, scheduler: str | None = None, out: str | Path | None = None, iterations: int | None = None, on_progress: ProgressCallback | None = None) -> list[dict]:
    """Run every case of a study not finished yet and return the study table: a list of rows (dicts,
    one per case in case order, the columns of study.csv). `study` is a study file's path (or a
    loaded Study); `out` the study's folder (default runs/<study name>); `iterations` replaces the
    study's own. `on_progress(counts)` follows every change: {"done", "failed", "running",
    "pending", "total", "skipped"}. Writes study.json, study.csv and study.html into `out`."""
    check_cluster_choice(workers, scheduler)  # before anything is written
    study = study if isinstance(study, Study) else load_study(study, iterations=iterations)
    out = Path(out) if out is not None else study.default_out
    if out.exists() and not out.is_dir():
        raise SpecError("--out", f"{out} is a file", "give a folder for the study")
    out.mkdir(parents=True, exist_ok=True)
    lock = RunLock(out, STUDY_LOCK)
    if not lock.acquire(wait=0.0):
        raise ComorphError(f"{out}: another sweep of a study is writing this folder; wait for it, or give another --out")
    try:
        table = StudyTable(study, out)
        options = study.file.run.model_dump(mode="json")
        skipped = sum(table.status(case) == "done" for case in study.cases)
        for case in study.cases:  # refused by the spec's checks: recorded now, never sent to a worker
            if case.error and table.status(case) != "failed":
                write_case_record(out / case.name, case, options, "failed", case.error, 0.0)
                table.refresh(case)
        to_run = [case for case in study.cases if not case.error and table.status(case) != "done"]

        def report() -> None:
            if on_progress is not None:
                on_progress({**table.counts(), "total": len(study.cases), "skipped": skipped})

        for case in to_run:
            table.rows[case.name].update(status="pending", error="")  # until it runs again
        table.write()
        report()
        if to_run:
            with study_client(workers, scheduler) as client:
                run_on(client, study, out, to_run, table, options, report)
        record = table.write()
        from comorph.study.report import write_study_report  # here: it loads a run report's styles, and matplotlib with them

        write_study_report(out, record)
        report()
        return record["rows"]
    finally:
        lock.release()


def run_on(client, study: Study, out: Path, cases: list, table: StudyTable, options: dict, report: Callable[[], None]) -> None:
    """Submit the cases, then follow them to the end: the table rewritten after each one."""
    from distributed import wait

    spec_directory = str(study.spec_path.parent)
    futures = {}
    for case in cases:
        task = CaseTask(str((out / case.name).resolve()), case, spec_directory, options)
        key = f"comorph-{case.name[:40]}-{case.hash[:8]}-{uuid.uuid4().hex[:8]}"  # readable in a dashboard, unique per submission
        futures[client.submit(run_case, task, key=key, pure=False, retries=RETRIES)] = case
    pending = set(futures)
    while pending:
        try:
            finished, pending = wait(pending, timeout=POLL_SECONDS, return_when="FIRST_COMPLETED")
        except TimeoutError:
            finished = set()
        for future in finished:
            case = futures[future]
            if future.status != "finished":  # the task itself failed (e.g. the case killed every worker it ran on) or was cancelled
                why = f"{type(future.exception()).__name__}: {future.exception()}" if future.status == "error" else future.status
                write_case_record(out / case.name, case, options, "failed", printable(f"the case's task failed on the cluster ({why}); the next sweep runs it again", 600), 0.0)
            table.refresh(case)
        table.set_running(running_cases(client, {future.key: futures[future].name for future in pending}))
        if finished:
            table.write()
        report()


def running_cases(client, names_by_key: dict[str, str]) -> set[str]:
    """The cases a worker is running now: at most as many per worker as it has threads."""
    try:
        processing, threads = client.processing(), client.nthreads()
    except (OSError, TimeoutError):  # the scheduler is busy or a worker is going: next poll
        return set()
    running = set()
    for worker, keys in processing.items():
        ours = [names_by_key[key] for key in keys if key in names_by_key]
        running.update(ours[: threads.get(worker, 1)])
    return running
