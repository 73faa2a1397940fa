"""The YAML spec of a robot and its task, validated with pydantic.

A scalar field of the robot may be a number or the name of a design parameter; using the
same name in several places ties them (one shared parameter). All values are SI (m, kg, s);
angles are in degrees only where the field name says so (`lower_deg`).
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Annotated, Literal, Union

import yaml
from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError

from comorph.errors import SpecError, SpecWarning

Scalar = Union[float, str]
Vector3 = tuple[float, float, float]
ScalarVector3 = tuple[Scalar, Scalar, Scalar]

# Magnitudes above these are legal but almost always a unit mistake (cm or mm for m).
PLAUSIBLE_LENGTH_M = 3.0
PLAUSIBLE_DENSITY = 25000.0  # kg/m^3, denser than any metal used in robots
PLAUSIBLE_MASS_KG = 1000.0


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class ParameterSpec(_Strict):
    value: float
    lower: float
    upper: float


class PointSpec(_Strict):
    """A point fixed on a link: `offset` from the link's start (its joint) or its end."""

    link: str
    anchor: Literal["start", "end"] = "start"
    offset: ScalarVector3 = (0.0, 0.0, 0.0)


class JointSpec(_Strict):
    name: str
    type: Literal["revolute"] = "revolute"
    axis: Vector3
    anchor: Literal["start", "end"] = "end"  # where on the parent link the joint sits
    offset: ScalarVector3 = (0.0, 0.0, 0.0)
    lower_deg: float = -180.0
    upper_deg: float = 180.0


class LinkSpec(_Strict):
    """A box-shaped link along its local x axis, from its joint (x = 0) to x = length."""

    name: str
    parent: str
    joint: JointSpec
    length: Scalar
    width: float  # along local y
    height: float  # along local z
    density: float


class BaseSpec(_Strict):
    """The root of the tree: fixed to the world, or a free-floating body (a box centred on its frame).

    A floating base adds six unactuated coordinates in front of the joints: position x, y, z
    (m) and yaw, pitch, roll (rad, Z-Y-X), so velocities stay plain differences of q."""

    name: str = "base"
    type: Literal["fixed", "floating"] = "fixed"
    length: float | None = None  # floating: box size along x, y, z (m)
    width: float | None = None
    height: float | None = None
    mass: float | None = None  # floating: kg (the box's inertia follows from its size)
    pitch_limit_deg: float = 80.0  # floating: keeps the Z-Y-X angles away from their singularity
    optimize_trajectory: bool = False  # floating: let the base move off its planned trajectory


class PayloadSpec(_Strict):
    """A point mass rigidly held on a link (for example an object in the gripper)."""

    name: str
    link: str
    anchor: Literal["start", "end"] = "end"
    offset: ScalarVector3 = (0.0, 0.0, 0.0)
    mass: float


class EndEffectorSpec(_Strict):
    name: str
    link: str
    anchor: Literal["start", "end"] = "end"
    offset: ScalarVector3 = (0.0, 0.0, 0.0)


class RotaryActuatorSpec(_Strict):
    type: Literal["rotary"]
    name: str
    joint: str


class LinearActuatorSpec(_Strict):
    """A massless linear actuator between two attachment points; length in [body, body + stroke]."""

    type: Literal["linear"]
    name: str
    body_length: float
    stroke: float
    attach_from: PointSpec
    attach_to: PointSpec


class FourBarActuatorSpec(_Strict):
    """A servo driving `joint` through a planar four-bar linkage (paper section 4.2.2, Figure 4).

    The servo sits on the joint's parent link and turns a crank; a coupler joins the crank's tip
    to a passive joint (the rocker point) on the joint's child link. The bars are massless, so
    the linkage acts as a pure torque source: joint torque = h(q) * servo torque, h = dq_servo/dq.
    The servo angle is measured about the joint axis from the parent link's x axis (or y, when x
    is the axis); `branch` picks which of the two assembly configurations the linkage is in.
    """

    type: Literal["fourbar"]
    name: str
    joint: str
    servo: PointSpec  # servo axis position, on the parent link of `joint`
    rocker: PointSpec  # passive joint, on the child link of `joint`
    crank_length: Scalar
    coupler_length: Scalar
    branch: Literal[1, -1] = 1
    servo_lower_deg: float = -180.0
    servo_upper_deg: float = 180.0
    toggle_margin_deg: float = 10.0  # keep crank and coupler this far from collinear (toggle)


