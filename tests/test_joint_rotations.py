"""Joints with a fixed origin rotation (`rpy_deg`, URDF's `<origin rpy>`): dynamics and kinematics
against Pinocchio, fixed and floating base, URDF and MJCF exports, four-bars on a rotated joint."""

import copy
import xml.etree.ElementTree as ET

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
import yaml

import comorph
from comorph.examples import bundled_spec
from comorph.export.design_bodies import design_bodies
from comorph.export.mjcf_export import mjcf_text
from comorph.export.urdf_export import urdf_text
from comorph.model.robot import build_robot
from comorph.model.spatial import rotation_quaternion, rotation_rpy, rpy_rotation
from conftest import MIXED_ARM, SPATIAL_ARM, random_design
from pinocchio_reference import floating_state, pinocchio_model
from test_exports import check_mjcf, check_urdf


def with_random_rotations(path, seed, joints=None):
    """The spec at `path` with a random non-zero rpy_deg on every joint (or the named ones)."""
    data = yaml.safe_load(path.read_text())
    rng = np.random.default_rng(seed)
    for link in data["links"]:
        if joints is None or link["joint"]["name"] in joints:
            link["joint"]["rpy_deg"] = [float(v) for v in rng.uniform(-170, 170, 3)]
    return data


def rotated_robot(path, seed):
    return build_robot(comorph.parse_spec(with_random_rotations(path, seed)))


