"""The 3-D scene of a run as plain numbers: per frame, the primitives that draw each design.

A primitive is a box (a link or a floating base body), a mesh (a link's visual mesh, from an
imported URDF, drawn instead of its box), a rod (a cylinder between two points: a
linear actuator, its horns, a four-bar's crank, coupler and rocker arm, a servo along its axis),
a marker (a sphere: joints, payloads, end effectors, targets) or an arrow (a contact force).
Every position is in world coordinates, from the Robot's own symbolic kinematics (`_link_poses`,
`base_pose`, `point_in_world`, `fourbar_points`) through one CasADi function, so nothing here
re-implements kinematics. The viewer (view/viewer.py) and the static picture (picture.py)
draw these; tests check them without a browser.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import casadi as ca
import numpy as np

from comorph.export.visuals import PlacedMesh, placed_meshes
from comorph.model.robot import Robot
from comorph.problem.problem import CoDesignProblem
from comorph.record.run_points import load_run_points
from comorph.solve.options import effort_text
from comorph.spec import FourBarActuatorSpec, LinearActuatorSpec

# Box corners in units of its size, centred: the eight sign combinations.
_CORNERS = np.array([(x, y, z) for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])


@dataclass(frozen=True)
class Box:
    name: str  # "link:<link>" or "base:<base>"
    centre: np.ndarray  # (3,) world
    rotation: np.ndarray  # (3, 3): the box's axes in world (columns)
    size: np.ndarray  # (3,) along its own x, y, z

    def corners(self) -> np.ndarray:
        return self.centre + (_CORNERS * self.size) @ self.rotation.T


@dataclass(frozen=True)
class Mesh:
    name: str  # "mesh:<link>" (or "mesh:<base>")
    file: Path  # STL, OBJ or DAE (comorph.export.visuals.mesh_triangles reads it)
    scale: np.ndarray  # (3,) of the file's vertices
    position: np.ndarray  # (3,) world, of the mesh's origin
    rotation: np.ndarray  # (3, 3): the mesh's axes in world (columns)


@dataclass(frozen=True)
class Rod:
    name: str  # "actuator:", "horn:", "crank:", "coupler:", "rocker:" or "servo:" + a name
    start: np.ndarray  # (3,) world
    end: np.ndarray
    radius: float
    load: float | None = None  # actuators and servos: |force| over the scene's load scale (the largest peak shown), in [0, 1]

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.end - self.start))


@dataclass(frozen=True)
class Marker:
    name: str  # "joint:", "payload:", "end_effector:" or "target:" + a name
    position: np.ndarray  # (3,) world
    radius: float


@dataclass(frozen=True)
class Arrow:
    name: str  # "contact:<foot>"
    start: np.ndarray  # the foot
    end: np.ndarray  # start + force * the scene's force scale (m per N)
    force: np.ndarray  # (3,) N, world


@dataclass(frozen=True)
class Primitives:
    """Everything drawn of one design in one pose."""

    boxes: list[Box] = field(default_factory=list)
    meshes: list[Mesh] = field(default_factory=list)
    rods: list[Rod] = field(default_factory=list)
    markers: list[Marker] = field(default_factory=list)
    arrows: list[Arrow] = field(default_factory=list)

    def all(self) -> list[Box | Mesh | Rod | Marker | Arrow]:
        return [*self.boxes, *self.meshes, *self.rods, *self.markers, *self.arrows]

    def of_kind(self, kind: str) -> list[Box | Mesh | Rod | Marker | Arrow]:
        """The primitives whose name starts with `kind:` (for example "actuator")."""
        return [p for p in self.all() if p.name.split(":", 1)[0] == kind]

    def points(self) -> np.ndarray:
        """(n, 3) every point that bounds the drawing (box corners, rod ends, markers, arrows)."""
        parts = [np.zeros((0, 3))]
        parts += [b.corners() for b in self.boxes]
        parts += [m.position[None] for m in self.meshes]
        parts += [np.stack([r.start, r.end]) for r in self.rods]
        parts += [m.position[None] for m in self.markers]
        parts += [np.stack([a.start, a.end]) for a in self.arrows]
        return np.concatenate(parts)


def columns(points: list[ca.SX]) -> ca.SX:
    """World points as the columns of one 3 x n SX (3 x 0 for none)."""
    return ca.horzcat(*points) if points else ca.SX(3, 0)


def horn_foot(robot: Robot, point) -> ca.SX:
    """Where an attachment point's horn meets its link's axis: the point with y = z = 0 locally."""
    local = robot.local_point(point.link, point.anchor, point.offset)
    if point.link == robot.spec.base.name:
        R_WL, p_WL = robot.base_pose  # identity for a fixed base
    else:
        R_WL, p_WL = robot._link_poses[robot.link_names.index(point.link)]
    return p_WL + R_WL @ ca.vertcat(local[0], 0, 0)


@lru_cache(maxsize=8)
def pose_function(robot: Robot) -> ca.Function:
    """(q, p) -> link rotations (3 x 3n) and origins, base rotation and origin, link lengths,
    linear-actuator ends and their horn feet, four-bar points, payloads and end effectors."""
    spec = robot.spec
    rotations = [R for R, _ in robot._link_poses]
    origins = [p for _, p in robot._link_poses]
    lengths = [robot.link_length(link.name) for link in spec.links]
    linear = [a for a in spec.actuators if isinstance(a, LinearActuatorSpec)]
    ends = [robot.point_in_world(p.link, p.anchor, p.offset) for a in linear for p in (a.attach_from, a.attach_to)]
    feet = [horn_foot(robot, p) for a in linear for p in (a.attach_from, a.attach_to)]
    payloads = [robot.point_in_world(m.link, m.anchor, m.offset) for m in spec.payloads]
    effectors = [robot.point_in_world(e.link, e.anchor, e.offset) for e in spec.end_effectors]
    base_R, base_p = robot.base_pose
    outputs = [
        ca.horzcat(*rotations), columns(origins), base_R, base_p, ca.vertcat(*lengths),
        columns(ends), columns(feet), robot.fourbar_points(robot.q, robot.p), columns(payloads), columns(effectors),
    ]
    names = ["link_rotations", "link_origins", "base_rotation", "base_origin", "link_lengths", "attach", "horn_feet", "fourbar", "payloads", "effectors"]
    return ca.Function("scene_pose", [robot.q, robot.p], outputs, ["q", "p"], names)


@lru_cache(maxsize=16)
def design_meshes(robot: Robot, design: tuple[float, ...]) -> list[PlacedMesh]:
    """The spec's visual meshes in their link frames at a design (once per design, not per frame)."""
    return placed_meshes(robot, np.array(design))


