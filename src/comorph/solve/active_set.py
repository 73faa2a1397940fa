"""A dual active-set solver for the edit step's least-norm QP, on the sparse KKT system.

    min |u|^2   s.t.   A u = b,   G u <= h

The KKT matrix of the equalities, K = [[I, A'], [A, -delta I]], is factorised once (sparse LU;
delta regularises dependent rows of A, such as a planar leg's sideways foot row on a planned
base, and iterative refinement against delta = 0 removes its error). K is symmetric
quasi-definite, so it factorises without pivoting in a symmetric fill-reducing order: on the
bundled examples that is 1.8-4.4x faster to factorise and 1.5-3.9x faster to solve than
SuperLU's default partial pivoting, with a third of the fill and the same refined residual
(benchmarks/kkt_factorisation.py); if it fails, pivoting is used.
The factorisation depends only on A and G, so one serves every solve of an iteration (the
halved retries too). Inequalities of the
working set are treated as equalities by bordering K with their rows, through a small dense
Schur complement, so a pass costs one solve per new row instead of a new factorisation. The
passes are Goldfarb and Idnani's dual method (Math. Programming 27, 1983): from the least-norm
answer of the equalities, the most violated row enters, and a working row whose multiplier
reaches zero on the way leaves; the objective only grows, so no working set comes back. In an
edit step few inequalities are active, so a few passes settle it. If it does not settle, the
primal passes of earlier releases (add the most violated row, release the most negative
multiplier) get a try, then the caller falls back to an interior-point solver (Clarabel). On the bundled quadrupeds this is
about 5x faster than ProxQP (benchmarks/qp_solvers.py and the README's "Speed").
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl

from comorph.problem.banded_kkt import VariableStages, compress_knot_rows, factorize_kkt, kkt_order

REGULARIZATION = 1e-10
REFINEMENT_STEPS = 5
FEASIBILITY_TOLERANCE = 1e-9
# An entering row whose squared norm the equalities and working rows leave less than this share
# of depends on them: on the servo walk a swing row next to a lift-off leaves 1.4e-10 at 24 points
# an interval (held within its give); at 12 points such rows leave 1.4e-9 to 4e-9 and enter
# (with multipliers of 1e4, see SCHUR_REGULARIZATION); other rows leave 4e-5 to 7e-5.
DEPENDENT_SHARE = 1e-9
# The working rows' Schur complement is regularised far less than K: the dual passes let no
# dependent row in, and rows nearly spanned by the equalities enter with multipliers of 1e4,
# whose error at delta = 1e-10 missed working rows by 4e-6.
SCHUR_REGULARIZATION = 1e-14


def _factorize(K: sp.csc_matrix):
    """LU of the quasi-definite K: SuperLU's symmetric order without pivoting, else its pivoting."""
    try:
        lu = spl.splu(K, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0)
        if np.all(np.isfinite(lu.solve(np.ones(K.shape[0])))):
            return lu
    except RuntimeError:  # a zero pivot in that order
        pass
    return spl.splu(K)


