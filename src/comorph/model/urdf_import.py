"""A comorph spec from a URDF and a small YAML overlay (`comorph import-urdf ROBOT.urdf OVERLAY.yaml`).

The URDF gives the tree: revolute, continuous and prismatic joints (origin, rpy, axis, limits)
and each link's inertia. A joint's `<limit velocity>` (rad/s) becomes its `velocity_limit_deg_s`,
and its `<limit effort>` (N m) the `torque_limit` of the rotary actuator on it; a prismatic
joint's (m/s, N) its `velocity_limit` and the `max_force` of the linear motor along it. 0 (what
comorph's own exporter writes when it has no rating) means no limit. Fixed joints are merged: the child's
inertia joins its parent's and anything below it hangs off the parent with the fixed transform
composed in. The overlay says what the URDF cannot: which joint offsets are design parameters,
how link inertias follow a length change, the base (fixed or floating), the actuators, end
effectors, payloads and the task.

Joints that move, and joints held fixed (`_Builder._held_positions`). A prismatic joint moves,
on a linear motor along it, unless the overlay's `prismatic:` holds it (at 0 clamped into its
limits, or at a position), when it is merged like a fixed joint with its slide composed into its
origin. A `<mimic>` joint is folded onto its joint by default (`mimic: folded`: it moves with it,
without a coordinate of its own; `_Builder._folded_mimics`), held where it is with its joint at 0
(or where that joint is held) with `mimic: fixed`, or moves on its own with `mimic: free` (as
Pinocchio reads a URDF by default). A fixed joint's `<mimic>` and a `<transmission>` on a fixed,
held or folded joint are ignored. Each such choice is a one-line note (`Imported.notes`), which
the CLI prints.

Link frames. comorph draws a link as a box along its local x axis, from its joint to
x = length, and stretches an inertia along x (`inertia_scaling: box`). So each moving link's
comorph frame is its URDF frame turned by a signed permutation of the axes that puts x along
the link: along the offset of its design parameter (a thigh whose knee sits at z = -0.3 gets
x = -z), else along the dominant axis of its first child joint's offset, else of its centre of
mass. The turn is exact — joint origins, rpy, axes, inertias, meshes and the overlay's points
(given in the URDF link frames) are re-expressed in it — so the dynamics in joint space are the
URDF's; only the drawn boxes are approximate (width and height from the box with the same
inertia). Design parameters are lengths: the magnitude of one component of a joint's origin,
with the URDF's sign kept (a parameter along a negative axis of its link's comorph frame, or of
the base's, enters the spec negated: `-name`); the parent link's `length` is that parameter. When
the joint is a fixed one (a foot, a flange), whatever lies beyond it moves with the length: its
mass becomes a point mass at the link's end (its rotational inertia, the same about every point,
stays in the link's), and points, joints and meshes on it are placed from the link's end. On the
base, which has no end, they are placed at `name + c` along the parameter's axis instead.

Visual meshes (model/urdf_visuals.py) go into the spec's `visual` entries of the link they are
merged into, placed in its comorph frame.
"""

from __future__ import annotations

import os
import re
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

from comorph.errors import ComorphError, SpecError, SpecWarning
from comorph.model.robot import build_robot
from comorph.model.spatial import inertia_about_com, rotation_about_axis, rotation_rpy, rpy_rotation
from comorph.model.urdf_visuals import UrdfVisual, read_visuals
from comorph.spec import ParameterSpec, Spec, inertia_matrix, parse_spec, read_yaml

COMORPH_NAMESPACE = "urn:comorph"  # the exporter's <comorph:...> elements (gravity, linear actuators)
AXES = "xyz"
MIN_DRAWN_SIZE = 0.005  # m: boxes drawn for links that give no size (a point-like inertia)
INERTIA_ROUNDING = 1e-15  # kg m^2: |<inertia> entries| below this are rounding noise (a point mass written as -5e-20), read as 0


class UrdfError(ComorphError):
    """A URDF element comorph cannot use: names the element and the fix, on one line."""


# ---- the URDF as plain numbers ---------------------------------------------------------------


@dataclass
class UrdfLink:
    name: str
    mass: float = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))  # in the link frame
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))  # about the com, link axes
    visuals: list[UrdfVisual] = field(default_factory=list)  # its <visual> meshes


@dataclass
class UrdfJoint:
    name: str
    type: str
    parent: str
    child: str
    xyz: np.ndarray
    rotation: np.ndarray  # R_origin of <origin rpy>
    axis: np.ndarray
    lower: float  # rad (m for a prismatic joint); -inf / -pi when the URDF gives none
    upper: float
    velocity: float | None = None  # rad/s, from <limit velocity>; None when absent or 0 (no limit)
    effort: float | None = None  # N m, from <limit effort>; None when absent or 0 (no limit)
    mimic: tuple[str, float, float] | None = None  # (joint, multiplier, offset) of a moving joint's <mimic>


@dataclass
class UrdfRobot:
    name: str
    links: dict[str, UrdfLink]
    joints: list[UrdfJoint]
    gravity: np.ndarray | None  # from <comorph:gravity>, if the URDF was written by comorph
    transmission_joints: list[tuple[str, str, str]]  # (transmission, actuator, joint) of <transmission> elements
    linear_actuators: list[dict]  # <comorph:linear_actuator> elements as spec entries (URDF link frames)
    notes: list[str] = field(default_factory=list)  # one line each: what the reading changed or left out


def _numbers(element: ET.Element, attribute: str, count: int, default: list[float] | None, where: str) -> np.ndarray:
    text = element.get(attribute)
    if text is None:
        if default is None:
            raise UrdfError(f"{where}: <{element.tag}> has no '{attribute}' attribute; add it")
        return np.array(default, dtype=float)
    try:
        values = np.array([float(v) for v in text.split()], dtype=float)
    except ValueError:
        raise UrdfError(f"{where}: <{element.tag} {attribute}=\"{text}\"> is not {count} number(s); write {count} numbers separated by spaces") from None
    if values.shape != (count,) or not np.all(np.isfinite(values)):
        raise UrdfError(f"{where}: <{element.tag} {attribute}=\"{text}\"> is not {count} finite number(s); write {count} numbers separated by spaces")
    return values


def _origin(parent: ET.Element, where: str) -> tuple[np.ndarray, np.ndarray]:
    origin = parent.find("origin")
    if origin is None:
        return np.zeros(3), np.eye(3)
    xyz = _numbers(origin, "xyz", 3, [0.0, 0.0, 0.0], where)
    rpy = _numbers(origin, "rpy", 3, [0.0, 0.0, 0.0], where)
    return xyz, rpy_rotation(np.rad2deg(rpy))