ActuatorSpec = Annotated[Union[RotaryActuatorSpec, LinearActuatorSpec, FourBarActuatorSpec], Field(discriminator="type")]


class PlanScaleSpec(_Strict):
    """Bounds of the plan scale kappa = (kx, ky, kz), which multiplies every planned position."""

    lower: Vector3 = (1.0, 1.0, 1.0)
    upper: Vector3 = (1.0, 1.0, 1.0)


class GaitSpec(_Strict):
    """A periodic gait made by comorph.plan.gaits: base and foot trajectories and the contact schedule."""

    type: Literal["walk", "trot"]
    step_length: float  # m, base travel per cycle
    swing_height: float  # m
    base_height: float  # m, height of the base frame
    # Where each foot stands under the base frame: either explicitly, end effector -> (x, y),
    # or from the body: `feet` names [front-left, front-right, hind-left, hind-right] and the
    # footholds are (+-body_length / 2, +-stance_width / 2).
    footholds: dict[str, tuple[float, float]] = {}
    feet: list[str] | None = None
    body_length: float | None = None
    stance_width: float | None = None
    order: list[str] | None = None  # walk: swing order of the feet (default: the footholds' order)
    sway: float = 0.0  # m, sideways body sway toward the support side (walk)


class TaskSpec(_Strict):
    frames: int = Field(ge=3)
    duration: float
    targets: dict[str, list[Vector3]] = {}  # end-effector name -> one world position per frame
    initial_pose_deg: list[float] | None = None  # IK seed at the first frame, one angle per joint
    base_position: list[Vector3] | None = None  # floating base: planned position per frame (m)
    base_rpy_deg: list[Vector3] | None = None  # floating base: planned roll, pitch, yaw per frame
    contacts: dict[str, list[int]] = {}  # end effector -> 1 (stance) or 0 (swing) per frame
    friction_coefficient: float = 0.8
    cyclic: bool = False  # first and last frames coincide in joint space; differences wrap around
    plan_scale: PlanScaleSpec | None = None
    gait: GaitSpec | None = None  # generate targets, base trajectory and contacts
    plan_file: str | None = None  # read them from a CSV or YAML file (path relative to the spec)


class Spec(_Strict):
    name: str
    gravity: Vector3 = (0.0, 0.0, -9.81)
    base: BaseSpec = BaseSpec()
    parameters: dict[str, ParameterSpec] = {}
    links: list[LinkSpec]
    payloads: list[PayloadSpec] = []
    end_effectors: list[EndEffectorSpec] = []
    actuators: list[ActuatorSpec]
    actuator_groups: dict[str, list[str]] = {}  # report the peak of each group (e.g. front vs rear legs)
    task: TaskSpec
    _directory: Path | None = PrivateAttr(default=None)  # where the spec file is, for relative paths

    @property
    def directory(self) -> Path | None:
        return self._directory


def _format_location(loc: tuple) -> str:
    text = ""
    for part in loc:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def parse_spec(data: dict, source: str = "spec") -> Spec:
    """Validate a spec dictionary: pydantic for the shape, then the cross-references."""
    if not isinstance(data, dict):
        raise SpecError(source, "is not a mapping of fields", "write the spec as YAML key: value pairs")
    try:
        spec = Spec.model_validate(data)
    except ValidationError as error:
        first = error.errors()[0]
        # Union members report their own name in loc; drop those to name the field the user wrote.
        loc = tuple(p for p in first["loc"] if p not in ("float", "str", "rotary", "linear", "fourbar"))
        field = _format_location(loc) or source
        kind = first["type"]
        if kind == "missing":
            raise SpecError(field, "is missing", "add this field to the spec") from None
        if kind == "union_tag_invalid":
            tag = first["ctx"]
            raise SpecError(f"{field}.{tag['discriminator'].strip(chr(39))}", f"'{tag['tag']}' is not one of {tag['expected_tags']}", "use one of those") from None
        if kind == "extra_forbidden":
            raise SpecError(field, "is not a known field", "remove it or check its spelling") from None
        raise SpecError(field, first["msg"].lower(), "fix its value") from None
    check_spec(spec)
    return spec


def load_spec(path: str | Path) -> Spec:
    path = Path(path)
    if not path.is_file():
        raise SpecError(str(path), "no such spec file", "give the path of a YAML spec")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        raise SpecError(str(path), f"is not valid YAML{where}", "fix the YAML syntax") from None
    spec = parse_spec(data, source=str(path))
    spec._directory = path.resolve().parent
    return spec


