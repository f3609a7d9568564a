"""Implicit (backward Euler) viscosity for the MPS prediction step, solved with PETSc.

The prediction step of MPS (thesis §3.1 step 5) is u* = u^k + Δt(ν∇²u + g). Taken
explicitly (∇²u at u^k) it is stable only for νΔt·max|eig(L)| < 2, i.e. about
νΔt/l0² < 0.52 with the original Laplacian at r_e = 2.1 l0 (the checkerboard mode
has Lφ = −8·(2d/(λ n0))·w(l0)·φ = −3.88 φ/l0²). Backward Euler takes the viscous
term at the new velocity and is stable for any Δt:

    (I − Δt ν L) u*_c = u^k_c + Δt g_c        for each component c = x, y,

where L is the MPS Laplacian used for viscosity (Koshizuka & Oka 1996; thesis
eqs. 2.22–2.23, or the high-order forms of ``operators.VISCOSITIES``) written as pair
coefficients, (Lφ)_i = Σ_j a_ij (φ_j − φ_i). The unknowns are the fluid particles.
A neighbour that is not fluid (wall, body, moving boundary) keeps its prescribed
velocity and enters the right-hand side as known data: no-slip against its velocity.
Row i of a fluid particle reads

    (1 + νΔt Σ_j a_ij) u*_i − νΔt Σ_{j fluid} a_ij u*_j = b_i + νΔt Σ_{j not fluid} a_ij u_j,

with Σ_j over all of i's viscosity partners (fluid or not). When a_ij = a_ji (every
Laplacian of ``operators.LAPLACIANS`` depends on r_ij only, and a ghost pair is
computed from the same positions on both ranks) the matrix is symmetric; it is
I plus a weighted graph Laplacian plus a non-negative diagonal, so it is positive
definite with all eigenvalues ≥ 1 and strictly diagonally dominant, for any νΔt.

The matrix is assembled per rank in CSR form with global column numbers, as the PPE
(``ppe.LinearSystem``): global rows are an exclusive scan over the owned fluid
particles (:func:`number_fluid_rows`); ghosts get their owner's row through the
halo. Both components are solved with one KSP and one operator (two solves).

Options: prefix ``visc_``; code defaults < the case's ``viscous_solver:`` dict <
the command line, by ``ppe.set_options`` (imported, not copied; ``errors.SolverError``
and ``ppe.REASONS`` likewise). Default CG with block-Jacobi/ICC(0) to rtol 1e-10;
see :func:`default_options` for the measurements behind it.
"""

from __future__ import annotations

import time

import numpy as np
from petsc4py import PETSc
from scipy.sparse import csr_matrix

from .events import phase
from .neighbours import Pairs
from .errors import SolverError
from .ppe import REASONS, CSRRows, set_options


def default_options() -> dict[str, object]:
    """CG with block Jacobi and ICC(0) on each block (one block per rank), to rtol 1e-10.

    Why (``run_scripts/bench_viscous.py``, 1 rank, lattice with a wall frame, noisy
    velocity): the matrix is SPD with eigenvalues in [1, 1 + 5.8·νΔt/l0²] on a
    lattice (Gershgorin; the checkerboard reaches 1 + 3.9·νΔt/l0²), so every choice
    converges in few iterations and the set-up decides.
    At 1e5 rows, iterations per component and KSP seconds (set-up + both solves):

    ============  ==============  ==============  ==============
    νΔt/l0²       bjacobi/ICC(0)  Jacobi          BoomerAMG
    ============  ==============  ==============  ==============
    0.1           3–4, 0.036 s    8–9, 0.028 s    3, 0.15 s
    1             7, 0.048 s      22–23, 0.065 s  4–5, 0.23 s
    10            18–20, 0.098 s  70–71, 0.16 s   6, 0.26 s
    ============  ==============  ==============  ==============

    ICC(0) needs a third of Jacobi's iterations and wins from νΔt/l0² ≈ 1 on, the
    stiff regime that implicit viscosity is for; at 0.1 Jacobi is cheaper by its
    set-up but the explicit scheme would do there. BoomerAMG needs the fewest
    iterations, yet its set-up makes it 2.7–4.7× slower than ICC in all. The tolerance is relative to ‖b‖ ≈ ‖u‖; 1e-10 costs about
    a quarter more iterations than 1e-8 (18–20 against 15–16 at νΔt/l0² = 10) and
    keeps the solver error far below the viscous increment νΔt·Lu even where
    νΔt/l0² is small.
    """
    return {"ksp_type": "cg", "pc_type": "bjacobi", "sub_pc_type": "icc", "ksp_rtol": 1.0e-10}


