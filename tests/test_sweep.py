"""Design studies (comorph sweep): study files and their cases, the Pareto front, and studies run
end to end on a LocalCluster of two worker processes: a study completes, a bad case fails alone,
a rerun skips every finished case, a killed worker's case is run again."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

import comorph
from comorph.cli import app
from comorph.errors import SpecError
from comorph.record.run_directory import lock_owner
from comorph.study.case_run import CASE_RECORD
from comorph.study.pareto import dominates, pareto_front
from comorph.study.study_file import load_study

MANIPULATOR = Path(__file__).parents[1] / "examples" / "manipulator_linear" / "spec.yaml"
REACHABLE, UNREACHABLE = [0.6, 0.0, 0.0], [1.5, 0.0, 0.0]  # the manipulator's last target, and one 1.5 m away


def write_study(folder: Path, vary: dict, run: dict | None = None, file: str = "study.yaml", **fields) -> Path:
    study = {"name": "test_study", "spec": str(MANIPULATOR), "vary": vary, "run": run or {"iterations": 2, "verify": False, "report": False}, **fields}
    path = folder / file
    path.write_text(yaml.safe_dump(study, sort_keys=False))
    return path


# ---- study files and their cases ---------------------------------------------------------------


def test_grid_zip_and_latin_hypercube_combine_as_a_product(tmp_path):
    vary = {
        "grid": {"payloads.object.mass": [1.0, 2.0], "task.duration": {"start": 1.5, "stop": 2.5, "num": 3}},
        "zip": {"parameters.link1_length.value": [0.2, 0.25], "parameters.link1_length.upper": [0.3, 0.35]},
        "latin_hypercube": {"samples": 4, "seed": 3, "ranges": {"parameters.link2_length.value": {"start": 0.2, "stop": 0.4}}},
    }
    study = load_study(write_study(tmp_path, vary))
    assert len(study.cases) == 2 * 3 * 2 * 4
    assert study.paths == ["payloads.object.mass", "task.duration", "parameters.link1_length.value", "parameters.link1_length.upper", "parameters.link2_length.value"]
    assert sorted({c.inputs["task.duration"] for c in study.cases}) == [1.5, 2.0, 2.5]
    assert {(c.inputs["parameters.link1_length.value"], c.inputs["parameters.link1_length.upper"]) for c in study.cases} == {(0.2, 0.3), (0.25, 0.35)}  # zipped: together
    assert len({c.name for c in study.cases}) == len({c.hash for c in study.cases}) == len(study.cases)
    case = study.cases[-1]  # the values are in the case's spec, by name (payloads.object) and by index
    assert case.spec_data["payloads"][0]["mass"] == case.inputs["payloads.object.mass"] and case.spec_data["task"]["duration"] == case.inputs["task.duration"]
    assert case.spec_data["parameters"]["link2_length"]["value"] == case.inputs["parameters.link2_length.value"]
    assert not any(c.error for c in study.cases)


@pytest.mark.parametrize("samples", [1, 5, 12])
def test_latin_hypercube_puts_one_sample_in_every_slice_of_every_range(tmp_path, samples):
    ranges = {"payloads.object.mass": {"start": 1.0, "stop": 8.0}, "task.duration": {"start": 1.0, "stop": 3.0}}
    study = load_study(write_study(tmp_path, {"latin_hypercube": {"samples": samples, "seed": 7, "ranges": ranges}}))
    for path, bounds in ranges.items():
        slices = sorted(int((c.inputs[path] - bounds["start"]) / (bounds["stop"] - bounds["start"]) * samples) for c in study.cases)
        assert slices == list(range(samples)), path
    again = load_study(write_study(tmp_path, {"latin_hypercube": {"samples": samples, "seed": 7, "ranges": ranges}}))
    assert [c.inputs for c in again.cases] == [c.inputs for c in study.cases]  # the seed fixes the samples


def test_the_hash_follows_the_spec_and_the_run_options_only(tmp_path):
    first = load_study(write_study(tmp_path, {"grid": {"payloads.0.mass": [1.0, 2.0]}}))
    same = load_study(write_study(tmp_path, {"grid": {"payloads.object.mass": [1, 2.0]}}), iterations=None)  # the same cases written otherwise
    assert [c.hash for c in same.cases] == [c.hash for c in first.cases]
    longer = load_study(write_study(tmp_path, {"grid": {"payloads.0.mass": [1.0, 2.0]}}), iterations=5)
    assert not {c.hash for c in longer.cases} & {c.hash for c in first.cases}


BAD_STUDIES = [
    ({"vary": {"grid": {"payloads.0.weight": [1]}}}, "vary.grid.payloads.0.weight: payloads.0 has no field 'weight' in the base spec"),
    ({"vary": {"grid": {"payloads.3.mass": [1]}}}, "vary.grid.payloads.3.mass: payloads has 1 items in the base spec, no item 3"),
    ({"vary": {"grid": {"payloads.box.mass": [1]}}}, "vary.grid.payloads.box.mass: payloads has no item named 'box'"),
    ({"vary": {"grid": {"task.duration.seconds": [1]}}}, "vary.grid.task.duration.seconds: task.duration is a value (2.0) in the base spec"),
    ({"vary": {"grid": {"task.duration": 2.0}}}, "vary.grid.task.duration: 2.0 is neither a list of values nor a range"),
    ({"vary": {"grid": {"task.duration": []}}}, "vary.grid.task.duration: is an empty list"),
    ({"vary": {"grid": {"task.duration": {"start": 1, "stop": 2, "num": 0}}}}, "vary.grid.task.duration.num: input should be greater than or equal to 1"),
    ({"vary": {"zip": {"task.duration": [1, 2], "payloads.0.mass": [1, 2, 3]}}}, "vary.zip: the zipped paths have different numbers of values (task.duration: 2, payloads.0.mass: 3)"),
    ({"vary": {"grid": {"task.duration": [1]}, "zip": {"task.duration": [2]}}}, "vary.zip.task.duration: 'task.duration' is varied twice"),
    ({"vary": {}}, "vary: names nothing to vary"),
    ({"vary": {"grid": {"task.duration": [1]}}, "run": {"iterations": 0}}, "run.iterations: input should be greater than or equal to 1"),
    ({"vary": {"grid": {"task.duration": [1]}}, "run": {"mode": "param"}}, "run: mode param needs parameter and delta"),
    ({"vary": {"grid": {"task.duration": [1]}}, "run": {"mode": "param", "parameter": "link9_length", "delta": 0.001}}, "run.parameter: 'link9_length' is not a design parameter of the base spec"),
    ({"vary": {"grid": {"task.duration": [1]}}, "pareto": ["peak", "speed"]}, "pareto.1: input should be"),
    ({"vary": {"grid": {"task.duration": [1]}}, "pareto": ["peak", "peak"]}, "pareto: ['peak', 'peak'] names an objective twice"),
    ({"vary": {"grid": {"task.duration": [1]}}, "spec": "missing.yaml"}, "spec: no such spec file 'missing.yaml'"),
    ({"vary": {"grid": {"task.duration": [1]}}, "colour": "red"}, "colour: is not a known field"),
]


@pytest.mark.parametrize(("fields", "message"), BAD_STUDIES)
def test_a_bad_study_is_refused_with_a_line_naming_its_field(tmp_path, fields, message):
    study = {"name": "bad", "spec": str(MANIPULATOR), "run": {"iterations": 1}, **fields}
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump(study, sort_keys=False))
    with pytest.raises(SpecError) as refused:
        load_study(path)
    assert str(refused.value).startswith(message), str(refused.value)
    assert "\n" not in str(refused.value)


def test_bad_study_files_give_one_line_errors_through_the_cli(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a study that did run would write runs/ here
    cases = {
        "no such file": (["sweep", str(tmp_path / "none.yaml")], "no such study file"),
        "a bad path": (["sweep", str(write_study(tmp_path, {"grid": {"payloads.0.weight": [1]}}, file="bad_path.yaml"))], "vary.grid.payloads.0.weight"),
        "not a mapping": (["sweep", str(tmp_path / "list.yaml")], "is not a mapping of fields"),
        "zero workers": (["sweep", str(write_study(tmp_path, {"grid": {"payloads.0.mass": [1]}})), "--workers", "0", "--out", str(tmp_path / "out")], "--workers: must be at least 1"),
        "workers and a scheduler": (["sweep", str(write_study(tmp_path, {"grid": {"payloads.0.mass": [1]}})), "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "--workers: is for the local cluster"),
    }
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    for label, (args, message) in cases.items():
        result = CliRunner().invoke(app, args)
        assert result.exit_code == 2, (label, result.output)
        lines = result.output.strip().splitlines()
        assert len(lines) == 1 and lines[-1].startswith("error:") and message in lines[-1] and "Traceback" not in result.output, (label, result.output)


def test_cases_the_spec_refuses_are_recorded_failed_without_running(tmp_path):
    """No case of this study can run, so no cluster starts: each has its one-line error, naming the value."""
    study = write_study(tmp_path, {"grid": {"payloads.object.mass": [-1.0, 0.0]}})
    rows = comorph.sweep(study, out=tmp_path / "out")
    assert [row["status"] for row in rows] == ["failed", "failed"]
    assert rows[0]["error"] == "payloads.object.mass = -1.0: payloads[0].mass: must be positive (got -1.0); give the mass in kg"
    assert all(row["pareto"] is None and row["peak_final"] is None for row in rows)
    assert json.loads((tmp_path / "out" / rows[0]["case"] / CASE_RECORD).read_text())["status"] == "failed"


def test_objectives_are_read_from_result_json_when_recorded_and_else_peak_and_mass():
    from comorph.study.table import recorded_objectives

    point = {"peak_actuator_force": 240.6, "total_mass": 6.59}
    plain = {"initial": point, "final": point}
    assert recorded_objectives(plain, "final") == {"peak": 240.6, "mass": 6.59}
    with_objectives = {**plain, "objectives": {"final": {"peak": 240.6, "rms": 101.2, "work": 35.5, "mass": 6.59}}}
    assert recorded_objectives(with_objectives, "final") == {"peak": 240.6, "rms": 101.2, "work": 35.5, "mass": 6.59}
    assert recorded_objectives(with_objectives, "initial") == {"peak": 240.6, "mass": 6.59}  # the initial point's not recorded: the fallback


# ---- the Pareto front ----------------------------------------------------------------------------


def brute_force_front(points):
    """By the definition, directly: a usable point no other point is at least as good as everywhere and better somewhere."""
    front = []
    for p in points:
        if p is None:
            front.append(False)
            continue
        beaten = False
        for q in points:
            if q is not None and all(a <= b for a, b in zip(q, p)) and any(a < b for a, b in zip(q, p)):
                beaten = True
        front.append(not beaten)
    return front


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.lists(st.none() | st.tuples(st.integers(0, 4).map(float), st.integers(0, 4).map(float)), max_size=12))
def test_the_front_is_the_brute_force_front(points):
    """Small integers make ties and duplicates common; None stands for a failed case."""
    front = pareto_front(points)
    assert front == brute_force_front(points)
    on = [p for p, f in zip(points, front) if f]
    assert not any(dominates(a, b) for a in on for b in on)  # nothing on the front beats another
    if any(p is not None for p in points):
        assert on  # a non-empty set of points has a front


def test_the_front_keeps_equal_points_and_skips_missing_values():
    assert pareto_front([(1.0, 2.0), (1.0, 2.0), (2.0, 1.0), (2.0, 2.0)]) == [True, True, True, False]
    assert pareto_front([(1.0, float("nan")), (3.0, 3.0), None]) == [False, True, False]
    assert pareto_front([(1.0, 1.0, 1.0), (0.0, 2.0, 1.0), (1.0, 1.0, 2.0)]) == [True, True, False]


# ---- studies on a cluster of two worker processes ----------------------------------------------------


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as local:
        yield local


def mtimes(folder: Path) -> dict[str, int]:
    return {str(p.relative_to(folder)): p.stat().st_mtime_ns for p in folder.rglob("*") if p.is_file() and p.parent != folder}


@pytest.mark.slow
def test_a_study_completes_its_bad_case_fails_alone_and_a_rerun_skips_every_finished_case(tmp_path):
    """Ten cases through the command line on its own local cluster of two workers: eight run, one
    fails in its run (an unreachable target), one is refused by the spec's checks; then the rerun."""
    masses = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 3.0, -1.0]
    targets = [REACHABLE] * 8 + [UNREACHABLE, REACHABLE]
    study = write_study(tmp_path, {"zip": {"payloads.object.mass": masses, "task.targets.hand.6": targets}}, pareto=["peak", "mass"])
    out = tmp_path / "out"
    run = subprocess.run([sys.executable, "-m", "comorph", "sweep", str(study), "--workers", "2", "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert run.returncode == 1, run.stdout + run.stderr  # 1: some case failed
    assert "Traceback" not in run.stdout + run.stderr
    table = json.loads((out / "study.json").read_text())
    rows = table["rows"]
    assert [r["status"] for r in rows] == ["done"] * 8 + ["failed", "failed"], [(r["case"], r["error"]) for r in rows]
    assert rows[8]["error"].startswith("task.targets: frame 6 is unreachable") and "\n" not in rows[8]["error"]
    assert rows[9]["error"].startswith("payloads.object.mass = -1.0, task.targets.hand.6 = [0.6, 0.0, 0.0]: payloads[0].mass: must be positive")
    assert f"failed {rows[8]['case']}: task.targets: frame 6 is unreachable" in run.stdout.replace("\n", " ")
    for row in rows[:8]:
        result = comorph.Run.load(out / row["case"])
        assert result.status == "finished" and result.record["iterations"] == row["iterations"] == 2
        assert row["peak_final"] == pytest.approx(result.peak_actuator_force()) and row["peak_final"] < row["peak_initial"]
        assert row["mass_final"] == result.record["final"]["total_mass"] and row["payloads.object.mass"] in masses
    # The front over (peak, mass) of the done cases, as the brute force finds it.
    points = [(r["peak_final"], r["mass_final"]) if r["status"] == "done" else None for r in rows]
    assert [bool(r["pareto"]) for r in rows] == brute_force_front(points)
    csv_lines = (out / "study.csv").read_text().splitlines()
    assert csv_lines[0].startswith("case,status,error,payloads.object.mass,task.targets.hand.6,peak_initial,peak_final,rms_initial,rms_final,work_initial,work_final,mass_initial,mass_final") and len(csv_lines) == 11
    report = (out / "study.html").read_text()
    assert report.count("<circle") == 8 and "<title>case-001" in report and "http" not in report.replace("http://www.w3.org/2000/svg", "")

    # The rerun (from Python, through the same folder) runs only the case that failed in its run.
    before = mtimes(out)
    seen = []
    again = comorph.sweep(study, workers=2, out=out, on_progress=seen.append)
    assert seen[0]["skipped"] == 8 and seen[-1]["done"] == 8 and seen[-1]["failed"] == 2
    after = mtimes(out)
    changed = {name.split("/")[0] for name in after if after[name] != before.get(name)}
    assert changed == {rows[8]["case"]}, changed  # the failed run ran again; nothing of a finished case was touched
    assert [r["status"] for r in again] == [r["status"] for r in rows]


@pytest.mark.slow
def test_a_killed_worker_s_case_runs_again_and_the_study_completes(tmp_path, cluster):
    """The study on an existing cluster (--scheduler's path); one worker is killed (SIGKILL) while it
    runs a case: Dask gives the case to a worker again, which starts the killed run over."""
    study = write_study(tmp_path, {"grid": {"payloads.object.mass": [1.0, 2.0, 3.0, 4.0]}}, run={"iterations": 60, "verify": False, "report": False})
    out = tmp_path / "out"
    killed = {}

    def kill_a_worker_mid_case():
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and not killed:
            for result in out.glob("case-*/result.json"):
                try:
                    record = json.loads(result.read_text())
                except (OSError, json.JSONDecodeError):
                    continue
                if record["status"] == "running" and record["iterations"] >= 5 and lock_owner(result.parent) is not None:
                    pid = record["process"]["pid"]
                    assert pid != os.getpid()
                    os.kill(pid, signal.SIGKILL)
                    killed.update(case=result.parent.name, pid=pid)
                    return
            time.sleep(0.05)

    killer = threading.Thread(target=kill_a_worker_mid_case)
    killer.start()
    rows = comorph.sweep(study, scheduler=cluster.scheduler_address, out=out)
    killer.join()
    assert killed, "no case was caught running"
    assert [r["status"] for r in rows] == ["done"] * 4, rows
    record = json.loads((out / killed["case"] / CASE_RECORD).read_text())
    assert record["previous"] == "killed" and record["worker"]["pid"] != killed["pid"]  # started over, on a live worker
    run = comorph.Run.load(out / killed["case"])
    assert run.status == "finished" and run.record["iterations"] == 60
    history = (out / killed["case"] / "history.jsonl").read_text().splitlines()
    assert [json.loads(line)["iteration"] for line in history] == list(range(1, 61))


@pytest.mark.slow
def test_a_study_killed_with_its_workers_loses_no_finished_case(tmp_path):
    """`comorph sweep` and its whole local cluster killed at once (SIGKILL to its process group) once
    two cases are done; the rerun keeps those two as they are and runs the others."""
    study = write_study(tmp_path, {"grid": {"payloads.object.mass": [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]}}, run={"iterations": 30, "verify": False, "report": False})
    out = tmp_path / "out"
    sweep = subprocess.Popen([sys.executable, "-m", "comorph", "sweep", str(study), "--workers", "2", "--out", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 300
        while len(list(out.glob(f"case-*/{CASE_RECORD}"))) < 2 and time.monotonic() < deadline and sweep.poll() is None:
            time.sleep(0.05)
    finally:
        os.killpg(sweep.pid, signal.SIGKILL)
        sweep.wait()
    finished = {p.parent.name: p.stat().st_mtime_ns for p in out.glob(f"case-*/{CASE_RECORD}")}
    assert 2 <= len(finished) < 6, finished
    table = json.loads((out / "study.json").read_text())  # whole, as last written before the kill
    assert {r["case"] for r in table["rows"] if r["status"] == "done"} <= set(finished)
    rows = comorph.sweep(study, workers=2, out=out)
    assert [r["status"] for r in rows] == ["done"] * 6
    assert {name: (out / name / CASE_RECORD).stat().st_mtime_ns for name in finished} == finished  # not run again


@pytest.mark.slow
def test_local_workers_see_this_code_and_one_blas_thread():
    from comorph.study.sweep import study_client

    with study_client(workers=2) as client:
        seen = client.run(lambda: (os.environ.get("OMP_NUM_THREADS"), os.environ.get("OPENBLAS_NUM_THREADS"), __import__("comorph").__file__))
    assert len(seen) == 2
    for omp, openblas, source in seen.values():
        assert omp == openblas == "1" and source == comorph.__file__


def test_the_bundled_study_is_valid_and_is_not_taken_for_a_spec():
    path = MANIPULATOR.parent / "study.yaml"
    study = load_study(path)
    assert len(study.cases) >= 8 and not any(case.error for case in study.cases)
    assert [case.inputs["payloads.object.mass"] for case in study.cases] == [1, 2, 3, 4, 5, 6, 7, 8]
    bundled = [(spec.parent.name, spec.name) for spec in comorph.bundled_specs()]  # the installed copy's, in CI
    assert ("manipulator_linear", "study.yaml") not in bundled and ("manipulator_linear", "spec.yaml") in bundled
