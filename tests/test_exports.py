"""URDF, MJCF and CSV exports against independent readers: Pinocchio, MuJoCo, the csv module.

Each export is loaded by the tool it is meant for and its dynamics compared with comorph's at
random states, for the initial design, a random design and an optimised design: fixed and
floating bases (Pinocchio's free flyer, MuJoCo's free joint), rotary, linear and four-bar
actuators (in MuJoCo the closed linkage).
"""

import csv
import json
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import casadi as ca
import mujoco
import numpy as np
import pinocchio as pin
import pytest
import scipy.optimize
import yaml

import comorph
from comorph.examples import bundled_spec
from comorph.export.csv_export import motion_columns, motion_csv_text
from comorph.export.design_bodies import design_bodies
from comorph.export.mjcf_export import (
    FOOT_RADIUS,
    actuator_indices,
    contacts_of,
    coupler_joint,
    crank_joint,
    end_effector_site,
    foot_geom,
    mjcf_text,
)
from comorph.export.mujoco_state import MujocoCoordinates, angular_rate_map
from comorph.export.urdf_export import COMORPH_NAMESPACE, motion_ratings, urdf_text
from conftest import FOURBAR_ARM, MIXED_ARM, QUADRUPED_SERVO, SPATIAL_ARM, random_design
from pinocchio_reference import SpecReference, floating_state, is_hermite, node_motion


@pytest.fixture(scope="module")
def optimised_manipulator(manipulator, manipulator_x0):
    """A design-and-motion point some way into force-driven co-design."""
    result = comorph.optimize(manipulator, manipulator_x0, comorph.OptimizeOptions(mode=comorph.EditMode.FORCE, iterations=40))
    assert np.abs(manipulator.layout.design(result.x) - manipulator.robot.design_values).max() > 1e-3
    return result.x


def designs_of(problem, optimised=None):
    robot = problem.robot
    designs = {"initial": robot.design_values, "random": random_design(robot, np.random.default_rng(3))}
    if optimised is not None:
        designs["optimised"] = problem.layout.design(optimised)
    return designs


def random_states(robot, seed, count=5, design=None):
    """Random (q, qd, qdd): joints anywhere, a floating base anywhere with its pitch inside
    +-69 degrees; with four-bars only poses where every loop closes at least 25 degrees from its
    toggle (rejection sampling, so `design` is needed)."""
    rng = np.random.default_rng(seed)
    cosine = ca.Function("cosine", [robot.q, robot.p], [robot.toggle_cosine_expression]) if robot.fourbar_indices else None
    found = 0
    for _ in range(5000):
        q = rng.uniform(-np.pi, np.pi, robot.nq)
        if robot.floating:
            q[:3], q[4] = rng.normal(size=3), rng.uniform(-1.2, 1.2)
        if cosine is not None:
            c = cosine(q, design).full().ravel()
            if not np.all(np.isfinite(c)) or np.abs(c).max() > np.cos(np.deg2rad(25)):
                continue
        yield q, rng.normal(size=robot.nv) * 3, rng.normal(size=robot.nv) * 10
        found += 1
        if found == count:
            return
    raise AssertionError("no pose closes the four-bar loops")


def pinocchio_from_urdf(robot, text):
    """Pinocchio's model of a URDF text (a free-flyer root for a floating base) and the q and v
    indices of comorph's joints in it (Pinocchio orders joints depth-first)."""
    model = pin.buildModelFromXML(text, pin.JointModelFreeFlyer()) if robot.floating else pin.buildModelFromXML(text)
    gravity = ET.fromstring(text).find(f"{{{COMORPH_NAMESPACE}}}gravity")
    model.gravity.linear = np.array(gravity.get("xyz").split(), dtype=float)
    joints = [model.joints[model.getJointId(name)] for name in robot.joint_names]
    return model, np.array([j.idx_q for j in joints]), np.array([j.idx_v for j in joints])


def pinocchio_state(robot, model, index_q, index_v, q, qd, qdd):
    """comorph's (q, qd, qdd) as Pinocchio's (q, v, a), and the map of Pinocchio's generalised
    forces back to comorph's coordinates."""
    n = robot.n_base
    qp, vp, ap = np.zeros(model.nq), np.zeros(model.nv), np.zeros(model.nv)
    qp[index_q], vp[index_v], ap[index_v] = q[n:], qd[n:], qdd[n:]
    if not robot.floating:
        return qp, vp, ap, lambda tau: tau[index_v]
    q_pin, v_pin, a_pin, to_comorph = floating_state(q, qd, qdd)  # the free flyer comes first
    qp[:7], vp[:6], ap[:6] = q_pin[:7], v_pin[:6], a_pin[:6]
    return qp, vp, ap, lambda tau: to_comorph(np.concatenate([tau[:6], tau[index_v]]))


def local_point(robot, link, anchor, offset, design):
    return ca.Function("point", [robot.p], [robot.local_point(link, anchor, offset)])(design).full().ravel()


def link_pose(model, data, name):
    """(R_WL, p_WL) of a link frame (a fixed base's is the world)."""
    frame = model.getFrameId(name)
    placement = data.oMf[frame]
    return placement.rotation, placement.translation


