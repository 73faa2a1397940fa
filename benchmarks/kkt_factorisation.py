"""The edit step's KKT factorisation: SuperLU with partial pivoting against the symmetric,
unpivoted order that comorph uses (the matrix is quasi-definite), side by side in one process.

    python benchmarks/kkt_factorisation.py [--repeats 5]

For every bundled spec, the KKT matrix [[I, A'], [A, -1e-10 I]] of the first minimax step
(A: the scaled equality Jacobian): factorisation and solve times (median of the repeats), fill
(non-zeros of L + U), and the residual of one solve after comorph's refinement.
"""

from __future__ import annotations

# isort: off
import common  # noqa: F401  (first, before numpy: pins BLAS to one thread)
# isort: on

import argparse
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl

import comorph
from common import machine_description, markdown_table, paper_spec
from comorph.examples import bundled_specs
from comorph.solve import active_set
from comorph.solve.edit_step import Linearization
from comorph.solve.minimax import solve_minimax_step

ORDERS = {
    "partial pivoting (SuperLU default)": {},
    "symmetric order, no pivoting (comorph)": {"permc_spec": "MMD_AT_PLUS_A", "diag_pivot_thresh": 0.0},
}


def first_step_matrices(problem, x):
    """(A, G) of the first minimax step's QP, captured from the solver."""
    captured = {}
    original = active_set.LeastNormQP.__init__

    def capture(self, A, G):
        captured.setdefault("A", A)
        original(self, A, G)

    active_set.LeastNormQP.__init__ = capture
    try:
        solve_minimax_step(problem, Linearization.at(problem, x), x, rate=0.01)
    finally:
        active_set.LeastNormQP.__init__ = original
    return captured["A"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(f"Machine: {machine_description()}\n")
    rows = []
    for path in bundled_specs():
        problem = comorph.problem_from_spec(paper_spec(path))
        A = sp.csc_matrix(first_step_matrices(problem, problem.initial_guess()))
        n, m = A.shape[1], A.shape[0]
        identity = sp.identity(n, format="csc")
        K = sp.bmat([[identity, A.T], [A, -active_set.REGULARIZATION * sp.identity(m)]], format="csc")
        exact = sp.bmat([[identity, A.T], [A, None]], format="csc")
        rhs = exact @ np.random.default_rng(0).standard_normal(n + m)  # consistent even where rows of A depend on each other
        measured = {}
        for label, options in ORDERS.items():
            factor, solve = [], []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                lu = spl.splu(K, **options)
                factor.append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                y = lu.solve(rhs)
                solve.append(time.perf_counter() - t0)
            for _ in range(active_set.REFINEMENT_STEPS):  # as comorph refines against the exact system
                y = y + lu.solve(rhs - exact @ y)
            measured[label] = (np.median(factor), np.median(solve), lu.L.nnz + lu.U.nnz, float(np.abs(exact @ y - rhs).max()))
        (f0, s0, nnz0, r0), (f1, s1, nnz1, r1) = measured.values()
        rows.append([f"{path.parent.name}/{path.stem}", n + m, f"{1e3 * f0:.2f} / {1e3 * s0:.3f}", f"{1e3 * f1:.2f} / {1e3 * s1:.3f}", f"{f0 / f1:.1f}x / {s0 / s1:.1f}x", f"{nnz0} / {nnz1}", f"{r0:.1e} / {r1:.1e}"])
    print(markdown_table(["spec", "KKT size", "pivoting: factor / solve (ms)", "no pivoting: factor / solve (ms)", "speed-up", "fill L+U", "refined residual"], rows))


if __name__ == "__main__":
    main()
