"""Links with explicit mass, centre of mass and inertia (kept, or stretched with the length like a
box) against Pinocchio with inertias computed independently from clouds of point masses."""

import copy

import numpy as np
import pinocchio as pin
import pytest
import yaml

import comorph
from comorph import SpecError
from comorph.examples import bundled_spec
from comorph.model.robot import build_robot
from comorph.spec import spec_to_dict
from conftest import MANIPULATOR, SPATIAL_ARM, random_design
from pinocchio_reference import SpecReference, pinocchio_model
from test_exports import check_mjcf, check_urdf

SPATIAL = yaml.safe_load(SPATIAL_ARM.read_text())


def point_cloud(rng, length, count=7):
    """Point masses spread along a link of this length, off its axis, all off-diagonal terms nonzero."""
    masses = rng.uniform(0.05, 0.6, count)
    points = np.column_stack([rng.uniform(0.0, length, count), rng.uniform(-0.03, 0.04, count), rng.uniform(-0.02, 0.05, count)])
    return masses, points


def cloud_inertia(masses, points) -> pin.Inertia:
    total = pin.Inertia.Zero()
    for m, p in zip(masses, points):
        total += pin.Inertia(m, p, np.zeros((3, 3)))
    return total


def spec_entries(inertia: pin.Inertia) -> dict:
    t = inertia.inertia
    return {"mass": float(inertia.mass), "com": [float(v) for v in inertia.lever], "inertia": [float(t[0, 0]), float(t[1, 1]), float(t[2, 2]), float(t[0, 1]), float(t[0, 2]), float(t[1, 2])]}


def explicit_arm(seed):
    """The spatial arm with explicit inertias: `yaw` kept (a fixed length), `upper` stretched as a
    box with its length parameter, `fore` kept although its length is a parameter."""
    rng = np.random.default_rng(seed)
    data = copy.deepcopy(SPATIAL)
    clouds = {}
    lengths = {"yaw": 0.08, "upper": data["parameters"]["upper_length"]["value"], "fore": data["parameters"]["fore_length"]["value"]}
    for link in data["links"]:
        if link["name"] in lengths:
            clouds[link["name"]] = point_cloud(rng, lengths[link["name"]])
            del link["density"]
            link.update(spec_entries(cloud_inertia(*clouds[link["name"]])))
    next(link for link in data["links"] if link["name"] == "upper")["inertia_scaling"] = "box"
    return data, clouds, lengths


def independent_model(robot, design, clouds, lengths):
    """comorph's robot in Pinocchio, the explicit links' inertias recomputed from their clouds:
    kept links as they are, the stretched link's points moved x -> s x with masses times s."""
    model = pinocchio_model(robot, design)
    for _i, link in enumerate(robot.spec.links):
        if link.name not in clouds:
            continue
        masses, points = clouds[link.name]
        if link.inertia_scaling == "box":
            s = design[robot.parameter_names.index(link.length)] / lengths[link.name]
            masses, points = masses * s, points * np.array([s, 1.0, 1.0])
        inertia = cloud_inertia(masses, points)
        for payload in robot.spec.payloads:
            assert payload.link != link.name  # the clouds carry no payload
        model.inertias[model.getJointId(link.joint.name)] = inertia
    return model


@pytest.mark.parametrize("seed", range(3))
def test_explicit_inertia_dynamics_match_pinocchio_with_independent_inertias(seed):
    data, clouds, lengths = explicit_arm(seed)
    robot = build_robot(comorph.parse_spec(data))
    rng = np.random.default_rng(10 + seed)
    for design in (robot.design_values, random_design(robot, rng)):
        model = independent_model(robot, design, clouds, lengths)
        props = robot.mass_properties(design).full()
        for i, link in enumerate(robot.spec.links):
            if link.name in clouds:
                inertia = model.inertias[model.getJointId(link.joint.name)]
                assert props[i, 0] == pytest.approx(inertia.mass, rel=1e-13)
                assert np.allclose(props[i, 1:4], inertia.mass * inertia.lever, atol=1e-14)
        pin_data = model.createData()
        for _ in range(4):
            q, qd, qdd = rng.uniform(-np.pi, np.pi, robot.nq), rng.normal(size=robot.nv) * 3, rng.normal(size=robot.nv) * 10
            ours = robot.inverse_dynamics(q, qd, qdd, design).full().ravel()
            assert np.allclose(ours, pin.rnea(model, pin_data, q, qd, qdd), rtol=0, atol=1e-9)


