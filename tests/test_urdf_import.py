"""URDF import: a comorph-exported URDF imports back to the same robot; a hand-written URDF with
rotated joint origins, full inertias, fixed joints, a continuous joint and a floating base
imports to Pinocchio's dynamics of that file; bad input is one line; an imported spec optimises."""

import copy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

import comorph
from comorph.errors import ComorphError, SpecError
from comorph.export.urdf_export import urdf_text
from comorph.model.robot import build_robot
from comorph.model.urdf_import import UrdfError, import_urdf, imported
from conftest import MANIPULATOR, PRISMATIC_ARM, random_design
from pinocchio_reference import assert_physical, floating_state

DATA = Path(__file__).parent / "data"
LEGGED = DATA / "legged_tree.urdf"
EXAMPLE = Path(__file__).parents[1] / "examples" / "urdf_import" / "arm"  # not a spec folder: bundled_specs() skips it


def write_overlay(tmp_path, overlay, name="overlay.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(overlay, sort_keys=False))
    return path


def imported_robot(urdf, overlay, tmp_path):
    return build_robot(comorph.parse_spec(import_urdf(urdf, write_overlay(tmp_path, overlay))))


def random_state(robot, rng):
    if robot.floating:
        q = np.concatenate([rng.normal(size=3), rng.uniform(-1.2, 1.2, 3), rng.uniform(-1.5, 1.5, robot.nq - 6)])
    else:
        q = rng.uniform(-1.5, 1.5, robot.nq)
    return q, rng.normal(size=robot.nv) * 2, rng.normal(size=robot.nv) * 5


def pinocchio_torques(model, data, robot, q, qd, qdd):
    """Pinocchio's inverse dynamics of the URDF at comorph's state, in comorph's coordinates
    (free-flyer quaternion and body velocities for a floating base; cos/sin for continuous joints)."""
    nb = robot.n_base
    qp, vp, ap = np.zeros(model.nq), np.zeros(model.nv), np.zeros(model.nv)
    if nb:
        q_free, v_free, a_free, to_comorph = floating_state(q, qd, qdd)
        qp[:7], vp[:6], ap[:6] = q_free[:7], v_free[:6], a_free[:6]
    joints = [model.joints[model.getJointId(name)] for name in robot.joint_names]
    for k, joint in enumerate(joints):
        angle = q[nb + k]
        if joint.nq == 2:  # continuous: Pinocchio stores (cos, sin)
            qp[joint.idx_q : joint.idx_q + 2] = np.cos(angle), np.sin(angle)
        else:
            qp[joint.idx_q] = angle
        vp[joint.idx_v], ap[joint.idx_v] = qd[nb + k], qdd[nb + k]
    tau = pin.rnea(model, data, qp, vp, ap)
    ordered = np.concatenate([tau[:6] if nb else [], [tau[joint.idx_v] for joint in joints]])
    return to_comorph(ordered) if nb else ordered


# ---- (a) comorph's own export, imported back ---------------------------------------------------


def test_an_exported_manipulator_imports_back_to_the_same_dynamics(tmp_path):
    original = build_robot(comorph.load_spec(MANIPULATOR))
    design = original.design_values
    (tmp_path / "manipulator.urdf").write_text(urdf_text(original, design))
    spec = yaml.safe_load(MANIPULATOR.read_text())
    hand = float(design[original.parameter_names.index("link4_length")])
    overlay = {
        "design": {f"link{i}_length": {"joint": f"joint{i + 1}", "axis": "x", "lower": 0.1, "upper": 0.45} for i in (1, 2, 3)},
        "inertia_scaling": "box",
        "end_effectors": [{"name": "hand", "link": "link4", "offset": [hand, 0.0, 0.0]}],
        "task": spec["task"],
    }
    robot = imported_robot(tmp_path / "manipulator.urdf", overlay, tmp_path)
    assert robot.joint_names == original.joint_names and robot.parameter_names == ["link1_length", "link2_length", "link3_length"]
    # The exported <comorph:linear_actuator> blocks came back as the same actuators.
    assert [a.name for a in robot.actuators] == original.actuator_names and all(a.kind == "linear" for a in robot.actuators)
    rng = np.random.default_rng(0)
    lengths = [original.parameter_names.index(f"link{i}_length") for i in (1, 2, 3)]
    for trial in range(6):
        ours = design.copy()
        if trial:  # other lengths: the links stretch as boxes, as the original's do
            ours[lengths] = random_design(original, rng)[lengths]
        theirs = ours[lengths]
        q, qd, qdd = random_state(robot, rng)
        assert np.allclose(robot.inverse_dynamics(q, qd, qdd, theirs).full(), original.inverse_dynamics(q, qd, qdd, ours).full(), rtol=0, atol=1e-9)
        assert np.allclose(robot.end_effector_positions(q, theirs).full(), original.end_effector_positions(q, ours).full(), atol=1e-12)
        if not trial:  # attachment points are fixed numbers in the URDF, so only at the exported design
            assert np.allclose(robot.actuator_lengths(q, theirs).full(), original.actuator_lengths(q, ours).full(), atol=1e-12)
            assert np.allclose(robot.moment_arms(q, theirs).full(), original.moment_arms(q, ours).full(), atol=1e-12)


def test_an_exported_arm_with_prismatic_joints_imports_back_to_the_same_robot(tmp_path):
    """Prismatic joints export as <joint type="prismatic"> with their limits in m, their motors as
    transmissions, and import back to prismatic joints with linear motors: the same dynamics,
    kinematics, actuation and joint limits at the exported design (the export writes no ratings
    unless asked for a motion's, so none come back)."""
    original = build_robot(comorph.load_spec(PRISMATIC_ARM))
    design = original.design_values
    urdf = tmp_path / "prismatic_arm.urdf"
    urdf.write_text(urdf_text(original, design))
    overlay = {"end_effectors": [{"name": "tip", "link": "hand", "offset": [0.08, 0.0, 0.0]}], "task": {"frames": 3, "duration": 1.0}}
    robot = imported_robot(urdf, overlay, tmp_path)
    assert robot.joint_names == original.joint_names and robot.prismatic == original.prismatic
    assert sorted((a.name, a.kind) for a in robot.actuators) == sorted((a.name, a.kind) for a in original.actuators)  # transmissions first, then the linear blocks
    order = [robot.actuator_names.index(name) for name in original.actuator_names]
    assert np.array_equal(robot.joint_lower, original.joint_lower) and np.array_equal(robot.joint_upper, original.joint_upper)
    rng = np.random.default_rng(3)
    for _ in range(4):
        q, qd, qdd = random_state(original, rng)
        assert np.allclose(robot.inverse_dynamics(q, qd, qdd, []).full(), original.inverse_dynamics(q, qd, qdd, design).full(), rtol=0, atol=1e-9)
        assert np.allclose(robot.end_effector_positions(q, []).full(), original.end_effector_positions(q, design).full(), atol=1e-12)
        assert np.allclose(robot.moment_arms(q, []).full()[:, order], original.moment_arms(q, design).full(), atol=1e-12)


# ---- (b) a hand-written URDF against Pinocchio's reading of the same file -------------------------


def legged_overlay(base, scaling="box"):
    frames = 4
    task = {"frames": frames, "duration": 1.0, "targets": {"toe": [[0.0, 0.1, -0.5]] * frames}}
    if base == "floating":
        task["base_position"] = [[0.0, 0.0, 0.5]] * frames
    return {
        "base": base,
        "design": {"thigh_length": {"joint": ["left_knee", "right_knee"], "axis": "z", "lower": 0.15, "upper": 0.4}},
        "inertia_scaling": scaling,
        "end_effectors": [{"name": "toe", "link": "left_foot", "offset": [0.05, 0.0, -0.02]}],
        "payloads": [{"name": "camera", "link": "head", "offset": [0.01, 0.02, 0.0], "mass": 0.25}],
        "task": task,
    }


def with_camera(text):
    """The URDF with the overlay's payload added as a point mass fixed on the head (itself merged into the torso)."""
    camera = '<link name="camera"><inertial><origin xyz="0 0 0"/><mass value="0.25"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>'
    mount = '<joint name="camera_mount" type="fixed"><parent link="head"/><child link="camera"/><origin xyz="0.01 0.02 0.0"/></joint>'
    return text.replace("</robot>", camera + mount + "</robot>")


@pytest.mark.parametrize("base", ["fixed", "floating"])
def test_a_hand_written_urdf_imports_to_pinocchios_dynamics(base, tmp_path):
    robot = imported_robot(LEGGED, legged_overlay(base), tmp_path)
    spec = robot.spec
    assert robot.floating == (base == "floating")
    assert [link.name for link in spec.links] == ["antenna", "left_thigh", "left_shin", "right_thigh", "right_shin", "tail"]
    assert any(any(link.joint.rpy_deg) for link in spec.links)
    text = with_camera(LEGGED.read_text())
    model = pin.buildModelFromXML(text, pin.JointModelFreeFlyer()) if robot.floating else pin.buildModelFromXML(text)
    data = model.createData()
    assert model.nv == robot.nv
    rng = np.random.default_rng(1)
    for _ in range(6):
        q, qd, qdd = random_state(robot, rng)
        ours = robot.inverse_dynamics(q, qd, qdd, robot.design_values).full().ravel()
        assert np.allclose(ours, pinocchio_torques(model, data, robot, q, qd, qdd), rtol=0, atol=1e-9)
        # The toe, on a link merged into the left shin, where Pinocchio puts it.
        pin.framesForwardKinematics(model, data, pinocchio_configuration(model, robot, q))
        foot = data.oMf[model.getFrameId("left_foot")]
        assert np.allclose(robot.end_effector_positions(q, robot.design_values).full().ravel(), foot.act(np.array([0.05, 0.0, -0.02])), atol=1e-12)


def pinocchio_configuration(model, robot, q):
    """Pinocchio's configuration vector of comorph's q (see pinocchio_torques)."""
    qp = np.zeros(model.nq)
    if robot.floating:
        qp[:7] = floating_state(q, np.zeros(robot.nv), np.zeros(robot.nv))[0][:7]
    for k, name in enumerate(robot.joint_names):
        joint = model.joints[model.getJointId(name)]
        angle = q[robot.n_base + k]
        qp[joint.idx_q : joint.idx_q + joint.nq] = (np.cos(angle), np.sin(angle)) if joint.nq == 2 else angle
    return qp


@pytest.mark.parametrize("length", [0.17, 0.31, 0.38])
def test_a_length_parameter_moves_the_urdfs_joints_with_their_sign(length, tmp_path):
    """thigh_length ties both knees (at z = -0.25 in the URDF): at another value the import must
    match Pinocchio on the URDF with both knees moved to z = -length (inertias kept)."""
    robot = imported_robot(LEGGED, legged_overlay("floating", scaling="kept"), tmp_path)
    thigh = robot.spec.links[robot.link_names.index("left_thigh")]
    assert thigh.length == "thigh_length" and robot.parameter_names == ["thigh_length"]
    text = LEGGED.read_text().replace('<origin xyz="0.0 0.0 -0.25" rpy="0.0 0.2 0.0"/>', f'<origin xyz="0.0 0.0 {-length!r}" rpy="0.0 0.2 0.0"/>')
    assert text.count(f"{-length!r}") == 2
    model = pin.buildModelFromXML(with_camera(text), pin.JointModelFreeFlyer())
    data = model.createData()
    rng = np.random.default_rng(2)
    for _ in range(4):
        q, qd, qdd = random_state(robot, rng)
        ours = robot.inverse_dynamics(q, qd, qdd, np.array([length])).full().ravel()
        assert np.allclose(ours, pinocchio_torques(model, data, robot, q, qd, qdd), rtol=0, atol=1e-9)


def test_box_scaling_stretches_the_thigh_along_the_urdfs_minus_z(tmp_path):
    kept = imported_robot(LEGGED, legged_overlay("fixed", scaling="kept"), tmp_path)
    box = imported_robot(LEGGED, legged_overlay("fixed", scaling="box"), tmp_path)
    thigh = kept.link_names.index("left_thigh")
    at_urdf = np.array([0.25])
    assert np.allclose(box.mass_properties(at_urdf).full(), kept.mass_properties(at_urdf).full(), atol=1e-15)
    longer = box.mass_properties(np.array([0.35])).full()[thigh]
    assert longer[0] == pytest.approx(1.2 * 0.35 / 0.25, rel=1e-12)
    # The centre of mass, 0.12 m down the thigh (URDF z = -0.12), is at comorph x = 0.12 and
    # moves out along the thigh with the length; its sideways offset (URDF y = 0.01) stays.
    com_urdf = kept.mass_properties(at_urdf).full()[thigh, 1:4] / 1.2
    com_longer = longer[1:4] / longer[0]
    assert com_urdf == pytest.approx([0.12, 0.01, 0.0], abs=1e-15)
    assert com_longer == pytest.approx([0.12 * 0.35 / 0.25, 0.01, 0.0], abs=1e-15)


# ---- (c) bad input ------------------------------------------------------------------------------


def comorph_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "comorph", *map(str, args)], check=False, capture_output=True, text=True, cwd=cwd)


