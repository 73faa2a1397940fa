"""A primal active-set solver for the edit step's least-norm QP, on the sparse KKT system.

    min |u|^2   s.t.   A u = b,   G u <= h

The KKT matrix of the equalities, K = [[I, A'], [A, -delta I]], is factorised once (sparse LU;
delta regularises dependent rows of A, such as a planar leg's sideways foot row on a planned
base, and iterative refinement against delta = 0 removes its error). Inequalities of the
working set are treated as equalities by bordering K with their rows, through a small dense
Schur complement, so a pass costs one solve per new row instead of a new factorisation. Each
pass adds the most violated inequality or drops one whose multiplier has the wrong sign; in an
edit step few inequalities are active, so a few passes settle it. If it does not settle, the
caller falls back to an interior-point solver (Clarabel). On the bundled quadrupeds this is
about 5x faster than ProxQP (benchmarks/qp_solvers.py and the README's "Speed").
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl

REGULARIZATION = 1e-10
REFINEMENT_STEPS = 5
FEASIBILITY_TOLERANCE = 1e-9


class _BorderedKKT:
    """Solves [[K, B], [B', -delta I]] [y; mu] = [r; s] with K factorised once, B = [G_W'; 0]."""

    def __init__(self, A: sp.csc_matrix, G: sp.csr_matrix):
        n, m = A.shape[1], A.shape[0]
        self.n, self.G = n, G
        identity = sp.identity(n, format="csc")
        self.K = sp.bmat([[identity, A.T], [A, None]], format="csc")
        self.lu = spl.splu(sp.bmat([[identity, A.T], [A, -REGULARIZATION * sp.identity(m)]], format="csc"))
        self.columns: dict[int, np.ndarray] = {}  # K^-1 B for each inequality row ever bordered

    def _border(self, row: int) -> np.ndarray:
        if row not in self.columns:
            b = np.zeros(self.K.shape[0])
            b[: self.n] = self.G[row].toarray().ravel()
            self.columns[row] = self.lu.solve(b)
        return self.columns[row]

    def _solve_regularized(self, working: list[int], r: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        y0 = self.lu.solve(r)
        if not working:
            return y0, np.zeros(0)
        Z = np.column_stack([self._border(k) for k in working])
        B = self.G[working].toarray()  # (w, n): B' y picks the u part
        schur = B @ Z[: self.n] + REGULARIZATION * np.eye(len(working))
        mu = np.linalg.solve(schur, B @ y0[: self.n] - s)
        return y0 - Z @ mu, mu

    def solve(self, working: list[int], b: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(u, multipliers of the working rows) for the equalities plus the working rows."""
        r = np.concatenate([np.zeros(self.n), b])
        s = h[working]
        y, mu = self._solve_regularized(working, r, s)
        B = self.G[working] if working else None
        for _ in range(REFINEMENT_STEPS):  # against the unregularised system
            residual_r = r - self.K @ y
            if working:
                residual_r[: self.n] -= B.T @ mu
                residual_s = s - B @ y[: self.n]
            else:
                residual_s = np.zeros(0)
            dy, dmu = self._solve_regularized(working, residual_r, residual_s)
            y, mu = y + dy, mu + dmu
        return y[: self.n], mu


def solve_least_norm_qp(A: sp.csc_matrix, b: np.ndarray, G: sp.csr_matrix, h: np.ndarray, max_passes: int = 30) -> np.ndarray | None:
    """u solving the QP, or None when the working set did not settle (use a general QP solver)."""
    G = sp.csr_matrix(G)
    try:
        kkt = _BorderedKKT(sp.csc_matrix(A), G)
    except RuntimeError:  # singular KKT matrix
        return None
    working: list[int] = []
    for _ in range(max_passes):
        try:
            u, multipliers = kkt.solve(working, b, h)
        except np.linalg.LinAlgError:  # the working rows depend on each other
            return None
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
