"""Objectives beyond the peak (problem/objectives.py, solve/objective_step.py): each measure against
a computation of its own (dense sampling of the motion curve, actuator coordinates differentiated
along it, Pinocchio's mass of the exported URDF), each gradient against central differences over
all of x, runs that lower each objective with every accepted point re-checked from the spec, bounds
that hold at every accepted point, the record, and one-line errors for bad objective input."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest
import yaml

import comorph
from comorph import ObjectiveKind, ObjectiveOptions, OptimizeOptions, SpecError
from comorph.export.urdf_export import urdf_text
from comorph.problem.objectives import TERMS
from comorph.solve.objective_step import objective_value, resolved_objective
from conftest import FOURBAR_ARM, MANIPULATOR, MIXED_ARM, QUADRUPED_SERVO, in_transcription, problem_in
from pinocchio_reference import assert_physical
from test_multitask import two_task_data

DENSE_SAMPLES = 4001


def actuator_coordinates(robot, q: np.ndarray, design: np.ndarray) -> np.ndarray:
    """(T, na) each actuator's own coordinate at joint positions q (T, nq): a linear actuator's
    length, a four-bar's servo angle, a rotary servo's joint angle (not through moment arms)."""
    out = np.zeros((len(q), robot.na))
    for i, qi in enumerate(q):
        lengths = robot.actuator_lengths(qi, design).full().ravel() if robot.linear_actuator_indices else []
        servos = robot.servo_angles(qi, design).full().ravel() if robot.fourbar_indices else []
        for k, actuator in enumerate(robot.actuators):
            if actuator.kind == "linear":
                out[i, k] = lengths[robot.linear_actuator_indices.index(k)]
            elif actuator.kind == "fourbar":
                out[i, k] = servos[robot.fourbar_indices.index(k)]
            else:
                out[i, k] = qi[actuator.joint_index]
    return out


def actuator_speeds(robot, q: np.ndarray, qd: np.ndarray, design: np.ndarray, step: float = 1e-6) -> np.ndarray:
    """(T, na) d(coordinate)/dt = its directional derivative along qd, by central differences."""
    return (actuator_coordinates(robot, q + step * qd, design) - actuator_coordinates(robot, q - step * qd, design)) / (2.0 * step)


def dense_measures(problem, x: np.ndarray) -> tuple[float, float]:
    """(rms, positive work) from the motion curve and `forces_at` sampled densely (trapezoid)."""
    t = np.linspace(problem.node_times[0], problem.node_times[-1], DENSE_SAMPLES)
    q, qd, _ = problem.motion_curve(x).evaluate(t)
    forces, _ = problem.forces_at(x, t)
    design = problem.layout.design(x)
    rms = np.sqrt(np.trapezoid((forces**2).sum(axis=1), t) / (t[-1] - t[0]) / problem.robot.na)
    work = np.trapezoid(np.maximum(forces * actuator_speeds(problem.robot, q, qd, design), 0.0).sum(axis=1), t)
    return float(rms), float(work)


def node_work(problem, x: np.ndarray) -> float:
    """The positive work by the trapezoidal rule over the force nodes, the speeds differentiated
    from the actuators' coordinates along the nodes' qd (the curve's, or the frames' differences)."""
    q, qd, _ = problem.stencil.motion(x)
    power = problem.layout.tau(x) * actuator_speeds(problem.robot, q, qd, problem.layout.design(x))
    return float(np.trapezoid(np.maximum(power, 0.0).sum(axis=1), problem.node_times))


@pytest.fixture(scope="module")
def manipulator_run():
    """The bundled manipulator (Hermite, restored onto every constraint) and its start."""
    run = comorph.Run.from_spec(MANIPULATOR)
    return run.problem, run.x.copy()


# ---- values ---------------------------------------------------------------------------------


@pytest.mark.parametrize("spec_path, collocation, work_tolerance", [(MANIPULATOR, 3, 2e-3), (MANIPULATOR, 20, 1e-4), (FOURBAR_ARM, 3, 2e-3), (MIXED_ARM, 3, 2e-3)], ids=["manipulator-3", "manipulator-20", "fourbar-3", "mixed-3"])
def test_rms_and_work_match_dense_sampling_of_the_curve_hermite(spec_path, collocation, work_tolerance):
    problem = problem_in(spec_path, "hermite", collocation=collocation)
    x = problem.initial_guess()
    values = problem.objective_values(x)
    rms, work = dense_measures(problem, x)
    assert values["rms"] == pytest.approx(rms, rel=1e-6)  # exact for the linear force profile, up to the sampling
    assert values["work"] == pytest.approx(work, rel=work_tolerance)  # the trapezoid over the nodes converges to it
    assert values["work"] == pytest.approx(node_work(problem, x), rel=1e-8)
    assert values["peak"] == problem.peak_actuator_force(x)


@pytest.fixture(scope="module")
def walking_hermite():
    """The servo quadruped's walk in continuous time (floating base, contacts, 4 s as the README's)."""
    return problem_in(QUADRUPED_SERVO, "hermite", duration=4.0)


def test_the_floating_base_walk_in_continuous_time_matches_dense_sampling(walking_hermite):
    problem = walking_hermite
    x = problem.initial_guess()
    values = problem.objective_values(x)
    rms, work = dense_measures(problem, x)
    assert values["rms"] == pytest.approx(rms, rel=1e-6)
    assert values["work"] == pytest.approx(node_work(problem, x), rel=1e-8)
    # 14 servos' powers cross zero between the nodes (83 ms apart): the trapezoid is 2.8 % off here.
    assert values["work"] == pytest.approx(work, rel=5e-2)


@pytest.mark.parametrize("spec_path", [MANIPULATOR, FOURBAR_ARM, QUADRUPED_SERVO], ids=["manipulator", "fourbar", "quadruped_servo"])
def test_rms_and_work_in_the_frame_transcription(spec_path):
    """At the frames: the rms exactly the curve's forces (linear between frames); the work from the
    frames' finite-difference speeds (so not the cubic spline's, which the dense check samples)."""
    problem = problem_in(spec_path, "frames")
    x = problem.initial_guess()
    values = problem.objective_values(x)
    assert values["rms"] == pytest.approx(dense_measures(problem, x)[0], rel=1e-6)
    assert values["work"] == pytest.approx(node_work(problem, x), rel=1e-8)
    assert values["work"] > 0.0


@pytest.mark.parametrize("spec_path", [MANIPULATOR, FOURBAR_ARM, QUADRUPED_SERVO], ids=["manipulator", "fourbar", "quadruped_servo"])
def test_mass_is_pinocchios_mass_of_the_exported_urdf_at_another_design(spec_path):
    problem = comorph.problem_from_spec(spec_path)
    robot = problem.robot
    x = problem.initial_guess()
    rng = np.random.default_rng(3)
    design = robot.design_values + 0.3 * (robot.design_upper - robot.design_values) * rng.uniform(0.0, 1.0, robot.np)
    x[problem.layout.design_index] = design
    text = urdf_text(robot, design)
    model = pin.buildModelFromXML(text, pin.JointModelFreeFlyer()) if robot.floating else pin.buildModelFromXML(text)
    fixed_base_mass = model.inertias[0].mass if not robot.floating else 0.0  # a fixed base does not move: not the robot's
    assert problem.objective_values(x)["mass"] == pytest.approx(sum(i.mass for i in model.inertias) - fixed_base_mass, rel=1e-12)


def test_a_mixed_arm_counts_newtons_and_newton_metres_alike():
    """rms in each actuator's own SI unit: the mean of every actuator's mean square force or torque."""
    problem = problem_in(MIXED_ARM, "hermite")
    x = problem.initial_guess()
    assert {a.unit for a in problem.robot.actuators} == {"N", "N m"}
    t = np.linspace(problem.node_times[0], problem.node_times[-1], DENSE_SAMPLES)
    forces, _ = problem.forces_at(x, t)
    per_actuator = np.trapezoid(forces**2, t, axis=0) / (t[-1] - t[0])
    assert problem.objective_values(x)["rms"] == pytest.approx(np.sqrt(per_actuator.mean()), rel=1e-6)


def test_multi_task_objectives_combine_the_tasks():
    """The largest peak, the summed work, the rms of both motions together, the robot's mass."""
    data = two_task_data()
    problem = comorph.problem_from_spec(comorph.parse_spec(data))
    x = problem.initial_guess()
    values = problem.objective_values(x)
    singles = {}
    for name in data["tasks"]:
        single = dict(data, task=data["tasks"][name])
        single.pop("tasks")
        task_problem = comorph.problem_from_spec(comorph.parse_spec(single))
        layout = problem.tasks[name].layout
        singles[name] = (task_problem, np.concatenate([layout.design(x), x[layout.motion_index]]))
    each = {name: p.objective_values(xs) for name, (p, xs) in singles.items()}
    durations = {name: p.node_times[-1] - p.node_times[0] for name, (p, _) in singles.items()}
    assert values["peak"] == pytest.approx(max(v["peak"] for v in each.values()), rel=1e-12)
    assert values["work"] == pytest.approx(sum(v["work"] for v in each.values()), rel=1e-10)
    pooled = sum(v["rms"] ** 2 * durations[name] for name, v in each.items()) / sum(durations.values())
    assert values["rms"] == pytest.approx(np.sqrt(pooled), rel=1e-10)
    assert values["mass"] == pytest.approx(each["reach"]["mass"], rel=1e-12)


