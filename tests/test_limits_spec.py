"""Speed, acceleration and actuator limits: the spec fields (SI on the model, one-line errors,
unit-mistake warnings), the actuator speed expressions and the least moment arms against finite
differences and the linkage geometry, and the bundled examples' initial motions inside them."""

import copy
import subprocess
import sys
import warnings

import casadi as ca
import numpy as np
import pytest
import yaml

import comorph
from comorph import SpecError, SpecWarning
from comorph.examples import bundled_specs
from comorph.model.actuator_limits import MOMENT_ARM_CAP, RateLimit, actuator_limits, actuator_rate_limits, moment_arm_limit
from comorph.plan.motion_plan import finite_difference_operators
from comorph.spec import Transcription, spec_to_dict
from conftest import FOURBAR_ARM, MANIPULATOR, MIXED_ARM, QUADRUPED_SERVO

MIXED = yaml.safe_load(MIXED_ARM.read_text())  # actuators: [0] four-bar, [1] linear, [2] rotary


def rated(data=MIXED):
    """The mixed arm with every new field given."""
    data = copy.deepcopy(data)
    for link, speed in zip(data["links"], (90.0, 180.0, 360.0)):
        link["joint"].update(velocity_limit_deg_s=speed, acceleration_limit_deg_s2=4 * speed)
    data["links"][2]["joint"].pop("acceleration_limit_deg_s2")  # absent: no limit
    fourbar, linear, rotary = data["actuators"]
    fourbar.update(stall_torque=12.0, no_load_speed_deg_s=300.0, torque_limit=10.0, min_moment_arm=0.005)
    linear.update(max_speed=0.3, max_force=1500.0, min_moment_arm=0.004)
    rotary.update(stall_torque=2.5, no_load_speed_deg_s=360.0, torque_limit=2.0)
    data["task"].update(transcription="hermite", collocation=5, swing_clearance=0.02)
    return data


def edited(edit, data=MIXED):
    data = copy.deepcopy(data)
    edit(data)
    return data


@pytest.fixture(scope="module")
def robot():
    return comorph.build_robot(comorph.parse_spec(rated()))


# ---- fields, parsed and exposed in SI ----------------------------------------------------------


def test_every_new_field_reaches_the_model_in_si_units(robot):
    deg = np.pi / 180
    assert robot.joint_velocity_limit == pytest.approx(np.array([90.0, 180.0, 360.0]) * deg)
    assert robot.joint_acceleration_limit[:2] == pytest.approx(np.array([360.0, 720.0]) * deg) and robot.joint_acceleration_limit[2] == np.inf
    assert robot.stall_torque == pytest.approx([12.0, np.inf, 2.5])
    assert robot.no_load_speed == pytest.approx([300 * deg, np.inf, 360 * deg])
    assert robot.torque_limit == pytest.approx([10.0, np.inf, 2.0])
    assert robot.max_speed == pytest.approx([np.inf, 0.3, np.inf]) and robot.max_force == pytest.approx([np.inf, 1500.0, np.inf])
    assert robot.effort_limit == pytest.approx([10.0, 1500.0, 2.0])  # each in its actuator's unit: N m, N, N m
    assert robot.min_moment_arm[:2] == pytest.approx([0.005, 0.004]) and np.isnan(robot.min_moment_arm[2])
    for name in ("joint_velocity_limit", "joint_acceleration_limit"):
        assert getattr(robot, name).shape == (robot.nq,)
    for name in ("stall_torque", "no_load_speed", "torque_limit", "max_speed", "max_force"):
        assert getattr(robot, name).shape == (robot.na,) and getattr(robot, name).dtype == float
    task = robot.spec.task
    assert task.transcription is Transcription.HERMITE and task.collocation == 5 and task.swing_clearance == 0.02


