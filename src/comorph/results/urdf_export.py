"""URDF of one design: box links with their exact inertia, revolute joints with limits, actuators.

Link frames are comorph's: the joint origin in the parent frame with no fixed rotation, so every
`<origin rpy>` is zero; the inertial block is the box plus the payloads that link holds, about
their common centre of mass. A rotary actuator becomes a standard `<transmission>`. URDF has
no element for a linear actuator between two links, so each is written as a
`<comorph:linear_actuator>` block (namespace `urn:comorph`) that URDF parsers ignore, and so
is the gravity vector (`<comorph:gravity>`), which URDF cannot carry either.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from comorph.model.robot import Robot
from comorph.problem.problem import CoDesignProblem
from comorph.results.design_bodies import DesignBodies, LinearActuatorBody, design_bodies

COMORPH_NAMESPACE = "urn:comorph"


@dataclass(frozen=True)
class JointRatings:
    """URDF's required `<limit effort velocity>` per joint (N·m, rad/s), in robot joint order."""

    effort: np.ndarray
    velocity: np.ndarray


def motion_ratings(problem: CoDesignProblem, x: np.ndarray) -> JointRatings:
    """The peak joint torque (R tau) and joint speed of x's motion: what the joints must bear."""
    robot, frames = problem.robot, problem.plan.frames
    q, qd, _ = problem.equation_of_motion.motion_derivatives(x)
    moment_arms = robot.moment_arms.map(frames)(q.T, problem.layout.design(x)).full().reshape(robot.nv, frames, robot.na)
    torque = np.einsum("vfa,fa->fv", moment_arms, problem.layout.tau(x))
    return JointRatings(np.abs(torque).max(axis=0), np.abs(qd).max(axis=0))


def number(value: float) -> str:
    """Shortest text that reads back as exactly the same float (exports must match to 1e-9)."""
    return repr(float(value))


def vector(values) -> str:
    return " ".join(number(v) for v in values)


def urdf_text(robot: Robot, design: np.ndarray, ratings: JointRatings | None = None) -> str:
    """The URDF of `robot` at `design`. Without ratings, effort and velocity are written as 0
    (comorph's model has no such limits); `motion_ratings` gives the needs of a motion."""
    bodies = design_bodies(robot, design)
    ET.register_namespace("comorph", COMORPH_NAMESPACE)
    root = ET.Element("robot", {"name": bodies.name})
    root.append(ET.Comment(" written by comorph: SI units, link frames at their joints, boxes along local x "))
    # URDF has no gravity; a simulator must set this vector itself (Pinocchio: model.gravity).
    ET.SubElement(root, f"{{{COMORPH_NAMESPACE}}}gravity", {"xyz": vector(bodies.gravity)})
    ET.SubElement(root, "link", {"name": bodies.base})
    for link in bodies.links:
        element = ET.SubElement(root, "link", {"name": link.name})
        inertial = ET.SubElement(element, "inertial")
        ET.SubElement(inertial, "origin", {"xyz": vector(link.com), "rpy": "0 0 0"})
        ET.SubElement(inertial, "mass", {"value": number(link.mass)})
        inertia = link.inertia_com
        # URDF's ixy, ixz, iyz are the tensor's off-diagonal entries (not products of inertia).
        entries = {"ixx": inertia[0, 0], "ixy": inertia[0, 1], "ixz": inertia[0, 2], "iyy": inertia[1, 1], "iyz": inertia[1, 2], "izz": inertia[2, 2]}
        ET.SubElement(inertial, "inertia", {k: number(v) for k, v in entries.items()})
        for tag in ("visual", "collision"):
            shape = ET.SubElement(element, tag)
            ET.SubElement(shape, "origin", {"xyz": vector([link.length / 2, 0.0, 0.0]), "rpy": "0 0 0"})
            geometry = ET.SubElement(shape, "geometry")
            ET.SubElement(geometry, "box", {"size": vector([link.length, link.width, link.height])})
    for i, link in enumerate(bodies.links):
        joint = ET.SubElement(root, "joint", {"name": link.joint_name, "type": "revolute"})
        ET.SubElement(joint, "parent", {"link": link.parent})
        ET.SubElement(joint, "child", {"link": link.name})
        ET.SubElement(joint, "origin", {"xyz": vector(link.joint_origin), "rpy": "0 0 0"})
        ET.SubElement(joint, "axis", {"xyz": vector(link.joint_axis)})
        effort = 0.0 if ratings is None else ratings.effort[i]
        velocity = 0.0 if ratings is None else ratings.velocity[i]
        limits = {"lower": number(link.joint_lower), "upper": number(link.joint_upper), "effort": number(effort), "velocity": number(velocity)}
        ET.SubElement(joint, "limit", limits)
    _append_actuators(root, bodies)
    ET.indent(root)
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _append_actuators(root: ET.Element, bodies: DesignBodies) -> None:
    linear = [a for a in bodies.actuators if isinstance(a, LinearActuatorBody)]
    for act in bodies.actuators:
        if isinstance(act, LinearActuatorBody):
            continue
        transmission = ET.SubElement(root, "transmission", {"name": f"{act.name}_transmission"})
        ET.SubElement(transmission, "type").text = "transmission_interface/SimpleTransmission"
        joint = ET.SubElement(transmission, "joint", {"name": act.joint_name})
        ET.SubElement(joint, "hardwareInterface").text = "hardware_interface/EffortJointInterface"
        actuator = ET.SubElement(transmission, "actuator", {"name": act.name})
        ET.SubElement(actuator, "mechanicalReduction").text = "1"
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


def write_urdf(robot: Robot, design: np.ndarray, path: str | Path, ratings: JointRatings | None = None) -> Path:
    path = Path(path)
    path.write_text(urdf_text(robot, design, ratings))
    return path
