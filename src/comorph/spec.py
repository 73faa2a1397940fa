"""The YAML spec of a robot and its task, validated with pydantic.

A scalar field of the robot may be a number or the name of a design parameter; using the
same name in several places ties them (one shared parameter). An offset (of a joint or a point)
may also name it with a sign and a constant, `-name`, `name + 0.02` or `-name - 0.01` (spaces
around the operator), so a point can sit against or beyond a length that runs along a negative axis. All values are SI (m, kg, s);
angles are in degrees only where the field name says so (`lower_deg`).
"""

from __future__ import annotations

import warnings
from enum import Enum
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, StrictInt, ValidationError

from comorph.errors import SpecError, SpecWarning, shown

Scalar = float | str
Vector3 = tuple[float, float, float]
ScalarVector3 = tuple[Scalar, Scalar, Scalar]

# Magnitudes above these are legal but almost always a unit mistake (cm or mm for m).
PLAUSIBLE_LENGTH_M = 3.0
PLAUSIBLE_DENSITY = 25000.0  # kg/m^3, denser than any metal used in robots
PLAUSIBLE_MASS_KG = 1000.0
# Rates and ratings outside these ranges are legal but look like a unit mistake (rad for deg, rpm,
# mm/s for m/s, N mm for N m).
PLAUSIBLE_ANGULAR_SPEED_DEG_S = (1.0, 1.0e5)
PLAUSIBLE_ANGULAR_ACCELERATION_DEG_S2 = (1.0, 1.0e7)
PLAUSIBLE_TORQUE_NM = 1.0e4
PLAUSIBLE_FORCE_N = 1.0e6
PLAUSIBLE_LINEAR_SPEED_M_S = 10.0
PLAUSIBLE_MOMENT_ARM_M = 0.5
DEFAULT_MIN_MOMENT_ARM_M = 0.003  # a linear actuator or four-bar keeps 3 mm from its dead centre
MAX_COLLOCATION = 20
# m/s^3: a swing foot is at least j t^3 / 6 higher at a time t from its nearest lift-off or
# touch-down (an approach funnel: the curve leaves and meets the ground at rest and without
# acceleration, so the height grows with the jerk), so the optimiser cannot flatten a landing onto
# the ground. 10 asks 0.29 mm of the servo walk's last swing node, 56 ms before touch-down, and
# 2.3 mm 111 ms before; every bundled walk's initial motion meets it at 3 to 20 points.
SWING_APPROACH_JERK = 10.0
PLAUSIBLE_APPROACH_JERK = 1.0e4  # m/s^3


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


class MimicSpec(_Strict):
    """A joint that moves with another (a URDF `<mimic>` folded in): q = multiplier * q_joint + offset
    (offset in rad, m for a prismatic joint). It has no coordinate of its own, so it takes no
    actuator and its own limits are not bounds of the motion (its master's are)."""

    joint: str
    multiplier: float = 1.0
    offset: float = 0.0


class JointSpec(_Strict):
    """A revolute or prismatic joint at `anchor` + `offset` on its parent link (in the parent's frame).

    `rpy_deg` = [roll, pitch, yaw] is a fixed rotation of the joint frame relative to the parent
    link frame, applied after the offset and before the joint moves (URDF's `<origin rpy>`:
    R_origin = Rz(yaw) Ry(pitch) Rx(roll)). `axis` is expressed in that rotated frame. A revolute
    joint turns the child: R_WL = R_WP R_origin R(axis, q) at p_WL = p_WP + R_WP (anchor + offset).
    A prismatic joint slides it by q metres along the axis: R_WL = R_WP R_origin at
    p_WL = p_WP + R_WP (anchor + offset + R_origin axis q). A revolute joint's limits are in
    degrees (`lower_deg`, ...), a prismatic joint's in metres (`lower`, `upper`, m/s, m/s^2).
    """

    name: str
    type: Literal["revolute", "prismatic"] = "revolute"
    axis: Vector3
    anchor: Literal["start", "end"] = "end"  # where on the parent link the joint sits
    offset: ScalarVector3 = (0.0, 0.0, 0.0)
    rpy_deg: Vector3 = (0.0, 0.0, 0.0)  # fixed rotation of the joint frame (URDF origin rpy), degrees
    lower_deg: float = -180.0
    upper_deg: float = 180.0
    velocity_limit_deg_s: float | None = None  # |joint speed| bound, deg/s (absent: none)
    acceleration_limit_deg_s2: float | None = None  # |joint acceleration| bound, deg/s^2 (absent: none)
    # Prismatic joints only (SI): the position range (m, both required), |speed| (m/s), |acceleration| (m/s^2).
    lower: float | None = None
    upper: float | None = None
    velocity_limit: float | None = None
    acceleration_limit: float | None = None
    mimic: MimicSpec | None = None  # moves with another joint, without a coordinate of its own

    @property
    def prismatic(self) -> bool:
        return self.type == "prismatic"


REVOLUTE_ONLY_FIELDS = ("lower_deg", "upper_deg", "velocity_limit_deg_s", "acceleration_limit_deg_s2")
PRISMATIC_ONLY_FIELDS = ("lower", "upper", "velocity_limit", "acceleration_limit")


class VisualSpec(_Strict):
    """A mesh drawn on a link or the base in place of its box (from a URDF's <visual>): the file
    (STL, OBJ or DAE; absolute, or relative to the spec's folder), its scale, and its placement
    in the link frame, at `anchor` + `offset` turned by `rpy_deg` (URDF's rpy). Drawing only:
    the dynamics come from the link's mass and inertia."""

    mesh: str
    scale: Vector3 = (1.0, 1.0, 1.0)
    anchor: Literal["start", "end"] = "start"
    offset: Vector3 = (0.0, 0.0, 0.0)
    rpy_deg: Vector3 = (0.0, 0.0, 0.0)


class LinkSpec(_Strict):
    """A link along its local x axis, from its joint (x = 0) to x = length, drawn as a box of
    length x width x height ('end' points sit at x = length).

    Its mass is either the box's, from `density`, or explicit: `mass`, `com` (in the link frame)
    and `inertia` = [ixx, iyy, izz, ixy, ixz, iyz] about the com in link axes (URDF's tensor
    entries). When `length` changes (a design parameter), explicit inertia is either `kept` as
    given, or follows the length as a box would (`inertia_scaling: box`): the body is stretched
    along x by s = length / inertia_length, so its mass and com x are multiplied by s and its
    second moments about the com by s (y, z) and s^3 (x) — exact for a box of any density.
    """

    name: str
    parent: str
    joint: JointSpec
    length: Scalar
    width: float  # along local y
    height: float  # along local z
    density: float | None = None  # kg/m^3: mass and inertia of the box
    mass: float | None = None  # kg: explicit mass (with com and inertia instead of density)
    com: Vector3 | None = None  # m, centre of mass in the link frame
    inertia: tuple[float, float, float, float, float, float] | None = None  # kg m^2, about the com
    inertia_scaling: Literal["kept", "box"] = "kept"  # how explicit inertia follows a length change
    inertia_length: float | None = None  # m, the length the explicit inertia is given at (default: length's value)
    visual: list[VisualSpec] | None = None  # meshes drawn instead of the box (see VisualSpec)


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
    # floating, optional: explicit centre of mass (base frame) and inertia [ixx, iyy, izz, ixy, ixz,
    # iyz] about it, instead of the box's; the box then only draws the body.
    com: Vector3 | None = None
    inertia: tuple[float, float, float, float, float, float] | None = None
    pitch_limit_deg: float = 80.0  # floating: keeps the Z-Y-X angles away from their singularity
    optimize_trajectory: bool = False  # floating: let the base move off its planned trajectory
    visual: list[VisualSpec] | None = None  # meshes drawn for the base (see VisualSpec)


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
    """A servo on its joint. Optional ratings (absent: no limit): the torque-speed line of the
    servo, |torque| <= stall_torque * (1 - |speed| / no_load_speed) (both or neither), and a
    torque limit (N m) below the stall torque, e.g. a URDF's `effort` or a current limit."""

    type: Literal["rotary"]
    name: str
    joint: str
    stall_torque: float | None = None  # N m, torque at zero speed
    no_load_speed_deg_s: float | None = None  # deg/s, speed at zero torque
    torque_limit: float | None = None  # N m