def test_absent_fields_mean_no_limit_and_the_defaults():
    spec = comorph.parse_spec(copy.deepcopy(MIXED))
    robot = comorph.build_robot(spec)
    for name in ("joint_velocity_limit", "joint_acceleration_limit", "stall_torque", "no_load_speed", "torque_limit", "max_speed", "max_force", "effort_limit"):
        assert np.all(getattr(robot, name) == np.inf), name
    assert robot.min_moment_arm[:2] == pytest.approx([0.003, 0.003])  # 3 mm from every dead centre by default
    assert spec.task.transcription is Transcription.HERMITE and spec.task.transcription == "hermite"
    assert spec.task.collocation == 3 and spec.task.swing_clearance == 0.0
    assert actuator_rate_limits(robot) == []


def test_a_floating_base_has_no_rate_limit_on_its_coordinates():
    robot = comorph.build_robot(comorph.load_spec(QUADRUPED_SERVO))
    assert np.all(robot.joint_velocity_limit[:6] == np.inf) and np.all(robot.joint_acceleration_limit[:6] == np.inf)
    assert robot.stall_torque == pytest.approx(np.full(robot.na, 3.7))
    assert robot.no_load_speed == pytest.approx(np.full(robot.na, np.deg2rad(570.0)))


def test_a_spec_with_the_new_fields_writes_back_to_the_same_spec():
    spec = comorph.parse_spec(rated())
    data = spec_to_dict(spec)
    assert data["task"]["transcription"] == "hermite" and data["actuators"][1]["max_speed"] == 0.3
    again = comorph.parse_spec(yaml.safe_load(yaml.safe_dump(data)))
    assert spec_to_dict(again) == data


def test_tasks_from_other_specs_must_have_the_same_ratings(tmp_path):
    (tmp_path / "other.yaml").write_text(yaml.safe_dump(rated()))
    main = rated()
    main.pop("task")
    main["tasks"] = {"first": {"spec": "other.yaml"}}
    assert comorph.parse_spec(copy.deepcopy(main), directory=tmp_path).tasks["first"].transcription is Transcription.HERMITE
    main["actuators"][2]["stall_torque"] = 3.0
    with pytest.raises(SpecError, match=r"^tasks\.first\.spec: 'other\.yaml' describes a different robot \(its actuator ratings differ\)"):
        comorph.parse_spec(main, directory=tmp_path)
    main = rated()
    main.pop("task")
    main["tasks"] = {"first": {"spec": "other.yaml"}}
    main["links"][0]["joint"]["velocity_limit_deg_s"] = 45.0
    with pytest.raises(SpecError, match=r"its joint limits differ"):
        comorph.parse_spec(main, directory=tmp_path)


# ---- bad values: one line naming the field and the fix ------------------------------------------

joint = lambda i: lambda d: d["links"][i]["joint"]  # noqa: E731
act = lambda i: lambda d: d["actuators"][i]  # noqa: E731
task = lambda d: d["task"]  # noqa: E731

BAD = {
    "zero joint speed": (joint(0), {"velocity_limit_deg_s": 0}, "links[0].joint.velocity_limit_deg_s: must be positive (got 0"),
    "negative joint acceleration": (joint(1), {"acceleration_limit_deg_s2": -10.0}, "links[1].joint.acceleration_limit_deg_s2: must be positive"),
    "joint speed of the wrong type": (joint(0), {"velocity_limit_deg_s": "fast"}, "links[0].joint.velocity_limit_deg_s: input should be a valid number"),
    "rotary stall without no-load": (act(2), {"stall_torque": 2.0}, "actuators[2].no_load_speed_deg_s: is missing: the servo's torque-speed line needs stall_torque and no_load_speed_deg_s together"),
    "rotary no-load without stall": (act(2), {"no_load_speed_deg_s": 300.0}, "actuators[2].stall_torque: is missing"),
    "four-bar stall without no-load": (act(0), {"stall_torque": 5.0}, "actuators[0].no_load_speed_deg_s: is missing"),
    "negative stall torque": (act(2), {"stall_torque": -2.0, "no_load_speed_deg_s": 300.0}, "actuators[2].stall_torque: must be positive (got -2.0)"),
    "zero no-load speed": (act(0), {"stall_torque": 5.0, "no_load_speed_deg_s": 0.0}, "actuators[0].no_load_speed_deg_s: must be positive"),
    "zero torque limit": (act(2), {"torque_limit": 0.0}, "actuators[2].torque_limit: must be positive"),
    "negative linear speed": (act(1), {"max_speed": -0.2}, "actuators[1].max_speed: must be positive"),
    "zero linear force": (act(1), {"max_force": 0}, "actuators[1].max_force: must be positive"),
    "negative least moment arm": (act(1), {"min_moment_arm": -0.001}, "actuators[1].min_moment_arm: must be at least 0"),
    "negative four-bar moment arm": (act(0), {"min_moment_arm": -0.001}, "actuators[0].min_moment_arm: must be at least 0"),
    "linear speed on a rotary servo": (act(2), {"max_speed": 0.2}, "actuators[2].max_speed: is not a known field"),
    "collocation above 20": (task, {"collocation": 21}, "task.collocation: 21 is not in [0, 20]"),
    "negative collocation": (task, {"collocation": -1}, "task.collocation: -1 is not in [0, 20]"),
    "fractional collocation": (task, {"collocation": 2.5}, "task.collocation: input should be a valid integer"),
    "collocation as text": (task, {"collocation": "three"}, "task.collocation: input should be a valid integer"),
    "unknown transcription": (task, {"transcription": "spline"}, "task.transcription: input should be 'hermite' or 'frames'"),
    "negative swing clearance": (task, {"swing_clearance": -0.01}, "task.swing_clearance: must be at least 0"),
    "negative approach jerk": (task, {"swing_approach_jerk": -10.0}, "task.swing_approach_jerk: must be at least 0"),
}


