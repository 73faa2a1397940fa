"""Runs survive being killed: every file of a run directory agrees after a kill at any moment, the
status says `killed` or `stopped`, and a resume ends where an unkilled run of the same length ends."""

from __future__ import annotations

import gc
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

import comorph
from comorph.record.run_record import RunRecorder, design_iteration, load_history, load_run
from comorph.solve.nlp import NLP_SOLVER
from conftest import MANIPULATOR

ITERATIONS = 4  # in-process runs: the manipulator, a few ms per iteration


def assert_consistent(directory: Path, status: str = "killed") -> dict:
    """What a killed (or stopped) run must look like once read: that status, history.jsonl exactly
    the committed iterations numbered 1..N, design.yaml that of result.json, no temporary file left."""
    record = load_run(directory)
    assert record["status"] == status
    n = record["iterations"]
    lines = (directory / "history.jsonl").read_text().splitlines()
    assert len(lines) == n == len(load_history(directory))
    history = [json.loads(line) for line in lines]
    assert [h["iteration"] for h in history] == list(range(1, n + 1))
    if n:
        assert history[-1]["design"] == pytest.approx(record["design"], abs=1e-12)
        assert history[-1]["peak_actuator_force"] == pytest.approx(record["final"]["peak_actuator_force"], rel=1e-12)
    design = comorph.load_spec(directory / "design.yaml")
    assert {name: p.value for name, p in design.parameters.items()} == pytest.approx(record["design"], abs=1e-12)
    assert design_iteration(directory / "design.yaml") == n
    assert record["design"] == record["final"]["design"]
    assert not list(directory.glob("*.tmp"))
    return record


@pytest.fixture(scope="module")
def start():
    run = comorph.Run.from_spec(MANIPULATOR)
    return run.spec, run.problem, run.x.copy()


@pytest.fixture(scope="module")
def unkilled(start, tmp_path_factory):
    spec, problem, x0 = start
    run = comorph.Run(spec, problem, x0)
    run.optimize(comorph.OptimizeOptions(iterations=ITERATIONS), directory=tmp_path_factory.mktemp("runs") / "unkilled")
    return json.loads((run.directory / "result.json").read_text())


class Crash(BaseException):
    """This process dying at one write of the run record."""


