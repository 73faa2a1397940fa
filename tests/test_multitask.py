"""Multi-task co-design: one design shared by several plans, each with its own motion."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

import comorph
from comorph import OptimizeOptions, SpecError, load_spec, optimize, parse_spec, problem_from_spec
from comorph.cli import app
from comorph.problem.multitask import MultiTaskProblem
from pinocchio_reference import SpecReference, assert_physical

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
ARM = EXAMPLES / "manipulator_linear" / "spec.yaml"


def _shifted(task: dict, dx: float, dz: float) -> dict:
    task = copy.deepcopy(task)
    task["targets"] = {name: [[x + dx, y, z + dz] for x, y, z in rows] for name, rows in task["targets"].items()}
    return task


def two_task_data() -> dict:
    """The bundled arm asked to trace its path and the same path 2 cm forward and 2 cm lower."""
    data = yaml.safe_load(ARM.read_text())
    task = data.pop("task")
    data["tasks"] = {"reach": task, "reach_low": _shifted(task, 0.02, -0.02)}
    return data


@pytest.fixture(scope="module")
def two_tasks() -> MultiTaskProblem:
    return problem_from_spec(parse_spec(two_task_data()))


@pytest.fixture(scope="module")
def x0(two_tasks) -> np.ndarray:
    return two_tasks.initial_guess()


def _single(name: str):
    data = two_task_data()
    data["task"] = data.pop("tasks")[name]
    return problem_from_spec(parse_spec(data))


def _local(problem: MultiTaskProblem, name: str, x: np.ndarray) -> np.ndarray:
    """The point of one task's own single-task problem: the shared design and that task's motion."""
    layout = problem.tasks[name].layout
    return np.concatenate([layout.design(x), x[layout.motion_index]])


def test_design_block_is_shared_and_motion_blocks_are_disjoint(two_tasks):
    layouts = [t.layout for t in two_tasks.tasks.values()]
    assert all(np.array_equal(l.design_index, np.arange(two_tasks.robot.np)) for l in layouts)
    blocks = [set(l.motion_index.tolist()) for l in layouts]
    assert not blocks[0] & blocks[1]
    assert sorted(blocks[0] | blocks[1]) == list(range(two_tasks.robot.np, two_tasks.layout.size))
    # One row of design bounds, not one per task.
    names = [s.name for s in two_tasks.inequalities.sets]
    assert names.count("design_bounds") == 1


def test_each_task_residuals_see_only_their_own_motion(two_tasks, x0):
    _, jacobian = two_tasks.equalities.calc_diff(x0)
    jacobian = jacobian.tocsr()
    start = 0
    for name, task in two_tasks.tasks.items():
        rows = slice(start, start + task.equalities.rows)
        start += task.equalities.rows
        used = np.unique(jacobian[rows].tocoo().col)
        allowed = set(task.layout.design_index.tolist()) | set(task.layout.motion_index.tolist())
        assert set(used.tolist()) <= allowed, name
        assert set(task.layout.design_index.tolist()) & set(used.tolist())  # the design does enter


def test_design_columns_sum_the_tasks_contributions(two_tasks, x0):
    """d(0.5 |r|^2)/dp of the whole problem is the sum over the tasks (each alone), and the design
    columns agree with central finite differences."""
    rng = np.random.default_rng(3)
    x = x0 + 1e-3 * rng.standard_normal(x0.size)
    r, jacobian = two_tasks.equalities.calc_diff(x)
    design = two_tasks.layout.design_index
    gradient = (jacobian.T @ r)[design]
    total = np.zeros(design.size)
    for name in two_tasks.tasks:
        single = _single(name)
        r_k, j_k = single.equalities.calc_diff(_local(two_tasks, name, x))
        total += (j_k.T @ r_k)[single.layout.design_index]
    np.testing.assert_allclose(gradient, total, rtol=1e-9, atol=1e-9)
    h = 1e-6
    for k in design:
        e = np.zeros(x.size)
        e[k] = h
        column = (two_tasks.equalities.calc(x + e) - two_tasks.equalities.calc(x - e)) / (2 * h)
        np.testing.assert_allclose(jacobian[:, k].toarray().ravel(), column, rtol=1e-5, atol=1e-5 * (1 + np.abs(column).max()))


def test_initial_point_is_each_tasks_own_start(two_tasks, x0):
    for name in two_tasks.tasks:
        single = _single(name)
        np.testing.assert_allclose(_local(two_tasks, name, x0), single.initial_guess(), atol=1e-9)
    assert two_tasks.peak_actuator_force(x0) == pytest.approx(max(two_tasks.peak_per_task(x0).values()))


def test_optimised_design_satisfies_every_task(two_tasks, x0):
    result = optimize(two_tasks, x0, OptimizeOptions(iterations=15))
    assert result.history, result.message
    assert two_tasks.peak_actuator_force(result.x) < two_tasks.peak_actuator_force(x0)
    for name in two_tasks.tasks:
        single = _single(name)
        local = _local(two_tasks, name, result.x)
        assert single.constraint_error(local) <= 1e-6
        assert single.inequality_violation(local) <= 1e-9
        assert_physical(single, local)  # and from the task's own spec, with the Pinocchio twin
    design = two_tasks.design_dict(result.x)
    assert design != two_tasks.design_dict(x0)


def _write_reference_specs(tmp_path: Path) -> Path:
    data = yaml.safe_load(ARM.read_text())
    low = copy.deepcopy(data)
    low["task"] = _shifted(low["task"], 0.02, -0.02)
    (tmp_path / "low.yaml").write_text(yaml.safe_dump(low))
    both = copy.deepcopy(data)
    del both["task"]
    both["name"] = "arm_both"
    both["tasks"] = {"reach": {"spec": str(ARM)}, "reach_low": {"spec": "low.yaml"}}
    path = tmp_path / "both.yaml"
    path.write_text(yaml.safe_dump(both))
    return path


def test_tasks_from_other_spec_files(tmp_path):
    spec = load_spec(_write_reference_specs(tmp_path))
    assert spec.task_names == ["reach", "reach_low"]
    inline = parse_spec(two_task_data())
    assert spec.tasks["reach_low"] == inline.tasks["reach_low"]


@pytest.mark.slow
def test_cli_runs_a_multi_task_spec_and_reports_each_task(tmp_path):
    path = _write_reference_specs(tmp_path)
    out = tmp_path / "run"
    result = CliRunner().invoke(app, ["optimize", str(path), "--iterations", "5", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "per task:" in result.output
    run = json.loads((out / "result.json").read_text())
    assert run["tasks"] == ["reach", "reach_low"]
    for label in ("initial", "final"):
        point = run[label]
        assert set(point["peak_per_task"]) == {"reach", "reach_low"}
        assert point["peak_actuator_force"] == pytest.approx(max(point["peak_per_task"].values()))
        for name, summary in point["tasks"].items():
            assert summary["peak_actuator_force"] == pytest.approx(point["peak_per_task"][name])
            assert len(summary["q"]) == len(run["times"][name])
    html = (out / "report.html").read_text()
    assert 'id="peaks_reach"' in html and 'id="peaks_reach_low"' in html
    # Every run verifies each task's points; the combined point holds only where every task's does.
    verification = json.loads((out / "verification.json").read_text())
    assert set(verification["tasks"]) == {"reach", "reach_low"}
    for label in ("initial", "final"):
        tasks = [verification["tasks"][name]["points"][label] for name in ("reach", "reach_low")]
        assert verification["points"][label]["holds"] == all(p["holds"] for p in tasks)
        assert verification["points"][label]["predicted_peak"] == pytest.approx(run[label]["peak_actuator_force"])
    assert 'id="verification"' in html
    # The optimised design reads back as a multi-task spec and starts a new run from there.
    again = load_spec(out / "design.yaml")
    assert again.task_names == ["reach", "reach_low"]
    cont = CliRunner().invoke(app, ["optimize", "--from-run", str(out), "--iterations", "2", "--out", str(tmp_path / "run2"), "--no-report"])
    assert cont.exit_code == 0, cont.output


def _error(data: dict, directory: Path | None = None) -> str:
    with pytest.raises(SpecError) as info:
        parse_spec(data, directory=directory)
    message = str(info.value)
    assert "\n" not in message
    return message


def test_tasks_of_a_different_robot_are_refused(tmp_path):
    other = yaml.safe_load(ARM.read_text())
    other["links"][1]["name"] = "another_link"
    other["links"][2]["parent"] = "another_link"
    for actuator in other["actuators"]:
        for end in ("attach_from", "attach_to"):
            if actuator[end]["link"] == "link2":
                actuator[end]["link"] = "another_link"
    for ee in other["end_effectors"]:
        if ee["link"] == "link2":
            ee["link"] = "another_link"
    (tmp_path / "other.yaml").write_text(yaml.safe_dump(other))
    data = two_task_data()
    data["tasks"]["reach_low"] = {"spec": "other.yaml"}
    message = _error(data, tmp_path)
    assert "tasks.reach_low.spec" in message and "different robot" in message


def test_multi_task_spec_without_shared_design_is_refused():
    data = two_task_data()
    data["parameters"] = {}
    for link in data["links"]:
        link["length"] = 0.25
    for actuator in data["actuators"]:
        for end in ("attach_from", "attach_to"):
            actuator[end]["offset"] = [0.0 if isinstance(v, str) else v for v in actuator[end]["offset"]]
    message = _error(data)
    assert message.startswith("parameters") and "no design parameter" in message


def test_task_and_tasks_together_or_missing_files_are_refused(tmp_path):
    data = two_task_data()
    data["task"] = data["tasks"]["reach"]
    assert "either task or tasks" in _error(data)
    data = two_task_data()
    data["tasks"]["reach_low"] = {"spec": "missing.yaml"}
    assert "tasks.reach_low.spec" in _error(data, tmp_path)
    data = two_task_data()
    data["tasks"]["reach_low"]["frames"] = 2
    assert "tasks.reach_low.frames" in _error(data)


def test_ipopt_nlp_of_a_multi_task_problem(two_tasks, x0):
    """The NLP's constraints are the problem's, task by task, and IPOPT lowers the shared peak."""
    import casadi as ca

    from comorph.solve.nlp import NLPOptions, solve_peak_force_nlp, symbolic_constraints

    c = symbolic_constraints(two_tasks)
    x = x0 + 1e-3 * np.random.default_rng(5).standard_normal(x0.size)
    residuals = ca.Function("r", [c.x], [c.residuals])(x).full().ravel()
    np.testing.assert_allclose(residuals, two_tasks.equalities.calc(x), atol=1e-9)
    margins = np.sort(ca.Function("g", [c.x], [c.margins])(x).full().ravel())
    assert margins[0] == pytest.approx(two_tasks.inequalities.calc(x).min(), abs=1e-9)
    result = solve_peak_force_nlp(two_tasks, x0, NLPOptions())
    # Each task re-checked from its own spec with the Pinocchio twin of the shared design: the forces
    # balance the dynamics at every frame, no spec limit is crossed, and the reported peak is that
    # of the forces the motions need (one actuator per joint), re-derived from the dynamics.
    needed = []
    for name in two_tasks.tasks:
        single = _single(name)
        local = _local(two_tasks, name, result.x)
        reference = SpecReference(single.robot.spec, single.layout.design(local))
        residual = reference.equation_of_motion_residual(single, local)
        assert np.abs(residual).max() <= 1e-8 * (1 + np.abs(single.layout.tau(local)).max()), (name, np.abs(residual).max())
        assert max(reference.inequality_violations(single, local).values()) <= 1e-9, name
        needed.append(reference.required_peak(single, local))
    assert result.peak_actuator_force == pytest.approx(max(needed), rel=1e-7)
    assert max(needed) < 0.9 * two_tasks.peak_actuator_force(x0)


def test_a_task_that_cannot_be_done_names_its_own_field():
    data = two_task_data()
    data["tasks"]["reach_low"] = _shifted(data["tasks"]["reach_low"], 5.0, 0.0)  # out of reach
    problem = problem_from_spec(parse_spec(data))
    with pytest.raises(comorph.TaskError) as info:
        problem.initial_guess()
    assert str(info.value).startswith("tasks.reach_low.targets: frame 0 is unreachable"), str(info.value)
    data = two_task_data()
    data["tasks"]["reach_low"]["contacts"] = {}
    data["tasks"]["reach_low"]["plan_file"] = "nowhere.yaml"
    with pytest.raises(SpecError) as info:
        problem_from_spec(parse_spec(data))
    assert str(info.value).startswith("tasks.reach_low.plan_file: no such file"), str(info.value)
    assert info.value.field == "tasks.reach_low.plan_file"
