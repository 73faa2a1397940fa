"""Plots, the design picture and the HTML report of short runs of every bundled example.

The report's numbers are compared with result.json and spec.yaml read directly; the picture's
drawn links with Pinocchio's forward kinematics; the evolution plot with history.jsonl.
"""

import html
import json
import re
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
from matplotlib.image import imread

import comorph
from comorph.examples import bundled_specs
from comorph.record.run_record import RunRecorder
from comorph.view.picture import DrawnPoint, best_projection, picture_figure, robot_geometry
from comorph.view.plots import chain_evolution, critical_actuator_figure, run_chain
from comorph.view.report import FIGURES_FOLDER, REPORT_FILE, write_report, write_run_report
from conftest import MANIPULATOR, SPATIAL_ARM, examples_quick_first, random_design
from pinocchio_reference import pinocchio_model

MOTION_FIGURES = ["critical_actuator", "design_picture", "actuator_profiles"]
HISTORY_FIGURES = ["evolution", "constraint_error"]


def task_views(run: dict) -> list[tuple[str, dict]]:
    """(figure and table prefix, the run seen as one task): one entry, or one per task of a multi-task run."""
    if not run.get("tasks"):
        return [("", run)]
    views = []
    for task in run["tasks"]:
        view = dict(run, times=run["times"][task], initial=run["initial"]["tasks"][task], final=run["final"]["tasks"][task])
        views.append((f"{task}_", view))
    return views


def _run(directory, spec, problem, options, x0, from_run=None):
    recorder = RunRecorder(directory, spec, problem, options, x0, from_run=from_run)
    result = comorph.optimize(problem, x0, options, on_iteration=recorder.record_iteration)
    recorder.finish(result)
    return result


_RUNS: dict[Path, tuple[Path, Path]] = {}


def _make_runs(spec_path, tmp_path_factory):
    """Force-driven, motion-only, and a length edit continuing the force-driven run, with the
    edit's report compared with the motion-only run; made once per spec."""
    if spec_path not in _RUNS:
        _RUNS[spec_path] = _write_runs(spec_path, tmp_path_factory.mktemp(spec_path.parent.name))
    return _RUNS[spec_path]


@pytest.fixture(scope="module", params=examples_quick_first(bundled_specs()))
def runs(request, tmp_path_factory):
    return _make_runs(request.param, tmp_path_factory)


def _write_runs(spec_path, root):
    spec = comorph.load_spec(spec_path)
    start = comorph.Run.from_spec(spec)  # the start a user's run has (restored where it needs it)
    problem, x0 = start.problem, start.x_initial
    force = _run(root / "force", spec, problem, comorph.OptimizeOptions(iterations=8), x0)
    _run(root / "motion", spec, problem, comorph.OptimizeOptions(mode=comorph.EditMode.MOTION, iterations=5), x0)
    length = next(p.name for p in problem.robot.parameters if p.kind == "length")
    edit = comorph.OptimizeOptions(mode=comorph.EditMode.PARAMETER, parameter=length, delta=0.001, iterations=5)
    _run(root / "edit", spec, problem, edit, force.x, from_run=root / "force")
    report = write_report(root / "edit", [root / "motion"])
    return root, report


def _json(path):
    return json.loads(Path(path).read_text())


def _history(path):
    return [json.loads(line) for line in Path(path).read_text().splitlines()]


class _Tables(HTMLParser):
    """Every <table id=...>: its header texts and its body rows (label, [(data-value, text)])."""

    def __init__(self):
        super().__init__()
        self.tables, self._table, self._cell, self._row = {}, None, None, None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "table":
            self._table = self.tables.setdefault(attrs["id"], {"headers": [], "rows": []})
        elif tag == "tr" and self._table is not None:
            self._row = []
        elif tag in ("td", "th") and self._row is not None:
            self._cell = [tag, attrs.get("data-value"), ""]

    def handle_data(self, data):
        if self._cell is not None:
            self._cell[2] += data

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self._row.append(tuple(self._cell))
            self._cell = None
        elif tag == "tr" and self._row is not None:
            if all(c[0] == "th" for c in self._row):
                self._table["headers"] = [c[2] for c in self._row]
            else:
                self._table["rows"].append((self._row[0][2], [(c[1], c[2]) for c in self._row[1:]]))
            self._row = None
        elif tag == "table":
            self._table = None