class _BorderedKKT:
    """Solves [[K, B], [B', -delta I]] [y; mu] = [r; s] with K factorised once, B = [G_W'; 0]."""

    def __init__(self, A: sp.csc_matrix, G: sp.csr_matrix, stages: VariableStages | None = None):
        # The system holds Q'A (compress_knot_rows: fewer rows, the same steps and inequality
        # multipliers); `original` is A, against which callers measure a step.
        self.original = A
        self.basis = None
        if stages is not None:
            A, self.basis = compress_knot_rows(A, stages)
        n, m = A.shape[1], A.shape[0]
        self.n, self.A, self.G = n, A, G
        identity = sp.identity(n, format="csc")
        self.K = sp.bmat([[identity, A.T], [A, None]], format="csc")
        order = None if stages is None else kkt_order(A, stages)
        self.lu = factorize_kkt(sp.bmat([[identity, A.T], [A, -REGULARIZATION * sp.identity(m)]], format="csc"), order, _factorize)
        # Every inequality row ever bordered, in the order first seen: its dense row of G, its
        # column K^-1 [g; 0], and the Gram matrix of rows times columns, grown by one row and
        # column each time, so a pass costs O(w n) rather than O(w^2 n) for w working rows.
        self.position: dict[int, int] = {}
        self.count = 0
        self.rows = np.zeros((8, n))  # grown by doubling: appending stays O(new rows)
        self.columns = np.zeros((self.K.shape[0], 8))
        self.gram = np.zeros((8, 8))

    def _grow(self, needed: int) -> None:
        capacity = self.rows.shape[0]
        if needed <= capacity:
            return
        capacity = max(needed, 2 * capacity)
        rows, columns, gram = np.zeros((capacity, self.n)), np.zeros((self.K.shape[0], capacity)), np.zeros((capacity, capacity))
        c = self.count
        rows[:c], columns[:, :c], gram[:c, :c] = self.rows[:c], self.columns[:, :c], self.gram[:c, :c]
        self.rows, self.columns, self.gram = rows, columns, gram

    def _positions(self, working: list[int]) -> np.ndarray:
        new = [k for k in dict.fromkeys(working) if k not in self.position]
        if new:
            rows = self.G[new].toarray()
            right = np.zeros((self.K.shape[0], len(new)))
            right[: self.n] = rows.T
            columns = self.lu.solve(right)
            old, end = self.count, self.count + len(new)
            self._grow(end)
            self.rows[old:end], self.columns[:, old:end] = rows, columns
            self.gram[:end, old:end] = self.rows[:end] @ columns[: self.n]
            self.gram[old:end, :old] = rows @ self.columns[: self.n, :old]
            for j, k in enumerate(new):
                self.position[k] = old + j
            self.count = end
        return np.array([self.position[k] for k in working], dtype=int)

    def _working_rows(self, working: list[int]) -> np.ndarray:
        return self.rows[self._positions(working)]

    def _solve_regularized(self, working: list[int], r: np.ndarray, s: np.ndarray, y0: np.ndarray | None = None, schur_regularization: float = SCHUR_REGULARIZATION) -> tuple[np.ndarray, np.ndarray]:
        y0 = self.lu.solve(r) if y0 is None else y0
        if not working:
            return y0, np.zeros(0)
        index = self._positions(working)
        Z = self.columns[:, index]
        B = self.rows[index]  # (w, n): B' y picks the u part
        schur = self.gram[np.ix_(index, index)] + schur_regularization * np.eye(len(working))
        mu = np.linalg.solve(schur, B @ y0[: self.n] - s)
        return y0 - Z @ mu, mu

    def entering(self, working: list[int], row: int) -> tuple[np.ndarray, np.ndarray, float, float]:
        """How the answer moves as `row` enters with multiplier t (Goldfarb and Idnani's step):
        du, dmu per unit of t for u and the working rows' multipliers, the row's pivot (the part
        of its squared norm that the equalities and the working rows leave: the rate at which t
        closes its violation) and its squared norm. All from the Gram matrix and the row's
        bordered column: no new factorisation and one small dense solve."""
        index = self._positions([*working, row])
        W, p = index[:-1], index[-1]
        coupling = self.gram[W, p]
        weights = np.linalg.solve(self.gram[np.ix_(W, W)] + SCHUR_REGULARIZATION * np.eye(len(W)), coupling) if len(W) else np.zeros(0)
        du = self.columns[: self.n, W] @ weights - self.columns[: self.n, p]
        return du, -weights, float(self.gram[p, p] - coupling @ weights), float(self.rows[p] @ self.rows[p])

    def solve(
        self,
        working: list[int],
        b: np.ndarray,
        h: np.ndarray,
        y0: np.ndarray | None = None,
        refine: bool = True,
        equalities: bool = True,
        schur_regularization: float = SCHUR_REGULARIZATION,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(u, multipliers of the working rows) for the equalities plus the working rows; y0 is
        K^-1 [0; b] if the caller has it (it is the same for every working set). Unrefined, the
        answer carries the regularisation's error (relative 1e-10): enough to pick the next row.
        Refinement removes it; with `equalities` False only from the working rows, which are then
        met exactly while A u = b keeps its regularised least-norm answer."""
        r = np.concatenate([np.zeros(self.n), b])
        s = h[working]
        y, mu = self._solve_regularized(working, r, s, y0, schur_regularization=schur_regularization)
        B = self._working_rows(working) if working else None
        size = 1.0 + max(np.abs(r).max(initial=0.0), np.abs(s).max(initial=0.0))
        previous = None  # (residual, y, mu) before the last refinement step
        for _ in range(REFINEMENT_STEPS if refine else 0):  # against the unregularised system
            residual_r = r - self.K @ y if equalities else np.zeros_like(r)
            if working:
                if equalities:
                    residual_r[: self.n] -= B.T @ mu
                residual_s = s - B @ y[: self.n]
            else:
                residual_s = np.zeros(0)
            residual = max(np.abs(residual_r).max(initial=0.0), np.abs(residual_s).max(initial=0.0))
            if residual <= 1e-14 * size:
                break  # refined to rounding: more steps change nothing
            if previous is not None and residual > previous[0]:
                # Dependent rows whose right-hand sides disagree (a point's own residual, 6e-7 on
                # Tetrabot's walk) have no exact solution: refining towards one grows the
                # multipliers without bound and drifts u (0.002 past an inequality in 5 steps,
                # while the residual first rose, 8.11e-7 to 8.15e-7). Keep the better answer.
                y, mu = previous[1], previous[2]
                break
            previous = (residual, y, mu)
            dy, dmu = self._solve_regularized(working, residual_r, residual_s, schur_regularization=schur_regularization)
            y, mu = y + dy, mu + dmu
        return y[: self.n], mu

    def compressed(self, b: np.ndarray) -> np.ndarray:
        """The right-hand side of the system's rows (Q'b) for that of A's rows."""
        return b if self.basis is None else self.basis @ b

    def initial(self, b: np.ndarray) -> np.ndarray:
        """K^-1 [0; b], b of the system's rows."""
        return self.lu.solve(np.concatenate([np.zeros(self.n), b]))

    def met(self, b: np.ndarray) -> np.ndarray:
        """A u for the regularised least-norm u of A u = b, both in A's own rows (not Q'A's)."""
        return self.original @ self.initial(self.compressed(b))[: self.n]

    def consistent(self, b: np.ndarray) -> np.ndarray:
        """The part of b (of the system's rows) that steps can meet, A u for the regularised
        least-norm u of A u = b: b less its component along dependent rows whose right-hand sides
        disagree, which no u satisfies and which refinement would chase with ever larger multipliers."""
        return self.A @ self.initial(b)[: self.n]