@dataclass(frozen=True)
class Sizes:
    """Radii of rods and markers, from the links' cross-sections so every robot looks alike."""

    thickness: float  # median of the links' smaller cross-section side

    @classmethod
    def of(cls, robot: Robot) -> Sizes:
        return cls(float(np.median([min(link.width, link.height) for link in robot.spec.links])))

    @property
    def actuator(self) -> float:
        return 0.3 * self.thickness

    @property
    def horn(self) -> float:
        return 0.12 * self.thickness

    @property
    def bar(self) -> float:
        return 0.25 * self.thickness

    @property
    def servo(self) -> float:
        return 0.6 * self.thickness

    @property
    def joint(self) -> float:
        return 0.35 * self.thickness

    @property
    def payload(self) -> float:
        return 0.7 * self.thickness

    @property
    def effector(self) -> float:
        return 0.3 * self.thickness


def pose_primitives(robot: Robot, q: np.ndarray, design: np.ndarray, loads: np.ndarray | None = None) -> Primitives:
    """The primitives of one design in pose q; `loads` (per actuator, spec order) colours the
    actuators and servos."""
    spec, sizes = robot.spec, Sizes.of(robot)
    out = pose_function(robot)(np.asarray(q, float), np.asarray(design, float))
    rotations, origins, base_R, base_p, lengths, attach, feet, fourbar, payloads, effectors = (v.full() for v in out)
    n = len(spec.links)
    rotations = [rotations[:, 3 * i : 3 * i + 3] for i in range(n)]
    origins, attach, feet, fourbar = origins.T, attach.T, feet.T, fourbar.T
    lengths = lengths.ravel()
    load = (lambda k: None) if loads is None else (lambda k: float(loads[k]))
    result = Primitives()

    if robot.floating:
        base = spec.base
        result.boxes.append(Box(f"base:{base.name}", base_p.ravel(), base_R, np.array([base.length, base.width, base.height], float)))
    for i, link in enumerate(spec.links):
        # A link's box runs along its local x from the joint to x = length, centred in y and z.
        centre = origins[i] + rotations[i][:, 0] * lengths[i] / 2
        result.boxes.append(Box(f"link:{link.name}", centre, rotations[i], np.array([lengths[i], link.width, link.height])))
        result.markers.append(Marker(f"joint:{link.joint.name}", origins[i], sizes.joint))

    servo_length = 2.5 * sizes.servo
    linear_k = fourbar_k = 0
    for k, act in enumerate(spec.actuators):
        if isinstance(act, LinearActuatorSpec):
            start, end = attach[2 * linear_k], attach[2 * linear_k + 1]
            result.rods.append(Rod(f"actuator:{act.name}", start, end, sizes.actuator, load(k)))
            for point, foot in ((start, feet[2 * linear_k]), (end, feet[2 * linear_k + 1])):
                result.rods.append(Rod(f"horn:{act.name}", foot, point, sizes.horn))
            linear_k += 1
            continue
        j = robot.joint_names.index(act.joint)
        axis = rotations[j] @ robot.joint_axis[j]  # the joint's axis in world (the turn keeps it)
        if isinstance(act, FourBarActuatorSpec):
            servo, tip, rocker, joint = fourbar[4 * fourbar_k : 4 * fourbar_k + 4]
            result.rods.append(Rod(f"crank:{act.name}", servo, tip, sizes.bar))
            result.rods.append(Rod(f"coupler:{act.name}", tip, rocker, sizes.bar))
            result.rods.append(Rod(f"rocker:{act.name}", joint, rocker, sizes.bar))
            fourbar_k += 1
        else:
            servo = origins[j]
        result.rods.append(Rod(f"servo:{act.name}", servo - axis * servo_length / 2, servo + axis * servo_length / 2, sizes.servo, load(k)))

    poses = {spec.base.name: (base_R, base_p.ravel())} | {link.name: (rotations[i], origins[i]) for i, link in enumerate(spec.links)}
    for mesh in design_meshes(robot, tuple(np.asarray(design, float))):
        R_WL, p_WL = poses[mesh.link]
        result.meshes.append(Mesh(f"mesh:{mesh.link}", mesh.file, mesh.scale, p_WL + R_WL @ mesh.position, R_WL @ mesh.rotation))

    for m, payload in zip(spec.payloads, payloads.T):
        result.markers.append(Marker(f"payload:{m.name}", payload, sizes.payload))
    for e, effector in zip(spec.end_effectors, effectors.T):
        result.markers.append(Marker(f"end_effector:{e.name}", effector, sizes.effector))
    return result


