"""URDF, MJCF and CSV exports against independent readers: Pinocchio, MuJoCo, the csv module.

Each export is loaded by the tool it is meant for and its dynamics compared with comorph's at
random states, for the initial design, a random design and an optimised design.
"""

import csv
import json
import subprocess
import sys
import xml.etree.ElementTree as ET

import casadi as ca
import mujoco
import numpy as np
import pinocchio as pin
import pytest
import yaml

import comorph
from comorph.errors import ComorphError
from comorph.examples import bundled_spec, bundled_specs
from comorph.results.csv_export import motion_csv_text
from comorph.results.design_bodies import design_bodies
from comorph.results.mjcf_export import actuator_indices, dof_indices, end_effector_site, mjcf_text
from comorph.results.urdf_export import COMORPH_NAMESPACE, motion_ratings, urdf_text
from conftest import SPATIAL_ARM, random_design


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


def random_states(robot, seed, count=5):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield rng.uniform(-np.pi, np.pi, robot.nq), rng.normal(size=robot.nv) * 3, rng.normal(size=robot.nv) * 10


def pinocchio_from_urdf(robot, text):
    model = pin.buildModelFromXML(text)
    gravity = ET.fromstring(text).find(f"{{{COMORPH_NAMESPACE}}}gravity")
    model.gravity.linear = np.array(gravity.get("xyz").split(), dtype=float)
    # Pinocchio orders joints depth-first; map comorph's joint order onto its q indices.
    index = np.array([model.joints[model.getJointId(name)].idx_q for name in robot.joint_names])
    return model, index


def local_point(robot, link, anchor, offset, design):
    return ca.Function("point", [robot.p], [robot.local_point(link, anchor, offset)])(design).full().ravel()


def link_pose(model, data, name):
    """(R_WL, p_WL) of a link frame; the base is the world."""
    frame = model.getFrameId(name)
    placement = data.oMf[frame]
    return placement.rotation, placement.translation


def check_urdf(robot, design):
    text = urdf_text(robot, design)
    model, index = pinocchio_from_urdf(robot, text)
    data = model.createData()
    assert model.nq == robot.nq
    assert np.allclose(model.lowerPositionLimit[index], robot.joint_lower, atol=1e-15)
    assert np.allclose(model.upperPositionLimit[index], robot.joint_upper, atol=1e-15)
    assert sum(inertia.mass for inertia in model.inertias) == pytest.approx(robot.total_mass(design), rel=1e-14)
    linear = ET.fromstring(text).findall(f"{{{COMORPH_NAMESPACE}}}linear_actuator")
    assert [a.get("name") for a in linear] == [robot.actuator_names[k] for k in robot.linear_actuator_indices]
    for q, qd, qdd in random_states(robot, seed=11):
        qp, vp, ap = (np.zeros(robot.nq) for _ in range(3))
        qp[index], vp[index], ap[index] = q, qd, qdd
        reference = pin.rnea(model, data, qp, vp, ap)[index]
        ours = robot.inverse_dynamics(q, qd, qdd, design).full().ravel()
        assert np.allclose(ours, reference, rtol=0, atol=1e-9)
        pin.framesForwardKinematics(model, data, qp)
        for ee, p_WE in zip(robot.spec.end_effectors, robot.end_effector_positions(q, design).full().reshape(-1, 3)):
            R_WL, p_WL = link_pose(model, data, ee.link)
            assert np.allclose(p_WL + R_WL @ local_point(robot, ee.link, ee.anchor, ee.offset, design), p_WE, atol=1e-12)
        # The <comorph:linear_actuator> points, placed on Pinocchio's link frames, give comorph's lengths.
        lengths = []
        for actuator in linear:
            ends = []
            for tag in ("attach_from", "attach_to"):
                end = actuator.find(f"{{{COMORPH_NAMESPACE}}}{tag}")
                R_WL, p_WL = link_pose(model, data, end.get("link"))
                ends.append(p_WL + R_WL @ np.array(end.get("xyz").split(), dtype=float))
            lengths.append(np.linalg.norm(ends[1] - ends[0]))
        assert np.allclose(lengths, robot.actuator_lengths(q, design).full().ravel(), atol=1e-12)