class LinearActuatorSpec(_Strict):
    """A massless linear actuator between two attachment points; length in [body, body + stroke]."""

    type: Literal["linear"]
    name: str
    body_length: float
    stroke: float
    attach_from: PointSpec
    attach_to: PointSpec
    max_speed: float | None = None  # m/s, |rate of change of its length| (absent: none)
    max_force: float | None = None  # N (absent: none)
    # m: its moment arm |d length / d q_j| about the joint j it spans stays at least this (across
    # several joints: the length of its moment-arm vector), so it never passes a dead centre (its
    # line through the joint axis), where it could not turn the joint.
    min_moment_arm: float = DEFAULT_MIN_MOMENT_ARM_M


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
    # The servo's ratings, as a rotary actuator's (its speed is the crank's): optional.
    stall_torque: float | None = None  # N m
    no_load_speed_deg_s: float | None = None  # deg/s
    torque_limit: float | None = None  # N m
    # m: the distances from the servo axis and from the joint axis to the coupler line stay at
    # least this (the transmission's moment arms; zero at the crank's or the rocker's dead centre).
    min_moment_arm: float = DEFAULT_MIN_MOMENT_ARM_M


class PrismaticActuatorSpec(_Strict):
    """A direct linear motor along a prismatic joint (a lead screw, a gripper's finger drive): its
    force (N) is the joint's generalised force, moment arm 1. Optional ratings: its peak force
    (N) and top speed (m/s, the joint's), e.g. a URDF's effort and velocity."""

    type: Literal["prismatic"]
    name: str
    joint: str
    max_force: float | None = None  # N (absent: none)
    max_speed: float | None = None  # m/s (absent: none)


ActuatorSpec = Annotated[RotaryActuatorSpec | LinearActuatorSpec | FourBarActuatorSpec | PrismaticActuatorSpec, Field(discriminator="type")]


def coordinate_links(spec: Spec) -> list:
    """The links whose joint has a coordinate of its own (not a folded mimic), in spec order."""
    return [link for link in spec.links if link.joint.mimic is None]


def joint_pose_coordinates(spec: Spec, pose) -> np.ndarray:
    """A joint pose as the spec writes it (initial_pose_deg, one per joint with a coordinate:
    degrees, metres for a prismatic joint) as joint coordinates (rad, m)."""
    pose = np.asarray(pose, dtype=float)
    return np.where([link.joint.prismatic for link in coordinate_links(spec)], pose, np.deg2rad(pose))


def joint_pose_in_spec_units(spec: Spec, joints) -> np.ndarray:
    """Joint coordinates (rad, m) as the spec writes a pose (degrees, metres for a prismatic joint)."""
    joints = np.asarray(joints, dtype=float)
    return np.where([link.joint.prismatic for link in coordinate_links(spec)], joints, np.rad2deg(joints))


def actuator_unit(act) -> str:
    """An actuator's effort unit: a force (N) for linear and prismatic actuators, a torque (N m) for servos."""
    return "N" if isinstance(act, (LinearActuatorSpec, PrismaticActuatorSpec)) else "N m"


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
    # Share of the cycle with every foot on the ground, spread evenly after each swing: a walk
    # needs it in continuous time, for the body to move from one support triangle to the next.
    four_foot_support: float = Field(0.0, ge=0.0, lt=1.0)
    # m: if given, the base shifts horizontally (as little as it can) so the whole robot's centre
    # of mass stays this far inside the support polygon at every frame (comorph.plan.balance).
    com_margin: float | None = None


class RollGaitSpec(_Strict):
    """The tumbling gait of a tetrahedral robot (comorph.plan.rolling): its four feet are the
    vertices of a regular tetrahedron standing on one face, which rolls over the edge along the
    world x axis toward +y. The top foot lands beyond the edge, the body moves over it with four
    feet down, and the back foot rises to the top: the last pose is the first one mirrored in the
    vertical plane through the edge, the top and back feet's roles swapped."""

    type: Literal["roll"]
    feet: list[str]  # [edge foot at +x, edge foot at -x, back foot, top foot]
    edge_length: float  # m, side of the tetrahedron
    base_height: float  # m, height of the base frame at the first and last frames
    base_rpy_deg: Vector3 = (0.0, 0.0, 0.0)  # body orientation at the first frame (top leg up)
    four_foot_support: float = 3 / 7  # share of the cycle with all four feet on the ground
    com_margin: float = 0.015  # m, as GaitSpec.com_margin (the roll always balances)


AnyGaitSpec = Annotated[GaitSpec | RollGaitSpec, Field(discriminator="type")]


class Transcription(str, Enum):
    """How the motion between frames is represented: `hermite`, one continuous-time quintic
    Hermite curve with the physics also holding at collocation points inside every interval;
    `frames`, the paper's finite differences with the physics at the frames only."""

    HERMITE = "hermite"
    FRAMES = "frames"


class TaskSpec(_Strict):
    frames: int = Field(ge=3)
    duration: float
    targets: dict[str, list[Vector3]] = {}  # end-effector name -> one world position per frame
    initial_pose_deg: list[float] | None = None  # IK seed at the first frame, one angle per joint (deg; m for a prismatic joint)
    base_position: list[Vector3] | None = None  # floating base: planned position per frame (m)
    base_rpy_deg: list[Vector3] | None = None  # floating base: planned roll, pitch, yaw per frame
    contacts: dict[str, list[int]] = {}  # end effector -> 1 (stance) or 0 (swing) per frame
    friction_coefficient: float = 0.8
    cyclic: bool = False  # first and last frames coincide in joint space; differences wrap around
    plan_scale: PlanScaleSpec | None = None
    gait: AnyGaitSpec | None = None  # generate targets, base trajectory and contacts
    plan_file: str | None = None  # read them from a CSV or YAML file (path relative to the spec)
    transcription: Transcription = Transcription.HERMITE
    collocation: StrictInt = 3  # hermite: interior collocation points per interval, 0..20
    swing_clearance: float = 0.0  # m: least height of a swinging foot above the ground between frames
    # m/s^3: a swing foot's least height grows as j t^3 / 6 with its time t to its nearest lift-off or touch-down
    swing_approach_jerk: float = SWING_APPROACH_JERK


class ObjectiveKind(str, Enum):
    """What force and motion modes lower (`objective.kind`): the peak actuator force (the paper's),
    the RMS actuator force over the motion, the actuators' positive mechanical work, the robot's total
    mass, or a weighted sum of these."""

    PEAK = "peak"
    RMS = "rms"
    WORK = "work"
    MASS = "mass"
    WEIGHTED = "weighted"


OBJECTIVE_TERMS = ("peak", "rms", "work", "mass")  # the measures a weighted sum or a bound names
OBJECTIVE_UNITS = {"peak": "N or N m", "rms": "N or N m", "work": "J", "mass": "kg"}


class ObjectiveSpec(_Strict):
    """What a run lowers, and bounds that must keep holding meanwhile (an epsilon-constraint)."""

    kind: ObjectiveKind = ObjectiveKind.PEAK
    weights: dict[str, float] | None = None  # kind weighted only: term -> weight; each term divided by its value at the start
    bounds: dict[str, float] = {}  # term -> its upper bound in SI units (N or N m, J, kg)


class TaskReference(_Strict):
    """A task taken from another spec file (path relative to this spec); its robot must be this one."""

    spec: str