def one_line_error(done):
    assert done.returncode == 2, done.stdout + done.stderr
    assert "Traceback" not in done.stderr and len(done.stderr.strip().splitlines()) == 1, done.stderr
    return done.stderr.strip()


def test_a_planar_joint_is_a_one_line_error_naming_it(tmp_path):
    urdf = tmp_path / "planar.urdf"
    urdf.write_text(LEGGED.read_text().replace('name="tail_spin" type="continuous"', 'name="tail_spin" type="planar"'))
    with pytest.raises(UrdfError, match=r"^joint 'tail_spin': type 'planar' is not supported"):
        import_urdf(urdf, write_overlay(tmp_path, legged_overlay("fixed")))
    message = one_line_error(comorph_cli("import-urdf", urdf, write_overlay(tmp_path, legged_overlay("fixed")), "--out", tmp_path / "out.yaml"))
    assert message.startswith("error: joint 'tail_spin': type 'planar'") and not (tmp_path / "out.yaml").exists()


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda o: o["design"]["thigh_length"].update(joint=["left_knee", "right_kne"]), r"overlay\.design\.thigh_length\.joint: unknown joint 'right_kne'"),
        (lambda o: o["design"]["thigh_length"].update(joint=["left_knee", "left_ankle"]), r"ties offsets of different lengths \[0\.25, 0\.24\]"),
        (lambda o: o["design"]["thigh_length"].update(axis="x"), r"joint 'left_knee' has no x offset"),
        (lambda o: o["design"]["thigh_length"].update(lower=0.3), r"the URDF's length 0\.25 m is outside \[0\.3, 0\.4\]"),
        (lambda o: o.update(rotary=["left_hip", "neck"]), r"overlay\.rotary\[1\]: unknown joint 'neck'"),
        (lambda o: o["end_effectors"][0].update(link="left_toe"), r"overlay\.end_effectors\[0\]\.link: unknown link 'left_toe'"),
        (lambda o: o["end_effectors"][0].update(anchor="end"), r"overlay\.end_effectors\[0\]\.anchor: is not used in an overlay"),
        (lambda o: o.update(colour="red"), r"overlay\.colour: is not a known field"),
        (lambda o: o.pop("task"), r"overlay\.task: is missing"),
    ],
)
def test_bad_overlays_are_one_line_errors(edit, message, tmp_path):
    overlay = legged_overlay("fixed")
    edit(overlay)
    with pytest.raises(SpecError, match=message) as error:
        import_urdf(LEGGED, write_overlay(tmp_path, overlay))
    assert "\n" not in str(error.value)


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ('<limit lower="-2.5" upper="0.1" effort="50" velocity="5"/>\n  </joint>\n  <link name="left_foot">', '</joint>\n  <link name="left_foot">', r"^joint 'left_knee': a revolute joint needs a <limit>; add <limit lower=\.\.\. upper=\.\.\. effort=\.\.\. velocity=\.\.\.> or make the joint continuous$"),
        ('<mass value="0.8"/>', '<mass value="heavy"/>', r"^link 'left_shin': <mass value=\"heavy\"> is not 1 number"),
        ('<parent link="left_thigh"/>', '<parent link="left_femur"/>', r"^joint 'left_knee': <parent link=\"left_femur\"> names an unknown link"),
        ('<robot name="legged_tree">', '<robot name="legged_tree"><link name="stray"/>', r"a URDF tree has exactly one root link \(found 2\)"),
        ("</robot>", "", r"is not valid XML"),
    ],
)
def test_bad_urdfs_are_one_line_errors(old, new, message, tmp_path):
    urdf = tmp_path / "bad.urdf"
    assert old in LEGGED.read_text()
    urdf.write_text(LEGGED.read_text().replace(old, new, 1))
    with pytest.raises(UrdfError, match=message) as error:
        import_urdf(urdf, write_overlay(tmp_path, legged_overlay("fixed")))
    assert "\n" not in str(error.value)