def check_mjcf(robot, design):
    model = mujoco.MjModel.from_xml_string(mjcf_text(robot, design))
    data = mujoco.MjData(model)
    dof, act = dof_indices(model, robot), actuator_indices(model, robot)
    assert model.nv == robot.nv and model.nu == robot.na
    assert np.allclose(model.opt.gravity, robot.gravity)
    assert np.all(model.geom_contype == 0) and np.all(model.geom_conaffinity == 0)
    joint_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in robot.joint_names]
    assert np.allclose(model.jnt_range[joint_ids], np.column_stack([robot.joint_lower, robot.joint_upper]))
    mass_matrix = np.zeros((model.nv, model.nv))
    zero = np.zeros(robot.nv)
    for q, qd, _ in random_states(robot, seed=12):
        data.qpos[dof], data.qvel[dof], data.ctrl[:] = q, qd, 0.0
        mujoco.mj_forward(model, data)
        assert data.ncon == 0
        mujoco.mj_fullM(model, data, mass_matrix)
        gravity = robot.inverse_dynamics(q, zero, zero, design).full().ravel()
        ours_mass = np.column_stack([robot.inverse_dynamics(q, zero, e, design).full().ravel() - gravity for e in np.eye(robot.nv)])
        ours_bias = robot.inverse_dynamics(q, qd, zero, design).full().ravel()
        assert np.abs(mass_matrix[np.ix_(dof, dof)] - ours_mass).max() <= 1e-9 * np.abs(ours_mass).max()
        assert np.abs(data.qfrc_bias[dof] - ours_bias).max() <= 1e-9 * np.abs(ours_bias).max()
        linear_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, robot.actuator_names[k]) for k in robot.linear_actuator_indices]
        assert np.allclose(data.ten_length[linear_ids], robot.actuator_lengths(q, design).full().ravel(), atol=1e-12)
        for name, p_WE in zip(robot.end_effector_names, robot.end_effector_positions(q, design).full().reshape(-1, 3)):
            assert np.allclose(data.site_xpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, end_effector_site(name))], p_WE, atol=1e-12)
        # A unit control on actuator k produces generalised forces equal to comorph's moment-arm
        # column: for a tendon, +d(length)/dq, so a positive control extends the actuator.
        moment_arms = robot.moment_arms(q, design).full()
        for k in range(robot.na):
            for sign in (1.0, -1.0):
                data.ctrl[:] = 0.0
                data.ctrl[act[k]] = sign
                mujoco.mj_forward(model, data)
                assert np.allclose(data.qfrc_actuator[dof], sign * moment_arms[:, k], atol=1e-12)


def unsupported_actuators(robot):
    return [a for a in robot.actuators if a.kind not in ("rotary", "linear")]


def exportable(robot):
    return robot.spec.base.type == "fixed" and not unsupported_actuators(robot)


def check_export_or_refusal(robot, design, check, write):
    """Fixed-base robots with rotary and linear actuators are exported; a floating base or another
    actuator kind (a four-bar) gets one line saying which."""
    unsupported = unsupported_actuators(robot)
    if robot.spec.base.type != "fixed":
        with pytest.raises(ComorphError, match=f"^base.type: a {robot.spec.base.type} base cannot be exported"):
            write(robot, design)
    elif unsupported:
        with pytest.raises(ComorphError, match=f"{unsupported[0].name}.*{unsupported[0].kind} actuators cannot be exported"):
            write(robot, design)
    else:
        check(robot, design)


def test_urdf_loads_in_pinocchio_with_comorphs_dynamics(problem):
    for design in designs_of(problem).values():
        check_export_or_refusal(problem.robot, design, check_urdf, urdf_text)


def test_mjcf_loads_in_mujoco_with_comorphs_dynamics(problem):
    for design in designs_of(problem).values():
        check_export_or_refusal(problem.robot, design, check_mjcf, mjcf_text)


def test_exports_of_an_optimised_design(manipulator, optimised_manipulator):
    design = manipulator.layout.design(optimised_manipulator)
    check_urdf(manipulator.robot, design)
    check_mjcf(manipulator.robot, design)


def test_every_bundled_example_exports_or_says_why_not():
    assert bundled_specs()
    exported = 0
    for path in bundled_specs():
        robot = comorph.problem_from_spec(comorph.load_spec(path)).robot
        check_export_or_refusal(robot, robot.design_values, check_urdf, urdf_text)
        check_export_or_refusal(robot, robot.design_values, check_mjcf, mjcf_text)
        exported += exportable(robot)
    assert exported >= 1  # the manipulator at least