def point_on(model, data, element):
    """World position of a `<comorph:...>` point element (link and xyz in its frame)."""
    R_WL, p_WL = link_pose(model, data, element.get("link"))
    return p_WL + R_WL @ np.array(element.get("xyz").split(), dtype=float)


def servo_angle_from_block(model, data, block):
    """A four-bar's servo angle from its `<comorph:fourbar>` block alone, on Pinocchio's frames."""
    servo, rocker = (block.find(f"{{{COMORPH_NAMESPACE}}}{tag}") for tag in ("servo", "rocker"))
    R_WP, _ = link_pose(model, data, servo.get("link"))
    axis, u = (R_WP @ np.array(block.get(name).split(), dtype=float) for name in ("axis", "plane_u"))
    v = np.cross(axis, u)
    d = point_on(model, data, rocker) - point_on(model, data, servo)
    crank, coupler = float(block.get("crank_length")), float(block.get("coupler_length"))
    distance = np.hypot(d @ u, d @ v)
    alpha = np.arccos((crank**2 + distance**2 - coupler**2) / (2 * crank * distance))
    return np.arctan2(d @ v, d @ u) + int(block.get("branch")) * alpha


def wrapped(angle):
    return np.mod(angle + np.pi, 2 * np.pi) - np.pi


def check_urdf(robot, design):
    text = urdf_text(robot, design)
    model, index_q, index_v = pinocchio_from_urdf(robot, text)
    data = model.createData()
    assert model.nv == robot.nv  # a free flyer's six velocities for comorph's six base coordinates
    assert np.allclose(model.lowerPositionLimit[index_q], robot.joint_lower[robot.n_base :], atol=1e-15)
    assert np.allclose(model.upperPositionLimit[index_q], robot.joint_upper[robot.n_base :], atol=1e-15)
    assert sum(inertia.mass for inertia in model.inertias) == pytest.approx(robot.total_mass(design), rel=1e-14)
    root = ET.fromstring(text)
    assert (root.find(f"{{{COMORPH_NAMESPACE}}}floating_base") is not None) == robot.floating
    linear = root.findall(f"{{{COMORPH_NAMESPACE}}}linear_actuator")
    assert [a.get("name") for a in linear] == [robot.actuator_names[k] for k in robot.linear_actuator_indices]
    fourbars = root.findall(f"{{{COMORPH_NAMESPACE}}}fourbar")
    assert [a.get("name") for a in fourbars] == [robot.actuator_names[k] for k in robot.fourbar_indices]
    transmissions = [t.find("joint").get("name") for t in root.findall("transmission")]
    assert transmissions == [robot.joint_names[a.joint_index - robot.n_base] for a in robot.actuators if a.kind in ("rotary", "prismatic")]
    for q, qd, qdd in random_states(robot, seed=11, design=design):
        qp, vp, ap, back = pinocchio_state(robot, model, index_q, index_v, q, qd, qdd)
        reference = back(pin.rnea(model, data, qp, vp, ap))
        ours = robot.inverse_dynamics(q, qd, qdd, design).full().ravel()
        assert np.allclose(ours, reference, rtol=0, atol=1e-9), np.abs(ours - reference).max()
        pin.framesForwardKinematics(model, data, qp)
        for ee, p_WE in zip(robot.spec.end_effectors, robot.end_effector_positions(q, design).full().reshape(-1, 3)):
            R_WL, p_WL = link_pose(model, data, ee.link)
            assert np.allclose(p_WL + R_WL @ local_point(robot, ee.link, ee.anchor, ee.offset, design), p_WE, atol=1e-12)
        # The <comorph:linear_actuator> points, placed on Pinocchio's link frames, give comorph's lengths.
        lengths = [np.linalg.norm(point_on(model, data, a.find(f"{{{COMORPH_NAMESPACE}}}attach_to")) - point_on(model, data, a.find(f"{{{COMORPH_NAMESPACE}}}attach_from"))) for a in linear]
        assert np.allclose(lengths, robot.actuator_lengths(q, design).full().ravel(), atol=1e-12)
        # The <comorph:fourbar> blocks alone give comorph's servo angles.
        servo = [servo_angle_from_block(model, data, block) for block in fourbars]
        assert np.allclose(wrapped(np.array(servo) - robot.servo_angles(q, design).full().ravel()), 0.0, atol=1e-9)


def linkage_bodies(model, robot):
    names = [f(robot.actuator_names[k]) for k in robot.fourbar_indices for f in (crank_joint, coupler_joint)]
    return np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in names], dtype=int)


def without_bars(model, data, qpos, qvel, bars):
    """MuJoCo's mass matrix and bias forces with the linkage bars' tiny masses and the linkage
    armature taken out (comorph's bars are massless): both are linear in those inertias, so twice
    the model minus the model with them doubled leaves the rest exactly."""
    mass, inertia, armature = model.body_mass[bars].copy(), model.body_inertia[bars].copy(), model.dof_armature.copy()
    results = []
    for scale in (1.0, 2.0):
        model.body_mass[bars], model.body_inertia[bars], model.dof_armature[:] = scale * mass, scale * inertia, scale * armature
        data.qpos[:], data.qvel[:], data.ctrl[:] = qpos, qvel, 0.0
        mujoco.mj_forward(model, data)
        mass_matrix = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, mass_matrix)
        results.append((mass_matrix, data.qfrc_bias.copy()))
    model.body_mass[bars], model.body_inertia[bars], model.dof_armature[:] = mass, inertia, armature
    (m1, b1), (m2, b2) = results
    return 2 * m1 - m2, 2 * b1 - b2