@pytest.mark.parametrize("seed", range(2))
def test_the_spec_built_twin_keeps_and_stretches_explicit_inertia_as_the_point_clouds_do(seed):
    """pinocchio_reference reads explicit inertias from the spec (kept, or stretched along x with the
    length); its inertias equal those of the stretched point clouds, at the spec's and other designs."""
    data, clouds, lengths = explicit_arm(seed)
    spec = comorph.parse_spec(data)
    robot = build_robot(spec)
    rng = np.random.default_rng(20 + seed)
    for design in (robot.design_values, random_design(robot, rng), random_design(robot, rng)):
        twin = SpecReference(spec, design).model
        clouds_model = independent_model(robot, design, clouds, lengths)
        for link in spec.links:
            if link.name in clouds:
                ours, theirs = twin.inertias[twin.getJointId(link.joint.name)], clouds_model.inertias[clouds_model.getJointId(link.joint.name)]
                assert ours.mass == pytest.approx(theirs.mass, rel=1e-13)
                assert np.allclose(ours.lever, theirs.lever, rtol=0, atol=1e-14)
                assert np.allclose(ours.inertia, theirs.inertia, rtol=0, atol=1e-14)


def test_a_stretched_link_changes_with_its_length_and_a_kept_one_does_not():
    data, _, _ = explicit_arm(0)
    robot = build_robot(comorph.parse_spec(data))
    design = robot.design_values.copy()
    before = robot.mass_properties(design).full()
    design[robot.parameter_names.index("upper_length")] *= 1.3
    design[robot.parameter_names.index("fore_length")] *= 1.3
    after = robot.mass_properties(design).full()
    upper, fore = robot.link_names.index("upper"), robot.link_names.index("fore")
    assert after[upper, 0] == pytest.approx(1.3 * before[upper, 0], rel=1e-13)
    assert np.array_equal(after[fore], before[fore])


def test_explicit_box_values_with_box_scaling_equal_the_density_box_at_every_length():
    data = yaml.safe_load(MANIPULATOR.read_text())
    boxes = build_robot(comorph.parse_spec(copy.deepcopy(data)))
    for link in data["links"]:
        length, w, h = data["parameters"][link["length"]]["value"], link["width"], link["height"]
        mass = link.pop("density") * length * w * h
        inertia = [mass * (w**2 + h**2) / 12, mass * (length**2 + h**2) / 12, mass * (length**2 + w**2) / 12, 0.0, 0.0, 0.0]
        link.update(mass=mass, com=[length / 2, 0.0, 0.0], inertia=inertia, inertia_scaling="box")
    explicit = build_robot(comorph.parse_spec(data))
    assert all(isinstance(link.length, str) for link in explicit.spec.links)
    rng = np.random.default_rng(2)
    for _ in range(5):
        design = random_design(boxes, rng)
        assert np.allclose(explicit.mass_properties(design).full(), boxes.mass_properties(design).full(), rtol=1e-12, atol=1e-15)


def test_a_written_spec_keeps_the_length_the_inertia_was_given_at():
    """design.yaml moves the parameter's value; the stretch must still start from the original length."""
    data, _, lengths = explicit_arm(1)
    spec = comorph.parse_spec(data)
    upper = next(link for link in spec.links if link.name == "upper")
    assert upper.inertia_length == lengths["upper"]
    written = spec_to_dict(spec)
    written["parameters"]["upper_length"]["value"] = 0.45
    again = build_robot(comorph.parse_spec(written))
    robot = build_robot(spec)
    design = again.design_values
    assert np.array_equal(again.mass_properties(design).full(), robot.mass_properties(design).full())


