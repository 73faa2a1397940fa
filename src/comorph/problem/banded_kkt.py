"""A fill-reducing order for the KKT systems of a motion in time, and their factorisation.

Every least-norm solve of comorph (the edit step's QP, the retraction, the start's curve fit)
factorises K = [[W, A'], [A, -d I]] for the Jacobian A of rows over variables. A motion's
variables and rows live at places in time: a node's forces and the rows that read them (its
equation of motion) belong to that node; the knots (q, qd, qdd) to a frame; the design and the
plan scale to no time at all. Nodes are independent of each other given the knots, and the
knots of a frame only meet those of the frames next to it, so eliminating in that order -
first every node's forces and rows, then the frames in time order each followed by the rows
that only needed frames up to it, the design last (a dense border) - keeps the fill per row constant: the work
grows linearly with the collocation points (SuperLU's own orders did not see it: each
interval's nodes all read the same knots, and their fill grew with the points, README "Speed").

K is quasi-definite (W > 0, -d I < 0), so it factorises without pivoting in any symmetric
order; this order also eliminates each row after some of its columns, so no pivot is the bare
-d. The factorisation is checked on a probe right-hand side, and SuperLU's pivoting is used
if it is not accurate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

# A row belongs to its node only if the node's own columns carry at least this share of the
# row's weighted norm (so its pivot is well away from -d, which is 1e-10 to 1e-12 of the largest
# row's); otherwise it waits for the frames. (At 1e-3, a servo quadruped's base rows whose contact
# forces carry 1e-6 to 1e-3 of their norm waited: every interval's frame block had 130 more rows
# per collocation point, and the factorisation at 24 points took 1.8x as long.)
LOCAL_SHARE = 1e-6
# The probe solve's backward error above which the ordered factorisation is not trusted (SuperLU
# with pivoting reaches 1e-15 to 1e-13 on the legged KKT systems; a random probe also excites
# the nearly dependent rows, whose solutions are huge, so the residual alone says little).
PROBE_TOLERANCE = 1e-10


@dataclass(frozen=True)
class VariableStages:
    """Where each variable of x sits in time: `node` the node whose forces it is (-1 for none),
    `frame` the frame by which it is settled (a knot's own frame, a node's next frame; inf for the
    design and the plan scale). Frames and nodes are numbered across the tasks of a problem."""

    node: np.ndarray
    frame: np.ndarray

    def __getitem__(self, columns) -> VariableStages:
        return VariableStages(self.node[columns], self.frame[columns])

    def extended(self, count: int) -> VariableStages:
        """With `count` more variables that belong to no time (extra slacks of a QP)."""
        return VariableStages(np.concatenate([self.node, np.full(count, -1)]), np.concatenate([self.frame, np.full(count, np.inf)]))


def variable_stages(problem) -> VariableStages:
    """The stages of every variable of a (single- or multi-task) problem's x."""
    size = problem.layout.size
    node, frame = np.full(size, -1), np.full(size, np.inf)
    node_offset = frame_offset = 0
    for task in problem.task_problems.values():
        layout, transcription = task.layout, task.transcription
        for index in (layout.q_index, layout.v_index, layout.a_index):
            if index is not None:
                frame[index] = frame_offset + np.arange(layout.frames)[:, None]
        on_frame = transcription.frame_of_node
        settled = np.where(on_frame >= 0, on_frame, transcription.node_interval + 1)
        forces = [layout.tau_index, *(layout.contact_force_index[:, c] for c in range(layout.n_contacts))]
        for index in forces:
            index = index.reshape(layout.nodes, -1)
            present = index >= 0
            rows = np.broadcast_to(np.arange(layout.nodes)[:, None], index.shape)[present]
            node[index[present]] = node_offset + rows
            frame[index[present]] = frame_offset + settled[rows]
        node_offset += layout.nodes
        frame_offset += layout.frames
    return VariableStages(node, frame)


def kkt_order(A: sp.spmatrix, stages: VariableStages, weights: np.ndarray | None = None) -> np.ndarray:
    """The symmetric permutation of K = [[W, A'], [A, -d I]] (variables first, then rows) that
    eliminates node by node, then frame by frame, then the timeless variables."""
    A = sp.csr_matrix(A)
    m, n = A.shape
    weights = np.ones(n) if weights is None else np.asarray(weights, dtype=float)
    row_of = np.repeat(np.arange(m), np.diff(A.indptr))
    columns = A.indices
    size = A.data**2 / weights[columns]
    node, frame = stages.node[columns], stages.frame[columns]
    local = node >= 0
    total = np.bincount(row_of, size, minlength=m)
    local_size = np.bincount(row_of[local], size[local], minlength=m)
    lowest = row_reduce(np.minimum, np.where(local, node, np.inf), A.indptr, np.inf)
    highest = row_reduce(np.maximum, np.where(local, node, -1), A.indptr, -1)
    own_node = (lowest == highest) & (local_size > LOCAL_SHARE * total)
    settled = row_reduce(np.maximum, np.where(np.isfinite(frame), frame, -np.inf), A.indptr, -np.inf)
    # Sort keys (phase, place, variables before rows). Phases: 0 the nodes, 1 the frames, 2 the
    # timeless variables (a dense border: every row eliminated before them fills only its
    # entries in them), 3 the rows that read nothing but timeless variables.
    column_phase = np.where(stages.node >= 0, 0, np.where(np.isfinite(stages.frame), 1, 2))
    column_place = np.where(stages.node >= 0, stages.node, np.where(np.isfinite(stages.frame), stages.frame, 0.0))
    row_phase = np.where(own_node, 0, np.where(np.isfinite(settled), 1, 3))
    row_place = np.where(own_node, np.maximum(highest, 0), np.where(np.isfinite(settled), settled, 0.0))
    phase = np.concatenate([column_phase, row_phase])
    place = np.concatenate([column_place, row_place]).astype(float)
    is_row = np.concatenate([np.zeros(n), np.ones(m)])
    return np.lexsort((np.arange(n + m), is_row, place, phase))