def read_urdf(path: str | Path) -> UrdfRobot:
    """The links, joints and comorph extras of a URDF file; raises UrdfError on anything unusable."""
    path = Path(path)
    if not path.is_file():
        raise UrdfError(f"{path}: no such URDF file; give the path of a .urdf file")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as error:
        raise UrdfError(f"{path}: is not valid XML ({error}); fix the file") from None
    except OSError as error:
        raise UrdfError(f"{path}: cannot be read ({error.strerror}); check its permissions") from None
    if root.tag != "robot":
        raise UrdfError(f"{path}: the root element is <{root.tag}>, not <robot>; give a URDF file")
    links: dict[str, UrdfLink] = {}
    notes: list[str] = []
    for element in root.findall("link"):
        name = element.get("name")
        if not name:
            raise UrdfError(f"{path}: a <link> has no name; give every link a name")
        if name in links:
            raise UrdfError(f"link '{name}': is defined twice; give each link a unique name")
        links[name] = _read_link(element, name, path, notes)
    joints = [_read_joint(element, links, notes) for element in root.findall("joint")]
    names = [j.name for j in joints]
    for name in names:
        if names.count(name) > 1:
            raise UrdfError(f"joint '{name}': is defined twice; give each joint a unique name")
    gravity_element = root.find(f"{{{COMORPH_NAMESPACE}}}gravity")
    gravity = None if gravity_element is None else _numbers(gravity_element, "xyz", 3, None, "comorph:gravity")
    transmissions = []
    for element in root.findall("transmission"):
        joint = element.find("joint")
        actuator = element.find("actuator")
        if joint is not None and joint.get("name"):
            motor = actuator.get("name") if actuator is not None and actuator.get("name") else f"{joint.get('name')}_motor"
            transmissions.append((element.get("name") or motor, motor, joint.get("name")))
    linear = []
    for element in root.findall(f"{{{COMORPH_NAMESPACE}}}linear_actuator"):
        where = f"comorph:linear_actuator '{element.get('name')}'"
        entry = {"type": "linear", "name": element.get("name"), "body_length": float(_numbers(element, "body_length", 1, None, where)[0]), "stroke": float(_numbers(element, "stroke", 1, None, where)[0])}
        for tag in ("attach_from", "attach_to"):
            end = element.find(f"{{{COMORPH_NAMESPACE}}}{tag}")
            if end is None:
                raise UrdfError(f"{where}: has no <comorph:{tag}>; add it with link and xyz")
            entry[tag] = {"link": end.get("link"), "offset": [float(v) for v in _numbers(end, "xyz", 3, None, where)]}
        linear.append(entry)
    return UrdfRobot(root.get("name") or path.stem, links, joints, gravity, transmissions, linear, notes)


def _read_link(element: ET.Element, name: str, path: Path, notes: list[str]) -> UrdfLink:
    where = f"link '{name}'"
    visuals = read_visuals(element, name, path, notes)
    inertial = element.find("inertial")
    if inertial is None:
        return UrdfLink(name, visuals=visuals)
    xyz, R = _origin(inertial, where)
    mass_element, inertia_element = inertial.find("mass"), inertial.find("inertia")
    if mass_element is None or inertia_element is None:
        raise UrdfError(f"{where}: <inertial> needs <mass> and <inertia>; add both")
    mass = float(_numbers(mass_element, "value", 1, None, where)[0])
    if mass < 0:
        raise UrdfError(f"{where}: <mass value=\"{mass}\"> is negative; give the mass in kg")
    keys = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
    entries = [float(_numbers(inertia_element, key, 1, None, where)[0]) for key in keys]
    noise = [key for key, value in zip(keys, entries) if 0 < abs(value) < INERTIA_ROUNDING]
    if noise:
        notes.append(f"{where}: <inertia> {', '.join(noise)} below {INERTIA_ROUNDING:g} kg m^2 in size, read as 0")
        entries = [0.0 if abs(value) < INERTIA_ROUNDING else value for value in entries]
    tensor = inertia_matrix(entries)
    return UrdfLink(name, mass, xyz, R @ tensor @ R.T, visuals)  # URDF's inertia is in the inertial frame


MOVING_TYPES = ("revolute", "continuous", "prismatic")


def _read_joint(element: ET.Element, links: dict[str, UrdfLink], notes: list[str]) -> UrdfJoint:
    name = element.get("name") or "?"
    where = f"joint '{name}'"
    kind = element.get("type")
    if kind not in (*MOVING_TYPES, "fixed"):
        raise UrdfError(f"{where}: type '{kind}' is not supported (comorph models revolute, continuous and prismatic joints and merges fixed ones); make it revolute, continuous, prismatic or fixed")
    mimic = None
    mimic_element = element.find("mimic")
    if mimic_element is not None and kind != "fixed":  # a fixed joint's <mimic> cannot move it: ignored
        if not mimic_element.get("joint"):
            raise UrdfError(f"{where}: <mimic> names no joint; add joint=\"...\" (the joint it follows)")
        multiplier = float(_numbers(mimic_element, "multiplier", 1, [1.0], where)[0])
        offset = float(_numbers(mimic_element, "offset", 1, [0.0], where)[0])
        mimic = (mimic_element.get("joint"), multiplier, offset)
    ends = {}
    for tag in ("parent", "child"):
        end = element.find(tag)
        if end is None or not end.get("link"):
            raise UrdfError(f"{where}: has no <{tag} link=...>; add it")
        if end.get("link") not in links:
            raise UrdfError(f"{where}: <{tag} link=\"{end.get('link')}\"> names an unknown link; use one of the <link> names")
        ends[tag] = end.get("link")
    xyz, R = _origin(element, where)
    axis_element = element.find("axis")
    axis = np.array([1.0, 0.0, 0.0]) if axis_element is None else _numbers(axis_element, "xyz", 3, None, where)
    if kind != "fixed" and np.linalg.norm(axis) < 1e-12:
        raise UrdfError(f"{where}: <axis xyz> is the zero vector; give the joint's direction")
    lower, upper = (-np.pi, np.pi) if kind != "prismatic" else (-np.inf, np.inf)
    limit = element.find("limit")
    if kind in ("revolute", "prismatic"):
        if limit is None:
            raise UrdfError(f"{where}: a {kind} joint needs a <limit>; add <limit lower=... upper=... effort=... velocity=...>" + (" or make the joint continuous" if kind == "revolute" else ""))
        given_lower = float(_numbers(limit, "lower", 1, [0.0], where)[0])
        given_upper = float(_numbers(limit, "upper", 1, [0.0], where)[0])
        if given_lower == given_upper == 0.0:  # absent, or written as 0 and 0: a joint that cannot move, so the author meant none
            if kind == "revolute":  # a prismatic joint without a range is held at 0, with its own note (_Builder._held_positions)
                said = "gives neither lower nor upper" if limit.get("lower") is None and limit.get("upper") is None else "gives lower and upper as 0"
                notes.append(f"{where}: <limit> {said}; read as unlimited (-180 to 180 degrees) (give lower < upper in rad to bound it)")
        else:
            lower, upper = given_lower, given_upper
            if not lower < upper:
                quoted = " ".join(f'{a}="{limit.get(a)}"' for a in ("lower", "upper") if limit.get(a) is not None)
                raise UrdfError(f"{where}: <limit {quoted}> leaves the joint no range (lower must be below upper, each 0 when absent); fix the limits, or make the joint fixed" + (" or continuous" if kind == "revolute" else ""))
    velocity = effort = None
    if limit is not None and kind != "fixed":
        velocity, effort = (_rating(limit, attribute, where) for attribute in ("velocity", "effort"))
    return UrdfJoint(name, kind, ends["parent"], ends["child"], xyz, R, axis / max(np.linalg.norm(axis), 1e-300), lower, upper, velocity, effort, mimic)


