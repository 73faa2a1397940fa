"""The active-set QP of the edit step against Clarabel (tight tolerances) on random least-norm QPs."""

import numpy as np
import pytest
import qpsolvers
import scipy.sparse as sp

from comorph.solve.active_set import MAX_PASSES, LeastNormQP, _BorderedKKT, _dual_passes, solve_least_norm_qp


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


@pytest.mark.parametrize("seed", range(4))
def test_dependent_rows_whose_right_hand_sides_disagree_get_the_least_squares_answer(seed):
    """A point's own residual can make dependent equality rows disagree (6e-7 on Tetrabot's walk).
    No u satisfies them; the answer must be the one for their average, as the regularised solve
    gives, not drift while refinement chases an exact solution (which grows the multipliers
    without bound: 0.002 past an inequality after 5 steps on the walk, and the passes cycled)."""
    rng = np.random.default_rng(seed)
    n, m, k = 40, 15, 60
    A = sp.random(m, n, density=0.3, random_state=seed, format="csc")
    A2 = sp.vstack([A, A[:3]], format="csc")  # three rows twice
    x_feasible = rng.normal(size=n)
    b = A @ x_feasible
    disagreement = 1e-6 * rng.choice([-1.0, 1.0], size=3)
    b2 = np.concatenate([b, b[:3] + disagreement])
    G = sp.random(k, n, density=0.2, random_state=seed + 100, format="csr")
    h = G @ x_feasible + rng.uniform(0.0, 0.5, size=k)
    u = solve_least_norm_qp(A2, b2, G, h)
    averaged = b.copy()
    averaged[:3] += disagreement / 2.0
    tight = {"tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12, "tol_feas": 1e-12}
    reference = qpsolvers.solve_qp(2 * sp.identity(n, format="csc"), np.zeros(n), G.tocsc(), h, A, averaged, solver="clarabel", **tight)
    assert u is not None
    assert (G @ u - h).max() < 1e-9
    assert np.abs(A2 @ u - b2).max() <= 0.5 * np.abs(disagreement).max() + 1e-10
    assert np.allclose(u, reference, atol=1e-8)


def test_a_refinement_step_that_raises_the_residual_is_undone(monkeypatch):
    """Refinement is kept only while it lowers the KKT residual: where it cannot (dependent rows
    that disagree, in exact arithmetic; here every correction is spoiled on purpose) the answer
    is the last one before the residual rose, not the drifted one."""
    rng = np.random.default_rng(7)
    n, m = 30, 12
    A = sp.random(m, n, density=0.3, random_state=7, format="csc")
    b = A @ rng.normal(size=n)
    G = sp.random(5, n, density=0.3, random_state=8, format="csr")
    kkt = _BorderedKKT(A, G)
    h = np.full(5, 10.0)
    refined, _ = kkt.solve([0, 1], b, h)
    original = _BorderedKKT._solve_regularized
    corrections = []

    def spoiled(self, working, r, s, y0=None, **options):
        y, mu = original(self, working, r, s, y0, **options)
        corrections.append(1)
        if len(corrections) > 1:  # the first call is the answer, the rest are refinement steps
            y = y + 1e-3 * rng.normal(size=y.shape)
        return y, mu

    monkeypatch.setattr(_BorderedKKT, "_solve_regularized", spoiled)
    u, _ = kkt.solve([0, 1], b, h)
    assert len(corrections) == 2  # one refinement step tried, undone, and no more
    assert np.allclose(u, refined, atol=1e-8)


def test_the_part_of_b_along_dependent_rows_is_what_no_step_meets():
    """LeastNormQP.unmeetable: nothing for a consistent right-hand side; for a row repeated with a
    right-hand side off by d, the d / 2 by which the best u misses each copy (callers allow it).
    (The regularisation leaves 1e-10 relative of a consistent b.)"""
    rng = np.random.default_rng(3)
    A = sp.random(15, 40, density=0.3, random_state=3, format="csc")
    A = sp.vstack([A, A[:1]], format="csc")
    b = A @ rng.normal(size=40)
    qp = LeastNormQP(A, sp.csr_matrix((0, 40)))
    assert qp.unmeetable(b) < 1e-9 * np.abs(b).max()
    off = b.copy()
    off[-1] += 1e-6
    assert qp.unmeetable(off) == pytest.approx(0.5e-6, rel=1e-3)


def knot_rows_problem(seed: int):
    """A motion-like QP: 10 knots of two frames, 4 nodes of 5 forces, 2 design columns; 30 rows
    that read only the knots and the design (more than the 12 columns they read: dependent, as a
    stance interval's rows at many collocation points), 8 that read a node's forces too."""
    from comorph.problem.banded_kkt import VariableStages

    rng = np.random.default_rng(seed)
    knots, forces, design = 10, 20, 2
    n = knots + forces + design
    node = np.concatenate([np.full(knots, -1), np.repeat(np.arange(4), 5), np.full(design, -1)])
    frame = np.concatenate([np.repeat([0.0, 1.0], 5), np.ones(forces), np.full(design, np.inf)])
    basis = rng.normal(size=(12, knots + design))
    knot_rows = np.zeros((30, n))
    knot_rows[:, np.r_[:knots, n - design : n]] = rng.normal(size=(30, 12)) @ basis / 3.0
    node_rows = np.zeros((8, n))
    for i in range(8):
        node_rows[i, knots + 5 * (i % 4) : knots + 5 * (i % 4) + 5] = rng.normal(size=5)
        node_rows[i, :knots] = rng.normal(size=knots)
    A = sp.csc_matrix(np.vstack([knot_rows, node_rows]))
    x_feasible = rng.normal(size=n)
    b = A @ x_feasible
    G = sp.random(40, n, density=0.3, random_state=seed + 100, format="csr")
    h = G @ x_feasible + rng.uniform(0.0, 0.5, size=40)
    return A, b, G, h, VariableStages(node, frame)


@pytest.mark.parametrize("seed", range(4))
def test_rows_that_read_only_knots_give_the_same_step_compressed(seed):
    """With `stages`, the KKT system holds an orthonormal basis of each group of knot-only rows
    (compress_knot_rows: 30 rows become 12): the QP's answer, its working set and the part of b
    no step meets are those of the uncompressed system, measured on the original rows."""
    A, b, G, h, stages = knot_rows_problem(seed)
    plain, compressed = LeastNormQP(A, G), LeastNormQP(A, G, stages)
    assert compressed.kkt.A.shape[0] == 12 + 8 < A.shape[0]
    u, v = plain.solve(b, h), compressed.solve(b, h)
    assert u is not None and v is not None
    assert np.allclose(u, v, atol=1e-9) and sorted(plain.working) == sorted(compressed.working)
    assert np.abs(A @ v - b).max() < 1e-9 and (G @ v - h).max() < 1e-9
    off = b.copy()
    off[:3] += 1e-6  # three knot rows off the others: only part of it can be met
    assert compressed.unmeetable(off) == pytest.approx(plain.unmeetable(off), rel=1e-6) and compressed.unmeetable(off) > 1e-7
    assert np.allclose(plain.solve(off, h), compressed.solve(off, h), atol=1e-9)


def test_an_entering_row_moves_the_answer_along_the_null_space_of_the_equalities_and_working_rows():
    """_BorderedKKT.entering against dense linear algebra: du is minus the row's projection onto
    the null space of the equalities and working rows, dmu its coefficients on the working rows
    (g = A' nu + G_W' (-dmu) + (-du)), the pivot |du|^2 and the norm |g|^2."""
    n, m = 30, 10
    A = sp.random(m, n, density=0.4, random_state=5, format="csc")
    G = sp.random(12, n, density=0.5, random_state=6, format="csr")
    kkt = _BorderedKKT(A, G)
    working, row = [2, 7, 4], 9
    du, dmu, pivot, norm = kkt.entering(working, row)
    g, G_W, dense_A = G[row].toarray().ravel(), G[working].toarray(), A.toarray()
    basis = np.vstack([dense_A, G_W])
    projection = g - basis.T @ np.linalg.lstsq(basis.T, g, rcond=None)[0]
    assert np.allclose(du, -projection, atol=1e-8)
    assert np.abs(dense_A @ du).max() < 1e-8 and np.abs(G_W @ du).max() < 1e-8
    assert pivot == pytest.approx(projection @ projection, rel=1e-6) and norm == pytest.approx(g @ g)
    coefficients = np.linalg.lstsq(basis.T, g, rcond=None)[0]
    assert np.allclose(-dmu, coefficients[m:], atol=1e-7)


@pytest.mark.parametrize("seed", range(6))
def test_nearly_parallel_rows_settle_and_match_clarabel(seed):
    """Rows a hair apart, as a swing foot's clearance rows at neighbouring collocation points:
    adding the most violated and releasing the most negative multiplier made such rows take
    turns; the dual passes alone settle at Clarabel's answer."""
    rng = np.random.default_rng(seed)
    n, m = 40, 12
    A = sp.random(m, n, density=0.3, random_state=seed, format="csc")
    x_feasible = rng.normal(size=n)
    b = A @ x_feasible
    base = rng.normal(size=(4, n))
    G_dense = np.vstack([base[k % 4] + 1e-4 * rng.normal(size=n) for k in range(80)])
    G = sp.csr_matrix(G_dense)
    h = G @ x_feasible + rng.uniform(0.0, 1e-3, size=80)
    qp = LeastNormQP(A, G)
    u = _dual_passes(qp.kkt, qp.G, b, h, MAX_PASSES, [])  # the dual passes alone, no second try
    tight = {"tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12, "tol_feas": 1e-12}
    reference = qpsolvers.solve_qp(2 * sp.identity(n, format="csc"), np.zeros(n), G.tocsc(), h, A, b, solver="clarabel", **tight)
    assert u is not None
    assert np.abs(A @ u - b).max() < 1e-9 and (G @ u - h).max() < 1e-9
    assert u @ u == pytest.approx(reference @ reference, rel=1e-6)


def test_a_row_the_equalities_fix_gives_its_margin_and_no_more():
    """A row in the span of the equality rows cannot move: asked 1e-4 inside its bound (a margin)
    where it stands 0.5e-4 short, the QP is infeasible; with `give` covering the shortfall the
    answer leaves that row where the equalities put it and meets every other row. With too
    little give it is still infeasible (no answer, or one the caller's checks reject)."""
    rng = np.random.default_rng(11)
    n, m = 30, 10
    A = sp.random(m, n, density=0.4, random_state=11, format="csc")
    x_feasible = rng.normal(size=n)
    b = A @ x_feasible
    fixed = A.T @ rng.normal(size=m)  # a combination of the equality rows
    others = sp.random(20, n, density=0.3, random_state=12, format="csr")
    G = sp.vstack([sp.csr_matrix(fixed.reshape(1, -1)), others], format="csr")
    value = float(fixed @ x_feasible)  # what the equalities make of the fixed row, for every u
    h = np.concatenate([[value - 0.5e-4], others @ x_feasible + rng.uniform(0.0, 0.5, size=20)])

    def infeasible(u) -> bool:  # no answer, or one that misses the equalities or a row (callers check both)
        return u is None or np.abs(A @ u - b).max() > 1e-7 or (G @ u - h).max() > 1e-7

    assert infeasible(LeastNormQP(A, G).solve(b, h))
    give = np.zeros(21)
    give[0] = 1e-4
    u = LeastNormQP(A, G).solve(b, h, give=give)
    assert u is not None
    assert float(fixed @ u) == pytest.approx(value, abs=1e-8)
    assert (others @ u - h[1:]).max() < 1e-9 and np.abs(A @ u - b).max() < 1e-9
    give[0] = 0.4e-4
    assert infeasible(LeastNormQP(A, G).solve(b, h, give=give))
