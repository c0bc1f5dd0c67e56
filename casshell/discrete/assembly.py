"""Fixed index sums: how the KKT equations and their Jacobian's nonzeros are assembled
from the per-cell outputs (:mod:`casshell.discrete.kkt`), without a sparse matrix
library."""
from __future__ import annotations

import numpy as np

from ..numerics import unique_sorted

__all__ = ["Gather", "csc_assembly"]


class Gather:
    """A fixed 0/1 linear map: ``(G @ x)[i]`` is the sum of ``x[cols[j]]`` over the j
    with ``rows[j] == i`` (``cols`` None: x itself), added in the order of j (as a CSR
    product would).  What the assembly of F, J and dF/dmu from the cell outputs needs,
    without a sparse matrix library: the terms are grouped by their rank among the
    terms of their entry (the first term of each entry, the second, ...), one indexed
    copy or addition per group."""

    def __init__(self, rows: np.ndarray, cols: np.ndarray | None, size: int):
        rows = np.asarray(rows, dtype=np.intp)
        cols = np.arange(len(rows)) if cols is None else np.asarray(cols, dtype=np.intp)
        self.rows, self.cols, self.size = rows, cols, int(size)
        order = np.argsort(rows, kind="stable")
        sorted_rows = rows[order]
        first = np.searchsorted(sorted_rows, sorted_rows)  # where each entry's run starts
        rank = np.empty(len(rows), dtype=np.intp)
        rank[order] = np.arange(len(rows)) - first
        groups = []
        for r in range(int(rank.max()) + 1 if len(rows) else 0):
            sel = np.flatnonzero(rank == r)
            sel = sel[np.argsort(rows[sel])]  # each group's entries in increasing order
            groups.append((rows[sel], cols[sel]))
        self._groups = groups
        # every entry has a first term: the first group is a plain gather
        self._dense = bool(groups) and len(groups[0][0]) == self.size

    def __matmul__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        groups = self._groups
        if self._dense:
            out = x[groups[0][1]]
        else:
            out = np.zeros(self.size)
            if groups:
                out[groups[0][0]] = x[groups[0][1]]
        for rows, cols in groups[1:]:
            out[rows] += x[cols]
        return out

    def then(self, cols: np.ndarray) -> "Gather":
        """The map x -> self @ x[cols] (a selection first)."""
        return Gather(self.rows, np.asarray(cols, dtype=np.intp)[self.cols], self.size)


def csc_assembly(rows, cols, nr, nc):
    """(map from triplet values to CSC data, indices, indptr, shape) of a pattern."""
    key = cols.astype(np.int64) * nr + rows
    order_keys = unique_sorted(key)
    slot = np.searchsorted(order_keys, key)
    A = Gather(slot, None, len(order_keys))
    indices = (order_keys % nr).astype(np.int32)
    cols_sorted = order_keys // nr
    indptr = np.searchsorted(cols_sorted, np.arange(nc + 1)).astype(np.int32)
    return A, indices, indptr, (nr, nc)
