"""A primal active-set solver for the edit step's least-norm QP, on the sparse KKT system.

    min |u|^2   s.t.   A u = b,   G u <= h

Each pass solves the equality-constrained problem with the inequalities of the working set
treated as equalities, through one sparse LU of the KKT matrix [[I, E'], [E, -delta I]], then
adds the violated inequalities and drops those whose multiplier has the wrong sign. In an edit
step few inequalities are active, so one or two factorizations usually settle it; if it does
not settle within a few passes the caller falls back to ProxQP. Measured on the bundled
quadruped (578 variables, 508 equalities, 620 inequalities) it takes 15 ms where ProxQP takes
110 ms (see README, "Speed").
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl

REGULARIZATION = 1e-12  # on the multiplier block: tolerates dependent rows in E
FEASIBILITY_TOLERANCE = 1e-9


def solve_least_norm_qp(A: sp.csc_matrix, b: np.ndarray, G: sp.csr_matrix, h: np.ndarray, max_passes: int = 12) -> np.ndarray | None:
    """u solving the QP, or None when the working set did not settle (use a general QP solver)."""
    n, m = A.shape[1], A.shape[0]
    G = sp.csr_matrix(G)
    working: list[int] = []
    identity = sp.identity(n, format="csc")
    for _ in range(max_passes):
        E = sp.vstack([A, G[working]], format="csc") if working else A
        rows = E.shape[0]
        K = sp.bmat([[identity, E.T], [E, -REGULARIZATION * sp.identity(rows)]], format="csc")
        try:
            solution = spl.splu(K).solve(np.concatenate([np.zeros(n), b, h[working]]))
        except RuntimeError:  # singular KKT matrix
            return None
        u, multipliers = solution[:n], solution[n + m :]
        if working and multipliers.min() < -FEASIBILITY_TOLERANCE:
            working.pop(int(np.argmin(multipliers)))  # this bound pulls the wrong way: release it
            continue
        violation = G @ u - h
        violated = [int(k) for k in np.flatnonzero(violation > FEASIBILITY_TOLERANCE) if k not in working]
        if not violated:
            return u
        working += violated
    return None