@pytest.mark.parametrize("case", BAD)
def test_a_bad_limit_is_a_one_line_error_naming_the_field(case):
    where, values, message = BAD[case]
    with pytest.raises(SpecError) as error:
        comorph.parse_spec(edited(lambda d: where(d).update(values)))
    text = str(error.value)
    assert text.startswith(message), text
    assert "\n" not in text and "; " in text  # the problem, then the fix


@pytest.mark.parametrize("case", ["zero joint speed", "rotary stall without no-load", "collocation above 20", "unknown transcription"])
def test_the_cli_prints_a_bad_limit_in_one_line_and_exits_2(case, tmp_path):
    where, values, message = BAD[case]
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(edited(lambda d: where(d).update(values))))
    run = subprocess.run([sys.executable, "-m", "comorph", "optimize", str(path), "--iterations", "1", "--no-report", "--out", str(tmp_path / "run")], capture_output=True, text=True)
    assert run.returncode == 2, run.stdout + run.stderr
    assert "Traceback" not in run.stderr + run.stdout
    lines = [line for line in run.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"error: {message}"), run.stderr


UNIT_MISTAKES = {
    "joint speed in rad/s?": (joint(0), {"velocity_limit_deg_s": 0.5}, r"links\[0\]\.joint\.velocity_limit_deg_s = 0\.5 looks like a unit mistake"),
    "joint speed far too high": (joint(0), {"velocity_limit_deg_s": 2.0e5}, r"velocity_limit_deg_s = 200000\.0 looks like a unit mistake"),
    "acceleration far too high": (joint(1), {"acceleration_limit_deg_s2": 1.0e8}, r"acceleration_limit_deg_s2 = 100000000\.0 looks like a unit mistake"),
    "no-load speed in rad/s?": (act(2), {"stall_torque": 2.0, "no_load_speed_deg_s": 0.9}, r"actuators\[2\]\.no_load_speed_deg_s = 0\.9 looks like a unit mistake"),
    "stall torque in N mm?": (act(2), {"stall_torque": 3.0e4, "no_load_speed_deg_s": 300.0}, r"actuators\[2\]\.stall_torque = 30000\.0 looks like a unit mistake"),
    "linear speed in mm/s?": (act(1), {"max_speed": 250.0}, r"actuators\[1\]\.max_speed = 250\.0 looks like a unit mistake"),
    "moment arm in mm?": (act(1), {"min_moment_arm": 3.0}, r"actuators\[1\]\.min_moment_arm = 3\.0 m looks too large"),
}


