"""Tetrabot (the paper's section 5.5): the rolling gait's tetrahedron, its balance and joint limits,
the mirrored last pose, the walking spec, symmetric legs, optimised rolls against the spec-built
Pinocchio twin, and bad roll gaits."""

import copy
import itertools

import numpy as np
import pytest
import yaml

import comorph
from comorph import OptimizeOptions, SpecError, TaskError, optimize
from comorph.examples import bundled_spec
from comorph.model.spatial import rpy_rotation
from comorph.plan.balance import centre_of_mass_margin, support_halfplanes
from comorph.plan.rolling import ROLL_ANGLE, rolled, tetrahedron
from comorph.problem.forces import friction_pyramid
from conftest import random_design
from pinocchio_reference import assert_physical

ROLLING = bundled_spec("tetrabot", "rolling.yaml")
WALKING = bundled_spec("tetrabot", "walking.yaml")
MIRROR = np.diag([1.0, -1.0, 1.0])  # the vertical plane through the rolling edge


@pytest.fixture(scope="module")
def rolling():
    return comorph.problem_from_spec(comorph.load_spec(ROLLING))


@pytest.fixture(scope="module")
def rolling_x0(rolling):
    return rolling.initial_guess()


def _gait(problem):
    return problem.robot.spec.task.gait


def _base_rotation(q_row) -> np.ndarray:
    yaw, pitch, roll = q_row[3:6]
    return rpy_rotation(np.rad2deg([roll, pitch, yaw]))


def test_rolling_feet_are_the_vertices_of_the_rolling_tetrahedron(rolling):
    plan, gait = rolling.plan, _gait(rolling)
    s = gait.edge_length
    plus, minus, back, top = gait.feet
    vertices = tetrahedron(s)
    first = np.array([plan.targets[f][0] for f in gait.feet])
    last = np.array([plan.targets[f][-1] for f in gait.feet])
    for corners in (first, last):  # a regular tetrahedron of side s at both ends
        distances = [np.linalg.norm(a - b) for i, a in enumerate(corners) for b in corners[i + 1 :]]
        assert np.allclose(distances, s, atol=1e-12)
    assert np.allclose(first[:3, 2], 0.0) and first[3, 2] == pytest.approx(s * np.sqrt(2 / 3))
    assert np.allclose(last, [rolled(v, ROLL_ANGLE) for v in vertices.values()], atol=1e-12)  # the rolled tetrahedron
    assert np.allclose(plan.targets[plus], vertices["edge_plus"]) and np.allclose(plan.targets[minus], vertices["edge_minus"])
    height = s * np.sqrt(3) / 2  # of a face: the distance of the back and top vertices from the edge
    for foot in (back, top):
        path = plan.targets[foot]
        assert np.allclose(path[:, 0], 0.0) and np.allclose(np.hypot(path[:, 1], path[:, 2]), height)  # on its vertex's arc
        assert (path[:, 2] >= -1e-12).all()
    # The top foot lands before the back foot lifts; in between, four feet are down.
    stance = plan.stance()
    assert stance.sum(axis=1).min() == 3 and stance.all(axis=1).sum() == 4
    landed, lifted = np.flatnonzero(plan.contacts[top])[0], np.flatnonzero(~plan.contacts[back])[0]
    assert 0 < landed < lifted < plan.frames - 1
    assert np.allclose(plan.targets[top][landed:], rolled(vertices["top"], ROLL_ANGLE))
    assert np.allclose(plan.targets[back][:lifted], vertices["back"])


def test_the_last_rolling_pose_is_the_first_mirrored_with_top_and_back_feet_swapped(rolling, rolling_x0):
    plan, gait, robot = rolling.plan, _gait(rolling), rolling.robot
    plus, minus, back, top = gait.feet
    swap = {plus: plus, minus: minus, back: top, top: back}
    assert np.allclose(plan.base_position[-1], MIRROR @ plan.base_position[0], atol=1e-12)
    q = rolling.layout.q(rolling_x0)
    R_first, R_last = _base_rotation(q[0]), _base_rotation(q[-1])
    assert np.allclose(R_last, MIRROR @ R_first @ MIRROR, atol=1e-6)  # rolled by 109.47 deg = mirrored
    assert np.rad2deg(q[0, 5] - q[-1, 5]) == pytest.approx(np.rad2deg(ROLL_ANGLE), abs=1e-5)
    assert np.allclose(q[:, 3:5], 0.0)  # roll only
    feet = {i: dict(zip(robot.end_effector_names, robot.end_effector_positions(q[i], robot.design_values).full().reshape(-1, 3))) for i in (0, -1)}
    for foot in gait.feet:
        assert np.allclose(feet[-1][foot], MIRROR @ feet[0][swap[foot]], atol=1e-8)
        # In the body's own frame, too: the last stance is the first one's mirror image.
        in_body_last = R_last.T @ (feet[-1][foot] - q[-1, :3])
        in_body_first = R_first.T @ (feet[0][swap[foot]] - q[0, :3])
        assert np.allclose(in_body_last, MIRROR @ in_body_first, atol=1e-6)