def test_rpy_rotation_is_urdfs_fixed_axis_convention_and_inverts():
    rng = np.random.default_rng(0)
    for _ in range(20):
        rpy = rng.uniform(-180, 180, 3)
        R = rpy_rotation(rpy)
        # URDF: roll about the fixed x, then pitch about the fixed y, then yaw about the fixed z.
        reference = pin.rpy.rpyToMatrix(*np.deg2rad(rpy))
        assert np.allclose(R, reference, atol=1e-14)
        assert np.allclose(rpy_rotation(np.rad2deg(rotation_rpy(R))), R, atol=1e-12)
        w, x, y, z = rotation_quaternion(R)
        assert np.allclose(pin.Quaternion(w, x, y, z).toRotationMatrix(), R, atol=1e-12)
    for R in (np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1]), rpy_rotation([10, 90, -30]), rpy_rotation([0, -90, 40])):
        w, x, y, z = rotation_quaternion(R)
        assert np.allclose(pin.Quaternion(w, x, y, z).toRotationMatrix(), R, atol=1e-12)
        assert np.allclose(rpy_rotation(np.rad2deg(rotation_rpy(R))), R, atol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_fixed_base_dynamics_and_kinematics_with_rotated_joints_match_pinocchio(seed):
    robot = rotated_robot(SPATIAL_ARM, seed)
    assert all(np.abs(rpy_rotation(link.joint.rpy_deg) - np.eye(3)).max() > 0.1 for link in robot.spec.links)
    rng = np.random.default_rng(seed)
    design = random_design(robot, rng)
    model = pinocchio_model(robot, design)
    data = model.createData()
    zero = np.zeros(robot.nv)
    for _ in range(5):
        q, qd, qdd = rng.uniform(-np.pi, np.pi, robot.nq), rng.normal(size=robot.nv) * 3, rng.normal(size=robot.nv) * 10
        assert np.allclose(robot.inverse_dynamics(q, qd, qdd, design).full().ravel(), pin.rnea(model, data, q, qd, qdd), rtol=0, atol=1e-9)
        bias = robot.inverse_dynamics(q, zero, zero, design).full().ravel()
        mass = np.column_stack([robot.inverse_dynamics(q, zero, e, design).full().ravel() - bias for e in np.eye(robot.nv)])
        reference = np.triu(pin.crba(model, data, q))
        assert np.allclose(mass, reference + np.triu(reference, 1).T, atol=1e-9)
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        for ee, p_WE in zip(robot.spec.end_effectors, robot.end_effector_positions(q, design).full().reshape(-1, 3)):
            local = ca.Function("p_LE", [robot.p], [robot.local_point(ee.link, ee.anchor, ee.offset)])(design).full().ravel()
            assert np.allclose(p_WE, data.oMf[model.getFrameId(ee.link)].act(local), atol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_floating_base_dynamics_with_rotated_joints_match_pinocchio_free_flyer(seed):
    robot = rotated_robot(bundled_spec("quadruped_servo", "paper.yaml"), seed)
    rng = np.random.default_rng(seed)
    design = random_design(robot, rng)
    model = pinocchio_model(robot, design)
    data = model.createData()
    for _ in range(4):
        q = np.concatenate([rng.normal(size=3), rng.uniform(-1.2, 1.2, 3), rng.uniform(-1.5, 1.5, robot.nq - 6)])
        qd, qdd = rng.normal(size=robot.nv) * 2, rng.normal(size=robot.nv) * 5
        q_pin, v_pin, a_pin, to_comorph = floating_state(q, qd, qdd)
        reference = to_comorph(pin.rnea(model, data, q_pin, v_pin, a_pin))
        assert np.allclose(robot.inverse_dynamics(q, qd, qdd, design).full().ravel(), reference, rtol=0, atol=1e-9)
        pin.forwardKinematics(model, data, q_pin)
        pin.updateFramePlacements(model, data)
        for ee, p_WE in zip(robot.spec.end_effectors, robot.end_effector_positions(q, design).full().reshape(-1, 3)):
            local = ca.Function("p_LE", [robot.p], [robot.local_point(ee.link, ee.anchor, ee.offset)])(design).full().ravel()
            assert np.allclose(p_WE, data.oMf[model.getFrameId(ee.link)].act(local), atol=1e-12)


@pytest.mark.parametrize("seed", range(2))
def test_urdf_and_mjcf_exports_carry_the_joint_rotations(seed):
    """check_urdf / check_mjcf compare Pinocchio's and MuJoCo's dynamics, kinematics and
    actuator lengths of the exported files with comorph's at random states."""
    robot = rotated_robot(SPATIAL_ARM, seed)
    for design in (robot.design_values, random_design(robot, np.random.default_rng(seed))):
        check_urdf(robot, design)
        check_mjcf(robot, design)
    origins = ET.fromstring(urdf_text(robot, robot.design_values)).findall("joint/origin")
    for origin, link in zip(origins, robot.spec.links):
        written = np.array(origin.get("rpy").split(), dtype=float)
        assert np.allclose(rpy_rotation(np.rad2deg(written)), rpy_rotation(link.joint.rpy_deg), atol=1e-15)
    bodies = design_bodies(robot, robot.design_values)
    assert all(np.allclose(b.joint_rotation, rpy_rotation(s.joint.rpy_deg)) for b, s in zip(bodies.links, robot.spec.links))
    assert "quat=" in mjcf_text(robot, robot.design_values)


def test_a_four_bar_on_a_rotated_joint_is_the_same_linkage_turned_rigidly():
    """Turning the shoulder joint frame by R and the base-side servo point with it turns the whole
    loop rigidly: the moment arm h is unchanged and every loop point is R times the original."""
    plain = build_robot(comorph.load_spec(MIXED_ARM))
    data = yaml.safe_load(MIXED_ARM.read_text())
    rpy = [25.0, -40.0, 65.0]
    R = rpy_rotation(rpy)
    data["links"][0]["joint"]["rpy_deg"] = rpy
    servo = data["actuators"][0]["servo"]
    servo["offset"] = [float(v) for v in R @ np.array(servo["offset"], dtype=float)]
    turned = build_robot(comorph.parse_spec(copy.deepcopy(data)))
    design = plain.design_values
    rng = np.random.default_rng(4)
    for q1 in np.deg2rad(np.linspace(40, 150, 6)):
        q = np.array([q1, *rng.uniform(-1, 1, 2)])
        assert np.abs(turned.loop_closure_residuals(q, design).full()).max() <= 1e-12
        h_plain = plain.moment_arms(q, design).full()[0, 0]
        h_turned = turned.moment_arms(q, design).full()[0, 0]
        assert np.isclose(h_turned, h_plain, rtol=1e-10, atol=1e-12)
        assert np.allclose(turned.fourbar_points(q, design).full(), R @ plain.fourbar_points(q, design).full(), atol=1e-12)
        # The rocker point from the loop is the child link's own point, placed by the link kinematics.
        rocker = data["actuators"][0]["rocker"]
        p_world = ca.Function("p", [turned.q, turned.p], [turned.point_in_world("upper", "start", rocker["offset"])])(q, design).full().ravel()
        assert np.allclose(turned.fourbar_points(q, design).full()[:, 2], p_world, atol=1e-12)