def test_a_moving_link_without_mass_is_a_one_line_error(tmp_path):
    urdf = tmp_path / "massless.urdf"
    text = LEGGED.read_text()
    start = text.index('<link name="tail">')
    urdf.write_text(text[:start] + '<link name="tail"/>' + text[text.index("</link>", start) + len("</link>") :])
    with pytest.raises(UrdfError, match=r"^link 'tail': has no mass"):
        import_urdf(urdf, write_overlay(tmp_path, legged_overlay("fixed")))


@pytest.mark.parametrize("missing", ["urdf", "overlay"])
def test_missing_files_are_one_line_errors(missing, tmp_path):
    overlay = write_overlay(tmp_path, legged_overlay("fixed"))
    urdf = tmp_path / "nothing.urdf" if missing == "urdf" else LEGGED
    overlay = tmp_path / "nothing.yaml" if missing == "overlay" else overlay
    with pytest.raises(ComorphError, match="no such"):
        import_urdf(urdf, overlay)
    message = one_line_error(comorph_cli("import-urdf", urdf, overlay, "--out", tmp_path / "out.yaml"))
    assert "nothing." in message and "no such" in message


def test_import_refuses_to_overwrite_without_force(tmp_path):
    out = tmp_path / "spec.yaml"
    out.write_text("keep me")
    overlay = write_overlay(tmp_path, legged_overlay("fixed"))
    assert "exists" in one_line_error(comorph_cli("import-urdf", LEGGED, overlay, "--out", out))
    assert out.read_text() == "keep me"
    assert comorph_cli("import-urdf", LEGGED, overlay, "--out", out, "--force").returncode == 0
    assert comorph.load_spec(out).links[0].name == "antenna"


# ---- (d) the example: import, then co-design ---------------------------------------------------------


@pytest.fixture(scope="module")
def example_spec(tmp_path_factory):
    out = tmp_path_factory.mktemp("import") / "arm_spec.yaml"
    done = comorph_cli("import-urdf", EXAMPLE / "arm.urdf", EXAMPLE / "overlay.yaml", "--out", out)
    assert done.returncode == 0, done.stderr
    assert "2 design parameters, 4 actuators" in done.stdout
    return comorph.load_spec(out)


def test_the_example_imports_with_its_links_along_x(example_spec):
    upper = next(link for link in example_spec.links if link.name == "upper_arm")
    assert upper.length == "upper_length" and upper.inertia_scaling == "box" and upper.inertia_length == pytest.approx(0.35)
    forearm = next(link for link in example_spec.links if link.name == "forearm")
    assert forearm.joint.offset[0] == "upper_length"  # the elbow sits at x = upper_length on the upper arm
    model = pin.buildModelFromUrdf(str(EXAMPLE / "arm.urdf"))
    robot = build_robot(example_spec)
    rng = np.random.default_rng(3)
    payload = pin.Inertia(2.0, np.zeros(3), np.zeros((3, 3)))
    tool = model.frames[model.getFrameId("tool0")]
    model.inertias[tool.parentJoint] += tool.placement.act(pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.03])).act(payload))
    data = model.createData()
    for _ in range(4):
        q, qd, qdd = random_state(robot, rng)
        assert np.allclose(robot.inverse_dynamics(q, qd, qdd, robot.design_values).full().ravel(), pinocchio_torques(model, data, robot, q, qd, qdd), rtol=0, atol=1e-9)


def test_an_imported_spec_optimises_and_every_accepted_point_is_valid(example_spec):
    problem = comorph.problem_from_spec(copy.deepcopy(example_spec))
    x0 = problem.initial_guess()
    checked = []

    def check(record, x):
        assert_physical(problem, x)  # the imported spec's explicit, box-stretched inertias, from the spec alone
        design = problem.layout.design(x)
        assert np.all(design >= problem.robot.design_lower - 1e-12) and np.all(design <= problem.robot.design_upper + 1e-12)
        checked.append(record.iteration)

    result = comorph.optimize(problem, x0, comorph.OptimizeOptions(mode=comorph.EditMode.FORCE, iterations=6), on_iteration=check)
    assert checked and len(checked) == len(result.history)
    assert problem.peak_actuator_force(result.x) < problem.peak_actuator_force(x0)


def test_a_loop_of_joints_is_a_one_line_error(tmp_path):
    urdf = tmp_path / "loop.urdf"
    loop = '<link name="a"/><link name="b"/><joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint><joint name="ba" type="fixed"><parent link="b"/><child link="a"/></joint>'
    urdf.write_text(LEGGED.read_text().replace("</robot>", loop + "</robot>"))
    with pytest.raises(UrdfError, match=r"^link 'a': is not connected to the root link 'torso'"):
        import_urdf(urdf, write_overlay(tmp_path, legged_overlay("fixed")))


# ---- (e) joint ratings: <limit velocity effort> ---------------------------------------------------

RATED_ARM = """<?xml version="1.0"?>
<robot name="rated_arm">
  <link name="base"/>
  <link name="upper"><inertial><origin xyz="0 0 0.15"/><mass value="1.0"/><inertia ixx="0.008" ixy="0" ixz="0" iyy="0.008" iyz="0" izz="0.001"/></inertial></link>
  <link name="fore"><inertial><origin xyz="0 0 0.1"/><mass value="0.5"/><inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.0005"/></inertial></link>
  <link name="hand"><inertial><origin xyz="0 0 0.02"/><mass value="0.2"/><inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="30" velocity="3.1416"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="fore"/><origin xyz="0 0 0.3"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="0" velocity="0"/></joint>
  <joint name="wrist" type="continuous"><parent link="fore"/><child link="hand"/><origin xyz="0 0 0.2"/><axis xyz="0 1 0"/>
    <limit effort="4.5" velocity="6.0"/></joint>
</robot>
"""


def rated_overlay(**extra):
    return {"end_effectors": [{"name": "tip", "link": "hand", "offset": [0.0, 0.0, 0.05]}], "task": {"frames": 3, "duration": 1.0, "targets": {"tip": [[0.2, 0.0, 0.4]] * 3}}, **extra}


