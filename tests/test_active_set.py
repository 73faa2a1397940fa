"""The active-set QP of the edit step against Clarabel (tight tolerances) on random least-norm QPs."""

import numpy as np
import pytest
import qpsolvers
import scipy.sparse as sp

from comorph.solve.active_set import solve_least_norm_qp


@pytest.mark.parametrize("seed", range(12))
def test_active_set_matches_clarabel_on_random_problems(seed):
    rng = np.random.default_rng(seed)
    n, m, k = 40, 15, 60
    A = sp.random(m, n, density=0.3, random_state=seed, format="csc")
    if seed % 3 == 0:  # dependent equality rows, consistent right-hand side
        A = sp.vstack([A, A[:3] * 2.0], format="csc")
    x_feasible = rng.normal(size=n)
    b = A @ x_feasible
    G = sp.random(k, n, density=0.2, random_state=seed + 100, format="csr")
    h = G @ x_feasible + rng.uniform(0.0, 0.5, size=k)  # x_feasible satisfies them: feasible QP
    u = solve_least_norm_qp(A, b, G, h)
    tight = {"tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12, "tol_feas": 1e-12}  # defaults are only ~1e-5 accurate here
    reference = qpsolvers.solve_qp(2 * sp.identity(n, format="csc"), np.zeros(n), G.tocsc(), h, A, b, solver="clarabel", **tight)
    assert u is not None
    assert np.abs(A @ u - b).max() < 1e-9 and (G @ u - h).max() < 1e-9
    assert np.allclose(u, reference, atol=1e-8)