def _tables(report):
    parser = _Tables()
    parser.feed(report.read_text())
    return parser.tables


def _check_cell(cell, value, number_format, scale=1.0):
    exact, text = cell
    assert float(exact) == value  # the full value, exactly
    assert text == format(value * scale, number_format)  # and its rounded display


def _check_effort(cell, value, unit):
    """A force in N to 0.1 N, a torque in N m to three significant digits (the value kept exactly)."""
    exact, text = cell
    assert float(exact) == value
    if unit == "N":
        assert text == (f"{value:.1f}" if value < 1000 else f"{value:.0f}")
    else:
        digits = text.replace("-", "").replace(".", "").lstrip("0")
        assert len(digits) == 3 and float(text) == pytest.approx(value, rel=5e-3), text


def _units(run_dir):
    spec = yaml.safe_load((Path(run_dir) / "spec.yaml").read_text())
    return {a["name"]: "N" if a["type"] == "linear" else "N m" for a in spec["actuators"]}


def test_report_and_figures_are_written_and_not_blank(runs):
    root, report = runs
    assert report == root / "edit" / REPORT_FILE and report.stat().st_size > 50_000
    motion = MOTION_FIGURES + (["actuator_strokes"] if any(a["type"] == "linear" for a in yaml.safe_load((root / "edit" / "spec.yaml").read_text())["actuators"]) else [])
    names = [prefix + name for prefix, _ in task_views(_json(root / "edit" / "result.json")) for name in motion] + HISTORY_FIGURES
    for name in names:
        png, svg = root / "edit" / FIGURES_FOLDER / f"{name}.png", root / "edit" / FIGURES_FOLDER / f"{name}.svg"
        assert png.stat().st_size > 10_000 and svg.stat().st_size > 10_000, name
        assert svg.read_text().lstrip().startswith("<?xml") and "</svg>" in svg.read_text()
        pixels = imread(png)[..., :3]
        assert pixels.shape[0] > 200 and pixels.shape[1] > 200
        assert pixels.std() > 0.02, f"{name}.png is blank"
        packed = np.round(pixels * 255).astype(np.uint32) @ np.array([1, 256, 65536], dtype=np.uint32)
        assert len(np.unique(packed)) > 20, f"{name}.png has almost no colours"
        assert f'<figure id="{name}"><img' in report.read_text()


def test_report_is_self_contained(runs):
    text = runs[1].read_text()
    assert not re.search(r"(https?|ftp|file)://", text, re.IGNORECASE)
    for reference in re.findall(r'(?:src|href)\s*=\s*"([^"]*)"', text):
        assert reference.startswith("data:") or reference.startswith("#"), reference
    assert "<script" not in text and "<link" not in text and "url(" not in text


