"""comorph's kinematics and inverse dynamics against Pinocchio on a twin built from the spec alone
(pinocchio_reference.SpecReference: the spec's boxes, densities, payloads, explicit inertias, joint
placements and axes, not comorph's mass properties), at random states and designs, on every bundled
robot (arms and legged robots, a floating base as Pinocchio's free flyer) and the test arms."""

import copy

import numpy as np
import pinocchio as pin
import pytest
import yaml

import comorph
from comorph.examples import bundled_spec
from comorph.model.robot import build_robot
from conftest import FOURBAR_ARM, MANIPULATOR, MIXED_ARM, PRISMATIC_ARM, QUADRUPED_SERVO, SPATIAL_ARM, TRANSCRIPTIONS, perturbed_point, problem_in, random_design
from pinocchio_reference import SpecReference, assert_physical, floating_state, frame_nodes

# One spec per distinct robot: slow.yaml and both.yaml repeat the robots of fast.yaml and rolling.yaml.
ROBOTS = {
    "manipulator": MANIPULATOR,
    "fourbar_arm": FOURBAR_ARM,
    "spatial_arm": SPATIAL_ARM,
    "mixed_arm": MIXED_ARM,
    "prismatic_arm": PRISMATIC_ARM,
    "quadruped_servo": QUADRUPED_SERVO,
    "quadruped_linear": bundled_spec("quadruped_linear", "fast.yaml"),
    "tetrabot_rolling": bundled_spec("tetrabot", "rolling.yaml"),
    "tetrabot_walking": bundled_spec("tetrabot", "walking.yaml"),
}


@pytest.fixture(scope="module", params=list(ROBOTS.values()), ids=list(ROBOTS))
def robot(request):
    return build_robot(comorph.load_spec(request.param))


def random_state(robot, rng):
    """(q, qd, qdd): joints anywhere; a floating base anywhere with its pitch inside +-69 degrees."""
    q = rng.uniform(-np.pi, np.pi, robot.nq)
    if robot.floating:
        q[:3], q[4] = rng.normal(size=3), rng.uniform(-1.2, 1.2)
    return q, rng.normal(size=robot.nv) * 3, rng.normal(size=robot.nv) * 10


@pytest.mark.parametrize("seed", range(3))
def test_inverse_dynamics_matches_pinocchio_rnea_on_the_spec_built_twin(robot, seed):
    rng = np.random.default_rng(seed)
    design = random_design(robot, rng)
    reference = SpecReference(robot.spec, design)
    for _ in range(6):
        q, qd, qdd = random_state(robot, rng)
        ours = robot.inverse_dynamics(q, qd, qdd, design).full().ravel()
        expected = reference.inverse_dynamics(q, qd, qdd)
        assert np.abs(ours - expected).max() <= 1e-9 * max(1.0, np.abs(expected).max()), np.abs(ours - expected).max()


def test_total_mass_and_centre_of_mass_match_the_spec_built_twin(robot):
    rng = np.random.default_rng(4)
    design = random_design(robot, rng)
    reference = SpecReference(robot.spec, design)
    assert robot.total_mass(design) == pytest.approx(reference.total_mass, rel=1e-12)
    for _ in range(3):
        q, _, _ = random_state(robot, rng)
        expected = pin.centerOfMass(reference.model, reference.data, reference.configuration(q))
        assert np.allclose(robot.centre_of_mass(q, design).full().ravel(), expected, atol=1e-12)