def _rating(limit: ET.Element, attribute: str, where: str) -> float | None:
    """<limit velocity> (rad/s) or <limit effort> (N m): None when absent or 0, which URDF
    writers (comorph's exporter among them) use for "not rated"."""
    value = float(_numbers(limit, attribute, 1, [0.0], where)[0])
    if value < 0:
        unit = "rad/s" if attribute == "velocity" else "N m"
        raise UrdfError(f"{where}: <limit {attribute}=\"{value}\"> is negative; give the joint's rating in {unit} (0 for none)")
    return value if value > 0 else None


# ---- the overlay ----------------------------------------------------------------------------------


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class DesignEntry(_Strict):
    """A length parameter: |component `axis`| of the origin of `joint` (several joints tie it)."""

    joint: str | list[str]
    axis: Literal["x", "y", "z"]
    lower: float
    upper: float


class OverlayBase(_Strict):
    type: Literal["fixed", "floating"] = "fixed"
    pitch_limit_deg: float = 80.0
    optimize_trajectory: bool = False


class Overlay(_Strict):
    name: str | None = None
    gravity: tuple[float, float, float] | None = None
    base: Literal["fixed", "floating"] | OverlayBase = "fixed"
    design: dict[str, DesignEntry] = {}
    parameters: dict[str, ParameterSpec] = {}  # more parameters, e.g. for attachment points
    inertia_scaling: Literal["kept", "box"] | dict[str, Literal["kept", "box"]] = "kept"
    # Prismatic joints move, driven by a linear motor along them (default), or are held fixed: all
    # of them (`held`: at 0 clamped into their limits), or per joint ({name: position in m, or held, or actuated}).
    prismatic: Literal["actuated", "held"] | dict[str, float | Literal["actuated", "held"]] = "actuated"
    # A <mimic> joint: moving with its joint without a coordinate of its own (folded), held where it
    # is with its joint at 0 (or where that joint is held) (fixed), or moving on its own (free).
    mimic: Literal["folded", "fixed", "free"] = "folded"
    rotary: Literal["all", "none"] | list[str] | None = None
    actuators: list[dict] | None = None
    actuator_groups: dict[str, list[str]] = {}
    end_effectors: list[dict] = []
    payloads: list[dict] = []
    task: dict | None = None
    tasks: dict[str, dict] | None = None


def read_overlay(path: str | Path) -> Overlay:
    path = Path(path)
    if not path.is_file():
        raise SpecError(str(path), "no such overlay file", "give the path of the YAML overlay")
    data = read_yaml(path, str(path))  # bounded like a spec: UTF-8, size, nesting, aliases
    if not isinstance(data, dict):
        raise SpecError(str(path), "is not a mapping of fields", "write the overlay as YAML key: value pairs")
    try:
        return Overlay.model_validate(data)
    except ValidationError as error:
        first = error.errors()[0]
        loc = ".".join(str(p) for p in first["loc"] if not str(p).startswith(("literal[", "list[", "str", "OverlayBase", "dict[")))
        if first["type"] == "extra_forbidden":
            raise SpecError(f"overlay.{loc}", "is not a known field", "remove it or check its spelling (see comorph.model.urdf_import.Overlay)") from None
        if first["type"] == "missing":
            raise SpecError(f"overlay.{loc}", "is missing", "add this field") from None
        raise SpecError(f"overlay.{loc}", first["msg"].lower(), "fix its value") from None


# ---- from URDF and overlay to spec --------------------------------------------------------------


@dataclass
class _Host:
    """A link that stays a comorph link (or the base), with what fixed joints merged into it."""

    name: str
    parts: list[tuple[UrdfLink, np.ndarray, np.ndarray]] = field(default_factory=list)  # (link, R, p) in this host's URDF frame
    frame: np.ndarray = field(default_factory=lambda: np.eye(3))  # comorph frame in the URDF frame

    def add(self, link: UrdfLink, R: np.ndarray, p: np.ndarray) -> None:
        """Add a body whose URDF frame sits at (R, p) in this host's URDF frame."""
        self.parts.append((link, R, p))

    def mass_properties(self, names: set[str] | None = None) -> tuple[float, np.ndarray, np.ndarray]:
        """(mass, first moment, inertia about the URDF frame origin) of the parts named (default: all)."""
        mass, first_moment, inertia = 0.0, np.zeros(3), np.zeros((3, 3))
        for link, R, p in self.parts:
            if names is not None and link.name not in names:
                continue
            com = R @ link.com + p
            mass += link.mass
            first_moment = first_moment + link.mass * com
            inertia = inertia + R @ link.inertia @ R.T + link.mass * (com @ com * np.eye(3) - np.outer(com, com))
        return mass, first_moment, inertia

    @property
    def mass(self) -> float:
        return self.mass_properties()[0]

    @property
    def first_moment(self) -> np.ndarray:
        return self.mass_properties()[1]

    def com_and_inertia(self, names: set[str] | None = None) -> tuple[float, np.ndarray, np.ndarray]:
        """Mass, centre of mass and inertia about it, in the comorph frame, of the parts named."""
        mass, first_moment, inertia_origin = self.mass_properties(names)
        F = self.frame
        if mass <= 0:  # massless parts may still have rotational inertia, the same about every point
            return 0.0, np.zeros(3), F.T @ inertia_origin @ F
        com, inertia = inertia_about_com(mass, first_moment, inertia_origin)
        return mass, F.T @ com, F.T @ inertia @ F


def _axis_frame(axis: int, sign: float) -> np.ndarray:
    """A proper rotation whose first column is sign * e_axis; only that column is negated."""
    F = np.zeros((3, 3))
    b, c = (axis + 1) % 3, (axis + 2) % 3
    F[axis, 0] = sign
    if sign > 0:
        F[b, 1], F[c, 2] = 1.0, 1.0
    else:
        F[c, 1], F[b, 2] = 1.0, 1.0
    return F


