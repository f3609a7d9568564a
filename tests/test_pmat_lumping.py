"""The pressure solver's cheaper preconditioning matrix (``-ppe_pmat_lump_tol τ``,
mps_petsc.ppe, kernels.lumped_rows).

The preconditioner is built from the PPE's rows with every off-diagonal entry below
τ·d (d the lattice diagonal) lumped onto its row's diagonal, while the KSP solves the
PPE itself: the answer must be the PPE's to the solver tolerance whatever τ, the rows
must keep their sums (the constant mode AMG relies on), and a symmetric PPE must give
a symmetric preconditioning matrix (CG).

Systems: square lattices with the outer three rings Dirichlet, assembled by
mps_petsc.ppe.assemble, jittered by ±0.2 l0 so that the coefficients spread over a
range instead of a few lattice rings.
"""

import numpy as np
import pytest
from petsc4py import PETSc

from mps_petsc import kernels, lsmps
from mps_petsc import operators as ops
from mps_petsc.neighbours import PairList
from mps_petsc.ppe import PressureSolver, assemble

L0 = 0.01

pytestmark = pytest.mark.usefixtures("clean_ppe_options")  # tests/conftest.py


def system(scheme="original", nx=24, ny=20, jitter=0.2, seed=0):
    ratio = 2.1 if scheme == "original" else lsmps.RADIUS_RATIO
    ref = ops.Reference.from_lattice(L0, ratio)
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    pos = L0 * np.stack([ix.ravel(), iy.ravel()], axis=1).astype(float)
    pos += jitter * L0 * np.random.default_rng(seed).uniform(-1, 1, pos.shape)
    n = len(pos)
    pairs = PairList(pos, n, 1.1 * ref.re).at(pos, ref.re)
    symmetric = scheme == "original"
    coef = ops.laplacian_original(pairs, ref) if symmetric else lsmps.laplacian(pairs, ref)
    # The outer three rings Dirichlet: every unknown row has its whole neighbourhood,
    # as in the flow's interior (a lattice's edge rows without walls give the
    # least-squares fit one-sided rows of negative diagonal, which the scheme replaces:
    # lsmps.positive_rows).
    ring = (ix < 3) | (ix > nx - 4) | (iy < 3) | (iy > ny - 4)
    dirichlet = ring.ravel()
    source = np.sin(pos[:, 0] / (nx * L0) * np.pi) * ref.n0
    rows = np.arange(n, dtype=np.int64)
    return assemble(pairs, coef, source, np.ones(n, bool), dirichlet, rows, n,
                    diagonal=2.0 * ops.DIM / ref.lam, symmetric=symmetric)


def clear_ppe_options():
    opts = PETSc.Options()
    for name in list(opts.getAll()):
        if name.startswith("ppe_"):
            opts.delValue(name)


def dense(indptr, cols, vals, n):
    a = np.zeros((len(indptr) - 1, n))
    for q in range(len(indptr) - 1):
        a[q, cols[indptr[q]:indptr[q + 1]]] += vals[indptr[q]:indptr[q + 1]]
    return a


@pytest.mark.parametrize("scheme", ["original", "lsmps"])
def test_lumped_rows_keep_their_sums_and_the_large_entries(scheme):
    s = system(scheme)
    threshold = 0.03 * s.scale
    indptr, cols, vals = kernels.lumped_rows(s.indptr, s.cols, s.vals, 0, threshold)
    a, p = dense(s.indptr, s.cols, s.vals, s.n_global), dense(indptr, cols, vals, s.n_global)
    # Row sums: the same sums taken in another order, so equal to round-off of the
    # row's largest entry (1e-12 of it: ~30 terms of double precision).
    assert np.allclose(p.sum(axis=1), a.sum(axis=1), rtol=0, atol=1e-12 * np.abs(a).max())
    off_a, off_p = a - np.diag(np.diag(a)), p - np.diag(np.diag(p))
    kept = np.abs(off_a) >= threshold
    assert np.array_equal(off_p[kept], off_a[kept])  # the entries kept are A's, bit for bit
    assert np.all(off_p[~kept] == 0.0)
    assert 0 < (~kept & (off_a != 0)).sum() < (off_a != 0).sum()  # the test drops some, not all
    for q in range(len(indptr) - 1):  # columns stay ascending (PETSc's rows)
        assert np.all(np.diff(cols[indptr[q]:indptr[q + 1]]) > 0)
    if scheme == "original":
        assert np.array_equal(p, p.T)  # a threshold that depends on neither row keeps A's symmetry
        assert np.linalg.eigvalsh(p).min() > 0  # and CG's positive definiteness


