"""Neighbour search (thesis §3.1 step 3) and the pair list every MPS operator sums over.

Linked cells as in the thesis (compiled, :func:`mps_petsc.kernels.candidate_pairs`).
The candidate list is built once per step at r^k with the cut-off r_e + skin, so it
stays complete at the predicted positions r* as long as no particle moved more than
skin/2 (the step checks it with :meth:`PairList.max_displacement`).

A pair (i, j) has i owned and j owned or ghost; both directions of an owned-owned
pair are present. Pairs are grouped by i, j ascending within a group (a canonical
order: the same positions in the same particle order give the same sums bit for
bit), which the compiled per-particle reductions and the PPE's CSR rows rely on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels


@dataclass
class Pairs:
    """Pair geometry at one set of positions, restricted to pairs with r < r_e.

    ``dx`` is r_ij⃗ = r_j − r_i, ``r`` its length, ``w`` the weight w(r_ij).
    """

    i: np.ndarray
    j: np.ndarray
    dx: np.ndarray
    r: np.ndarray
    w: np.ndarray
    n_own: int

    def subset(self, mask: np.ndarray) -> "Pairs":
        """The pairs where ``mask`` holds (one compiled pass over the five arrays)."""
        none = np.zeros(0, np.bool_)
        return Pairs(*kernels.compress(np.ascontiguousarray(mask, dtype=np.bool_), none, none, self.i,
                                       self.j, self.dx, self.r, self.w), self.n_own)

    def where(self, flag_i: np.ndarray, flag_j: np.ndarray) -> "Pairs":
        """The pairs with flag_i[i] and flag_j[j] (= ``subset(flag_i[i] & flag_j[j])``
        without the two gathers)."""
        return Pairs(*kernels.compress(np.zeros(0, np.bool_), np.ascontiguousarray(flag_i, dtype=np.bool_),
                                       np.ascontiguousarray(flag_j, dtype=np.bool_), self.i, self.j,
                                       self.dx, self.r, self.w), self.n_own)

    def narrow(self, flag_i: np.ndarray, flag_j: np.ndarray) -> "Pairs":
        """:meth:`where` done in place: the kept pairs move to the front of this list's
        own arrays and the result is views of them. This list is used up (its arrays
        are dropped, so a later use fails loudly); the point is the memory of one list
        instead of two."""
        q = kernels.compress_in_place(np.ascontiguousarray(flag_i, dtype=np.bool_),
                                      np.ascontiguousarray(flag_j, dtype=np.bool_),
                                      self.i, self.j, self.dx, self.r, self.w)
        out = Pairs(self.i[:q], self.j[:q], self.dx[:q], self.r[:q], self.w[:q], self.n_own)
        self.i = self.j = self.dx = self.r = self.w = None
        return out

    def drop_geometry(self) -> None:
        """Free dx, r and w (32 of the 40 bytes a pair holds) while only i and j are
        needed; :meth:`restore_geometry` recomputes them, bit for bit, from the same
        positions."""
        self.dx = self.r = self.w = None

    def restore_geometry(self, position: np.ndarray, re: float) -> None:
        self.dx, self.r, self.w = kernels.pair_geometry(self.i, self.j,
                                                        np.ascontiguousarray(position, dtype=np.float64), re)

    def sum_i(self, values: np.ndarray) -> np.ndarray:
        """Σ_j values_ij for every owned i (rows of a 2-column array summed per column)."""
        values = np.ascontiguousarray(values, dtype=np.float64)
        if values.ndim == 1:
            return kernels.sum_rows(self.i, values, self.n_own)
        return kernels.sum_rows_2(self.i, values, self.n_own)

    def count_i(self, flag: np.ndarray | None = None) -> np.ndarray:
        """Number of pairs of every owned i (whose j has ``flag[j]``, if given)."""
        flag = np.zeros(0, np.bool_) if flag is None else np.ascontiguousarray(flag, dtype=np.bool_)
        return kernels.count_rows(self.i, self.j, flag, self.n_own)

    def min_i(self, values: np.ndarray, start: np.ndarray) -> np.ndarray:
        """min(start_i, min_j values_ij) for every owned i."""
        return kernels.min_rows(self.i, np.ascontiguousarray(values, dtype=np.float64),
                                np.array(start[: self.n_own], dtype=np.float64))


class PairList:
    """Candidate pairs within ``cutoff`` = r_e + skin, as CSR rows (``indptr``, ``j``),
    built at ``position`` (kept as ``reference`` for the displacement test)."""

    def __init__(self, position: np.ndarray, n_own: int, cutoff: float):
        self.n_own, self.cutoff = n_own, cutoff
        self.reference = position.copy()
        self.indptr, self.j = kernels.candidate_pairs(np.ascontiguousarray(position, dtype=np.float64),
                                                      n_own, cutoff)

    @property
    def i(self) -> np.ndarray:
        """Row of each candidate pair (tests and checks; the kernels read ``indptr``)."""
        return np.repeat(np.arange(self.n_own, dtype=kernels.INDEX), np.diff(self.indptr))

    def max_displacement(self, position: np.ndarray) -> float:
        """Largest distance any local particle (owned or ghost) moved since the build."""
        if len(position) == 0:
            return 0.0
        return float(np.sqrt(((position - self.reference) ** 2).sum(axis=1).max()))

    def at(self, position: np.ndarray, re: float) -> Pairs:
        """Pair geometry at ``position`` (same particle order as the build), r < r_e only."""
        return Pairs(*kernels.pairs_within(np.ascontiguousarray(position, dtype=np.float64),
                                           self.indptr, self.j, re), self.n_own)
