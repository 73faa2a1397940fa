"""Verification: the dense check against a Pinocchio RNEA done here, limits caught between frames,
verification.json's stable keys, `comorph verify`'s exit codes and one-line errors, the dense CSV."""

import csv
import io
import json
import subprocess
import sys

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
import yaml
from typer.testing import CliRunner

import comorph
from comorph.cli import app
from comorph.examples import bundled_spec
from comorph.export.csv_export import motion_csv_text
from comorph.problem.residuals import contact_point_rows
from comorph.record.run_points import task_problems
from comorph.verify import VERIFICATION_FILE, VerifyOptions, dense_dynamics, verify_point, verify_run
from comorph.verify.verification import sample_times, verification_warnings
from conftest import MANIPULATOR, PRISMATIC_ARM, QUADRUPED_SERVO, examples_quick_first, random_design
from pinocchio_reference import floating_state, pinocchio_model

NO_REPLAY = VerifyOptions(replay=False)


def comorph_cli(*args):
    return subprocess.run([sys.executable, "-m", "comorph", *map(str, args)], capture_output=True, text=True)


def rotary_arm():
    """The bundled manipulator with a rotary servo on every joint instead of its linear actuators."""
    data = yaml.safe_load(MANIPULATOR.read_text())
    data["actuators"] = [{"type": "rotary", "name": f"servo{k}", "joint": f"joint{k}"} for k in range(1, 5)]
    data["parameters"] = {name: value for name, value in data["parameters"].items() if name.endswith("_length")}
    return comorph.problem_from_spec(comorph.parse_spec(data))


def at_frames(verdict, problem):
    """Rows of a verdict's dense samples that are the frames."""
    rows = np.searchsorted(verdict.dynamics.times, problem.plan.times)
    assert np.allclose(verdict.dynamics.times[rows], problem.plan.times, rtol=0, atol=1e-12)
    return rows


# ---- the dense dynamics against Pinocchio ---------------------------------------------------


@pytest.mark.parametrize("design", ["spec", "random"])
def test_dense_forces_of_a_rotary_arm_are_pinocchio_rnea_at_the_frames(design):
    """Fixed base, rotary servos: the dense servo torques at the frames are Pinocchio's RNEA (a model
    built here from comorph's robot, not from the URDF the verification reads) on the motion curve."""
    problem = rotary_arm()
    robot = problem.robot
    x = problem.initial_guess()
    if design == "random":
        x[problem.layout.design_index] = random_design(robot, np.random.default_rng(4))
    verdict = verify_point(problem, x, NO_REPLAY)
    rows = at_frames(verdict, problem)
    design_values = problem.layout.design(x)
    model = pinocchio_model(robot, design_values)
    data = model.createData()
    q, qd, qdd = problem.motion_curve(x).evaluate(problem.plan.times)
    for frame, row in enumerate(rows):
        torque = pin.rnea(model, data, q[frame], qd[frame], qdd[frame])
        R = robot.moment_arms(q[frame], design_values).full()
        expected = np.linalg.lstsq(R, torque, rcond=None)[0]
        dense = verdict.dynamics.actuator_force[row]
        assert np.allclose(dense, expected, rtol=1e-6, atol=1e-6 * np.abs(expected).max())
    peak = np.abs(verdict.dynamics.actuator_force).max()
    assert verdict.dense_peak == pytest.approx(peak, rel=1e-15)
    assert verdict.actuation_residual_max < 1e-9 and verdict.balance_error is None