@pytest.mark.parametrize("case", UNIT_MISTAKES)
def test_an_implausible_rating_warns_naming_the_field(case):
    where, values, message = UNIT_MISTAKES[case]
    with pytest.warns(SpecWarning, match=message):
        comorph.parse_spec(edited(lambda d: where(d).update(values)))


def test_plausible_ratings_do_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        comorph.parse_spec(rated())


# ---- the actuator speeds against finite differences ---------------------------------------------


def rate_values(robot, limit: RateLimit, q, qd, p):
    return ca.Function("rate", [robot.q, robot.qd, robot.p], [limit.expression])(q, qd, p).full().ravel()


def test_the_rate_limits_are_the_actuators_speeds(robot):
    limits = {limit.set_name: limit for limit in actuator_rate_limits(robot)}
    assert sorted(limits) == ["actuator_speed", "servo_speed"]
    speed, servo = limits["actuator_speed"], limits["servo_speed"]
    assert speed.element_names == ["elbow_actuator"] and speed.quantity == "speed" and speed.actuator_indices == (1,)
    assert speed.upper == pytest.approx([0.3]) and speed.lower == pytest.approx([-0.3])
    assert servo.element_names == ["shoulder_linkage", "wrist_servo"] and servo.actuator_indices == (0, 2)
    assert servo.upper == pytest.approx(np.deg2rad([300.0, 360.0])) and servo.lower == pytest.approx(-np.deg2rad([300.0, 360.0]))
    rng = np.random.default_rng(0)
    p, eps = robot.design_values, 1e-6
    q0 = np.deg2rad(robot.spec.task.initial_pose_deg)
    for _ in range(5):
        q, qd = q0 + rng.uniform(-0.05, 0.05, robot.nq), rng.normal(size=robot.nv)
        length = lambda x: robot.actuator_lengths(x, p).full().ravel()  # noqa: E731
        angle = lambda x: robot.servo_angles(x, p).full().ravel()  # noqa: E731
        assert np.isfinite(angle(q)).all()  # the linkage closes here
        assert rate_values(robot, speed, q, qd, p) == pytest.approx((length(q + eps * qd) - length(q - eps * qd)) / (2 * eps), abs=1e-7)
        servo_rates = rate_values(robot, servo, q, qd, p)
        assert servo_rates[0] == pytest.approx(((angle(q + eps * qd) - angle(q - eps * qd)) / (2 * eps))[0], abs=1e-7)
        assert servo_rates[1] == qd[2]  # a rotary servo turns with its joint


def test_speeds_and_moment_arms_stay_finite_where_the_attachment_points_meet():
    # Both ends of the elbow actuator on the elbow axis: its length is 0 at every pose, where the
    # exact derivative of |d| is 0/0; the expressions use |d| = sqrt(d.d + eps^2) and stay finite.
    data = rated()
    data["actuators"][1].update(attach_from={"link": "upper", "anchor": "end"}, attach_to={"link": "fore"})
    data["parameters"].pop("elbow_z")
    robot = comorph.build_robot(comorph.parse_spec(data))
    (speed,) = [limit for limit in actuator_rate_limits(robot) if limit.set_name == "actuator_speed"]
    q, qd = np.deg2rad(robot.spec.task.initial_pose_deg), np.ones(robot.nv)
    assert robot.actuator_lengths(q, robot.design_values).full().ravel() == pytest.approx([0.0])
    for expression in (speed.expression, ca.jacobian(speed.expression, robot.q), robot.linear_moment_arm_expression, ca.jacobian(robot.linear_moment_arm_expression, robot.q)):
        value = ca.Function("f", [robot.q, robot.qd, robot.p], [expression], {"allow_free": True})(q, qd, robot.design_values).full()
        assert np.isfinite(value).all()


# ---- least moment arms --------------------------------------------------------------------------


