"""The reference a physics replay tracks: the motion as the problem defines it in continuous time.

The replay reads the same curve as the optimiser, the exports, the views and the dense check:
`problem.motion_curve(x)` gives q(t) and its exact derivatives for every robot, with or without
contacts, and its inverse dynamics (with the planned contact forces, `problem.forces_at`) the
actuator forces a computed-torque controller sends. No other interpolation of q happens here, so what the replay tracks is what the
verification checks (joint, stroke and foot limits between frames) and what a CSV export writes.

With the frame transcription the curve is a C2 cubic spline through the frames; on a legged
robot it moves a stance foot a few millimetres between frames (2.4 mm on the servo quadruped's
walk, into the ground), which the dense check reports as a stance foot leaving the ground rather than the replay
hiding it.
"""

from __future__ import annotations

import math

import numpy as np

from comorph.problem.problem import CoDesignProblem

# s: the inverse dynamics are evaluated at most this far apart and linear between (a replay with
# contacts steps every 0.1 ms; at every step Pinocchio took a minute of a 4 s walk's replay)
FEED_FORWARD_SPACING = 1e-3


def reference_motion(problem: CoDesignProblem, x: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(q_ref, qd_ref), each (len(times), nq), of x's motion curve at `times` (s, within the plan)."""
    curve = problem.motion_curve(x)
    # A physics step grid may end a rounding error past the last frame: clip onto the curve.
    q, qd, _ = curve.evaluate(np.clip(np.asarray(times, dtype=float), curve.times[0], curve.times[-1]))
    return q, qd


def velocity_reference(problem: CoDesignProblem, x: np.ndarray, times: np.ndarray) -> np.ndarray:
    """qd_ref (len(times), nq) at `times`, extended past the plan's ends along the curve's end
    accelerations (the half steps before the first and after the last frame)."""
    curve = problem.motion_curve(x)
    times = np.asarray(times, dtype=float)
    inside = np.clip(times, curve.times[0], curve.times[-1])
    _, qd, qdd = curve.evaluate(inside)
    return qd + (times - inside)[:, None] * qdd


def reference_forces(problem: CoDesignProblem, x: np.ndarray, times: np.ndarray) -> np.ndarray:
    """The actuator forces (len(times), na) the motion curve needs at `times`: its inverse dynamics
    (Pinocchio's RNEA on the exported URDF, with the planned contact forces; replay/dense_dynamics),
    the feed-forward a computed-torque controller sends. They equal the planned forces at the force
    nodes; between nodes the planned forces are linear and the dynamics are not (on the optimised
    UR5 the difference left the shoulder 2.8 mrad behind and its servo 5 N m above the plan). Where
    the inverse dynamics have no actuator force (a four-bar past its toggle) the planned one stands."""
    from comorph.replay.dense_dynamics import dense_dynamics  # Pinocchio is imported only to replay

    times = np.clip(np.asarray(times, dtype=float), problem.node_times[0], problem.node_times[-1])
    start, end = (times.min(), times.max()) if times.size else (0.0, 0.0)
    samples = max(2, math.ceil((end - start) / FEED_FORWARD_SPACING - 1e-9) + 1)
    grid = times if len(times) <= samples else np.linspace(start, end, samples)
    dynamics = dense_dynamics(problem, x, grid)
    force = np.where(np.isfinite(dynamics.actuator_force), dynamics.actuator_force, dynamics.planned_force)
    if grid is times:
        return force
    return np.stack([np.interp(times, grid, column) for column in force.T], axis=-1).reshape(len(times), -1)