def check_mjcf(robot, design, contacts=None):
    model = mujoco.MjModel.from_xml_string(mjcf_text(robot, design, contacts=contacts))
    data = mujoco.MjData(model)
    coordinates = MujocoCoordinates(model, robot, design)
    act = actuator_indices(model, robot)
    assert model.nv == robot.nv + 2 * len(robot.fourbar_indices) and model.nu == robot.na  # a crank and a coupler per four-bar
    assert np.allclose(model.opt.gravity, robot.gravity)
    touching = sorted(model.geom(g).name for g in range(model.ngeom) if model.geom_contype[g] or model.geom_conaffinity[g])
    assert touching == ([] if contacts is None else sorted(["ground", *(foot_geom(f) for f in contacts.feet)]))
    joint_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in robot.joint_names]
    assert np.allclose(model.jnt_range[joint_ids], np.column_stack([robot.joint_lower, robot.joint_upper])[robot.n_base :])
    bars = linkage_bodies(model, robot)
    zero = np.zeros(robot.nv)
    for q, qd, _ in random_states(robot, seed=12, design=design):
        qpos, qvel = coordinates.qpos(q), coordinates.qvel(q, qd)
        # MuJoCo's closed-chain dynamics in comorph's coordinates: with qvel = T qd and
        # qacc = T qdd + (dT/dt) qd, T^T (M qacc + bias) is comorph's M qdd + c (the loop's
        # constraint forces do no work along T).
        mass_matrix, bias = without_bars(model, data, qpos, qvel, bars)
        T = coordinates.velocity_map(q)
        step = 1e-6
        T_dot_qd = (coordinates.velocity_map(q + step * qd) - coordinates.velocity_map(q - step * qd)) / (2 * step) @ qd
        gravity = robot.inverse_dynamics(q, zero, zero, design).full().ravel()
        ours_mass = np.column_stack([robot.inverse_dynamics(q, zero, e, design).full().ravel() - gravity for e in np.eye(robot.nv)])
        ours_bias = robot.inverse_dynamics(q, qd, zero, design).full().ravel()
        assert np.abs(T.T @ mass_matrix @ T - ours_mass).max() <= 1e-9 * np.abs(ours_mass).max()
        assert np.abs(T.T @ (mass_matrix @ T_dot_qd + bias) - ours_bias).max() <= 1e-8 * np.abs(ours_bias).max()
        # MuJoCo's own position difference along the motion is the velocity T qd: the free
        # joint's convention (world linear, body angular velocity) and the linkage's rates.
        moved = np.zeros(model.nv)
        mujoco.mj_differentiatePos(model, moved, 2 * step, coordinates.qpos(q - step * qd), coordinates.qpos(q + step * qd))
        assert np.allclose(moved, qvel, rtol=0, atol=1e-7 * max(1.0, np.abs(qvel).max()))
        data.qpos[:], data.qvel[:], data.ctrl[:] = qpos, qvel, 0.0
        mujoco.mj_forward(model, data)
        assert data.ncon == 0 or contacts is not None
        assert np.all(coordinates.loop_gaps(data) < 1e-12)
        for tip, rocker in coordinates.loop_site_ids:
            # The loop stays closed along T: crank rate h . qd is the closure's (eq. 6-7).
            jacobians = [np.zeros((3, model.nv)) for _ in range(2)]
            mujoco.mj_jacSite(model, data, jacobians[0], None, tip)
            mujoco.mj_jacSite(model, data, jacobians[1], None, rocker)
            assert np.abs((jacobians[0] - jacobians[1]) @ T).max() < 1e-9
        linear_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, robot.actuator_names[k]) for k in robot.linear_actuator_indices]
        assert np.allclose(data.ten_length[linear_ids], robot.actuator_lengths(q, design).full().ravel(), atol=1e-12)
        for name, p_WE in zip(robot.end_effector_names, robot.end_effector_positions(q, design).full().reshape(-1, 3)):
            assert np.allclose(data.site_xpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, end_effector_site(name))], p_WE, atol=1e-12)
        # A unit control on actuator k does comorph's moment-arm column of virtual work: for a
        # tendon +d(length)/dq, so a positive control extends the actuator; for a four-bar's
        # motor on the crank, h.
        moment_arms = robot.moment_arms(q, design).full()
        for k in range(robot.na):
            for sign in (1.0, -1.0):
                data.ctrl[:] = 0.0
                data.ctrl[act[k]] = sign
                mujoco.mj_forward(model, data)
                assert np.allclose(T.T @ data.qfrc_actuator, sign * moment_arms[:, k], atol=1e-12 * max(1.0, np.abs(moment_arms[:, k]).max()))


def test_urdf_loads_in_pinocchio_with_comorphs_dynamics(any_problem):
    for design in designs_of(any_problem).values():
        check_urdf(any_problem.robot, design)


