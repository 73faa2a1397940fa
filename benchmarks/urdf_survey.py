"""Survey: comorph's URDF import over every URDF that the `example-robot-data` package ships.

For each `robots/*/*/*.urdf` that Pinocchio loads:
1. import it with a trivial overlay (fixed base, a servo per revolute joint and a linear motor
   along each prismatic one, <mimic> joints folded onto their joint, an end effector on the last
   moving link, a 3-frame task holding the zero pose), then compare comorph's inverse dynamics
   with Pinocchio's reading of the same file at random states (a folded mimic joint an ordinary
   joint there, set to multiplier * q + offset, its torque projected onto its joint's by virtual
   work; joints the import holds fixed locked at the same positions) and build the co-design
   problem as `comorph optimize` does;
2. where the robot has a fixed joint on a moving link (a foot, a flange, a sensor mount), import
   it again with that joint's offset as a design parameter (inertia kept), and compare at a 25 %
   longer offset with Pinocchio's reading of the URDF with that joint moved there, end effector
   (on the fixed joint's child) included; and build that problem too.
A URDF that does not import is refused with one line, counted by its reason.

    pip install example-robot-data     # the test extra has it
    python benchmarks/urdf_survey.py [--robots DIR] [--json FILE]

prints the table of the README's "Start from a URDF" and one line per URDF.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import tempfile
import warnings
import xml.etree.ElementTree as ET
from dataclasses import asdict, dataclass
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path

import numpy as np
import pinocchio as pin
import yaml

import comorph
from comorph.errors import ComorphError
from comorph.model.robot import build_robot
from comorph.model.urdf_import import imported

TOLERANCE = 1e-9  # largest |comorph - Pinocchio| joint torque, relative to max(1, largest |torque|)
STATES = 4  # random (q, qd, qdd) per robot


@dataclass
class Row:
    urdf: str  # path under robots/
    outcome: str  # "imported", "refused" or "not loaded by Pinocchio"
    reason: str = ""  # refused: the kind of element; the full line is in `message`
    message: str = ""
    joints: int = 0  # comorph's moving joints
    held: int = 0  # joints held fixed (a prismatic one without a range, a <mimic> of a held joint)
    prismatic: int = 0  # comorph's prismatic joints (moving, each on a linear motor)
    folded: int = 0  # <mimic> joints folded onto their joint
    notes: int = 0
    torque_error: float = float("nan")  # relative, see TOLERANCE
    problem: str = ""  # "built" or the one-line error of problem_from_spec
    design_joint: str = ""  # the fixed joint whose offset was the design parameter ("" if none)
    design_error: float = float("nan")  # relative torque and end-effector error at the longer offset
    design_problem: str = ""
    design_on_base: bool = False  # the fixed joint sits on the base link (no moving link had one)

    @property
    def matches(self) -> bool:
        ok = self.torque_error <= TOLERANCE and self.problem == "built"
        return ok and (not self.design_joint or self.design_refused or (self.design_error <= TOLERANCE and self.design_problem == "built"))

    @property
    def design_refused(self) -> bool:
        return self.design_problem.startswith("refused: ")


def example_robot_data_robots() -> Path | None:
    """The robots/ folder of the installed example-robot-data package (a data-only cmeel wheel)."""
    try:
        robots = Path(distribution("example-robot-data").locate_file("cmeel.prefix/share/example-robot-data/robots"))
    except PackageNotFoundError:
        return None
    return robots if robots.is_dir() else None


REASONS = [  # (pattern of a refusal's line, the reason in the table)
    (r"has no mass", "a moving link without mass (no `<inertial>`)"),
    (r"<inertia> is not a rigid body's", "an `<inertia>` that is not a rigid body's"),
    (r"<mimic joint=\"[^\"]*\"> names an unknown joint", "a `<mimic>` naming a joint the URDF lacks"),
    (r"comorph needs at least one moving joint", "no joint that moves (a single body)"),
    (r"type '[a-z]+' is not supported", "a planar or floating `<joint>`"),
]


def reason_of(message: str) -> str:
    for pattern, reason in REASONS:
        if re.search(pattern, message):
            return reason
    return message


def survey_one(path: Path, robots: Path, work: Path) -> Row:
    name = str(path.relative_to(robots))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError):
        return Row(name, "not loaded by Pinocchio")
    try:
        first = imported(path, _write(work / "probe.yaml", {"task": {"frames": 3, "duration": 1.0}}))
    except ComorphError as error:
        return Row(name, "refused", reason_of(str(error)), str(error))
    reduced, reference = locked_model(model, first.held)
    tip_link = last_moving_link(first.spec)
    links = first.spec.links
    row = Row(name, "imported", joints=len(links), held=len(first.held), notes=len(first.notes), prismatic=sum(link.joint.type == "prismatic" for link in links), folded=sum(link.joint.mimic is not None for link in links))
    result = imported(path, _write(work / "overlay.yaml", trivial_overlay(reduced, reference, tip_link)))
    robot = build_robot(result.spec)
    row.torque_error = torque_error(robot, robot.design_values, reduced, np.random.default_rng(0))
    row.problem = problem_outcome(result.spec)
    design = design_joint(path, first)
    if design is not None:
        row.design_joint, child, axis, value = design
        row.design_on_base = next(e.find("parent").get("link") for e in ET.parse(path).getroot().findall("joint") if e.get("name") == row.design_joint) == first.spec.base.name
        overlay = trivial_overlay(reduced, reference, child)
        overlay["design"] = {"tip": {"joint": row.design_joint, "axis": "xyz"[axis], "lower": 0.5 * abs(value), "upper": 2.0 * abs(value)}}
        try:
            result = imported(path, _write(work / "design.yaml", overlay))
        except ComorphError as error:
            row.design_problem = f"refused: {error}"
            return row
        longer = 1.25 * value
        moved = moved_urdf(path, row.design_joint, axis, longer)
        moved_model, _ = locked_model(pin.buildModelFromXML(moved), result.held)
        robot = build_robot(result.spec)
        design_values = np.array([abs(longer)])
        row.design_error = max(torque_error(robot, design_values, moved_model, np.random.default_rng(1)), end_effector_error(robot, design_values, moved_model, child))
        row.design_problem = problem_outcome(result.spec)
    return row


def _write(path: Path, overlay: dict) -> Path:
    path.write_text(yaml.safe_dump(overlay, sort_keys=False))
    return path


def locked_model(model: pin.Model, held: dict[str, float]) -> tuple[pin.Model, np.ndarray]:
    """Pinocchio's model with the joints comorph holds fixed locked where comorph holds them, and
    that model's configuration at comorph's zero pose."""
    q = pin.neutral(model)
    ids = []
    for name, value in held.items():
        joint = model.joints[model.getJointId(name)]
        q[joint.idx_q : joint.idx_q + joint.nq] = (np.cos(value), np.sin(value)) if joint.nq == 2 else value
        ids.append(model.getJointId(name))
    if not ids:
        return model, q
    reduced = pin.buildReducedModel(model, sorted(ids), q)
    return reduced, pin.neutral(reduced)


def last_moving_link(spec) -> str:
    return spec.links[-1].name


def trivial_overlay(model: pin.Model, q_zero: np.ndarray, link: str) -> dict:
    """A servo per joint, an end effector at the origin of URDF link `link`, held there for 3 frames."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, q_zero)
    target = data.oMf[model.getFrameId(link, pin.FrameType.BODY)].translation.tolist()
    return {"end_effectors": [{"name": "tip", "link": link}], "task": {"frames": 3, "duration": 1.0, "targets": {"tip": [target] * 3}}}