def test_the_linear_moment_arms_are_dl_dq_of_every_joint_spanned():
    robot = comorph.build_robot(comorph.load_spec(MANIPULATOR))
    # actuator2 is biarticular (base to link 2): joints 1 and 2; the others span one joint each.
    assert robot.linear_moment_arm_pairs == [(0, 0), (1, 0), (1, 1), (2, 2), (3, 3)]
    assert [robot.spanned_joints(k) for k in range(4)] == [[0], [0, 1], [2], [3]]
    limit = moment_arm_limit(robot)
    assert limit.set_name == "moment_arm" and limit.quantity == "moment arm"
    assert limit.element_names == ["actuator1 (joint1)", "actuator2 (joint1, joint2)", "actuator3 (joint3)", "actuator4 (joint4)"]
    assert limit.actuator_indices == (0, 1, 2, 3)
    pairs = ca.Function("pairs", [robot.q, robot.p], [robot.linear_moment_arm_expression])
    rows = ca.Function("rows", [robot.q, robot.p], [limit.expression])
    rng = np.random.default_rng(1)
    eps = 1e-6
    for _ in range(5):
        q, p = rng.uniform(-1.5, 1.5, robot.nq), robot.design_values + rng.uniform(-0.02, 0.02, robot.np)
        values = pairs(q, p).full().ravel()
        for row, (k, j) in enumerate(robot.linear_moment_arm_pairs):
            step = np.eye(robot.nq)[j] * eps
            numeric = (robot.actuator_lengths(q + step, p).full().ravel() - robot.actuator_lengths(q - step, p).full().ravel()) / (2 * eps)
            assert values[row] == pytest.approx(numeric[robot.linear_actuator_indices.index(k)], abs=1e-8)
        # each is the moment-arm matrix's entry (the joint torque per newton) ...
        R = robot.moment_arms(q, p).full()
        assert values == pytest.approx([R[j, k] for k, j in robot.linear_moment_arm_pairs], abs=1e-12)
        # ... and the limit bounds the monoarticular ones themselves, the biarticular one's vector length
        assert rows(q, p).full().ravel() == pytest.approx([values[0], np.hypot(values[1], values[2]), values[3], values[4]], abs=1e-12)


def test_a_moment_arm_keeps_its_side_at_the_reference_pose():
    robot = comorph.build_robot(comorph.load_spec(MANIPULATOR))
    limit = moment_arm_limit(robot)
    assert robot.moment_arm_reference_pose == pytest.approx(np.deg2rad(robot.spec.task.initial_pose_deg))
    at_reference = ca.Function("arms", [robot.q, robot.p], [limit.expression])(robot.moment_arm_reference_pose, robot.design_values).full().ravel()
    minimum = robot.min_moment_arm[list(limit.actuator_indices)]
    positive = at_reference > 0
    assert np.all(limit.lower[positive] == minimum[positive]) and np.all(limit.upper[positive] == MOMENT_ARM_CAP)
    assert np.all(limit.upper[~positive] == -minimum[~positive]) and np.all(limit.lower[~positive] == -MOMENT_ARM_CAP)
    assert positive.tolist() == [False, True, True, True]  # actuator1 pulls the other way round joint 1
    # Listed after the strokes on request; not yet by default (the problem and IK take the list as it is).
    assert [limit.set_name for limit in actuator_limits(robot, include_moment_arms=True)] == ["actuator_stroke", "moment_arm", "shared_drive"]  # actuators 1 and 2 share joints 1 and 2
    assert [limit.set_name for limit in actuator_limits(robot)] == ["actuator_stroke"]
    fourbar = comorph.build_robot(comorph.load_spec(FOURBAR_ARM))
    assert [limit.set_name for limit in actuator_limits(fourbar, include_moment_arms=True)] == ["actuator_stroke", "servo_range", "fourbar_toggle_margin", "moment_arm"]
    servos = comorph.build_robot(comorph.load_spec(QUADRUPED_SERVO))
    assert [limit.set_name for limit in actuator_limits(servos, include_moment_arms=True)] == ["actuator_stroke"]  # nothing to bound


