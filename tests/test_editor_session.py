"""The editor's session, without a browser: length-driven, force-driven and motion-only steps
through the driver's acceptance rules, pins, undo and redo, a failed step that keeps the last
point, d peak / d p against finite differences, the worker thread, and saving a run directory
that the other commands read."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import threading

import numpy as np
import pytest

import comorph
from comorph.editor.sensitivity import peak_sensitivities
from comorph.editor.session import EditKind, EditSession
from comorph.editor.worker import EditWorker
from comorph.errors import ComorphError
from comorph.solve.edit_step import EditRequest, Linearization, solve_edit_step
from comorph.solve.options import OptimizeOptions
from comorph.solve.retraction import retract
from comorph.spec import ParameterSpec
from conftest import MANIPULATOR, QUADRUPED_SERVO

DRIVER = OptimizeOptions()  # the driver's thresholds: E and the worst inequality violation


@pytest.fixture(scope="module")
def start():
    """The manipulator's starting run (the default, continuous-time transcription)."""
    return comorph.Run.from_spec(MANIPULATOR)


def fresh(start) -> EditSession:
    return EditSession(comorph.Run(start.spec, start.problem, start.x))


def assert_valid(session: EditSession, x: np.ndarray) -> None:
    problem = session.problem
    assert problem.constraint_error(x) <= DRIVER.error_threshold
    assert problem.inequality_violation(x) <= DRIVER.inequality_tolerance


def test_a_length_step_changes_that_parameter_by_the_step_and_keeps_every_constraint(start):
    session = fresh(start)
    before = session.design()
    report = session.change_parameter("link1_length", 0.001)
    assert report.accepted and report.message == "full step"
    after = session.design()
    assert after["link1_length"] == pytest.approx(before["link1_length"] + 0.001, abs=1e-12)
    assert any(abs(after[n] - before[n]) > 1e-9 for n in after if n != "link1_length")  # the rest follows
    assert_valid(session, session.x)
    path = session.history()
    assert len(path) == 2 and path[1].kind is EditKind.LENGTH and path[1].record.iteration == 1
    assert path[1].record.request == "link1_length 1 mm longer"


def test_lowering_the_peak_lowers_it_and_motion_only_keeps_the_design(start):
    session = fresh(start)
    peaks = [session.problem.peak_actuator_force(session.x)]
    for _ in range(3):
        assert session.lower_peak(0.01).accepted
        peaks.append(session.problem.peak_actuator_force(session.x))
        assert_valid(session, session.x)
    assert all(b < a for a, b in zip(peaks, peaks[1:]))
    design = session.problem.layout.design(session.x).copy()
    assert session.lower_peak(0.02, motion_only=True).accepted
    assert np.array_equal(session.problem.layout.design(session.x), design)
    assert session.problem.peak_actuator_force(session.x) < peaks[-1]
    assert session.history()[-1].kind is EditKind.MOTION


def test_a_pinned_parameter_stays_in_every_later_step_and_cannot_be_changed(start):
    session = fresh(start)
    session.change_parameter("link2_length", 0.002)
    held = session.design()["link2_length"]
    session.pin("link2_length")
    assert session.change_parameter("link1_length", 0.001).accepted
    assert session.lower_peak(0.01).accepted
    assert session.design()["link2_length"] == held
    with pytest.raises(ComorphError, match="link2_length is pinned; unpin it"):
        session.change_parameter("link2_length", 0.001)
    session.pin("link2_length", False)
    assert session.change_parameter("link2_length", 0.001).accepted
    with pytest.raises(ComorphError, match="unknown design parameter 'link9'"):
        session.pin("link9")