def row_reduce(ufunc: np.ufunc, values: np.ndarray, indptr: np.ndarray, empty: float) -> np.ndarray:
    """ufunc over each CSR row's `values` (`empty` for a row without entries); reduceat, since
    ufunc.at is 20x slower."""
    result = np.full(indptr.size - 1, empty, dtype=float)
    filled = np.diff(indptr) > 0
    if filled.any():
        result[filled] = ufunc.reduceat(values.astype(float), indptr[:-1][filled])
    return result


def compress_knot_rows(A: sp.spmatrix, stages: VariableStages) -> tuple[sp.csc_matrix, sp.csr_matrix]:
    """(Q'A, Q'): each group of rows of A reading only the knots of the same frames (and perhaps
    timeless columns, the design), when it has more rows than columns, replaced by an orthonormal
    basis of the group, so Q'A has as many of those rows as they read columns, whatever the
    collocation points. A stance interval's rows all
    read the same two frames' knots, 60 for a quadruped, and their count grows with the points
    (405 at 24 points per interval): after the knots are eliminated they form a dense block of
    that count. Each group F = Q R (reduced QR) becomes R with right-hand side Q' r, which leaves
    A'A and A'r, and so every regularised least-norm step (the retraction's, the start's curve
    fit), exactly as they are: |F dx + r|^2 = |R dx + Q'r|^2 + |r - QQ'r|^2."""
    A = sp.csr_matrix(A)
    m = A.shape[0]
    row_of = np.repeat(np.arange(m), np.diff(A.indptr))
    frame = stages.frame[A.indices]
    timed = np.isfinite(frame)
    first = row_reduce(np.minimum, np.where(timed, frame, np.inf), A.indptr, np.inf)
    last = row_reduce(np.maximum, np.where(timed, frame, -np.inf), A.indptr, -np.inf)
    # Rows reading no node's forces and some knots (and perhaps the design: it is eliminated last).
    without_nodes = np.bincount(row_of, stages.node[A.indices] >= 0, minlength=m) == 0
    candidates = np.flatnonzero(without_nodes & np.isfinite(first))
    _, group_of = np.unique(np.stack([first[candidates], last[candidates]], axis=1), axis=0, return_inverse=True)
    blocks, bases, grouped = [], [], np.zeros(m, dtype=bool)
    for group in range(group_of.max(initial=-1) + 1):
        rows = candidates[group_of.ravel() == group]
        block = A[rows]
        columns = np.unique(block.indices)
        if rows.size <= columns.size:
            continue
        q, r = np.linalg.qr(block[:, columns].toarray())  # q: rows x knots, orthonormal columns
        blocks.append(sp.csr_matrix((r.ravel(), np.tile(columns, r.shape[0]), np.arange(r.shape[0] + 1) * columns.size), shape=(r.shape[0], A.shape[1])))
        bases.append(sp.csr_matrix((q.T.ravel(), np.tile(rows, q.shape[1]), np.arange(q.shape[1] + 1) * rows.size), shape=(q.shape[1], m)))
        grouped[rows] = True
    if not blocks:
        return sp.csc_matrix(A), sp.identity(m, format="csr")
    rest = np.flatnonzero(~grouped)
    keep = sp.csr_matrix((np.ones(rest.size), (np.arange(rest.size), rest)), shape=(rest.size, m))
    return sp.vstack([*blocks, A[rest]], format="csc"), sp.vstack([*bases, keep], format="csr")


class OrderedLU:
    """LU of a symmetric K in a given symmetric order, without pivoting; `solve(b)` as splu's."""

    def __init__(self, K: sp.spmatrix, order: np.ndarray):
        self.order = order
        self.lu = spla.splu(sp.csc_matrix(K)[order][:, order].tocsc(), permc_spec="NATURAL", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
        self.shape = K.shape

    def solve(self, b: np.ndarray) -> np.ndarray:
        b = np.asarray(b, dtype=float)
        x = np.empty_like(b)
        x[self.order] = self.lu.solve(b[self.order])
        return x


def backward_error(K: sp.spmatrix, y: np.ndarray, b: np.ndarray) -> float:
    """|K y - b| / (|K| |y| + |b|), in the max norm: how far K would have to move for y to be exact."""
    scale = abs(K).sum(axis=1).max() * np.abs(y).max() + np.abs(b).max()
    return float(np.abs(K @ y - b).max() / max(scale, np.finfo(float).tiny))


def factorize_kkt(K: sp.spmatrix, order: np.ndarray | None, fallback) -> object:
    """K factorised in `order` (see kkt_order) if that is accurate on a probe right-hand side,
    else by `fallback(K)` (also when `order` is None)."""
    if order is not None:
        try:
            lu = OrderedLU(K, order)
            probe = np.random.default_rng(0).standard_normal(K.shape[0])
            y = lu.solve(probe)
            if np.all(np.isfinite(y)) and backward_error(K, y, probe) <= PROBE_TOLERANCE:
                return lu
        except RuntimeError:  # an exactly zero pivot in that order
            pass
    return fallback(K)
