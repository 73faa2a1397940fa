"""One design as plain numbers: the rigid bodies, joints and attachment points that exporters write.

The URDF and MJCF writers both need the same numeric description of a robot at one design
vector; it is evaluated here once from the robot's own CasADi functions (mass_properties,
joint_origins, local points), so an export is exactly the model comorph optimised.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from comorph.errors import ComorphError
from comorph.model.robot import Robot


@dataclass(frozen=True)
class LinkBody:
    name: str
    parent: str  # a link name or the base's name
    joint_name: str
    joint_axis: np.ndarray  # unit vector in the link (and parent) frame
    joint_lower: float  # rad
    joint_upper: float  # rad
    joint_origin: np.ndarray  # joint position in the parent frame
    length: float  # box along local x, from 0 to length
    width: float  # along local y
    height: float  # along local z
    mass: float  # box plus the payloads it holds
    com: np.ndarray  # centre of mass in the link frame
    inertia_com: np.ndarray  # (3, 3) rotational inertia about the centre of mass, link axes


@dataclass(frozen=True)
class AttachedPoint:
    link: str  # a link name or the base's name
    position: np.ndarray  # in that link's frame


@dataclass(frozen=True)
class LinearActuatorBody:
    name: str
    body_length: float  # m, the shortest length
    stroke: float  # m, so the length lies in [body_length, body_length + stroke]
    attach_from: AttachedPoint
    attach_to: AttachedPoint


@dataclass(frozen=True)
class RotaryActuatorBody:
    name: str
    joint_name: str


@dataclass(frozen=True)
class DesignBodies:
    """A robot at one design: everything an exporter writes, in SI units and link frames."""

    name: str
    base: str
    gravity: np.ndarray
    links: list[LinkBody]  # in spec order (parents before children)
    actuators: list[LinearActuatorBody | RotaryActuatorBody]  # in spec order
    end_effectors: dict[str, AttachedPoint]

    def children(self, parent: str) -> list[LinkBody]:
        return [link for link in self.links if link.parent == parent]


def require_fixed_base(robot: Robot) -> None:
    """Exports and the replay cover fixed-base robots; a floating base gets one line saying so."""
    if robot.spec.base.type != "fixed":
        raise ComorphError(f"base.type: a {robot.spec.base.type} base cannot be exported or replayed yet; exports support fixed-base robots")


def design_bodies(robot: Robot, design: np.ndarray) -> DesignBodies:
    require_fixed_base(robot)
    design = np.asarray(design, dtype=float)
    spec = robot.spec
    props = robot.mass_properties(design).full()
    origins = robot.joint_origins(design).full()

    def evaluate(expression: ca.SX) -> np.ndarray:
        return ca.Function("value", [robot.p], [expression])(design).full().ravel()

    def point(link: str, anchor: str, offset) -> AttachedPoint:
        return AttachedPoint(link, evaluate(robot.local_point(link, anchor, offset)))

    links = []
    for i, link in enumerate(spec.links):
        mass, first_moment, inertia_origin = props[i, 0], props[i, 1:4], props[i, 4:].reshape(3, 3)
        com = first_moment / mass
        # Parallel-axis theorem back from the link origin to the centre of mass.
        inertia_com = inertia_origin - mass * (com @ com * np.eye(3) - np.outer(com, com))
        links.append(
            LinkBody(
                name=link.name,
                parent=link.parent,
                joint_name=link.joint.name,
                joint_axis=np.asarray(robot.joint_axis[i], dtype=float),
                joint_lower=float(robot.joint_lower[i]),
                joint_upper=float(robot.joint_upper[i]),
                joint_origin=origins[i],
                length=float(evaluate(robot.link_length(link.name))[0]),
                width=float(link.width),
                height=float(link.height),
                mass=float(mass),
                com=com,
                inertia_com=0.5 * (inertia_com + inertia_com.T),
            )
        )
    actuators: list[LinearActuatorBody | RotaryActuatorBody] = []
    for k, (act, kind) in enumerate(zip(spec.actuators, (a.kind for a in robot.actuators))):
        if kind == "linear":
            ends = [point(p.link, p.anchor, p.offset) for p in (act.attach_from, act.attach_to)]
            actuators.append(LinearActuatorBody(act.name, float(act.body_length), float(act.stroke), *ends))
        elif kind == "rotary":
            actuators.append(RotaryActuatorBody(act.name, act.joint))
        else:
            raise ComorphError(f"actuators[{k}] ({act.name}): {kind} actuators cannot be exported yet; URDF and MJCF export supports rotary and linear actuators")
    end_effectors = {ee.name: point(ee.link, ee.anchor, ee.offset) for ee in spec.end_effectors}
    return DesignBodies(spec.name, spec.base.name, robot.gravity.copy(), links, actuators, end_effectors)
