"""A motion plan: N frames a time step apart, with a world target per end effector and frame,
and for legged robots the base trajectory, the contact schedule and the plan scale bounds."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from comorph.spec import RollGaitSpec, Spec


@dataclass(frozen=True)
class MotionPlan:
    frames: int
    dt: float
    targets: dict[str, np.ndarray]  # end-effector name -> (frames, 3) world positions
    initial_pose: np.ndarray | None  # IK seed of the joints at the first frame (rad), or None for zeros
    base_position: np.ndarray | None = None  # floating base: (frames, 3) m
    base_orientation: np.ndarray | None = None  # floating base: (frames, 3) yaw, pitch, roll (rad)
    contacts: dict[str, np.ndarray] = field(default_factory=dict)  # foot -> (frames,) True in stance
    friction_coefficient: float = 0.8
    cyclic: bool = False
    plan_scale_lower: np.ndarray | None = None  # (3,) bounds of kappa; None: no plan scale variable
    plan_scale_upper: np.ndarray | None = None
    # (frames, joints) rad: a path found by the plan's generator (a balanced gait); the IK starts
    # every frame from it instead of from the previous frame, and so reproduces it.
    joint_path: np.ndarray | None = None

    @property
    def times(self) -> np.ndarray:
        return np.arange(self.frames) * self.dt

    @property
    def has_plan_scale(self) -> bool:
        return self.plan_scale_lower is not None

    @property
    def contact_names(self) -> list[str]:
        return list(self.contacts)

    def stance(self) -> np.ndarray:
        """(frames, n_contacts) booleans: which contact carries a force at which frame."""
        if not self.contacts:
            return np.zeros((self.frames, 0), dtype=bool)
        return np.column_stack([self.contacts[name] for name in self.contact_names])


def plan_from_spec(spec: Spec, spec_directory: str | Path | None = None, robot=None) -> MotionPlan:
    """The spec's task as a plan. A balanced gait (com_margin, or a roll) needs the robot's mass
    properties: pass the built robot, or it is built from the spec."""
    from comorph.plan.gaits import gait_plan
    from comorph.plan.plan_file import read_plan_file
    from comorph.plan.rolling import MIRROR, roll_plan

    if spec.task is None:
        raise ValueError("plan_from_spec needs a single-task spec: use spec.single_task(name) for each of spec.tasks")
    task = spec.task
    dt = task.duration / (task.frames - 1)
    seed = None if task.initial_pose_deg is None else np.deg2rad(task.initial_pose_deg)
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
    )
    if task.gait is None or task.gait.com_margin is None:
        return plan
    from comorph.model.robot import build_robot
    from comorph.plan.balance import balance_plan

    robot = robot or build_robot(spec)
    # The roll ends mirrored in the plane through its edge; a cyclic gait ends where it started.
    tie = MIRROR if isinstance(task.gait, RollGaitSpec) else (np.eye(2) if task.cyclic else None)
    return balance_plan(robot, plan, robot.design_values, task.gait.com_margin, tie)


def finite_difference_operators(frames: int, dt: float, cyclic: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(D1, D2), each (frames, frames): qd = D1 @ q and qdd = D2 @ q, frame by frame.

    Interior frames use central differences. A non-cyclic plan uses one-sided second-order
    velocity differences at its ends and the neighbour's acceleration stencil (no rest is
    assumed). A cyclic plan (last frame = first frame one period later) wraps around with
    virtual neighbours q[-1] = q[N-2] - q[N-1] + q[0] and q[N] = q[1] + q[N-1] - q[0]: for a
    joint (q[N-1] = q[0]) that is plain periodicity, for a base that travels it keeps the drift.
    """
    if frames < 3:
        raise ValueError("finite differences need at least 3 frames")
    n = frames
    D1, D2 = np.zeros((n, n)), np.zeros((n, n))
    for i in range(1, n - 1):
        D1[i, [i - 1, i + 1]] = (-0.5, 0.5)
        D2[i, [i - 1, i, i + 1]] = (1.0, -2.0, 1.0)
    if cyclic:
        before = np.zeros(n)  # q[-1] as a combination of frames
        before[[n - 2, n - 1, 0]] = (1.0, -1.0, 1.0)
        after = np.zeros(n)  # q[N]
        after[[1, n - 1, 0]] = (1.0, 1.0, -1.0)
        first, last = np.eye(n)[0], np.eye(n)[n - 1]
        D1[0] = 0.5 * (np.eye(n)[1] - before)
        D2[0] = np.eye(n)[1] - 2 * first + before
        D1[n - 1] = 0.5 * (after - np.eye(n)[n - 2])
        D2[n - 1] = after - 2 * last + np.eye(n)[n - 2]
    else:
        D1[0, :3] = (-1.5, 2.0, -0.5)
        D1[n - 1, n - 3 :] = (0.5, -2.0, 1.5)
        D2[0, :3] = (1.0, -2.0, 1.0)
        D2[n - 1, n - 3 :] = (1.0, -2.0, 1.0)
    return D1 / dt, D2 / dt**2


def finite_difference_stencils(frames: int, dt: float, cyclic: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The operators as per-frame stencils: (frame indices, velocity weights, acceleration weights),
    each (frames, S), so that qd_i = sum_s wv[i,s] q[idx[i,s]] (same for qdd). Every row lists
    distinct frames, its own frame first; unused slots repeat nothing (weight 0 on a spare frame)."""
    D1, D2 = finite_difference_operators(frames, dt, cyclic)
    rows = []
    for i in range(frames):
        used = sorted(set(np.flatnonzero(D1[i]).tolist()) | set(np.flatnonzero(D2[i]).tolist()) | {i})
        rows.append([i] + [j for j in used if j != i])
    width = max(len(r) for r in rows)
    index = np.empty((frames, width), dtype=int)
    for i, r in enumerate(rows):
        spare = [j for j in range(frames) if j not in r][: width - len(r)]
        index[i] = r + spare
    velocity = np.take_along_axis(D1, index, axis=1)
    acceleration = np.take_along_axis(D2, index, axis=1)
    return index, velocity, acceleration