@dataclass(frozen=True)
class MotionScene:
    """One design and its motion, frame by frame."""

    label: str  # "initial", "optimised"
    times: np.ndarray  # (frames,) s
    frames: list[Primitives]
    targets: np.ndarray  # (frames, n_targets, 3): the (scaled) end-effector targets
    target_names: list[str]
    frame_peaks: list[tuple[float, str]]  # per frame: the largest |force| and its actuator
    peak: float  # over the whole motion
    peak_actuator: str
    peak_frame: int
    units: dict[str, str]  # actuator -> "N" (linear) or "N m" (servos)
    load_scale: float  # the force drawn darkest: the largest peak of all motions of the scene

    def peak_text(self, frame: int | None = None) -> str:
        value, name = (self.peak, self.peak_actuator) if frame is None else self.frame_peaks[frame]
        return f"{effort_text(value, self.units[name])} ({name})"


def motion_scene(problem: CoDesignProblem, x: np.ndarray, label: str, force_scale: float, load_scale: float | None = None) -> MotionScene:
    """The scene of point x of the problem; contact arrows are force_scale m per N, actuators are
    coloured by |force| / load_scale (default: this motion's own peak)."""
    robot, layout, plan = problem.robot, problem.layout, problem.plan
    # Forces at the frame nodes for the frames drawn; the peak over every node (collocation points too).
    frame_nodes = problem.transcription.node_of_frame
    design, q, all_tau = layout.design(x), layout.q(x), np.abs(layout.tau(x))
    tau = all_tau[frame_nodes]
    peak = float(all_tau.max(initial=0.0))
    load_scale = peak if load_scale is None else float(load_scale)
    loads = tau / load_scale if load_scale > 0 else np.zeros_like(tau)
    forces, stance = layout.contact_forces(x)[frame_nodes], layout.stance[frame_nodes]
    feet = [robot.end_effector_names.index(name) for name in plan.contact_names]
    frames = []
    for i in range(plan.frames):
        primitives = pose_primitives(robot, q[i], design, loads[i])
        effectors = [m.position for m in primitives.of_kind("end_effector")]
        for c, (name, e) in enumerate(zip(plan.contact_names, feet)):
            if stance[i, c]:  # a swing foot carries no force and gets no arrow
                primitives.arrows.append(Arrow(f"contact:{name}", effectors[e], effectors[e] + force_scale * forces[i, c], forces[i, c].copy()))
        frames.append(primitives)
    # The tracked targets, scaled by the plan scale kappa as the tracking residuals do.
    names = list(plan.targets)
    targets = np.stack([plan.targets[n] for n in names], axis=1) * layout.kappa(x) if names else np.zeros((plan.frames, 0, 3))
    units = {a.name: a.unit for a in robot.actuators}
    frame_peaks = [(float(tau[i].max()), robot.actuator_names[int(tau[i].argmax())]) for i in range(plan.frames)]
    peak_node, peak_k = np.unravel_index(np.argmax(all_tau), all_tau.shape)
    return MotionScene(label, plan.times, frames, targets, names, frame_peaks, peak, robot.actuator_names[peak_k], problem.nearest_frame(int(peak_node)), units, load_scale)