def test_end_effectors_and_actuators_match_the_spec_built_twin(robot):
    """End effectors, linear-actuator lengths and four-bar servo angles where the spec's points,
    placed by Pinocchio's kinematics, put them; moment arms by finite differences of those."""
    rng = np.random.default_rng(5)
    # A four-bar closes only near its design and task: the spec's design and poses near its first frame.
    design = robot.design_values if robot.fourbar_indices else random_design(robot, rng)
    reference = SpecReference(robot.spec, design)
    for _ in range(4):
        q, _, _ = random_state(robot, rng)
        if robot.fourbar_indices:
            q = np.deg2rad(robot.spec.task.initial_pose_deg) + rng.normal(scale=0.2, size=robot.nq)
        p_WE = robot.end_effector_positions(q, design).full().reshape(-1, 3)
        assert np.allclose(p_WE, reference.world_points(q, robot.spec.end_effectors), atol=1e-12)
        assert np.allclose(robot.actuator_lengths(q, design).full().ravel(), reference.actuator_lengths(q), atol=1e-12)
        servo = robot.servo_angles(q, design).full().ravel()
        assert np.allclose(np.mod(servo - reference.servo_angles(q) + np.pi, 2 * np.pi) - np.pi, 0.0, atol=1e-9)
        R = robot.moment_arms(q, design).full()
        assert np.abs(R - reference.actuation(q)).max() <= 1e-7 * max(1.0, np.abs(R).max())


def test_mass_matrix_is_symmetric_positive_definite_and_matches_pinocchio_crba(problem):
    robot = problem.robot
    rng = np.random.default_rng(7)
    design = random_design(robot, rng)
    reference = SpecReference(robot.spec, design)
    q = rng.uniform(-np.pi, np.pi, robot.nq)
    zero = np.zeros(robot.nv)
    bias = robot.inverse_dynamics(q, zero, zero, design).full().ravel()
    mass = np.column_stack([robot.inverse_dynamics(q, zero, e, design).full().ravel() - bias for e in np.eye(robot.nv)])
    upper = np.triu(pin.crba(reference.model, reference.data, q))  # older Pinocchio fills only the upper triangle
    assert np.allclose(mass, upper + np.triu(upper, 1).T, atol=1e-9)
    assert np.allclose(mass, mass.T, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(mass) > 0)


def test_floating_base_mass_matrix_matches_pinocchio_crba():
    """In comorph's coordinates the free flyer's mass matrix is T^T M T, with T the map of comorph's
    rates to Pinocchio's velocity (world linear rates to body axes, B for the Z-Y-X angles)."""
    robot = build_robot(comorph.load_spec(QUADRUPED_SERVO))
    rng = np.random.default_rng(8)
    design = random_design(robot, rng)
    reference = SpecReference(robot.spec, design)
    q, _, _ = random_state(robot, rng)
    zero = np.zeros(robot.nv)
    bias = robot.inverse_dynamics(q, zero, zero, design).full().ravel()
    mass = np.column_stack([robot.inverse_dynamics(q, zero, e, design).full().ravel() - bias for e in np.eye(robot.nv)])
    T = np.column_stack([floating_state(q, e, zero)[1] for e in np.eye(robot.nv)])
    q_pin = reference.configuration(q)
    upper = np.triu(pin.crba(reference.model, reference.data, q_pin))
    assert np.allclose(mass, T.T @ (upper + np.triu(upper, 1).T) @ T, atol=1e-10)


def one_link_arm(length=0.4, width=0.05, height=0.03, density=2000.0, payload=1.5):
    """A single box link on a fixed base turning about -y (a positive angle lifts it), with a point
    mass at its end: its dynamics are known in closed form."""
    return {
        "name": "pendulum",
        "links": [{"name": "arm", "parent": "base", "joint": {"name": "shoulder", "axis": [0, -1, 0], "anchor": "start"}, "length": length, "width": width, "height": height, "density": density}],
        "payloads": [{"name": "weight", "link": "arm", "anchor": "end", "mass": payload}],
        "end_effectors": [{"name": "tip", "link": "arm", "anchor": "end"}],
        "actuators": [{"type": "rotary", "name": "servo", "joint": "shoulder"}],
        "task": {"frames": 3, "duration": 1.0, "targets": {"tip": [[length, 0.0, 0.0]] * 3}},
    }