def test_comparison_table_equals_result_json(runs):
    root, report = runs
    table = _tables(report)["comparison"]
    force, edit, motion = (_json(root / n / "result.json") for n in ("force", "edit", "motion"))
    points = [force["initial"], force["final"], edit["final"], motion["final"]]
    # A column per run, named by its folder, after the starting point.
    assert table["headers"][1:] == ["initial", "force: design optimised", f"edit: {edit['parameter']} +1 mm/step", "motion: motion optimised"]
    rows = dict(table["rows"])
    for name in force["initial"]["design"]:
        for cell, point in zip(rows[f"{name} (mm)"], points, strict=True):
            _check_cell(cell, point["design"][name], ".1f", 1000.0)
    units = _units(root / "force")
    peak_label = {frozenset({"N"}): "peak actuator force (N)", frozenset({"N m"}): "peak servo torque (N m)"}.get(frozenset(units.values()), "peak actuator force (N) or servo torque (N m)")
    for cell, point in zip(rows[peak_label], points, strict=True):
        _check_effort(cell, point["peak_actuator_force"], units[point["peak_actuator"]])
    for cell, point in zip(rows["constraint error E"], points):
        _check_cell(cell, point["constraint_error"], ".1e")
    for cell, point in zip(rows["total mass (kg)"], points):
        _check_cell(cell, point["total_mass"], ".3f")
    tasks = [f"{p['peak_task']} " if "peak_task" in p else "" for p in points]
    assert [c[1] for c in rows["critical actuator"]] == [f"{p['peak_actuator']} @ {t}frame {p['peak_frame']}" for p, t in zip(points, tasks)]
    for task in points[0].get("peak_per_task", {}):
        for cell, point in zip(rows[f"peak, task {task}"], points):
            _check_effort(cell, point["peak_per_task"][task], next(iter(set(units.values()))))
    assert [c[1] for c in rows["iterations"]] == ["", str(force["iterations"]), str(edit["iterations"]), str(motion["iterations"])]
    assert force["iterations"] == 8 and motion["iterations"] == 5


def test_design_and_peak_tables_equal_result_json_and_spec(runs):
    root, report = runs
    tables = _tables(report)
    before, after = _json(root / "force" / "result.json")["initial"], _json(root / "edit" / "result.json")["final"]
    bounds = yaml.safe_load((root / "edit" / "spec.yaml").read_text())["parameters"]
    rows = dict(tables["design"]["rows"])
    assert list(rows) == list(bounds)
    for name, cells in rows.items():
        expected = [bounds[name]["lower"], bounds[name]["upper"], before["design"][name], after["design"][name], after["design"][name] - before["design"][name]]
        for cell, value in zip(cells, expected, strict=True):
            _check_cell(cell, value, ".1f", 1000.0)
    starts = dict(task_views(_json(root / "force" / "result.json")))
    for prefix, view in task_views(_json(root / "edit" / "result.json")):
        before, after = starts[prefix]["initial"], view["final"]
        peaks = dict(tables["peaks_" + prefix.rstrip("_") if prefix else "peaks"]["rows"])
        units = _units(root / "edit")
        assert list(peaks) == [f"{name} ({units[name]})" for name in before["peak_per_actuator"]]
        for name in before["peak_per_actuator"]:
            for cell, value in zip(peaks[f"{name} ({units[name]})"], [before["peak_per_actuator"][name], after["peak_per_actuator"][name]], strict=True):
                _check_effort(cell, value, units[name])


def _without_nulls(data):
    if isinstance(data, dict):
        return {k: _without_nulls(v) for k, v in data.items() if v is not None}
    return [_without_nulls(v) for v in data] if isinstance(data, list) else data


def test_report_ends_with_the_spec_collapsed_without_nulls_and_absolute_paths(runs):
    root, report = runs
    text = report.read_text()
    match = re.search(r'<details id="spec"><summary>(.*?)</summary><pre>(.*?)</pre></details>', text, re.DOTALL)
    assert match and text.index('<details id="spec">') > text.index('<figure id="constraint_error">')  # at the end
    block = html.unescape(match.group(2))
    assert "null" not in block and str(root) not in block and str(root) not in text
    shown = yaml.safe_load(block)
    assert shown == _without_nulls(yaml.safe_load((root / "edit" / "spec.yaml").read_text()))  # no plan file here: nothing else changes
    # Saved beside the report, the block is the same spec as the run's.
    (root / "edit" / "shown.yaml").write_text(block)
    assert comorph.load_spec(root / "edit" / "shown.yaml").model_dump(exclude={"directory"}) == comorph.load_spec(root / "edit" / "spec.yaml").model_dump(exclude={"directory"})


