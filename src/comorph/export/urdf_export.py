"""URDF of one design: box links with their exact inertia, revolute and prismatic joints with limits, actuators.

Link frames are comorph's: the joint origin in the parent frame, turned by the joint's fixed
`rpy_deg` (URDF's own `<origin rpy>` convention); the inertial block is the box plus the payloads that link holds, about
their common centre of mass. A rotary actuator, and a prismatic joint's motor, becomes a standard `<transmission>`. URDF has
no element for a linear actuator between two links, so each is written as a
`<comorph:linear_actuator>` block (namespace `urn:comorph`) that URDF parsers ignore, and so
is the gravity vector (`<comorph:gravity>`), which URDF cannot carry either.

A four-bar is a `<comorph:fourbar>` block (servo and rocker points, crank and coupler lengths,
branch, servo range, the loop plane); its driven joint is an ordinary revolute joint with its
limits and no transmission, since the servo turns the crank, not the joint. A floating base is
the root link with its box inertia and base payloads; URDF has no floating joint, a floating root
is how it says so (Pinocchio: `buildModelFromXML(text, pin.JointModelFreeFlyer())`), and a
`<comorph:floating_base>` element names the link and comorph's six base coordinates.

A link with visual meshes (a spec's `visual`, e.g. from an imported URDF) has them as its
`<visual>` elements (absolute file paths), in place of its box; the box stays its `<collision>`.

A folded mimic joint is an ordinary joint with URDF's `<mimic joint multiplier offset>`; its own
entry of `ratings` is the master's (comorph gives it no coordinate).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from comorph.export.design_bodies import (
    DesignBodies,
    FourBarBody,
    JointMotorBody,
    LinearActuatorBody,
    design_bodies,
)
from comorph.export.visuals import PlacedMesh, placed_meshes
from comorph.model.robot import Robot
from comorph.model.spatial import rotation_rpy
from comorph.problem.problem import CoDesignProblem

COMORPH_NAMESPACE = "urn:comorph"


@dataclass(frozen=True)
class JointRatings:
    """URDF's required `<limit effort velocity>` per joint (N·m, rad/s; N, m/s on a prismatic joint), in robot joint order."""

    effort: np.ndarray
    velocity: np.ndarray


def motion_ratings(problem: CoDesignProblem, x: np.ndarray) -> JointRatings:
    """The peak joint torque (R tau) and joint speed of x's motion: what the joints must bear."""
    robot, nodes = problem.robot, problem.layout.nodes
    q, qd, _ = problem.equation_of_motion.motion_derivatives(x)  # at every node, as the forces
    moment_arms = robot.moment_arms.map(nodes)(q.T, problem.layout.design(x)).full().reshape(robot.nv, nodes, robot.na)
    torque = np.einsum("vfa,fa->fv", moment_arms, problem.layout.tau(x))[:, robot.n_base :]  # joints only, not the base
    return JointRatings(np.abs(torque).max(axis=0), np.abs(qd[:, robot.n_base :]).max(axis=0))


def number(value: float) -> str:
    """Shortest text that reads back as exactly the same float (exports must match to 1e-9)."""
    return repr(float(value))


def vector(values) -> str:
    return " ".join(number(v) for v in values)


def urdf_text(robot: Robot, design: np.ndarray, ratings: JointRatings | None = None) -> str:
    """The URDF of `robot` at `design`. Without ratings, effort and velocity are written as 0
    (comorph's model has no such limits); `motion_ratings` gives the needs of a motion."""
    bodies = design_bodies(robot, design)
    meshes: dict[str, list[PlacedMesh]] = {}
    for mesh in placed_meshes(robot, design):
        meshes.setdefault(mesh.link, []).append(mesh)
    ET.register_namespace("comorph", COMORPH_NAMESPACE)
    root = ET.Element("robot", {"name": bodies.name})
    root.append(ET.Comment(" written by comorph: SI units, link frames at their joints, boxes along local x "))
    # URDF has no gravity; a simulator must set this vector itself (Pinocchio: model.gravity).
    ET.SubElement(root, f"{{{COMORPH_NAMESPACE}}}gravity", {"xyz": vector(bodies.gravity)})
    base = ET.SubElement(root, "link", {"name": bodies.base})
    if bodies.floating_base is not None:
        body = bodies.floating_base
        root.insert(list(root).index(base), ET.Comment(
            " Floating base: the root link moves freely (load it with a free-flyer root joint). comorph's base"
            " coordinates are x, y, z of the link frame in world, then yaw, pitch, roll with R = Rz Ry Rx. "
        ))
        ET.SubElement(root, f"{{{COMORPH_NAMESPACE}}}floating_base", {"link": body.name, "coordinates": "x y z yaw pitch roll", "rotation": "Rz(yaw) Ry(pitch) Rx(roll)"})
        _append_inertial(base, body.mass, body.com, body.inertia_com)
        _append_box(base, np.zeros(3), [body.length, body.width, body.height], meshes.get(bodies.base, []))
    elif bodies.base in meshes:
        _append_meshes(base, meshes[bodies.base])
    for link in bodies.links:
        element = ET.SubElement(root, "link", {"name": link.name})
        _append_inertial(element, link.mass, link.com, link.inertia_com)
        _append_box(element, [link.length / 2, 0.0, 0.0], [link.length, link.width, link.height], meshes.get(link.name, []))
    for i, link in enumerate(bodies.links):
        joint = ET.SubElement(root, "joint", {"name": link.joint_name, "type": link.joint_type})
        ET.SubElement(joint, "parent", {"link": link.parent})
        ET.SubElement(joint, "child", {"link": link.name})
        ET.SubElement(joint, "origin", {"xyz": vector(link.joint_origin), "rpy": vector(link.joint_rpy)})
        ET.SubElement(joint, "axis", {"xyz": vector(link.joint_axis)})
        if link.joint_mimic is not None:
            master, multiplier, offset = link.joint_mimic
            ET.SubElement(joint, "mimic", {"joint": master, "multiplier": number(multiplier), "offset": number(offset)})
        k = robot.link_coordinate[i] - robot.n_base  # ratings are per joint coordinate: a mimic's are its master's
        effort = 0.0 if ratings is None else ratings.effort[k]
        velocity = 0.0 if ratings is None else ratings.velocity[k]
        limits = {"lower": number(link.joint_lower), "upper": number(link.joint_upper), "effort": number(effort), "velocity": number(velocity)}
        ET.SubElement(joint, "limit", limits)
    _append_actuators(root, bodies)
    ET.indent(root)
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _append_inertial(element: ET.Element, mass: float, com, inertia: np.ndarray) -> None:
    inertial = ET.SubElement(element, "inertial")
    ET.SubElement(inertial, "origin", {"xyz": vector(com), "rpy": "0 0 0"})
    ET.SubElement(inertial, "mass", {"value": number(mass)})
    # URDF's ixy, ixz, iyz are the tensor's off-diagonal entries (not products of inertia).
    entries = {"ixx": inertia[0, 0], "ixy": inertia[0, 1], "ixz": inertia[0, 2], "iyy": inertia[1, 1], "iyz": inertia[1, 2], "izz": inertia[2, 2]}
    ET.SubElement(inertial, "inertia", {k: number(v) for k, v in entries.items()})