def test_one_box_link_has_its_closed_form_dynamics():
    """tau = (m L / 2 + M L) g cos(q) + (m (L^2 / 3 + h^2 / 12) + M L^2) qdd: the box's moment of
    inertia about its end along the joint axis, the payload's M L^2 (both the model and the twin)."""
    L, w, h, density, M, g = 0.4, 0.05, 0.03, 2000.0, 1.5, 9.81
    m = density * L * w * h
    spec = comorph.parse_spec(one_link_arm(L, w, h, density, M))
    robot, reference = build_robot(spec), SpecReference(spec)
    for angle, acceleration in ((0.0, 0.0), (0.7, 0.0), (-0.3, 2.5), (np.pi / 2, -4.0)):
        expected = (m * L / 2 + M * L) * g * np.cos(angle) + (m * (L**2 / 3 + h**2 / 12) + M * L**2) * acceleration
        q, qdd = np.array([angle]), np.array([acceleration])
        assert robot.inverse_dynamics(q, np.zeros(1), qdd, []).full().item() == pytest.approx(expected, rel=1e-12)
        assert reference.inverse_dynamics(q, np.zeros(1), qdd).item() == pytest.approx(expected, rel=1e-12)


def test_a_joint_offset_parameter_and_a_payload_offset_move_the_dynamics_as_the_spec_says():
    """Offsets given as parameters: the reference reads the parameter's value by name."""
    data = one_link_arm()
    data["links"].append({"name": "fore", "parent": "arm", "joint": {"name": "elbow", "axis": [0, -1, 0], "offset": [0.0, 0.0, "elbow_z"]}, "length": "fore_length", "width": 0.03, "height": 0.03, "density": 1500.0})
    data["parameters"] = {"elbow_z": {"value": 0.02, "lower": -0.05, "upper": 0.05}, "fore_length": {"value": 0.3, "lower": 0.1, "upper": 0.5}}
    data["payloads"][0].update(link="fore", offset=[0.01, 0.0, "elbow_z"])
    data["end_effectors"][0]["link"] = "fore"
    data["actuators"].append({"type": "rotary", "name": "elbow_servo", "joint": "elbow"})
    data["task"]["targets"] = {"tip": [[0.7, 0.0, 0.02]] * 3}
    robot = build_robot(comorph.parse_spec(copy.deepcopy(data)))
    rng = np.random.default_rng(9)
    for design in (robot.design_values, random_design(robot, rng), random_design(robot, rng)):
        reference = SpecReference(robot.spec, design)
        for _ in range(3):
            q, qd, qdd = random_state(robot, rng)
            assert np.allclose(robot.inverse_dynamics(q, qd, qdd, design).full().ravel(), reference.inverse_dynamics(q, qd, qdd), rtol=0, atol=1e-10)


@pytest.mark.parametrize(("joint_z", "payload_z"), [("-elbow_z", "elbow_z + 0.01"), ("-elbow_z - 0.02", "-elbow_z + 0.005")])
def test_an_offset_may_name_a_parameter_negated_or_plus_a_constant(joint_z, payload_z):
    """`-name`, `name + c`, `-name - c` in offsets: comorph's dynamics and hand are the twin's, which
    reads those values from the spec text itself."""
    data = one_link_arm()
    data["links"].append({"name": "fore", "parent": "arm", "joint": {"name": "elbow", "axis": [0, -1, 0], "offset": [0.0, 0.0, joint_z]}, "length": "fore_length", "width": 0.03, "height": 0.03, "density": 1500.0})
    data["parameters"] = {"elbow_z": {"value": 0.02, "lower": -0.05, "upper": 0.05}, "fore_length": {"value": 0.3, "lower": 0.1, "upper": 0.5}}
    data["payloads"][0].update(link="fore", offset=[0.01, 0.0, payload_z])
    data["end_effectors"][0].update(link="fore", anchor="start", offset=[0.0, payload_z, 0.0])
    data["actuators"].append({"type": "rotary", "name": "elbow_servo", "joint": "elbow"})
    data["task"]["targets"] = {"tip": [[0.4, 0.0, -0.01]] * 3}
    robot = build_robot(comorph.parse_spec(copy.deepcopy(data)))
    assert robot.parameter_names == ["elbow_z", "fore_length"] and robot.parameters[0].kind == "other"
    rng = np.random.default_rng(10)
    for design in (robot.design_values, random_design(robot, rng), random_design(robot, rng)):
        reference = SpecReference(robot.spec, design)
        for _ in range(3):
            q, qd, qdd = random_state(robot, rng)
            assert np.allclose(robot.inverse_dynamics(q, qd, qdd, design).full().ravel(), reference.inverse_dynamics(q, qd, qdd), rtol=0, atol=1e-10)
            assert np.allclose(robot.end_effector_positions(q, design).full().ravel(), reference.world_points(q, robot.spec.end_effectors).ravel(), rtol=0, atol=1e-12)


