"""Benchmark (not a test): handing the PPE's CSR rows to PETSc on several ranks.

    $(python -m mps_petsc.launch 2) .venv/bin/python run_scripts/bench_matrix.py [SIDE] [REPEAT]

Builds the rows of a lattice Laplacian like the original scheme's PPE (a square lattice
of SIDE × SIDE unknowns, default 320, i.e. 1e5; neighbours within 2.1 spacings: 12 and
the diagonal, 13 entries a row), split in contiguous row ranges over the ranks, and
times :meth:`mps_petsc.ppe.CSRRows.matrix` both ways: with ``first_row`` unknown (one
CSR with global columns: PETSc inserts it row by row into its two blocks) and known
(the rows split into the diagonal and off-diagonal blocks by ``kernels.split_rows`` and
handed over as they are). Prints the median and the fastest of REPEAT (default 7)
creations each (collective: a barrier before and after), and checks that both
matrices give the same product with one vector, to the bit.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from petsc4py import PETSc  # noqa: E402

from mps_petsc.ppe import CSRRows  # noqa: E402


def lattice_rows(side: int, lo: int, hi: int):
    """CSR rows lo..hi-1 of the lattice Laplacian: columns ascending, global."""
    rows = np.arange(lo, hi)
    ix, iy = rows // side, rows % side
    offsets = [(a, b) for a in range(-2, 3) for b in range(-2, 3) if 0 < a * a + b * b <= 2.1**2]
    cols = [rows]
    for a, b in offsets:
        jx, jy = ix + a, iy + b
        ok = (jx >= 0) & (jx < side) & (jy >= 0) & (jy < side)
        cols.append(np.where(ok, jx * side + jy, -1))
    table = np.sort(np.stack(cols, axis=1), axis=1)
    keep = table >= 0
    counts = keep.sum(axis=1)
    indptr = np.concatenate([[0], np.cumsum(counts)]).astype(PETSc.IntType)
    c = table[keep].astype(PETSc.IntType)
    v = np.where(c == np.repeat(rows, counts), (counts - 1).repeat(counts).astype(float), -1.0)
    return indptr, c, v


def main() -> None:
    side = int(sys.argv[1]) if len(sys.argv) > 1 else 320
    repeat = int(sys.argv[2]) if len(sys.argv) > 2 else 7
    comm = PETSc.COMM_WORLD
    rank, size = comm.getRank(), comm.getSize()
    n_global = side * side
    lo, hi = rank * n_global // size, (rank + 1) * n_global // size
    indptr, cols, vals = lattice_rows(side, lo, hi)
    products = {}
    for label, first_row in (("one CSR, global columns", None), ("split into PETSc's two blocks", lo)):
        times = []
        for _ in range(repeat):
            rows = CSRRows(indptr, cols, vals, np.zeros(hi - lo), n_global, first_row)
            comm.barrier()
            t0 = time.perf_counter()
            A = rows.matrix(comm)
            comm.barrier()
            times.append(time.perf_counter() - t0)
            x = A.createVecRight()
            x.setArray(np.sin(np.arange(lo, hi, dtype=float)))
            y = A.createVecLeft()
            A.mult(x, y)
            products[label] = y.getArray().copy()
            A.destroy(), x.destroy(), y.destroy()
        if rank == 0:
            print(f"{size} rank(s), {n_global} rows, {len(cols)} entries on rank 0: {label}: "
                  f"median {1e3 * np.median(times):.1f} ms, fastest {1e3 * min(times):.1f} ms", flush=True)
    same = all(np.array_equal(p, next(iter(products.values()))) for p in products.values())
    print(f"rank {rank}: both matrices give the same A·x to the bit: {same}", flush=True)


if __name__ == "__main__":
    main()
