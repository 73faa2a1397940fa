"""MJCF (MuJoCo) of one design: nested bodies with explicit inertia, box geoms, hinge and slide joints, actuators.

- Each link is a body at its joint origin, turned by the joint's fixed rotation (`quat`), with an explicit
  `<inertial>` (mass, centre of mass, full inertia about it: box plus payloads) and a box geom.
- Geoms neither collide nor make contacts (contype = conaffinity = 0): comorph has no collisions,
  except the feet of a plan with contacts: each foot end effector is a small sphere (radius
  `FOOT_RADIUS`) centred on the foot point, and a ground plane, lowered by that radius below the
  planned stance height so a sphere touches it exactly when its foot is on the plan, has the task's
  friction coefficient (MuJoCo's default pyramidal cone, as comorph's friction pyramids).
- A floating base is a body with a `<freejoint>`: MuJoCo's qpos is (x, y, z, quaternion w x y z),
  its qvel the linear velocity of the base origin in world and the angular velocity in base axes
  (comorph.export.mujoco_state maps comorph's x, y, z, yaw, pitch, roll onto these).
- A rotary actuator is a `<motor>` on its hinge, a prismatic joint's motor a `<motor>` on its slide joint (a force). A linear actuator is a spatial tendon between two
  sites at its attachment points with a `<motor>` on the tendon (gear 1): MuJoCo's tendon length is
  the distance between the sites, its moment arm d(length)/dq is comorph's moment-arm column, and
  a positive control force acts along +d(length), i.e. extends the actuator, as comorph's positive
  force does. Controls are unlimited (comorph has no force limit); tests check both signs.
  Tendons have no length range: the stroke is a constraint of the plan, not an end stop, so a
  replay can report by how much a tracked motion would overrun it.
- A four-bar is the real linkage: a crank body hinged at the servo point on the parent link, a
  coupler body hinged at the crank tip, and an equality `<connect>` holding the coupler tip on the
  rocker point of the child link (two sites), all hinges about the loop's axis. The servo is a
  `<motor>` on the crank hinge, whose angle is comorph's servo angle (zero along `plane_u`). comorph's
  bars are massless; MuJoCo needs mass on a moving body, so each bar gets `BAR_MASS` (1 mg) with a
  tiny inertia. MuJoCo's loop constraint is soft, and the servo torque on a nearly massless crank
  opened it by 7 mm on the four-bar arm, so both linkage hinges carry an armature of
  `LINKAGE_ARMATURE` (a servo's rotor inertia seen through its gears is of this order or larger)
  and the constraint is made stiff (time constant two physics steps, impedance 0.9999): the loop
  then stays closed to about 1 micrometre. The armature's torque, I * (crank or coupler angular
  acceleration), is about 1e-4 of the servo torques of the bundled arm.
- A folded mimic joint is a joint of its own held at offset + multiplier * its master by an equality `<joint>`.
- End effectors are sites named `end_effector_<name>`.
- Visual meshes (a spec's `visual`, e.g. from an imported URDF), when asked for (`write_mjcf`
  does; the physics replay does not need them): a mesh asset per file (absolute path; a DAE,
  which MuJoCo cannot read, converted to STL by trimesh into `mesh_dir`), drawn by a geom that
  neither collides nor has mass (group 1), in place of the link's box, which stays in group 3.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from comorph.export.design_bodies import (
    DesignBodies,
    FourBarBody,
    LinearActuatorBody,
    LinkBody,
    design_bodies,
)
from comorph.export.urdf_export import number, vector
from comorph.export.visuals import PlacedMesh, mesh_triangles, placed_meshes
from comorph.model.robot import Robot
from comorph.model.spatial import rotation_quaternion

DEFAULT_TIMESTEP = 0.001  # s
FOOT_RADIUS = 0.005  # m: contact sphere of a foot
# Time constant of the foot-ground contact (MuJoCo's solref). MuJoCo's default, 20 ms, let the servo
# quadruped's loaded feet sink 1.2 mm on average (2.2 mm at most) into the ground, more than the
# verification's 1 mm for a foot: the body rode that much low and a swing foot planned a millimetre
# above the ground landed 0.13 s early. At 1 ms they sink 0.01 mm. Never below two physics steps,
# the stiffest MuJoCo keeps stable.
FOOT_CONTACT_TIME_CONSTANT = 0.001  # s
BAR_MASS = 1e-6  # kg: each four-bar bar (massless in comorph)
BAR_RADIUS = 0.004  # m: drawn size of a bar
LINKAGE_ARMATURE = 1e-3  # kg m^2 on both hinges of a four-bar (see the module docstring)
FREE_JOINT = "floating_base"  # name of the free joint of a floating base


@dataclass(frozen=True)
class Contacts:
    """The feet that touch the ground in a plan, and the ground: its height and friction."""

    feet: Sequence[str]  # end-effector names
    ground_height: float  # m, the planned height of a foot in stance
    friction: float


def contacts_of(problem, x: np.ndarray) -> Contacts | None:
    """The plan's contacts at point x (None without contacts). The ground is flat at the mean
    planned height of the stance feet (scaled by x's plan scale, like the targets)."""
    plan = problem.plan
    if not plan.contacts:
        return None
    heights = [plan.targets[foot][plan.contacts[foot], 2] for foot in plan.contact_names if foot in plan.targets]
    heights = np.concatenate(heights) if heights else np.zeros(1)
    return Contacts(tuple(plan.contact_names), float(np.mean(heights)) * float(problem.layout.kappa(x)[2]), float(plan.friction_coefficient))


def foot_geom(foot: str) -> str:
    return f"foot_{foot}"


def crank_joint(fourbar: str) -> str:
    return f"{fourbar}_crank"


def coupler_joint(fourbar: str) -> str:
    return f"{fourbar}_coupler"


def loop_sites(fourbar: str) -> tuple[str, str]:
    """(coupler tip, rocker point): the two sites the loop's connect constraint holds together."""
    return f"{fourbar}_coupler_tip", f"{fourbar}_rocker"


def site_name(actuator: str, end: str) -> str:
    return f"{actuator}_{end}"  # end: "from" or "to"


def end_effector_site(name: str) -> str:
    return f"end_effector_{name}"


def mjcf_text(robot: Robot, design: np.ndarray, timestep: float = DEFAULT_TIMESTEP, contacts: Contacts | None = None, mesh_dir: Path | None = None) -> str:
    """The MJCF of `robot` at `design`; with `contacts`, foot spheres and a ground plane; with
    `mesh_dir`, the spec's visual meshes (DAE files converted to STL there)."""
    bodies = design_bodies(robot, design)
    root = ET.Element("mujoco", {"model": bodies.name})
    meshes = _mesh_assets(root, placed_meshes(robot, design), mesh_dir) if mesh_dir is not None else {}
    root.append(ET.Comment(" written by comorph: SI units, link frames at their joints, boxes along local x "))
    ET.SubElement(root, "compiler", {"angle": "radian", "inertiafromgeom": "false", "autolimits": "true"})
    ET.SubElement(root, "option", {"timestep": number(timestep), "gravity": vector(bodies.gravity)})
    default = ET.SubElement(root, "default")
    geom_default = {"contype": "0", "conaffinity": "0", "rgba": "0.6 0.65 0.75 1"}
    if contacts is not None:  # only the feet and the ground collide; MuJoCo mixes a pair's solref, so both get it
        geom_default["solref"] = vector([max(FOOT_CONTACT_TIME_CONSTANT, 2 * timestep), 1.0])
    ET.SubElement(default, "geom", geom_default)
    ET.SubElement(default, "site", {"size": "0.008", "rgba": "0.9 0.4 0.1 1"})
    worldbody = ET.SubElement(root, "worldbody")
    feet = list(contacts.feet) if contacts is not None else []
    if contacts is not None:
        friction = vector([contacts.friction, 0.005, 0.0001])  # sliding, MuJoCo's default torsional and rolling
        ground = {"name": "ground", "type": "plane", "size": "0 0 1", "pos": vector([0.0, 0.0, contacts.ground_height - FOOT_RADIUS]), "rgba": "0.85 0.85 0.8 1"}
        ET.SubElement(worldbody, "geom", {**ground, "contype": "0", "conaffinity": "1", "condim": "3", "friction": friction})
    sites = _sites_by_link(bodies)
    if bodies.floating_base is None:
        _append_meshes(worldbody, meshes.get(bodies.base, []))
        _append_contents(worldbody, bodies.base, bodies, sites, feet, meshes)
    else:
        base = bodies.floating_base
        body = ET.SubElement(worldbody, "body", {"name": base.name})
        ET.SubElement(body, "freejoint", {"name": FREE_JOINT})
        _append_inertial(body, base.mass, base.com, base.inertia_com)
        ET.SubElement(body, "geom", {"type": "box", "size": vector([base.length / 2, base.width / 2, base.height / 2]), **_box_group(meshes.get(base.name))})
        _append_meshes(body, meshes.get(base.name, []))
        _append_contents(body, base.name, bodies, sites, feet, meshes)
    fourbars = [a for a in bodies.actuators if isinstance(a, FourBarBody)]
    mimics = [link for link in bodies.links if link.joint_mimic is not None]
    if fourbars or mimics:
        equality = ET.SubElement(root, "equality")
        # Stiff: a time constant of two physics steps (the smallest MuJoCo keeps stable), impedance near 1.
        stiff = {"solref": vector([2 * timestep, 1.0]), "solimp": "0.9999 0.9999 0.001 0.5 2"}
        for link in mimics:  # q_mimic = offset + multiplier * q_master, held as stiffly as a four-bar's loop
            master, multiplier, offset = link.joint_mimic
            ET.SubElement(equality, "joint", {"name": f"{link.joint_name}_mimic", "joint1": link.joint_name, "joint2": master, "polycoef": vector([offset, multiplier, 0.0, 0.0, 0.0]), **stiff})
        for act in fourbars:
            tip, rocker = loop_sites(act.name)
            ET.SubElement(equality, "connect", {"name": f"{act.name}_loop", "site1": tip, "site2": rocker, **stiff})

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
        elif isinstance(act, FourBarBody):
            ET.SubElement(actuators, "motor", {"name": act.name, "joint": crank_joint(act.name), "gear": "1"})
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
        if isinstance(act, FourBarBody):
            sites.setdefault(act.rocker.link, []).append({"name": loop_sites(act.name)[1], "pos": vector(act.rocker.position)})
    for name, point in bodies.end_effectors.items():
        sites.setdefault(point.link, []).append({"name": end_effector_site(name), "pos": vector(point.position), "rgba": "0.1 0.8 0.2 1"})
    return sites


def _append_inertial(body: ET.Element, mass: float, com, inertia: np.ndarray) -> None:
    full = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]
    ET.SubElement(body, "inertial", {"pos": vector(com), "mass": number(mass), "fullinertia": vector(full)})