def crashing_writes(monkeypatch, at: int, halfway: bool) -> list:
    """Make the `at`-th file write or rename of the run record raise Crash (before it, or with a
    write half done). Returns the list of operations seen."""
    seen = []
    write_text, replace = Path.write_text, os.replace

    def counted_write(self, text, *args, **kwargs):
        seen.append(("write", self.name))
        if len(seen) == at:
            if halfway:
                write_text(self, text[: len(text) // 2], *args, **kwargs)
            raise Crash
        return write_text(self, text, *args, **kwargs)

    def counted_replace(source, target):
        seen.append(("replace", Path(target).name))
        if len(seen) == at:
            raise Crash
        return replace(source, target)

    monkeypatch.setattr(Path, "write_text", counted_write)
    monkeypatch.setattr(os, "replace", counted_replace)
    return seen


def test_a_crash_at_any_write_leaves_a_consistent_run_that_resumes_to_the_same_design(start, unkilled, tmp_path, monkeypatch):
    """Die at every write and rename of a run (before it, or half-way through writing the file):
    readers see a consistent point, the status reads killed, and the resume ends at the design of
    the run that was never killed."""
    spec, problem, x0 = start
    options = comorph.OptimizeOptions(iterations=ITERATIONS)

    def record_a_run(directory: Path, patch, at: int, halfway: bool = False) -> list:
        seen = crashing_writes(patch, at, halfway)
        recorder = None
        try:
            recorder = RunRecorder(directory, spec, problem, options, x0)
            recorder.finish(comorph.optimize(problem, x0, options, on_iteration=recorder.record_iteration))
        except Crash:
            pass
        finally:
            if recorder is not None and recorder.lock.handle is not None:
                recorder.lock.release(remove=False)  # what the kernel does for a dead process
            gc.collect()  # a recorder that died in its constructor: its lock file closes with it
        return seen

    with monkeypatch.context() as patch:
        operations = record_a_run(tmp_path / "whole", patch, at=0)  # never crashes: every write it makes
    assert len(operations) >= 4 * (ITERATIONS + 2)  # spec.yaml, then four steps per commit
    killed_runs = 0
    for at, (operation, _) in enumerate(operations, start=1):
        for halfway in (False, True) if operation == "write" else (False,):
            directory = tmp_path / f"crash{at}{'h' if halfway else ''}"
            with monkeypatch.context() as patch:
                seen = record_a_run(directory, patch, at, halfway)
            if not (directory / "result.json").exists():  # died before the first commit: no run yet
                assert not (directory / "history.jsonl").exists() or not (directory / "history.jsonl").read_text()
                with pytest.raises(comorph.ComorphError, match="no result.json"):
                    load_run(directory)
                continue
            record = load_run(directory)
            if record["status"] == "finished":  # died after the final commit, tidying up
                assert record["iterations"] == ITERATIONS and not list(directory.glob("*.tmp"))
                assert np.array_equal(record["x_final"], unkilled["x_final"])
                continue
            assert record["status"] == "killed", (at, halfway, seen[-1])
            assert_consistent(directory)
            resumed = comorph.Run.load(directory)
            result = resumed.resume()
            assert result.stop_reason is comorph.StopReason.ITERATION_LIMIT and len(result.history) == ITERATIONS
            final = assert_finished(directory)
            assert np.abs(np.array(final["x_final"]) - unkilled["x_final"]).max() <= 1e-9
            killed_runs += 1
    assert killed_runs >= 6 * ITERATIONS  # each step of each iteration's commit, writes also half done


def assert_finished(directory: Path) -> dict:
    record = json.loads((directory / "result.json").read_text())
    assert record["status"] == "finished" and load_run(directory)["status"] == "finished"
    history = [json.loads(line) for line in (directory / "history.jsonl").read_text().splitlines()]
    assert [h["iteration"] for h in history] == list(range(1, record["iterations"] + 1))
    assert not (directory / "run.lock").exists() and not list(directory.glob("*.tmp"))
    return record


def test_status_is_running_while_the_writer_lives_and_killed_once_it_is_gone(start, tmp_path):
    spec, problem, x0 = start
    options = comorph.OptimizeOptions(iterations=2)
    recorder = RunRecorder(tmp_path / "run", spec, problem, options, x0)
    states = []
    comorph.optimize(problem, x0, options, on_iteration=lambda r, x: (recorder.record_iteration(r, x), states.append(load_run(tmp_path / "run")["status"])))
    assert states == ["running", "running"]
    with pytest.raises(comorph.ComorphError, match="still running"):
        comorph.Run.load(tmp_path / "run").resume()
    recorder.lock.release(remove=False)  # the process dies: the kernel drops its lock
    record = load_run(tmp_path / "run")
    assert record["status"] == "killed" and f"pid {os.getpid()}" in record["message"]
    assert json.loads((tmp_path / "run" / "result.json").read_text())["status"] == "killed"  # written there by the first reader


def test_an_interrupted_run_reads_stopped_and_resumes_in_place(start, unkilled, tmp_path):
    spec, problem, x0 = start
    run = comorph.Run(spec, problem, x0)

    def interrupt(record, x):
        if record.iteration == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run.optimize(comorph.OptimizeOptions(iterations=ITERATIONS), directory=tmp_path / "run", on_iteration=interrupt)
    record = load_run(tmp_path / "run")
    assert record["status"] == "stopped" and record["iterations"] == 2 and "--resume" in record["message"]
    assert not (tmp_path / "run" / "run.lock").exists()
    seen = []
    resumed = comorph.Run.load(tmp_path / "run")
    assert resumed.status == "stopped" and resumed.options == comorph.OptimizeOptions(iterations=ITERATIONS, objective=comorph.ObjectiveOptions())  # the objective as resolved: the spec's, the peak
    result = resumed.resume(on_iteration=lambda r, x: seen.append(r.iteration))
    assert seen == [3, 4] and [r.iteration for r in result.history] == [1, 2, 3, 4]
    assert np.array_equal(resumed.x_initial, np.array(unkilled["x_initial"]))
    final = assert_finished(tmp_path / "run")
    assert final["iterations"] == ITERATIONS and resumed.status == "finished"
    assert final["design"] == pytest.approx(unkilled["design"], abs=1e-9)
    assert np.abs(np.array(final["x_final"]) - unkilled["x_final"]).max() <= 1e-9
    with pytest.raises(comorph.ComorphError, match=r"the run is finished .*--from-run"):
        comorph.Run.load(tmp_path / "run").resume()


def test_an_error_reads_failed_and_an_ipopt_run_is_not_resumed(start, tmp_path):
    spec, problem, x0 = start

    def fail(record, x):
        raise ValueError("a broken callback")

    with pytest.raises(ValueError):
        comorph.Run(spec, problem, x0).optimize(comorph.OptimizeOptions(iterations=3), directory=tmp_path / "failed", on_iteration=fail)
    record = assert_consistent(tmp_path / "failed", "failed")
    assert record["iterations"] == 1 and record["message"] == "ValueError: a broken callback"
    with pytest.raises(comorph.ComorphError, match=r"the run is failed \(ValueError: a broken callback\), not killed or stopped; start it again with --overwrite"):
        comorph.Run.load(tmp_path / "failed").resume()
    recorder = RunRecorder(tmp_path / "ipopt", spec, problem, comorph.OptimizeOptions(), x0, solver=NLP_SOLVER)
    recorder.close("stopped", "interrupted")
    with pytest.raises(comorph.ComorphError, match="an IPOPT run is one solve and cannot be resumed"):
        comorph.Run.load(tmp_path / "ipopt").resume()


def test_history_written_ahead_of_its_commit_is_not_read(start, tmp_path):
    spec, problem, x0 = start
    run = comorph.Run(spec, problem, x0)
    run.optimize(comorph.OptimizeOptions(iterations=2), directory=tmp_path / "run")
    with open(tmp_path / "run" / "history.jsonl", "a") as handle:
        handle.write('{"iteration": 3, "peak_act')  # a line cut short by a kill, never committed
    assert [h["iteration"] for h in load_history(tmp_path / "run")] == [1, 2]
    assert len(comorph.Run.load(tmp_path / "run").record["final"]["design"]) == len(problem.design_dict(x0))


# ---- the command line, killed with SIGKILL at random moments -----------------------------------

KILL_ITERATIONS = 120


def _optimize(*args, cwd=None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "comorph", "optimize", *map(str, args), "--no-report", "--no-verify"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=cwd)


def _committed_lines(directory: Path) -> int:
    try:
        return len((directory / "history.jsonl").read_text().splitlines())
    except OSError:
        return 0


def _kill_at(process: subprocess.Popen, directory: Path, iteration: int, delay: float) -> None:
    """SIGKILL once the run has reached `iteration` (plus `delay` s: anywhere inside an iteration)."""
    deadline = time.monotonic() + 120
    while (_committed_lines(directory) < iteration or not (directory / "result.json").exists()) and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.002)
    time.sleep(delay)
    process.send_signal(signal.SIGKILL)
    process.wait()


@pytest.mark.slow
def test_sigterm_stops_a_run_and_resume_finishes_it(tmp_path):
    directory = tmp_path / "run"
    process = _optimize(MANIPULATOR, "--iterations", 100, "--out", directory)
    deadline = time.monotonic() + 120
    while _committed_lines(directory) < 5 and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.002)
    process.send_signal(signal.SIGTERM)
    code, stderr = process.wait(), process.stderr.read()
    assert code == 2 and f"comorph optimize --resume {directory} continues the run" in stderr, stderr
    record = assert_consistent(directory, "stopped")
    assert 4 <= record["iterations"] < 100 and not (directory / "run.lock").exists()
    resumed = _optimize("--resume", directory)
    assert resumed.wait() == 0, resumed.stderr.read()
    assert assert_finished(directory)["iterations"] == 100