def test_explicit_base_and_link_inertias_match_the_twin():
    """A floating base with an explicit, off-centre inertia, and links with explicit inertias kept or
    stretched with their length: the twin reads them from the spec (pinocchio_reference)."""
    data = yaml.safe_load(QUADRUPED_SERVO.read_text())
    data["base"].update(com=[0.01, -0.005, 0.002], inertia=[2e-3, 3e-3, 4e-3, 1e-4, -2e-4, 1e-4])
    for name, scaling in (("lf_thigh", "box"), ("lh_shin", "kept"), ("rh_hip", "kept")):
        link = next(link for link in data["links"] if link["name"] == name)
        link.pop("density")
        link.update(mass=0.2, com=[0.04, 0.003, -0.002], inertia=[5e-4, 6e-4, 7e-4, 2e-5, -1e-5, 3e-5], inertia_scaling=scaling)
    robot = build_robot(comorph.parse_spec(data))
    rng = np.random.default_rng(10)
    for design in (robot.design_values, random_design(robot, rng)):
        reference = SpecReference(robot.spec, design)
        assert robot.total_mass(design) == pytest.approx(reference.total_mass, rel=1e-12)
        for _ in range(4):
            q, qd, qdd = random_state(robot, rng)
            expected = reference.inverse_dynamics(q, qd, qdd)
            assert np.abs(robot.inverse_dynamics(q, qd, qdd, design).full().ravel() - expected).max() <= 1e-9 * max(1.0, np.abs(expected).max())


def test_total_mass_of_the_manipulator_counts_links_and_payload(manipulator):
    robot = manipulator.robot
    # Four 4 cm x 4 cm links of 1000 kg/m^3 totalling 1.0 m, plus the 5 kg object.
    expected = 1000 * 0.04 * 0.04 * 1.0 + 5.0
    assert robot.total_mass(robot.design_values) == pytest.approx(expected, rel=1e-12)
    assert SpecReference(robot.spec).total_mass == pytest.approx(expected, rel=1e-12)


# ---- the twin checks the motion in the problem's own transcription ----------------------------

TWIN_ARMS = {"manipulator": MANIPULATOR, "fourbar_arm": FOURBAR_ARM, "mixed_arm": MIXED_ARM, "prismatic_arm": PRISMATIC_ARM}


@pytest.mark.parametrize("transcription", TRANSCRIPTIONS)
@pytest.mark.parametrize("path", list(TWIN_ARMS.values()), ids=list(TWIN_ARMS))
def test_the_twin_checks_the_dynamics_at_every_node_of_the_problems_transcription(path, transcription):
    """The twin's equation of motion has a row per node (frames, plus the collocation points with
    the Hermite curve); one actuator force 1 N off at node 1 (frame 1, or a collocation point inside
    the first interval) shows at that node only, and assert_physical refuses it."""
    problem = problem_in(path, transcription)
    layout, m = problem.layout, problem.plan.collocation if transcription == "hermite" else 0
    assert layout.nodes == (problem.plan.frames - 1) * (m + 1) + 1
    assert list(frame_nodes(problem)) == [k * (m + 1) for k in range(problem.plan.frames)]
    x = problem.initial_guess()
    reference = assert_physical(problem, x)  # the start is valid at every node
    residual = reference.equation_of_motion_residual(problem, x)
    assert residual.shape == (layout.nodes, reference.nq)
    off = x.copy()
    off[layout.tau_index[1, 0]] += 1.0
    changed = np.abs(reference.equation_of_motion_residual(problem, off) - residual).max(axis=1)
    # Every other node is computed from the same numbers, so unchanged exactly; node 1 changes by
    # the actuator's moment-arm column times 1 N (0.097 to 1.3 measured on these arms).
    assert np.flatnonzero(changed).tolist() == [1] and changed[1] > 0.05
    with pytest.raises(AssertionError):
        assert_physical(problem, off)


