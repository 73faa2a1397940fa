"""How much faster is a study on a 2-worker Dask cluster than the same cases run one after another?

A 16-case study of the manipulator (payloads 1 to 8 kg, force-driven co-design, no verification
or report, so the cases are the optimisation alone) is run three ways, each into a fresh folder:

1. serially in this process: `run_case` (the very function a worker runs) on every case in turn,
   after one warm-up case that is not counted;
2. `comorph.sweep(study, workers=2)`, end to end: the local cluster started and stopped in it;
3. `comorph.sweep(study, scheduler=...)` on a cluster of 2 workers already started and warmed up.

The ratio is serial wall time / sweep wall time. The scheduling overhead per case is the worker
time not spent inside a case, per case: (2 x sweep wall time - the cases' own wall times) / 16; it
holds the cluster's start (in 2), the scheduling, the table rewritten after each case and the idle
tail at the end. The load average before and after is printed: the machine is shared.

    python benchmarks/sweep_scaling.py [--cases 16] [--iterations 60]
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
    study = {
        "name": "sweep_scaling",
        "spec": str(SPEC),
        "vary": {"grid": {"payloads.object.mass": {"start": 1.0, "stop": 8.0, "num": cases}}},
        "run": {"iterations": iterations, "verify": False, "report": False},
    }
    path = folder / "study.yaml"
    path.write_text(yaml.safe_dump(study, sort_keys=False))
    return path


def case_times(out: Path) -> list[float]:
    return [json.loads(p.read_text())["wall_time"] for p in sorted(out.glob(f"case-*/{CASE_RECORD}"))]


def serial(study_path: Path, out: Path) -> tuple[float, float]:
    """(wall time, the cases' own summed time) of every case run in turn in this process."""
    study = comorph.load_study(study_path)
    options = study.file.run.model_dump(mode="json")
    tasks = [CaseTask(str(out / case.name), case, str(study.spec_path.parent), options) for case in study.cases]
    run_case(CaseTask(str(out / "warm-up"), study.cases[0], str(study.spec_path.parent), options))
    start = time.perf_counter()
    records = [run_case(task) for task in tasks]
    wall = time.perf_counter() - start
    assert all(r["status"] == "done" for r in records), [r["error"] for r in records if r["error"]]
    return wall, sum(r["wall_time"] for r in records)


def swept(study_path: Path, out: Path, scheduler: str | None = None) -> tuple[float, float]:
    start = time.perf_counter()
    rows = comorph.sweep(study_path, workers=None if scheduler else WORKERS, scheduler=scheduler, out=out)
    wall = time.perf_counter() - start
    assert all(r["status"] == "done" for r in rows), [r["error"] for r in rows if r["error"]]
    return wall, sum(case_times(out))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=16)
    parser.add_argument("--iterations", type=int, default=60)
    args = parser.parse_args()
    print(machine_description())
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        study = write_study(folder, args.cases, args.iterations)
        serial_wall, serial_cases = serial(study, folder / "serial")
        local_wall, local_cases = swept(study, folder / "local")
        with study_client(workers=WORKERS) as client:
            client.run(lambda: __import__("comorph.run"))  # the workers warmed up: comorph imported
            warm_wall, warm_cases = swept(study, folder / "warm", scheduler=client.scheduler.address)
    load_after = os.getloadavg()
    n = args.cases
    rows = [
        ["serial, one process", f"{serial_wall:.1f}", f"{serial_cases:.1f}", "1.00x", ""],
        [f"sweep, {WORKERS} workers, cluster started in it", f"{local_wall:.1f}", f"{local_cases:.1f}", f"{serial_wall / local_wall:.2f}x", f"{(WORKERS * local_wall - local_cases) / n:.2f}"],
        [f"sweep, {WORKERS} workers already running", f"{warm_wall:.1f}", f"{warm_cases:.1f}", f"{serial_wall / warm_wall:.2f}x", f"{(WORKERS * warm_wall - warm_cases) / n:.2f}"],
    ]
    print(f"{n} cases of {args.iterations} iterations (manipulator, payloads 1-8 kg, no verification or report)")
    print(markdown_table(["how", "wall time (s)", "cases' own time (s)", "speed-up", "overhead per case (s)"], rows))
    print(f"load average (1, 5, 15 min) before: {', '.join(f'{v:.2f}' for v in load_before)}; after: {', '.join(f'{v:.2f}' for v in load_after)}")


if __name__ == "__main__":
    main()