class Spec(_Strict):
    """A robot and its task, or (multi-task co-design) a robot and several named tasks that share
    one design: `tasks` instead of `task`, each inline or taken from another spec of the same robot."""

    name: str
    gravity: Vector3 = (0.0, 0.0, -9.81)
    base: BaseSpec = BaseSpec()
    parameters: dict[str, ParameterSpec] = {}
    links: list[LinkSpec]
    payloads: list[PayloadSpec] = []
    end_effectors: list[EndEffectorSpec] = []
    actuators: list[ActuatorSpec]
    actuator_groups: dict[str, list[str]] = {}  # report the peak of each group (e.g. front vs rear legs)
    task: TaskSpec | None = None
    tasks: dict[str, TaskSpec | TaskReference] | None = None
    objective: ObjectiveSpec = ObjectiveSpec()
    _directory: Path | None = PrivateAttr(default=None)  # where the spec file is, for relative paths
    _task_directories: dict[str, Path] = PrivateAttr(default_factory=dict)  # tasks from other files

    @property
    def directory(self) -> Path | None:
        return self._directory

    @property
    def multi_task(self) -> bool:
        return self.tasks is not None

    @property
    def task_names(self) -> list[str]:
        return list(self.tasks) if self.tasks is not None else ["task"]

    def single_task(self, name: str) -> Spec:
        """This robot with one of its tasks, as a plain single-task spec (plan files resolve
        relative to the file the task came from)."""
        if self.tasks is None:
            return self
        task = self.tasks[name]
        if isinstance(task, TaskReference):  # only a Spec built by hand, not through parse_spec
            raise SpecError(f"tasks.{name}.spec", "was not resolved", "build the spec with parse_spec or load_spec, which read referenced files")
        single = self.model_copy(update={"task": task, "tasks": None})
        single._directory = self._task_directories.get(name, self._directory)
        return single


def with_transcription(spec: Spec, transcription: Transcription | None = None, collocation: int | None = None) -> Spec:
    """The spec with every task's `transcription` (and `collocation`) replaced, checked again (a
    command-line choice over the spec's own, e.g. `comorph optimize --transcription frames`)."""
    changes = {key: value for key, value in (("transcription", transcription), ("collocation", collocation)) if value is not None}
    if not changes:
        return spec
    if collocation is not None and not (isinstance(collocation, int) and 0 <= collocation <= MAX_COLLOCATION):
        raise SpecError("--collocation", f"must be a whole number from 0 to {MAX_COLLOCATION} (got {collocation!r})", "give e.g. 3, the default")
    if spec.tasks is None:
        changed = spec.model_copy(update={"task": spec.task.model_copy(update=changes)})
    else:
        changed = spec.model_copy(update={"tasks": {name: task.model_copy(update=changes) for name, task in spec.tasks.items()}})
    check_spec(changed)
    return changed


def with_objective(spec: Spec, kind: ObjectiveKind | None = None) -> Spec:
    """The spec with `objective.kind` replaced (`comorph optimize --objective`), checked again; the
    spec's weights are kept only for kind weighted, its bounds always."""
    if kind is None:
        return spec
    kind = ObjectiveKind(kind)
    weights = spec.objective.weights if kind is ObjectiveKind.WEIGHTED else None
    if kind is ObjectiveKind.WEIGHTED and weights is None:
        raise SpecError("--objective", "weighted needs objective.weights in the spec", "add e.g. objective: {weights: {peak: 1.0, mass: 10.0}} to the spec")
    changed = spec.model_copy(update={"objective": spec.objective.model_copy(update={"kind": kind, "weights": weights})})
    _check_objective(changed.objective)
    return changed


def _format_location(loc: tuple) -> str:
    text = ""
    for part in loc:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def parse_spec(data: dict, source: str = "spec", directory: str | Path | None = None) -> Spec:
    """Validate a spec dictionary: pydantic for the shape, then the cross-references. Tasks taken
    from other spec files are read relative to `directory` (default: the working directory)."""
    if not isinstance(data, dict):
        raise SpecError(source, "is not a mapping of fields", "write the spec as YAML key: value pairs")
    try:
        spec = Spec.model_validate(data)
    except ValidationError as error:
        first = error.errors()[0]
        # Union members report their own name in loc; drop those to name the field the user wrote.
        loc = tuple(p for p in first["loc"] if p not in ("float", "str", "rotary", "linear", "fourbar", "prismatic", "TaskSpec", "TaskReference", "walk", "trot", "roll"))
        field = _format_location(loc) or source
        kind = first["type"]
        if kind == "missing":
            raise SpecError(field, "is missing", "add this field to the spec") from None
        if kind == "union_tag_invalid":
            tag = first["ctx"]
            raise SpecError(f"{field}.{tag['discriminator'].strip(chr(39))}", f"'{shown(tag['tag'])}' is not one of {tag['expected_tags']}", "use one of those") from None
        if kind == "extra_forbidden":
            raise SpecError(field, "is not a known field", "remove it or check its spelling") from None
        raise SpecError(field, first["msg"].lower(), "fix its value") from None
    spec._directory = None if directory is None else Path(directory).resolve()
    _resolve_task_references(spec, Path(directory or "."))
    check_spec(spec)
    return spec


def _robot_structure(spec: Spec) -> dict:
    """What makes two specs the same robot: names, topology and joint limits, not the design values."""
    return {
        "base": spec.base.type,
        "links": [(l.name, l.parent, l.joint.name, l.joint.type, l.joint.mimic, tuple(l.joint.axis), tuple(l.joint.rpy_deg)) for l in spec.links],
        "joint limits": [(l.joint.type, l.joint.lower_deg, l.joint.upper_deg, l.joint.velocity_limit_deg_s, l.joint.acceleration_limit_deg_s2, l.joint.lower, l.joint.upper, l.joint.velocity_limit, l.joint.acceleration_limit) for l in spec.links],
        "end_effectors": [(e.name, e.link) for e in spec.end_effectors],
        "actuators": [(a.name, a.type) for a in spec.actuators],
        "actuator ratings": [_actuator_ratings(a) for a in spec.actuators],
    }


def _actuator_ratings(act) -> tuple:
    """What an actuator can do, apart from the design: its speed, force and moment-arm limits."""
    fields = ("stall_torque", "no_load_speed_deg_s", "torque_limit", "max_speed", "max_force", "min_moment_arm")
    return tuple(getattr(act, field, None) for field in fields)


def _resolve_task_references(spec: Spec, directory: Path) -> None:
    """Replace every `tasks.<name>: {spec: file}` by that file's task, after checking its robot."""
    for name, task in (spec.tasks or {}).items():
        if not isinstance(task, TaskReference):
            continue
        where = f"tasks.{name}.spec"
        path = directory / task.spec
        if not path.is_file():
            raise SpecError(where, f"no such spec file '{shown(task.spec)}'", "give a path relative to this spec")
        # Refused before it is validated: only a multi-task spec refers to other specs, so a
        # referenced single-task spec cannot lead back here (a reference to itself, or a cycle).
        data = read_yaml(path, where)
        if isinstance(data, dict) and "tasks" in data:
            raise SpecError(where, f"'{shown(task.spec)}' is itself a multi-task spec", "reference single-task specs")
        try:
            other = parse_spec(data, source=str(path), directory=path.resolve().parent)
        except SpecError as error:
            raise SpecError(where, f"'{shown(task.spec)}' is not a valid spec ({error})", "fix that file first") from None
        mine, theirs = _robot_structure(spec), _robot_structure(other)
        for part in mine:
            if mine[part] != theirs[part]:
                raise SpecError(where, f"'{shown(task.spec)}' describes a different robot (its {part} differ)", "reference specs of this same robot, or list the task inline")
        spec.tasks[name] = other.task
        spec._task_directories[name] = other.directory


def load_spec(path: str | Path) -> Spec:
    path = Path(path)
    if not path.is_file():
        raise SpecError(str(path), "no such spec file", "give the path of a YAML spec")
    return parse_spec(read_yaml(path, str(path)), source=str(path), directory=path.resolve().parent)


# Bounds checked before a YAML file is parsed into data, so that no input can exhaust time, memory
# or the parser's recursion: the largest bundled spec is 12 kB, 3 levels deep and 2 000 nodes.
MAX_YAML_BYTES = 4 << 20
MAX_YAML_NESTING = 32
MAX_YAML_NODES = 200_000  # scalars, lists and mappings once every alias is expanded


def read_text(path: Path, field: str, subject: str = "") -> str:
    """The text of a spec or plan file, or a one-line SpecError naming `field` (its problem starting
    with `subject`, e.g. the file's name): a file that cannot be read, too large or not UTF-8."""
    try:
        with open(path, "rb") as handle:
            raw = handle.read(MAX_YAML_BYTES + 1)
    except OSError as error:
        raise SpecError(field, f"{subject}cannot be read ({shown(error.strerror or error)})", "check the path and its permissions") from None
    if len(raw) > MAX_YAML_BYTES:
        raise SpecError(field, f"{subject}is larger than {MAX_YAML_BYTES >> 20} MiB", "a spec or plan file is a few kB; check that this is the right file")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise SpecError(field, f"{subject}is not UTF-8 text (byte 0x{raw[error.start]:02x} at offset {error.start})", "save the file as UTF-8") from None