def test_a_four_bar_open_at_the_initial_pose_takes_the_side_of_the_nearest_closed_pose():
    data = yaml.safe_load(FOURBAR_ARM.read_text())  # a short crank and a long coupler: closes only far from the task's poses
    data["parameters"].update(bar1_length={"value": 0.06, "lower": 0.05, "upper": 0.45}, bar2_length={"value": 0.30, "lower": 0.05, "upper": 0.45})
    robot = comorph.build_robot(comorph.parse_spec(data))
    pose, design = robot.moment_arm_reference_pose, robot.design_values
    assert not np.isfinite(robot.servo_angles(pose, design).full()).all()
    limit = moment_arm_limit(robot)  # no error: the side is read where the linkage closes
    arms = ca.Function("arms", [robot.q, robot.p], [limit.expression])
    j = robot.actuators[0].joint_index
    for angle in sorted(np.linspace(robot.joint_lower[j], robot.joint_upper[j], 2001), key=lambda a: abs(a - pose[j])):
        q = pose.copy()
        q[j] = angle
        values = arms(q, design).full().ravel()
        if np.isfinite(values).all():
            break
    else:
        raise AssertionError("the linkage closes nowhere in the joint's range")
    assert np.sign(values).tolist() == np.sign(limit.lower + limit.upper).tolist() == [-1.0, 1.0]  # branch 1: the servo side is negative


def test_an_actuator_through_its_joint_axis_at_the_initial_pose_is_a_one_line_error():
    robot = comorph.build_robot(comorph.parse_spec(copy.deepcopy(MIXED)))
    row = robot.linear_moment_arm_pairs.index((1, 1))  # the elbow actuator about the elbow
    arm = ca.Function("arm", [robot.q, robot.p], [robot.linear_moment_arm_expression[row]])
    pose = np.deg2rad(np.array(MIXED["task"]["initial_pose_deg"], dtype=float))

    def at(elbow):
        q = pose.copy()
        q[1] = elbow
        return float(arm(q, robot.design_values))

    lo, hi = -np.pi, np.pi  # bisect for the elbow angle where the actuator's line crosses the elbow axis
    grid = np.linspace(lo, hi, 721)
    signs = np.sign([at(e) for e in grid])
    k = int(np.flatnonzero(signs[:-1] != signs[1:])[0])
    lo, hi = grid[k], grid[k + 1]
    for _ in range(60):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if np.sign(at(mid)) == signs[k] else (lo, mid)
    dead = edited(lambda d: d["task"].__setitem__("initial_pose_deg", [MIXED["task"]["initial_pose_deg"][0], float(np.rad2deg(lo)), MIXED["task"]["initial_pose_deg"][2]]))
    with pytest.raises(SpecError) as error:
        moment_arm_limit(comorph.build_robot(comorph.parse_spec(dead)))
    assert str(error.value).startswith("actuators[1]: at the initial pose the moment arm elbow_actuator (elbow) is zero (a dead centre)") and "\n" not in str(error.value)


def planar_distance(point, a, b, axis):
    """Distance from `point` to the line through a and b, all projected on the plane normal to axis."""
    project = lambda v: v - (v @ axis) * axis  # noqa: E731
    point, a, b = project(point), project(a), project(b)
    direction = (b - a) / np.linalg.norm(b - a)
    return float(np.linalg.norm(np.cross(point - a, direction)))


