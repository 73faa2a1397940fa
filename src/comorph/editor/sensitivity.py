"""How the peak actuator force responds to each design parameter: d peak / d p_k along the manifold.

Hold every design parameter but p_k, change p_k by one unit, and let the motion follow as the edit
step would (the implicit function theorem on r(x) = 0): the tangent dz is the least S-norm
solution of  A1z dz = -A1[:, p_k],  the parameter-mode step's linear solve for a unit change
without its inequality rows (inactive for a small change) and before the retraction. The peak
is a force at a node (one variable of x) or between nodes (a function of x,
problem/between_forces.py); its derivative is its gradient along the tangent plus its own
dependence on p_k, signed like the force. One factorisation serves every parameter.
"""

from __future__ import annotations

import numpy as np

from comorph.problem.problem import CoDesignProblem
from comorph.solve.edit_step import Linearization, StepWeights, weight_vector
from comorph.solve.retraction import least_norm_solver


def peak_sensitivities(problem: CoDesignProblem, x: np.ndarray, lin: Linearization | None = None, weights: StepWeights = StepWeights()) -> dict[str, float]:
    """d peak / d p for every design parameter (N or N m per m), the others held."""
    lin = lin or Linearization.at(problem, x)
    layout = problem.layout
    design = np.asarray(layout.design_index)
    free = np.setdiff1d(np.arange(layout.size), design)
    solve = least_norm_solver(lin.A1[:, free].tocsc(), weight_vector(problem, weights)[free])
    gradient = problem.peak_gradient(x, problem.peak(x))  # d|F|/dx of the peak force, at a node or between
    columns = lin.A1[:, design].toarray()
    # A1z dz = -A1y e_k is least_norm_solver's A dx = -r with r = A1y e_k.
    return {name: float(gradient[free] @ solve(columns[:, k]) + gradient[design[k]]) for k, name in enumerate(problem.robot.parameter_names)}