def test_the_initial_rolling_motion_is_valid_balanced_and_inside_the_joint_limits(rolling, rolling_x0):
    robot, x = rolling.robot, rolling_x0
    assert rolling.constraint_error(x) <= 1e-6 and rolling.inequality_violation(x) <= 1e-9
    q = rolling.layout.q(x)
    assert (q >= robot.joint_lower - 1e-12).all() and (q <= robot.joint_upper + 1e-12).all()
    design = robot.design_values
    margin = _gait(rolling).com_margin
    # The centre of mass is inside the polygon of the feet the IK actually put down, at every frame.
    stance = rolling.plan.stance()
    for i in range(rolling.plan.frames):
        feet = robot.end_effector_positions(q[i], design).full().reshape(-1, 3)
        down = feet[[robot.end_effector_names.index(n) for n, on in zip(rolling.plan.contact_names, stance[i]) if on]]
        assert np.allclose(down[:, 2], 0.0, atol=1e-9)
        normals, offsets = support_halfplanes(down[:, :2])
        com = robot.centre_of_mass(q[i], design).full().ravel()
        assert (normals @ com[:2] - offsets).min() >= margin - 1e-6, i
    assert centre_of_mass_margin(robot, rolling.plan, q, design).min() >= margin - 1e-6
    forces = rolling.layout.contact_forces(x)
    G = friction_pyramid(rolling.plan.friction_coefficient)
    assert (np.einsum("ij,fcj->fci", G, forces)[stance] >= -1e-9).all()
    assert np.all(forces[~stance] == 0.0)