def check_spec(spec: Spec) -> None:
    """Cross-field checks that pydantic cannot express; raises SpecError, warns on magnitudes."""
    for name, p in spec.parameters.items():
        where = f"parameters.{name}"
        if p.lower > p.upper:
            raise SpecError(where, f"lower {p.lower} is above upper {p.upper}", "swap or fix the bounds")
        if not p.lower <= p.value <= p.upper:
            raise SpecError(where, f"value {p.value} is outside [{p.lower}, {p.upper}]", "move the value inside its bounds")

    def scalar(value: Scalar, where: str, positive: bool = False) -> float:
        if isinstance(value, str):
            if value not in spec.parameters:
                raise SpecError(where, f"names an unknown design parameter '{value}'", "declare it under parameters or give a number")
            number = spec.parameters[value].value
            if positive and spec.parameters[value].lower <= 0:
                raise SpecError(f"parameters.{value}", "lower bound must be positive for a length", "set lower > 0")
        else:
            number = value
        if positive and number <= 0:
            raise SpecError(where, f"must be positive (got {number})", "give a length in metres above zero")
        if abs(number) > PLAUSIBLE_LENGTH_M:
            warnings.warn(f"{where} = {number} m looks too large: lengths are in metres (was it meant in cm?)", SpecWarning, stacklevel=3)
        return number

    link_names = [spec.base.name]
    joint_names = []
    for i, link in enumerate(spec.links):
        where = f"links[{i}]"
        if link.name in link_names:
            raise SpecError(f"{where}.name", f"link '{link.name}' is defined twice", "give each link a unique name")
        if link.parent not in link_names:
            raise SpecError(f"{where}.parent", f"unknown link '{link.parent}'", f"use one of {link_names} (parents come before children)")
        if link.joint.name in joint_names:
            raise SpecError(f"{where}.joint.name", f"joint '{link.joint.name}' is defined twice", "give each joint a unique name")
        scalar(link.length, f"{where}.length", positive=True)
        for field in ("width", "height", "density"):
            if getattr(link, field) <= 0:
                raise SpecError(f"{where}.{field}", f"must be positive (got {getattr(link, field)})", "give a positive SI value")
        for field in ("width", "height"):
            scalar(getattr(link, field), f"{where}.{field}")
        if link.density > PLAUSIBLE_DENSITY:
            warnings.warn(f"{where}.density = {link.density} kg/m^3 is implausibly high: density is in kg/m^3", SpecWarning, stacklevel=2)
        if sum(a * a for a in link.joint.axis) < 1e-12:
            raise SpecError(f"{where}.joint.axis", "is the zero vector", "give a direction such as [0, 1, 0]")
        if link.joint.lower_deg >= link.joint.upper_deg:
            raise SpecError(f"{where}.joint", "lower_deg is not below upper_deg", "fix the joint limits")
        for k, value in enumerate(link.joint.offset):
            scalar(value, f"{where}.joint.offset[{k}]")
        link_names.append(link.name)
        joint_names.append(link.joint.name)

    def point(p: PointSpec | PayloadSpec | EndEffectorSpec, where: str) -> None:
        if p.link not in link_names:
            raise SpecError(f"{where}.link", f"unknown link '{p.link}'", f"use one of {link_names}")
        if p.link == spec.base.name and p.anchor == "end":
            raise SpecError(f"{where}.anchor", "the base has no end", "use anchor: start on the base")
        for k, value in enumerate(p.offset):
            scalar(value, f"{where}.offset[{k}]")

    for i, payload in enumerate(spec.payloads):
        point(payload, f"payloads[{i}]")
        if payload.mass <= 0:
            raise SpecError(f"payloads[{i}].mass", f"must be positive (got {payload.mass})", "give the mass in kg")
        if payload.mass > PLAUSIBLE_MASS_KG:
            warnings.warn(f"payloads[{i}].mass = {payload.mass} kg looks too large: masses are in kg", SpecWarning, stacklevel=2)

    ee_names = []
    for i, ee in enumerate(spec.end_effectors):
        point(ee, f"end_effectors[{i}]")
        ee_names.append(ee.name)

    actuated = set()
    names = set()
    for i, act in enumerate(spec.actuators):
        where = f"actuators[{i}]"
        if act.name in names:
            raise SpecError(f"{where}.name", f"actuator '{act.name}' is defined twice", "give each actuator a unique name")
        names.add(act.name)
        if isinstance(act, RotaryActuatorSpec):
            if act.joint not in joint_names:
                raise SpecError(f"{where}.joint", f"unknown joint '{act.joint}'", f"use one of {joint_names}")
            actuated.add(act.joint)
        elif isinstance(act, FourBarActuatorSpec):
            _check_fourbar(spec, act, where, joint_names, scalar, point)
        else:
            for field in ("body_length", "stroke"):
                scalar(getattr(act, field), f"{where}.{field}", positive=True)
            point(act.attach_from, f"{where}.attach_from")
            point(act.attach_to, f"{where}.attach_to")
            if act.attach_from.link == act.attach_to.link:
                raise SpecError(f"{where}.attach_to.link", "is the same link as attach_from", "attach the two ends to different links")
    if not spec.actuators:
        raise SpecError("actuators", "is empty", "add at least one actuator")
    for group, members in spec.actuator_groups.items():
        for member in members:
            if member not in names:
                raise SpecError(f"actuator_groups.{group}", f"names an unknown actuator '{member}'", "use names from actuators")

    task = spec.task
    if task.duration <= 0:
        raise SpecError("task.duration", f"must be positive (got {task.duration})", "give the duration in seconds")
    for name, rows in task.targets.items():
        if name not in ee_names:
            raise SpecError(f"task.targets.{name}", "names an unknown end effector", f"use one of {ee_names}")
        if len(rows) != task.frames:
            raise SpecError(f"task.targets.{name}", f"has {len(rows)} positions for {task.frames} frames", "give one position per frame")
        for k, row in enumerate(rows):
            for value in row:
                if abs(value) > PLAUSIBLE_LENGTH_M:
                    warnings.warn(f"task.targets.{name}[{k}] = {list(row)} m looks too large: positions are in metres", SpecWarning, stacklevel=2)
                    break
    if task.initial_pose_deg is not None and len(task.initial_pose_deg) != len(spec.links):
        raise SpecError("task.initial_pose_deg", f"has {len(task.initial_pose_deg)} angles for {len(spec.links)} joints", "give one angle per joint")
    _check_legged(spec, ee_names)