def test_the_spec_shown_gives_paths_relative_to_the_report(tmp_path):
    from comorph.view.report import readable_spec

    data = {"task": {"plan_file": str(tmp_path / "plans" / "walk.csv"), "gait": None}, "name": "x"}
    assert readable_spec(data, tmp_path / "runs" / "r") == {"task": {"plan_file": "../../plans/walk.csv"}, "name": "x"}


def test_evolution_concatenates_the_from_run_chain(runs):
    root, _ = runs
    chain = run_chain(root / "edit")
    assert [s.directory for s in chain] == [(root / "force").resolve(), (root / "edit").resolve()]
    force_history, edit_history = _history(root / "force" / "history.jsonl"), _history(root / "edit" / "history.jsonl")
    start = _json(root / "force" / "result.json")["initial"]
    evolution = chain_evolution(chain)
    rows = [start] + force_history + edit_history
    assert len(evolution.iterations) == 1 + 8 + len(edit_history)
    assert np.array_equal(evolution.peak_actuator_force, [r["peak_actuator_force"] for r in rows])
    assert np.array_equal(evolution.constraint_error, [r["constraint_error"] for r in rows])
    for name, values in evolution.design.items():
        assert np.array_equal(values, [r["design"][name] for r in rows])
    assert [(first, last, mode) for first, last, _, mode in evolution.stretches] == [(0, 8, "force"), (8, 8 + len(edit_history), "param")]
    # The edit starts where the force-driven run ended.
    assert _json(root / "edit" / "result.json")["initial"]["design"] == _json(root / "force" / "result.json")["final"]["design"]


def test_critical_actuator_profiles_are_the_recorded_forces(runs):
    root, _ = runs
    spec = comorph.load_spec(root / "force" / "spec.yaml")
    motions = dict(task_views(_json(root / "motion" / "result.json")))
    for prefix, force in task_views(_json(root / "force" / "result.json")):
        motion = motions[prefix]
        critical = force["final"]["peak_actuator"]
        figure = critical_actuator_figure([force, motion], spec, critical)
        lines = [line for line in figure.axes[0].get_lines() if line.get_label().startswith(("initial", "design", "motion"))]
        k = force["actuators"].index(critical)
        points = (force["initial"], force["final"], motion["final"])
        assert len(lines) == 3
        for line, point in zip(lines, points):
            # Per frame (frame transcription), or at every node when the run has collocation points
            # between its frames (Hermite): the forces the peak is taken over.
            times, tau = (point["nodes"]["times"], point["nodes"]["tau"]) if "nodes" in point else (force["times"], point["tau"])
            assert np.array_equal(line.get_xdata(), times) and np.array_equal(line.get_ydata(), np.array(tau)[:, k])
            if "nodes" in point:  # the frames are among the nodes, with the per-frame forces
                frames = [int(np.argmin(np.abs(np.array(times) - t))) for t in force["times"]]
                assert np.allclose(np.array(times)[frames], force["times"], rtol=0, atol=1e-12)  # float round-off only
                assert np.array_equal(np.array(tau)[frames], point["tau"])


def test_write_run_report_writes_into_the_run_directory(runs):
    root, _ = runs
    path = write_run_report(root / "motion")
    assert path == root / "motion" / REPORT_FILE and path.stat().st_size > 50_000
    assert (root / "motion" / FIGURES_FOLDER / "evolution.svg").is_file()