# ---- gradients ------------------------------------------------------------------------------


def generic_point(problem, seed: int) -> np.ndarray:
    """A point off the manifold, near the spec's design, with every force and speed perturbed (so
    the largest force is unique and no power is zero: the measures are smooth there)."""
    rng = np.random.default_rng(seed)
    layout, robot = problem.layout, problem.robot
    x = problem.initial_guess()
    x[layout.design_index] += (robot.design_upper - robot.design_lower) * rng.uniform(-0.02, 0.02, size=robot.np)
    x[layout.q_index] += rng.normal(scale=0.02, size=layout.q_index.shape)
    if layout.derivative_knots:
        x[layout.v_index] += rng.normal(scale=0.05, size=layout.v_index.shape)
        x[layout.a_index] += rng.normal(scale=0.05, size=layout.a_index.shape)
    x[layout.tau_index] *= 1.0 + rng.normal(scale=0.05, size=layout.tau_index.shape)
    return x


GRADIENT_CASES = [(MANIPULATOR, "hermite"), (MANIPULATOR, "frames"), (FOURBAR_ARM, "hermite"), (FOURBAR_ARM, "frames"), (QUADRUPED_SERVO, "frames")]


@pytest.mark.parametrize("spec_path, transcription", GRADIENT_CASES, ids=[f"{s.parent.name}-{t}" for s, t in GRADIENT_CASES])
def test_every_gradient_matches_central_differences_over_all_variables(spec_path, transcription):
    assert_gradients_match_differences(problem_in(spec_path, transcription))