def read_yaml(path: Path, field: str):
    """The data of a YAML file (a spec, a plan file), or a one-line SpecError naming `field`: a file
    too large, not UTF-8, not YAML, nested too deeply or (by aliases) expanding too far."""
    text = read_text(path, field)
    try:
        _check_yaml_size(text, field)
        return yaml.safe_load(text)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        raise SpecError(field, f"is not valid YAML{where}", "fix the YAML syntax") from None
    except ValueError as error:  # Python refuses to read an integer of more than 4300 digits
        raise SpecError(field, f"holds a value that cannot be read ({shown(str(error))})", "write numbers with a few digits") from None


def _check_yaml_size(text: str, field: str) -> None:
    """Walk the YAML's events (the parser itself does not recurse) and refuse a document nested
    deeper than MAX_YAML_NESTING or holding more than MAX_YAML_NODES nodes with its aliases
    expanded (an alias bomb: a few lines that expand to billions of items), or an alias to a
    node that contains it (a structure that contains itself)."""
    expanded = 0  # nodes so far, every alias counted as the whole node it stands for
    sizes: dict[str, tuple[int, int]] = {}  # anchor -> (expanded nodes, height) of its node
    open_nodes: list[list] = []  # per open list or mapping: [anchor, expanded at its start, tallest child]

    def add(count: int, height: int, event) -> None:
        nonlocal expanded
        expanded += count
        if expanded > MAX_YAML_NODES:
            raise SpecError(field, f"expands to more than {MAX_YAML_NODES} values (line {event.start_mark.line + 1}: aliases of aliases?)", "write the values out, or use fewer nested aliases")
        if len(open_nodes) + height > MAX_YAML_NESTING:
            raise SpecError(field, f"is nested more than {MAX_YAML_NESTING} levels deep (line {event.start_mark.line + 1})", "a spec or a plan is a few levels of mappings and lists; check the brackets")
        if open_nodes:
            open_nodes[-1][2] = max(open_nodes[-1][2], height)

    for event in yaml.parse(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader)):  # libyaml's is 7x faster
        if isinstance(event, yaml.CollectionStartEvent):
            add(1, 1, event)
            open_nodes.append([event.anchor, expanded - 1, 0])
        elif isinstance(event, yaml.CollectionEndEvent):
            anchor, start, tallest = open_nodes.pop()
            if anchor is not None:
                sizes[anchor] = (expanded - start, tallest + 1)
            if open_nodes:
                open_nodes[-1][2] = max(open_nodes[-1][2], tallest + 1)
        elif isinstance(event, yaml.ScalarEvent):
            add(1, 1, event)
            if event.anchor is not None:
                sizes[event.anchor] = (1, 1)
        elif isinstance(event, yaml.AliasEvent):
            if event.anchor not in sizes:
                if any(node[0] == event.anchor for node in open_nodes):
                    raise SpecError(field, f"the alias *{shown(event.anchor)} at line {event.start_mark.line + 1} is inside the node it names", "a value cannot contain itself; write it out")
                continue  # an undefined alias: safe_load reports it as invalid YAML
            add(*sizes[event.anchor], event)


def parameter_reference(value: str, parameters) -> tuple[float, str, float] | None:
    """(sign, name, constant) of a scalar string that names a design parameter, read as
    sign * name + constant: `name`, `-name`, `name + 0.02`, `-name - 0.01` (a name that is declared
    as written is always just that name); None when it names none of `parameters`."""
    if value in parameters:
        return 1.0, value, 0.0
    text, constant = value.strip(), 0.0
    for operator, sign in ((" + ", 1.0), (" - ", -1.0)):
        head, found, tail = text.rpartition(operator)
        if found:
            try:
                constant = sign * float(tail)
            except ValueError:
                return None
            text = head.strip()
            break
    negated = text.startswith("-")
    name = text[1:].strip() if negated else text
    if name not in parameters or not np.isfinite(constant):
        return None
    return (-1.0 if negated else 1.0), name, constant