def test_mjcf_loads_in_mujoco_with_comorphs_dynamics(any_problem):
    for design in designs_of(any_problem).values():
        check_mjcf(any_problem.robot, design)


def test_exports_of_an_optimised_design(manipulator, optimised_manipulator):
    design = manipulator.layout.design(optimised_manipulator)
    check_urdf(manipulator.robot, design)
    check_mjcf(manipulator.robot, design)


def test_urdf_ratings_are_the_peak_joint_torque_and_speed_of_the_motion(manipulator, optimised_manipulator):
    robot, x = manipulator.robot, optimised_manipulator
    ratings = motion_ratings(manipulator, x)
    # The joint torques the actuators exert balance the dynamics (no contacts on the arm): the peak
    # joint torque is that of M qdd + c, from the spec-built Pinocchio twin at every node of the
    # problem's transcription (the frames with finite differences, or the Hermite curve's nodes).
    reference = SpecReference(robot.spec, manipulator.layout.design(x))
    q, qd, qdd = node_motion(manipulator, x)
    torque = np.array([reference.inverse_dynamics(qi, vi, ai) for qi, vi, ai in zip(q, qd, qdd)])
    assert np.allclose(ratings.effort, np.abs(torque).max(axis=0), rtol=1e-8)
    assert np.allclose(ratings.velocity, np.abs(qd).max(axis=0), rtol=1e-12)
    if not is_hermite(manipulator):  # the paper's velocities: second-order differences of the frames
        assert np.allclose(qd, np.gradient(manipulator.layout.q(x), manipulator.plan.dt, axis=0, edge_order=2), rtol=1e-12, atol=1e-12)  # round-off
    limits = ET.fromstring(urdf_text(robot, manipulator.layout.design(x), ratings)).findall("joint/limit")
    assert [float(limit.get("effort")) for limit in limits] == pytest.approx(ratings.effort, rel=1e-15)


# ---- the command line, end to end ---------------------------------------------------------


def comorph_cli(*args):
    return subprocess.run([sys.executable, "-m", "comorph", *map(str, args)], capture_output=True, text=True)


@pytest.fixture(scope="module")
def exported_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("runs") / "force"
    assert comorph_cli("optimize", bundled_spec("manipulator_linear"), "--iterations", 20, "--out", run).returncode == 0
    done = comorph_cli("export", run)  # no format flag: all three
    assert done.returncode == 0, done.stderr
    return run


def read_csv(path):
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    return {name: np.array([float(row[name]) for row in rows]) for name in rows[0]}


def test_export_writes_initial_and_final_files(exported_run):
    names = sorted(p.name for p in (exported_run / "export").iterdir())
    stems = [f"{label}_manipulator_linear" for label in ("final", "initial")]
    assert names == sorted(f"{s}{suffix}" for s in stems for suffix in (".urdf", ".xml", "_motion.csv"))


def test_exported_final_urdf_and_mjcf_are_the_optimised_design(exported_run):
    result = json.loads((exported_run / "result.json").read_text())
    problem = comorph.problem_from_spec(comorph.load_spec(exported_run / "spec.yaml"))
    robot, design = problem.robot, problem.layout.design(np.array(result["x_final"]))
    model, index_q, index_v = pinocchio_from_urdf(robot, (exported_run / "export" / "final_manipulator_linear.urdf").read_text())
    q, qd, qdd = next(random_states(robot, seed=5))
    qp, vp, ap, back = pinocchio_state(robot, model, index_q, index_v, q, qd, qdd)
    assert np.allclose(back(pin.rnea(model, model.createData(), qp, vp, ap)), robot.inverse_dynamics(q, qd, qdd, design).full().ravel(), atol=1e-9)
    mjcf = (exported_run / "export" / "final_manipulator_linear.xml").read_text()
    assert mjcf == mjcf_text(robot, design)


def test_csv_reads_back_as_result_json(exported_run):
    """The CSV is the motion curve at 1 kHz (exact derivatives, forces as forces_at gives them); at a
    rate whose grid is the frames, it is result.json's q, forces and lengths."""
    result = json.loads((exported_run / "result.json").read_text())
    problem = comorph.problem_from_spec(comorph.load_spec(exported_run / "spec.yaml"))
    robot_joints, actuators = result["joints"], result["actuators"]
    times = np.array(result["times"])
    for label in ("initial", "final"):
        x = np.array(result[f"x_{label}"])
        columns = read_csv(exported_run / "export" / f"{label}_manipulator_linear_motion.csv")
        t = columns["time_s"]
        assert len(t) == round(1000 * times[-1]) + 1 and t[0] == 0.0 and t[-1] == pytest.approx(times[-1], abs=1e-12)
        q, qd, qdd = problem.motion_curve(x).evaluate(t)
        for name, values in (("q_rad", q), ("qd_rad_per_s", qd), ("qdd_rad_per_s2", qdd)):
            assert np.allclose(np.column_stack([columns[f"{j}_{name}"] for j in robot_joints]), values, rtol=0, atol=1e-12)
        tau, _ = problem.forces_at(x, t)
        assert np.allclose(np.column_stack([columns[f"{a}_force_N"] for a in actuators]), tau, rtol=0, atol=1e-9)
        # On the frames' grid (7 frames over 2 s: 3 rows per second) the CSV is the recorded motion.
        at_frames = motion_columns(problem, x, 3.0)
        point = result[label]
        assert np.allclose(at_frames["time_s"], times, rtol=0, atol=1e-12)
        assert np.allclose(np.column_stack([at_frames[f"{j}_q_rad"] for j in robot_joints]), point["q"], rtol=0, atol=1e-12)
        assert np.allclose(np.column_stack([at_frames[f"{a}_force_N"] for a in actuators]), point["tau"], rtol=0, atol=1e-9)
        assert np.allclose(np.column_stack([at_frames[f"{a}_length_m"] for a in actuators]), point["actuator_lengths"], rtol=0, atol=1e-12)