def test_urdf_velocity_and_effort_become_the_specs_joint_and_servo_limits(tmp_path):
    urdf = tmp_path / "rated.urdf"
    urdf.write_text(RATED_ARM)
    spec = comorph.parse_spec(import_urdf(urdf, write_overlay(tmp_path, rated_overlay())))
    joints = {link.joint.name: link.joint for link in spec.links}
    assert joints["shoulder"].velocity_limit_deg_s == pytest.approx(np.rad2deg(3.1416))
    assert joints["elbow"].velocity_limit_deg_s is None  # 0 (what comorph's exporter writes when unrated): no limit
    assert joints["wrist"].velocity_limit_deg_s == pytest.approx(np.rad2deg(6.0))  # a continuous joint's rating too
    servos = {a.joint: a for a in spec.actuators}
    assert servos["shoulder"].torque_limit == 30.0 and servos["elbow"].torque_limit is None and servos["wrist"].torque_limit == 4.5
    robot = build_robot(spec)
    assert robot.joint_velocity_limit == pytest.approx([3.1416, np.inf, 6.0])
    assert robot.torque_limit == pytest.approx([30.0, np.inf, 4.5])
    # An overlay's own rotary entry keeps its torque_limit over the URDF's effort.
    overlay = rated_overlay(rotary="none", actuators=[{"type": "rotary", "name": "m", "joint": "shoulder", "torque_limit": 12.0}, {"type": "rotary", "name": "w", "joint": "wrist"}])
    spec = comorph.parse_spec(import_urdf(urdf, write_overlay(tmp_path, overlay)))
    assert [a.torque_limit for a in spec.actuators] == [12.0, 4.5]


def test_a_negative_urdf_rating_is_a_one_line_error(tmp_path):
    urdf = tmp_path / "bad.urdf"
    urdf.write_text(RATED_ARM.replace('effort="30"', 'effort="-30"'))
    with pytest.raises(UrdfError, match=r"^joint 'shoulder': <limit effort=\"-30.0\"> is negative; give the joint's rating in N m \(0 for none\)$"):
        import_urdf(urdf, write_overlay(tmp_path, rated_overlay()))


def test_the_example_carries_its_urdf_ratings(example_spec):
    assert [round(link.joint.velocity_limit_deg_s, 6) for link in example_spec.links] == [round(np.rad2deg(v), 6) for v in (3, 3, 3, 4)]
    assert [a.torque_limit for a in example_spec.actuators] == [40.0, 80.0, 60.0, 20.0]


# ---- (f) joints held fixed: prismatic and <mimic>; transmissions and limits as public URDFs write them ----


def locked_pinocchio(text, held):
    """Pinocchio's model of a URDF text with the joints `held` ({name: position}) locked there."""
    model = pin.buildModelFromXML(text)
    q = pin.neutral(model)
    for name, value in held.items():
        joint = model.joints[model.getJointId(name)]
        q[joint.idx_q : joint.idx_q + joint.nq] = (np.cos(value), np.sin(value)) if joint.nq == 2 else value
    return pin.buildReducedModel(model, sorted(model.getJointId(name) for name in held), q) if held else model


def assert_matches_pinocchio(robot, model, design=None, seed=5):
    data = model.createData()
    rng = np.random.default_rng(seed)
    design = robot.design_values if design is None else design
    for _ in range(4):
        q, qd, qdd = random_state(robot, rng)
        ours = robot.inverse_dynamics(q, qd, qdd, design).full().ravel()
        assert np.allclose(ours, pinocchio_torques(model, data, robot, q, qd, qdd), rtol=0, atol=1e-9)


SLIDING_TAIL = LEGGED.read_text().replace(
    '<joint name="tail_spin" type="continuous">', '<joint name="tail_spin" type="prismatic"><limit lower="0.02" upper="0.1" effort="30" velocity="0.5"/>'
)


@pytest.mark.parametrize(("overlay_prismatic", "held_at"), [("held", 0.02), ({"tail_spin": "held"}, 0.02), ({"tail_spin": 0.07}, 0.07)])
def test_a_prismatic_joint_is_held_fixed_where_the_overlay_says(overlay_prismatic, held_at, tmp_path):
    """Held at 0 clamped into its limits (here the lower limit, 0.02 m), or where overlay.prismatic puts it."""
    urdf = tmp_path / "slider.urdf"
    urdf.write_text(with_camera(SLIDING_TAIL))
    overlay = legged_overlay("fixed")
    overlay["payloads"] = []  # the camera is in the URDF here
    overlay["prismatic"] = overlay_prismatic
    result = imported(urdf, write_overlay(tmp_path, overlay))
    assert result.held == {"tail_spin": pytest.approx(held_at)}
    assert [note for note in result.notes if note.startswith("joint 'tail_spin': prismatic, held fixed at")] and all("\n" not in n for n in result.notes)
    robot = build_robot(result.spec)
    assert "tail" not in robot.link_names  # merged into the torso where it is held
    assert_matches_pinocchio(robot, locked_pinocchio(urdf.read_text(), result.held))


@pytest.mark.parametrize("base", ["fixed", "floating"])
def test_a_prismatic_joint_moves_with_a_linear_motor_by_default(base, tmp_path):
    """The default: a prismatic joint of the spec (limits in m, its <limit velocity> in m/s), driven by
    a linear motor along it whose max_force is the URDF's effort; the dynamics are Pinocchio's, on a
    fixed base and on a floating one (Pinocchio's free flyer)."""
    urdf = tmp_path / "slider.urdf"
    urdf.write_text(with_camera(SLIDING_TAIL))
    result = imported(urdf, write_overlay(tmp_path, {**legged_overlay(base), "payloads": []}))
    assert result.held == {}
    tail = next(link for link in result.spec.links if link.name == "tail")
    assert (tail.joint.type, tail.joint.lower, tail.joint.upper, tail.joint.velocity_limit) == ("prismatic", 0.02, 0.1, 0.5)
    motor = next(a for a in result.spec.actuators if a.joint == "tail_spin")
    assert (motor.type, motor.max_force) == ("prismatic", 30.0)
    robot = build_robot(result.spec)
    assert robot.floating == (base == "floating")
    assert_matches_pinocchio(robot, pin.buildModelFromXML(urdf.read_text(), pin.JointModelFreeFlyer()) if robot.floating else pin.buildModelFromXML(urdf.read_text()))


def test_rotary_names_a_prismatic_joint_for_its_linear_motor(tmp_path):
    """`rotary:` gives each joint it names the motor of its kind (a prismatic joint, here kept
    moving by an explicit per-joint `prismatic: actuated`, its linear motor with the URDF's effort)."""
    urdf = tmp_path / "slider.urdf"
    urdf.write_text(SLIDING_TAIL)
    overlay = {**legged_overlay("fixed"), "rotary": ["tail_spin", "left_hip"], "prismatic": {"tail_spin": "actuated"}}
    result = imported(urdf, write_overlay(tmp_path, overlay))
    assert [(a.type, a.joint) for a in result.spec.actuators] == [("prismatic", "tail_spin"), ("rotary", "left_hip")]
    assert result.spec.actuators[0].max_force == 30.0 and result.held == {}


PRISMATIC_ARM_URDF = DATA / "prismatic_arm.urdf"


def test_an_arm_mixing_revolute_and_prismatic_joints_has_pinocchios_dynamics_and_kinematics(tmp_path):
    """Pinocchio reads the URDF itself: inverse dynamics at random states, and the flange (a fixed
    joint's child, merged into the hand) where Pinocchio puts it."""
    overlay = {"end_effectors": [{"name": "flange", "link": "flange", "offset": [0.0, 0.01, -0.02]}], "task": {"frames": 3, "duration": 1.0}}
    result = imported(PRISMATIC_ARM_URDF, write_overlay(tmp_path, overlay))
    robot = build_robot(result.spec)
    assert robot.prismatic == [False, True, False, True, False]
    assert [a.type for a in result.spec.actuators] == ["rotary", "prismatic", "rotary", "prismatic", "rotary"]
    model = pin.buildModelFromUrdf(str(PRISMATIC_ARM_URDF))
    assert_matches_pinocchio(robot, model)
    assert list(model.names)[1:] == robot.joint_names and model.nq == robot.nq
    data = model.createData()
    frame = model.getFrameId("flange", pin.FrameType.BODY)
    rng = np.random.default_rng(11)
    for _ in range(4):
        q = rng.uniform(robot.joint_lower, robot.joint_upper)
        pin.framesForwardKinematics(model, data, q)  # every joint has one coordinate here, in comorph's order
        expected = data.oMf[frame].act(np.array([0.0, 0.01, -0.02]))
        assert np.allclose(robot.end_effector_positions(q, robot.design_values).full().ravel(), expected, rtol=0, atol=1e-12)