def check_spec(spec: Spec) -> None:
    """Cross-field checks that pydantic cannot express; raises SpecError, warns on magnitudes."""
    _check_sizes(spec)
    for name, p in spec.parameters.items():
        where = f"parameters.{name}"
        if p.lower > p.upper:
            raise SpecError(where, f"lower {p.lower} is above upper {p.upper}", "swap or fix the bounds")
        if not p.lower <= p.value <= p.upper:
            raise SpecError(where, f"value {p.value} is outside [{p.lower}, {p.upper}]", "move the value inside its bounds")

    def scalar(value: Scalar, where: str, positive: bool = False) -> float:
        if isinstance(value, str):
            reference = parameter_reference(value, spec.parameters)
            if reference is None:
                raise SpecError(where, f"names an unknown design parameter '{shown(value)}'", "declare it under parameters or give a number")
            sign, name, constant = reference
            if positive and (sign, constant) != (1.0, 0.0):
                raise SpecError(where, f"'{shown(value)}' is not a plain parameter name, and a length must be one", f"use '{shown(name)}' itself (signs and constants are for offsets)")
            number = sign * spec.parameters[name].value + constant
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
            raise SpecError(f"{where}.name", f"link '{shown(link.name)}' is defined twice", "give each link a unique name")
        if link.parent not in link_names:
            raise SpecError(f"{where}.parent", f"unknown link '{shown(link.parent)}'", f"use one of {link_names} (parents come before children)")
        if link.joint.name in joint_names:
            raise SpecError(f"{where}.joint.name", f"joint '{shown(link.joint.name)}' is defined twice", "give each joint a unique name")
        scalar(link.length, f"{where}.length", positive=True)
        for field in ("width", "height"):
            if getattr(link, field) <= 0:
                raise SpecError(f"{where}.{field}", f"must be positive (got {getattr(link, field)})", "give a positive SI value")
            scalar(getattr(link, field), f"{where}.{field}")
        _check_link_inertia(spec, link, where)
        if sum(a * a for a in link.joint.axis) < 1e-12:
            raise SpecError(f"{where}.joint.axis", "is the zero vector", "give a direction such as [0, 1, 0]")
        _check_joint_kind(link.joint, f"{where}.joint")
        if link.joint.lower_deg >= link.joint.upper_deg:
            raise SpecError(f"{where}.joint", "lower_deg is not below upper_deg", "fix the joint limits")
        _check_rating(link.joint.velocity_limit, f"{where}.joint.velocity_limit", "give the joint's top speed in m/s, e.g. 0.5", (0.0, PLAUSIBLE_LINEAR_SPEED_M_S), "m/s: prismatic velocity limits are in metres per second (was it meant in mm/s?)")
        _check_rating(link.joint.acceleration_limit, f"{where}.joint.acceleration_limit", "give the joint's top acceleration in m/s^2, e.g. 5", (0.0, 1.0e3), "m/s^2: prismatic acceleration limits are in metres per second squared")
        _check_rating(link.joint.velocity_limit_deg_s, f"{where}.joint.velocity_limit_deg_s", "give the joint's top speed in deg/s, e.g. 180", PLAUSIBLE_ANGULAR_SPEED_DEG_S, "deg/s: velocity limits are in degrees per second")
        _check_rating(link.joint.acceleration_limit_deg_s2, f"{where}.joint.acceleration_limit_deg_s2", "give the joint's top acceleration in deg/s^2, e.g. 2000", PLAUSIBLE_ANGULAR_ACCELERATION_DEG_S2, "deg/s^2: acceleration limits are in degrees per second squared")
        for k, value in enumerate(link.joint.offset):
            scalar(value, f"{where}.joint.offset[{k}]")
        link_names.append(link.name)
        joint_names.append(link.joint.name)

    for i, link in enumerate(spec.links):
        mimic = link.joint.mimic
        if mimic is None:
            continue
        where = f"links[{i}].joint.mimic.joint"
        if mimic.joint not in joint_names or mimic.joint == link.joint.name:
            raise SpecError(where, f"names no other joint ('{shown(mimic.joint)}')", f"use one of {[n for n in joint_names if n != link.joint.name]}")
        master = spec.links[joint_names.index(mimic.joint)].joint
        if master.mimic is not None:
            raise SpecError(where, f"'{shown(mimic.joint)}' is itself a mimic joint", f"follow '{shown(master.mimic.joint)}' directly (multipliers and offsets compose)")
        if master.prismatic != link.joint.prismatic:
            raise SpecError(where, f"'{shown(mimic.joint)}' is {master.type} and this joint is {link.joint.type}", "mimic a joint of the same type")

    def point(p: PointSpec | PayloadSpec | EndEffectorSpec, where: str) -> None:
        if p.link not in link_names:
            raise SpecError(f"{where}.link", f"unknown link '{shown(p.link)}'", f"use one of {link_names}")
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
            raise SpecError(f"{where}.name", f"actuator '{shown(act.name)}' is defined twice", "give each actuator a unique name")
        names.add(act.name)
        if isinstance(act, (RotaryActuatorSpec, PrismaticActuatorSpec)):
            if act.joint not in joint_names:
                raise SpecError(f"{where}.joint", f"unknown joint '{shown(act.joint)}'", f"use one of {joint_names}")
            _check_joint_driven(spec.links[joint_names.index(act.joint)].joint, act, where)
            actuated.add(act.joint)
            if isinstance(act, RotaryActuatorSpec):
                _check_servo_ratings(act, where)
            else:
                _check_rating(act.max_speed, f"{where}.max_speed", "give the motor's top speed in m/s, e.g. 0.25", (0.0, PLAUSIBLE_LINEAR_SPEED_M_S), "m/s: speeds are in metres per second (was it meant in mm/s?)")
                _check_rating(act.max_force, f"{where}.max_force", "give the motor's peak force in N", (0.0, PLAUSIBLE_FORCE_N), "N: forces are in newtons")
        elif isinstance(act, FourBarActuatorSpec):
            _check_fourbar(spec, act, where, joint_names, scalar, point)
            _check_joint_driven(spec.links[joint_names.index(act.joint)].joint, act, where)
            _check_servo_ratings(act, where)
            _check_min_moment_arm(act, where)
        else:
            for field in ("body_length", "stroke"):
                scalar(getattr(act, field), f"{where}.{field}", positive=True)
            point(act.attach_from, f"{where}.attach_from")
            point(act.attach_to, f"{where}.attach_to")
            if act.attach_from.link == act.attach_to.link:
                raise SpecError(f"{where}.attach_to.link", "is the same link as attach_from", "attach the two ends to different links")
            _check_rating(act.max_speed, f"{where}.max_speed", "give the actuator's top speed in m/s, e.g. 0.25", (0.0, PLAUSIBLE_LINEAR_SPEED_M_S), "m/s: speeds are in metres per second (was it meant in mm/s?)")
            _check_rating(act.max_force, f"{where}.max_force", "give the actuator's peak force in N", (0.0, PLAUSIBLE_FORCE_N), "N: forces are in newtons")
            _check_min_moment_arm(act, where)
    if not spec.actuators:
        raise SpecError("actuators", "is empty", "add at least one actuator")
    for group, members in spec.actuator_groups.items():
        for member in members:
            if member not in names:
                raise SpecError(f"actuator_groups.{group}", f"names an unknown actuator '{shown(member)}'", "use names from actuators")

    if (spec.task is None) == (spec.tasks is None):
        raise SpecError("task", "a spec needs either task or tasks (several tasks sharing one design)", "give exactly one of them")
    if spec.tasks is not None:
        if not spec.tasks:
            raise SpecError("tasks", "is empty", "list at least one task")
        if not spec.parameters:
            raise SpecError("parameters", "a multi-task spec optimises one design shared by its tasks, but declares no design parameter", "declare the parameters the tasks share and use them in links or actuators")
    _check_floating_base(spec.base)
    _check_objective(spec.objective)
    for name, task in (spec.tasks or {"task": spec.task}).items():
        _check_task(spec, task, "task" if spec.tasks is None else f"tasks.{name}", ee_names)


# Sizes and magnitudes past which a spec is refused before anything is built: generous bounds that
# catch slips and overflow (1e308, 2^63), not design choices; the plausibility warnings are tighter.
MAX_FRAMES = 1000  # the paper's largest problem has 256; memory grows with the square of frames
MAX_NODES = 5000  # frames with their collocation points: (frames - 1) (collocation + 1) + 1
MAX_NAME_LENGTH = 100
MAX_LINKS = 200  # building the problem grows faster than linearly: 200 links take seconds, 600 minutes
MAX_ENTRIES = 1000  # actuators, payloads, end effectors, parameters, groups
MAX_TASKS = 20  # each task is a problem of its own
MAX_LENGTH_M = 1.0e3  # lengths, positions, scales and linear speeds: no robot part is a kilometre
MAX_MASS_KG = 1.0e5  # a link's, a payload's or the base's (a box's from its density too)
MAX_DENSITY = 1.0e6  # kg/m^3, forty times osmium's
MIN_FRAME_INTERVAL_S = 1.0e-4  # 10 kHz: denser frames make accelerations (and forces) of 1e8 g
MIN_STROKE_M = 1.0e-3  # the plan and the edit steps keep 0.1 mm inside both ends of a stroke
MIN_RANGE_DEG = 0.1  # joint and servo ranges: 0.1 mrad kept inside both ends
_MAGNITUDE_LIMITS = {  # field name -> (largest |value|, its unit); any other number is a length
    "mass": (MAX_MASS_KG, "kg"),
    "density": (MAX_DENSITY, "kg/m^3"),
    "inertia": (1.0e6, "kg m^2"),
    "duration": (1.0e5, "s"),
    "gravity": (1.0e4, "m/s^2"),
    "friction_coefficient": (1.0e3, ""),
    "stall_torque": (1.0e9, "N m"),
    "torque_limit": (1.0e9, "N m"),
    "max_force": (1.0e9, "N"),
    # A URDF writes a joint without limits as +-1e16 rad (5.7e17 deg): such limits pass.
    **{field: (1.0e20, "deg") for field in ("lower_deg", "upper_deg", "servo_lower_deg", "servo_upper_deg")},
}