def test_csv_names_every_column_with_its_unit(any_problem):
    problem = any_problem
    robot = problem.robot
    header = motion_csv_text(problem, problem.initial_guess()).splitlines()[0].split(",")
    for actuator in robot.actuators:
        expected = f"{actuator.name}_force_N" if actuator.kind in ("linear", "prismatic") else f"{actuator.name}_torque_N_m"
        assert expected in header
    assert [f"{robot.actuator_names[k]}_servo_angle_rad" for k in robot.fourbar_indices] == [n for n in header if n.endswith("_servo_angle_rad")]
    assert [f"{foot}_f{a}_N" for foot in problem.plan.contact_names for a in "xyz"] == [n for n in header if n.endswith(("_fx_N", "_fy_N", "_fz_N"))]
    prismatic = {link.joint.name for link in robot.spec.links if link.joint.type == "prismatic"}
    for coordinate in robot.coordinate_names:
        unit = "m" if coordinate in ("base_x", "base_y", "base_z") or coordinate in prismatic else "rad"
        assert {f"{coordinate}_q_{unit}", f"{coordinate}_qd_{unit}_per_s", f"{coordinate}_qdd_{unit}_per_s2"} <= set(header)
    units = ("_s", "_rad", "_rad_per_s", "_rad_per_s2", "_m", "_m_per_s", "_m_per_s2", "_N", "_N_m")
    assert header[0] == "time_s" and all(name.endswith(units) for name in header)


def test_simulate_command_prints_both_designs(exported_run):
    done = comorph_cli("simulate", exported_run)
    assert done.returncode == 0, done.stderr
    for text in ("initial", "final", "end-effector error", "Pearson", "fell", "actuator3 peak"):
        assert text in done.stdout


@pytest.mark.parametrize("command", ["export", "simulate"])
def test_a_missing_run_is_a_one_line_error(command, tmp_path):
    done = comorph_cli(command, tmp_path / "nothing")
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.strip().startswith("error:") and "no result.json" in done.stderr and len(done.stderr.strip().splitlines()) == 1


def test_a_payload_off_every_axis_gives_a_full_inertia_tensor():
    """Every off-diagonal inertia entry nonzero, so a swapped or dropped one is caught."""
    data = yaml.safe_load(SPATIAL_ARM.read_text())
    data["payloads"][0]["offset"] = [0.01, 0.03, 0.02]
    robot = comorph.problem_from_spec(comorph.parse_spec(data)).robot
    inertia = design_bodies(robot, robot.design_values).links[-1].inertia_com
    assert np.all(np.abs(inertia[np.triu_indices(3, 1)]) > 1e-6)
    check_urdf(robot, robot.design_values)
    check_mjcf(robot, robot.design_values)


def floating_manipulator():
    """The bundled manipulator on a free-floating 5 kg base: linear actuators on a floating base."""
    data = yaml.safe_load(bundled_spec("manipulator_linear").read_text())
    data["base"] = {"name": "base", "type": "floating", "length": 0.2, "width": 0.2, "height": 0.1, "mass": 5.0}
    data["payloads"].append({"name": "ballast", "link": "base", "anchor": "start", "offset": [0.05, -0.02, 0.03], "mass": 1.5})
    data["task"]["base_position"] = [[0.0, 0.0, 0.5]] * data["task"]["frames"]
    # The hand's targets lifted with the base: the arm makes the bundled arm's poses, which keep
    # every linear actuator off its dead centre (below the base, actuator1 crosses it at frame 4,
    # which the Hermite transcription's moment-arm bounds refuse).
    data["task"]["targets"]["hand"] = [[x, y, z + 0.5] for x, y, z in data["task"]["targets"]["hand"]]
    return comorph.problem_from_spec(comorph.parse_spec(data))


def test_a_floating_base_exports_as_a_free_root():
    """URDF: the base is the root link with its box inertia and payloads, Pinocchio's free flyer
    gives comorph's dynamics; MJCF: a free joint on the base body, MuJoCo's mass matrix and bias
    forces are comorph's in its coordinates; the CSV has the base coordinates in m and rad."""
    problem = floating_manipulator()
    robot = problem.robot
    for design in (robot.design_values, random_design(robot, np.random.default_rng(8))):
        check_urdf(robot, design)
        check_mjcf(robot, design)
    base = ET.fromstring(urdf_text(robot, robot.design_values)).find("link[@name='base']/inertial/mass")
    assert float(base.get("value")) == pytest.approx(6.5, rel=1e-15)
    model = mujoco.MjModel.from_xml_string(mjcf_text(robot, robot.design_values))
    assert model.njnt == robot.nq - 6 + 1 and model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    columns = motion_csv_text(problem, problem.initial_guess()).splitlines()[0].split(",")
    assert columns[1:7] == ["base_x_q_m", "base_y_q_m", "base_z_q_m", "base_yaw_q_rad", "base_pitch_q_rad", "base_roll_q_rad"]


