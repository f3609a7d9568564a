"""Run under mpirun: a distributed matrix built from split blocks (CSRRows with
``first_row``) is the matrix built from one CSR with global columns.

Rows of a lattice Laplacian (SIDE × SIDE, neighbours within 2.1 spacings, uneven
contiguous row ranges over the ranks, one rank possibly empty) go to
:meth:`mps_petsc.ppe.CSRRows.matrix` both ways. Each rank checks that its local rows
read back (MatGetRow) are the input rows, entry for entry, and that both matrices give
the same A·x to the bit. The same for the rows with their small off-diagonals lumped
(:meth:`CSRRows.lumped`, the ``-ppe_pmat_lump_tol`` preconditioning matrix): its rows
read back are kernels.lumped_rows of the rank's rows, some entries were lumped, and
A_lumped·1 = A·1 to round-off (the rows keep their sums). Rank 0 prints "ok" when
every rank agrees.

usage: check_split_matrix.py SIDE
"""

import os
import sys

import numpy as np
from petsc4py import PETSc

from mps_petsc import kernels
from mps_petsc.parallel import abort_on_error, world
from mps_petsc.ppe import CSRRows

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "run_scripts"))
from bench_matrix import lattice_rows  # noqa: E402  (the benchmark's rows: one generator for both)


def main(comm):
    side = int(sys.argv[1])
    n_global = side * side
    rank, size = comm.rank, comm.size
    # Uneven ranges: rank r gets a share proportional to r + 1; the last rank of three
    # or more gets none (an empty row range on one rank).
    weights = np.arange(1, size + 1, dtype=float)
    if size >= 3:
        weights[-1] = 0.0
    bounds = np.concatenate([[0], np.round(np.cumsum(weights) / weights.sum() * n_global)]).astype(int)
    lo, hi = int(bounds[rank]), int(bounds[rank + 1])
    indptr, cols, vals = lattice_rows(side, lo, hi)
    vals = vals + 1e-3 * cols  # entries that tell the columns apart
    x_local = np.cos(np.arange(lo, hi, dtype=float))
    products, good = [], True
    for first_row in (None, lo):
        A = CSRRows(indptr, cols, vals, np.zeros(hi - lo), n_global, first_row).matrix(PETSc.COMM_WORLD)
        for q, r in enumerate(range(lo, hi)):
            c, v = A.getRow(r)
            good &= np.array_equal(c, cols[indptr[q]:indptr[q + 1]]) and np.array_equal(v, vals[indptr[q]:indptr[q + 1]])
        x = A.createVecRight()
        x.setArray(x_local)
        y = A.createVecLeft()
        A.mult(x, y)
        products.append(y.getArray().copy())
        A.destroy(), x.destroy(), y.destroy()
    good &= np.array_equal(products[0], products[1])

    rows = CSRRows(indptr, cols, vals, np.zeros(hi - lo), n_global, lo)
    offdiag = np.abs(vals[cols != np.repeat(np.arange(lo, hi), np.diff(indptr))])
    threshold = float(np.median(offdiag)) if offdiag.size else 0.0
    threshold = comm.max(threshold)  # one threshold for every rank, as the solver's
    expected = kernels.lumped_rows(indptr, cols, vals, lo, threshold)
    lumped = rows.lumped(threshold)
    L = lumped.matrix(PETSc.COMM_WORLD)
    for q, r in enumerate(range(lo, hi)):
        c, v = L.getRow(r)
        good &= np.array_equal(c, expected[1][expected[0][q]:expected[0][q + 1]])
        good &= np.array_equal(v, expected[2][expected[0][q]:expected[0][q + 1]])
    dropped = comm.sum(int(len(cols) - len(expected[1])))
    good &= dropped > 0
    sums = []
    for M in (CSRRows(indptr, cols, vals, np.zeros(hi - lo), n_global, lo).matrix(PETSc.COMM_WORLD), L):
        one, y = M.createVecRight(), M.createVecLeft()
        one.set(1.0)
        M.mult(one, y)
        sums.append(y.getArray().copy())
        M.destroy(), one.destroy(), y.destroy()
    # the same sums taken in another order: round-off of the row's largest entries
    good &= bool(np.allclose(sums[0], sums[1], rtol=0, atol=1e-12 * max(1.0, float(np.abs(vals).max(initial=0)))))
    if comm.min(float(good)) == 1.0 and rank == 0:
        print("ok")


if __name__ == "__main__":
    world_comm = world()
    with abort_on_error(world_comm):
        main(world_comm)
