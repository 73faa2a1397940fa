"""Base class of equality residual sets and inequality sets.

A set knows its rows and the fixed sparsity pattern of its Jacobian over the whole x
(`pattern`: row and column arrays); `calc` gives its values and `calc_diff` its values plus
the Jacobian entries in pattern order. The problem stacks sets by offsetting rows, so
reordering variables never breaks derivatives (as ifopt's constraint sets).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
import scipy.sparse as sp


class ConstraintSet(ABC):
    name: str
    rows: int
    pattern: tuple[np.ndarray, np.ndarray]
    labels: list[str] | None = None  # one readable name per row, for messages (inequalities)
    fixed_rows: np.ndarray | None = None  # inequalities: rows bounding a variable whose bounds coincide

    @abstractmethod
    def calc(self, x: np.ndarray) -> np.ndarray:
        """Values: residuals r (want 0) or inequality margins g (want >= 0)."""

    @abstractmethod
    def calc_diff(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(values, Jacobian entries in the order of `pattern`)."""

    def jacobian(self, x: np.ndarray, size: int) -> sp.csr_matrix:
        _, entries = self.calc_diff(x)
        rows, cols = self.pattern
        return sp.csr_matrix((entries, (rows, cols)), shape=(self.rows, size))


def block_pattern(row_index: np.ndarray, col_index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Dense-block pattern: row_index (..., m) x col_index (..., n) -> flat (rows, cols) of (..., m, n)."""
    rows = np.broadcast_to(row_index[..., :, None], row_index.shape + (col_index.shape[-1],))
    cols = np.broadcast_to(col_index[..., None, :], row_index.shape[:-1] + (row_index.shape[-1], col_index.shape[-1]))
    return rows.ravel(), cols.ravel()


def frame_blocks(output, frames: int) -> np.ndarray:
    """A mapped CasADi output (m, frames * n) as an array (frames, m, n)."""
    dense = output.full()
    m, columns = dense.shape
    return dense.reshape(m, frames, columns // frames).transpose(1, 0, 2)


class SelectedRows(ConstraintSet):
    """Some rows of another set (`keep`, in order), with their labels, pattern and SX form."""

    def __init__(self, name: str, inner: ConstraintSet, keep: np.ndarray):
        self.name, self.inner = name, inner
        self.keep = np.asarray(keep, dtype=int)
        self.rows = len(self.keep)
        self.labels = [inner.labels[k] for k in self.keep] if inner.labels is not None else None
        new_row = np.full(inner.rows, -1)
        new_row[self.keep] = np.arange(self.rows)
        rows, columns = inner.pattern
        self._entries = new_row[rows] >= 0  # the inner entries that stay, in pattern order
        self.pattern = (new_row[rows][self._entries], columns[self._entries])

    def calc(self, x: np.ndarray) -> np.ndarray:
        return self.inner.calc(x)[self.keep]

    def calc_diff(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        values, entries = self.inner.calc_diff(x)
        return values[self.keep], entries[self._entries]

    def expression(self, x):
        """The rows as SX of a symbolic x (for the NLP), from the inner set's."""
        return self.inner.expression(x)[self.keep.tolist()]
