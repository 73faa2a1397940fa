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
from comorph.model.fourbar import plane_basis
from comorph.model.robot import Robot
from comorph.model.spatial import inertia_about_com


@dataclass(frozen=True)
class LinkBody:
    name: str
    parent: str  # a link name or the base's name
    joint_name: str
    joint_type: str  # "revolute" or "prismatic"
    joint_axis: np.ndarray  # unit vector in the joint frame (the link frame at q = 0, after joint_rotation)
    joint_lower: float  # rad (m for a prismatic joint)
    joint_upper: float  # rad (m)
    joint_mimic: tuple[str, float, float] | None  # (joint, multiplier, offset) of a folded mimic joint, else None
    joint_origin: np.ndarray  # joint position in the parent frame
    joint_rotation: np.ndarray  # (3, 3) fixed rotation of the joint frame in the parent frame
    joint_rpy: np.ndarray  # the same as URDF roll, pitch, yaw (rad)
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
class JointMotorBody:
    """A motor acting on its joint's own coordinate: a servo on a revolute joint (torque), or a
    linear motor along a prismatic joint (force)."""

    name: str
    joint_name: str


@dataclass(frozen=True)
class FourBarBody:
    """A servo driving `joint_name` through a planar four-bar: the servo at `servo` on the joint's
    parent link turns a crank of `crank_length`; a coupler of `coupler_length` joins the crank tip
    to `rocker` on the child link. The loop lies in the plane normal to `axis` (the joint axis in
    the parent link's frame); the servo angle is measured about `axis` from `plane_u`, towards
    axis x plane_u (comorph.model.fourbar.plane_basis), and `branch` picks the assembly."""

    name: str
    joint_name: str
    servo: AttachedPoint
    rocker: AttachedPoint
    crank_length: float
    coupler_length: float
    branch: int
    axis: np.ndarray  # unit, in the parent link's frame
    plane_u: np.ndarray  # the servo angle's zero direction, in the parent link's frame
    servo_lower: float  # rad
    servo_upper: float  # rad
    toggle_margin: float  # rad


@dataclass(frozen=True)
class BaseBody:
    """A floating base: a box centred on the base frame, with the payloads it holds."""

    name: str
    length: float
    width: float
    height: float
    mass: float  # box plus payloads
    com: np.ndarray  # in the base frame
    inertia_com: np.ndarray  # (3, 3) about the centre of mass, base axes


ActuatorBody = LinearActuatorBody | JointMotorBody | FourBarBody


@dataclass(frozen=True)
class DesignBodies:
    """A robot at one design: everything an exporter writes, in SI units and link frames."""

    name: str
    base: str
    gravity: np.ndarray
    links: list[LinkBody]  # in spec order (parents before children)
    actuators: list[ActuatorBody]  # in spec order
    end_effectors: dict[str, AttachedPoint]
    floating_base: BaseBody | None = None  # None: the base is fixed to the world

    def children(self, parent: str) -> list[LinkBody]:
        return [link for link in self.links if link.parent == parent]


def design_bodies(robot: Robot, design: np.ndarray) -> DesignBodies:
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
        mass = props[i, 0]
        com, inertia_com = inertia_about_com(mass, props[i, 1:4], props[i, 4:].reshape(3, 3))
        links.append(
            LinkBody(
                name=link.name,
                parent=link.parent,
                joint_name=link.joint.name,
                joint_type=link.joint.type,
                joint_axis=np.asarray(robot.joint_axis[i], dtype=float),
                joint_lower=float(robot.link_joint_lower[i]),
                joint_upper=float(robot.link_joint_upper[i]),
                joint_mimic=None if link.joint.mimic is None else (link.joint.mimic.joint, float(link.joint.mimic.multiplier), float(link.joint.mimic.offset)),
                joint_origin=origins[i],
                joint_rotation=robot.joint_origin_rotation[i].copy(),
                joint_rpy=np.deg2rad(np.asarray(link.joint.rpy_deg, dtype=float)),
                length=float(evaluate(robot.link_length(link.name))[0]),
                width=float(link.width),
                height=float(link.height),
                mass=float(mass),
                com=com,
                inertia_com=inertia_com,
            )
        )
    actuators: list[ActuatorBody] = []
    for k, (act, kind) in enumerate(zip(spec.actuators, (a.kind for a in robot.actuators))):
        if kind == "linear":
            ends = [point(p.link, p.anchor, p.offset) for p in (act.attach_from, act.attach_to)]
            actuators.append(LinearActuatorBody(act.name, float(act.body_length), float(act.stroke), *ends))
        elif kind in ("rotary", "prismatic"):
            actuators.append(JointMotorBody(act.name, act.joint))
        elif kind == "fourbar":
            actuators.append(_fourbar_body(robot, act, evaluate, point))
        else:
            raise ComorphError(f"actuators[{k}] ({act.name}): {kind} actuators cannot be exported; URDF and MJCF export supports rotary, prismatic, linear and four-bar actuators")
    end_effectors = {ee.name: point(ee.link, ee.anchor, ee.offset) for ee in spec.end_effectors}
    floating_base = _base_body(robot, design) if robot.floating else None
    return DesignBodies(spec.name, spec.base.name, robot.gravity.copy(), links, actuators, end_effectors, floating_base)


def _fourbar_body(robot: Robot, act, evaluate, point) -> FourBarBody:
    j = robot.joint_names.index(act.joint)
    # The loop plane is normal to the joint axis as seen from the parent link (the joint's fixed
    # origin rotation applied), exactly as robot.servo_angles measures it.
    axis = np.asarray(robot.joint_axis_in_parent[j], dtype=float)
    return FourBarBody(
        name=act.name,
        joint_name=act.joint,
        servo=point(act.servo.link, act.servo.anchor, act.servo.offset),
        rocker=point(act.rocker.link, act.rocker.anchor, act.rocker.offset),
        crank_length=float(evaluate(robot.scalar(act.crank_length))[0]),
        coupler_length=float(evaluate(robot.scalar(act.coupler_length))[0]),
        branch=int(act.branch),
        axis=axis,
        plane_u=plane_basis(axis)[0],
        servo_lower=float(np.deg2rad(act.servo_lower_deg)),
        servo_upper=float(np.deg2rad(act.servo_upper_deg)),
        toggle_margin=float(np.deg2rad(act.toggle_margin_deg)),
    )


def _base_body(robot: Robot, design: np.ndarray) -> BaseBody:
    base = robot.spec.base
    mass, first_moment, inertia_origin = (ca.Function("base", [robot.p], [v])(design).full() for v in robot.base_mass_properties)
    mass = float(mass.item())
    com, inertia_com = inertia_about_com(mass, first_moment.ravel(), inertia_origin)
    return BaseBody(base.name, float(base.length), float(base.width), float(base.height), mass, com, inertia_com)