def test_urdf_ratings_are_the_peak_joint_torque_and_speed_of_the_motion(manipulator, optimised_manipulator):
    robot, x = manipulator.robot, optimised_manipulator
    ratings = motion_ratings(manipulator, x)
    q, tau = manipulator.layout.q(x), manipulator.layout.tau(x)
    torque = np.array([robot.moment_arms(qi, manipulator.layout.design(x)).full() @ ti for qi, ti in zip(q, tau)])
    assert np.allclose(ratings.effort, np.abs(torque).max(axis=0), rtol=1e-12)
    assert np.allclose(ratings.velocity, np.abs(np.gradient(q, manipulator.plan.dt, axis=0, edge_order=2)).max(axis=0), rtol=1e-12)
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
    model, index = pinocchio_from_urdf(robot, (exported_run / "export" / "final_manipulator_linear.urdf").read_text())
    q, qd, qdd = next(random_states(robot, seed=5))
    qp, vp, ap = np.zeros(robot.nq), np.zeros(robot.nq), np.zeros(robot.nq)
    qp[index], vp[index], ap[index] = q, qd, qdd
    assert np.allclose(pin.rnea(model, model.createData(), qp, vp, ap)[index], robot.inverse_dynamics(q, qd, qdd, design).full().ravel(), atol=1e-9)
    mjcf = (exported_run / "export" / "final_manipulator_linear.xml").read_text()
    assert mjcf == mjcf_text(robot, design)


def test_csv_reads_back_as_result_json(exported_run):
    result = json.loads((exported_run / "result.json").read_text())
    robot_joints, actuators = result["joints"], result["actuators"]
    for label in ("initial", "final"):
        columns = read_csv(exported_run / "export" / f"{label}_manipulator_linear_motion.csv")
        point = result[label]
        q, tau, lengths = np.array(point["q"]), np.array(point["tau"]), np.array(point["actuator_lengths"])
        times = np.array(result["times"])
        dt = times[1] - times[0]
        assert np.array_equal(columns["time_s"], times)
        assert np.array_equal(np.column_stack([columns[f"{j}_q_rad"] for j in robot_joints]), q)
        assert np.array_equal(np.column_stack([columns[f"{a}_force_N"] for a in actuators]), tau)
        assert np.array_equal(np.column_stack([columns[f"{a}_length_m"] for a in actuators]), lengths)
        # Velocities: central differences inside, one-sided second order at the ends (np.gradient's
        # edge_order=2 is the same rule); accelerations: second differences, ends copy their neighbour.
        qd = np.column_stack([columns[f"{j}_qd_rad_per_s"] for j in robot_joints])
        assert np.allclose(qd, np.gradient(q, dt, axis=0, edge_order=2), rtol=0, atol=1e-9)
        second = np.diff(q, 2, axis=0) / dt**2
        qdd = np.column_stack([columns[f"{j}_qdd_rad_per_s2"] for j in robot_joints])
        assert np.allclose(qdd, np.vstack([second[:1], second, second[-1:]]), rtol=0, atol=1e-8)


def test_csv_names_a_rotary_actuator_in_newton_metres(problem):
    header = motion_csv_text(problem, problem.initial_guess()).splitlines()[0].split(",")
    for actuator in problem.robot.actuators:
        expected = f"{actuator.name}_force_N" if actuator.kind == "linear" else f"{actuator.name}_torque_N_m"
        assert expected in header
    assert header[0] == "time_s" and all(any(name.endswith(unit) for unit in ("_s", "_rad", "_rad_per_s", "_rad_per_s2", "_N", "_N_m", "_m")) for name in header)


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


def test_a_floating_base_is_refused_in_one_line():
    data = yaml.safe_load(bundled_spec("manipulator_linear").read_text())
    data["base"] = {"name": "base", "type": "floating", "length": 0.2, "width": 0.2, "height": 0.1, "mass": 5.0}
    data["task"]["base_position"] = [[0.0, 0.0, 0.5]] * data["task"]["frames"]
    problem = comorph.problem_from_spec(comorph.parse_spec(data))
    robot = problem.robot
    for write in (urdf_text, mjcf_text):
        with pytest.raises(ComorphError, match="^base.type: a floating base cannot be exported"):
            write(robot, robot.design_values)
    still = problem.layout.pack(robot.design_values, np.zeros((problem.plan.frames, robot.nq)), np.zeros((problem.plan.frames, robot.na)))
    with pytest.raises(ComorphError, match="^base.type"):
        motion_csv_text(problem, still)
