"""comorph's symbolic kinematics and inverse dynamics against Pinocchio at random states."""

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from conftest import random_design
from pinocchio_reference import pinocchio_model


@pytest.mark.parametrize("seed", range(5))
def test_inverse_dynamics_matches_pinocchio_rnea(problem, seed):
    robot = problem.robot
    rng = np.random.default_rng(seed)
    design = random_design(robot, rng)
    model = pinocchio_model(robot, design)
    data = model.createData()
    for _ in range(10):
        q, qd, qdd = rng.uniform(-np.pi, np.pi, robot.nq), rng.normal(size=robot.nv) * 3, rng.normal(size=robot.nv) * 10
        ours = robot.inverse_dynamics(q, qd, qdd, design).full().ravel()
        reference = pin.rnea(model, data, q, qd, qdd)
        assert np.allclose(ours, reference, rtol=0, atol=1e-9), (ours, reference)


def test_mass_matrix_is_symmetric_positive_definite_and_matches_pinocchio(problem):
    robot = problem.robot
    rng = np.random.default_rng(7)
    design = random_design(robot, rng)
    model = pinocchio_model(robot, design)
    data = model.createData()
    q = rng.uniform(-np.pi, np.pi, robot.nq)
    zero = np.zeros(robot.nv)
    bias = robot.inverse_dynamics(q, zero, zero, design).full().ravel()
    mass = np.column_stack([robot.inverse_dynamics(q, zero, e, design).full().ravel() - bias for e in np.eye(robot.nv)])
    reference = np.triu(pin.crba(model, data, q))  # older Pinocchio fills only the upper triangle
    assert np.allclose(mass, reference + np.triu(reference, 1).T, atol=1e-9)
    assert np.allclose(mass, mass.T, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(mass) > 0)


def test_end_effector_positions_match_pinocchio_forward_kinematics(problem):
    robot = problem.robot
    rng = np.random.default_rng(3)
    design = random_design(robot, rng)
    model = pinocchio_model(robot, design)
    data = model.createData()
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, robot.nq)
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        ours = robot.end_effector_positions(q, design).full().reshape(-1, 3)
        for k, ee in enumerate(robot.spec.end_effectors):
            local = ca.Function("p_LE", [robot.p], [robot.local_point(ee.link, ee.anchor, ee.offset)])(design).full().ravel()
            assert np.allclose(ours[k], data.oMf[model.getFrameId(ee.link)].act(local), atol=1e-12)


def test_total_mass_of_the_manipulator_counts_links_and_payload(manipulator):
    robot = manipulator.robot
    # Four 4 cm x 4 cm links of 1000 kg/m^3 totalling 1.0 m, plus the 5 kg object.
    assert robot.total_mass(robot.design_values) == pytest.approx(1000 * 0.04 * 0.04 * 1.0 + 5.0, rel=1e-12)