def leg_angles(robot, angles):
    """q with the body at the origin, level, and the same (yaw, hip, knee, ankle) on every leg."""
    return np.concatenate([np.zeros(6), np.tile(angles, len(robot.link_names) // 4)])


HALF_TURN_Z = np.diag([-1.0, -1.0, 1.0])  # takes the front leg to the back one, the left leg to the right one


def test_every_accepted_rolling_iteration_stays_valid_and_symmetric(rolling, rolling_x0):
    checked = []
    spec, layout = rolling.robot.spec, rolling.layout
    rng = np.random.default_rng(3)

    def check(record, x):
        # From the spec alone, with the Pinocchio twin: the dynamics with the contact forces balance at
        # every frame, and no spec limit (joints, base pitch) or friction pyramid is crossed.
        # Feet on their kappa-scaled targets and the base on its plan, too (assert_physical).
        assert_physical(rolling, x, spec)
        kappa = layout.kappa(x)
        assert (kappa >= 1.0 - 1e-12).all() and (kappa <= 1.1 + 1e-12).all()
        # Spherically symmetric design: the same angles on every leg give four congruent legs, the
        # legs turned into each other by the tetrahedron's half-turns, so the feet sum to the body
        # centre, all at one distance from it, and so does the robot's centre of mass.
        q = leg_angles(rolling.robot, rng.uniform(-1.0, 1.0, 4))
        feet = rolling.robot.end_effector_positions(q, layout.design(x)).full().reshape(-1, 3)
        assert np.allclose(np.linalg.norm(feet, axis=1), np.linalg.norm(feet[0]), rtol=1e-12)
        assert np.allclose(feet.sum(axis=0), 0.0, atol=1e-12)
        assert np.allclose(rolling.robot.centre_of_mass(q, layout.design(x)).full().ravel(), 0.0, atol=1e-12)
        checked.append(record.iteration)

    result = optimize(rolling, rolling_x0, OptimizeOptions(iterations=4), on_iteration=check)
    assert checked
    assert rolling.peak_actuator_force(result.x) < rolling.peak_actuator_force(rolling_x0)
    assert not np.allclose(layout.design(result.x), layout.design(rolling_x0))  # the lengths did change


def test_walking_pairs_front_with_back_and_left_with_right_and_has_a_balanced_feasible_cycle():
    problem = comorph.problem_from_spec(comorph.load_spec(WALKING))
    robot = problem.robot
    rng = np.random.default_rng(4)
    # Front and back legs share their lengths, left and right theirs: with the same angles on every
    # leg, a half-turn about the body's z axis takes the front foot to the back one and the left foot
    # to the right one, at any design; the two pairs differ when their lengths do.
    names = robot.end_effector_names
    front, back, left, right = (names.index(f"{leg}_toe") for leg in ("front", "back", "left", "right"))
    for _ in range(3):
        design = random_design(robot, rng)
        q = leg_angles(robot, rng.uniform(-1.0, 1.0, 4))
        feet = robot.end_effector_positions(q, design).full().reshape(-1, 3)
        assert np.allclose(feet[back], HALF_TURN_Z @ feet[front], atol=1e-12) and np.allclose(feet[right], HALF_TURN_Z @ feet[left], atol=1e-12)
        assert abs(np.linalg.norm(feet[front]) - np.linalg.norm(feet[left])) > 1e-4
    # A front-back length moves the front and back feet only.
    design = robot.design_values.copy()
    q = leg_angles(robot, rng.uniform(-1.0, 1.0, 4))
    before = robot.end_effector_positions(q, design).full().reshape(-1, 3)
    design[robot.parameter_names.index(robot.spec.links[robot.link_names.index("front_shin")].length)] += 0.02
    after = robot.end_effector_positions(q, design).full().reshape(-1, 3)
    moved = np.linalg.norm(after - before, axis=1) > 1e-3
    assert moved[[front, back]].all() and not moved[[left, right]].any()
    x = problem.initial_guess()
    assert problem.constraint_error(x) <= 1e-6 and problem.inequality_violation(x) <= 1e-9
    assert_physical(problem, x)  # and from the spec alone: the walk's forces balance its dynamics
    q = problem.layout.q(x)
    assert np.allclose(q[0, 6:], q[-1, 6:], atol=1e-9) and np.allclose(q[:, 3:6], 0.0)  # cyclic, body level
    assert centre_of_mass_margin(robot, problem.plan, q, robot.design_values).min() >= robot.spec.task.gait.com_margin - 1e-6
    # The back, right, left and front feet swing in turn, one at a time.
    swings = [np.flatnonzero(~problem.plan.contacts[f]) for f in ("back_toe", "right_toe", "left_toe", "front_toe")]
    assert all(len(s) for s in swings) and all(a.max() < b.min() for a, b in itertools.pairwise(swings))


BASE = yaml.safe_load(ROLLING.read_text())


def _rolling_with(edit):
    data = copy.deepcopy(BASE)
    edit(data["task"]["gait"], data["task"])
    return data


BAD = {
    "three feet": (lambda g, t: g.update(feet=["front_toe", "back_toe", "right_toe"]), "task.gait.feet"),
    "an unknown foot": (lambda g, t: g.update(feet=["front_toe", "back_toe", "right_toe", "tail"]), "task.gait.feet"),
    "a foot twice": (lambda g, t: g.update(feet=["front_toe", "back_toe", "right_toe", "right_toe"]), "task.gait.feet"),
    "a walking field": (lambda g, t: g.update(step_length=0.08), "task.gait.step_length"),
    "no edge length": (lambda g, t: g.pop("edge_length"), "task.gait.edge_length"),
    "a negative edge": (lambda g, t: g.update(edge_length=-0.3), "task.gait.edge_length"),
    "four feet down all the time": (lambda g, t: g.update(four_foot_support=1.0), "task.gait.four_foot_support"),
    "too few frames": (lambda g, t: t.update(frames=4), "task.frames"),
    "a negative centre-of-mass margin": (lambda g, t: g.update(com_margin=-0.01), "task.gait.com_margin"),
}


@pytest.mark.parametrize("name", BAD)
def test_bad_roll_gaits_name_the_field_in_one_line(name):
    edit, field = BAD[name]
    with pytest.raises(SpecError) as error:
        comorph.parse_spec(_rolling_with(edit))
    assert str(error.value).startswith(field) and "\n" not in str(error.value)


def test_an_unbalanceable_roll_is_a_one_line_task_error():
    with pytest.raises(TaskError) as error:
        comorph.problem_from_spec(comorph.parse_spec(_rolling_with(lambda g, t: g.update(com_margin=0.3))))
    assert str(error.value).startswith("task.gait:") and "com_margin" in str(error.value) and "\n" not in str(error.value)


def test_com_margin_on_a_walk_moves_the_base_horizontally_until_every_frame_has_the_margin():
    data = yaml.safe_load(bundled_spec("quadruped_servo", "paper.yaml").read_text())
    plain = comorph.problem_from_spec(comorph.parse_spec(data))
    robot, design = plain.robot, plain.robot.design_values
    before = centre_of_mass_margin(robot, plain.plan, plain.layout.q(plain.initial_guess()), design)
    data["task"]["gait"]["com_margin"] = 0.02
    balanced = comorph.problem_from_spec(comorph.parse_spec(data))
    assert before.min() < 0.02  # the plain walk comes closer to an edge
    x = balanced.initial_guess()
    assert balanced.constraint_error(x) <= 1e-6 and balanced.inequality_violation(x) <= 1e-9
    q = balanced.layout.q(x)
    assert centre_of_mass_margin(robot, balanced.plan, q, design).min() >= 0.02 - 1e-6
    assert np.allclose(q[:, robot.n_base :], balanced.plan.joint_path, atol=1e-6)  # the IK reproduces the balanced path
    # Only the base's horizontal position changed, and the cyclic plan still ends as it started.
    shift = balanced.plan.base_position - plain.plan.base_position
    assert np.abs(shift[:, :2]).max() > 1e-3 and np.allclose(shift[:, 2], 0.0)
    assert np.allclose(balanced.plan.base_orientation, plain.plan.base_orientation) and np.allclose(shift[0], shift[-1])
    for foot in plain.plan.contact_names:
        assert np.array_equal(balanced.plan.targets[foot], plain.plan.targets[foot]) and np.array_equal(balanced.plan.contacts[foot], plain.plan.contacts[foot])


BOTH = bundled_spec("tetrabot", "both.yaml")


def test_one_design_for_both_gaits_holds_on_each_gaits_own_spec():
    """The multi-task run's design (thigh, shin, foot for every leg) with the run's motion of each
    task satisfies every constraint of that gait's own problem, built fresh from rolling.yaml or
    walking.yaml (whose plans are balanced at the same initial lengths)."""
    both = comorph.problem_from_spec(comorph.load_spec(BOTH))
    x0 = both.initial_guess()
    result = optimize(both, x0, OptimizeOptions(iterations=4))
    assert len(result.history) == 4, result.message
    peaks = both.peak_per_task(result.x)
    assert both.peak_actuator_force(result.x) == pytest.approx(max(peaks.values()))
    design = both.design_dict(result.x)
    assert design != both.design_dict(x0)
    for name, path in (("rolling", ROLLING), ("walking", WALKING)):
        single = comorph.problem_from_spec(comorph.load_spec(path))
        task = both.tasks[name]
        x = np.concatenate([[design[p.split("_")[-1]] for p in single.robot.parameter_names], result.x[task.layout.motion_index]])
        assert single.constraint_error(x) <= 1e-6, name
        assert single.inequality_violation(x) <= 1e-9, name
        assert single.peak_actuator_force(x) == pytest.approx(peaks[name], rel=1e-12)


def test_a_roll_on_a_fixed_base_is_a_one_line_spec_error():
    data = yaml.safe_load(ROLLING.read_text())
    data["base"] = {"name": data["base"]["name"]}  # fixed
    for payload in data.get("payloads", []):
        payload["anchor"] = "start"
    with pytest.raises(SpecError) as info:
        comorph.parse_spec(data)
    assert str(info.value).startswith("task.gait: a roll gait needs a floating base"), str(info.value)


def test_a_plan_scale_held_by_equal_bounds_is_never_the_tightest_limit_nor_moved_by_a_step(rolling, rolling_x0):
    """kappa_z is held at 1 (lower = upper): always on its bound, so messages skip it unless it is
    past it, and the minimax step leaves it exactly where it is (a QP that moved it to its own
    tolerance drifted it 7e-10 in 60 iterations of the continuous walk, past the 1e-9 tolerance)."""
    from comorph.solve.edit_step import Linearization
    from comorph.solve.minimax import solve_minimax_step

    held = rolling.layout.plan_scale_index[2]
    assert "kappa_z" not in rolling.tightest_inequality(rolling_x0)
    lin = Linearization.at(rolling, rolling_x0)
    assert held in lin.fixed_columns
    step = solve_minimax_step(rolling, lin, rolling_x0, 0.01)
    assert step.dx is not None and step.dx[held] == 0.0
    below = rolling_x0.copy()
    below[held] -= 1e-6
    assert "kappa_z at its lower bound" in rolling.tightest_inequality(below)
