"""How the motion becomes variables, and where constraints hold: the transcription.

- `hermite` (the default for new work): one C2 quintic Hermite curve per coordinate
  (plan/trajectory.py) with q, v = qd and a = qdd as variables at every frame; forces are
  variables, and the equation of motion and every per-node limit hold, at the frames and at
  `collocation` points inside every interval. Velocities and accelerations are the curve's exact
  derivatives, so what holds at the nodes is what the exports, the replay and the dense check read.
- `frames` (the paper's, kept to reproduce its tables): q per frame, qd and qdd finite differences
  of q (plan/motion_plan.py), every constraint at the frames only.

Either way each node's (q, qd, qdd) is a fixed linear combination of a few knot variables of x (a
`NodeStencil`), so every set that reads the motion at the nodes fills banded Jacobian blocks.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from comorph.plan.motion_plan import finite_difference_stencils
from comorph.plan.trajectory import Collocation
from comorph.problem.layout import VariableLayout
from comorph.spec import Transcription as TranscriptionKind  # the spec's choice: HERMITE or FRAMES


def weighted_sum(index: np.ndarray, weights: np.ndarray, x):
    """sum_s w[s] x[index[s, :]] for one node's stencil (index (width, n), weights (width,)), as SX of
    a symbolic x (the NLP's form of what NodeStencil computes numerically)."""
    return sum(float(w) * x[row.tolist()] for w, row in zip(weights, index) if w != 0.0) + ca.SX.zeros(index.shape[1])


@dataclass(frozen=True)
class NodeStencil:
    """At every node, (q, qd, qdd) = weights (nodes, width) times x[index] (nodes, width, nq), per coordinate.

    `position_index`/`position_weights` is the (narrower) stencil of q alone: for the frame
    transcription a node's q is its frame's own q."""

    index: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    position_index: np.ndarray
    position_weights: np.ndarray

    def positions(self, x: np.ndarray) -> np.ndarray:
        """(nodes, nq) q at every node."""
        return np.einsum("ns,nsj->nj", self.position_weights, x[self.position_index])

    def motion(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd) at every node, each (nodes, nq)."""
        window = x[self.index]
        return tuple(np.einsum("ns,nsj->nj", w, window) for w in (self.position, self.velocity, self.acceleration))


@dataclass(frozen=True)
class Transcription:
    """The nodes of a plan of `frames` frames `dt` apart, and which knot variables each node reads."""

    kind: TranscriptionKind
    frames: int
    dt: float
    cyclic: bool = False
    points_per_interval: int = 3  # hermite only: interior collocation points per interval

    @cached_property
    def collocation(self) -> Collocation:
        return Collocation.uniform(self.frames, self.dt, self.points_per_interval if self.kind is TranscriptionKind.HERMITE else 0)

    def refined(self, factor: int) -> Transcription:
        """The same curve with `factor` times as many points per node spacing (its points
        include every node of this one)."""
        return Transcription(self.kind, self.frames, self.dt, self.cyclic, factor * (self.points_per_interval + 1) - 1)

    @property
    def has_derivative_knots(self) -> bool:
        """True when v and a are variables at every frame (the Hermite curve)."""
        return self.kind is TranscriptionKind.HERMITE

    @property
    def nodes(self) -> int:
        return self.collocation.n_nodes

    @property
    def node_times(self) -> np.ndarray:
        return self.collocation.times

    @property
    def node_of_frame(self) -> np.ndarray:
        return self.collocation.node_of_frame

    @property
    def frame_of_node(self) -> np.ndarray:
        """(nodes,) the frame a node is, or -1 inside an interval."""
        return self.collocation.frame_of_node

    @property
    def node_interval(self) -> np.ndarray:
        """(nodes,) the interval k = [frame k, frame k + 1] a node lies in (a frame node: the one it starts)."""
        return self.collocation.interval

    def node_stance(self, stance: np.ndarray, support: np.ndarray | None = None) -> np.ndarray:
        """(nodes, contacts) the feet that carry a force at every node, from the per-frame schedule
        (frames, contacts). Inside an interval, a foot in stance at both ends, so every lift-off and
        touch-down happens at a frame node and an interval holds at most one change per foot. A
        frame node carries the feet of `support` (MotionPlan.continuous_support: a foot lifting
        off or touching down at the frame carries none there); the frame's stance if not given."""
        if self.kind is TranscriptionKind.FRAMES:
            return stance
        k = self.node_interval
        inside = stance[k] & stance[k + 1]
        frame = self.frame_of_node
        at_frames = stance if support is None else support
        return np.where((frame >= 0)[:, None], at_frames[np.maximum(frame, 0)], inside)

    def node_label(self, node: int) -> str:
        """A node in words for messages: 'frame 3' or 't = 0.412 s'."""
        frame = int(self.frame_of_node[node])
        return f"frame {frame}" if frame >= 0 else f"t = {self.node_times[node]:.3f} s"

    def stencil(self, q_index: np.ndarray, v_index: np.ndarray | None = None, a_index: np.ndarray | None = None) -> NodeStencil:
        """The node stencil over x for the layout's index arrays (each (frames, nq))."""
        if self.kind is TranscriptionKind.FRAMES:
            frames, velocity, acceleration = finite_difference_stencils(self.frames, self.dt, self.cyclic)
            position = np.zeros(velocity.shape)
            position[:, 0] = 1.0  # a stencil lists its own frame first
            return NodeStencil(q_index[frames], position, velocity, acceleration, q_index[:, None, :], np.ones((self.frames, 1)))
        knots, position, velocity, acceleration = self.collocation.stencil()
        # Knot variable 3j + b is block b (q, v, a) of frame j.
        blocks = np.stack([q_index, v_index, a_index])  # (3, frames, nq)
        index = blocks[knots % 3, knots // 3]  # (nodes, 6, nq)
        return NodeStencil(index, position, velocity, acceleration, index, position)


def plan_transcription(plan) -> Transcription:
    """The transcription a motion plan asks for."""
    kind = TranscriptionKind(plan.transcription)
    return Transcription(kind, plan.frames, plan.dt, plan.cyclic, plan.collocation)


def motion_layout(robot, plan, motion_start: int | None = None, total_size: int | None = None) -> VariableLayout:
    """The variable layout of a robot performing a plan in the plan's transcription."""
    transcription = plan_transcription(plan)
    stance = transcription.node_stance(plan.stance(), plan.continuous_support())
    return VariableLayout(
        robot.np, plan.frames, robot.nq, robot.na, stance, plan.has_plan_scale, motion_start, total_size,
        node_count=transcription.nodes, derivative_knots=transcription.has_derivative_knots,
    )