def _mesh_assets(root: ET.Element, placed: list[PlacedMesh], mesh_dir: Path) -> dict[str, list[tuple[str, PlacedMesh]]]:
    """An <asset><mesh> per file and scale (MuJoCo reads STL and OBJ; a DAE becomes an STL in
    mesh_dir); link -> [(asset name, placed mesh)]. A file trimesh cannot read is left out."""
    by_link: dict[str, list[tuple[str, PlacedMesh]]] = {}
    assets: dict[tuple[Path, tuple], str] = {}
    asset = None
    for mesh in placed:
        key = (mesh.file, tuple(mesh.scale))
        if key not in assets:
            file = mesh.file
            if file.suffix.lower() not in (".stl", ".obj"):
                triangles = mesh_triangles(file)
                if triangles is None:
                    continue
                file = _as_stl(triangles, Path(mesh_dir) / f"{len(assets)}_{file.stem}.stl")
            if asset is None:
                asset = ET.SubElement(root, "asset")
            assets[key] = f"mesh{len(assets)}_{mesh.file.stem}"
            ET.SubElement(asset, "mesh", {"name": assets[key], "file": str(file.resolve()), "scale": vector(mesh.scale), "inertia": "shell"})
        by_link.setdefault(mesh.link, []).append((assets[key], mesh))
    return by_link


