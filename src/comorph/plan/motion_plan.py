"""A motion plan: N frames a time step apart, with a world target per end effector and frame,
and for legged robots the base trajectory, the contact schedule and the plan scale bounds."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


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
    transcription: str = "frames"  # "hermite": one quintic curve, constraints at collocation points too
    collocation: int = 3  # hermite: interior collocation points per interval
    swing_clearance: float = 0.0  # hermite: a swing foot's least height above the ground between frames (m)
    swing_approach_jerk: float = 0.0  # hermite: m/s^3, least height + j t^3 / 6 at t from the foot's nearest contact change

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

    def continuous_support(self) -> np.ndarray:
        """(frames, n_contacts) booleans: the feet that carry the robot at each frame of a
        continuous curve, in stance over both intervals next to the frame. A foot that lifts off
        (touches down) at a frame leaves the ground just after (before) it, so it carries no force
        at the frame itself: its force has fallen to zero while it still stood, and the
        collocation points next to the frame are balanced without it. A cyclic plan wraps around
        (its last frame is its first one period later)."""
        stance = self.stance()
        if not stance.size:
            return stance
        before = np.vstack([stance[-2:-1] if self.cyclic else stance[:1], stance[:-1]])
        after = np.vstack([stance[1:], stance[1:2] if self.cyclic else stance[-1:]])
        return stance & before & after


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