def _check_sizes(spec: Spec) -> None:
    """The bounds that keep building a problem finite: names printable on one line, frames and
    collocation nodes, every number's magnitude, ranges wider than the margins kept inside them."""
    counts = {"links": (spec.links, MAX_LINKS), "tasks": (spec.tasks or {}, MAX_TASKS)}
    counts |= {field: (getattr(spec, field), MAX_ENTRIES) for field in ("actuators", "payloads", "end_effectors", "parameters", "actuator_groups")}
    for field, (entries, limit) in counts.items():
        if len(entries) > limit:
            raise SpecError(field, f"has {len(entries)} entries, more than {limit}", "split the robot or the task, or check the file")
    _check_names(spec)
    for name, task in (spec.tasks or {"task": spec.task}).items():
        if task is None or isinstance(task, TaskReference):
            continue
        prefix = "task" if spec.tasks is None else f"tasks.{name}"
        if task.frames > MAX_FRAMES:
            raise SpecError(f"{prefix}.frames", f"{shown(task.frames)} is more than {MAX_FRAMES}", f"use at most {MAX_FRAMES} frames (the paper's largest problem has 256)")
        if 0 < task.duration < MIN_FRAME_INTERVAL_S * (task.frames - 1):
            raise SpecError(f"{prefix}.duration", f"{task.duration} s puts the frames less than {MIN_FRAME_INTERVAL_S * 1e3:g} ms apart", "give the duration in seconds, or use fewer frames")
        nodes = (task.frames - 1) * (task.collocation + 1) + 1
        if task.transcription is Transcription.HERMITE and task.collocation >= 0 and nodes > MAX_NODES:
            raise SpecError(f"{prefix}.collocation", f"{task.frames} frames with {task.collocation} collocation points each make {nodes} nodes, more than {MAX_NODES}", "use fewer frames or collocation points")
    _check_magnitudes(spec, "", "")
    for i, link in enumerate(spec.links):
        joint = link.joint
        if joint.prismatic and None not in (joint.lower, joint.upper) and 0 < joint.upper - joint.lower < MIN_STROKE_M:
            raise SpecError(f"links[{i}].joint", f"its range [{joint.lower}, {joint.upper}] m is shorter than {MIN_STROKE_M} m", "give the limits in m (the motion keeps 0.1 mm inside both ends)")
        if joint.upper_deg - joint.lower_deg < MIN_RANGE_DEG and joint.upper_deg > joint.lower_deg:
            raise SpecError(f"links[{i}].joint", f"its range [{joint.lower_deg}, {joint.upper_deg}] deg is narrower than {MIN_RANGE_DEG} deg", "widen it (the motion keeps 0.1 mrad inside both limits)")
        # A length parameter can grow to its upper bound, and the box's mass with it.
        length = spec.parameters[link.length].upper if link.length in spec.parameters else link.length
        if link.density is not None and not isinstance(length, str):
            mass = link.density * abs(length) * abs(link.width) * abs(link.height)
            if mass > MAX_MASS_KG:
                raise SpecError(f"links[{i}].density", f"makes the link {mass:.3g} kg, more than {MAX_MASS_KG:g}", "give the density in kg/m^3 and the sizes in m")
    for i, act in enumerate(spec.actuators):
        if isinstance(act, LinearActuatorSpec) and 0 < act.stroke < MIN_STROKE_M:
            raise SpecError(f"actuators[{i}].stroke", f"{act.stroke} m is shorter than {MIN_STROKE_M} m", "give the stroke in m (the motion keeps 0.1 mm inside both ends)")
        if isinstance(act, FourBarActuatorSpec) and 0 < act.servo_upper_deg - act.servo_lower_deg < MIN_RANGE_DEG:
            raise SpecError(f"actuators[{i}].servo_lower_deg", f"the servo's range is narrower than {MIN_RANGE_DEG} deg", "widen it (the motion keeps 0.1 mrad inside both limits)")


def _check_names(spec: Spec) -> None:
    """Every name the spec defines is a short single line of printable text, so that each message,
    table and file that shows it stays one line."""
    named = [("name", spec.name), ("base.name", spec.base.name)]
    named += [(f"parameters.{shown(key)}", key) for key in spec.parameters]
    named += [(f"tasks.{shown(key)}", key) for key in spec.tasks or {}]
    named += [(f"actuator_groups.{shown(key)}", key) for key in spec.actuator_groups]
    for i, link in enumerate(spec.links):
        named += [(f"links[{i}].name", link.name), (f"links[{i}].joint.name", link.joint.name)]
    for field, items in (("payloads", spec.payloads), ("end_effectors", spec.end_effectors), ("actuators", spec.actuators)):
        named += [(f"{field}[{i}].name", item.name) for i, item in enumerate(items)]
    for where, name in named:
        if not name or len(name) > MAX_NAME_LENGTH or not name.isprintable():
            raise SpecError(where, f"'{shown(name)}' is not a name of 1 to {MAX_NAME_LENGTH} printable characters on one line", "rename it, e.g. link1 or front_left_knee")


def _check_magnitudes(node, where: str, field: str) -> None:
    """Every number of a spec within the limit of its kind (_MAGNITUDE_LIMITS, by the name of the
    field holding it; other angles in degrees to 1e5, rates in deg/s or deg/s^2 to 1e9; the rest lengths)."""
    if isinstance(node, BaseModel):
        for name in type(node).model_fields:
            _check_magnitudes(getattr(node, name), f"{where}.{name}" if where else name, name)
    elif isinstance(node, dict):
        for key, value in node.items():
            _check_magnitudes(value, f"{where}.{shown(key)}", field)
    elif isinstance(node, (list, tuple)):
        for k, value in enumerate(node):
            _check_magnitudes(value, f"{where}[{k}]", field)
    elif isinstance(node, (int, float)) and not isinstance(node, bool) and field not in ("frames", "collocation"):
        if field in _MAGNITUDE_LIMITS:
            limit, unit = _MAGNITUDE_LIMITS[field]
        elif field.endswith(("_deg_s", "_deg_s2")):
            limit, unit = 1.0e9, "deg/s" if field.endswith("_s") else "deg/s^2"
        elif field.endswith("_deg"):
            limit, unit = 1.0e5, "deg"
        else:
            limit, unit = _MAGNITUDE_LIMITS.get(field, (MAX_LENGTH_M, "m"))
        if not abs(node) <= limit:
            raise SpecError(where, f"{shown(node)} is beyond +-{limit:g} {unit}".rstrip(), "give a plausible value in SI units (lengths in m, masses in kg, angles in degrees)")


def _check_rating(value: float | None, where: str, fix: str, plausible: tuple[float, float], unit: str) -> None:
    """An optional rating or rate limit: absent, or positive; warns outside the plausible range."""
    if value is None:
        return
    if value <= 0:
        raise SpecError(where, f"must be positive (got {value})", f"{fix}, or remove it for no limit")
    low, high = plausible
    if value < low or value > high:
        warnings.warn(f"{where} = {value} looks like a unit mistake: it is in {unit}", SpecWarning, stacklevel=3)


def _check_joint_kind(joint: JointSpec, where: str) -> None:
    """A revolute joint takes its limits in degrees, a prismatic one in metres: never the other's."""
    defaults = {"lower_deg": -180.0, "upper_deg": 180.0}
    if joint.prismatic:
        wrong = [f for f in REVOLUTE_ONLY_FIELDS if getattr(joint, f) is not None and getattr(joint, f) != defaults.get(f)]
        if wrong:
            raise SpecError(f"{where}.{wrong[0]}", "is a revolute joint's limit (degrees), but this joint is prismatic", f"give {wrong[0].removesuffix('_deg_s2').removesuffix('_deg_s').removesuffix('_deg')} in metres (m, m/s, m/s^2) instead")
        for field in ("lower", "upper"):
            if getattr(joint, field) is None:
                raise SpecError(f"{where}.{field}", "is missing: a prismatic joint needs its position range", "give lower and upper in m")
        if joint.lower >= joint.upper:
            raise SpecError(f"{where}.lower", "is not below upper", "fix the joint limits (m)")
    else:
        wrong = [f for f in PRISMATIC_ONLY_FIELDS if getattr(joint, f) is not None]
        if wrong:
            raise SpecError(f"{where}.{wrong[0]}", "is a prismatic joint's limit (metres), but this joint is revolute", f"give {wrong[0]}{'_deg_s' if wrong[0] == 'velocity_limit' else '_deg_s2' if wrong[0] == 'acceleration_limit' else '_deg'} in degrees, or set type: prismatic")


def _check_joint_driven(joint: JointSpec, act, where: str) -> None:
    """A servo or four-bar turns a revolute joint; a prismatic actuator pushes a prismatic one;
    a mimic joint is driven only through the joint it follows."""
    if joint.mimic is not None:
        raise SpecError(f"{where}.joint", f"joint '{shown(joint.name)}' moves with '{shown(joint.mimic.joint)}' (mimic) and has no coordinate of its own", f"drive '{shown(joint.mimic.joint)}' instead")
    if isinstance(act, PrismaticActuatorSpec) and not joint.prismatic:
        raise SpecError(f"{where}.joint", f"joint '{shown(joint.name)}' is revolute, and a prismatic actuator pushes along a prismatic joint", "use type: rotary for a revolute joint")
    if not isinstance(act, PrismaticActuatorSpec) and joint.prismatic:
        raise SpecError(f"{where}.joint", f"joint '{shown(joint.name)}' is prismatic, and a {act.type} actuator turns a revolute joint", "use type: prismatic (a linear motor along the joint)")


