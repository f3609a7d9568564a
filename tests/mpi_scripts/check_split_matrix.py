"""Run under mpirun: a distributed matrix built from split blocks (CSRRows with
``first_row``) is the matrix built from one CSR with global columns.

Rows of a lattice Laplacian (SIDE × SIDE, neighbours within 2.1 spacings, uneven
contiguous row ranges over the ranks, one rank possibly empty) go to
:meth:`mps_petsc.ppe.CSRRows.matrix` both ways. Each rank checks that its local rows
read back (MatGetRow) are the input rows, entry for entry, and that both matrices give
the same A·x to the bit; rank 0 prints "ok" when every rank agrees.

usage: check_split_matrix.py SIDE
"""

import sys

import numpy as np
from petsc4py import PETSc

from mps_petsc.parallel import abort_on_error, world
from mps_petsc.ppe import CSRRows


def lattice_rows(side, lo, hi):
    rows = np.arange(lo, hi)
    ix, iy = rows // side, rows % side
    cols = [rows]
    for a in range(-2, 3):
        for b in range(-2, 3):
            if 0 < a * a + b * b <= 2.1**2:
                jx, jy = ix + a, iy + b
                ok = (jx >= 0) & (jx < side) & (jy >= 0) & (jy < side)
                cols.append(np.where(ok, jx * side + jy, -1))
    table = np.sort(np.stack(cols, axis=1), axis=1) if len(rows) else np.zeros((0, 13), np.int64)
    keep = table >= 0
    counts = keep.sum(axis=1)
    indptr = np.concatenate([[0], np.cumsum(counts)]).astype(PETSc.IntType)
    c = table[keep].astype(PETSc.IntType)
    v = np.where(c == np.repeat(rows, counts), 12.5, -1.0) + 1e-3 * c  # entries tell columns apart
    return indptr, c, v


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
    if comm.min(float(good)) == 1.0 and rank == 0:
        print("ok")


if __name__ == "__main__":
    world_comm = world()
    with abort_on_error(world_comm):
        main(world_comm)