# The dual passes cannot cycle, so this bounds only time (one row in or out a pass): the servo
# walk's end game, 17 000 rows, settles in about 370 passes and 1 s, where Clarabel stopped at its
# iteration limit after 96 s.
MAX_PASSES = 2000
# The primal passes can cycle: past this many a general QP solver is faster (near a legged minimax
# optimum with 10^4 rows they ran 20 s and still did not settle).
PRIMAL_MAX_PASSES = 300


class LeastNormQP:
    """The QP's constraint matrices, factorised once; `solve(b, h)` for any right-hand sides."""

    def __init__(self, A: sp.csc_matrix, G: sp.csr_matrix, stages: VariableStages | None = None):
        """`stages`: where each variable sits in time, for a factorisation linear in the nodes (banded_kkt)."""
        self.G = sp.csr_matrix(G)
        try:
            self.kkt: _BorderedKKT | None = _BorderedKKT(sp.csc_matrix(A), self.G, stages)
        except RuntimeError:  # singular KKT matrix
            self.kkt = None

        self.working: list[int] = []  # the last solve's active rows: the next solve starts there

    def solve(
        self,
        b: np.ndarray,
        h: np.ndarray,
        max_passes: int | None = None,
        start: list[int] | None = None,
        equality_slack: float = 0.0,
        inequality_slack: float = FEASIBILITY_TOLERANCE,
        give: np.ndarray | None = None,
    ) -> np.ndarray | None:
        """u solving the QP, or None when the working set did not settle (use a general QP solver).
        By default up to MAX_PASSES passes: a minimax step near the optimum has a band row active
        for most forces near the peak (a hundred on a walk), and rows leave on the way too.
        `start` is a guess of the active rows (the passes correct a wrong guess). If the refined
        passes do not settle, an unrefined answer that leaves A u = b by at most `equality_slack`
        and no row of G u <= h by more than `inequality_slack` is returned rather than None (the
        tolerances the caller checks the answer against: one it would reject is not returned, so
        the caller's general QP solver still gets its chance).
        `give` (per row of G): how far past h the answer may leave a row that nothing can move,
        because the equalities fix it (the caller's margin inside the row's real bound)."""
        if self.kkt is None:
            return None
        max_passes = MAX_PASSES if max_passes is None else max_passes
        if not self.working and start:  # a guess of the active rows, e.g. the last iteration's
            self.working = list(start)
        candidates: list[tuple[float, float, np.ndarray, list[int]]] = []
        if self.working:  # a retry with nearby right-hand sides: warm start, else from scratch
            u = _dual_passes(self.kkt, self.G, b, h, max_passes, self.working, candidates=candidates, equality_slack=equality_slack, give=give)
            if u is not None:
                return u
        u = _dual_passes(self.kkt, self.G, b, h, max_passes, [], self.working, candidates, equality_slack, give)
        if u is not None:
            return u
        # Where the dual answer misses the equalities by more than the caller allows (rows nearly
        # spanned by them enter with multipliers of 1e4: 8e-6 off at 24 points an interval), the
        # primal passes, which add rows on other terms, often still find a step.
        u = _primal_passes(self.kkt, self.G, b, h, PRIMAL_MAX_PASSES, [], self.working, candidates)
        if u is not None:
            return u
        return self._best_unrefined(candidates, equality_slack, inequality_slack)

    def unmeetable(self, b: np.ndarray) -> float:
        """max |b - A u| for the regularised least-norm u of A u = b: the part of b along dependent
        (or all but dependent) rows, which no step meets and the passes solve without."""
        if self.kkt is None:
            return 0.0
        return float(np.abs(b - self.kkt.met(b)).max(initial=0.0))

    def _best_unrefined(self, candidates: list[tuple[float, float, np.ndarray, list[int]]], equality_slack: float, inequality_slack: float) -> np.ndarray | None:
        """When the refined passes did not settle: the unrefined answer with multipliers of the right
        sign that leaves A u = b least, if by at most `equality_slack`, with no row of G u <= h
        (working rows included: near-dependent ones are met only to the regularisation's error)
        missed by more than `inequality_slack`.
        Equality rows so nearly dependent that the regularisation moves their solution (singular
        values near sqrt(delta), as on Tetrabot's continuous walk) make refinement move u by 0.04
        to meet 4e-7 of residual and then cycle; the regularised answer is the sensible step (the
        retraction removes the residual it leaves, and callers check it against their tolerances)."""
        acceptable = [c for c in candidates if c[0] <= equality_slack and c[1] <= inequality_slack]
        if not acceptable:
            return None
        _, _, u, working = min(acceptable, key=lambda c: c[0])
        self.working = list(working)
        return u