def _append_box(element: ET.Element, centre, size, meshes: list[PlacedMesh]) -> None:
    """The box as collision, and as visual unless the link has meshes, which are then its visuals."""
    for tag in ("collision",) if meshes else ("visual", "collision"):
        shape = ET.SubElement(element, tag)
        ET.SubElement(shape, "origin", {"xyz": vector(centre), "rpy": "0 0 0"})
        geometry = ET.SubElement(shape, "geometry")
        ET.SubElement(geometry, "box", {"size": vector(size)})
    _append_meshes(element, meshes)


def _append_meshes(element: ET.Element, meshes: list[PlacedMesh]) -> None:
    for mesh in meshes:
        visual = ET.SubElement(element, "visual")
        ET.SubElement(visual, "origin", {"xyz": vector(mesh.position), "rpy": vector(rotation_rpy(mesh.rotation))})
        geometry = ET.SubElement(visual, "geometry")
        ET.SubElement(geometry, "mesh", {"filename": str(mesh.file), "scale": vector(mesh.scale)})


def _append_actuators(root: ET.Element, bodies: DesignBodies) -> None:
    linear = [a for a in bodies.actuators if isinstance(a, LinearActuatorBody)]
    fourbars = [a for a in bodies.actuators if isinstance(a, FourBarBody)]
    for act in bodies.actuators:
        if not isinstance(act, JointMotorBody):
            continue
        transmission = ET.SubElement(root, "transmission", {"name": f"{act.name}_transmission"})
        ET.SubElement(transmission, "type").text = "transmission_interface/SimpleTransmission"
        joint = ET.SubElement(transmission, "joint", {"name": act.joint_name})
        ET.SubElement(joint, "hardwareInterface").text = "hardware_interface/EffortJointInterface"
        actuator = ET.SubElement(transmission, "actuator", {"name": act.name})
        ET.SubElement(actuator, "mechanicalReduction").text = "1"
    if fourbars:
        _append_fourbars(root, fourbars)
    if not linear:
        return
    root.append(ET.Comment(
        " Linear actuators: URDF cannot express a force between two links. Each acts along the line between"
        " its two attachment points (xyz in that link's frame); a positive force extends it; its length stays"
        " in [body_length, body_length + stroke]. "
    ))
    for act in linear:
        element = ET.SubElement(root, f"{{{COMORPH_NAMESPACE}}}linear_actuator", {"name": act.name, "body_length": number(act.body_length), "stroke": number(act.stroke)})
        for tag, end in (("attach_from", act.attach_from), ("attach_to", act.attach_to)):
            ET.SubElement(element, f"{{{COMORPH_NAMESPACE}}}{tag}", {"link": end.link, "xyz": vector(end.position)})


def _append_fourbars(root: ET.Element, fourbars: list[FourBarBody]) -> None:
    root.append(ET.Comment(
        " Four-bar linkages: URDF cannot express a closed loop. The servo (on the joint's parent link) turns a"
        " massless crank of crank_length; a massless coupler of coupler_length joins the crank tip to the rocker"
        " point on the joint's child link. The loop lies in the plane normal to axis (parent link frame); the servo"
        " angle is measured about axis from plane_u; branch (+1 or -1) picks the assembly; angles in rad. "
    ))
    for act in fourbars:
        attributes = {
            "name": act.name, "joint": act.joint_name, "crank_length": number(act.crank_length), "coupler_length": number(act.coupler_length),
            "branch": str(act.branch), "axis": vector(act.axis), "plane_u": vector(act.plane_u),
            "servo_lower": number(act.servo_lower), "servo_upper": number(act.servo_upper), "toggle_margin": number(act.toggle_margin),
        }
        element = ET.SubElement(root, f"{{{COMORPH_NAMESPACE}}}fourbar", attributes)
        for tag, end in (("servo", act.servo), ("rocker", act.rocker)):
            ET.SubElement(element, f"{{{COMORPH_NAMESPACE}}}{tag}", {"link": end.link, "xyz": vector(end.position)})


def write_urdf(robot: Robot, design: np.ndarray, path: str | Path, ratings: JointRatings | None = None) -> Path:
    path = Path(path)
    path.write_text(urdf_text(robot, design, ratings))
    return path