def _check_servo_ratings(act: RotaryActuatorSpec | FourBarActuatorSpec, where: str) -> None:
    """The torque-speed line needs both its ends; each rating positive and plausible."""
    if (act.stall_torque is None) != (act.no_load_speed_deg_s is None):
        missing = "no_load_speed_deg_s" if act.no_load_speed_deg_s is None else "stall_torque"
        raise SpecError(f"{where}.{missing}", "is missing: the servo's torque-speed line needs stall_torque and no_load_speed_deg_s together", "give both (N m and deg/s) or neither")
    torque_unit = "N m: torques are in newton metres (was it meant in N mm?)"
    _check_rating(act.stall_torque, f"{where}.stall_torque", "give the servo's stall torque in N m", (0.0, PLAUSIBLE_TORQUE_NM), torque_unit)
    _check_rating(act.no_load_speed_deg_s, f"{where}.no_load_speed_deg_s", "give the servo's no-load speed in deg/s (rpm x 6)", PLAUSIBLE_ANGULAR_SPEED_DEG_S, "deg/s: speeds are in degrees per second (rpm x 6)")
    _check_rating(act.torque_limit, f"{where}.torque_limit", "give the servo's torque limit in N m", (0.0, PLAUSIBLE_TORQUE_NM), torque_unit)


def _check_min_moment_arm(act: LinearActuatorSpec | FourBarActuatorSpec, where: str) -> None:
    if act.min_moment_arm < 0:
        raise SpecError(f"{where}.min_moment_arm", f"must be at least 0 (got {act.min_moment_arm})", "give a distance in m, e.g. 0.003")
    if act.min_moment_arm > PLAUSIBLE_MOMENT_ARM_M:
        warnings.warn(f"{where}.min_moment_arm = {act.min_moment_arm} m looks too large: it is in metres (3 mm is 0.003)", SpecWarning, stacklevel=3)


def _check_objective(objective: ObjectiveSpec) -> None:
    """Weights only for a weighted sum, of known terms, not negative and not all zero; bounds of
    known terms other than the one lowered, positive."""
    kind = objective.kind
    if objective.weights is not None and kind is not ObjectiveKind.WEIGHTED:
        raise SpecError("objective.weights", f"are for kind: weighted only (kind is {kind.value})", "set objective.kind: weighted, or remove weights")
    if kind is ObjectiveKind.WEIGHTED:
        if not objective.weights:
            raise SpecError("objective.weights", "kind weighted needs at least one weight", f"give weights of {list(OBJECTIVE_TERMS)}, e.g. {{peak: 1.0, mass: 10.0}}")
        for term, weight in objective.weights.items():
            if term not in OBJECTIVE_TERMS:
                raise SpecError(f"objective.weights.{term}", "is not an objective", f"use one of {list(OBJECTIVE_TERMS)}")
            if weight < 0:
                raise SpecError(f"objective.weights.{term}", f"must not be negative (got {weight})", "give a weight of 0 or more")
        if not any(weight > 0 for weight in objective.weights.values()):
            raise SpecError("objective.weights", "are all zero", "give at least one term a positive weight")
    for term, bound in objective.bounds.items():
        if term not in OBJECTIVE_TERMS:
            raise SpecError(f"objective.bounds.{term}", "is not an objective", f"use one of {list(OBJECTIVE_TERMS)}")
        if term == kind.value:
            raise SpecError(f"objective.bounds.{term}", f"bounds the objective being lowered (kind {kind.value})", "bound the other objectives, or lower another kind")
        if bound <= 0:
            raise SpecError(f"objective.bounds.{term}", f"must be positive (got {bound})", f"give an upper bound in {OBJECTIVE_UNITS[term]}")


def _check_floating_base(base: BaseSpec) -> None:
    if base.type != "floating":
        return
    for field in ("length", "width", "height", "mass"):
        value = getattr(base, field)
        if value is None or value <= 0:
            raise SpecError(f"base.{field}", "a floating base needs a positive value", "give the body's size in m and mass in kg")
    if (base.com is None) != (base.inertia is None):
        raise SpecError("base.com" if base.com is None else "base.inertia", "is missing", "explicit base inertia needs com and inertia together")
    if base.inertia is not None:
        _check_physical_inertia(base.inertia, "base.inertia")
    if not 0 < base.pitch_limit_deg < 90:
        raise SpecError("base.pitch_limit_deg", f"{base.pitch_limit_deg} is not in (0, 90)", "use e.g. 80")


def _check_task(spec: Spec, task: TaskSpec, prefix: str, ee_names: list[str]) -> None:
    if task.duration <= 0:
        raise SpecError(f"{prefix}.duration", f"must be positive (got {task.duration})", "give the duration in seconds")
    for name, rows in task.targets.items():
        if name not in ee_names:
            raise SpecError(f"{prefix}.targets.{name}", "names an unknown end effector", f"use one of {ee_names}")
        if len(rows) != task.frames:
            raise SpecError(f"{prefix}.targets.{name}", f"has {len(rows)} positions for {task.frames} frames", "give one position per frame")
        for k, row in enumerate(rows):
            for value in row:
                if abs(value) > PLAUSIBLE_LENGTH_M:
                    warnings.warn(f"{prefix}.targets.{name}[{k}] = {list(row)} m looks too large: positions are in metres", SpecWarning, stacklevel=2)
                    break
    if not 0 <= task.collocation <= MAX_COLLOCATION:
        raise SpecError(f"{prefix}.collocation", f"{task.collocation} is not in [0, {MAX_COLLOCATION}]", "give the number of interior collocation points per interval, e.g. 3")
    if task.swing_clearance < 0:
        raise SpecError(f"{prefix}.swing_clearance", f"must be at least 0 (got {task.swing_clearance})", "give a height in m, e.g. 0.01")
    if task.swing_clearance > PLAUSIBLE_LENGTH_M:
        warnings.warn(f"{prefix}.swing_clearance = {task.swing_clearance} m looks too large: heights are in metres", SpecWarning, stacklevel=2)
    if task.swing_approach_jerk < 0:
        raise SpecError(f"{prefix}.swing_approach_jerk", f"must be at least 0 (got {task.swing_approach_jerk})", "give a jerk in m/s^3, e.g. 10, or 0 for no approach funnel")
    if task.swing_approach_jerk > PLAUSIBLE_APPROACH_JERK:
        warnings.warn(f"{prefix}.swing_approach_jerk = {task.swing_approach_jerk} m/s^3 looks too large: jerks are in m/s^3", SpecWarning, stacklevel=2)
    joints = len(coordinate_links(spec))
    if task.initial_pose_deg is not None and len(task.initial_pose_deg) != joints:
        raise SpecError(f"{prefix}.initial_pose_deg", f"has {len(task.initial_pose_deg)} angles for {joints} joints", "give one angle per joint (none for a mimic joint)")
    _check_legged(spec, task, prefix, ee_names)