@pytest.mark.slow
def test_cli_report_and_its_one_line_errors(tmp_path_factory, tmp_path):
    root, _ = _make_runs(MANIPULATOR, tmp_path_factory)  # the command is the same for every example
    out = tmp_path / "compare.html"
    done = subprocess.run([sys.executable, "-m", "comorph", "report", root / "force", "--compare", root / "motion", "--out", out, "--frame", "0"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert out.stat().st_size > 50_000 and (tmp_path / FIGURES_FOLDER / "design_picture.png").is_file()
    assert [h for h in _tables(out)["comparison"]["headers"]] == ["", "initial", "force: design optimised", "motion: motion optimised"]
    for args in (["report", tmp_path / "nothing"], ["report", root / "force", "--frame", "99"]):
        failed = subprocess.run([sys.executable, "-m", "comorph", *map(str, args)], capture_output=True, text=True)
        assert failed.returncode == 2 and failed.stderr.startswith("error:") and len(failed.stderr.strip().splitlines()) == 1, failed.stderr


# ---- the picture against forward kinematics ---------------------------------------------------


def _link_lengths(spec, design, names):
    values = dict(zip(names, design))
    return [values[link.length] if isinstance(link.length, str) else float(link.length) for link in spec.links]


@pytest.mark.parametrize("spec_path", [MANIPULATOR, SPATIAL_ARM], ids=["manipulator", "spatial_arm"])
def test_picture_draws_the_links_where_pinocchio_puts_them(spec_path):
    spec = comorph.load_spec(spec_path)
    problem = comorph.problem_from_spec(spec)
    robot = problem.robot
    rng = np.random.default_rng(3)
    x0 = problem.initial_guess()
    points = [DrawnPoint("a", problem.layout.q(x0), robot.design_values)]
    q_random = problem.layout.q(x0) + rng.normal(scale=0.3, size=problem.layout.q(x0).shape)
    points.append(DrawnPoint("b", q_random, random_design(robot, rng)))
    frame = 1
    figure = picture_figure(robot, problem.plan.targets, points, frame, problem.plan.times)
    projection = best_projection(robot_geometry(robot, points[0].q[frame], points[0].design), robot.gravity)
    basis = np.stack([projection.right, projection.up, projection.view])
    assert np.allclose(basis @ basis.T, np.eye(3), atol=1e-12)
    for axes, point in zip(figure.axes, points):
        q = point.q[frame]
        model = pinocchio_model(robot, point.design)
        data = model.createData()
        pin.forwardKinematics(model, data, q)
        lengths = _link_lengths(spec, point.design, robot.parameter_names)
        drawn = {line.get_gid(): line.get_xydata() for line in axes.get_lines() if line.get_gid()}
        geometry = robot_geometry(robot, q, point.design)
        for i, (name, link) in enumerate(zip(robot.link_names, spec.links)):
            placement = data.oMi[i + 1]
            ends = np.stack([placement.translation, placement.act(np.array([lengths[i], 0.0, 0.0]))])
            assert np.allclose(drawn[f"link:{name}"], projection(ends), atol=1e-12), name
            # The box is centred on the link's axis, with the link's length, width and height.
            corners = geometry.link_corners[i]
            assert np.allclose(corners.mean(axis=0), ends.mean(axis=0), atol=1e-12)
            local = (corners - placement.translation) @ placement.rotation
            assert np.allclose(np.ptp(local, axis=0), [lengths[i], link.width, link.height], atol=1e-12)
        hands = robot.end_effector_positions(q, point.design).full().reshape(-1, 3)
        assert np.allclose(drawn["end_effectors"], projection(hands), atol=1e-12)
        assert np.allclose(drawn["target:" + robot.end_effector_names[0]], projection(problem.plan.targets[robot.end_effector_names[0]][frame])[None], atol=1e-12)


def test_a_planar_arm_is_drawn_in_its_own_plane():
    """The x-z manipulator is seen with x to the right and z up, so nothing is foreshortened:
    every drawn actuator is as long as the actuator itself."""
    spec = comorph.load_spec(MANIPULATOR)
    problem = comorph.problem_from_spec(spec)
    robot = problem.robot
    q = problem.layout.q(problem.initial_guess())[3]
    geometry = robot_geometry(robot, q, robot.design_values)
    projection = best_projection(geometry, robot.gravity)
    assert np.allclose(projection.right, [1, 0, 0]) and np.allclose(projection.up, [0, 0, 1])
    drawn = np.linalg.norm(projection(geometry.attach_to) - projection(geometry.attach_from), axis=1)
    assert np.allclose(drawn, robot.actuator_lengths(q, robot.design_values).full().ravel(), atol=1e-12)
