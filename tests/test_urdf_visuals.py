"""A URDF's visual meshes carried through: read at import (package:// and relative paths, a missing
file noted), stored in the spec's `visual`, placed by the scene where Pinocchio puts the URDF's
visual origin (also when a fixed joint's offset, a design parameter, moves them), drawn by the
viewer instead of the boxes, and written into the URDF and MJCF exports."""

import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pinocchio as pin
import pytest
import trimesh
import yaml

import comorph
from comorph.export.mjcf_export import write_mjcf
from comorph.export.urdf_export import urdf_text
from comorph.model.robot import build_robot
from comorph.model.urdf_import import imported
from comorph.view.scene import build_scene, pose_primitives
from comorph.view.viewer import Viewer

ARM = """<?xml version="1.0"?>
<robot name="mesh_arm">
  <link name="base"><visual><geometry><mesh filename="package://mesh_arm_description/meshes/base.stl"/></geometry></visual></link>
  <link name="upper">
    <inertial><origin xyz="0 0 0.15"/><mass value="1.0"/><inertia ixx="0.008" ixy="0" ixz="0" iyy="0.008" iyz="0" izz="0.001"/></inertial>
    <visual><origin xyz="0.01 0 0.15" rpy="0.2 0.1 -0.3"/><geometry><mesh filename="../meshes/upper.obj" scale="0.001 0.001 0.002"/></geometry></visual>
    <visual><geometry><mesh filename="package://mesh_arm_description/meshes/nothing.stl"/></geometry></visual>
    <visual><geometry><box size="0.1 0.1 0.3"/></geometry></visual>
  </link>
  <link name="fore">
    <inertial><origin xyz="0 0 0.1"/><mass value="0.5"/><inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.0005"/></inertial>
    <visual><origin xyz="0 0.02 0.1"/><geometry><mesh filename="package://mesh_arm_description/meshes/fore.stl"/></geometry></visual>
  </link>
  <link name="hand">
    <inertial><origin xyz="0 0 0.02"/><mass value="0.2"/><inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/></inertial>
    <visual><origin xyz="0 0 0.01" rpy="0 1.0 0"/><geometry><mesh filename="package://mesh_arm_description/meshes/fore.stl" scale="0.5 0.5 0.5"/></geometry></visual>
  </link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/><origin xyz="0 0 0.1"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="30" velocity="3"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="fore"/><origin xyz="0 0 0.3"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="20" velocity="3"/></joint>
  <joint name="flange" type="fixed"><parent link="fore"/><child link="hand"/><origin xyz="0 0 0.25" rpy="0 0.3 0"/></joint>
</robot>
"""


@pytest.fixture()
def package(tmp_path):
    """A ROS-like package: package.xml naming it, the URDF in urdf/, the meshes in meshes/."""
    root = tmp_path / "src" / "arm_pkg"
    (root / "urdf").mkdir(parents=True)
    (root / "meshes").mkdir()
    (root / "package.xml").write_text("<package><name>mesh_arm_description</name></package>")
    trimesh.creation.box([0.1, 0.1, 0.05]).export(root / "meshes" / "base.stl")
    trimesh.creation.box([40.0, 40.0, 150.0]).export(root / "meshes" / "upper.obj")  # mm, scaled by the URDF
    trimesh.creation.cylinder(0.02, 0.2).export(root / "meshes" / "fore.stl")
    (root / "urdf" / "arm.urdf").write_text(ARM)
    return root


TIP_AT_ZERO = [0.05 * float(np.sin(0.3)), 0.0, 0.65 + 0.05 * float(np.cos(0.3))]  # the tip at q = 0 (the flange turned 0.3 rad about y)


def arm_overlay(tmp_path, design=False):
    overlay = {"end_effectors": [{"name": "tip", "link": "hand", "offset": [0.0, 0.0, 0.05]}], "task": {"frames": 3, "duration": 1.0, "targets": {"tip": [TIP_AT_ZERO] * 3}}}
    if design:
        overlay["design"] = {"fore_length": {"joint": "flange", "axis": "z", "lower": 0.15, "upper": 0.4}}
    path = tmp_path / ("design.yaml" if design else "overlay.yaml")
    path.write_text(yaml.safe_dump(overlay))
    return path


def test_meshes_are_read_with_their_packages_and_a_missing_one_is_noted(package, tmp_path):
    result = imported(package / "urdf" / "arm.urdf", arm_overlay(tmp_path))
    links = {link.name: link for link in result.spec.links}
    assert [v.mesh for v in result.spec.base.visual] == [str((package / "meshes" / "base.stl").resolve())]
    assert [v.mesh for v in links["upper"].visual] == [str((package / "meshes" / "upper.obj").resolve())]  # relative to the URDF
    assert links["upper"].visual[0].scale == (0.001, 0.001, 0.002)
    assert len(links["fore"].visual) == 2  # its own and the merged hand's
    assert "link 'upper': mesh 'package://mesh_arm_description/meshes/nothing.stl' not found; drawn as a box" in result.notes


def placements(path, q, length=None):
    """Pinocchio's world placement of each URDF link at comorph's q (the flange moved to `length`)."""
    text = path.read_text() if length is None else path.read_text().replace('<origin xyz="0 0 0.25" rpy="0 0.3 0"/>', f'<origin xyz="0 0 {length!r}" rpy="0 0.3 0"/>')
    model = pin.buildModelFromXML(text)
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(q, float))
    return {name: data.oMf[model.getFrameId(name, pin.FrameType.BODY)] for name in ("base", "upper", "fore", "hand")}