def mimic_relations(spec) -> dict[str, tuple[str, float, float]]:
    """Folded mimic joint -> (its joint, multiplier, offset), as the written spec says."""
    return {link.joint.name: (link.joint.mimic.joint, link.joint.mimic.multiplier, link.joint.mimic.offset) for link in spec.links if link.joint.mimic is not None}


def joint_values(robot, values: np.ndarray, rate: bool) -> dict[str, float]:
    """Every URDF joint comorph moves -> its value from comorph's coordinates: its own, or a folded
    mimic's multiplier * its joint's (+ offset for positions, not for rates)."""
    own = dict(zip([link.joint.name for link in robot.spec.links if link.joint.mimic is None], values))
    for name, (master, multiplier, offset) in mimic_relations(robot.spec).items():
        own[name] = multiplier * own[master] + (0.0 if rate else offset)
    return own


def pinocchio_configuration(model: pin.Model, robot, q: np.ndarray) -> np.ndarray:
    qp = pin.neutral(model)
    for name, value in joint_values(robot, q, rate=False).items():
        joint = model.joints[model.getJointId(name)]
        qp[joint.idx_q : joint.idx_q + joint.nq] = (np.cos(value), np.sin(value)) if joint.nq == 2 else value
    return qp


def torque_error(robot, design: np.ndarray, model: pin.Model, rng) -> float:
    """Largest |comorph - Pinocchio| inverse-dynamics torque over random states, relative to max(1, |torque|);
    a folded mimic's torque joins its joint's, multiplied by its multiplier (virtual work)."""
    data = model.createData()
    names = [link.joint.name for link in robot.spec.links if link.joint.mimic is None]
    mimics = mimic_relations(robot.spec)
    assert model.nv == robot.nv + len(mimics), (model.nv, robot.nv, len(mimics))
    worst = 0.0
    for _ in range(STATES):
        q, qd, qdd = rng.uniform(-1.5, 1.5, robot.nq), rng.normal(size=robot.nv) * 2, rng.normal(size=robot.nv) * 5
        vp, ap = np.zeros(model.nv), np.zeros(model.nv)
        for (name, v), a in zip(joint_values(robot, qd, rate=True).items(), joint_values(robot, qdd, rate=True).values()):
            index = model.joints[model.getJointId(name)].idx_v
            vp[index], ap[index] = v, a
        tau = pin.rnea(model, data, pinocchio_configuration(model, robot, q), vp, ap)
        theirs = {name: tau[model.joints[model.getJointId(name)].idx_v] for name in names}
        for name, (master, multiplier, _) in mimics.items():
            theirs[master] += multiplier * tau[model.joints[model.getJointId(name)].idx_v]
        theirs = np.array([theirs[name] for name in names])
        ours = robot.inverse_dynamics(q, qd, qdd, design).full().ravel()
        worst = max(worst, float(np.abs(ours - theirs).max() / max(1.0, np.abs(theirs).max())))
    return worst