def test_undo_and_redo_walk_the_accepted_points_and_a_new_step_drops_the_redo_stack(start):
    session = fresh(start)
    x0 = session.x
    session.change_parameter("link1_length", 0.001)
    x1 = session.x
    session.change_parameter("link1_length", 0.001)
    x2 = session.x
    assert session.undo() and session.x is x1 and session.can_redo
    assert session.undo() and session.x is x0 and not session.can_undo and not session.undo()
    assert session.redo() and session.x is x1
    session.change_parameter("link3_length", -0.001)
    assert not session.can_redo and not session.redo() and session.x is not x2
    assert [p.x is x for p, x in zip(session.history(), (x0, x1))] == [True, True] and len(session.history()) == 3


def test_a_step_the_limits_refuse_leaves_the_last_accepted_point_and_says_why(start):
    spec = start.spec.model_copy(update={"parameters": start.spec.parameters | {"link1_length": ParameterSpec(value=0.2, lower=0.1, upper=0.2)}})
    session = EditSession(comorph.Run.from_spec(spec))
    x = session.x
    report = session.change_parameter("link1_length", 0.001)
    assert not report.accepted and "allow none of it" in report.message and "link1_length at its upper bound" in report.message
    assert session.x is x and len(session.history()) == 1
    assert session.explanation().last_step.startswith("not taken: link1_length 1 mm longer")
    assert session.change_parameter("link1_length", -0.001).accepted  # the other way is open


def test_bad_requests_are_one_line_errors_naming_the_field(start):
    session = fresh(start)
    with pytest.raises(ComorphError, match="^step: 0.0 is not a change"):
        session.change_parameter("link1_length", 0.0)
    with pytest.raises(ComorphError, match="^rate: 1.5 is not a fraction"):
        session.lower_peak(1.5)
    with pytest.raises(ComorphError, match="^SPEC_OR_RUN: .* is neither a spec file nor a run directory"):
        EditSession.open("no/such/spec.yaml")


def test_the_explanation_names_the_peak_actuator_its_time_and_the_tightest_limit(start):
    session = fresh(start)
    explanation = session.explanation()
    peak = session.problem.peak(session.x)
    assert explanation.peak == peak.force and explanation.actuator == session.problem.robot.actuator_names[peak.actuator]
    assert explanation.time == pytest.approx(session.problem.node_times[peak.frame])
    tightest = session.problem.tightest_inequality(session.x)  # e.g. "actuator4 (joint4) moment arm at frame 6 at its lower bound (margin 0.0203)"
    frame = int(re.search(r"at frame (\d+)", tightest)[1])
    assert explanation.tightest == tightest.replace(f"at frame {frame}", f"at frame {frame} (t = {session.problem.plan.times[frame]:.2f} s)") and "margin" in explanation.tightest
    assert explanation.peak_text == f"{explanation.peak:.1f} N ({explanation.actuator} at t = {explanation.time:.2f} s)"


def finite_difference_sensitivities(problem, x, h=1e-5):
    """d peak / d p_k by central differences: p_k changed by +-h with the parameter-mode step
    (every other parameter pinned), retracted, the peak measured again."""
    lin = Linearization.at(problem, x)
    design = np.asarray(problem.layout.design_index)
    result = {}
    for k, name in enumerate(problem.robot.parameter_names):
        peaks = []
        for sign in (1.0, -1.0):
            delta = np.zeros(len(design))
            delta[k] = sign * h
            step = solve_edit_step(problem, lin, EditRequest(design, delta))
            assert step.fraction == 1.0
            peaks.append(problem.peak_actuator_force(retract(problem, x + step.dx)))
        result[name] = (peaks[0] - peaks[1]) / (2 * h)
    return result


@pytest.mark.parametrize("spec", [MANIPULATOR, QUADRUPED_SERVO], ids=["manipulator", "quadruped_servo"])
def test_peak_sensitivities_match_finite_differences_along_the_manifold(spec):
    run = comorph.Run.from_spec(spec)
    analytic = peak_sensitivities(run.problem, run.x)
    numeric = finite_difference_sensitivities(run.problem, run.x)
    scale = max(abs(v) for v in numeric.values())
    assert scale > 0
    for name in numeric:
        assert analytic[name] == pytest.approx(numeric[name], abs=0.01 * scale), name
    # Not a constant: a different point gives different sensitivities.
    session = EditSession(run)
    session.change_parameter(run.problem.robot.parameter_names[0], 0.005)
    assert session.sensitivities() != analytic