def test_a_prismatic_position_outside_its_limits_is_a_one_line_error(tmp_path):
    urdf = tmp_path / "slider.urdf"
    urdf.write_text(SLIDING_TAIL)
    overlay = {**legged_overlay("fixed"), "prismatic": {"tail_spin": 0.5}}
    with pytest.raises(SpecError, match=r"^overlay\.prismatic\.tail_spin: 0\.5 m is outside the joint's <limit> \[0\.02, 0\.1\] m; give a position within its limits$"):
        import_urdf(urdf, write_overlay(tmp_path, overlay))


MIMIC_KNEE = LEGGED.read_text().replace(
    '<joint name="right_knee" type="revolute">', '<joint name="right_knee" type="revolute"><mimic joint="left_knee" multiplier="-1.5" offset="0.3"/>'
)


@pytest.mark.parametrize("mode", ["fixed", "free"])
def test_a_mimic_joint_is_held_or_free_as_the_overlay_says(mode, tmp_path):
    urdf = tmp_path / "mimic.urdf"
    urdf.write_text(with_camera(MIMIC_KNEE))
    overlay = {**legged_overlay("fixed"), "payloads": [], "mimic": mode}
    result = imported(urdf, write_overlay(tmp_path, overlay))
    robot = build_robot(result.spec)
    if mode == "fixed":  # where it is with left_knee at 0: -1.5 * 0 + 0.3
        assert result.held == {"right_knee": pytest.approx(0.3)} and "right_shin" not in robot.link_names
        assert any(n.startswith("joint 'right_knee': <mimic> of 'left_knee', held fixed at 0.3 rad") for n in result.notes)
    else:  # as Pinocchio reads a URDF by default: an independent joint
        assert result.held == {} and "right_knee" in robot.joint_names
        assert any(n.startswith("joint 'right_knee': <mimic> of 'left_knee' dropped") for n in result.notes)
    assert_matches_pinocchio(robot, locked_pinocchio(urdf.read_text(), result.held))


def folded_pinocchio_torques(model, data, robot, q, qd, qdd, mimics):
    """Pinocchio's RNEA with every mimic joint an ordinary joint set to multiplier * q_master + offset
    (its rates multiplier times the master's), projected onto comorph's coordinates by virtual work:
    tau_master + multiplier * tau_mimic. `mimics`: {joint: (master, multiplier, offset)} from the URDF."""
    qp, vp, ap = np.zeros(model.nq), np.zeros(model.nv), np.zeros(model.nv)
    own = {name: robot.n_base + k for k, name in enumerate(robot.coordinate_joint_names)}
    values = {name: (q[k], qd[k], qdd[k]) for name, k in own.items()}
    for name, (master, multiplier, offset) in mimics.items():
        x, v, a = values[master]
        values[name] = (multiplier * x + offset, multiplier * v, multiplier * a)
    for name, (x, v, a) in values.items():
        joint = model.joints[model.getJointId(name)]
        qp[joint.idx_q : joint.idx_q + joint.nq] = (np.cos(x), np.sin(x)) if joint.nq == 2 else x
        vp[joint.idx_v], ap[joint.idx_v] = v, a
    tau = pin.rnea(model, data, qp, vp, ap)
    ours = np.array([tau[model.joints[model.getJointId(name)].idx_v] for name in robot.coordinate_joint_names])
    for name, (master, multiplier, _) in mimics.items():
        ours[own[master] - robot.n_base] += multiplier * tau[model.joints[model.getJointId(name)].idx_v]
    return ours


def test_a_folded_mimic_joint_moves_with_its_master_and_its_torque_folds_into_the_masters(tmp_path):
    """mimic: folded: the right knee has no coordinate; it sits at -1.5 q_left_knee + 0.3 and its
    torque joins the left knee's, as Pinocchio's dynamics of the URDF (the mimic an ordinary joint
    there) projected in the test say; the right foot follows it."""
    urdf = tmp_path / "mimic.urdf"
    urdf.write_text(with_camera(MIMIC_KNEE))
    overlay = {**legged_overlay("fixed"), "payloads": [], "mimic": "folded", "end_effectors": [{"name": "toe", "link": "right_shin", "offset": [0.0, 0.0, -0.2]}]}
    overlay["task"] = {"frames": 3, "duration": 1.0}
    result = imported(urdf, write_overlay(tmp_path, overlay))
    assert result.held == {} and any(n.startswith("joint 'right_knee': <mimic> of 'left_knee', folded") for n in result.notes)
    robot = build_robot(result.spec)
    assert "right_knee" in robot.joint_names and "right_knee" not in robot.coordinate_joint_names and robot.nq == len(robot.joint_names) - 1
    assert "right_knee" not in [a.joint for a in result.spec.actuators]
    model = pin.buildModelFromXML(urdf.read_text())
    data = model.createData()
    mimics = {"right_knee": ("left_knee", -1.5, 0.3)}
    rng = np.random.default_rng(12)
    for _ in range(4):
        q, qd, qdd = random_state(robot, rng)
        ours = robot.inverse_dynamics(q, qd, qdd, robot.design_values).full().ravel()
        assert np.allclose(ours, folded_pinocchio_torques(model, data, robot, q, qd, qdd, mimics), rtol=0, atol=1e-9)
    q = random_state(robot, rng)[0]
    joints = dict(zip(robot.coordinate_joint_names, q))
    qp = pin.neutral(model)
    for name in model.names[1:]:
        joint = model.joints[model.getJointId(name)]
        value = -1.5 * joints["left_knee"] + 0.3 if name == "right_knee" else joints[name]
        qp[joint.idx_q : joint.idx_q + joint.nq] = (np.cos(value), np.sin(value)) if joint.nq == 2 else value
    pin.framesForwardKinematics(model, data, qp)
    toe = data.oMf[model.getFrameId("right_shin")].act(np.array([0.0, 0.0, -0.2]))
    assert np.allclose(robot.end_effector_positions(q, robot.design_values).full().ravel(), toe, rtol=0, atol=1e-12)


def test_a_chain_of_mimics_folds_onto_its_first_independent_joint(tmp_path):
    """tail_spin mimics right_knee (x2 + 0.1), which mimics left_knee (x-1.5 + 0.3): the tail folds
    onto the left knee, q_tail = 2 (-1.5 q + 0.3) + 0.1 = -3 q + 0.7; the dynamics are Pinocchio's."""
    urdf = tmp_path / "chain.urdf"
    urdf.write_text(with_camera(MIMIC_KNEE.replace('<joint name="tail_spin" type="continuous">', '<joint name="tail_spin" type="continuous"><mimic joint="right_knee" multiplier="2" offset="0.1"/>')))
    result = imported(urdf, write_overlay(tmp_path, {**legged_overlay("fixed"), "payloads": []}))
    tail = next(link.joint for link in result.spec.links if link.joint.name == "tail_spin")
    assert (tail.mimic.joint, tail.mimic.multiplier, tail.mimic.offset) == ("left_knee", -3.0, pytest.approx(0.7))
    robot = build_robot(result.spec)
    model = pin.buildModelFromXML(urdf.read_text())
    data = model.createData()
    mimics = {"right_knee": ("left_knee", -1.5, 0.3), "tail_spin": ("left_knee", -3.0, 0.7)}
    rng = np.random.default_rng(16)
    for _ in range(3):
        q, qd, qdd = random_state(robot, rng)
        assert np.allclose(robot.inverse_dynamics(q, qd, qdd, robot.design_values).full().ravel(), folded_pinocchio_torques(model, data, robot, q, qd, qdd, mimics), rtol=0, atol=1e-9)