def _as_stl(triangles: tuple[np.ndarray, np.ndarray], path: Path) -> Path:
    import trimesh  # only when a DAE is converted

    path.parent.mkdir(parents=True, exist_ok=True)
    trimesh.Trimesh(*triangles, process=False).export(path)
    return path


def _box_group(meshes) -> dict[str, str]:
    """A box drawn by default, or hidden in group 3 when meshes draw its link."""
    return {"group": "3"} if meshes else {}


def _append_meshes(body: ET.Element, meshes: list[tuple[str, PlacedMesh]]) -> None:
    for name, mesh in meshes:
        ET.SubElement(body, "geom", {"type": "mesh", "mesh": name, "pos": vector(mesh.position), "quat": vector(rotation_quaternion(mesh.rotation)), "mass": "0", "group": "1", "rgba": "0.75 0.75 0.78 1"})


def _append_contents(body: ET.Element, link: str, bodies: DesignBodies, sites: dict, feet: list[str], meshes: dict) -> None:
    """What hangs on one link's body: its sites, foot spheres, four-bars whose servo it holds, child links."""
    for site in sites.get(link, []):
        ET.SubElement(body, "site", site)
    for name, point in bodies.end_effectors.items():
        if name in feet and point.link == link:
            foot = {"name": foot_geom(name), "type": "sphere", "size": number(FOOT_RADIUS), "pos": vector(point.position), "rgba": "0.1 0.8 0.2 1"}
            ET.SubElement(body, "geom", {**foot, "contype": "1", "conaffinity": "0", "condim": "3"})
    for act in bodies.actuators:
        if isinstance(act, FourBarBody) and act.servo.link == link:
            _append_linkage(body, act, bodies)
    for child in bodies.children(link):
        _append_body(body, child, bodies, sites, feet, meshes)