def urdf_visuals(path):
    """(link, mesh file name, SE3 of the visual in its link) of every mesh visual of a URDF."""
    out = []
    for link in ET.parse(path).getroot().findall("link"):
        for visual in link.findall("visual"):
            mesh = visual.find("geometry/mesh")
            origin = visual.find("origin")
            if mesh is None:
                continue
            xyz = np.array([float(v) for v in (origin.get("xyz") if origin is not None else "0 0 0").split()])
            rpy = np.array([float(v) for v in (origin.get("rpy", "0 0 0") if origin is not None else "0 0 0").split()])
            out.append((link.get("name"), mesh.get("filename").rsplit("/", 1)[-1], pin.SE3(pin.rpy.rpyToMatrix(*rpy), xyz)))
    return out


@pytest.mark.parametrize("length", [None, 0.33])
def test_the_scene_places_each_mesh_where_pinocchio_puts_the_urdfs_visual(length, package, tmp_path):
    urdf = package / "urdf" / "arm.urdf"
    result = imported(urdf, arm_overlay(tmp_path, design=length is not None))
    robot = build_robot(result.spec)
    design = robot.design_values if length is None else np.array([length])
    expected = [(link, name, se3) for link, name, se3 in urdf_visuals(urdf) if name != "nothing.stl"]
    rng = np.random.default_rng(4)
    for _ in range(3):
        q = rng.uniform(-1.5, 1.5, robot.nq)
        meshes = pose_primitives(robot, q, design).meshes
        assert len(meshes) == len(expected)
        world = placements(urdf, q, length)
        for mesh, (link, name, se3) in zip(sorted(meshes, key=lambda m: m.file.name), sorted(expected, key=lambda e: e[1])):
            placed = world[link] * se3
            assert mesh.file.name == name
            assert np.allclose(mesh.position, placed.translation, atol=1e-12) and np.allclose(mesh.rotation, placed.rotation, atol=1e-12)


def test_urdf_and_mjcf_exports_carry_the_meshes(package, tmp_path):
    urdf = package / "urdf" / "arm.urdf"
    result = imported(urdf, arm_overlay(tmp_path, design=True))
    robot = build_robot(result.spec)
    design = np.array([0.3])
    exported = tmp_path / "exported.urdf"
    exported.write_text(urdf_text(robot, design))
    files = sorted(name for _, name, _ in urdf_visuals(exported))
    assert files == ["base.stl", "fore.stl", "fore.stl", "upper.obj"]
    # The exported URDF imports back with the same meshes, where they were.
    back_overlay = tmp_path / "back.yaml"  # the hand is part of the forearm in the export
    back_overlay.write_text(yaml.safe_dump({"end_effectors": [{"name": "tip", "link": "fore"}], "task": {"frames": 3, "duration": 1.0}}))
    back = imported(exported, back_overlay)
    q = np.array([0.4, -0.7])
    assert sorted((m.file.name, *np.round(m.position, 9)) for m in pose_primitives(build_robot(back.spec), q, np.zeros(0)).meshes) == sorted(
        (m.file.name, *np.round(m.position, 9)) for m in pose_primitives(robot, q, design).meshes
    )
    path = write_mjcf(robot, design, tmp_path / "arm.xml")
    model = mujoco.MjModel.from_xml_path(str(path))
    mesh_geoms = [g for g in range(model.ngeom) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH]
    assert model.nmesh == 4 and len(mesh_geoms) == 4  # one asset per file and scale
    assert all(model.geom_group[g] == 1 and model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0 for g in mesh_geoms)
    boxes = [g for g in range(model.ngeom) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX]
    assert boxes and all(model.geom_group[g] == 3 for g in boxes)  # hidden: every link has a mesh
    # The meshes draw only: the inertia is the exported one.
    assert np.allclose(model.body_mass[1:], [robot.mass_properties(design).full()[i, 0] for i in range(len(robot.link_names))])


def test_a_dae_mesh_is_converted_for_mujoco(package, tmp_path):
    pytest.importorskip("collada")
    trimesh.creation.box([0.05, 0.05, 0.2]).export(package / "meshes" / "fore.dae")
    urdf = package / "urdf" / "arm.urdf"
    urdf.write_text(ARM.replace("meshes/fore.stl", "meshes/fore.dae"))
    result = imported(urdf, arm_overlay(tmp_path))
    robot = build_robot(result.spec)
    path = write_mjcf(robot, robot.design_values, tmp_path / "arm.xml")
    converted = sorted(p.name for p in (tmp_path / "arm_meshes").iterdir())
    assert len(converted) == 2 and all(name.endswith("_fore.stl") for name in converted)  # two scales of the one DAE
    assert mujoco.MjModel.from_xml_path(str(path)).nmesh == 4


def test_the_viewer_draws_the_meshes_instead_of_the_boxes(package, tmp_path):
    result = imported(package / "urdf" / "arm.urdf", arm_overlay(tmp_path))
    problem = comorph.problem_from_spec(result.spec)
    x = problem.initial_guess()
    scene = build_scene(problem, {"initial": x, "optimised": x})
    viewer = Viewer({"task": scene}, port=0)
    try:
        viewer.slider.value = 2
        for nodes, motion in zip(viewer.nodes["task"], scene.motions):
            frame = motion.frames[2]
            assert len(nodes.meshes) == len(frame.meshes) == 4
            for k, node in nodes.meshes:
                assert np.allclose(node.position, frame.meshes[k].position)
            assert not any(node.visible for node in nodes.boxes)  # both links have meshes
    finally:
        viewer.stop()