@pytest.mark.slow
def test_every_gradient_of_the_continuous_time_walk_matches_central_differences(walking_hermite):
    assert_gradients_match_differences(walking_hermite)  # 1927 variables


def assert_gradients_match_differences(problem):
    x = generic_point(problem, seed=11)
    measures = problem.measures
    step = 1e-6
    for term in TERMS:
        measure = measures.gradient(x, term)
        assert measure.value == pytest.approx(measures.value(x, term), rel=1e-12)
        differences = np.zeros(len(x))
        for k in range(len(x)):
            plus, minus = x.copy(), x.copy()
            plus[k] += step
            minus[k] -= step
            differences[k] = (measures.value(plus, term) - measures.value(minus, term)) / (2.0 * step)
        scale = np.abs(differences).max()
        assert scale > 0.0, term
        np.testing.assert_allclose(measure.gradient, differences, rtol=1e-5, atol=1e-6 * scale, err_msg=term)
        if term == "mass":
            assert np.any(measure.gradient[problem.layout.design_index] != 0.0)  # the design columns
            assert np.all(measure.gradient[problem.layout.motion_index] == 0.0)


# ---- runs -----------------------------------------------------------------------------------


def run_objective(problem, x0, objective: ObjectiveOptions, iterations: int = 25):
    """A run of `iterations` from x0 lowering `objective`: (its objective with a weighted sum's
    normalizers, the result, every accepted (record, x))."""
    objective = resolved_objective(problem, x0, objective)
    accepted = []
    result = comorph.optimize(problem, x0, OptimizeOptions(iterations=iterations, objective=objective), on_iteration=lambda record, x: accepted.append((record, x.copy())))
    assert len(accepted) == len(result.history) > 0
    return objective, result, accepted


