"""Preconditioner reuse in the pressure solver (``-ppe_pc_setup_every K``, mps_petsc.ppe).

Systems: the PPE of a square lattice of particles (r_e = 2.1 l0, original Laplacian)
with its top row Dirichlet, assembled by mps_petsc.ppe.assemble; "the next step" is
the same lattice with every particle moved by up to 0.05 l0, the size of one step's
motion at the dam break's Courant number. Tolerance: solves to rtol 1e-12, so two
solutions of one system agree to ~1e-12 of |P| whatever the preconditioner (CG stops
on the preconditioned residual; the factor 1e3 allows for the condition number of the
preconditioned operator between that residual and the error).
"""

import numpy as np
import pytest
from petsc4py import PETSc

from mps_petsc import operators as ops
from mps_petsc.neighbours import PairList
from mps_petsc.ppe import PressureSolver, assemble

L0, RATIO = 0.01, 2.1
RTOL = 1e-12


pytestmark = pytest.mark.usefixtures("clean_ppe_options")  # tests/conftest.py


def system(nx=30, ny=20, jitter=0.0, seed=0):
    ref = ops.Reference.from_lattice(L0, RATIO)
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    pos = L0 * np.stack([ix.ravel(), iy.ravel()], axis=1).astype(float)
    pos += jitter * L0 * np.random.default_rng(seed).uniform(-1, 1, pos.shape)
    n = len(pos)
    pairs = PairList(pos, n, 1.1 * ref.re).at(pos, ref.re)
    coef = ops.laplacian_original(pairs, ref)
    dirichlet = iy.ravel() == ny - 1
    source = np.ones(n)
    rows = np.arange(n, dtype=np.int64)
    return assemble(pairs, coef, source, np.ones(n, bool), dirichlet, rows, n, diagonal=2.0 * 2 / ref.lam)


def test_setup_schedule_and_answer():
    """K = 3: set-ups at solves 1, 4, 7; a change of size and force_setup() each force
    one; the answers of reused steps equal fresh solves to the tolerance."""
    reuse = PressureSolver(PETSc.COMM_WORLD, {"ksp_rtol": RTOL, "pc_setup_every": 3})
    assert reuse.setup_every == 3
    flags = []
    for seed in range(7):  # seven "steps"; a system is used up by its solve
        s = system(jitter=0.05, seed=seed)
        p = reuse.solve(s, np.zeros(s.n_local))
        flags.append(reuse.last_setup)
        fresh = PressureSolver(PETSc.COMM_WORLD, {"ksp_rtol": RTOL, "pc_setup_every": 1})
        q = fresh.solve(system(jitter=0.05, seed=seed), np.zeros(s.n_local))
        assert fresh.last_setup
        assert np.max(np.abs(p - q)) <= 1e3 * RTOL * np.max(np.abs(q))
    assert flags == [True, False, False, True, False, False, True]

    bigger = system(nx=31)  # another number of rows: a stale PC cannot take it
    reuse.solve(bigger, np.zeros(bigger.n_local))
    assert reuse.last_setup
    same = system(nx=31, jitter=0.05)
    reuse.solve(same, np.zeros(same.n_local))
    assert not reuse.last_setup
    reuse.force_setup()  # what a checkpoint does
    reuse.solve(system(nx=31), np.zeros(same.n_local))
    assert reuse.last_setup


def test_command_line_wins_over_case():
    """The command line (already in the database) beats the case's pc_setup_every."""
    PETSc.Options().setValue("ppe_pc_setup_every", "5")
    solver = PressureSolver(PETSc.COMM_WORLD, {"pc_setup_every": 2})
    assert solver.setup_every == 5


def test_a_failed_solve_is_retried_once_with_the_retry_options(monkeypatch):
    """A solve that fails (here: one CG iteration allowed) is repeated once from the
    same guess with RETRY_OPTIONS over the database (here they allow the iterations):
    the answer is the PPE's, both tries' iterations count, the retry is counted, the
    database is as before afterwards, and the next solve is set up with the run's own
    options again (and so fails again here). With no retry left, the error names the
    reason."""
    from mps_petsc import ppe
    from mps_petsc.errors import SolverError

    monkeypatch.setattr(ppe, "RETRY_OPTIONS", {"ksp_max_it": "500"})
    solver = PressureSolver(PETSc.COMM_WORLD, {"ksp_rtol": RTOL, "ksp_max_it": 1})
    s, reference = system(jitter=0.05), system(jitter=0.05)
    p = solver.solve(s, np.zeros(s.n_local))
    assert solver.last_retried and solver.retries == 1 and solver.last_reason > 0
    assert solver.last_iterations > 1  # the failed try's one iteration and the retry's
    a = reference.to_scipy()
    assert np.linalg.norm(reference.rhs - a @ p) <= 1e-6 * np.linalg.norm(reference.rhs)
    assert PETSc.Options().getInt("ppe_ksp_max_it") == 1  # restored
    s = system(jitter=0.05)
    solver.solve(s, np.zeros(s.n_local))
    assert solver.last_retried and solver.retries == 2  # the next step's own options failed again
    monkeypatch.setattr(ppe, "RETRY_OPTIONS", {"ksp_max_it": "1"})
    with pytest.raises(SolverError, match="DIVERGED_MAX_IT"):
        solver.solve(system(jitter=0.05), np.zeros(s.n_local))
