"""A static picture of designs at one frame: link boxes, a floating base's body, linear actuators,
four-bar bars, payloads, end effectors and their targets, projected onto the plane that best shows
the robot.

All positions come from the Robot's own symbolic kinematics (`_link_poses`, `point_in_world`)
through one CasADi function, and the base body and four-bar bars from the 3-D scene's primitives
(view/scene.py); nothing here re-implements kinematics.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Polygon
from scipy.spatial import ConvexHull

from comorph.model.robot import Robot
from comorph.spec import LinearActuatorSpec
from comorph.view.scene import Box, Rod, columns, horn_foot, pose_primitives

# Box corners in units of (length, width, height): x from the joint to the end, y and z centred.
_CORNERS = np.array([(x, y, z) for x in (0.0, 1.0) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])


@lru_cache(maxsize=8)
def geometry_function(robot: Robot) -> ca.Function:
    """(q, p) -> world positions (3 x n each) of everything the picture draws."""
    spec = robot.spec
    origins, ends, corners, axes = [], [], [], []
    for i, link in enumerate(spec.links):
        R_WL, p_WL = robot._link_poses[i]
        size = ca.vertcat(robot.link_length(link.name), link.width, link.height)
        origins.append(p_WL)
        ends.append(robot.point_in_world(link.name, "end", (0.0, 0.0, 0.0)))
        corners += [p_WL + R_WL @ (ca.DM(c) * size) for c in _CORNERS]
        axes.append(R_WL @ ca.DM(robot.joint_axis[i]))
    linear = [a for a in spec.actuators if isinstance(a, LinearActuatorSpec)]
    attach_from = [robot.point_in_world(a.attach_from.link, a.attach_from.anchor, a.attach_from.offset) for a in linear]
    attach_to = [robot.point_in_world(a.attach_to.link, a.attach_to.anchor, a.attach_to.offset) for a in linear]
    horns = [horn_foot(robot, end) for a in linear for end in (a.attach_from, a.attach_to)]
    payloads = [robot.point_in_world(m.link, m.anchor, m.offset) for m in spec.payloads]
    effectors = [robot.point_in_world(e.link, e.anchor, e.offset) for e in spec.end_effectors]
    names = ["link_origins", "link_ends", "link_corners", "joint_axes", "attach_from", "attach_to", "horn_feet", "payloads", "end_effectors"]
    outputs = [columns(v) for v in (origins, ends, corners, axes, attach_from, attach_to, horns, payloads, effectors)]
    return ca.Function("picture_geometry", [robot.q, robot.p], outputs, ["q", "p"], names)


@dataclass(frozen=True)
class RobotGeometry:
    """World positions (rows are points, SI units) of one design in one pose."""

    link_names: list[str]
    link_origins: np.ndarray  # (n, 3): each link's joint
    link_ends: np.ndarray  # (n, 3): x = length on each link
    link_corners: np.ndarray  # (n, 8, 3): the box of each link
    joint_axes: np.ndarray  # (n, 3): unit joint axes in world
    servo_joints: list[int]  # joints driven by a rotary servo
    actuator_names: list[str]  # linear actuators, spec order
    attach_from: np.ndarray  # (k, 3)
    attach_to: np.ndarray  # (k, 3)
    horn_feet: np.ndarray  # (k, 2, 3): the feet on their links' axes of attach_from and attach_to
    payloads: np.ndarray  # (m, 3)
    end_effectors: np.ndarray  # (e, 3)
    base_box: Box | None  # a floating base's body
    bars: list[Rod]  # four-bars: crank, coupler and rocker arm of each

    def points(self) -> np.ndarray:
        """(n, 3) every point the picture draws, for its extent."""
        parts = [self.link_corners.reshape(-1, 3), self.attach_from, self.attach_to, self.payloads, self.end_effectors]
        parts += [self.base_box.corners()] if self.base_box is not None else []
        parts += [np.stack([bar.start, bar.end]) for bar in self.bars]
        return np.concatenate(parts)


def robot_geometry(robot: Robot, q: np.ndarray, design: np.ndarray) -> RobotGeometry:
    values = [v.full().T for v in geometry_function(robot)(np.asarray(q, float), np.asarray(design, float))]
    origins, ends, corners, axes, attach_from, attach_to, horns, payloads, effectors = values
    # The scene's primitives only for what the picture's own function does not give: a floating
    # body's box and the four-bar bars.
    scene = pose_primitives(robot, q, design) if robot.floating or robot.fourbar_indices else None
    return RobotGeometry(
        link_names=list(robot.link_names),
        link_origins=origins,
        link_ends=ends,
        link_corners=corners.reshape(len(robot.link_names), len(_CORNERS), 3),
        joint_axes=axes,
        servo_joints=[robot.coordinate_link[a.joint_index - robot.n_base] for a in robot.actuators if a.kind == "rotary"],  # link indices
        actuator_names=[a.name for a in robot.spec.actuators if isinstance(a, LinearActuatorSpec)],
        attach_from=attach_from,
        attach_to=attach_to,
        horn_feet=horns.reshape(len(attach_from), 2, 3),
        payloads=payloads,
        end_effectors=effectors,
        base_box=next(iter(scene.of_kind("base")), None) if scene else None,
        bars=[rod for rod in scene.rods if rod.name.split(":")[0] in ("crank", "coupler", "rocker")] if scene else [],
    )


@dataclass(frozen=True)
class Projection:
    """An orthographic view: world points -> (right, up) coordinates on the picture plane."""

    right: np.ndarray  # unit, world
    up: np.ndarray  # unit, world, orthogonal to right
    view: np.ndarray  # unit, world: the direction the viewer looks along (right x up = -view)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        return np.asarray(points) @ np.stack([self.right, self.up], axis=1)

    def depth(self, points: np.ndarray) -> np.ndarray:
        """Distance along the view direction: larger is farther from the viewer."""
        return np.asarray(points) @ self.view


def best_projection(geometry: RobotGeometry, gravity: np.ndarray) -> Projection:
    """The plane normal to the dominant joint axis (a planar arm's own plane), drawn with "up"
    against gravity where possible.

    The dominant axis is the principal direction of the world joint axes; its sign is chosen so
    that its largest component is positive, which shows the usual x-z view of an arm turning
    about +-y with x to the right and z up."""
    axes = geometry.joint_axes
    normal = np.linalg.eigh(axes.T @ axes)[1][:, -1]
    normal = normal * np.sign(normal[np.argmax(np.abs(normal))])
    up = -np.asarray(gravity, float) if np.linalg.norm(gravity) > 0 else np.array([0.0, 0.0, 1.0])
    up = up / np.linalg.norm(up)
    if abs(up @ normal) > 0.95:  # looking along gravity: take the world axis least along the view
        up = np.eye(3)[np.argmin(np.abs(normal))]
    up = up - (up @ normal) * normal
    up = up / np.linalg.norm(up)
    right = np.cross(normal, up)
    return Projection(right=right, up=up, view=normal)


@dataclass(frozen=True)
class DrawnPoint:
    """One design and pose to draw, with a title."""

    title: str
    q: np.ndarray
    design: np.ndarray


def draw_robot(axes, geometry: RobotGeometry, projection: Projection, colour: str) -> None:
    """Draw one robot; every artist has a gid naming what it is ("link:link1", "actuator:a1", ...)."""
    if geometry.base_box is not None:  # the body behind its legs
        corners = projection(geometry.base_box.corners())
        hull = corners[ConvexHull(corners).vertices]
        axes.add_patch(Polygon(hull, closed=True, facecolor=colour, edgecolor="black", alpha=0.2, linewidth=1.0, hatch="//", gid=geometry.base_box.name))
    # Far links first, so nearer ones are drawn over them.
    order = np.argsort(-projection.depth(geometry.link_corners.mean(axis=1)))
    for i in order:
        name = geometry.link_names[i]
        corners = projection(geometry.link_corners[i])
        hull = corners[ConvexHull(corners).vertices]
        axes.add_patch(Polygon(hull, closed=True, facecolor=colour, edgecolor="black", alpha=0.35, linewidth=0.8, gid=f"box:{name}"))
        segment = projection(np.stack([geometry.link_origins[i], geometry.link_ends[i]]))
        axes.plot(segment[:, 0], segment[:, 1], color="black", linewidth=1.0, gid=f"link:{name}")
    joints = projection(geometry.link_origins)
    axes.plot(joints[:, 0], joints[:, 1], "o", color="white", markeredgecolor="black", markersize=5, gid="joints")
    for j in geometry.servo_joints:
        axes.plot(*joints[j], "o", color="tab:green", markeredgecolor="black", markersize=10, gid=f"servo:{geometry.link_names[j]}")
    for bar in geometry.bars:  # four-bars: the crank and coupler dark, the rocker arm on its link
        segment = projection(np.stack([bar.start, bar.end]))
        axes.plot(segment[:, 0], segment[:, 1], color="0.15", linewidth=2.2, solid_capstyle="round", marker="o", markersize=3, gid=bar.name)
        if bar.name.startswith("crank:"):  # the four-bar's servo turns the crank
            axes.plot(*segment[0], "o", color="tab:green", markeredgecolor="black", markersize=10, gid="servo:" + bar.name.split(":", 1)[1])
    for k, name in enumerate(geometry.actuator_names):
        segment = projection(np.stack([geometry.attach_from[k], geometry.attach_to[k]]))
        for end, foot in zip(segment, projection(geometry.horn_feet[k])):
            axes.plot([end[0], foot[0]], [end[1], foot[1]], color="0.35", linewidth=1.2, gid=f"horn:{name}")
        axes.plot(segment[:, 0], segment[:, 1], color="tab:gray", linewidth=4.0, solid_capstyle="round", gid=f"actuator:{name}")
        axes.plot(segment[:, 0], segment[:, 1], "o", color="0.35", markersize=3)
        axes.annotate(name, segment.mean(axis=0), fontsize=7, color="0.3", textcoords="offset points", xytext=(4, 4))
    if len(geometry.payloads):
        payloads = projection(geometry.payloads)
        axes.plot(payloads[:, 0], payloads[:, 1], "s", color="tab:purple", markersize=8, gid="payloads")
    if len(geometry.end_effectors):
        effectors = projection(geometry.end_effectors)
        axes.plot(effectors[:, 0], effectors[:, 1], "o", color="tab:red", markersize=5, gid="end_effectors")


def _draw_targets(axes, targets: dict[str, np.ndarray], frame: int, projection: Projection) -> None:
    for name, path in targets.items():
        path = projection(path)
        axes.plot(path[:, 0], path[:, 1], "x:", color="0.5", markersize=4, linewidth=0.8, gid=f"targets:{name}")
        axes.plot(*path[frame], "+", color="tab:red", markersize=14, markeredgewidth=1.5, gid=f"target:{name}")


def _axis_label(direction: np.ndarray) -> str:
    """'x (m)' for a world axis, else the direction the picture axis points along."""
    for k, name in enumerate("xyz"):
        if abs(abs(direction[k]) - 1.0) < 1e-9:
            return f"{'-' if direction[k] < 0 else ''}{name} (m)"
    return "m along (" + ", ".join(f"{v + 0.0:.2f}" for v in direction) + ")"


def _projected_extent(geometries: list[RobotGeometry], targets: dict[str, np.ndarray], projection: Projection) -> tuple[np.ndarray, np.ndarray]:
    points = [np.zeros((1, 3))]  # the base origin
    points += [g.points() for g in geometries]
    points += list(targets.values())
    extent = projection(np.concatenate(points))
    return extent.min(axis=0), extent.max(axis=0)


def picture_figure(robot: Robot, targets: dict[str, np.ndarray], points: list[DrawnPoint], frame: int, times: np.ndarray) -> Figure:
    """The points side by side at one frame, in one projection (chosen from the first point) and
    at one scale, so the designs compare by eye."""
    geometries = [robot_geometry(robot, p.q[frame], p.design) for p in points]
    projection = best_projection(geometries[0], robot.gravity)
    low, high = _projected_extent(geometries, targets, projection)
    margin = 0.06 * (high - low).max()
    figure = Figure(figsize=(4.6 * len(points), 4.8), layout="constrained")
    axes_list = figure.subplots(1, len(points), squeeze=False)[0]
    for axes, point, geometry, colour in zip(axes_list, points, geometries, ("tab:red", "tab:blue", "tab:orange", "tab:green")):
        _draw_targets(axes, targets, frame, projection)
        if not robot.floating:  # a fixed base sits at the world origin
            axes.plot(0.0, 0.0, "^", color="0.2", markersize=10, gid="base")
        draw_robot(axes, geometry, projection, colour)
        axes.set_title(point.title, fontsize=10)
        axes.set_xlim(low[0] - margin, high[0] + margin)
        axes.set_ylim(low[1] - margin, high[1] + margin)
        axes.set_aspect("equal")
        axes.set_xlabel(_axis_label(projection.right))
        axes.grid(True, linewidth=0.3)
    axes_list[0].set_ylabel(_axis_label(projection.up))
    figure.suptitle(f"{robot.name} at frame {frame} (t = {times[frame]:.3g} s)")
    return figure


def design_picture(robot: Robot, targets: dict[str, np.ndarray], times: list[float], before: dict, after: dict, frame: int | None = None) -> Figure:
    """Two point summaries of result.json (before and after) side by side at `frame` (default:
    the frame of the peak after)."""
    frame = after["peak_frame"] if frame is None else frame
    units = {a.name: a.unit for a in robot.actuators}
    points = []
    for label, point in (("initial", before), ("optimised", after)):
        design = np.array([point["design"][n] for n in robot.parameter_names])
        unit = units[point["peak_actuator"]]
        title = f"{label}: peak {point['peak_actuator_force']:.1f} {unit} ({point['peak_actuator']})"
        points.append(DrawnPoint(title, np.asarray(point["q"]), design))
    return picture_figure(robot, targets, points, frame, np.asarray(times))