def assert_lowered_and_valid(problem, x0, objective, accepted) -> float:
    """The objective falls at every accepted point; each re-checked from the spec (limits, targets,
    the dynamics at every node, by Pinocchio's twin) and against the bounds, exactly. Returns the
    objective's last value."""
    value = objective_value(problem, x0, objective)
    for record, x in accepted:
        assert_physical(problem, x, problem.robot.spec)
        now = objective_value(problem, x, objective)
        assert now < value, record.iteration
        value = now
        recomputed = problem.objective_values(x)
        assert record.objectives == pytest.approx(recomputed, rel=1e-12)
        for term, bound in objective.bounds.items():
            assert recomputed[term] <= bound, (record.iteration, term, recomputed[term], bound)
    return value


RUNS = {
    "rms": ObjectiveOptions(ObjectiveKind.RMS),
    "work": ObjectiveOptions(ObjectiveKind.WORK),
    "mass": ObjectiveOptions(ObjectiveKind.MASS),
    "weighted": ObjectiveOptions(ObjectiveKind.WEIGHTED, weights={"peak": 1.0, "mass": 10.0}),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", RUNS)
def test_a_run_lowers_its_objective_and_every_accepted_point_holds(manipulator_run, name):
    problem, x0 = manipulator_run
    objective, result, accepted = run_objective(problem, x0, RUNS[name])
    start = objective_value(problem, x0, objective)
    final = assert_lowered_and_valid(problem, x0, objective, accepted)
    assert final < 0.98 * start, (name, start, final)
    if name == "weighted":
        assert objective.normalizers == pytest.approx({"peak": problem.peak_actuator_force(x0), "mass": problem.objective_values(x0)["mass"]})


def test_an_epsilon_constraint_holds_at_every_accepted_point(manipulator_run):
    """Lower the rms while the mass and the peak stay at most what they are at the start: both
    bounds are pressed (the rms alone would trade mass and peak), and hold exactly at every point."""
    problem, x0 = manipulator_run
    start = problem.objective_values(x0)
    objective = ObjectiveOptions(ObjectiveKind.RMS, bounds={"mass": start["mass"], "peak": start["peak"]})
    objective, result, accepted = run_objective(problem, x0, objective, iterations=15)
    final = assert_lowered_and_valid(problem, x0, objective, accepted)
    assert final < 0.97 * start["rms"]


@pytest.mark.slow
def test_mass_lowered_under_an_rms_bound_keeps_going_along_the_bound(manipulator_run):
    """The rms may not rise past its start: the mass falls, the rms bound becomes active (the step
    keeps the rms 0.1 % inside it) and the mass goes on falling along it."""
    problem, x0 = manipulator_run
    start = problem.objective_values(x0)
    objective = ObjectiveOptions(ObjectiveKind.MASS, bounds={"rms": start["rms"]})
    objective, result, accepted = run_objective(problem, x0, objective, iterations=40)
    assert_lowered_and_valid(problem, x0, objective, accepted)
    rms = [record.objectives["rms"] for record, _ in accepted]
    active = [k for k, value in enumerate(rms) if value > (1.0 - 2e-3) * start["rms"]]
    assert active and active[0] < len(rms) - 1, rms  # active before the end, and the mass fell after that
    assert accepted[-1][0].objectives["mass"] < accepted[active[0]][0].objectives["mass"]


def test_motion_mode_lowers_the_rms_with_the_design_pinned(manipulator_run):
    problem, x0 = manipulator_run
    result = comorph.optimize(problem, x0, OptimizeOptions(mode=comorph.EditMode.MOTION, iterations=5, objective=ObjectiveOptions(ObjectiveKind.RMS)))
    assert len(result.history) == 5
    assert np.array_equal(problem.layout.design(result.x), problem.layout.design(x0))
    assert problem.objective_values(result.x)["rms"] < problem.objective_values(x0)["rms"]


def test_the_floating_base_quadruped_lowers_its_work():
    problem = comorph.problem_from_spec(QUADRUPED_SERVO)  # frames, contacts, a cyclic walk
    x0 = problem.initial_guess()
    objective, result, accepted = run_objective(problem, x0, ObjectiveOptions(ObjectiveKind.WORK), iterations=3)
    assert_lowered_and_valid(problem, x0, objective, accepted)


@pytest.mark.parametrize("spec_path, transcription, kind", [(FOURBAR_ARM, "hermite", ObjectiveKind.WORK), (FOURBAR_ARM, "frames", ObjectiveKind.RMS), (MIXED_ARM, "hermite", ObjectiveKind.RMS), (MIXED_ARM, "frames", ObjectiveKind.WORK)], ids=["fourbar-hermite-work", "fourbar-frames-rms", "mixed-hermite-rms", "mixed-frames-work"])
def test_four_bar_and_mixed_actuators_lower_rms_and_work_in_both_transcriptions(spec_path, transcription, kind):
    run = comorph.Run.from_spec(in_transcription(spec_path, transcription))
    objective, result, accepted = run_objective(run.problem, run.x, ObjectiveOptions(kind), iterations=4)
    assert_lowered_and_valid(run.problem, run.x, objective, accepted)


def test_a_multi_task_run_lowers_the_rms_of_all_its_tasks():
    problem = comorph.problem_from_spec(comorph.parse_spec(two_task_data()))
    x0 = problem.initial_guess()
    objective, result, accepted = run_objective(problem, x0, ObjectiveOptions(ObjectiveKind.RMS, bounds={"work": 2.0 * problem.objective_values(x0)["work"]}), iterations=3)
    value = problem.objective_values(x0)["rms"]
    for record, x in accepted:
        assert problem.constraint_error(x) <= 1e-6 and problem.inequality_violation(x) <= 1e-9
        assert record.objectives["rms"] < value and record.objectives["work"] <= objective.bounds["work"]
        value = record.objectives["rms"]


def test_the_peak_lowered_under_a_work_bound(manipulator_run):
    """The peak through its epigraph (not minimax) when a bound is given: it falls, the work stays below."""
    problem, x0 = manipulator_run
    bound = 1.05 * problem.objective_values(x0)["work"]
    objective, result, accepted = run_objective(problem, x0, ObjectiveOptions(ObjectiveKind.PEAK, bounds={"work": bound}), iterations=6)
    assert_lowered_and_valid(problem, x0, objective, accepted)
    assert "the positive work at most" in accepted[-1][0].request


def test_objectives_that_cannot_be_lowered_so_are_refused(manipulator_run):
    problem, x0 = manipulator_run
    data = yaml.safe_load(MANIPULATOR.read_text())
    data["objective"] = {"kind": "rms"}
    run = comorph.Run(comorph.parse_spec(data), problem, x0)
    with pytest.raises(comorph.ComorphError, match="--solver ipopt minimises the peak force alone"):
        run.optimize_nlp()
    with pytest.raises(comorph.ComorphError, match="--strategy paper"):
        comorph.optimize(problem, x0, OptimizeOptions(iterations=1, strategy=comorph.ForceStrategy.PAPER, objective=ObjectiveOptions(ObjectiveKind.RMS)))
    with pytest.raises(comorph.ComorphError, match="--mode motion"):
        comorph.optimize(problem, x0, OptimizeOptions(mode=comorph.EditMode.MOTION, iterations=1, objective=ObjectiveOptions(ObjectiveKind.MASS)))
    with pytest.raises(comorph.ComorphError, match=r"^objective\.bounds\.mass: at the start"):
        comorph.optimize(problem, x0, OptimizeOptions(iterations=1, objective=ObjectiveOptions(ObjectiveKind.RMS, bounds={"mass": 1.0})))


# ---- the record ------------------------------------------------------------------------------


@pytest.mark.slow
def test_result_json_reports_every_objective_whatever_the_objective(tmp_path):
    data = yaml.safe_load(MANIPULATOR.read_text())
    data["objective"] = {"kind": "weighted", "weights": {"rms": 1.0, "work": 0.5}, "bounds": {"mass": 7.0}}
    run = comorph.Run.from_spec(comorph.parse_spec(data, directory=MANIPULATOR.parent))
    run.optimize(OptimizeOptions(iterations=3), directory=tmp_path / "run")
    result = json.loads((tmp_path / "run" / "result.json").read_text())
    assert result["objective"]["kind"] == "weighted" and result["objective"]["weights"] == {"rms": 1.0, "work": 0.5} and result["objective"]["bounds"] == {"mass": 7.0}
    for point in ("initial", "final"):
        assert set(result["objectives"][point]) == set(TERMS)
        assert result["objectives"][point] == pytest.approx(run.objectives()[point], rel=1e-12)
        assert result[point]["objectives"] == result["objectives"][point]
    history = [json.loads(line) for line in (tmp_path / "run" / "history.jsonl").read_text().splitlines()]
    assert [set(row["objectives"]) for row in history] == [set(TERMS)] * 3
    # The options round-trip, normalizers included: a resumed run divides by the same values.
    again = comorph.Run.load(tmp_path / "run")
    assert again.options.objective == run.options.objective and set(again.options.objective.normalizers) == {"rms", "work"}
    assert hash(again.options) == hash(run.options)
    # comorph show's rows (the report's comparison too)
    shown = subprocess.run([sys.executable, "-m", "comorph", "show", str(tmp_path / "run")], capture_output=True, text=True)
    assert shown.returncode == 0, shown.stderr
    assert "rms actuator force (N)" in shown.stdout and "positive work (J)" in shown.stdout and "weighted sum within bounds" in shown.stdout
    report = run.report().read_text()  # the report's comparison has the same rows
    assert "rms actuator force (N)" in report and "positive work (J)" in report


def test_cli_objective_overrides_the_spec_and_names_it(tmp_path):
    out = subprocess.run([sys.executable, "-m", "comorph", "optimize", str(MANIPULATOR), "--objective", "work", "--iterations", "2", "--no-verify", "--no-report", "--out", str(tmp_path / "run")], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "lowering the positive work" in out.stdout and "objectives: peak" in out.stdout
    result = json.loads((tmp_path / "run" / "result.json").read_text())
    assert result["objective"]["kind"] == "work" and result["options"]["objective"]["kind"] == "work"
    assert result["objectives"]["final"]["work"] < result["objectives"]["initial"]["work"]


# ---- bad input --------------------------------------------------------------------------------

BAD_OBJECTIVES = {
    "unknown kind": ({"kind": "energy"}, "objective.kind"),
    "weights without weighted": ({"kind": "rms", "weights": {"mass": 1.0}}, "objective.weights: are for kind: weighted only"),
    "weighted without weights": ({"kind": "weighted"}, "objective.weights: kind weighted needs"),
    "unknown weight": ({"kind": "weighted", "weights": {"speed": 1.0}}, "objective.weights.speed: is not an objective"),
    "negative weight": ({"kind": "weighted", "weights": {"mass": -1.0}}, "objective.weights.mass: must not be negative"),
    "negative bound": ({"kind": "rms", "bounds": {"mass": -3.0}}, "objective.bounds.mass: must be positive"),
    "bound on the objective": ({"kind": "rms", "bounds": {"rms": 3.0}}, "objective.bounds.rms: bounds the objective being lowered"),
    "unknown bound": ({"bounds": {"volume": 3.0}}, "objective.bounds.volume: is not an objective"),
}


@pytest.mark.parametrize("name", BAD_OBJECTIVES)
def test_bad_objective_input_is_a_one_line_error_naming_the_field(name):
    objective, start = BAD_OBJECTIVES[name]
    data = yaml.safe_load(MANIPULATOR.read_text())
    data["objective"] = objective
    with pytest.raises(SpecError) as error:
        comorph.parse_spec(data)
    message = str(error.value)
    assert message.startswith(start) and "\n" not in message, message


def test_cli_bad_objective_is_one_line_without_traceback(tmp_path):
    data = yaml.safe_load(MANIPULATOR.read_text())
    data["objective"] = {"kind": "rms", "bounds": {"mass": -3.0}}
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    for arguments in ([str(path)], [str(MANIPULATOR), "--objective", "weighted"]):
        out = subprocess.run([sys.executable, "-m", "comorph", "optimize", *arguments, "--out", str(tmp_path / "run")], capture_output=True, text=True)
        lines = [line for line in out.stderr.splitlines() if line.strip()]
        assert out.returncode == 2 and "Traceback" not in out.stderr + out.stdout
        assert len(lines) == 1 and lines[0].startswith("error: "), out.stderr