@dataclass(frozen=True)
class Scene:
    """The motions side by side: motion k is drawn translated by offsets[k]."""

    name: str
    motions: list[MotionScene]
    offsets: list[np.ndarray]  # (3,) per motion
    force_scale: float  # m of arrow per N of contact force
    thickness: float  # the links' typical cross-section (m), to size what the scene adds
    up: np.ndarray  # unit, against gravity
    camera_position: np.ndarray  # a view that shows every motion
    camera_look_at: np.ndarray


def _up(robot: Robot) -> np.ndarray:
    g = robot.gravity
    return -g / np.linalg.norm(g) if np.linalg.norm(g) > 0 else np.array([0.0, 0.0, 1.0])


def _horizontal_basis(up: np.ndarray) -> np.ndarray:
    """Two unit vectors orthogonal to up (rows): the world axes least along up, made orthogonal."""
    axes = []
    for k in np.argsort(np.abs(up))[:2]:
        v = np.eye(3)[k] - (np.eye(3)[k] @ up) * up
        for a in axes:
            v = v - (v @ a) * a
        axes.append(v / np.linalg.norm(v))
    return np.array(axes)


def side_direction(robot: Robot, swept: np.ndarray, first_pose: Primitives) -> np.ndarray:
    """The direction to place the designs side by side.

    A fixed-base arm is placed along its own plane (normal to its dominant joint axis), so both
    are seen face on; a legged robot one after the other along its travel (the horizontal
    direction in which its motion spans most), so both are seen from the side, legs in profile."""
    up = _up(robot)
    if not robot.floating:
        links = first_pose.of_kind("link")  # in spec order
        axes = np.array([box.rotation @ robot.joint_axis[i] for i, box in enumerate(links)])
        normal = np.linalg.eigh(axes.T @ axes)[1][:, -1]
        side = np.cross(normal, up)
        if np.linalg.norm(side) > 0.3:  # not turning about the vertical
            side = side / np.linalg.norm(side)
            return side * np.sign(side[np.argmax(np.abs(side))])
    horizontal = _horizontal_basis(up)
    spans = np.ptp(swept @ horizontal.T, axis=0)
    return horizontal[int(np.argmax(spans))]