def _check_legged(spec: Spec, ee_names: list[str]) -> None:
    base, task = spec.base, spec.task
    if base.type == "floating":
        for field in ("length", "width", "height", "mass"):
            value = getattr(base, field)
            if value is None or value <= 0:
                raise SpecError(f"base.{field}", "a floating base needs a positive value", "give the body's size in m and mass in kg")
        if not 0 < base.pitch_limit_deg < 90:
            raise SpecError("base.pitch_limit_deg", f"{base.pitch_limit_deg} is not in (0, 90)", "use e.g. 80")
        if task.gait is None and task.plan_file is None and task.base_position is None:
            raise SpecError("task.base_position", "a floating base needs a planned base trajectory", "give base_position (and base_rpy_deg), a gait or a plan_file")
    elif task.base_position is not None or task.base_rpy_deg is not None:
        raise SpecError("task.base_position", "is only for a floating base", "remove it or set base.type: floating")
    for field in ("base_position", "base_rpy_deg"):
        rows = getattr(task, field)
        if rows is not None and len(rows) != task.frames:
            raise SpecError(f"task.{field}", f"has {len(rows)} rows for {task.frames} frames", "give one row per frame")
    for name, schedule in task.contacts.items():
        if name not in ee_names:
            raise SpecError(f"task.contacts.{name}", "names an unknown end effector", f"use one of {ee_names}")
        if len(schedule) != task.frames or any(v not in (0, 1) for v in schedule):
            raise SpecError(f"task.contacts.{name}", f"needs {task.frames} entries of 0 (swing) or 1 (stance)", "give one per frame")
    if task.friction_coefficient <= 0:
        raise SpecError("task.friction_coefficient", f"must be positive (got {task.friction_coefficient})", "use e.g. 0.8")
    if task.plan_scale is not None and any(lo > hi or lo <= 0 for lo, hi in zip(task.plan_scale.lower, task.plan_scale.upper)):
        raise SpecError("task.plan_scale", "needs 0 < lower <= upper for each axis", "fix the bounds")
    if task.gait is not None and not task.gait.footholds:
        gait = task.gait
        if gait.feet is None or len(gait.feet) != 4 or gait.body_length is None or gait.stance_width is None:
            raise SpecError("task.gait.footholds", "is missing", "give footholds, or feet [front-left, front-right, hind-left, hind-right] with body_length and stance_width")
        half_length, half_width = gait.body_length / 2, gait.stance_width / 2
        signs = [(1, 1), (1, -1), (-1, 1), (-1, -1)]
        gait.footholds = {foot: (sx * half_length, sy * half_width) for foot, (sx, sy) in zip(gait.feet, signs)}
    if task.gait is not None:
        if task.gait.step_length < 0 or task.gait.swing_height <= 0 or task.gait.base_height <= 0:
            raise SpecError("task.gait", "needs step_length >= 0, swing_height > 0 and base_height > 0", "fix the gait (m)")
        for name in task.gait.footholds:
            if name not in ee_names:
                raise SpecError(f"task.gait.footholds.{name}", "names an unknown end effector", f"use one of {ee_names}")
        if task.gait.order is not None and sorted(task.gait.order) != sorted(task.gait.footholds):
            raise SpecError("task.gait.order", "must list every foot of footholds once", "fix the swing order")
    if sum(x is not None for x in (task.gait, task.plan_file)) > 1:
        raise SpecError("task.gait", "a task takes either a gait or a plan_file", "remove one")


