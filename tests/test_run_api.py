"""The run API a notebook uses: a run in memory, saved once, loaded back, and its refusals."""

from __future__ import annotations

import json

import numpy as np
import pytest

import comorph
from conftest import MANIPULATOR


@pytest.fixture(scope="module")
def optimised_in_memory():
    run = comorph.Run.from_spec(MANIPULATOR)
    seen = []
    result = run.optimize(comorph.OptimizeOptions(iterations=4), on_iteration=lambda record, x: seen.append(record.iteration))
    return run, result, seen


def test_optimize_in_memory_calls_back_every_iteration_and_keeps_the_start(optimised_in_memory):
    run, result, seen = optimised_in_memory
    assert seen == [record.iteration for record in result.history] and seen
    assert run.directory is None
    start = run.problem.initial_guess()
    assert np.allclose(run.x_initial, start) and np.array_equal(run.x, result.x)
    assert run.peak_actuator_force() < run.peak_actuator_force(run.x_initial)


def test_a_run_without_a_directory_says_how_to_get_one(optimised_in_memory):
    run, _, _ = optimised_in_memory
    with pytest.raises(comorph.ComorphError, match=r"run.save\(directory\)"):
        run.report()


def test_save_writes_a_run_directory_that_loads_back(optimised_in_memory, tmp_path):
    run, result, _ = optimised_in_memory
    saved = run.save(tmp_path / "saved")
    record = json.loads((saved / "result.json").read_text())
    assert record["status"] == "finished" and record["iterations"] == result.history[-1].iteration
    assert len((saved / "history.jsonl").read_text().splitlines()) == len(result.history)
    again = comorph.Run.load(saved)
    assert np.array_equal(again.x, run.x) and np.array_equal(again.x_initial, run.x_initial)
    assert again.design == run.design


def test_a_loaded_run_continues_into_a_new_directory_only(optimised_in_memory, tmp_path):
    run, _, _ = optimised_in_memory
    saved = run.save(tmp_path / "first")
    again = comorph.Run.load(saved)
    with pytest.raises(comorph.ComorphError, match="give another directory"):
        again.optimize(comorph.OptimizeOptions(iterations=1))
    again.optimize(comorph.OptimizeOptions(iterations=1), directory=tmp_path / "second")
    assert json.loads((tmp_path / "second" / "result.json").read_text())["from_run"] == str(saved.resolve())


def test_edit_request_for_an_unknown_parameter_names_the_choices(optimised_in_memory):
    run, _, _ = optimised_in_memory
    with pytest.raises(comorph.ComorphError, match="unknown design parameter 'nope'; use one of"):
        comorph.EditRequest.for_parameter(run.problem, "nope", 0.001)


def test_a_directory_holding_a_run_is_kept_unless_overwrite(optimised_in_memory, tmp_path):
    run, result, _ = optimised_in_memory
    saved = run.save(tmp_path / "run")
    (saved / "report.html").write_text("an earlier report")
    with pytest.raises(comorph.ComorphError, match=r"^directory: .* already holds a run; give overwrite=True to replace it, Run.load\(.*\).resume\(\) to continue it"):
        run.optimize(comorph.OptimizeOptions(iterations=1), directory=saved)
    assert (saved / "report.html").exists() and len((saved / "history.jsonl").read_text().splitlines()) == len(result.history)
    run.save(saved, overwrite=True)
    assert not (saved / "report.html").exists() and comorph.Run.load(saved).status == "finished"


def test_resume_needs_a_run_directory_that_was_stopped_or_killed():
    run = comorph.Run.from_spec(MANIPULATOR)
    with pytest.raises(comorph.ComorphError, match=r"Run.load\(directory\).resume\(\)"):
        run.resume()