def _append_linkage(parent: ET.Element, act: FourBarBody, bodies: DesignBodies) -> None:
    """Crank hinged at the servo (frame = the parent's, so its hinge angle is the servo angle),
    coupler hinged at the crank tip; both turn about the loop's axis."""
    driven = next(link for link in bodies.links if link.joint_name == act.joint_name)
    # The rocker point's height along the axis is constant (the joint turns about a parallel axis):
    # the coupler tip sits at that height so the loop closes in its plane.
    height = act.axis @ (driven.joint_origin - act.servo.position) + driven.joint_axis @ act.rocker.position
    crank_tip = act.crank_length * act.plane_u
    coupler_tip = act.coupler_length * act.plane_u + height * act.axis
    crank = ET.SubElement(parent, "body", {"name": crank_joint(act.name), "pos": vector(act.servo.position)})
    _append_bar(crank, crank_joint(act.name), act.axis, crank_tip, LINKAGE_ARMATURE)
    coupler = ET.SubElement(crank, "body", {"name": coupler_joint(act.name), "pos": vector(crank_tip)})
    _append_bar(coupler, coupler_joint(act.name), act.axis, coupler_tip, LINKAGE_ARMATURE)
    ET.SubElement(coupler, "site", {"name": loop_sites(act.name)[0], "pos": vector(coupler_tip)})


def _append_bar(body: ET.Element, joint: str, axis: np.ndarray, tip: np.ndarray, armature: float) -> None:
    length = float(np.linalg.norm(tip))
    inertia = BAR_MASS * max(length, 0.01) ** 2 / 12  # a rod's, about every axis (keeps MuJoCo's checks happy)
    ET.SubElement(body, "inertial", {"pos": vector(tip / 2), "mass": number(BAR_MASS), "diaginertia": vector([inertia] * 3)})
    ET.SubElement(body, "joint", {"name": joint, "type": "hinge", "axis": vector(axis), "armature": number(armature)})
    ET.SubElement(body, "geom", {"type": "capsule", "fromto": vector([0.0, 0.0, 0.0, *tip]), "size": number(BAR_RADIUS), "rgba": "0.9 0.6 0.2 1"})


def _append_body(parent: ET.Element, link: LinkBody, bodies: DesignBodies, sites: dict, feet: list[str], meshes: dict) -> None:
    body = ET.SubElement(parent, "body", {"name": link.name, "pos": vector(link.joint_origin), "quat": vector(rotation_quaternion(link.joint_rotation))})
    _append_inertial(body, link.mass, link.com, link.inertia_com)
    # A folded mimic's own range is no bound of comorph's motion (its master's is): no MuJoCo limit on it.
    limits = {} if link.joint_mimic is not None else {"range": vector([link.joint_lower, link.joint_upper])}
    ET.SubElement(body, "joint", {"name": link.joint_name, "type": "slide" if link.joint_type == "prismatic" else "hinge", "axis": vector(link.joint_axis), **limits})
    ET.SubElement(body, "geom", {"type": "box", "pos": vector([link.length / 2, 0.0, 0.0]), "size": vector([link.length / 2, link.width / 2, link.height / 2]), **_box_group(meshes.get(link.name))})
    _append_meshes(body, meshes.get(link.name, []))
    _append_contents(body, link.name, bodies, sites, feet, meshes)


def write_mjcf(robot: Robot, design: np.ndarray, path: str | Path, timestep: float = DEFAULT_TIMESTEP, contacts: Contacts | None = None) -> Path:
    """The MJCF file, with the spec's visual meshes (converted ones in `<stem>_meshes/` beside it)."""
    path = Path(path)
    path.write_text(mjcf_text(robot, design, timestep, contacts, mesh_dir=path.parent / f"{path.stem}_meshes"))
    return path


def actuator_indices(model, robot: Robot) -> np.ndarray:
    """MuJoCo's actuator id of each comorph actuator, in robot actuator order."""
    return np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name) for name in robot.actuator_names], dtype=int)
