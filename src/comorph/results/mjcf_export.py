"""MJCF (MuJoCo) of one design: nested bodies with explicit inertia, box geoms, hinge joints, actuators.

- Each link is a body at its joint origin (no fixed rotation, as in comorph), with an explicit
  `<inertial>` (mass, centre of mass, full inertia about it: box plus payloads) and a box geom.
- Geoms neither collide nor make contacts (contype = conaffinity = 0): comorph has no collisions.
- A rotary actuator is a `<motor>` on its joint. A linear actuator is a spatial tendon between two
  sites at its attachment points with a `<motor>` on the tendon (gear 1): MuJoCo's tendon length is
  the distance between the sites, its moment arm d(length)/dq is comorph's moment-arm column, and
  a positive control force acts along +d(length), i.e. extends the actuator, as comorph's positive
  force does. Controls are unlimited (comorph has no force limit); tests check both signs.
  Tendons have no length range: the stroke is a constraint of the plan, not an end stop, so a
  replay can report by how much a tracked motion would overrun it.
- End effectors are sites named `end_effector_<name>`.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np

from comorph.model.robot import Robot
from comorph.results.design_bodies import DesignBodies, LinearActuatorBody, LinkBody, design_bodies
from comorph.results.urdf_export import number, vector

DEFAULT_TIMESTEP = 0.001  # s


def site_name(actuator: str, end: str) -> str:
    return f"{actuator}_{end}"  # end: "from" or "to"


def end_effector_site(name: str) -> str:
    return f"end_effector_{name}"


def mjcf_text(robot: Robot, design: np.ndarray, timestep: float = DEFAULT_TIMESTEP) -> str:
    bodies = design_bodies(robot, design)
    root = ET.Element("mujoco", {"model": bodies.name})
    root.append(ET.Comment(" written by comorph: SI units, link frames at their joints, boxes along local x "))
    ET.SubElement(root, "compiler", {"angle": "radian", "inertiafromgeom": "false", "autolimits": "true"})
    ET.SubElement(root, "option", {"timestep": number(timestep), "gravity": vector(bodies.gravity)})
    default = ET.SubElement(root, "default")
    ET.SubElement(default, "geom", {"contype": "0", "conaffinity": "0", "rgba": "0.6 0.65 0.75 1"})
    ET.SubElement(default, "site", {"size": "0.008", "rgba": "0.9 0.4 0.1 1"})
    worldbody = ET.SubElement(root, "worldbody")
    sites = _sites_by_link(bodies)
    for site in sites.get(bodies.base, []):
        ET.SubElement(worldbody, "site", site)
    for link in bodies.children(bodies.base):
        _append_body(worldbody, link, bodies, sites)

    linear = [a for a in bodies.actuators if isinstance(a, LinearActuatorBody)]
    if linear:
        tendons = ET.SubElement(root, "tendon")
        for act in linear:
            tendon = ET.SubElement(tendons, "spatial", {"name": act.name, "width": "0.01", "rgba": "0.2 0.5 0.9 1"})
            ET.SubElement(tendon, "site", {"site": site_name(act.name, "from")})
            ET.SubElement(tendon, "site", {"site": site_name(act.name, "to")})
    actuators = ET.SubElement(root, "actuator")
    for act in bodies.actuators:
        if isinstance(act, LinearActuatorBody):
            ET.SubElement(actuators, "motor", {"name": act.name, "tendon": act.name, "gear": "1"})
        else:
            ET.SubElement(actuators, "motor", {"name": act.name, "joint": act.joint_name, "gear": "1"})
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


def _sites_by_link(bodies: DesignBodies) -> dict[str, list[dict[str, str]]]:
    sites: dict[str, list[dict[str, str]]] = {}
    for act in bodies.actuators:
        if isinstance(act, LinearActuatorBody):
            for end, point in (("from", act.attach_from), ("to", act.attach_to)):
                sites.setdefault(point.link, []).append({"name": site_name(act.name, end), "pos": vector(point.position)})
    for name, point in bodies.end_effectors.items():
        sites.setdefault(point.link, []).append({"name": end_effector_site(name), "pos": vector(point.position), "rgba": "0.1 0.8 0.2 1"})
    return sites


def _append_body(parent: ET.Element, link: LinkBody, bodies: DesignBodies, sites: dict) -> None:
    body = ET.SubElement(parent, "body", {"name": link.name, "pos": vector(link.joint_origin)})
    inertia = link.inertia_com
    full = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]
    ET.SubElement(body, "inertial", {"pos": vector(link.com), "mass": number(link.mass), "fullinertia": vector(full)})
    ET.SubElement(body, "joint", {"name": link.joint_name, "type": "hinge", "axis": vector(link.joint_axis), "range": vector([link.joint_lower, link.joint_upper])})
    ET.SubElement(body, "geom", {"type": "box", "pos": vector([link.length / 2, 0.0, 0.0]), "size": vector([link.length / 2, link.width / 2, link.height / 2])})
    for site in sites.get(link.name, []):
        ET.SubElement(body, "site", site)
    for child in bodies.children(link.name):
        _append_body(body, child, bodies, sites)


def write_mjcf(robot: Robot, design: np.ndarray, path: str | Path, timestep: float = DEFAULT_TIMESTEP) -> Path:
    path = Path(path)
    path.write_text(mjcf_text(robot, design, timestep))
    return path


def dof_indices(model, robot: Robot) -> np.ndarray:
    """MuJoCo's dof address of each comorph joint, in robot joint order (MuJoCo orders a tree
    depth-first as written, comorph in spec order; they differ for branching trees). A model of
    hinges only has one qpos per dof, so these also index qpos."""
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name) for name in robot.joint_names]
    return np.array([model.jnt_dofadr[i] for i in ids], dtype=int)


def actuator_indices(model, robot: Robot) -> np.ndarray:
    """MuJoCo's actuator id of each comorph actuator, in robot actuator order."""
    return np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name) for name in robot.actuator_names], dtype=int)