def test_lumped_rows_threshold_zero_and_a_missing_diagonal():
    s = system(nx=8, ny=6)
    indptr, cols, vals = kernels.lumped_rows(s.indptr, s.cols, s.vals, 0, 0.0)
    assert np.array_equal(indptr, s.indptr) and np.array_equal(cols, s.cols) and np.array_equal(vals, s.vals)
    # first row 1: row 0 would be global 1, which it does not hold
    assert len(kernels.lumped_rows(s.indptr, s.cols, s.vals, 1, 1.0)[0]) == 0


def true_residual(s, p) -> float:
    a = s.to_scipy()
    return np.linalg.norm(s.rhs - a @ p) / np.linalg.norm(s.rhs)


@pytest.mark.parametrize("scheme, tau", [("original", 0.03), ("lsmps", 0.02)])
def test_the_answer_is_the_ppes_to_the_tolerance(scheme, tau):
    """The same system solved with A and with the lumped matrix as preconditioner:
    both answers satisfy A x = b. Bound: the GMRES of the least-squares PPE (right
    preconditioned) stops on the true residual, 1e-8 of |b|; CG stops on the
    preconditioned one, and the true residual is within the preconditioned operator's
    condition number of it (measured: 2e-9 at 1e5 unknowns with τ = 0.03); 1e-6 is
    two orders above either and far below a wrong row (O(1))."""
    answers = {}
    for t in (0.0, tau):
        clear_ppe_options()  # a case's options stay in PETSc's database (as the command line's would)
        solver = PressureSolver(PETSc.COMM_WORLD, {"ksp_rtol": 1e-8, "pmat_lump_tol": t}, symmetric=scheme == "original")
        assert solver.lump_tol == t
        s = system(scheme)
        reference = system(scheme)
        p = solver.solve(s, np.zeros(s.n_local))
        assert true_residual(reference, p) < 1e-6
        answers[t] = p
    scale = np.abs(answers[0.0]).max()
    # Two answers within 1e-6 of |b| in residual: their difference is bounded by the
    # PPE's condition number (~1e3 for this 480-row Laplacian) times that.
    assert np.abs(answers[tau] - answers[0.0]).max() < 1e-3 * scale


def test_the_preconditioning_matrix_is_sparser_and_not_used_by_a_direct_solve():
    solver = PressureSolver(PETSc.COMM_WORLD, {"pmat_lump_tol": 0.03})
    s = system()
    P = solver._preconditioning_matrix(s)
    A = s.matrix(PETSc.COMM_WORLD)
    assert P.getInfo()["nz_used"] < A.getInfo()["nz_used"]
    assert P.isSymmetric(0.0)  # told SPD like A (CG)
    P.destroy(), A.destroy()
    clear_ppe_options()
    direct = PressureSolver(PETSc.COMM_WORLD, {"ksp_type": "preonly", "pc_type": "lu", "pmat_lump_tol": 0.03})
    assert direct._preconditioning_matrix(system()) is None  # preonly: P⁻¹ b is the answer, so P must be A


def test_command_line_wins_over_case():
    PETSc.Options().setValue("ppe_pmat_lump_tol", "0")
    solver = PressureSolver(PETSc.COMM_WORLD, {"pmat_lump_tol": 0.05})
    assert solver.lump_tol == 0.0