def example_robot_data_urdf(path):
    """A URDF of the installed example-robot-data package, or None."""
    from importlib.metadata import PackageNotFoundError, distribution

    try:
        robots = Path(distribution("example-robot-data").locate_file("cmeel.prefix/share/example-robot-data/robots"))
    except PackageNotFoundError:
        return None
    return robots / path if (robots / path).is_file() else None


PANDA = example_robot_data_urdf("panda_description/urdf/panda.urdf")


@pytest.mark.skipif(PANDA is None, reason="example-robot-data is not installed (pip install '.[test]' has it)")
def test_pandas_fingers_import_actuated_and_the_second_folded_onto_the_first(tmp_path):
    """Panda's finger_joint1 is a prismatic joint on a linear motor (its 100 N effort the motor's
    max_force, 0.2 m/s its speed limit); finger_joint2, its <mimic>, moves with it. The dynamics
    are Pinocchio's reading of panda.urdf, the second finger's force projected onto the first's."""
    overlay = {"end_effectors": [{"name": "finger", "link": "panda_rightfinger"}], "task": {"frames": 3, "duration": 1.0}}
    result = imported(PANDA, write_overlay(tmp_path, overlay))
    robot = build_robot(result.spec)
    links = {link.joint.name: link.joint for link in result.spec.links}
    first, second = links["panda_finger_joint1"], links["panda_finger_joint2"]
    assert (first.type, first.lower, first.upper, first.velocity_limit) == ("prismatic", 0.0, 0.04, 0.2)
    assert second.type == "prismatic" and (second.mimic.joint, second.mimic.multiplier, second.mimic.offset) == ("panda_finger_joint1", 1.0, 0.0)
    motors = {a.joint: a for a in result.spec.actuators}
    assert motors["panda_finger_joint1"].type == "prismatic" and motors["panda_finger_joint1"].max_force == 100.0 and "panda_finger_joint2" not in motors
    assert robot.nq == 8 and result.held == {}
    model = pin.buildModelFromUrdf(str(PANDA))
    data = model.createData()
    rng = np.random.default_rng(15)
    for _ in range(4):
        q, qd, qdd = random_state(robot, rng)
        ours = robot.inverse_dynamics(q, qd, qdd, robot.design_values).full().ravel()
        theirs = folded_pinocchio_torques(model, data, robot, q, qd, qdd, {"panda_finger_joint2": ("panda_finger_joint1", 1.0, 0.0)})
        assert np.allclose(ours, theirs, rtol=0, atol=1e-9 * max(1.0, np.abs(theirs).max()))
    overlay["task"]["targets"] = {"finger": [robot.end_effector_positions(np.zeros(robot.nq), robot.design_values).full().ravel().tolist()] * 3}
    comorph.problem_from_spec(imported(PANDA, write_overlay(tmp_path, overlay)).spec)  # the problem optimize builds


def test_a_fixed_joints_mimic_and_a_transmission_on_a_fixed_joint_are_ignored_with_a_note(tmp_path):
    text = LEGGED.read_text().replace('<joint name="left_ankle" type="fixed">', '<joint name="left_ankle" type="fixed"><mimic joint="left_knee"/>')
    transmissions = "".join(
        f'<transmission name="{joint}_trans"><joint name="{joint}"/><actuator name="{joint}_drive"/></transmission>' for joint in ("left_hip", "left_knee", "left_ankle", "neck")
    )
    urdf = tmp_path / "transmissions.urdf"
    urdf.write_text(text.replace("</robot>", transmissions + "</robot>"))
    result = imported(urdf, write_overlay(tmp_path, legged_overlay("fixed")))
    assert [a.name for a in result.spec.actuators] == ["left_hip_drive", "left_knee_drive"]
    assert "transmission 'left_ankle_trans': joint 'left_ankle' is fixed; transmission ignored" in result.notes
    assert "transmission 'neck_trans': joint 'neck' is fixed; transmission ignored" in result.notes
    done = comorph_cli("import-urdf", urdf, write_overlay(tmp_path, legged_overlay("fixed")), "--out", tmp_path / "out.yaml")
    assert done.returncode == 0 and "note: transmission 'neck_trans': joint 'neck' is fixed; transmission ignored" in done.stdout.splitlines()


def test_a_prismatic_joint_without_a_range_is_held_at_zero_with_one_note(tmp_path):
    urdf = tmp_path / "stuck.urdf"
    urdf.write_text(SLIDING_TAIL.replace('<limit lower="0.02" upper="0.1" effort="30" velocity="0.5"/>', '<limit effort="30" velocity="0.5"/>'))
    result = imported(urdf, write_overlay(tmp_path, legged_overlay("fixed")))
    assert result.held == {"tail_spin": 0.0} and "tail" not in [link.name for link in result.spec.links]
    assert [n for n in result.notes if n.startswith("joint 'tail_spin'")] == ["joint 'tail_spin': prismatic with no <limit> range (lower and upper 0), held fixed at 0 m; give lower < upper in m to let it move"]


def test_a_limit_without_lower_and_upper_is_unlimited_with_a_note(tmp_path):
    urdf = tmp_path / "unlimited.urdf"
    urdf.write_text(LEGGED.read_text().replace('<limit lower="-2.5" upper="0.1" effort="50" velocity="5"/>', '<limit effort="50" velocity="5"/>', 1))
    result = imported(urdf, write_overlay(tmp_path, legged_overlay("fixed")))
    knee = next(link.joint for link in result.spec.links if link.joint.name == "left_knee")
    assert (knee.lower_deg, knee.upper_deg) == (-180.0, 180.0)
    assert "joint 'left_knee': <limit> gives neither lower nor upper; read as unlimited (-180 to 180 degrees) (give lower < upper in rad to bound it)" in result.notes


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ('<limit lower="-2.5" upper="0.1"', '<limit lower="0.1"', r"^joint 'left_knee': <limit lower=\"0.1\"> leaves the joint no range \(lower must be below upper, each 0 when absent\); fix the limits, or make the joint fixed or continuous$"),
        ('ixx="0.008" ixy="-0.0001"', 'ixx="0.0001" ixy="-0.0001"', r"^link 'left_shin': its <inertia> is not a rigid body's \(principal moments \[.*\]: each must be at least 0 and at most the sum of the other two\); fix the <inertia> in the URDF$"),
        ('<mass value="0.2"/>', '<mass value="0.2"/><inertia ixx="-1" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0002"/>', None),
    ],
)
def test_urdf_errors_name_the_urdf_element(old, new, message, tmp_path):
    text = LEGGED.read_text()
    assert old in text
    urdf = tmp_path / "bad.urdf"
    urdf.write_text(text.replace(old, new, 1))
    if message is None:  # the foot's bad inertia is merged into the shin: the error names the foot
        message = r"^link 'left_foot' \(merged into 'left_shin'\): its <inertia> is not a rigid body's"
    with pytest.raises(UrdfError, match=message) as error:
        import_urdf(urdf, write_overlay(tmp_path, legged_overlay("fixed")))
    assert "links[" not in str(error.value) and "\n" not in str(error.value)


# ---- (g) a fixed joint's offset as a design parameter: a foot, a flange ------------------------------


def foot_overlay(scaling="kept", joint="left_ankle"):
    overlay = legged_overlay("fixed", scaling=scaling)
    overlay["payloads"] = []
    overlay["design"] = {"shin": {"joint": joint, "axis": "z", "lower": 0.15, "upper": 0.35}}
    overlay["end_effectors"] = [{"name": "toe", "link": "left_foot", "offset": [0.05, 0.0, -0.02]}]
    return overlay