def number_fluid_rows(comm, fluid_owned: np.ndarray) -> tuple[np.ndarray, int]:
    """Global row of every owned fluid particle (−1 for the others) and the row count.

    ``comm`` is a :class:`mps_petsc.parallel.Comm` (collective: every rank calls it);
    ``fluid_owned`` is a bool array over the owned particles. Rows are numbered by an
    exclusive scan of the owned fluid count, the same scheme as the PPE's
    ``Simulation.number_rows``. The caller stores the result in a particle field and
    refreshes it to the ghosts before :meth:`ViscousSolver.solve`, e.g.
    ``ps["visc_row"], n = number_fluid_rows(comm, fluid); halo.refresh(ps, ["visc_row"])``.
    """
    fluid_owned = np.asarray(fluid_owned, bool)
    n_local = int(fluid_owned.sum())
    start = comm.exscan(n_local)
    n_global = int(comm.sum(n_local))
    rows = np.full(len(fluid_owned), -1, np.int64)
    rows[fluid_owned] = start + np.arange(n_local)
    return rows, n_global


class ViscousSystem(CSRRows):
    """This rank's rows of (I − νΔt L) u* = b in CSR form with global columns, and the
    right-hand sides of both components (``rhs``: (n_rows_local, 2))."""


def assemble(pairs: Pairs, coef: np.ndarray, velocity: np.ndarray, row: np.ndarray,
             n_rows_global: int, nu_dt: float, base: np.ndarray) -> ViscousSystem:
    """Build this rank's rows of (I − νΔt L) u* = base + (known neighbours' terms).

    ``pairs``/``coef``: viscosity pairs (i owned, j owned or ghost) with a_ij;
    ``velocity``: (n_local, 2), read at the non-fluid neighbours j (their prescribed
    velocity); ``row``: (n_local,) global row of each local fluid particle, −1 for
    the others (this decides which j are unknowns); ``base``: (n_own, 2), the
    explicit part u^k + Δt g, read at the fluid rows.
    """
    n_own = pairs.n_own
    own_rows = np.nonzero(row[:n_own] >= 0)[0]
    nrows = own_rows.size
    local_of = np.full(n_own, -1, np.int64)
    local_of[own_rows] = np.arange(nrows)

    # Diagonal: 1 + νΔt Σ_j a_ij over every partner, fluid or not: a wall neighbour
    # pulls u_i towards its own velocity, and that term moves to the right-hand side.
    diag = 1.0 + nu_dt * np.bincount(pairs.i, weights=coef, minlength=n_own)[own_rows]

    li = local_of[pairs.i]
    unknown_j = row[pairs.j] >= 0
    off = np.flatnonzero((li >= 0) & unknown_j)  # fluid row, fluid column
    known = np.flatnonzero((li >= 0) & ~unknown_j)  # fluid row, prescribed neighbour
    rhs = np.array(base[own_rows], dtype=np.float64, copy=True)
    if known.size:
        wk, rk, vk = nu_dt * coef[known], li[known], velocity[pairs.j[known]]
        for c in range(2):
            rhs[:, c] += np.bincount(rk, weights=wk * vk[:, c], minlength=nrows)

    # CSR written in place: row k holds its diagonal, then its off-diagonal entries in
    # pair order. This needs the pairs grouped by i (PairList sorts them so); otherwise
    # a stable sort by row restores that. Then scipy sorts the columns within each row
    # (PETSc's CSR input wants them sorted): 7–10 ms at 1.3e6 entries, against 12–49 ms
    # through scipy's COO and 16–60 ms for one np.argsort of a (row, column) key
    # (measured on the loaded 2-core machine).
    r_off = li[off]
    if r_off.size > 1 and np.any(r_off[1:] < r_off[:-1]):
        order = np.argsort(r_off, kind="stable")
        off, r_off = off[order], r_off[order]
    itype = PETSc.IntType
    indptr = np.zeros(nrows + 1, itype)
    np.cumsum(np.bincount(r_off, minlength=nrows) + 1, out=indptr[1:])
    nnz = int(indptr[-1])
    cols = np.empty(nnz, itype)
    vals = np.empty(nnz, np.float64)
    pos_diag = indptr[:-1]
    pos_off = np.arange(off.size) + r_off + 1  # entries before: earlier off-diagonals + diagonals up to row
    cols[pos_diag] = row[own_rows]
    vals[pos_diag] = diag
    cols[pos_off] = row[pairs.j[off]]
    vals[pos_off] = -nu_dt * coef[off]
    m = csr_matrix((vals, cols, indptr), shape=(nrows, max(n_rows_global, 1)), copy=False)
    # Sorts the columns in place. Duplicates cannot arise from one pair per (i, j)
    # unless two local copies of one particle (a periodic image and its original)
    # both neighbour i, which P > 2 × halo width rules out; were they to, summing is
    # right (both copies are the same unknown), where PETSc would keep only one.
    m.sum_duplicates()
    first_row = int(row[own_rows[0]]) if nrows else 0  # rows numbered in a run (number_fluid_rows)
    return ViscousSystem(m.indptr.astype(itype, copy=False), m.indices.astype(itype, copy=False),
                         m.data, rhs, n_rows_global, first_row)