def solve_least_norm_qp(A: sp.csc_matrix, b: np.ndarray, G: sp.csr_matrix, h: np.ndarray, max_passes: int | None = None) -> np.ndarray | None:
    """u solving the QP, or None when the working set did not settle (use a general QP solver)."""
    return LeastNormQP(A, G).solve(b, h, max_passes)


def _dual_passes(
    kkt: _BorderedKKT,
    G: sp.csr_matrix,
    b: np.ndarray,
    h: np.ndarray,
    max_passes: int,
    start: list[int],
    final: list[int] | None = None,
    candidates: list | None = None,
    equality_slack: float = 0.0,
    give: np.ndarray | None = None,
) -> np.ndarray | None:
    """Goldfarb and Idnani's dual passes from the working set `start`; `final` (if given, else
    `start`) receives the working set of the answer. Each pass moves the answer towards meeting
    the most violated row: along the way u and every multiplier are linear in the entering row's
    multiplier t, so the first working row whose multiplier reaches zero leaves there (a partial
    step) and the row goes on entering from that point; it joins when it is met (a full step).
    The objective only grows, so no working set comes back: the primal passes that added the most
    violated row and released the most negative multiplier at the end cycled where rows are nearly
    parallel (the servo walk's swing feet near the ground, 56 ms apart, and its end game, 17 000
    rows: Clarabel then took 60-120 s a QP). Passes solve unrefined; the answer is refined and
    checked again before it is returned. `candidates` (if given) receives (max |A u - b|,
    max (G u - h), u, working set) of an unrefined answer that the refined check rejected.
    `give` (per row, default 0): how far past h a row may end that nothing can move (one that
    the equalities and working rows span): the caller's margin inside the row's real bound."""
    original_b = b
    # A point's own residual (the right-hand side) can lie along dependent equality rows: on
    # Tetrabot's continuous walk 6.4e-7 of its 6.9e-7 did, the refined passes drifted past an
    # inequality, cycled, and Clarabel took 69 s. The passes solve for the part steps can meet.
    b = kkt.consistent(kkt.compressed(b))
    y0 = kkt.initial(b)
    working = list(start)
    final = start if final is None else final
    give = np.zeros(len(h)) if give is None else give
    stuck: list[int] = []  # rows nothing can move, left within their give
    passes = 0

    def dual_feasible() -> tuple[np.ndarray, np.ndarray] | None:
        """The answer of the working rows as equalities, after releasing (most negative first)
        rows whose multipliers pull the wrong way: a start from which the dual passes may go."""
        nonlocal passes
        while passes < max_passes:
            passes += 1
            u, multipliers = kkt.solve(working, b, h, y0, refine=False)
            if not working or multipliers.min() >= -FEASIBILITY_TOLERANCE:
                return u, np.maximum(multipliers, 0.0)
            working.pop(int(np.argmin(multipliers)))
        return None

    try:
        state = dual_feasible()
        while state is not None:
            u, multipliers = state
            violation = G @ u - h
            violation[working] = 0.0
            violation[stuck] -= give[stuck]
            row = int(np.argmax(violation)) if violation.size else 0
            if not violation.size or violation[row] <= FEASIBILITY_TOLERANCE:
                bound = h.copy()
                bound[stuck] += give[stuck]
                # Settled. Refinement removes the regularisation's error. Where equality rows
                # are nearly dependent (singular values near sqrt(delta)) the unregularised answer
                # is another one (the servo walk's end game: objective 0.917 became 3.51, a
                # multiplier -44, a row violated by 6e-3): then only the working rows are refined
                # (met to rounding) and A u = b keeps its regularised least-norm answer, if that
                # misses it by no more than the caller allows (`equality_slack`).
                for equalities in (True, False):
                    refined, refined_multipliers = kkt.solve(working, b, h, y0, refine=True, equalities=equalities)
                    equality_miss = float(np.abs(kkt.original @ refined - original_b).max(initial=0.0))
                    if (
                        (not working or refined_multipliers.min() >= -FEASIBILITY_TOLERANCE)
                        and (G @ refined - bound).max(initial=0.0) <= FEASIBILITY_TOLERANCE
                        and (equalities or equality_miss <= equality_slack)
                    ):
                        final[:] = working
                        return refined
                if candidates is not None:
                    equality_miss = float(np.abs(kkt.original @ u - original_b).max(initial=0.0))
                    candidates.append((equality_miss, float((G @ u - bound).max(initial=0.0)), u, list(working)))
                return None
            while True:  # the row enters
                if passes >= max_passes:
                    return None
                passes += 1
                du, dmultipliers, pivot, norm = kkt.entering(working, row)
                gap = float((G[row] @ u)[0] - h[row])
                full = gap / pivot if pivot > 0.0 else np.inf
                falling = np.flatnonzero(dmultipliers < 0.0)
                ratios = multipliers[falling] / -dmultipliers[falling]
                partial = float(ratios.min()) if falling.size else np.inf
                if pivot <= DEPENDENT_SHARE * norm and partial >= full:
                    # A row the equalities and working rows (nearly) span, with no working row
                    # left to shift weight off before it would be met: nothing moves it (meeting
                    # it anyway takes multipliers of 1e5, whose regularisation error misses the
                    # equalities by 1e-5). The QP is infeasible, unless the row may stay where it
                    # is, within its `give`.
                    if row in stuck or gap > give[row] + FEASIBILITY_TOLERANCE:
                        return None
                    stuck.append(row)
                    state = dual_feasible()  # back to the working set's own answer
                    break
                step = min(full, partial)
                u = u + step * du
                multipliers = np.maximum(multipliers + step * dmultipliers, 0.0)
                if full <= partial:
                    working.append(row)
                    state = dual_feasible()  # the new working set's answer afresh: no drift
                    break
                leaving = int(falling[np.argmin(ratios)])
                working.pop(leaving)
                multipliers = np.delete(multipliers, leaving)
    except np.linalg.LinAlgError:  # the working rows depend on each other
        return None
    return None