def test_dense_forces_of_the_servo_quadruped_are_pinocchio_rnea_minus_the_contact_forces():
    """Floating base and contacts: Pinocchio's free-flyer RNEA minus J^T f (the feet's frame Jacobians,
    world-aligned) at the frames gives the dense servo torques and the wrench the base lacks."""
    problem = comorph.problem_from_spec(comorph.load_spec(QUADRUPED_SERVO))
    robot, plan = problem.robot, problem.plan
    x = problem.initial_guess()
    design = problem.layout.design(x)
    dynamics = dense_dynamics(problem, x, plan.times)
    model = pinocchio_model(robot, design)
    joint_of = {name: model.getJointId(name) for name in robot.joint_names}
    frames = []
    for foot in plan.contact_names:
        ee = next(e for e in robot.spec.end_effectors if e.name == foot)
        point = ca.Function("p", [robot.p], [robot.local_point(ee.link, ee.anchor, ee.offset)])(design).full().ravel()
        joint = joint_of[robot.joint_names[robot.link_names.index(ee.link)]]
        frames.append(model.addFrame(pin.Frame(foot, joint, 0, pin.SE3(np.eye(3), point), pin.FrameType.OP_FRAME)))
    data = model.createData()
    q, qd, qdd = problem.motion_curve(x).evaluate(plan.times)
    _, forces = problem.forces_at(x, plan.times)
    for n in range(plan.frames):
        q_pin, v_pin, a_pin, to_comorph = floating_state(q[n], qd[n], qdd[n])
        torque = pin.rnea(model, data, q_pin, v_pin, a_pin).copy()
        pin.computeJointJacobians(model, data, q_pin)
        pin.updateFramePlacements(model, data)
        for c, frame in enumerate(frames):
            J = pin.getFrameJacobian(model, data, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
            torque -= J.T @ forces[n, c]
        expected = to_comorph(torque)
        R = robot.moment_arms(q[n], design).full()[robot.n_base :]
        servo = np.linalg.lstsq(R, expected[robot.n_base :], rcond=None)[0]
        assert np.allclose(dynamics.joint_torque[n], expected, rtol=1e-6, atol=1e-9)
        assert np.allclose(dynamics.actuator_force[n], servo, rtol=1e-6, atol=1e-6 * np.abs(servo).max())
        assert dynamics.base_force_residual[n] == pytest.approx(np.linalg.norm(torque[:3]), rel=1e-6, abs=1e-9)
        assert dynamics.base_moment_residual[n] == pytest.approx(np.linalg.norm(torque[3:6]), rel=1e-6, abs=1e-9)


@pytest.mark.parametrize("spec_path", examples_quick_first(comorph.bundled_specs()))
def test_every_bundled_example_verifies_densely_and_pinocchio_agrees_with_comorph(spec_path):
    """On every example's initial point (every task of a multi-task one): Pinocchio's joint torques on
    the exported URDF are comorph's own inverse dynamics minus J^T f on the same curve, to 1e-8."""
    problem = comorph.problem_from_spec(comorph.load_spec(spec_path))
    x = problem.initial_guess()
    for task in task_problems(problem).values():
        robot, design = task.robot, task.layout.design(x)
        verdict = verify_point(task, x, VerifyOptions(rate_hz=50.0, replay=False))
        dynamics = verdict.dynamics
        T = len(dynamics.times)
        expected = robot.inverse_dynamics.map(T)(dynamics.q.T, dynamics.qd.T, dynamics.qdd.T, design).full().T
        if task.plan.contacts:
            rows = contact_point_rows(robot, task.plan)
            jacobian = ca.Function("J", [robot.q, robot.p], [ca.jacobian(robot.end_effector_expression[rows], robot.q)])
            for n in range(T):
                expected[n] -= jacobian(dynamics.q[n], design).full().T @ dynamics.contact_force[n].ravel()
        assert np.allclose(dynamics.joint_torque, expected, rtol=0, atol=1e-8 * max(1.0, np.abs(expected).max()))
        assert np.isfinite(verdict.dense_peak) and json.dumps(verdict.as_dict(), allow_nan=False)


def test_an_arm_with_prismatic_joints_verifies_on_pinocchio_and_replays_in_mujoco():
    """Prismatic joints through the whole check: Pinocchio's RNEA on the exported URDF (prismatic
    joints) is comorph's on the dense curve, their limits are checked in m, and the MuJoCo replay
    (slide joints with motors) follows the motion without falling."""
    problem = comorph.problem_from_spec(comorph.load_spec(PRISMATIC_ARM))
    x = problem.initial_guess()
    verdict = verify_point(problem, x, VerifyOptions(rate_hz=50.0))
    dynamics, robot = verdict.dynamics, problem.robot
    expected = robot.inverse_dynamics.map(len(dynamics.times))(dynamics.q.T, dynamics.qd.T, dynamics.qdd.T, problem.layout.design(x)).full().T
    assert np.allclose(dynamics.joint_torque, expected, rtol=0, atol=1e-8 * np.abs(expected).max())
    assert {(check.name, check.unit) for check in verdict.limits} >= {("joint_limits", "m"), ("joint_limits", "rad"), ("actuator_speed", "m/s")}
    assert verdict.holds and not verdict.replay.fell, verdict.checks


def test_a_folded_mimic_joint_verifies_on_pinocchio_and_replays_in_mujoco(tmp_path):
    """An imported URDF whose right knee mimics the left one (folded): the verification's Pinocchio
    twin sets the mimic from its master and folds its torque back, matching comorph's dynamics, and
    the MuJoCo replay (the mimic held by an equality) tracks the motion without falling."""
    from pathlib import Path

    from comorph.model.urdf_import import imported

    urdf = tmp_path / "mimic.urdf"
    urdf.write_text((Path(__file__).parent / "data" / "legged_tree.urdf").read_text().replace(
        '<joint name="right_knee" type="revolute">', '<joint name="right_knee" type="revolute"><mimic joint="left_knee" multiplier="-1.5" offset="0.3"/>'
    ))
    overlay = {"end_effectors": [{"name": "toe", "link": "left_foot"}], "task": {"frames": 4, "duration": 1.0}}
    (tmp_path / "overlay.yaml").write_text(yaml.safe_dump(overlay))
    robot = comorph.build_robot(imported(urdf, tmp_path / "overlay.yaml").spec)
    poses = [np.full(robot.nq, -0.1 * k) for k in range(4)]  # every joint bending 0.1 rad a frame
    overlay["task"]["targets"] = {"toe": [robot.end_effector_positions(q, robot.design_values).full().ravel().tolist() for q in poses]}
    (tmp_path / "overlay.yaml").write_text(yaml.safe_dump(overlay))
    problem = comorph.problem_from_spec(imported(urdf, tmp_path / "overlay.yaml").spec)
    assert problem.robot.mimic_links
    x = problem.initial_guess()
    verdict = verify_point(problem, x, VerifyOptions(rate_hz=50.0))
    dynamics = verdict.dynamics
    expected = problem.robot.inverse_dynamics.map(len(dynamics.times))(dynamics.q.T, dynamics.qd.T, dynamics.qdd.T, problem.layout.design(x)).full().T
    assert np.allclose(dynamics.joint_torque, expected, rtol=0, atol=1e-8 * max(1.0, np.abs(expected).max()))
    assert verdict.holds and not verdict.replay.fell, (verdict.checks, verdict.replay.fell_reason)


# ---- limits between frames ------------------------------------------------------------------


def test_a_joint_limit_overshot_only_between_frames_is_caught_with_its_name_and_time(manipulator, manipulator_x0):
    """joint2 sits 0.2 mrad inside its 170 degree limit at frames 2 and 3 and climbs steeply to them:
    the spline through the frames bulges past the limit between them."""
    problem, x = manipulator, manipulator_x0.copy()
    robot, plan = problem.robot, problem.plan
    j = robot.coordinate_names.index("joint2")
    upper = robot.joint_upper[j]
    q = problem.layout.q(x).copy()
    q[[2, 3], j] = upper - 2e-4
    q[[1, 4], j] = upper - 1.0
    x[problem.layout.q_index] = q
    assert np.all(q <= robot.joint_upper) and np.all(q >= robot.joint_lower)  # every frame inside its limits
    verdict = verify_point(problem, x, NO_REPLAY)
    check = next(c for c in verdict.limits if c.name == "joint_limits")
    assert check.violated and check.element == "joint2 at its upper bound"
    assert plan.times[2] < check.time < plan.times[3]
    t, curve_q, _, _ = problem.motion_curve(x).sample(1e4)
    assert check.amount == pytest.approx(curve_q[:, j].max() - upper, rel=1e-3)
    assert check.time == pytest.approx(t[np.argmax(curve_q[:, j])], abs=1.5e-3)
    assert verdict.worst_violation is not None and not verdict.holds and not verdict.checks["limits_hold_between_frames"]
    record = {"options": {"peak_tolerance": 0.05}, "points": {"final": verdict.as_dict()}}
    assert any(w.startswith("final: joint_limits exceeded between frames: joint2 at its upper bound by") for w in verification_warnings(record))


def test_a_stance_foot_pushed_into_the_ground_and_a_force_outside_its_cone_are_caught():
    """Lowering the base 5 mm at one frame (joints kept) puts the stance feet 5 mm into the ground
    there; a tangential force of twice mu f_n leaves the friction cone at its frame."""
    problem = comorph.problem_from_spec(comorph.load_spec(QUADRUPED_SERVO))
    plan, layout = problem.plan, problem.layout
    x = problem.initial_guess()
    frame = 6
    x[layout.q_index[frame, 2]] -= 5e-3
    stance = np.flatnonzero(plan.stance()[frame])
    foot = stance[0]
    index = layout.contact_force_index[frame, foot]
    x[index[0]] = 2 * plan.friction_coefficient * x[index[2]]
    verdict = verify_point(problem, x, NO_REPLAY)
    checks = {c.name: c for c in verdict.limits}
    clearance, cone = checks["foot_clearance"], checks["friction_cone"]
    # The spline through the lowered frame rings: 5 mm at the frame, 6.6 mm measured just before it.
    assert clearance.violated and clearance.amount >= 4.9e-3 and abs(clearance.time - plan.times[frame]) < plan.dt
    assert clearance.element in [plan.contact_names[c] for c in stance]
    assert checks["stance_foot_height"].amount >= 4.5e-3
    assert cone.violated and cone.element == plan.contact_names[foot] and cone.time == pytest.approx(plan.times[frame], abs=1e-12)
    normal = x[index[2]]
    assert cone.amount == pytest.approx(np.hypot(x[index[0]], x[index[1]]) - plan.friction_coefficient * normal, rel=1e-9)
    assert verdict.balance_error is not None and verdict.balance_error["force"] > 0


def test_speed_limits_and_torque_speed_lines_are_checked_when_the_model_has_them(manipulator, manipulator_x0, monkeypatch):
    """The model's velocity and actuator limits (robot.joint_velocity_limit, max_speed,
    stall_torque, no_load_speed; inf where none) are read: the spec's hold, set low they fail."""
    robot = manipulator.robot
    before = verify_point(manipulator, manipulator_x0, NO_REPLAY)
    assert 0.0 < before.fastest_joint_ratio < 1.0 and before.checks["joints_within_speed_limits"]
    fastest = before.fastest_joint["speed"]
    limit = np.full(robot.nq, np.inf)
    limit[robot.coordinate_names.index(before.fastest_joint["name"])] = 0.5 * fastest
    monkeypatch.setattr(robot, "joint_velocity_limit", limit, raising=False)
    monkeypatch.setattr(robot, "max_speed", np.full(robot.na, 1e-3), raising=False)
    monkeypatch.setattr(robot, "stall_torque", np.full(robot.na, 800.0), raising=False)
    monkeypatch.setattr(robot, "no_load_speed", np.full(robot.na, 1e-3), raising=False)
    after = verify_point(manipulator, manipulator_x0, NO_REPLAY)
    assert after.fastest_joint_ratio == pytest.approx(2.0, rel=1e-9) and not after.checks["joints_within_speed_limits"]
    checks = {c.name: c for c in after.limits}
    assert checks["joint_speed"].violated and checks["joint_speed"].element.startswith(before.fastest_joint["name"])
    assert checks["actuator_speed"].violated and checks["torque_speed"].violated and not after.holds


def test_samples_are_the_rate_grid_plus_every_node(manipulator, manipulator_x0):
    times = sample_times(manipulator, manipulator_x0, 100.0)
    grid = manipulator.motion_curve(manipulator_x0).sample(100.0)[0]
    assert np.all(np.diff(times) > 0) and np.isin(manipulator.node_times, times).all()
    assert len(times) == len(np.unique(np.concatenate([grid, manipulator.node_times]).round(9)))


def test_bad_options_are_one_line_errors():
    for field, value in (("rate_hz", 0.0), ("rate_hz", float("nan")), ("peak_tolerance", -0.1), ("length_tolerance", 0.0)):
        with pytest.raises(comorph.ComorphError) as info:
            VerifyOptions(**{field: value})
        assert str(info.value).startswith(f"{field}:") and "\n" not in str(info.value)


# ---- a run: verification.json and the command --------------------------------------------


@pytest.fixture(scope="module")
def manipulator_run(tmp_path_factory):
    run = comorph.Run.from_spec(MANIPULATOR)
    run.optimize(comorph.OptimizeOptions(iterations=3), directory=tmp_path_factory.mktemp("runs") / "manipulator")
    return run


STABLE_KEYS = {
    "predicted_peak": float, "dense_peak": float, "replay_peak": float, "replay_peak_p99": float, "replay_fell": bool,
    "tracking_error_max": float, "fastest_joint_ratio": (float, type(None)), "worst_violation": (dict, type(None)), "holds": bool,
}


def test_verification_json_has_the_stable_keys_and_types(manipulator_run):
    record = manipulator_run.verify()
    path = manipulator_run.directory / VERIFICATION_FILE
    text = path.read_text()
    assert json.loads(text, parse_constant=lambda name: pytest.fail(f"{name} in verification.json")) == record
    assert not list(manipulator_run.directory.glob("*.tmp"))  # written through a temporary file
    assert set(record["points"]) == {"initial", "final"} and "tasks" not in record and isinstance(record["holds"], bool)
    for label, point in record["points"].items():
        for key, kind in STABLE_KEYS.items():
            assert isinstance(point[key], kind), (label, key, point[key])
        violation = point["worst_violation"]
        assert violation is None or ({"name", "amount", "time"} <= set(violation) and isinstance(violation["amount"], float))
        assert point["holds"] == all(point["checks"].values())
        x = manipulator_run.x_initial if label == "initial" else manipulator_run.x
        assert point["predicted_peak"] == pytest.approx(manipulator_run.problem.peak_actuator_force(x), rel=1e-15)
        assert point["samples"] == len(sample_times(manipulator_run.problem, x, 1000.0))
        assert {"joint_limits", "actuator_stroke"} <= set(point["limits"])
    assert record["holds"] == all(p["holds"] for p in record["points"].values())
    assert record == verify_run(manipulator_run.directory, VerifyOptions())  # from the directory, the same verdict


def test_verify_command_exits_0_when_every_check_holds_and_1_when_one_does_not(manipulator_run):
    run = manipulator_run.directory
    loose = ["--peak-tolerance", "10", "--replay-tolerance-fixed", "10", "--length-tolerance", "1", "--angle-tolerance", "10", "--relative-tolerance", "10"]
    holds = CliRunner().invoke(app, ["verify", str(run), "--rate", "200", *loose])
    assert holds.exit_code == 0, holds.output
    lines = [line for line in holds.output.splitlines() if line.startswith(("initial:", "final:"))]
    assert len(lines) == 2 and all("predicted peak" in line and "dense" in line and "replay" in line and line.endswith("holds") for line in lines)
    record = json.loads((run / VERIFICATION_FILE).read_text())
    assert record["holds"] and record["options"]["rate_hz"] == 200.0
    strict = CliRunner().invoke(app, ["verify", str(run), "--peak-tolerance", "0", "--replay-tolerance-fixed", "0"])
    assert strict.exit_code == 1, strict.output
    assert "does NOT hold" in strict.output
    assert not json.loads((run / VERIFICATION_FILE).read_text())["holds"]


@pytest.mark.parametrize("args, names", [(["nowhere"], "no result.json"), (["RUN", "--rate", "abc"], "--rate"), (["RUN", "--rate", "-5"], "--rate"), (["RUN", "--angle-tolerance", "inf"], "--angle-tolerance")])
def test_bad_input_to_verify_is_a_one_line_error(manipulator_run, tmp_path, args, names):
    args = [str(tmp_path / a) if a == "nowhere" else str(manipulator_run.directory) if a == "RUN" else a for a in args]
    done = comorph_cli("verify", *args)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.strip().startswith("error:") and names in done.stderr and len(done.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_optimize_verifies_at_the_end_and_the_report_shows_it_first(tmp_path):
    out = tmp_path / "run"
    done = CliRunner().invoke(app, ["optimize", "--iterations", "2", "--out", str(out)])
    assert done.exit_code == 0, done.output
    record = json.loads((out / VERIFICATION_FILE).read_text())
    assert set(record["points"]) == {"initial", "final"}
    assert "initial: predicted peak" in done.output and "final: predicted peak" in done.output
    html = (out / "report.html").read_text()
    assert html.index('id="verification"') < html.index('id="runs"') < html.index('id="comparison"')
    skipped = CliRunner().invoke(app, ["optimize", "--iterations", "1", "--no-verify", "--no-report", "--out", str(tmp_path / "skipped")])
    assert skipped.exit_code == 0, skipped.output
    assert not (tmp_path / "skipped" / VERIFICATION_FILE).exists()


# ---- the dense CSV --------------------------------------------------------------------------


@pytest.mark.parametrize("rate", [250.0, 1000.0, 7.0])
def test_the_dense_csv_has_a_row_per_sample_and_its_q_is_the_motion_curve(manipulator, manipulator_x0, rate):
    problem, x = manipulator, manipulator_x0
    rows = list(csv.DictReader(io.StringIO(motion_csv_text(problem, x, rate))))
    duration = problem.plan.times[-1]
    assert len(rows) == int(np.ceil(duration * rate - 1e-9)) + 1
    t = np.array([float(r["time_s"]) for r in rows])
    assert t[0] == 0.0 and t[-1] == pytest.approx(duration, abs=1e-12) and np.diff(t).max() <= 1 / rate + 1e-12
    q, qd, _ = problem.motion_curve(x).evaluate(t)
    for j, joint in enumerate(problem.robot.coordinate_names):
        assert np.allclose([float(r[f"{joint}_q_rad"]) for r in rows], q[:, j], rtol=0, atol=1e-12)
        assert np.allclose([float(r[f"{joint}_qd_rad_per_s"]) for r in rows], qd[:, j], rtol=0, atol=1e-12)


def test_export_csv_rate_from_the_command_line(manipulator_run, tmp_path):
    done = comorph_cli("export", manipulator_run.directory, "--csv", "--rate", "50", "--out", tmp_path)
    assert done.returncode == 0, done.stderr
    written = sorted(p.name for p in tmp_path.iterdir())
    assert written == ["final_manipulator_linear_motion.csv", "initial_manipulator_linear_motion.csv"]
    assert len((tmp_path / written[0]).read_text().splitlines()) == 1 + 2 * 50 + 1  # header, 2 s at 50 Hz, both ends
    bad = comorph_cli("export", manipulator_run.directory, "--csv", "--rate", "fast")
    assert bad.returncode == 2 and bad.stderr.strip().startswith("error: --rate") and len(bad.stderr.strip().splitlines()) == 1


def test_simulate_writes_its_figures_to_simulation_json(manipulator_run):
    manipulator_run.simulate()
    record = json.loads((manipulator_run.directory / "simulation.json").read_text())
    for label in ("initial", "final"):
        point = record["points"][label]
        assert isinstance(point["fell"], bool) and point["peak_simulated"] >= point["peak_simulated_p99"] > 0
        assert set(point["peak_simulated_force"]) == set(manipulator_run.problem.robot.actuator_names)


@pytest.mark.slow
def test_the_servo_quadruped_run_is_verified_with_its_replay(tmp_path):
    """End to end on a legged run of the bundled (continuous-time) walk: the dense check, the
    replay's figures, the legged replay tolerance; both points hold."""
    run = comorph.Run.from_spec(bundled_spec("quadruped_servo"))
    run.optimize(comorph.OptimizeOptions(iterations=2), directory=tmp_path / "quadruped")
    record = run.verify()
    for point in record["points"].values():
        assert point["replay_peak_tolerance"] == 0.3 and point["balance_error"]["force"] >= 0
        assert {"friction_cone", "unilateral_contact", "foot_clearance", "stance_foot_height"} <= set(point["limits"])
        assert point["dense_peak"] == pytest.approx(point["predicted_peak"], rel=0.05)
        assert isinstance(point["replay_fell"], bool) and point["replay_peak"] > 0
        assert point["holds"], point["worst_violation"]