def test_free_joint_velocity_is_world_linear_and_body_angular():
    """The convention mujoco_state relies on, checked on MuJoCo itself: integrating a free joint's
    qvel moves the position by the first three (world) and turns the body about the last three
    expressed in body axes; comorph's Z-Y-X rates map onto them by B(pitch, roll)."""
    problem = floating_manipulator()
    robot = problem.robot
    model = mujoco.MjModel.from_xml_string(mjcf_text(robot, robot.design_values))
    coordinates = MujocoCoordinates(model, robot, robot.design_values)
    rng = np.random.default_rng(2)
    q = np.concatenate([rng.normal(size=3), [0.7, -0.4, 1.1], rng.uniform(-1, 1, robot.nq - 6)])
    qpos = coordinates.qpos(q)
    for direction in np.eye(6):
        qvel = np.zeros(model.nv)
        qvel[:6] = direction
        moved = qpos.copy()
        mujoco.mj_integratePos(model, moved, qvel, 1e-7)
        R0, R1 = np.zeros(9), np.zeros(9)
        mujoco.mju_quat2Mat(R0, qpos[3:7])
        mujoco.mju_quat2Mat(R1, moved[3:7])
        R0, R1 = R0.reshape(3, 3), R1.reshape(3, 3)
        spin = R0.T @ (R1 - R0) / 1e-7  # body-axes angular velocity, skew
        assert np.allclose((moved[:3] - qpos[:3]) / 1e-7, direction[:3], atol=1e-6)
        assert np.allclose([spin[2, 1], spin[0, 2], spin[1, 0]], direction[3:], atol=1e-6)
    T = coordinates.velocity_map(q)
    assert np.array_equal(T[:3, :3], np.eye(3)) and np.allclose(T[3:6, 3:6], angular_rate_map(q[4], q[5]))


def test_the_quadruped_stands_on_the_ground_of_its_plan():
    """Foot spheres and a ground plane with the task's friction: at the first frame every stance
    foot touches the ground (distance zero), no swing foot does."""
    problem = comorph.problem_from_spec(comorph.load_spec(QUADRUPED_SERVO))
    robot, x = problem.robot, problem.initial_guess()
    contacts = contacts_of(problem, x)
    assert contacts.feet == tuple(problem.plan.contact_names) and contacts.friction == problem.plan.friction_coefficient
    model = mujoco.MjModel.from_xml_string(mjcf_text(robot, problem.layout.design(x), contacts=contacts))
    data = mujoco.MjData(model)
    ground = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "ground")
    assert model.geom_friction[ground, 0] == problem.plan.friction_coefficient
    assert model.geom_pos[ground, 2] == pytest.approx(contacts.ground_height - FOOT_RADIUS, abs=1e-15)
    coordinates = MujocoCoordinates(model, robot, problem.layout.design(x))
    for frame in (0, 1):
        data.qpos[:] = coordinates.qpos(problem.layout.q(x)[frame])
        mujoco.mj_forward(model, data)
        for foot, stance in zip(problem.plan.contact_names, problem.plan.stance()[frame]):
            geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, foot_geom(foot))
            distance = mujoco.mj_geomDistance(model, data, geom, ground, 1.0, None)
            assert (abs(distance) < 1e-9) if stance else (distance > 0.01), (frame, foot, distance)


@pytest.mark.parametrize("spec", [FOURBAR_ARM, MIXED_ARM], ids=["fourbar_arm", "mixed_arm"])
def test_mujoco_closes_the_linkage_where_comorph_does(spec):
    """MuJoCo's linkage closed by root finding on its own kinematics (crank and coupler angles
    that bring the coupler tip onto the rocker point, from a start 0.1 rad away) puts the crank
    at comorph's closed-form servo angle, on the same branch."""
    problem = comorph.problem_from_spec(comorph.load_spec(spec))
    robot, x = problem.robot, problem.initial_guess()
    design = problem.layout.design(x)
    model = mujoco.MjModel.from_xml_string(mjcf_text(robot, design))
    data = mujoco.MjData(model)
    coordinates = MujocoCoordinates(model, robot, design)
    (tip, rocker), = coordinates.loop_site_ids
    crank, coupler = coordinates.crank_qpos[0], coordinates.coupler_qpos[0]
    for q in problem.layout.q(x):
        qpos = coordinates.qpos(q)

        def gap(angles, qpos=qpos):
            data.qpos[:] = qpos
            data.qpos[[crank, coupler]] = angles
            mujoco.mj_kinematics(model, data)
            return data.site_xpos[tip] - data.site_xpos[rocker]

        solved = scipy.optimize.least_squares(gap, qpos[[crank, coupler]] + [0.1, -0.1], xtol=1e-15, ftol=1e-15, gtol=1e-15).x
        assert np.linalg.norm(gap(solved)) < 1e-12
        assert abs(wrapped(solved[0] - robot.servo_angles(q, design).full().item())) < 1e-9