class ViscousSolver:
    """The implicit viscous step: one KSP per step, two solves (x and y) with it.

    ``petsc_comm``: the PETSc communicator of the run (``PETSc.COMM_WORLD``);
    ``case_options``: the case's ``viscous_solver:`` dict (PETSc option names without
    the ``visc_`` prefix, e.g. ``{"pc_type": "hypre", "ksp_rtol": 1e-8}``).

    After :meth:`solve`: ``last_iterations`` and ``last_reason`` are (x, y) tuples;
    ``last_seconds`` is (assembly incl. Mat creation, KSP set-up and both solves).
    """

    prefix = "visc_"

    def __init__(self, petsc_comm, case_options: dict | None = None):
        set_options(self.prefix, default_options(), case_options or {})
        self.comm = petsc_comm
        self.ksp = self._new_ksp()
        self.last_iterations = (0, 0)
        self.last_reason = (0, 0)
        self.last_seconds = (0.0, 0.0)

    def _new_ksp(self) -> "PETSc.KSP":
        ksp = PETSc.KSP().create(comm=self.comm)
        ksp.setOptionsPrefix(self.prefix)
        ksp.setFromOptions()
        # Guess u^k + Δt g (the solution as νΔt → 0); none for a direct solve (preonly).
        ksp.setInitialGuessNonzero(ksp.getType() != PETSc.KSP.Type.PREONLY)
        return ksp

    def describe(self) -> str:
        return f"{self.ksp.getType()}+{self.ksp.getPC().getType()}"

    def solve(self, pairs: Pairs, coef: np.ndarray, velocity: np.ndarray, row: np.ndarray,
              n_rows_global: int, nu: float, dt: float, base: np.ndarray) -> np.ndarray:
        """u* of the owned particles, (n_own, 2), from backward Euler viscosity.

        Collective over ``petsc_comm``. Arguments (local = owned + ghost, owned first):

        - ``pairs``: viscosity pairs at r^k, i owned, j local, r_ij < r_e — the same
          subset the explicit term uses (partners that carry a pressure: fluid, wall,
          body; not dummies); ``coef``: a_ij per pair (``operators.VISCOSITIES``).
        - ``velocity``: (n_local, 2) u^k; at non-fluid partners (owned or ghost) the
          velocity they move with, which is the Dirichlet datum.
        - ``row``: (n_local,) global row per local particle, −1 where not an unknown:
          owned from :func:`number_fluid_rows`, ghosts by ``halo.refresh`` of that field.
        - ``n_rows_global``: the row count returned by :func:`number_fluid_rows`.
        - ``nu``, ``dt``: kinematic viscosity and step.
        - ``base``: (n_own, 2) explicit part, u^k + Δt g (plus any other explicit force).

        Rows that are not unknowns are returned as ``velocity[:n_own]`` unchanged.
        Raises :class:`errors.SolverError` (PETSc's reason in words) when a solve
        diverges; every rank raises, since the reason is collective.
        """
        with phase("mps:explicit"):
            n_own = pairs.n_own
            out = np.array(velocity[:n_own], dtype=np.float64, copy=True)
            if n_rows_global == 0:
                self.last_iterations, self.last_reason = (0, 0), (0, 0)
                return out
            t0 = time.perf_counter()
            system = assemble(pairs, coef, velocity, row, n_rows_global, nu * dt, base)
            own_rows = np.nonzero(row[:n_own] >= 0)[0]
            A = system.matrix(self.comm)
            b, x = A.createVecs()
            t1 = time.perf_counter()
            # A fresh KSP each step: the number of fluid rows may change (inflow,
            # outflow, domain exit) and a KSP cannot take operators of another size;
            # the preconditioner is rebuilt each step in any case (the matrix changes).
            self.ksp.destroy()
            self.ksp = self._new_ksp()
            self.ksp.setOperators(A)
            its, reasons = [], []
            try:
                for comp in range(2):
                    b.setArray(system.rhs[:, comp])
                    x.setArray(base[own_rows, comp])
                    self.ksp.solve(b, x)  # the PC is set up once, at the first solve
                    its.append(self.ksp.getIterationNumber())
                    reasons.append(int(self.ksp.getConvergedReason()))
                    if reasons[-1] < 0:
                        break
                    out[own_rows, comp] = x.getArray()
            finally:
                A.destroy(), b.destroy(), x.destroy()
            its += [0] * (2 - len(its))
            reasons += [0] * (2 - len(reasons))
            self.last_iterations, self.last_reason = tuple(its), tuple(reasons)
            self.last_seconds = (t1 - t0, time.perf_counter() - t1)
            bad = [r for r in reasons if r < 0]
            if bad:
                comp = "xy"[reasons.index(bad[0])]
                name = REASONS.get(bad[0], str(bad[0]))
                raise SolverError(f"viscous solve ({comp} component) diverged: {name} ({bad[0]}) "
                                  f"after {its[reasons.index(bad[0])]} iterations of {self.describe()}")
            return out