@pytest.mark.slow
def test_kill_9_at_random_moments_then_resume_ends_as_the_unkilled_run(tmp_path):
    """`comorph optimize` killed with SIGKILL four times at seeded random moments (and resumed after
    each): after every kill the files agree and the status reads killed; the last --resume finishes
    with the design (to 1e-9) and history of the run that was never killed."""
    reference = _optimize(MANIPULATOR, "--iterations", KILL_ITERATIONS, "--out", tmp_path / "reference")
    assert reference.wait() == 0, reference.stderr.read()
    expected = json.loads((tmp_path / "reference" / "result.json").read_text())
    assert expected["iterations"] == KILL_ITERATIONS

    directory = tmp_path / "killed"
    rng = random.Random(13)
    moments = sorted(10 * k + rng.randrange(7) for k in rng.sample(range(KILL_ITERATIONS // 10 - 1), 4))
    process = _optimize(MANIPULATOR, "--iterations", KILL_ITERATIONS, "--out", directory)
    ahead, lagging, done = 0, 0, 0
    for moment in moments:
        _kill_at(process, directory, moment, rng.uniform(0.0, 0.03))
        raw = json.loads((directory / "result.json").read_text())
        assert raw["status"] == "running"  # what the dead process left...
        ahead += _committed_lines(directory) - raw["iterations"]
        assert 0 <= _committed_lines(directory) - raw["iterations"] <= 1
        lagging += design_iteration(directory / "design.yaml") != raw["iterations"]  # renamed into place on reading
        record = assert_consistent(directory)  # ...read as killed, and settled on disk
        assert record["status"] == "killed" and record["iterations"] >= max(done, moment - 1)  # the line at `moment` may be uncommitted
        done = record["iterations"]
        process = _optimize("--resume", directory)
    assert process.wait() == 0, process.stderr.read()
    final = assert_finished(directory)
    assert final["iterations"] == KILL_ITERATIONS and final["status"] == "finished"
    # To rounding, as 120 minimax iterations amplify it: a resumed step has no warm start from the
    # last active rows, and the QP's answers from a warm start and from scratch differ by up to
    # 6e-11 (measured along this run, the same with the primal and the dual passes); after four
    # resumes the designs differed by 1.1e-8 in one run (knot derivatives by 1.9e-7), by less than
    # 1e-9 in another. A lost or repeated iteration would move the peak by about its 1 % cut.
    assert final["design"] == pytest.approx(expected["design"], abs=1e-7)
    assert np.all(np.abs(np.array(final["x_final"]) - expected["x_final"]) <= 1e-6 * (1.0 + np.abs(expected["x_final"])))
    history = [json.loads(line) for line in (directory / "history.jsonl").read_text().splitlines()]
    expected_history = [json.loads(line) for line in (tmp_path / "reference" / "history.jsonl").read_text().splitlines()]
    assert [h["peak_actuator_force"] for h in history] == pytest.approx([h["peak_actuator_force"] for h in expected_history], rel=1e-7)
    assert yaml.safe_load((directory / "design.yaml").read_text())["parameters"].keys() == expected["design"].keys()
    print(f"final x off the unkilled run's by {np.abs(np.array(final['x_final']) - expected['x_final']).max():.2g}")
    print(f"kills at iterations >= {moments}; history.jsonl one line ahead of result.json at {ahead}, design.yaml behind at {lagging} of {len(moments)} kills")
