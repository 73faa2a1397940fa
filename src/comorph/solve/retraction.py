"""Retraction onto the manifold with the design held fixed (paper section 4.6.2).

First joint positions from the kinematic residuals, frame by frame (Gauss-Newton with
minimum-norm steps, so a redundant arm moves as little as possible), then actuator forces
from the equation of motion (least squares, exact because it is affine in the forces).
"""

from __future__ import annotations

import numpy as np

from comorph.problem.problem import CoDesignProblem

TRACKING_TOLERANCE = 1e-12  # m
MAX_GAUSS_NEWTON_ITERATIONS = 20


def retract_joint_positions(problem: CoDesignProblem, x: np.ndarray) -> np.ndarray:
    layout = problem.layout
    design = layout.design(x)
    q = layout.q(x).copy()
    if problem.tracking.rows == 0:
        return q
    for _ in range(MAX_GAUSS_NEWTON_ITERATIONS):
        residual, jacobian = problem.tracking.per_frame(q, design)
        if np.abs(residual).max() < TRACKING_TOLERANCE:
            break
        q -= np.einsum("fjm,fm->fj", np.linalg.pinv(jacobian), residual)
    return q


def retract(problem: CoDesignProblem, x: np.ndarray) -> np.ndarray:
    """A point with x's design whose motion satisfies the residuals as well as it can."""
    x = x.copy()
    x[problem.layout.q_index] = retract_joint_positions(problem, x)
    return problem.with_forces(x)