@pytest.mark.parametrize("spec, rpy_deg", [(FOURBAR_ARM, [10, 0, 25]), (MIXED_ARM, [0, 15, 30])], ids=["fourbar_arm", "mixed_arm"])
def test_a_fourbar_on_a_rotated_joint_frame_exports(spec, rpy_deg):
    """The loop plane is normal to the driven joint's axis as the parent link sees it (after the
    joint's fixed rotation): the URDF block and MuJoCo's linkage both follow it."""
    data = yaml.safe_load(spec.read_text())
    data["links"][0]["joint"]["rpy_deg"] = rpy_deg
    robot = comorph.problem_from_spec(comorph.parse_spec(data)).robot
    check_urdf(robot, robot.design_values)
    check_mjcf(robot, robot.design_values)


def test_urdf_of_a_fourbar_carries_the_linkage_and_leaves_the_joint_plain():
    problem = comorph.problem_from_spec(comorph.load_spec(bundled_spec("fourbar_arm")))
    robot = problem.robot
    root = ET.fromstring(urdf_text(robot, robot.design_values))
    block = root.find(f"{{{COMORPH_NAMESPACE}}}fourbar")
    spec = robot.spec.actuators[0]
    assert block.get("joint") == spec.joint and int(block.get("branch")) == spec.branch
    assert float(block.get("crank_length")) == 0.2 and float(block.get("coupler_length")) == 0.2
    assert [block.find(f"{{{COMORPH_NAMESPACE}}}{t}").get("link") for t in ("servo", "rocker")] == ["base", "link1"]
    joint = root.find(f"joint[@name='{spec.joint}']")
    assert joint.get("type") == "revolute" and float(joint.find("limit").get("upper")) == pytest.approx(np.deg2rad(190), rel=1e-15)
    assert spec.joint not in [t.find("joint").get("name") for t in root.findall("transmission")]
    assert float(block.get("servo_upper")) == pytest.approx(np.deg2rad(spec.servo_upper_deg), rel=1e-15)


# ---- a legged run from the command line -----------------------------------------------------


@pytest.fixture(scope="module")
def legged_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("runs") / "quadruped"
    done = comorph_cli("optimize", QUADRUPED_SERVO, "--iterations", 3, "--out", run, "--no-report", "--no-verify")
    assert done.returncode == 0, done.stderr
    done = comorph_cli("export", run)
    assert done.returncode == 0, done.stderr
    return run


def test_legged_csv_has_the_contact_forces_of_result_json(legged_run):
    """The contact forces of the 1 kHz CSV are forces_at's; on the rows at frame times, result.json's."""
    result = json.loads((legged_run / "result.json").read_text())
    problem = comorph.problem_from_spec(comorph.load_spec(legged_run / "spec.yaml"))
    feet, times = problem.plan.contact_names, problem.plan.times
    for label in ("initial", "final"):
        x = np.array(result[f"x_{label}"])
        columns = read_csv(legged_run / "export" / f"{label}_quadruped_servo_motion.csv")
        written = np.stack([np.column_stack([columns[f"{foot}_f{a}_N"] for a in "xyz"]) for foot in feet], axis=1)
        assert np.allclose(written, problem.forces_at(x, columns["time_s"])[1], rtol=0, atol=1e-12)
        rows = [int(np.argmin(np.abs(columns["time_s"] - t))) for t in times]
        on_frame = np.abs(columns["time_s"][rows] - times) < 1e-9  # frames on the 1 kHz grid (0, 0.5, 1, 1.5, 2 s)
        assert on_frame.sum() >= 5
        forces = np.array(result[label]["contact_forces"])  # (frames, contacts, 3)
        assert np.allclose(written[rows][on_frame], forces[on_frame], rtol=0, atol=1e-9)
        swing = ~problem.plan.stance()
        assert swing.any() and np.all(forces[swing] == 0.0) and np.all(forces[~swing][:, 2] > 0.0)
        both_swing = swing[:-1] & swing[1:]  # (intervals, feet): zero all the way between two swing frames
        for i, c in zip(*np.nonzero(both_swing)):
            between = (columns["time_s"] >= times[i]) & (columns["time_s"] <= times[i + 1])
            assert np.all(written[between, c] == 0.0)
        q = np.array(result[label]["q"])
        knee = 6 + problem.robot.joint_names.index("lf_knee")
        assert np.allclose(columns["base_z_q_m"][rows][on_frame], q[on_frame, 2], rtol=0, atol=1e-12)
        assert np.allclose(columns["lf_knee_q_rad"][rows][on_frame], q[on_frame, knee], rtol=0, atol=1e-9)


