"""The spec's task as a motion plan: targets given per frame, a generated gait or a plan file,
then (a balanced gait) the base moved so the centre of mass stays inside the support polygon."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from comorph.errors import SpecError, shown
from comorph.model.robot import build_robot
from comorph.plan.balance import balance_plan
from comorph.plan.gaits import gait_plan
from comorph.plan.motion_plan import MotionPlan
from comorph.plan.plan_file import read_plan_file
from comorph.plan.rolling import MIRROR, roll_plan
from comorph.spec import RollGaitSpec, Spec, joint_pose_coordinates


def _check_plan_file_feet(spec: Spec, generated, path: Path) -> None:
    """A plan file's feet are end effectors of the spec (the file was written without it)."""
    names = [e.name for e in spec.end_effectors]
    for foot in (*generated.targets, *generated.contacts):
        if foot not in names:
            raise SpecError("task.plan_file", f"{shown(path.name)} names a foot {shown(foot)} that is not an end effector", f"use the names of end_effectors: {names}")
    if spec.base.type != "floating":
        raise SpecError("task.plan_file", "gives a base trajectory, and this base is fixed", "give targets in the task instead, or set base.type: floating")


def plan_from_spec(spec: Spec, spec_directory: str | Path | None = None, robot=None) -> MotionPlan:
    """The spec's task as a plan. A balanced gait (com_margin, or a roll) needs the robot's mass
    properties: pass the built robot, or it is built from the spec."""
    if spec.task is None:
        raise ValueError("plan_from_spec needs a single-task spec: use spec.single_task(name) for each of spec.tasks")
    task = spec.task
    dt = task.duration / (task.frames - 1)
    seed = None if task.initial_pose_deg is None else joint_pose_coordinates(spec, task.initial_pose_deg)
    targets = {name: np.asarray(rows, dtype=float) for name, rows in task.targets.items()}
    contacts = {name: np.asarray(v, dtype=bool) for name, v in task.contacts.items()}
    base_position = None if task.base_position is None else np.asarray(task.base_position, dtype=float)
    base_orientation = None
    if task.base_position is not None:
        rpy = np.zeros((task.frames, 3)) if task.base_rpy_deg is None else np.deg2rad(task.base_rpy_deg)
        base_orientation = rpy[:, ::-1].copy()  # stored as yaw, pitch, roll: the order of q
    if task.gait is not None:
        generated = roll_plan(task.gait, task.frames) if isinstance(task.gait, RollGaitSpec) else gait_plan(task.gait, task.frames)
        targets.update(generated.targets)
        contacts.update(generated.contacts)
        base_position, base_orientation = generated.base_position, generated.base_orientation
    if task.plan_file is not None:
        path = Path(spec_directory or spec.directory or ".") / task.plan_file
        generated = read_plan_file(path, task.frames)
        _check_plan_file_feet(spec, generated, path)
        targets.update(generated.targets)
        contacts.update(generated.contacts)
        base_position, base_orientation = generated.base_position, generated.base_orientation
    scale = task.plan_scale
    plan = MotionPlan(
        frames=task.frames,
        dt=dt,
        targets=targets,
        initial_pose=seed,
        base_position=base_position,
        base_orientation=base_orientation,
        contacts=contacts,
        friction_coefficient=task.friction_coefficient,
        cyclic=task.cyclic,
        plan_scale_lower=None if scale is None else np.asarray(scale.lower, dtype=float),
        plan_scale_upper=None if scale is None else np.asarray(scale.upper, dtype=float),
        transcription=task.transcription.value,
        collocation=task.collocation,
        swing_clearance=task.swing_clearance,
        swing_approach_jerk=task.swing_approach_jerk,
    )
    if task.gait is None or task.gait.com_margin is None:
        return plan
    robot = robot or build_robot(spec)
    # The roll ends mirrored in the plane through its edge; a cyclic gait ends where it started.
    tie = MIRROR if isinstance(task.gait, RollGaitSpec) else (np.eye(2) if task.cyclic else None)
    return balance_plan(robot, plan, robot.design_values, task.gait.com_margin, tie)
