"""A motion plan: N frames a time step apart, with a world target per end effector and frame."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from comorph.spec import Spec


@dataclass(frozen=True)
class MotionPlan:
    frames: int
    dt: float
    targets: dict[str, np.ndarray]  # end-effector name -> (frames, 3) world positions
    initial_pose: np.ndarray | None  # IK seed at the first frame (rad), or None for zeros

    @property
    def times(self) -> np.ndarray:
        return np.arange(self.frames) * self.dt


def plan_from_spec(spec: Spec) -> MotionPlan:
    task = spec.task
    seed = None if task.initial_pose_deg is None else np.deg2rad(task.initial_pose_deg)
    targets = {name: np.asarray(rows, dtype=float) for name, rows in task.targets.items()}
    return MotionPlan(task.frames, task.duration / (task.frames - 1), targets, seed)


def finite_difference_stencils(frames: int, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Three-frame stencils for qd and qdd at every frame of a non-cyclic plan.

    Returns (frame indices, velocity weights, acceleration weights), each (frames, 3), so that
    qd_i = sum_s wv[i,s] q[idx[i,s]] and qdd_i = sum_s wa[i,s] q[idx[i,s]]. Interior frames
    use central differences; the first and last use one-sided second-order velocity
    differences and the acceleration of their neighbour's stencil (no rest is assumed).
    """
    if frames < 3:
        raise ValueError("finite differences need at least 3 frames")
    index = np.empty((frames, 3), dtype=int)
    velocity = np.empty((frames, 3))
    acceleration = np.empty((frames, 3))
    for i in range(frames):
        if i == 0:
            index[i] = (0, 1, 2)
            velocity[i] = (-1.5, 2.0, -0.5)
        elif i == frames - 1:
            index[i] = (frames - 3, frames - 2, frames - 1)
            velocity[i] = (0.5, -2.0, 1.5)
        else:
            index[i] = (i - 1, i, i + 1)
            velocity[i] = (-0.5, 0.0, 0.5)
        acceleration[i] = (1.0, -2.0, 1.0)
    return index, velocity / dt, acceleration / dt**2
