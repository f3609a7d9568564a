"""The PPE's rows handed to PETSc (mps_petsc.ppe.CSRRows.matrix, kernels.split_rows).

On several ranks the rows are split into PETSc's diagonal and off-diagonal blocks
and handed over without PETSc's row-by-row insertion (a speed-up only): the matrix
must be the one the plain CSR gives, entry for entry, on 2 and 3 ranks (uneven row
ranges, one rank empty), and rows whose numbering is not the rank's contiguous range
must fall back to the plain path rather than be split wrongly.
"""

import numpy as np
import pytest

from mps_petsc import kernels


def small_rows():
    """Three rows (global 4, 5, 6 of 10) with columns inside and outside [4, 7)."""
    indptr = np.array([0, 3, 6, 8], np.int32)
    cols = np.array([1, 4, 5, 4, 5, 9, 6, 8], np.int32)
    vals = np.arange(1.0, 9.0)
    return indptr, cols, vals


def test_split_rows_blocks():
    indptr, cols, vals = small_rows()
    di, dj, dv, oi, oj, ov = kernels.split_rows(indptr, cols, vals, 4)
    assert di.tolist() == [0, 2, 4, 5] and dj.tolist() == [0, 1, 0, 1, 2]
    assert dv.tolist() == [2.0, 3.0, 4.0, 5.0, 7.0]
    assert oi.tolist() == [0, 1, 2, 3] and oj.tolist() == [1, 9, 8]  # off-diagonal: global
    assert ov.tolist() == [1.0, 6.0, 8.0]


def test_split_rows_refuses_a_numbering_without_its_diagonals():
    indptr, cols, vals = small_rows()
    # first_row 3: row 0 would be global 3, which it does not hold
    assert len(kernels.split_rows(indptr, cols, vals, 3)[0]) == 0


@pytest.mark.parametrize("n", [2, 3])
def test_split_matrix_is_the_plain_one(n):
    from conftest import run_script

    proc = run_script("check_split_matrix.py", ["23"], n=n, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.split()[-1:] == ["ok"], proc.stdout[-2000:]