def _check_fourbar(spec: Spec, act: FourBarActuatorSpec, where: str, joint_names, scalar, point) -> None:
    if act.joint not in joint_names:
        raise SpecError(f"{where}.joint", f"unknown joint '{act.joint}'", f"use one of {joint_names}")
    link = spec.links[joint_names.index(act.joint)]
    point(act.servo, f"{where}.servo")
    point(act.rocker, f"{where}.rocker")
    if act.servo.link != link.parent:
        raise SpecError(f"{where}.servo.link", f"'{act.servo.link}' is not in the loop of {act.joint}", f"mount the servo on '{link.parent}', the joint's parent link")
    if act.rocker.link != link.name:
        raise SpecError(f"{where}.rocker.link", f"'{act.rocker.link}' is not in the loop of {act.joint}", f"put the passive joint on '{link.name}', the joint's child link")
    crank = scalar(act.crank_length, f"{where}.crank_length", positive=True)
    coupler = scalar(act.coupler_length, f"{where}.coupler_length", positive=True)
    if act.servo_lower_deg >= act.servo_upper_deg:
        raise SpecError(f"{where}.servo_lower_deg", "is not below servo_upper_deg", "fix the servo range")
    if not 0.0 < act.toggle_margin_deg < 90.0:
        raise SpecError(f"{where}.toggle_margin_deg", f"{act.toggle_margin_deg} is not in (0, 90)", "use a few degrees, e.g. 10")
    # The other two sides of the loop are the ground (joint to servo) and the rocker arm (joint
    # to passive joint); their in-plane lengths are only known after the model is built, so the
    # full closure test runs there. The coupler alone must not outreach everything else.
    ground = _distance(spec, act.servo, link.joint.anchor, link.joint.offset)
    rocker = [_value(spec, v) for v in act.rocker.offset]
    if act.rocker.anchor == "end":
        rocker[0] += _value(spec, link.length)
    rocker_arm = _norm(rocker)
    longest = max(crank, coupler, ground, rocker_arm)
    if 2 * longest >= crank + coupler + ground + rocker_arm:
        side = "coupler_length" if longest == coupler else "crank_length" if longest == crank else "servo" if longest == ground else "rocker"
        raise SpecError(f"{where}.{side}", f"the loop cannot close: one side ({longest:.4g} m) is as long as the other three together", "shorten it or lengthen the others")


def _value(spec: Spec, value: Scalar) -> float:
    return spec.parameters[value].value if isinstance(value, str) else float(value)


def _norm(v) -> float:
    return sum(x * x for x in v) ** 0.5


def _distance(spec: Spec, servo: PointSpec, joint_anchor: str, joint_offset) -> float:
    """Distance on the parent link from the joint to the servo (both points on that link)."""
    parent_length = 0.0 if servo.link == spec.base.name else _value(spec, next(l.length for l in spec.links if l.name == servo.link))
    joint = [_value(spec, v) for v in joint_offset]
    if joint_anchor == "end":
        joint[0] += parent_length
    servo_point = [_value(spec, v) for v in servo.offset]
    if servo.anchor == "end":
        servo_point[0] += parent_length
    return _norm([a - b for a, b in zip(servo_point, joint)])


def spec_to_dict(spec: Spec) -> dict:
    """Plain data that `parse_spec` accepts again (used to write design.yaml)."""
    return spec.model_dump(mode="json")