def test_legged_exports_load_as_floating_robots(legged_run):
    result = json.loads((legged_run / "result.json").read_text())
    problem = comorph.problem_from_spec(comorph.load_spec(legged_run / "spec.yaml"))
    robot, x = problem.robot, np.array(result["x_final"])
    design = problem.layout.design(x)
    text = (legged_run / "export" / "final_quadruped_servo.urdf").read_text()
    model, index_q, index_v = pinocchio_from_urdf(robot, text)
    q, qd, qdd = next(random_states(robot, seed=6))
    qp, vp, ap, back = pinocchio_state(robot, model, index_q, index_v, q, qd, qdd)
    assert np.allclose(back(pin.rnea(model, model.createData(), qp, vp, ap)), robot.inverse_dynamics(q, qd, qdd, design).full().ravel(), atol=1e-9)
    assert (legged_run / "export" / "final_quadruped_servo.xml").read_text() == mjcf_text(robot, design, contacts=contacts_of(problem, x))


@pytest.mark.slow
def test_simulate_command_reports_the_base_of_a_legged_robot(legged_run):
    done = comorph_cli("simulate", legged_run)
    assert done.returncode == 0, done.stderr
    for text in ("initial", "final", "base position error", "base tilt", "fell", "lf_knee_servo Pearson r", "peak over all actuators"):
        assert text in done.stdout


def test_a_folded_mimic_joint_exports_as_a_joint_that_follows_its_master(tmp_path):
    """A folded mimic (the right knee at -1.5 q_left_knee + 0.3): the URDF writes it as a joint with
    <mimic>, which Pinocchio reads as an ordinary joint; set from its master with its force folded
    back (the verification's twin), Pinocchio's RNEA on it is comorph's. In the MJCF an equality
    holds it at its master: at comorph's state the constraint is met and the hand is where comorph
    puts it."""
    from comorph.model.urdf_import import imported
    from comorph.replay.dense_dynamics import PinocchioTwin

    urdf = tmp_path / "mimic.urdf"
    urdf.write_text((Path(__file__).parent / "data" / "legged_tree.urdf").read_text().replace(
        '<joint name="right_knee" type="revolute">', '<joint name="right_knee" type="revolute"><mimic joint="left_knee" multiplier="-1.5" offset="0.3"/>'
    ))
    overlay = tmp_path / "overlay.yaml"
    overlay.write_text(yaml.safe_dump({"mimic": "folded", "end_effectors": [{"name": "toe", "link": "right_shin", "offset": [0.0, 0.0, -0.2]}], "task": {"frames": 3, "duration": 1.0}}))
    robot = comorph.build_robot(imported(urdf, overlay).spec)
    design = robot.design_values
    text = urdf_text(robot, design)
    assert '<mimic joint="left_knee" multiplier="-1.5" offset="0.3" />' in text
    twin = PinocchioTwin(robot, design)
    assert twin.model.nq == robot.nq + 1  # the mimic is a joint of its own to Pinocchio
    for q, qd, qdd in random_states(robot, 13):
        tau = twin.to_comorph(q, pin.rnea(twin.model, twin.data, *twin.state(q, qd, qdd)))
        assert np.allclose(tau, robot.inverse_dynamics(q, qd, qdd, design).full().ravel(), rtol=0, atol=1e-9)
    model = mujoco.MjModel.from_xml_string(mjcf_text(robot, design))
    data = mujoco.MjData(model)
    coordinates = MujocoCoordinates(model, robot, design)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, end_effector_site("toe"))
    for q, qd, _ in random_states(robot, 14):
        data.qpos[:], data.qvel[:] = coordinates.qpos(q), coordinates.qvel(q, qd)
        mujoco.mj_forward(model, data)
        equality = data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        assert equality.sum() == 1 and abs(data.efc_pos[equality]).max() < 1e-12  # q_mimic - (0.3 - 1.5 q_master)
        assert abs(data.efc_vel[equality]).max() < 1e-12
        assert np.allclose(data.site_xpos[site], robot.end_effector_positions(q, design).full().ravel(), rtol=0, atol=1e-12)
    # MuJoCo's forward dynamics under comorph's servo torques (a servo per joint coordinate, the
    # mimic's force carried by its master's) gives comorph's accelerations: the equality carries
    # the mimic's torque, and no limit of its own acts on it.
    assert all(a.kind == "rotary" for a in robot.actuators) and robot.na == robot.nv
    rng = np.random.default_rng(15)
    for _ in range(4):  # inside the joints' ranges, where MuJoCo's own joint limits stay inactive
        q = rng.uniform(np.maximum(robot.joint_lower, -1.5) + 0.05, np.minimum(robot.joint_upper, 1.5) - 0.05)
        qd, qdd = rng.normal(size=robot.nv), rng.normal(size=robot.nv) * 5
        data.qpos[:], data.qvel[:] = coordinates.qpos(q), coordinates.qvel(q, qd)
        torques = robot.inverse_dynamics(q, qd, qdd, design).full().ravel()
        data.ctrl[actuator_indices(model, robot)] = np.linalg.solve(robot.moment_arms(q, design).full(), torques)
        mujoco.mj_forward(model, data)
        # To 1 % (MuJoCo's equality is soft: impedance 0.9999, as the four-bar loop's); its own limit made it 100 times off.
        assert np.allclose(data.qacc[coordinates.joint_dof], qdd, rtol=0, atol=1e-2 * max(1.0, np.abs(qdd).max())), data.qacc[coordinates.joint_dof] - qdd