def end_effector_error(robot, design: np.ndarray, model: pin.Model, link: str) -> float:
    data = model.createData()
    q = np.random.default_rng(2).uniform(-1.5, 1.5, robot.nq)
    pin.framesForwardKinematics(model, data, pinocchio_configuration(model, robot, q))
    return float(np.abs(robot.end_effector_positions(q, design).full().ravel() - data.oMf[model.getFrameId(link, pin.FrameType.BODY)].translation).max())


def problem_outcome(spec) -> str:
    try:
        comorph.problem_from_spec(spec)
    except ComorphError as error:
        return str(error)
    return "built"


def design_joint(path: Path, result) -> tuple[str, str, int, float] | None:
    """(joint, its child link, axis, URDF value) of the last fixed joint, in document order, that
    sits directly on a moving link with a non-zero offset: a foot, a flange or a sensor mount; for
    a robot without one, the last such joint on the base link (a mount the base carries)."""
    links = {link.name for link in result.spec.links}
    root = ET.parse(path).getroot()
    candidates: dict[bool, list] = {True: [], False: []}  # on a moving link?
    for element in root.findall("joint"):
        parent, child, origin = element.find("parent"), element.find("child"), element.find("origin")
        on_base = parent is not None and parent.get("link") == result.spec.base.name
        if element.get("type") != "fixed" or element.get("name") in result.held or parent is None or not (parent.get("link") in links or on_base) or origin is None:
            continue
        xyz = np.array([float(v) for v in (origin.get("xyz") or "0 0 0").split()])
        axis = int(np.argmax(np.abs(xyz)))
        if abs(xyz[axis]) > 1e-3:
            candidates[not on_base].append((element.get("name"), child.get("link"), axis, float(xyz[axis])))
    chosen = candidates[True] or candidates[False]
    return chosen[-1] if chosen else None


def moved_urdf(path: Path, joint: str, axis: int, value: float) -> str:
    """The URDF's text with `joint`'s origin moved to `value` along `axis`."""
    tree = ET.parse(path)
    origin = next(e for e in tree.getroot().findall("joint") if e.get("name") == joint).find("origin")
    xyz = [float(v) for v in origin.get("xyz").split()]
    xyz[axis] = value
    origin.set("xyz", " ".join(repr(v) for v in xyz))
    return ET.tostring(tree.getroot(), encoding="unicode")