def _check_legged(spec: Spec, task: TaskSpec, prefix: str, ee_names: list[str]) -> None:
    if spec.base.type == "floating":
        if task.gait is None and task.plan_file is None and task.base_position is None:
            raise SpecError(f"{prefix}.base_position", "a floating base needs a planned base trajectory", "give base_position (and base_rpy_deg), a gait or a plan_file")
    else:
        if task.base_position is not None or task.base_rpy_deg is not None:
            raise SpecError(f"{prefix}.base_position", "is only for a floating base", "remove it or set base.type: floating")
        # A roll, and balancing (com_margin), move the body: a fixed base cannot.
        if task.gait is not None and task.gait.type == "roll":
            raise SpecError(f"{prefix}.gait", "a roll gait needs a floating base", "set base.type: floating (with its size and mass)")
        if task.gait is not None and task.gait.com_margin is not None:
            raise SpecError(f"{prefix}.gait.com_margin", "balancing moves the base, and this base is fixed", "remove com_margin or set base.type: floating")
    for field in ("base_position", "base_rpy_deg"):
        rows = getattr(task, field)
        if rows is not None and len(rows) != task.frames:
            raise SpecError(f"{prefix}.{field}", f"has {len(rows)} rows for {task.frames} frames", "give one row per frame")
    for name, schedule in task.contacts.items():
        if name not in ee_names:
            raise SpecError(f"{prefix}.contacts.{name}", "names an unknown end effector", f"use one of {ee_names}")
        if len(schedule) != task.frames or any(v not in (0, 1) for v in schedule):
            raise SpecError(f"{prefix}.contacts.{name}", f"needs {task.frames} entries of 0 (swing) or 1 (stance)", "give one per frame")
    if task.friction_coefficient <= 0:
        raise SpecError(f"{prefix}.friction_coefficient", f"must be positive (got {task.friction_coefficient})", "use e.g. 0.8")
    if task.plan_scale is not None and any(lo > hi or lo <= 0 for lo, hi in zip(task.plan_scale.lower, task.plan_scale.upper)):
        raise SpecError(f"{prefix}.plan_scale", "needs 0 < lower <= upper for each axis", "fix the bounds")
    if isinstance(task.gait, RollGaitSpec):
        _check_roll_gait(task, prefix, ee_names)
    elif task.gait is not None and not task.gait.footholds:
        gait = task.gait
        if gait.feet is None or len(gait.feet) != 4 or gait.body_length is None or gait.stance_width is None:
            raise SpecError(f"{prefix}.gait.footholds", "is missing", "give footholds, or feet [front-left, front-right, hind-left, hind-right] with body_length and stance_width")
        half_length, half_width = gait.body_length / 2, gait.stance_width / 2
        signs = [(1, 1), (1, -1), (-1, 1), (-1, -1)]
        gait.footholds = {foot: (sx * half_length, sy * half_width) for foot, (sx, sy) in zip(gait.feet, signs)}
    if isinstance(task.gait, GaitSpec):
        if len(task.gait.footholds) < (2 if task.gait.type == "trot" else 1):
            raise SpecError(f"{prefix}.gait.footholds", f"a {task.gait.type} needs {'two feet or more (diagonal pairs swing together)' if task.gait.type == 'trot' else 'a foot'}, got {len(task.gait.footholds)}", "give a foothold per foot")
        if task.gait.com_margin is not None and task.gait.com_margin < 0:
            raise SpecError(f"{prefix}.gait.com_margin", f"must be at least 0 (got {task.gait.com_margin})", "give a distance in m, e.g. 0.015")
        if task.gait.step_length < 0 or task.gait.swing_height <= 0 or task.gait.base_height <= 0:
            raise SpecError(f"{prefix}.gait", "needs step_length >= 0, swing_height > 0 and base_height > 0", "fix the gait (m)")
        for name in task.gait.footholds:
            if name not in ee_names:
                raise SpecError(f"{prefix}.gait.footholds.{name}", "names an unknown end effector", f"use one of {ee_names}")
        if task.gait.order is not None and sorted(task.gait.order) != sorted(task.gait.footholds):
            raise SpecError(f"{prefix}.gait.order", "must list every foot of footholds once", "fix the swing order")
    if sum(x is not None for x in (task.gait, task.plan_file)) > 1:
        raise SpecError(f"{prefix}.gait", "a task takes either a gait or a plan_file", "remove one")


def inertia_matrix(entries) -> np.ndarray:
    """The symmetric tensor of [ixx, iyy, izz, ixy, ixz, iyz] (URDF's entries, not products of inertia)."""
    ixx, iyy, izz, ixy, ixz, iyz = entries
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]], dtype=float)


def _check_physical_inertia(entries, where: str) -> None:
    moments = np.linalg.eigvalsh(inertia_matrix(entries))
    scale = max(abs(moments).max(), 1e-300)
    if moments[0] < -1e-12 * scale or moments[0] + moments[1] < moments[2] * (1 - 1e-9):
        raise SpecError(where, f"is not a rigid body's inertia (principal moments {moments.round(12).tolist()})", "give [ixx, iyy, izz, ixy, ixz, iyz] about the com: positive, each principal moment at most the sum of the other two")


def _check_roll_gait(task: TaskSpec, prefix: str, ee_names: list[str]) -> None:
    gait, where = task.gait, f"{prefix}.gait"
    if len(gait.feet) != 4:
        raise SpecError(f"{where}.feet", f"names {len(gait.feet)} feet, but a rolling tetrahedron has four vertices", "list four feet: [edge foot at +x, edge foot at -x, back foot, top foot]")
    for name in gait.feet:
        if name not in ee_names:
            raise SpecError(f"{where}.feet", f"names an unknown end effector '{shown(name)}'", f"use four of {ee_names}")
    if len(set(gait.feet)) != 4:
        raise SpecError(f"{where}.feet", "names a foot twice", "list four different feet")
    for field in ("edge_length", "base_height"):
        if getattr(gait, field) <= 0:
            raise SpecError(f"{where}.{field}", f"must be positive (got {getattr(gait, field)})", "give a length in m")
    if not 0 <= gait.four_foot_support < 1:
        raise SpecError(f"{where}.four_foot_support", f"{gait.four_foot_support} is not in [0, 1)", "give the share of the cycle with four feet down, e.g. 0.43")
    if gait.com_margin < 0:
        raise SpecError(f"{where}.com_margin", f"must be at least 0 (got {gait.com_margin})", "give a distance in m, e.g. 0.015")
    # The top foot swings strictly inside [0, landing]: it needs a frame there (and the back foot one at the end).
    landing = (1 - gait.four_foot_support) / 2
    if landing * (task.frames - 1) <= 1 + 1e-9:
        needed = int(np.floor(1 / landing + 1e-9)) + 2
        raise SpecError(f"{prefix}.frames", f"{task.frames} frames leave the top foot no frame in the air before it lands", f"use at least {needed} frames or a smaller four_foot_support")


def _check_link_inertia(spec: Spec, link: LinkSpec, where: str) -> None:
    """Exactly one of density (a box) or explicit mass, com and inertia; a physical tensor."""
    explicit = {field: getattr(link, field) for field in ("mass", "com", "inertia")}
    if link.density is not None:
        given = [field for field, value in explicit.items() if value is not None]
        if given:
            raise SpecError(f"{where}.{given[0]}", "is given together with density", "give either density (a box) or mass, com and inertia")
        if link.density <= 0:
            raise SpecError(f"{where}.density", f"must be positive (got {link.density})", "give a positive SI value")
        if link.density > PLAUSIBLE_DENSITY:
            warnings.warn(f"{where}.density = {link.density} kg/m^3 is implausibly high: density is in kg/m^3", SpecWarning, stacklevel=3)
        if link.inertia_scaling != "kept" or link.inertia_length is not None:
            raise SpecError(f"{where}.inertia_scaling", "is only for explicit mass, com and inertia", "remove it (a box from density always follows its length)")
        return
    missing = [field for field, value in explicit.items() if value is None]
    if len(missing) == 3:
        raise SpecError(f"{where}.density", "is missing", "give density (a box), or mass, com and inertia")
    if missing:
        raise SpecError(f"{where}.{missing[0]}", "is missing", "explicit inertia needs mass, com and inertia together")
    if link.mass <= 0:
        raise SpecError(f"{where}.mass", f"must be positive (got {link.mass})", "give the link's mass in kg")
    if link.mass > PLAUSIBLE_MASS_KG:
        warnings.warn(f"{where}.mass = {link.mass} kg looks too large: masses are in kg", SpecWarning, stacklevel=3)
    _check_physical_inertia(link.inertia, f"{where}.inertia")
    if link.inertia_length is None and link.inertia_scaling == "box":
        link.inertia_length = _value(spec, link.length)  # recorded, so a spec written later keeps it
    elif link.inertia_length is not None and link.inertia_length <= 0:
        raise SpecError(f"{where}.inertia_length", f"must be positive (got {link.inertia_length})", "give the length (m) the inertia was measured at")


def _check_fourbar(spec: Spec, act: FourBarActuatorSpec, where: str, joint_names, scalar, point) -> None:
    if act.joint not in joint_names:
        raise SpecError(f"{where}.joint", f"unknown joint '{shown(act.joint)}'", f"use one of {joint_names}")
    link = spec.links[joint_names.index(act.joint)]
    point(act.servo, f"{where}.servo")
    point(act.rocker, f"{where}.rocker")
    if act.servo.link != link.parent:
        raise SpecError(f"{where}.servo.link", f"'{shown(act.servo.link)}' is not in the loop of {act.joint}", f"mount the servo on '{shown(link.parent)}', the joint's parent link")
    if act.rocker.link != link.name:
        raise SpecError(f"{where}.rocker.link", f"'{shown(act.rocker.link)}' is not in the loop of {act.joint}", f"put the passive joint on '{shown(link.name)}', the joint's child link")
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
    if isinstance(value, str):
        sign, name, constant = parameter_reference(value, spec.parameters)
        return sign * spec.parameters[name].value + constant
    return float(value)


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