@pytest.mark.parametrize("length", [0.24, 0.17, 0.33])
def test_a_fixed_joints_offset_is_a_design_parameter_that_the_foot_follows(length, tmp_path):
    """The shin's length up to its fixed-on foot (left_ankle at z = -0.24, along -z): at another
    value the import matches Pinocchio on the URDF with the ankle moved there, its foot's mass and
    the toe included."""
    result = imported(LEGGED, write_overlay(tmp_path, foot_overlay()))
    robot = build_robot(result.spec)
    shin = result.spec.links[robot.link_names.index("left_shin")]
    assert shin.length == "shin" and robot.parameter_names == ["shin"]
    assert [(p.name, p.link, p.anchor, p.mass) for p in result.spec.payloads] == [("left_foot_mass", "left_shin", "end", 0.2)]
    text = LEGGED.read_text().replace('<origin xyz="0.0 0.0 -0.24" rpy="0.1 0 0.3"/>', f'<origin xyz="0.0 0.0 {-length!r}" rpy="0.1 0 0.3"/>')
    model = pin.buildModelFromXML(text)
    assert_matches_pinocchio(robot, model, np.array([length]))
    data = model.createData()
    q = random_state(robot, np.random.default_rng(7))[0]
    pin.framesForwardKinematics(model, data, pinocchio_configuration(model, robot, q))
    toe = data.oMf[model.getFrameId("left_foot")].act(np.array([0.05, 0.0, -0.02]))
    assert np.allclose(robot.end_effector_positions(q, np.array([length])).full().ravel(), toe, atol=1e-12)


def test_a_foot_length_parameter_builds_the_problem_optimize_builds(tmp_path):
    out = tmp_path / "spec.yaml"
    overlay = foot_overlay(scaling="box")
    robot = build_robot(comorph.parse_spec(import_urdf(LEGGED, write_overlay(tmp_path, overlay))))
    poses = [np.full(robot.nq, -0.1 * k) for k in range(4)]  # every joint bending 0.1 rad a frame: reachable
    overlay["task"]["targets"] = {"toe": [robot.end_effector_positions(q, robot.design_values).full().ravel().tolist() for q in poses]}
    done = comorph_cli("import-urdf", LEGGED, write_overlay(tmp_path, overlay), "--out", out)
    assert done.returncode == 0, done.stderr
    problem = comorph.problem_from_spec(out)
    x0 = problem.initial_guess()
    result = comorph.optimize(problem, x0, comorph.OptimizeOptions(mode=comorph.EditMode.FORCE, iterations=3))
    assert result.history and problem.peak_actuator_force(result.x) <= problem.peak_actuator_force(x0)
    assert problem.robot.parameter_names == ["shin"]
    # The shin's own body stretches as a box; the foot's 0.2 kg moves with its end, unscaled.
    kept = problem.robot.mass_properties(np.array([0.24])).full()
    longer = problem.robot.mass_properties(np.array([0.30])).full()
    shin = problem.robot.link_names.index("left_shin")
    assert longer[shin, 0] == pytest.approx(0.8 * 0.30 / 0.24 + 0.2, rel=1e-12) and kept[shin, 0] == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize(
    ("overlay_edit", "message"),
    [
        (lambda o: o.update(parameters={"spare": {"value": 0.1, "lower": 0.05, "upper": 0.2}}), r"^overlay\.parameters\.spare: is declared but not used by any actuator, payload or end effector; use it in a point's offset, or make a joint's offset a parameter under design: \(fixed joints too\)$"),
    ],
)
def test_a_design_parameter_comorph_cannot_carry_is_refused_at_import(overlay_edit, message, tmp_path):
    overlay = foot_overlay()
    overlay_edit(overlay)
    out = tmp_path / "spec.yaml"
    with pytest.raises(SpecError, match=message):
        import_urdf(LEGGED, write_overlay(tmp_path, overlay))
    assert one_line_error(comorph_cli("import-urdf", LEGGED, write_overlay(tmp_path, overlay), "--out", out)) and not out.exists()


THIGH_SENSOR = LEGGED.read_text().replace(
    "</robot>",
    '<link name="thigh_sensor"><inertial><origin xyz="0.01 0 0.005"/><mass value="0.05"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial></link>'
    '<joint name="sensor_mount" type="fixed"><parent link="left_thigh"/><child link="thigh_sensor"/><origin xyz="0 0 0.04"/></joint></robot>',
)
# (URDF text, overlay's base, design entries, {joint: its <origin> in the URDF, the axis moved}, end effector link)
ANY_SIGN = {
    # A fixed joint on the base: the head (and the antenna joint on it) hang 0.2 m ahead of the torso.
    "fixed joint on the base": (LEGGED.read_text(), "floating", {"neck_x": {"joint": "neck", "axis": "x", "lower": 0.1, "upper": 0.4}}, {"neck": ("0.2 0.0 0.08", 0)}, "head"),
    # A moving joint on the base along -y (the right hip at y = -0.12).
    "base joint along -y": (LEGGED.read_text(), "floating", {"hip_y": {"joint": "right_hip", "axis": "y", "lower": 0.05, "upper": 0.3}}, {"right_hip": ("-0.05 -0.12 -0.03", 1)}, "right_shin"),
    # One link, two parameters pointing opposite ways: a sensor fixed 0.04 m up the thigh (its length,
    # so the thigh's frame points up) and the knee 0.25 m down it.
    "opposite signs on one link": (THIGH_SENSOR, "fixed", {"sensor_z": {"joint": "sensor_mount", "axis": "z", "lower": 0.02, "upper": 0.1}, "knee_z": {"joint": "left_knee", "axis": "z", "lower": 0.15, "upper": 0.4}}, {"sensor_mount": ("0 0 0.04", 2), "left_knee": ("0.0 0.0 -0.25", 2)}, "thigh_sensor"),
}


@pytest.mark.parametrize("case", ANY_SIGN)
def test_a_design_parameter_runs_along_either_sign_of_its_axis_on_any_link(case, tmp_path):
    """Each parameter at 1.3 times its URDF value against Pinocchio's reading of the URDF with the
    offsets moved there: total mass, centre of mass, inverse dynamics, and an end effector on the
    link beyond (the mass beyond a fixed joint, the joints and points on it follow the parameter)."""
    text, base, design, origins, effector = ANY_SIGN[case]
    urdf = tmp_path / "robot.urdf"
    urdf.write_text(text)
    frames = 3
    overlay = {"base": base, "design": design, "end_effectors": [{"name": "probe", "link": effector, "offset": [0.01, 0.02, -0.03]}], "task": {"frames": frames, "duration": 1.0}}
    if base == "floating":
        overlay["task"]["base_position"] = [[0.0, 0.0, 0.5]] * frames
    robot = build_robot(imported(urdf, write_overlay(tmp_path, overlay)).spec)
    q_start = np.zeros(robot.nq)
    if base == "floating":
        q_start[2] = 0.5
    overlay["task"]["targets"] = {"probe": [robot.end_effector_positions(q_start, robot.design_values).full().ravel().tolist()] * frames}  # hold still
    result = imported(urdf, write_overlay(tmp_path, overlay))
    written = {"fixed joint on the base": "neck_x + 0.0", "base joint along -y": "-hip_y", "opposite signs on one link": "-knee_z"}[case]  # how the spec says it
    assert written in yaml.safe_dump(result.data)
    robot = build_robot(result.spec)
    assert robot.parameter_names == list(design)
    comorph.problem_from_spec(result.spec)  # and builds the problem optimize builds
    values = 1.3 * robot.design_values
    moved = text
    for (joint, (xyz, axis)), value in zip(origins.items(), values):
        numbers = [float(v) for v in xyz.split()]
        numbers[axis] = float(np.sign(numbers[axis]) * value)
        element = f'<origin xyz="{xyz}"'
        assert moved.count(element) == 1 or joint == "left_knee", element  # the knees share theirs: move the left one only
        start = moved.index(f'<joint name="{joint}"')
        at = moved.index(element, start)
        moved = moved[:at] + f'<origin xyz="{" ".join(repr(v) for v in numbers)}"' + moved[at + len(element) :]
    model = pin.buildModelFromXML(moved, pin.JointModelFreeFlyer()) if base == "floating" else pin.buildModelFromXML(moved)
    data = model.createData()
    if base == "floating":
        assert robot.total_mass(values) == pytest.approx(sum(inertia.mass for inertia in model.inertias), rel=1e-12)
    assert_matches_pinocchio(robot, model, values)
    rng = np.random.default_rng(8)
    for _ in range(3):
        q = random_state(robot, rng)[0]
        q_pin = pinocchio_configuration(model, robot, q)
        pin.framesForwardKinematics(model, data, q_pin)
        probe = data.oMf[model.getFrameId(effector)].act(np.array([0.01, 0.02, -0.03]))
        assert np.allclose(robot.end_effector_positions(q, values).full().ravel(), probe, rtol=0, atol=1e-12)
        if base == "floating":  # the whole robot's centre of mass, the parameterised masses included
            assert np.allclose(robot.centre_of_mass(q, values).full().ravel(), pin.centerOfMass(model, data, q_pin), rtol=0, atol=1e-12)