def test_the_worker_runs_steps_off_the_calling_thread_one_at_a_time_and_survives_errors(start):
    session = fresh(start)
    threads, finished = set(), []
    original = session.change_parameter

    def change(name, delta):
        threads.add(threading.current_thread().name)
        return original(name, delta)

    worker = EditWorker(session, finished.append)
    try:
        worker.submit("step", lambda: change("link1_length", 0.001))
        worker.submit("step", lambda: 1 / 0)  # a bug in an action: said, not fatal
        worker.submit("step", lambda: session.change_parameter("link1_length", 0.0))  # bad input: its one line
        worker.submit("undo", session.undo)
        worker.submit("redo", session.redo)
        assert worker.wait_idle(120)
        assert threads == {"comorph-edit-worker"} != {threading.current_thread().name}
        assert [d.accepted for d in finished] == [True, False, False, True, True]
        assert finished[1].message.startswith("internal error (ZeroDivisionError") and "last accepted point is kept" in finished[1].message
        assert finished[2].message.startswith("step: 0.0 is not a change")
        assert len(session.history()) == 2
        # Play lowers the peak step after step until paused.
        peak = session.problem.peak_actuator_force(session.x)
        played = threading.Event()
        worker.on_done = lambda done: played.set() if len(session.history()) >= 4 else None
        worker.play(0.01, False)
        assert played.wait(120)
        worker.pause()
        assert worker.wait_idle(60) and not worker.playing
        assert session.problem.peak_actuator_force(session.x) < peak
    finally:
        worker.stop()


def test_a_run_directory_opens_at_its_final_point(start, tmp_path):
    session = fresh(start)
    session.change_parameter("link1_length", 0.003)
    saved = session.save(tmp_path / "edited", verify=False, report=False)
    again = EditSession.open(saved)
    assert np.allclose(again.x, session.x, atol=0, rtol=0) and np.array_equal(again.start, again.x)
    assert again.design()["link1_length"] == pytest.approx(0.203, abs=1e-12)


@pytest.mark.slow
def test_saving_writes_a_run_directory_that_show_verify_and_view_read(start, tmp_path):
    session = fresh(start)
    session.change_parameter("link1_length", 0.001)
    session.lower_peak(0.01)
    session.lower_peak(0.01)
    session.undo()  # the saved history is the path to the current point
    directory = session.save(tmp_path / "edit")
    for name in ("result.json", "history.jsonl", "design.yaml", "spec.yaml", "verification.json", "report.html"):
        assert (directory / name).is_file(), name
    result = json.loads((directory / "result.json").read_text())
    assert result["status"] == "finished" and result["iterations"] == 2 and result["stop_reason"] == "saved from the interactive editor (comorph edit)"
    assert np.array_equal(np.array(result["x_final"]), session.x) and np.array_equal(np.array(result["x_initial"]), session.start)
    assert len((directory / "history.jsonl").read_text().splitlines()) == 2
    run = comorph.Run.load(directory)
    assert run.design == session.design()
    shown = subprocess.run([sys.executable, "-m", "comorph", "show", str(directory)], capture_output=True, text=True, timeout=120, check=False)
    assert shown.returncode == 0 and "link1_length" in shown.stdout and "201.0" in shown.stdout, shown.stderr
    verified = subprocess.run([sys.executable, "-m", "comorph", "verify", str(directory)], capture_output=True, text=True, timeout=300, check=False)
    assert verified.returncode in (0, 1) and "final" in verified.stdout, verified.stderr  # 1: a point does not hold, still a verdict
    from comorph.view.scene import run_scenes

    (scene,) = run_scenes(directory).values()  # what `comorph view` draws
    assert [m.label for m in scene.motions] == ["initial", "optimised"]
