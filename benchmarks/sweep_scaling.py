"""How much faster is a study on a 2-worker Dask cluster than the same cases run one after another?

A 16-case study of the manipulator (payloads 1 to 8 kg, force-driven co-design, no verification
or report, so the cases are the optimisation alone) is run, each time into a fresh folder:

- serially in this process: `run_case` (the very function a worker runs) on every case in turn,
  after one warm-up case that is not counted;
- with `comorph.sweep(study, scheduler=...)` on a cluster of 2 workers already started, each of
  which has run a warm-up case;
- once with `comorph.sweep(study, workers=2)` end to end: the local cluster started and stopped in it.

The first two alternate for `--rounds` rounds (serial first in odd rounds, the sweep first in even
ones), so that a change in the machine's other load falls on both alike. The ratio is serial wall
time / sweep wall time. The scheduling overhead per case is the worker time not spent inside a
case, per case: (2 x sweep wall time - the cases' own wall times) / 16; it holds the scheduling,
the table rewritten after each case, the idle tail at the end, and, end to end, the cluster's start.
The load average is printed with every line, and the cases' CPU time beside their wall time: the
machine is shared, and a case's wall time beyond its CPU time is what other processes took from it.

    python benchmarks/sweep_scaling.py [--cases 16] [--iterations 40] [--rounds 2]
"""

from __future__ import annotations

# isort: off
import common  # noqa: F401  (first, before numpy: pins BLAS to one thread)
# isort: on

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import yaml

import comorph
from common import machine_description, markdown_table
from comorph.study.case_run import CASE_RECORD, CaseTask, run_case
from comorph.study.sweep import study_client

SPEC = Path(__file__).resolve().parents[1] / "examples" / "manipulator_linear" / "spec.yaml"
WORKERS = 2


def write_study(folder: Path, cases: int, iterations: int) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    study = {
        "name": "sweep_scaling",
        "spec": str(SPEC),
        "vary": {"grid": {"payloads.object.mass": {"start": 1.0, "stop": 8.0, "num": cases}}},
        "run": {"iterations": iterations, "verify": False, "report": False},
    }
    path = folder / "study.yaml"
    path.write_text(yaml.safe_dump(study, sort_keys=False))
    return path


def case_times(out: Path) -> tuple[float, float]:
    """The cases' own wall time and CPU time, summed."""
    records = [json.loads(p.read_text()) for p in sorted(out.glob(f"case-*/{CASE_RECORD}"))]
    return sum(r["wall_time"] for r in records), sum(r["cpu_time"] for r in records)


def serial(study_path: Path, out: Path) -> tuple[float, float, float]:
    """(wall time, the cases' own summed wall time and CPU time) of every case run in turn in this process."""
    study = comorph.load_study(study_path)
    options = study.file.run.model_dump(mode="json")
    tasks = [CaseTask(str(out / case.name), case, str(study.spec_path.parent), options) for case in study.cases]
    run_case(CaseTask(str(out / "warm-up"), study.cases[0], str(study.spec_path.parent), options))
    start = time.perf_counter()
    records = [run_case(task) for task in tasks]
    wall = time.perf_counter() - start
    assert all(r["status"] == "done" for r in records), [r["error"] for r in records if r["error"]]
    return wall, sum(r["wall_time"] for r in records), sum(r["cpu_time"] for r in records)


def swept(study_path: Path, out: Path, scheduler: str | None = None) -> tuple[float, float, float]:
    start = time.perf_counter()
    rows = comorph.sweep(study_path, workers=None if scheduler else WORKERS, scheduler=scheduler, out=out)
    wall = time.perf_counter() - start
    assert all(r["status"] == "done" for r in rows), [r["error"] for r in rows if r["error"]]
    return (wall, *case_times(out))


def load() -> str:
    return ", ".join(f"{v:.1f}" for v in os.getloadavg())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=16)
    parser.add_argument("--iterations", type=int, default=40)
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()
    print(machine_description())
    n, rows = args.cases, []

    def row(label: str, measured: tuple[float, float, float], serial_wall: float | None, after: str) -> list:
        wall, cases, cpu = measured
        speed = "1.00x" if serial_wall is None else f"{serial_wall / wall:.2f}x"
        overhead = "" if serial_wall is None else f"{(WORKERS * wall - cases) / n:.2f}"
        return [label, f"{wall:.1f}", f"{cases:.1f}", f"{cpu:.1f}", speed, overhead, after]

    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        study = write_study(folder, args.cases, args.iterations)
        with study_client(workers=WORKERS) as client:
            address = client.scheduler.address
            swept(write_study(folder / "warm-up", WORKERS, 2), folder / "warm-up" / "out", scheduler=address)  # a first case on each worker, as the serial run's warm-up case
            for k in range(1, args.rounds + 1):
                order = ("serial", "sweep") if k % 2 else ("sweep", "serial")
                measured = {}
                for how in order:
                    measured[how] = serial(study, folder / f"serial-{k}") if how == "serial" else swept(study, folder / f"warm-{k}", scheduler=address)
                    measured[f"{how} load"] = load()
                serial_wall = measured["serial"][0]
                rows.append(row(f"round {k}: serial, one process", measured["serial"], None, measured["serial load"]))
                rows.append(row(f"round {k}: sweep, {WORKERS} workers running", measured["sweep"], serial_wall, measured["sweep load"]))
        rows.append(row(f"sweep, {WORKERS} workers, cluster started in it (against the last serial)", swept(study, folder / "local"), serial_wall, load()))
    print(f"{n} cases of {args.iterations} iterations (manipulator, payloads 1-8 kg, no verification or report)")
    print(markdown_table(["how", "wall time (s)", "cases' own wall time (s)", "cases' CPU time (s)", "speed-up", "overhead per case (s)", "load average after (1, 5, 15 min)"], rows))


if __name__ == "__main__":
    main()