def test_an_overlay_point_may_name_a_parameter_along_a_negative_axis_of_its_link(tmp_path):
    """The shin's comorph x runs down its URDF -z (its length, the ankle, points down): a probe at
    URDF z = +shin on it enters the spec as x = -shin, and sits where Pinocchio's shin frame puts
    (0, 0, shin) at every value of the parameter."""
    overlay = foot_overlay()
    overlay["end_effectors"].append({"name": "probe", "link": "left_shin", "offset": [0.01, 0.0, "shin"]})
    result = imported(LEGGED, write_overlay(tmp_path, overlay))
    probe = next(e for e in result.spec.end_effectors if e.name == "probe")
    assert "-shin" in probe.offset
    robot = build_robot(result.spec)
    model = pin.buildModelFromXML(LEGGED.read_text())
    data = model.createData()
    q = random_state(robot, np.random.default_rng(17))[0]
    pin.framesForwardKinematics(model, data, pinocchio_configuration(model, robot, q))
    for value in (0.2, 0.3):
        expected = data.oMf[model.getFrameId("left_shin")].act(np.array([0.01, 0.0, value]))
        assert np.allclose(robot.end_effector_positions(q, np.array([value])).full().ravel()[3:], expected, rtol=0, atol=1e-12)


def test_rounding_noise_in_an_inertia_is_read_as_zero_with_a_note(tmp_path):
    """A point mass written with -5e-20 entries (as icub.urdf does) is a point mass, not an error."""
    urdf = tmp_path / "noise.urdf"
    urdf.write_text(LEGGED.read_text().replace('<inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0007" iyz="0" izz="0.0007"/>', '<inertia ixx="-5.42101e-20" ixy="0" ixz="0" iyy="-5.42101e-20" iyz="0" izz="0"/>'))
    result = imported(urdf, write_overlay(tmp_path, legged_overlay("fixed")))
    assert "link 'tail': <inertia> ixx, iyy below 1e-15 kg m^2 in size, read as 0" in result.notes
    tail = next(link for link in result.spec.links if link.name == "tail")
    assert tail.inertia == (0.0,) * 6 and tail.mass == 0.3


def test_one_motor_on_several_joints_becomes_a_servo_per_joint_with_a_note(tmp_path):
    shared = "".join(f'<transmission name="{joint}_trans"><joint name="{joint}"/><actuator name="legs_motor"/></transmission>' for joint in ("left_hip", "right_hip"))
    urdf = tmp_path / "shared.urdf"
    urdf.write_text(LEGGED.read_text().replace("</robot>", shared + "</robot>"))
    result = imported(urdf, write_overlay(tmp_path, legged_overlay("fixed")))
    assert [a.name for a in result.spec.actuators] == ["left_hip_motor", "right_hip_motor"]
    assert "transmission 'left_hip_trans': actuator 'legs_motor' drives 2 joints; 'left_hip' gets its own servo 'left_hip_motor'" in result.notes


def test_a_single_body_is_a_one_line_error(tmp_path):
    urdf = tmp_path / "body.urdf"
    urdf.write_text('<robot name="puck"><link name="body"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link></robot>')
    with pytest.raises(UrdfError, match=r"^robot 'puck': it has no <joint>; comorph needs at least one moving joint \(revolute, continuous or prismatic\)$"):
        import_urdf(urdf, write_overlay(tmp_path, {"task": {"frames": 3, "duration": 1.0}}))


def test_a_mimic_of_an_unknown_joint_is_a_one_line_error_unless_free(tmp_path):
    urdf = tmp_path / "mimic.urdf"
    urdf.write_text(MIMIC_KNEE.replace('<mimic joint="left_knee"', '<mimic joint="left_kne"'))
    with pytest.raises(UrdfError, match=r"^joint 'right_knee': <mimic joint=\"left_kne\"> names an unknown joint; .* mimic: free in the overlay$"):
        import_urdf(urdf, write_overlay(tmp_path, legged_overlay("fixed")))
    assert "right_knee" in [link.joint.name for link in comorph.parse_spec(import_urdf(urdf, write_overlay(tmp_path, {**legged_overlay("fixed"), "mimic": "free"}))).links]


def test_spec_checks_on_written_links_and_actuators_name_the_urdf_elements(tmp_path):
    """Checks only the spec makes name the URDF's link or the overlay's actuator, not links[k]: a
    magnitude warning becomes a note, an error stays one line."""
    urdf = tmp_path / "slow.urdf"
    text = LEGGED.read_text()
    urdf.write_text(text.replace('effort="50" velocity="5"/>\n  </joint>\n  <link name="left_shin">', 'effort="50" velocity="1e-9"/>\n  </joint>\n  <link name="left_shin">', 1))
    assert urdf.read_text() != text
    result = imported(urdf, write_overlay(tmp_path, legged_overlay("fixed")))
    slow = [n for n in result.notes if "velocity_limit_deg_s" in n]
    assert slow and slow[0].startswith("link 'left_thigh' (joint.velocity_limit_deg_s in the written spec): ") and "links[" not in slow[0]
    overlay = {**legged_overlay("fixed"), "rotary": "none", "actuators": [{"type": "rotary", "name": "hip_servo", "joint": "left_hip", "stall_torque": -2.0, "no_load_speed_deg_s": 300.0}]}
    with pytest.raises(SpecError, match=r"^actuator 'hip_servo' \(stall_torque in the written spec\): ") as error:
        import_urdf(LEGGED, write_overlay(tmp_path, overlay))
    assert "actuators[" not in str(error.value) and "\n" not in str(error.value)


@pytest.mark.parametrize(
    ("text", "overlay_extra", "message"),
    [
        (MIMIC_KNEE.replace('<joint name="left_knee" type="revolute">', '<joint name="left_knee" type="revolute"><mimic joint="right_knee"/>'), {}, r"^joint 'left_knee': its <mimic> joints follow each other in a loop \(left_knee -> right_knee\); make one of them independent$"),
        (SLIDING_TAIL, {"prismatic": {"left_hip": 0.01}}, r"^overlay\.prismatic\.left_hip: names no prismatic joint of the URDF; use one of \['tail_spin'\]$"),
    ],
)
def test_held_joints_that_cannot_be_held_are_one_line_errors(text, overlay_extra, message, tmp_path):
    urdf = tmp_path / "held.urdf"
    urdf.write_text(text)
    with pytest.raises(ComorphError, match=message):
        import_urdf(urdf, write_overlay(tmp_path, {**legged_overlay("fixed"), **overlay_extra}))