def build_scene(problem: CoDesignProblem, points: dict[str, np.ndarray], name: str | None = None, side_by_side: bool = True) -> Scene:
    """The scene of several points of one problem (label -> x), side by side in label order, or
    one over the other (`side_by_side=False`: the editor's ghost under the current design)."""
    robot = problem.robot
    max_force = max((float(np.linalg.norm(problem.layout.contact_forces(x), axis=-1).max(initial=0.0)) for x in points.values()), default=0.0)
    x_first = next(iter(points.values()))
    first_pose = pose_primitives(robot, problem.layout.q(x_first)[0], problem.layout.design(x_first))
    size = float(np.linalg.norm(np.ptp(first_pose.points(), axis=0)))
    # The largest contact force is drawn 40 % as long as the robot is big.
    force_scale = 0.4 * size / max_force if max_force > 0 else 0.0
    # One colour scale for every design shown: a 104 N peak is paler than a 724 N one.
    load_scale = max(problem.peak_actuator_force(x) for x in points.values())
    motions = [motion_scene(problem, x, label, force_scale, load_scale) for label, x in points.items()]
    swept = [np.concatenate([f.points() for f in m.frames] + [m.targets.reshape(-1, 3)]) for m in motions]
    side = side_direction(robot, swept[0], first_pose)
    spans = [(s @ side).min() for s in swept], [(s @ side).max() for s in swept]
    gap = 0.25 * max(hi - lo for lo, hi in zip(*spans))
    offsets, shift = [], 0.0
    for k in range(len(motions)):
        if k and side_by_side:  # motion k starts `gap` after where motion k-1 ends
            shift = spans[1][k - 1] + shift + gap - spans[0][k]
        offsets.append(side * shift)
    everything = np.concatenate([s + o for s, o in zip(swept, offsets)])
    low, high = everything.min(axis=0), everything.max(axis=0)
    look_at = (low + high) / 2
    up = _up(robot)
    forward = np.cross(up, side)  # horizontal, across the row of designs
    # One robot in view (the designs drawn over each other) stands back further than a row of them.
    distance = (0.7 if side_by_side else 1.2) * float(np.linalg.norm(high - low)) + 1e-3
    # Both seen from across the row: an arm face on, a legged robot from its side and a little
    # above, so its legs show in profile and its feet on the ground.
    direction = -forward + (0.3 if robot.floating else 0.15) * up
    camera = look_at + distance * direction / np.linalg.norm(direction)
    return Scene(name or robot.name, motions, offsets, force_scale, Sizes.of(robot).thickness, up, camera, look_at)


LABELS = {"initial": "initial", "final": "optimised"}


def run_scenes(directory) -> dict[str, Scene]:
    """The scene of a run directory's initial and final points, one per task of its problem."""
    run = load_run_points(directory)
    points = {LABELS[label]: x for label, x in run.points.items()}
    tasks = run.problem.task_problems
    return {name: build_scene(task, points, run.problem.robot.name if len(tasks) == 1 else f"{run.problem.robot.name}: {name}") for name, task in tasks.items()}
