"""A primal active-set solver for the edit step's least-norm QP, on the sparse KKT system.

    min |u|^2   s.t.   A u = b,   G u <= h

Each pass solves the equality-constrained problem with the inequalities of the working set
treated as equalities, through one sparse LU of the (slightly regularised, then refined) KKT
matrix [[I, E'], [E, 0]], then adds the most violated inequality or drops one whose
multiplier has the wrong sign. In an edit step few inequalities are active, so one or two
factorizations usually settle it; if it does not settle within a few passes the caller falls
back to an interior-point solver (Clarabel). On the bundled quadrupeds it is about 5x faster
than ProxQP (benchmarks/qp_solvers.py and the README's "Speed").
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl

# On the multiplier block: makes the KKT matrix regular when rows of E depend on each other
# (a planar leg's sideways foot row repeats the base rows); iterative refinement against the
# unregularised system then removes the regularisation's error for a consistent system.
REGULARIZATION = 1e-10
REFINEMENT_STEPS = 5
FEASIBILITY_TOLERANCE = 1e-9


def solve_least_norm_qp(A: sp.csc_matrix, b: np.ndarray, G: sp.csr_matrix, h: np.ndarray, max_passes: int = 20) -> np.ndarray | None:
    """u solving the QP, or None when the working set did not settle (use a general QP solver)."""
    n, m = A.shape[1], A.shape[0]
    G = sp.csr_matrix(G)
    working: list[int] = []
    identity = sp.identity(n, format="csc")
    for _ in range(max_passes):
        E = sp.vstack([A, G[working]], format="csc") if working else A
        rows = E.shape[0]
        K = sp.bmat([[identity, E.T], [E, None]], format="csc")
        regularized = sp.bmat([[identity, E.T], [E, -REGULARIZATION * sp.identity(rows)]], format="csc")
        rhs = np.concatenate([np.zeros(n), b, h[working]])
        try:
            lu = spl.splu(regularized)
        except RuntimeError:  # singular KKT matrix
            return None
        solution = lu.solve(rhs)
        for _ in range(REFINEMENT_STEPS):
            solution += lu.solve(rhs - K @ solution)
        u, multipliers = solution[:n], solution[n + m :]
        if working and multipliers.min() < -FEASIBILITY_TOLERANCE:
            working.pop(int(np.argmin(multipliers)))  # this bound pulls the wrong way: release it
            continue
        violation = G @ u - h
        violation[working] = 0.0
        worst = int(np.argmax(violation)) if violation.size else 0
        if not violation.size or violation[worst] <= FEASIBILITY_TOLERANCE:
            return u
        working.append(worst)  # one at a time: adding all violated rows overshoots and then unwinds
    return None