def survey(robots: Path) -> list[Row]:
    with tempfile.TemporaryDirectory() as work, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # implausible-magnitude warnings of some robots' numbers
        return [survey_one(path, robots, Path(work)) for path in sorted(robots.glob("*/*/*.urdf"))]


def table(rows: list[Row]) -> str:
    loaded = [r for r in rows if r.outcome != "not loaded by Pinocchio"]
    imported_rows = [r for r in loaded if r.outcome == "imported"]
    lines = ["| outcome | URDFs |", "|---|---|"]
    matched = sum(r.matches for r in imported_rows)
    with_design = sum(bool(r.design_joint) and not r.design_refused and r.matches for r in imported_rows)
    design_refused = [r for r in imported_rows if r.design_refused]
    worst = max([r.torque_error for r in imported_rows] + [r.design_error for r in imported_rows if r.design_joint and not r.design_refused], default=0.0)
    lines.append(f"| imported, dynamics match Pinocchio's (largest torque difference {worst:.1e} relative), problem builds | {matched} |")
    on_base = [r for r in imported_rows if r.design_on_base and not r.design_refused and r.matches]
    lines.append(f"| of these, also with a fixed joint's offset as a design parameter (moved 25 %, matched again) | {with_design}" + (f" ({len(on_base)} of them on the base link, for want of one on a moving link)" if on_base else "") + " |")
    without = sum(not r.design_joint for r in imported_rows)
    if without:
        lines.append(f"| of these, without a fixed joint on a moving link or the base to parameterise | {without} |")
    prismatic = [r for r in imported_rows if r.prismatic and r.matches]
    if prismatic:
        lines.append(f"| of these, with prismatic joints moving on linear motors | {len(prismatic)} ({sum(r.prismatic for r in prismatic)} joints: {', '.join(Path(r.urdf).name for r in prismatic)}) |")
    folded = [r for r in imported_rows if r.folded and r.matches]
    if folded:
        lines.append(f"| of these, with `<mimic>` joints folded onto their joint | {len(folded)} ({sum(r.folded for r in folded)} joints: {', '.join(Path(r.urdf).name for r in folded)}) |")
    if design_refused:
        reason = reason_of(design_refused[0].design_problem)
        lines.append(f"| of these, that design parameter refused with one line ({reason} once the mass beyond it is a payload) | {len(design_refused)} ({', '.join(Path(r.urdf).name for r in design_refused)}) |")
    if matched != len(imported_rows):
        lines.append(f"| imported, but a check failed | {len(imported_rows) - matched} |")
    reasons: dict[str, list[str]] = {}
    for r in loaded:
        if r.outcome == "refused":
            reasons.setdefault(r.reason, []).append(Path(r.urdf).name)
    for reason, names in sorted(reasons.items(), key=lambda item: -len(item[1])):
        lines.append(f"| refused: {reason} | {len(names)} ({', '.join(names)}) |")
    lines.append(f"| **loaded by Pinocchio** | **{len(loaded)}** of {len(rows)} files |")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robots", type=Path, default=None, help="the robots/ folder (default: the installed example-robot-data's)")
    parser.add_argument("--json", type=Path, default=None, help="write every row here")
    args = parser.parse_args()
    robots = args.robots or example_robot_data_robots()
    if robots is None:
        print("example-robot-data is not installed: pip install example-robot-data, or give --robots", file=sys.stderr)
        return 2
    rows = survey(robots)
    for r in rows:
        detail = r.message if r.outcome == "refused" else f"error {r.torque_error:.1e}, problem {r.problem}" + (f"; design {r.design_joint}: error {r.design_error:.1e}, problem {r.design_problem}" if r.design_joint else "") if r.outcome == "imported" else ""
        print(f"{r.urdf}: {r.outcome}" + (f" ({r.joints} joints, {r.held} held, {r.notes} notes)" if r.outcome == "imported" else "") + (f": {detail}" if detail else ""))
    print()
    print(table(rows))
    if args.json:
        args.json.write_text(json.dumps([asdict(r) for r in rows], indent=1))
    return 0 if all(r.matches for r in rows if r.outcome == "imported") else 1


if __name__ == "__main__":
    sys.exit(main())