def _primal_passes(
    kkt: _BorderedKKT, G: sp.csr_matrix, b: np.ndarray, h: np.ndarray, max_passes: int, start: list[int], final: list[int] | None = None, candidates: list | None = None
) -> np.ndarray | None:
    """The primal active-set passes (before the dual ones were the default; kept as their second
    try) from the working set `start`; `final` (if given, else `start`)
    receives the working set of the answer. Passes pick rows from unrefined solves; a candidate
    answer is refined and checked again before it is returned. `candidates` (if given) receives
    (max |A u - b|, max (G u - h), u, working set) of each unrefined answer that the refined check
    rejected."""
    original_b = b
    # A point's own residual (the right-hand side) can lie along dependent equality rows: on
    # Tetrabot's continuous walk 6.4e-7 of its 6.9e-7 did, the refined passes drifted past an
    # inequality, cycled, and Clarabel took 69 s. The passes solve for the part steps can meet.
    b = kkt.consistent(kkt.compressed(b))
    y0 = kkt.initial(b)
    working = list(start)
    final = start if final is None else final

    def next_change(u: np.ndarray, multipliers: np.ndarray) -> tuple[str, int]:
        if working and multipliers.min() < -FEASIBILITY_TOLERANCE:
            return "release", int(np.argmin(multipliers))  # this bound pulls the wrong way
        violation = G @ u - h
        violation[working] = 0.0
        worst = int(np.argmax(violation)) if violation.size else 0
        if not violation.size or violation[worst] <= FEASIBILITY_TOLERANCE:
            return "done", -1
        return "add", worst  # one at a time: adding all violated rows overshoots and then unwinds

    seen: set[frozenset] = set()
    refine = False  # passes pick rows from unrefined solves, unless that cycles
    for _ in range(max_passes):
        try:
            if frozenset(working) in seen:
                # A cycle: a row goes in and out forever. The unrefined solves carry the
                # regularisation's error, which near dependent rows can flip a multiplier's sign:
                # go on with refined ones; if even those cycle, give up at once.
                if refine:
                    return None
                refine, seen = True, set()
            seen.add(frozenset(working))
            u, multipliers = kkt.solve(working, b, h, y0, refine=refine, schur_regularization=REGULARIZATION)
            change, row = next_change(u, multipliers)
            if change == "done" and not refine:
                unrefined = u
                u, multipliers = kkt.solve(working, b, h, y0, refine=True, schur_regularization=REGULARIZATION)
                change, row = next_change(u, multipliers)
                if change != "done" and candidates is not None:
                    equality_miss = float(np.abs(kkt.original @ unrefined - original_b).max(initial=0.0))
                    candidates.append((equality_miss, float((G @ unrefined - h).max(initial=0.0)), unrefined, list(working)))
        except np.linalg.LinAlgError:  # the working rows depend on each other
            return None
        if change == "done":
            final[:] = working
            return u
        if change == "release":
            working.pop(row)
        else:
            working.append(row)
    return None