@pytest.mark.parametrize("spec_path", [FOURBAR_ARM, MIXED_ARM], ids=["fourbar_arm", "mixed_arm"])
def test_the_four_bar_transmission_moment_arms_are_the_linkage_geometry(spec_path):
    spec = comorph.load_spec(spec_path)
    robot = comorph.build_robot(spec)
    limit = moment_arm_limit(robot)
    k = robot.fourbar_indices[0]
    name, joint = robot.actuator_names[k], robot.coordinate_names[robot.actuators[k].joint_index]
    rows = [limit.element_names.index(f"{name} (servo side)"), limit.element_names.index(f"{name} ({joint} side)")]
    arms = ca.Function("arms", [robot.q, robot.p], [limit.expression])
    axis = -np.array([0.0, 1.0, 0.0])  # both arms are planar, turning about -y (fixed base: world = parent)
    crank = robot.spec.parameters[spec.actuators[k].crank_length].value
    coupler = robot.spec.parameters[spec.actuators[k].coupler_length].value
    rng = np.random.default_rng(2)
    pose = np.deg2rad(spec.task.initial_pose_deg)
    checked = 0
    for _ in range(8):
        q = pose + rng.uniform(-0.3, 0.3, robot.nq)
        if not np.isfinite(robot.servo_angles(q, robot.design_values).full()).all():
            continue  # the linkage cannot close at this pose
        checked += 1
        servo, tip, rocker, origin = robot.fourbar_points(q, robot.design_values).full().T[:4]
        assert np.linalg.norm(tip - rocker) == pytest.approx(coupler, abs=1e-12)  # the loop is closed
        values = arms(q, robot.design_values).full().ravel()[rows]
        assert abs(values[0]) == pytest.approx(planar_distance(servo, tip, rocker, axis), abs=1e-12)
        assert abs(values[1]) == pytest.approx(planar_distance(origin, tip, rocker, axis), abs=1e-12)
        # the servo side is crank * |sin(angle between crank and coupler)|
        c, b = tip - servo, rocker - tip
        sine = np.linalg.norm(np.cross(c, b)) / (np.linalg.norm(c) * np.linalg.norm(b))
        assert abs(values[0]) == pytest.approx(crank * sine, abs=1e-12)
        # the signs do not change on the linkage's branch, and the bounds keep them
        assert np.sign(values[0]) == np.sign(limit.lower[rows[0]] + limit.upper[rows[0]])
    assert checked >= 4
    assert limit.actuator_indices[rows[0]] == limit.actuator_indices[rows[1]] == k


# ---- the bundled examples start inside every new limit ------------------------------------------


@pytest.fixture(params=["today", "with moment arms"])
def inverse_kinematics_limits(request, monkeypatch):
    """The initial motion as the inverse kinematics makes it today, and once it keeps the least
    moment arms too (its actuator-side limits taken with include_moment_arms=True)."""
    if request.param == "with moment arms":
        for module in ("comorph.plan.inverse_kinematics", "comorph.plan.balance"):
            monkeypatch.setattr(sys.modules[module], "actuator_limits", lambda robot, include_moment_arms=False: actuator_limits(robot, include_moment_arms=True))
    return request.param


@pytest.mark.parametrize("path", bundled_specs(), ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_a_bundled_initial_motion_is_inside_its_speed_torque_and_moment_arm_limits(path, inverse_kinematics_limits):
    problem = comorph.problem_from_spec(path)
    x0 = problem.initial_guess()
    for task in problem.task_problems.values():
        robot, plan, layout = task.robot, task.plan, task.layout
        q, p, tau = layout.q(x0), layout.design(x0), layout.tau(x0)[task.transcription.node_of_frame]  # at the frames
        D1, D2 = finite_difference_operators(plan.frames, plan.dt, plan.cyclic)
        qd, qdd = D1 @ q, D2 @ q
        assert np.all(np.abs(qd) <= 0.5 * robot.joint_velocity_limit) and np.all(np.abs(qdd) <= 0.5 * robot.joint_acceleration_limit)
        speeds = np.zeros((plan.frames, robot.na))
        for limit in actuator_rate_limits(robot):
            values = ca.Function("rate", [robot.q, robot.qd, robot.p], [limit.expression]).map(plan.frames)(q.T, qd.T, p).full().T
            assert np.all(np.abs(values) <= 0.65 * limit.upper), limit.set_name
            speeds[:, list(limit.actuator_indices)] = values
        available = robot.stall_torque * (1 - np.abs(speeds) / robot.no_load_speed)  # inf where unrated
        assert np.all(np.abs(tau) <= 0.6 * available)
        assert np.all(np.abs(tau) <= 0.5 * robot.effort_limit)
        arms = moment_arm_limit(robot)
        if arms.lower.size:
            values = ca.Function("arms", [robot.q, robot.p], [arms.expression]).map(plan.frames)(q.T, p).full().T
            inside = np.all((values >= arms.lower - 1e-9) & (values <= arms.upper + 1e-9), axis=0)
            # Today's fast walk passes its four knee actuators through their dead centres in swing.
            crossing = path.stem == "fast" and inverse_kinematics_limits == "today"
            assert [name for name, ok in zip(arms.element_names, inside) if not ok] == ([f"{leg}_knee_act ({leg}_knee)" for leg in ("lf", "rf", "lh", "rh")] if crossing else [])