def _turn(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by `angle` about the unit `axis` (numbers)."""
    return np.array(rotation_about_axis(axis, angle).full())


@dataclass(frozen=True)
class _Length:
    """A design parameter that is a link's length: the offset of joint `joint` along URDF axis
    `axis` of its parent (which is the host), with the URDF's `sign`."""

    parameter: str
    joint: str
    axis: int
    sign: float


class _Builder:
    def __init__(self, urdf: UrdfRobot, overlay: Overlay, overlay_dir: Path, out_dir: Path):
        self.urdf, self.overlay, self.overlay_dir, self.out_dir = urdf, overlay, overlay_dir, out_dir
        self.notes: list[str] = list(urdf.notes)
        self.held = self._held_positions()  # joint -> position (rad or m) it is held fixed at
        self.folded = self._folded_mimics()  # joint -> (master, multiplier, offset): moves with a joint that has a coordinate
        self.joints = [self._as_fixed(j, self.held[j.name]) if j.name in self.held else j for j in urdf.joints]
        children = {j.child for j in self.joints}
        roots = [name for name in urdf.links if name not in children]
        if len(roots) != 1:
            raise UrdfError(f"{'links ' + str(roots) if roots else 'the joints'}: a URDF tree has exactly one root link (found {len(roots)}); connect the links into one tree")
        for name in children:
            parents = [j.name for j in self.joints if j.child == name]
            if len(parents) > 1:
                raise UrdfError(f"link '{name}': is the child of joints {parents}; a tree gives each link one parent joint")
        self.root = roots[0]
        self.hosts: dict[str, _Host] = {self.root: _Host(self.root)}
        self.host_of: dict[str, tuple[str, np.ndarray, np.ndarray]] = {self.root: (self.root, np.eye(3), np.zeros(3))}
        self.fixed_path: dict[str, list[str]] = {self.root: []}  # link -> the fixed joints from its host down to it
        self.hosts[self.root].add(urdf.links[self.root], np.eye(3), np.zeros(3))
        self.moving: list[UrdfJoint] = []  # in tree order, parents first
        self.fixed: dict[str, UrdfJoint] = {}
        self.joint_in_host: dict[str, tuple[np.ndarray, np.ndarray]] = {}  # joint -> (xyz, R) in its parent host's URDF frame
        self._walk(self.root)
        stray = [name for name in urdf.links if name not in self.host_of]
        if stray:
            raise UrdfError(f"link '{stray[0]}': is not connected to the root link '{self.root}' (its joints form a loop); connect the links into one tree")
        if not self.moving:
            has = f"its {len(urdf.joints)} <joint> elements are all fixed or held fixed" if urdf.joints else "it has no <joint>"
            raise UrdfError(f"robot '{urdf.name}': {has}; comorph needs at least one moving joint (revolute, continuous or prismatic)")

    # -- joints held fixed: prismatic joints, and <mimic> joints unless the overlay frees them --

    def _prismatic_choice(self, joint: UrdfJoint) -> float | str:
        """'actuated', or the position (m) where the overlay holds this prismatic joint."""
        choice = self.overlay.prismatic if isinstance(self.overlay.prismatic, str) else self.overlay.prismatic.get(joint.name, "actuated")
        if choice == "held":
            return float(np.clip(0.0, joint.lower, joint.upper))
        return choice

    def _held_positions(self) -> dict[str, float]:
        joints = {j.name: j for j in self.urdf.joints}
        for name, value in ({} if isinstance(self.overlay.prismatic, str) else self.overlay.prismatic).items():
            joint = joints.get(name)
            if joint is None or joint.type != "prismatic":
                raise SpecError(f"overlay.prismatic.{name}", "names no prismatic joint of the URDF", f"use one of {[j.name for j in self.urdf.joints if j.type == 'prismatic']}")
            if not isinstance(value, str) and not joint.lower <= value <= joint.upper:
                raise SpecError(f"overlay.prismatic.{name}", f"{value} m is outside the joint's <limit> [{joint.lower:g}, {joint.upper:g}] m", "give a position within its limits")
        held: dict[str, float] = {}

        def position(joint: UrdfJoint, chain: tuple[str, ...]) -> float | None:
            """Where `joint` is held, or None when it moves."""
            if joint.name in held:
                return held[joint.name]
            if joint.name in chain:
                raise UrdfError(f"joint '{joint.name}': its <mimic> joints follow each other in a loop ({' -> '.join(chain)}); make one of them independent")
            where = f"joint '{joint.name}'"
            unit = "m" if joint.type == "prismatic" else "rad"
            choice = self._prismatic_choice(joint) if joint.type == "prismatic" else "actuated"
            if joint.type == "prismatic" and not np.isfinite(joint.upper - joint.lower) and choice == "actuated":
                value = 0.0  # a slide without a range: held where the URDF draws it
                note = f"{where}: prismatic with no <limit> range (lower and upper 0), held fixed at 0 m; give lower < upper in m to let it move"
            elif choice != "actuated":
                value = float(choice)
                note = f"{where}: prismatic, held fixed at {value:g} m (overlay.prismatic)"
            elif joint.mimic is not None and self.overlay.mimic == "folded":
                master_name = joint.mimic[0]
                if master_name not in joints:
                    raise UrdfError(f"{where}: <mimic joint=\"{master_name}\"> names an unknown joint; name one of the URDF's <joint> elements, or let it move on its own with mimic: free in the overlay")
                master = position(joints[master_name], (*chain, joint.name))
                if master is None and joints[master_name].type != "fixed":  # it moves with its master: folded (see _Builder._folded_mimics)
                    return None
                value = joint.mimic[1] * (0.0 if master is None else master) + joint.mimic[2]
                note = f"{where}: <mimic> of '{master_name}', which is {'fixed' if master is None else 'held fixed'}, so held fixed at {value:g} {unit}"
            elif joint.mimic is not None and self.overlay.mimic == "fixed":
                master_name, multiplier, offset = joint.mimic
                if master_name not in joints:
                    raise UrdfError(f"{where}: <mimic joint=\"{master_name}\"> names an unknown joint; name one of the URDF's <joint> elements, or let it move on its own with mimic: free in the overlay")
                master = position(joints[master_name], (*chain, joint.name))
                value = multiplier * (0.0 if master is None else master) + offset
                note = f"{where}: <mimic> of '{master_name}', held fixed at {value:g} {unit} (where it is with '{master_name}' at {0.0 if master is None else master:g}); overlay mimic: free lets it move on its own"
            else:
                if joint.mimic is not None:
                    self.notes.append(f"{where}: <mimic> of '{joint.mimic[0]}' dropped (overlay mimic: free): it moves on its own")
                return None
            held[joint.name] = value
            self.notes.append(note)
            return value

        for joint in self.urdf.joints:
            if joint.type != "fixed":
                position(joint, ())
        return held

    def _folded_mimics(self) -> dict[str, tuple[str, float, float]]:
        """The <mimic> joints that move with their joint (overlay mimic: folded), each on the first
        joint up its chain that is no mimic itself: q = m2 (m1 q0 + o1) + o2 composes."""
        if self.overlay.mimic != "folded":
            return {}
        joints = {j.name: j for j in self.urdf.joints}
        folded = {}
        for joint in self.urdf.joints:
            if joint.type == "fixed" or joint.mimic is None or joint.name in self.held:
                continue
            master, multiplier, offset = joint.mimic
            while joints[master].mimic is not None:  # a chain ends at an independent joint (loops were refused)
                upper, m, o = joints[master].mimic
                master, multiplier, offset = upper, multiplier * m, multiplier * o + offset
            if joints[master].type != joint.type and "prismatic" in (joints[master].type, joint.type):
                raise UrdfError(f"joint '{joint.name}': <mimic joint=\"{joint.mimic[0]}\"> couples a {joint.type} joint to a {joints[master].type} one; comorph folds a mimic only onto a joint of its kind: use mimic: fixed or free in the overlay")
            folded[joint.name] = (master, float(multiplier), float(offset))
            self.notes.append(f"joint '{joint.name}': <mimic> of '{joint.mimic[0]}', folded: it moves as {multiplier:g} * '{master}' + {offset:g}, its force carried by '{master}' (overlay mimic: folded)")
        return folded

    @staticmethod
    def _as_fixed(joint: UrdfJoint, value: float) -> UrdfJoint:
        """The joint as a fixed one at `value`, its motion composed into its origin."""
        if joint.type == "prismatic":
            return replace(joint, type="fixed", xyz=joint.xyz + joint.rotation @ (joint.axis * value), mimic=None)
        return replace(joint, type="fixed", rotation=joint.rotation @ _turn(joint.axis, value), mimic=None)

    def _walk(self, link: str) -> None:
        """Depth first in document order: merge fixed children, collect moving joints."""
        host, R_hl, p_hl = self.host_of[link]
        for joint in (j for j in self.joints if j.parent == link):
            xyz, R = R_hl @ joint.xyz + p_hl, R_hl @ joint.rotation
            self.joint_in_host[joint.name] = (xyz, R)
            if joint.type == "fixed":
                self.fixed[joint.name] = joint
                self.host_of[joint.child] = (host, R, xyz)
                self.fixed_path[joint.child] = [*self.fixed_path[link], joint.name]
                self.hosts[host].add(self.urdf.links[joint.child], R, xyz)
            else:
                self.host_of[joint.child] = (joint.child, np.eye(3), np.zeros(3))
                self.fixed_path[joint.child] = []
                self.hosts[joint.child] = _Host(joint.child)
                self.hosts[joint.child].add(self.urdf.links[joint.child], np.eye(3), np.zeros(3))
                self.moving.append(joint)
            self._walk(joint.child)

    # -- design parameters and link frames --

    def design(self) -> dict[str, _Length]:
        """joint -> its length parameter, checking ties and bounds."""
        by_joint: dict[str, _Length] = {}
        moving = {j.name: j for j in self.moving}
        self.parameters: dict[str, dict] = {}
        self.tip: dict[str, _Length] = {}  # host -> the fixed joint on it whose offset is its length
        for name, entry in self.overlay.design.items():
            where = f"overlay.design.{name}"
            joints = [entry.joint] if isinstance(entry.joint, str) else entry.joint
            if not joints:
                raise SpecError(f"{where}.joint", "names no joint", "give a joint name or a list of them")
            axis = AXES.index(entry.axis)
            values = []
            for joint_name in joints:
                joint = moving.get(joint_name) or self.fixed.get(joint_name)
                if joint is None:
                    raise SpecError(f"{where}.joint", f"unknown joint '{joint_name}'", f"use one of {list(moving) + list(self.fixed)}")
                if joint_name in by_joint:
                    raise SpecError(f"{where}.joint", f"joint '{joint_name}' already carries parameter '{by_joint[joint_name].parameter}'", "give each joint offset one parameter")
                host = self.host_of[joint.parent][0]
                if host != joint.parent:
                    raise SpecError(f"{where}.joint", f"joint '{joint_name}' hangs off link '{joint.parent}', which a fixed joint merges into '{host}'", f"parameterise a joint on '{host}' itself (the fixed joint that carries '{joint.parent}')")
                value = joint.xyz[axis]
                if abs(value) < 1e-9:
                    raise SpecError(f"{where}.axis", f"joint '{joint_name}' has no {entry.axis} offset in the URDF (a length parameter scales a non-zero offset)", "pick the axis along the link")
                values.append(float(abs(value)))
                by_joint[joint_name] = _Length(name, joint_name, axis, float(np.sign(value)))
                if joint.type == "fixed":
                    if host in self.tip:
                        raise SpecError(f"{where}.joint", f"link '{host}' already takes its length from fixed joint '{self.tip[host].joint}' (parameter '{self.tip[host].parameter}')", "parameterise one fixed joint per link")
                    self.tip[host] = by_joint[joint_name]
            if max(values) - min(values) > 1e-9:
                raise SpecError(f"{where}.joint", f"ties offsets of different lengths {[round(v, 9) for v in values]}", "tie only joints whose offsets are equal in the URDF")
            value = values[0]
            if not 0 < entry.lower <= value <= entry.upper:
                raise SpecError(where, f"the URDF's length {value:.6g} m is outside [{entry.lower}, {entry.upper}] (or lower is not positive)", "give positive bounds around the URDF's value")
            self.parameters[name] = {"value": float(value), "lower": float(entry.lower), "upper": float(entry.upper)}
        for name, extra in self.overlay.parameters.items():
            if name in self.parameters:
                raise SpecError(f"overlay.parameters.{name}", "is also a design entry", "give each parameter one name")
            self.parameters[name] = extra.model_dump()
        return by_joint

    def choose_frames(self, by_joint: dict[str, _Length]) -> dict[str, str | float]:
        """Each moving link's comorph frame (see the module docstring) and its length."""
        lengths: dict[str, str | float] = {}
        for joint in self.moving:
            link = joint.child
            children = [j for j in self.moving if self.host_of[j.parent][0] == link]
            lengths_here = [self.tip[link]] if link in self.tip else [by_joint[j.name] for j in children if j.name in by_joint]
            if lengths_here:
                first = lengths_here[0]
                self.hosts[link].frame = _axis_frame(first.axis, first.sign)
                lengths[link] = first.parameter
                continue
            direction = None
            for child in children:
                if np.linalg.norm(self.joint_in_host[child.name][0]) > 1e-9:
                    direction = self.joint_in_host[child.name][0]
                    break
            host = self.hosts[link]
            if direction is None and host.mass > 0 and np.linalg.norm(host.first_moment) > 1e-9 * host.mass:
                direction = 2 * host.first_moment / host.mass  # a leaf: along its centre of mass, drawn to twice it
            if direction is None:
                lengths[link] = MIN_DRAWN_SIZE
                continue
            axis = int(np.argmax(np.abs(direction)))
            host.frame = _axis_frame(axis, float(np.sign(direction[axis])))
            lengths[link] = float(max(abs(direction[axis]), MIN_DRAWN_SIZE))
        return lengths

    # -- what follows a fixed joint's length parameter --

    def beyond_tip(self, link: str) -> bool:
        """Whether URDF link `link` lies beyond the fixed joint whose offset is its host's length
        (so it moves with that length: it sits at the host's 'end')."""
        host = self.host_of[link][0]
        return host in self.tip and self.tip[host].joint in self.fixed_path[link]

    def tip_links(self, host: str) -> set[str]:
        return {link for link, (h, _, _) in self.host_of.items() if h == host and self.beyond_tip(link)}

    def placed(self, link: str, local: np.ndarray) -> tuple[str, list]:
        """(anchor, offset) of a point at `local` in its host's comorph frame: from the host's end
        when `link` lies beyond its length's fixed joint, else from its start. The base has no end:
        a point beyond the fixed joint that a base parameter places (a sensor mount) takes that
        parameter, with the offset's sign, plus its distance from the joint, in the one coordinate."""
        host = self.host_of[link][0]
        if not self.beyond_tip(link):
            return "start", _floats(local)
        length = self.tip[host]
        value = self.parameters[length.parameter]["value"]
        if host != self.root:
            return "end", _floats(local - np.array([value, 0.0, 0.0]))
        offset: list = _floats(local)
        offset[length.axis] = _offset_text(length.sign, length.parameter, float(local[length.axis] - length.sign * value))
        return "start", offset

    # -- points given in URDF link frames --

    def point(self, entry: dict, where: str) -> dict:
        """An overlay point {link, offset} in a URDF link frame as a spec point in comorph's frame."""
        entry = dict(entry)
        if "anchor" in entry:
            raise SpecError(f"{where}.anchor", "is not used in an overlay", "give offset from the URDF link's frame origin")
        if "link" not in entry:
            raise SpecError(f"{where}.link", "is missing", "name the URDF link the point is on")
        link = entry["link"]
        if link not in self.host_of:
            raise SpecError(f"{where}.link", f"unknown link '{link}'", f"use one of {list(self.host_of)}")
        offset = list(entry.get("offset", [0.0, 0.0, 0.0]))
        if len(offset) != 3:
            raise SpecError(f"{where}.offset", f"has {len(offset)} entries", "give x, y, z")
        host, R_hl, p_hl = self.host_of[link]
        F = self.hosts[host].frame
        named = [v for v in offset if isinstance(v, str)]
        if not named:
            anchor, converted = self.placed(link, F.T @ (R_hl @ np.array(offset, dtype=float) + p_hl))
        else:
            if link != host:
                raise SpecError(f"{where}.offset", f"names parameter '{named[0]}' on link '{link}', which a fixed joint merges into '{host}'", f"put the point on '{host}' (offsets in its URDF frame), or make the fixed joint's offset a design: entry")
            anchor, converted = "start", [None, None, None]
            for k in range(3):  # F is a signed permutation: comorph axis k is +-URDF axis i
                i = int(np.argmax(np.abs(F[:, k])))
                value, sign = offset[i], F[i, k]
                converted[k] = (value if sign > 0 else _negated(value)) if isinstance(value, str) else float(sign * value)  # along -x of the comorph frame: the parameter negated
        entry["link"] = self.base_name if host == self.root else host
        entry["anchor"] = anchor
        entry["offset"] = converted
        return entry

    @property
    def base_name(self) -> str:
        return self.root

    # -- the spec --

    def spec_data(self) -> dict:
        by_joint = self.design()
        lengths = self.choose_frames(by_joint)
        overlay = self.overlay
        scaling = overlay.inertia_scaling
        links = []
        for joint in self.moving:
            links.append(self._link_entry(joint, by_joint, lengths, scaling))
        data: dict = {"name": overlay.name or self.urdf.name}
        gravity = overlay.gravity if overlay.gravity is not None else (self.urdf.gravity if self.urdf.gravity is not None else (0.0, 0.0, -9.81))
        data["gravity"] = [float(v) for v in gravity]
        data["base"] = self._base_entry()
        data["parameters"] = self.parameters
        data["links"] = links
        data["payloads"] = [self.point(p, f"overlay.payloads[{k}]") for k, p in enumerate(overlay.payloads)] + self._tip_payloads()
        data["end_effectors"] = [self.point(e, f"overlay.end_effectors[{k}]") for k, e in enumerate(overlay.end_effectors)]
        data["actuators"] = self._actuators()
        if overlay.actuator_groups:
            data["actuator_groups"] = overlay.actuator_groups
        if overlay.task is None and overlay.tasks is None:
            raise SpecError("overlay.task", "is missing", "give the task as in a spec (or tasks: for several)")
        if overlay.task is not None:
            data["task"] = self._task(overlay.task)
        if overlay.tasks is not None:
            data["tasks"] = {name: self._task(task) for name, task in overlay.tasks.items()}
        return data

    def _tip_payloads(self) -> list[dict]:
        """The mass beyond each length-carrying fixed joint, as a point mass at the link's end (so it
        moves with the length; its rotational inertia stays in the link's, where it does not depend
        on where the mass sits)."""
        payloads = []
        for host, length in self.tip.items():
            mass, com, _ = self.hosts[host].com_and_inertia(self.tip_links(host))
            if mass > 0:
                child = self.fixed[length.joint].child
                anchor, offset = self.placed(child, com)
                payloads.append({"name": f"{child}_mass", "link": self.base_name if host == self.root else host, "anchor": anchor, "offset": offset, "mass": float(mass)})
        return payloads

    def _own_body(self, host: str) -> tuple[float, np.ndarray, np.ndarray]:
        """Mass, com and inertia (comorph frame) of everything merged into a host, except the mass
        beyond its length's fixed joint, which is a payload (see _tip_payloads): only that mass's
        rotational inertia, the same about every point, stays here."""
        if host not in self.tip:
            return self.hosts[host].com_and_inertia()
        beyond = self.tip_links(host)
        mass, com, inertia = self.hosts[host].com_and_inertia({link.name for link, _, _ in self.hosts[host].parts} - beyond)
        return mass, com, inertia + self.hosts[host].com_and_inertia(beyond)[2]

    def _body(self, host: str) -> tuple[float, np.ndarray, np.ndarray]:
        """Mass, com and inertia (comorph frame) of a moving host's body (_own_body), checked."""
        mass, com, inertia = self._own_body(host)
        merged = [link.name for link, _, _ in self.hosts[host].parts if link.name != host]
        where = f"link '{host}'" + (f" (with {', '.join(repr(m) for m in merged[:4])}{' and more' if len(merged) > 4 else ''} fixed to it)" if merged else "")
        inertia = np.where(np.abs(inertia) < INERTIA_ROUNDING, 0.0, inertia)  # the rounding of merging point masses
        if mass <= 0:
            reason = f"has all of its mass beyond fixed joint '{self.tip[host].joint}', whose offset is its length" if host in self.tip and self.hosts[host].mass > 0 else "has no mass (no <inertial>, nor on the links fixed to it)"
            raise UrdfError(f"{where}: {reason}; every moving link needs a mass: add an <inertial>" + ("" if host not in self.tip else " or parameterise another joint"))
        if not _rigid(inertia):
            culprits = [link for link, _, _ in self.hosts[host].parts if not _rigid(link.inertia)]
            moments = np.linalg.eigvalsh(culprits[0].inertia if culprits else inertia).round(12).tolist()
            named = f"link '{culprits[0].name}'" + (f" (merged into '{host}')" if culprits[0].name != host else "") if culprits else where
            raise UrdfError(f"{named}: its <inertia> is not a rigid body's (principal moments {moments}: each must be at least 0 and at most the sum of the other two); fix the <inertia> in the URDF")
        return mass, com, inertia

    def _link_entry(self, joint: UrdfJoint, by_joint: dict[str, _Length], lengths, scaling) -> dict:
        link = joint.child
        host = self.hosts[link]
        mass, com, inertia = self._body(link)
        parent_host = self.host_of[joint.parent][0]
        F_parent, F = self.hosts[parent_host].frame, host.frame
        xyz, R = self.joint_in_host[joint.name]
        anchor, offset = self.placed(joint.parent, F_parent.T @ xyz)
        offset: list = list(offset)
        if joint.name in by_joint:
            length = by_joint[joint.name]
            k = int(np.argmax(np.abs(F_parent[length.axis, :])))  # the comorph axis along URDF axis `axis`
            # Along -x, -y or -z of the parent's frame (the base's is the world's; a link's frame another
            # parameter of it may set): the parameter enters negated.
            offset[k] = length.parameter if F_parent[length.axis, k] * length.sign > 0 else _negated(length.parameter)
        rotation = F_parent.T @ R @ F
        mode = scaling if isinstance(scaling, str) else scaling.get(link, "kept")
        size = _drawn_size(mass, inertia)
        entry = {
            "name": link,
            "parent": self.base_name if parent_host == self.root else parent_host,
            "joint": {
                "name": joint.name,
                "axis": _floats(F.T @ joint.axis),
                "anchor": anchor,
                "offset": offset,
                "rpy_deg": _floats(np.rad2deg(rotation_rpy(rotation))),
                **_joint_limits(joint),
                **({} if joint.name not in self.folded else {"mimic": dict(zip(("joint", "multiplier", "offset"), self.folded[joint.name]))}),
            },
            "length": lengths[link],
            "width": size[1],
            "height": size[2],
            "mass": float(mass),
            "com": _floats(com),
            "inertia": _inertia_entries(inertia),
        }
        if mode == "box" and isinstance(lengths[link], str):
            entry["inertia_scaling"] = "box"
            entry["inertia_length"] = self.parameters[lengths[link]]["value"]  # the URDF's length
        visuals = self._visuals(link)
        if visuals:
            entry["visual"] = visuals
        return entry

    def _visuals(self, host: str) -> list[dict]:
        """The meshes of a host and of the links merged into it, placed in its comorph frame."""
        F = self.hosts[host].frame
        visuals = []
        for link, R, p in self.hosts[host].parts:
            for visual in link.visuals:
                local = F.T @ (R @ visual.position + p)
                anchor, offset = self.placed(link.name, local)
                if any(isinstance(v, str) for v in offset):  # a mesh's offset is numbers: beyond a base parameter it stays where the URDF puts it
                    anchor, offset = "start", _floats(local)
                    self.notes.append(f"link '{link.name}': its mesh is drawn where the URDF puts it, not moved with design parameter '{self.tip[host].parameter}' (meshes on the base take fixed offsets)")
                rotation = F.T @ R @ visual.rotation
                visuals.append({"mesh": str(visual.mesh), "scale": _floats(visual.scale), "anchor": anchor, "offset": offset, "rpy_deg": _floats(np.rad2deg(rotation_rpy(rotation)))})
        return visuals

    def _base_entry(self) -> dict:
        base = self.overlay.base if isinstance(self.overlay.base, OverlayBase) else OverlayBase(type=self.overlay.base)
        entry: dict = {"name": self.base_name, "type": base.type}
        visuals = self._visuals(self.root)
        if visuals:
            entry["visual"] = visuals
        if base.type == "fixed":
            return entry
        host = self.hosts[self.root]
        if host.mass <= 0:
            raise UrdfError(f"link '{self.root}': a floating base needs the root link's mass; add an <inertial> to it")
        mass, com, inertia = self._own_body(self.root)
        if mass <= 0:
            raise UrdfError(f"link '{self.root}': has all of its mass beyond fixed joint '{self.tip[self.root].joint}', whose offset is a design parameter; a floating base needs a mass of its own: parameterise another joint")
        size = _drawn_size(mass, inertia)
        entry.update(
            length=size[0], width=size[1], height=size[2], mass=float(mass), com=_floats(com), inertia=_inertia_entries(inertia),
            pitch_limit_deg=base.pitch_limit_deg, optimize_trajectory=base.optimize_trajectory,
        )
        return entry

    def _actuators(self) -> list[dict]:
        overlay, urdf = self.overlay, self.urdf
        joints = [j.name for j in self.moving if j.name not in self.folded]  # a folded mimic is driven through its master
        transmissions: list[tuple[str, str]] = []
        motors = [motor for _, motor, joint in urdf.transmission_joints if joint in joints]
        for name, motor, joint in urdf.transmission_joints:
            if joint not in joints:
                why = "is held fixed" if joint in self.held else "is fixed" if joint in self.fixed else f"moves with '{self.folded[joint][0]}' (a folded mimic)" if joint in self.folded else "is not a joint of the URDF"
                self.notes.append(f"transmission '{name}': joint '{joint}' {why}; transmission ignored")
            elif motors.count(motor) > 1:  # one motor through a coupling comorph does not model: a servo per joint
                transmissions.append((f"{joint}_motor", joint))
                self.notes.append(f"transmission '{name}': actuator '{motor}' drives {motors.count(motor)} joints; '{joint}' gets its own servo '{joint}_motor'")
            else:
                transmissions.append((motor, joint))
        from_urdf = bool(transmissions or urdf.linear_actuators)
        if overlay.rotary is None:
            rotary = transmissions if from_urdf else [(f"{j}_motor", j) for j in joints]
        elif overlay.rotary == "all":
            rotary = [(f"{j}_motor", j) for j in joints]
        elif overlay.rotary == "none":
            rotary = []
        else:
            rotary = [(f"{j}_motor", j) for j in overlay.rotary]
        moving = {j.name: j for j in self.moving}
        actuators = []
        for k, (name, joint) in enumerate(rotary):
            if joint not in joints:
                raise SpecError(f"overlay.rotary[{k}]", f"unknown joint '{joint}'", f"use moving joints of the URDF: {joints}")
            actuators.append(_joint_motor(name, moving[joint]))
        listed = overlay.actuators if overlay.actuators is not None else urdf.linear_actuators
        source = "overlay.actuators" if overlay.actuators is not None else "comorph:linear_actuator"
        for k, act in enumerate(listed):
            where = f"{source}[{k}]"
            act = dict(act)
            kind = act.get("type")
            if kind in ("rotary", "prismatic"):
                if act.get("joint") not in joints:
                    raise SpecError(f"{where}.joint", f"unknown joint '{act.get('joint')}'", f"use moving joints of the URDF: {joints}")
                motor = _joint_motor(act["name"], moving[act["joint"]])
                if motor["type"] == kind:  # the URDF's effort as its rating (a wrong kind is the spec check's one line)
                    act = {**motor, **act}  # the overlay's own torque_limit or max_force wins
            elif kind == "linear":
                for end in ("attach_from", "attach_to"):
                    if end not in act:
                        raise SpecError(f"{where}.{end}", "is missing", "give {link, offset} in the URDF link's frame")
                    act[end] = self.point(act[end], f"{where}.{end}")
            else:
                raise SpecError(f"{where}.type", f"'{kind}' is not one of ['rotary', 'prismatic', 'linear']", "an overlay takes rotary, prismatic and linear actuators")
            actuators.append(act)
        return actuators

    def _task(self, task: dict) -> dict:
        """The overlay's task, with a plan file's path made relative to the written spec."""
        task = dict(task)
        if isinstance(task.get("plan_file"), str):
            task["plan_file"] = os.path.relpath((self.overlay_dir / task["plan_file"]).resolve(), self.out_dir.resolve())
        if isinstance(task.get("spec"), str):
            task["spec"] = os.path.relpath((self.overlay_dir / task["spec"]).resolve(), self.out_dir.resolve())
        return task


def _joint_limits(joint: UrdfJoint) -> dict:
    """The spec's type and limits of a moving joint: a prismatic one's in m and m/s, a revolute or
    continuous one's in degrees (URDF: rad, rad/s)."""
    if joint.type == "prismatic":
        return {"type": "prismatic", "lower": float(joint.lower), "upper": float(joint.upper), **({} if joint.velocity is None else {"velocity_limit": float(joint.velocity)})}
    return {
        "lower_deg": round(float(np.rad2deg(joint.lower)), 10),
        "upper_deg": round(float(np.rad2deg(joint.upper)), 10),
        **({} if joint.velocity is None else {"velocity_limit_deg_s": float(np.rad2deg(joint.velocity))}),
    }


def _joint_motor(name: str, joint: UrdfJoint) -> dict:
    """The actuator on a moving joint: a servo (its <limit effort> the torque_limit, N m), or on a
    prismatic joint a linear motor along it (its effort the max_force, N)."""
    if joint.type == "prismatic":
        return {"type": "prismatic", "name": name, "joint": joint.name, **({} if joint.effort is None else {"max_force": float(joint.effort)})}
    return {"type": "rotary", "name": name, "joint": joint.name, **_torque_limit(joint.effort)}


def _rigid(tensor: np.ndarray) -> bool:
    """Whether an inertia tensor (about the com) is a rigid body's: principal moments at least 0,
    each at most the sum of the other two (the spec's test, with its tolerances)."""
    moments = np.linalg.eigvalsh(tensor)
    scale = max(abs(moments).max(), 1e-300)
    return not (moments[0] < -1e-12 * scale or moments[0] + moments[1] < moments[2] * (1 - 1e-9))


def _torque_limit(effort: float | None) -> dict:
    """A rotary actuator's torque_limit from its joint's URDF <limit effort> (none if not rated)."""
    return {} if effort is None else {"torque_limit": float(effort)}


def _negated(name: str) -> str:
    """A spec offset naming a parameter with the opposite sign (spec.parameter_reference)."""
    return name[1:] if name.startswith("-") else f"-{name}"


def _offset_text(sign: float, name: str, constant: float) -> str:
    """sign * name + constant as a spec offset: `name`, `-name`, `name + 0.02`, `-name - 0.01`."""
    text = name if sign > 0 else f"-{name}"
    if constant == 0:
        return text
    return f"{text} {'+' if constant > 0 else '-'} {abs(constant)!r}"


def _floats(values) -> list[float]:
    return [float(v) + 0.0 for v in values]  # + 0.0 writes -0.0 as 0.0


def _inertia_entries(tensor: np.ndarray) -> list[float]:
    """[ixx, iyy, izz, ixy, ixz, iyz], the spec's order."""
    return _floats([tensor[0, 0], tensor[1, 1], tensor[2, 2], tensor[0, 1], tensor[0, 2], tensor[1, 2]])


def _drawn_size(mass: float, inertia: np.ndarray) -> list[float]:
    """Length, width and height of the uniform box with this mass and inertia (for drawing)."""
    ixx, iyy, izz = np.diag(inertia)
    squares = 6.0 / mass * np.array([iyy + izz - ixx, ixx + izz - iyy, ixx + iyy - izz])
    return [float(max(np.sqrt(max(s, 0.0)), MIN_DRAWN_SIZE)) for s in squares]


@dataclass
class Imported:
    """An imported spec: as plain data (what is written), parsed, and the notes of the import
    (one line each: what was held fixed, ignored or read in a particular way)."""

    data: dict
    spec: Spec
    notes: list[str]
    held: dict[str, float]  # joint -> the position (rad or m) it is held fixed at


def import_urdf(urdf_path: str | Path, overlay_path: str | Path, out_path: str | Path | None = None) -> dict:
    """The spec (plain data, validated) of a URDF with its overlay; paths in it are relative to
    `out_path`'s directory (default: the overlay's)."""
    return imported(urdf_path, overlay_path, out_path).data


def imported(urdf_path, overlay_path, out_path=None) -> Imported:
    """The spec of a URDF with its overlay, checked as `comorph optimize` checks it (parsed, and
    its robot built), with the import's notes."""
    urdf = read_urdf(urdf_path)
    overlay = read_overlay(overlay_path)
    overlay_dir = Path(overlay_path).resolve().parent
    out_dir = Path(out_path).resolve().parent if out_path is not None else overlay_dir
    builder = _Builder(urdf, overlay, overlay_dir, out_dir)
    data = builder.spec_data()
    try:
        with warnings.catch_warnings(record=True) as caught:  # the spec's magnitude warnings become notes
            warnings.simplefilter("always", SpecWarning)
            spec = parse_spec(data, source="imported spec", directory=out_dir)  # the same checks as any spec
    except SpecError as error:
        raise SpecError(*_in_urdf_terms(error.field, str(error)[len(error.field) + 2 :], data)) from None
    for warning in caught:
        if issubclass(warning.category, SpecWarning):
            field, _, text = str(warning.message).partition(" ")
            named, rest = _in_urdf_terms(field, text, data)
            builder.notes.append(f"{named}: {rest}" if named != field else str(warning.message))
        else:
            warnings.warn_explicit(warning.message, warning.category, warning.filename, warning.lineno)
    try:
        build_robot(spec)  # what optimize checks next (every parameter used)
    except SpecError as error:
        if error.field.startswith("parameters.") and error.field[len("parameters."):] in overlay.parameters:
            raise SpecError(f"overlay.{error.field}", "is declared but not used by any actuator, payload or end effector", "use it in a point's offset, or make a joint's offset a parameter under design: (fixed joints too)") from None
        raise
    return Imported(data, spec, builder.notes, builder.held)


def _in_urdf_terms(field: str, text: str, data: dict) -> tuple[str, str]:
    """(field, text) of a spec check's message on a written link or actuator, the field named by
    its URDF link or actuator (the spec's `links[7]` means nothing to someone who wrote no spec)."""
    match = re.match(r"(links|actuators)\[(\d+)\]\.?(\S*)", field)
    if match is None:
        return field, text
    kind, index, rest = match.group(1), int(match.group(2)), match.group(3)
    named = f"{'link' if kind == 'links' else 'actuator'} '{data[kind][index]['name']}'" + (f" ({rest} in the written spec)" if rest else "")
    return named, text


def write_imported_spec(urdf_path: str | Path, overlay_path: str | Path, out_path: str | Path) -> Imported:
    """Import and write the spec YAML; returns the import."""
    out_path = Path(out_path)
    result = imported(urdf_path, overlay_path, out_path)
    header = f"# Written by comorph import-urdf from {Path(urdf_path).name} and {Path(overlay_path).name}.\n# Link frames are the URDF's, turned so x runs along each link; see comorph.model.urdf_import.\n"
    try:
        out_path.parent.mkdir(parents=True, exist_ok=True)
        out_path.write_text(header + yaml.safe_dump(result.data, sort_keys=False))
    except OSError as error:  # only the writing: reading the inputs reports its own errors
        raise ComorphError(f"--out: cannot write {out_path} ({error.strerror}); give a writable path") from None
    return result