def test_exports_of_explicit_inertia_match_pinocchio_and_mujoco():
    data, _, _ = explicit_arm(2)
    robot = build_robot(comorph.parse_spec(data))
    for design in (robot.design_values, random_design(robot, np.random.default_rng(4))):
        check_urdf(robot, design)
        check_mjcf(robot, design)


def edited_link(**fields):
    data = copy.deepcopy(SPATIAL)
    link = data["links"][1]
    for key, value in fields.items():
        if value is None:
            link.pop(key, None)
        else:
            link[key] = value
    return data


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"mass": 1.0, "com": [0.1, 0, 0], "inertia": [1e-3, 1e-3, 1e-3, 0, 0, 0]}, r"links\[1\]\.mass: is given together with density"),
        ({"density": None}, r"links\[1\]\.density: is missing; give density \(a box\), or mass, com and inertia"),
        ({"density": None, "mass": 1.0, "com": [0.1, 0, 0]}, r"links\[1\]\.inertia: is missing"),
        ({"density": None, "mass": -1.0, "com": [0.1, 0, 0], "inertia": [1e-3, 1e-3, 1e-3, 0, 0, 0]}, r"links\[1\]\.mass: must be positive"),
        ({"density": None, "mass": 1.0, "com": [0.1, 0, 0], "inertia": [1e-3, 1e-3, 3e-3, 0, 0, 0]}, r"links\[1\]\.inertia: is not a rigid body's inertia"),
        ({"density": None, "mass": 1.0, "com": [0.1, 0, 0], "inertia": [1e-3, 1e-3, 1e-3, 2e-3, 0, 0]}, r"links\[1\]\.inertia: is not a rigid body's inertia"),
        ({"inertia_scaling": "box"}, r"links\[1\]\.inertia_scaling: is only for explicit mass"),
        ({"density": None, "mass": 1.0, "com": [0.1, 0, 0], "inertia": [1e-3, 1e-3, 1e-3, 0, 0, 0], "inertia_scaling": "box", "inertia_length": 0.0}, r"links\[1\]\.inertia_length: must be positive"),
    ],
)
def test_bad_explicit_inertia_is_a_one_line_error(fields, message):
    with pytest.raises(SpecError, match=message) as error:
        comorph.parse_spec(edited_link(**fields))
    assert "\n" not in str(error.value)


def test_a_floating_base_with_explicit_inertia_equal_to_its_box_has_the_same_dynamics():
    data = yaml.safe_load(bundled_spec("quadruped_servo", "paper.yaml").read_text())
    boxed = build_robot(comorph.parse_spec(copy.deepcopy(data)))
    base = data["base"]
    m, a, b, c = base["mass"], base["length"], base["width"], base["height"]
    base.update(com=[0.0, 0.0, 0.0], inertia=[m * (b**2 + c**2) / 12, m * (a**2 + c**2) / 12, m * (a**2 + b**2) / 12, 0.0, 0.0, 0.0])
    explicit = build_robot(comorph.parse_spec(copy.deepcopy(data)))
    base.update(com=[0.01, -0.02, 0.005])  # and a moved centre of mass changes them
    moved = build_robot(comorph.parse_spec(data))
    rng = np.random.default_rng(5)
    design = boxed.design_values
    q = np.concatenate([rng.normal(size=3), rng.uniform(-1, 1, 3), rng.uniform(-1, 1, boxed.nq - 6)])
    qd, qdd = rng.normal(size=boxed.nv), rng.normal(size=boxed.nv)
    reference = boxed.inverse_dynamics(q, qd, qdd, design).full()
    assert np.allclose(explicit.inverse_dynamics(q, qd, qdd, design).full(), reference, rtol=0, atol=1e-12)
    assert not np.allclose(moved.inverse_dynamics(q, qd, qdd, design).full(), reference, rtol=0, atol=1e-6)


def test_a_base_com_without_inertia_is_a_one_line_error():
    data = yaml.safe_load(bundled_spec("quadruped_servo", "paper.yaml").read_text())
    data["base"]["com"] = [0.0, 0.0, 0.0]
    with pytest.raises(SpecError, match=r"^base\.inertia: is missing; explicit base inertia needs com and inertia together$"):
        comorph.parse_spec(data)