@pytest.mark.parametrize("transcription", TRANSCRIPTIONS)
@pytest.mark.parametrize("path", [MIXED_ARM, QUADRUPED_SERVO], ids=["mixed_arm", "quadruped_servo"])
def test_the_twins_equation_of_motion_is_the_problems_at_a_generic_point(path, transcription):
    """Off the manifold (every residual nonzero), node by node, the twin's M qdd + c - R tau - J^T f
    from the spec equals the problem's own equation-of-motion rows: a floating base with contacts
    and the three kinds of actuators, in either transcription."""
    problem = problem_in(path, transcription, collocation=2)
    layout = problem.layout
    x = perturbed_point(problem, np.random.default_rng(1), scale=0.02)
    if layout.derivative_knots:  # the knot velocities too, so the curve is not the spline of the frames
        x[layout.v_index] += np.random.default_rng(2).normal(scale=0.1, size=layout.v_index.shape)
    twin = SpecReference(problem.robot.spec, layout.design(x)).equation_of_motion_residual(problem, x)
    own = problem.equation_of_motion.calc(x).reshape(layout.nodes, -1)
    assert np.abs(own).max(axis=1).min() > 1e-3  # generic: every node has a row far from zero
    # The twin's moment arms and contact Jacobians are central differences (step 1e-6): ~1e-9 measured.
    scale = 1.0 + max(np.abs(layout.tau(x)).max(), np.abs(layout.contact_forces(x)).max(initial=0.0))
    assert np.abs(twin - own).max() <= 1e-8 * scale


def test_the_twin_reads_the_hermite_curve_between_frames():
    """A knot velocity moves the curve over the two intervals around its frame, not the frames'
    positions: the twin's dynamics change at exactly those nodes, its joint limit is overrun between
    frames only, and the joint's speed rating (180 deg/s, checked at every node of the curve) too."""
    problem = problem_in(MANIPULATOR, "hermite")
    layout, m = problem.layout, problem.plan.collocation
    x = problem.initial_guess()
    reference = SpecReference(problem.robot.spec, layout.design(x))
    assert max(reference.inequality_violations(problem, x).values()) == 0.0
    fast = x.copy()
    fast[layout.v_index[2, 3]] += 40.0  # rad/s, the last joint at frame 2
    changed = np.abs(reference.equation_of_motion_residual(problem, fast) - reference.equation_of_motion_residual(problem, x)).max(axis=1)
    assert np.flatnonzero(changed > 1e-9).tolist() == list(range((m + 1) + 1, 3 * (m + 1)))  # inside intervals 1 and 2, and frame 2
    violations = reference.inequality_violations(problem, fast)
    assert violations["joint limits"] > 0.01 and violations["joint speeds"] >= abs(fast[layout.v_index[2, 3]]) - np.pi - 1e-9 > 36.0
    frames = problem.layout.q(fast)[:, 3]  # the frames themselves stay inside the joint's limits
    assert np.all((np.deg2rad(-170) <= frames) & (frames <= np.deg2rad(170)))
    # The frame transcription has no ratings (the paper's problem leaves them out).
    frames_problem = problem_in(MANIPULATOR, "frames")
    assert "joint speeds" not in reference.inequality_violations(frames_problem, frames_problem.initial_guess())
