"""The pressure Poisson equation in PETSc: CSR assembly from arrays and a KSP solve.

The MPS Laplacian ∇²P_i = Σ_j a_ij (P_j − P_i) (``operators.LAPLACIANS``) is
assembled with the opposite sign, −L, which is symmetric positive definite once the
Dirichlet unknowns (free-surface particles, P = 0) are eliminated from the columns as
well as the rows (docs/petsc.md): a row i off the surface reads

    Σ_j a_ij P_i − Σ_{j not Dirichlet} a_ij P_j = −s_i,

and a Dirichlet row is d·P_i = 0, with d the lattice diagonal a·n0 so that the
spectrum of the identity rows sits with the rest. Each rank assembles its own rows
with global column numbers into one MPIAIJ matrix (``createAIJ(csr=...)``); global
rows come from an exclusive scan of owned unknowns, and ghosts carry their owner's
row through the halo.

A closed domain with no free surface (a periodic channel between walls) has no
Dirichlet row: every row of −L then sums to zero, the constant vector spans the null
space, and P is defined up to a constant. The solver attaches that null space to the
matrix, projects it out of the right-hand side and of the solution, and returns the
pressure of zero mean over the PPE unknowns (:meth:`PressureSolver.solve`).

Options: the KSP has the prefix ``ppe_``. Code defaults < the case's ``solver:`` <
the command line, which is already in the options database when this runs.

Preconditioner reuse: ``-ppe_pc_setup_every K`` (mps_petsc's own option, in the same
database, so ``solver: {pc_setup_every: K}`` in a case sets it too) builds the AMG
hierarchy on every K-th step only and preconditions the steps between with it. The
matrix of one step differs from the last by the particles' small moves, so the old
hierarchy is still a good, symmetric positive definite preconditioner for CG: the
answer is the same to the KSP tolerance, only the iteration count can change. A
fresh set-up is forced whenever any rank's number of rows changed (a stale PC cannot
take a matrix of another size), when the null space comes or goes, and after a
checkpoint (:meth:`PressureSolver.force_setup`), so that a restarted run repeats the
original bit for bit.

A cheaper preconditioning matrix: ``-ppe_pmat_lump_tol τ`` (also the program's own;
default 0, off) builds the preconditioner from the PPE's rows with the off-diagonal
entries below τ·d lumped onto the diagonal (:meth:`CSRRows.lumped`); the KSP still
solves the PPE. Measured, not a default (docs/results/performance.md).

A failed solve with BoomerAMG is retried once, from the same guess, with
``RETRY_OPTIONS`` (below): BoomerAMG's set-up is now and then broken on a well-posed
least-squares PPE (docs/results/solvers.md). The retry is counted
(:attr:`PressureSolver.retries`, run.json ``ppe_retries``); a second failure is the
error.
"""

from __future__ import annotations

import numpy as np
from petsc4py import PETSc

from . import kernels
from .errors import SolverError
from .neighbours import Pairs


def _reason_names() -> dict[int, str]:
    cr = PETSc.KSP.ConvergedReason
    return {getattr(cr, a): a for a in dir(cr) if a.isupper()}


REASONS = _reason_names()


def default_options(symmetric: bool = True) -> dict[str, object]:
    """CG with BoomerAMG (GAMG where PETSc has no hypre), to rtol 1e-8; for a
    non-symmetric Laplacian (the least-squares rows, ``scheme.laplacian: lsmps``)
    GMRES with BoomerAMG. Measured with the lsmps preset, each solve from a zero
    guess (1 rank): still tank (1564 particles, 50 steps) GMRES 6 iterations 6.8 ms,
    BiCGStab 4 iterations 4.8 ms; dam break (1368, 40 steps) GMRES 6 / 3.7 ms,
    BiCGStab 3.5 / 5.0 ms; the periodic Taylor–Green vortex (its singular PPE)
    GMRES 4.6 iterations, BiCGStab DIVERGED_MAX_IT. GMRES: never slower by more than
    1.4×, and it solves the singular system.

    The non-symmetric PPE's BoomerAMG uses HMIS coarsening with ext+i interpolation
    instead of hypre's Falgout/classical default: with Falgout the iterations depend on
    the row order, and the order a 2-rank run gives its rows doubles them. Measured on
    the dam break's first lsmps PPE at 1.06e6 unknowns (docs/results/peers.md): GMRES
    to 1e-8 took 20 iterations in the 1-rank order and 30 in the 2-rank order (the same
    matrix, solved on 1 rank), 8 in either with HMIS + ext+i; whole steps
    (run_scripts/bench.sh, 5 steps, 1 / 2 ranks) 16.9 / 14.4 s → 15.2 / 8.83 s at 1.06e6
    and 1.40 / 0.761 → 1.36 / 0.767 s at 1e5. The symmetric (original) PPE keeps the
    defaults: there HMIS and PMIS cost more per step on 1 and 2 ranks.

    Its interpolation is multipass, with one forward hybrid SOR/Jacobi sweep down and one
    backward sweep up (LEAST_SQUARES_BOOMERAMG): ext+i reads each row's neighbours'
    neighbours, about 750 entries for the least-squares rows' 28, and was most of the
    set-up, which was most of the solve. Measured (docs/results/solvers.md, "Cheaper
    BoomerAMG set-ups"): set-up + solve of the 1e5 dam break's first PPE 718 → 426 ms
    (1 rank; 923 → 394 on 2), of a developed 2 mm one 220 → 88 ms; whole steps from rest
    at 1e5 about 30 % faster on 1 and 2 ranks; in the dam break at 6 mm the same front
    error over four starts (0.0459 ± 0.0163 against 0.0457 ± 0.0164) in 15 % less wall
    time. Which 3 mm starts survive the far wall's impact changes with it, as with any
    change at round-off level (the ext+i set-up at rtol 1e-10 turns a survivor into a
    stop at 0.263 s and a stop into a survivor)."""
    pc = "hypre" if PETSc.Sys.hasExternalPackage("hypre") else "gamg"
    options = {"ksp_type": "cg" if symmetric else "gmres", "pc_type": pc, "ksp_rtol": 1.0e-8}
    if not symmetric and pc == "hypre":
        options.update(LEAST_SQUARES_BOOMERAMG)
    return options


# BoomerAMG for the non-symmetric (least-squares) PPE: see default_options
LEAST_SQUARES_BOOMERAMG = {"pc_hypre_boomeramg_coarsen_type": "HMIS",
                           "pc_hypre_boomeramg_interp_type": "multipass",
                           "pc_hypre_boomeramg_relax_type_down": "SOR/Jacobi",
                           "pc_hypre_boomeramg_relax_type_up": "backward-SOR/Jacobi"}


def _as_option(value) -> str | None:
    if value is True or value is None:
        return ""
    if value is False:
        return None
    return str(value)


def set_options(prefix: str, defaults: dict, case_options: dict) -> None:
    """Fill the options database under ``prefix`` without overriding the command line."""
    opts = PETSc.Options()
    merged = dict(defaults)
    merged.update(case_options or {})
    for key, value in merged.items():
        name = prefix + key.lstrip("-")
        if opts.hasName(name):
            continue  # the command line wins
        text = _as_option(value)
        if text is not None:
            opts.setValue(name, text)


# Options added only while a singular system (no Dirichlet row) is solved. BoomerAMG's
# default coarsest-level solver is Gaussian elimination, which divides by a round-off
# pivot on the singular coarsest matrix; the null-space projection of the KSP then
# leaves that noise in the preconditioned residual. Measured on the closed channel
# (cases/poiseuille.yaml, 1 rank): with elimination CG stops with
# DIVERGED_INDEFINITE_PC at step 93 at -ppe_ksp_rtol 1e-10 (the preconditioned residual
# stalls near 1e-8 of the start); with symmetric-SOR/Jacobi on the coarsest level all
# 400 steps converge, in 6 iterations to 1e-10 and 7-8 to 1e-12. PETSc ignores it
# unless the PC is hypre.
SINGULAR_DEFAULTS = {"pc_hypre_boomeramg_relax_type_coarse": "symmetric-SOR/Jacobi"}

# The options of the one retry of a failed solve with BoomerAMG (PressureSolver.solve).
# Now and then BoomerAMG's set-up gives a broken preconditioner for a well-posed PPE:
# GMRES stopped with DIVERGED_BREAKDOWN four times in the dam break with the lsmps preset
# or variants of it (3 and 6 mm, t = 0.13-0.24 s). Dumped and solved alone, those matrices solve directly
# (LU residual 2e-16 to 6e-16); which BoomerAMG set-up fails varies from matrix to
# matrix (HMIS + ext+i on three, the same with P_max 4 on the fourth, where P_max 0
# converges); a strong threshold of 0.5 converged on all four, in 7-8 iterations, the
# fewest of the set-ups that did (Falgout, PMIS, truncation 0.1; docs/results/solvers.md).
RETRY_OPTIONS = {"pc_hypre_boomeramg_strong_threshold": "0.5"}

# Krylov methods whose residual test, preconditioned on the right, is the true residual's
# (and which PETSc runs right-preconditioned); set unless a flag chooses the side.
RIGHT_PRECONDITIONED = ("gmres", "fgmres", "lgmres", "bcgs")


class PressureSolver:
    """One KSP for the whole run, fed a new matrix each step (the pattern changes)."""

    prefix = "ppe_"

    def __init__(self, petsc_comm, case_options: dict, symmetric: bool = True):
        """``symmetric``: whether the Laplacian's rows make a symmetric matrix; if not,
        the defaults are GMRES + BoomerAMG and CG (from the command line: the case
        file's is refused by presets.check) is an error in one line."""
        set_options(self.prefix, default_options(symmetric), case_options)
        self.symmetric = symmetric
        chosen = PETSc.Options().getString(self.prefix + "ksp_type", "")
        if not symmetric and chosen.lower() == "cg":
            raise SolverError(f"-{self.prefix}ksp_type cg needs a symmetric matrix, and the PPE of a "
                              f"non-symmetric Laplacian (scheme.laplacian: lsmps) is not: use gmres or bcgs")
        self.comm = petsc_comm
        self.ksp = self._new_ksp()
        self.last_iterations = 0
        self.last_reason = 0
        self.last_setup = True  # whether the last solve built its preconditioner
        self.last_retried = False  # whether the last solve failed once and was retried (RETRY_OPTIONS)
        self.retries = 0  # such retries over the run
        self.setup_every = max(1, PETSc.Options().getInt(self.prefix + "pc_setup_every", 1))
        self.lump_tol = PETSc.Options().getReal(self.prefix + "pmat_lump_tol", 0.0)
        self._age = None  # solves since the last set-up; None: set up at the next one
        self._layout = None  # (row ranges of all ranks, singular) at the last set-up

    def force_setup(self) -> None:
        """Build the preconditioner afresh at the next solve."""
        self._age = None

    def _setup_due(self, A: "PETSc.Mat", singular: bool) -> bool:
        """Same answer on every rank: the ownership ranges of all ranks are known
        everywhere, and age and flags change alike."""
        layout = (tuple(A.getOwnershipRanges()), singular)
        due = self._age is None or self._age >= self.setup_every or layout != self._layout
        if due:
            self._age, self._layout = 0, layout
        self._age += 1
        return due

    def _new_ksp(self, singular: bool = False, retry: bool = False) -> "PETSc.KSP":
        """A KSP from the options database; ``singular``: with SINGULAR_DEFAULTS where
        the case and the command line set nothing; ``retry``: with RETRY_OPTIONS over
        whatever is set (the database is restored afterwards)."""
        ksp = PETSc.KSP().create(comm=self.comm)
        ksp.setOptionsPrefix(self.prefix)
        opts, saved = PETSc.Options(), {}  # option set here: its value before (None: unset)
        if singular:  # defaults for a system with a null space; the command line and case win
            for key, value in SINGULAR_DEFAULTS.items():
                name = self.prefix + key
                if not opts.hasName(name):
                    saved[name] = None
                    opts.setValue(name, value)
        if retry:  # over whatever is set
            for key, value in RETRY_OPTIONS.items():
                name = self.prefix + key
                saved.setdefault(name, opts.getString(name) if opts.hasName(name) else None)
                opts.setValue(name, value)
        ksp.setFromOptions()
        for name, value in saved.items():  # the next step reads the database as it was
            if value is None:
                opts.delValue(name)
            else:
                opts.setValue(name, value)
        if singular and ksp.getType() == PETSc.KSP.Type.CG and not opts.hasName(self.prefix + "ksp_norm_type"):
            # CG's default test reads the preconditioned residual, and on a singular
            # system BoomerAMG's output carries a floor of noise that the null-space
            # projection does not remove. Measured (SPHERIC Test 6, D/l0 = 20,
            # Δt = 0.005, seed 3, step 764): the true residual fell to 3e-10 of ||b||
            # by iteration 9 while the preconditioned one stalled near 1e-7 of its
            # start, until CG stopped with DIVERGED_INDEFINITE_PC at iteration 14
            # (2 of 5 runs of that study). The test on ||b − Ax|| is the equation's
            # own residual, and costs one norm per iteration.
            ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
        if not singular and ksp.getType() in RIGHT_PRECONDITIONED and not opts.hasName(self.prefix + "ksp_pc_side"):
            # GMRES's default (left preconditioning) tests the preconditioned residual,
            # and with HMIS + ext+i BoomerAMG (the default then) on the least-squares PPE that says little
            # about ||b − Ax||. Measured (the dam break with the lsmps preset, 6 mm,
            # Δt = 5e-4 s, steps 1-600, -ppe_ksp_monitor_true_residual): at rtol 1e-8 six
            # solves stopped with a true residual above 1e-7 of ||b||, one at 1.6e-2
            # (step 458), and the run stopped at 0.373 s (pnd collapse); at 1e-10, or
            # with Falgout coarsening, it ran past 0.45 s. Right preconditioning makes
            # the test the true residual's, whatever the preconditioner (the same run:
            # largest true residual 2.5e-8 of ||b||, 7.20 iterations a solve against
            # 7.3). Not on a singular system: there, after _make_consistent, right-
            # preconditioned GMRES broke down (the periodic vortex, DIVERGED_BREAKDOWN
            # after 60 iterations, measured) where left preconditioning converges.
            ksp.setPCSide(PETSc.PC.Side.RIGHT)
        # The previous pressure is the guess; a direct solve (preonly) takes none, and
        # PETSc refuses preonly with a nonzero guess.
        ksp.setInitialGuessNonzero(ksp.getType() != PETSc.KSP.Type.PREONLY)
        return ksp

    @staticmethod
    def _has_dirichlet_row(system: "LinearSystem", like: "PETSc.Vec") -> bool:
        """Whether any rank holds a Dirichlet row: a collective sum, so every rank
        takes the same branch (a null space on some ranks only would hang or give
        each rank a different operator)."""
        flags = like.duplicate()
        flags.setArray(system.dirichlet_row.astype(np.float64))
        count = flags.sum()
        flags.destroy()
        return count > 0.5

    def _make_consistent(self, A: "PETSc.Mat", b: "PETSc.Vec", nullspace) -> None:
        """b projected onto the range of a singular non-symmetric A (the least-squares
        PPE of a closed domain): the range is orthogonal to y, Aᵀy = 0, not to the
        constant (A·1 = 0 still: every row sums to zero). y = 1 + z with Aᵀz = −Aᵀ1,
        a consistent system (1ᵀAᵀ1 = 0) solved by GMRES + BoomerAMG on Aᵀ to rtol
        1e-10 (options prefix ``ppe_left_``), then b ← b − (yᵀb/yᵀy) y. Without it
        left-preconditioned GMRES stops on a small preconditioned residual of an
        inconsistent system and returns a wrong pressure now and then (measured,
        cases/taylor_green.yaml at l0 = 1/32: the pressure error jumps from 7 % to 280 %
        at step 29; right-preconditioned GMRES breaks down instead)."""
        AT = A.transpose(PETSc.Mat())  # a new matrix (no argument: A is transposed in place)
        AT.setNullSpace(nullspace)
        one = AT.createVecRight()
        one.set(1.0)
        rhs = AT.createVecLeft()
        AT.mult(one, rhs)
        rhs.scale(-1.0)
        nullspace.remove(rhs)
        z = AT.createVecRight()
        ksp = PETSc.KSP().create(comm=self.comm)
        ksp.setOptionsPrefix(self.prefix + "left_")
        ksp.setType("gmres")
        ksp.getPC().setType("hypre" if PETSc.Sys.hasExternalPackage("hypre") else "gamg")
        ksp.setTolerances(rtol=1e-10)
        ksp.setFromOptions()
        ksp.setOperators(AT)
        ksp.solve(rhs, z)
        reason = int(ksp.getConvergedReason())
        z.axpy(1.0, one)  # y
        b.axpy(-z.dot(b) / z.dot(z), z)
        ksp.destroy(), AT.destroy(), one.destroy(), rhs.destroy(), z.destroy()
        if reason < 0:
            raise SolverError(f"pressure solve: the left null vector of the singular PPE did not converge: "
                              f"{REASONS.get(reason, str(reason))} ({reason})")

    def _can_retry(self) -> bool:
        """An iterative solve with BoomerAMG (RETRY_OPTIONS are hypre's)."""
        return (self.ksp.getType() != PETSc.KSP.Type.PREONLY
                and self.ksp.getPC().getType() == PETSc.PC.Type.HYPRE)

    def describe(self) -> str:
        return f"{self.ksp.getType()}+{self.ksp.getPC().getType()}"

    def _release_if_done(self) -> None:
        """After a solve whose successor sets up afresh anyway, drop the operators and
        the AMG hierarchy now (KSPReset), so they do not sit in memory through the
        next step's pair lists and assembly (measured at 1.06e6 particles: the
        peak grew step by step by about that much before)."""
        if self._age is None or self._age >= self.setup_every:
            self.ksp.reset()

    def _preconditioning_matrix(self, system: "LinearSystem") -> "PETSc.Mat | None":
        """The matrix the preconditioner is built from: ``system``'s rows with the
        off-diagonal entries below τ·d lumped onto the diagonal (``kernels.lumped_rows``;
        τ = ``-ppe_pmat_lump_tol``, d the lattice diagonal of the Dirichlet rows), or
        None for A itself (τ = 0, or a direct solve); the same answer on every rank.
        The KSP still solves A x = b to its tolerance; only the preconditioner is
        cheaper to build and to apply."""
        if self.lump_tol <= 0.0 or system.indptr is None:
            return None
        if self.ksp.getType() == PETSc.KSP.Type.PREONLY:  # P⁻¹ is the answer there: it must be A's
            return None
        return system.lumped(self.lump_tol * system.scale).matrix(self.comm)

    def solve(self, system: "LinearSystem", guess: np.ndarray) -> np.ndarray:
        """P from ``system``; its CSR arrays are released once PETSc holds its copy
        (memory: they would otherwise sit beside the matrix and the AMG hierarchy)."""
        A = system.matrix(self.comm)
        b = A.createVecRight()
        x = A.createVecRight()
        b.setArray(system.rhs)
        start = np.where(system.dirichlet_row, 0.0, guess)
        x.setArray(start)
        nullspace = None
        if system.n_global and not self._has_dirichlet_row(system, b):
            # No Dirichlet row anywhere (closed domain, no free surface): the rows of −L
            # sum to zero (a_ij summed on the diagonal, −a_ij off it, no column
            # eliminated), so A·1 = 0 and A is singular, positive semi-definite. CG
            # converges on such a system only if b lies in the range of A, i.e. is
            # orthogonal to 1 (A is symmetric, so its range is the complement of its
            # null space); the source Σ s_i is not zero in general (pnd errors of the
            # lattice), so project b, and tell the KSP and the AMG about the null space
            # (the Krylov iterates are projected, and P is fixed to zero mean). The
            # original, CMPS and GC gradients see only pressure differences, so the
            # constant does not matter to them (the φ_i + φ_j sums of Tanaka–Masunaga
            # and of GC as printed do see it, through Σ w r_ij⃗/r²; zero mean is the
            # choice here).
            # A group of particles cut off from the rest would add a null vector of its
            # own; the step pins every such block (module ppe_blocks), leaving this
            # path only the case of one closed block, so one constant is it.
            nullspace = PETSc.NullSpace().create(constant=True, comm=self.comm)
            A.setNullSpace(nullspace)
            if system.symmetric:
                nullspace.remove(b)
            else:
                self._make_consistent(A, b, nullspace)
        # The matrix changes pattern every step and may change size (particles move,
        # and a local size may change on one rank only). A KSP cannot take operators
        # of another size, and KSPReset does not reach GAMG's inner coarse solvers, so
        # a set-up step gets a fresh KSP from the options (on every rank: a collective
        # call); the steps between keep the KSP and its preconditioner.
        self.last_setup = self._setup_due(A, nullspace is not None)
        P = None
        if self.last_setup:
            self.ksp.destroy()
            self.ksp = self._new_ksp(singular=nullspace is not None)
            P = self._preconditioning_matrix(system)
        else:
            self.ksp.getPC().setReusePreconditioner(True)
        system.release()
        self.ksp.setOperators(A, A if P is None else P)
        self.ksp.solve(b, x)
        self.last_iterations = self.ksp.getIterationNumber()
        self.last_reason = int(self.ksp.getConvergedReason())
        self.last_retried = False
        if self.last_reason < 0 and self._can_retry():
            # A broken BoomerAMG set-up (RETRY_OPTIONS): once more from the same guess with a
            # preconditioner built another way; the next step sets up afresh as before.
            # The reason is the same on every rank, so every rank retries.
            self.ksp.destroy()
            self.ksp = self._new_ksp(singular=nullspace is not None, retry=True)
            self.ksp.setOperators(A, A if P is None else P)
            x.setArray(start)
            self.ksp.solve(b, x)
            self.last_iterations += self.ksp.getIterationNumber()
            self.last_reason = int(self.ksp.getConvergedReason())
            self.last_retried = True
            self.retries += 1
            self._age = None
        self._release_if_done()
        if nullspace is not None:
            nullspace.remove(x)  # zero mean: the initial guess carried a constant
            nullspace.destroy()
        out = x.getArray().copy()
        A.destroy(), b.destroy(), x.destroy()
        if P is not None:
            P.destroy()
        if self.last_reason < 0:
            name = REASONS.get(self.last_reason, str(self.last_reason))
            raise SolverError(f"pressure solve diverged: {name} ({self.last_reason}) after "
                              f"{self.last_iterations} iterations of {self.describe()}")
        out[system.dirichlet_row] = 0.0
        return out


class CSRRows:
    """This rank's rows of a distributed SPD system in CSR form with global columns
    (the PPE here; the implicit viscous step in :mod:`mps_petsc.viscous`).
    ``symmetric`` False: the rows are not symmetric (PETSc is not told SPD)."""

    symmetric = True

    def __init__(self, indptr, cols, vals, rhs, n_global, first_row=None):
        """``first_row``: the global number of this rank's first row (its rows are
        first_row, first_row + 1, ...); None if unknown (the slower copy path)."""
        self.indptr, self.cols, self.vals = indptr, cols, vals
        self.rhs, self.n_global, self.first_row = rhs, n_global, first_row

    @property
    def n_local(self) -> int:
        return len(self.rhs)

    def matrix(self, petsc_comm) -> "PETSc.Mat":
        n = self.n_local
        # createAIJWithArrays: on one rank PETSc takes the arrays as they are (no copy,
        # no row-by-row insertion; 5 ms against 32 ms for createAIJ(csr=) at 1.2e6
        # entries). On several, one CSR with global columns is inserted row by row
        # into the diagonal and off-diagonal blocks (MatMPIAIJSetPreallocationCSR), so
        # the rows are split here in one compiled pass and the two blocks handed over
        # as they are (MatCreateMPIAIJWithSplitArrays; petsc4py keeps the arrays alive
        # with the matrix). Measured on 2 ranks, a 1e5-row lattice Laplacian of 13
        # entries a row: 13.4 ms against 4.2 ms, the split included (1 rank: 1.6 ms;
        # run_scripts/bench_matrix.py).
        csr = (self.indptr, self.cols, self.vals)
        if petsc_comm.getSize() > 1 and self.first_row is not None:
            split = kernels.split_rows(self.indptr, self.cols, self.vals, int(self.first_row))
            if len(split[0]):
                csr = (split[:3], split[3:])
        A = PETSc.Mat().createAIJWithArrays(size=((n, self.n_global), (n, self.n_global)), csr=csr,
                                            comm=petsc_comm)
        if self.symmetric:
            A.setOption(PETSc.Mat.Option.SPD, True)
        A.assemble()
        return A

    def lumped(self, threshold: float) -> "CSRRows":
        """These rows with every off-diagonal entry below ``threshold`` in magnitude
        lumped onto the diagonal (``kernels.lumped_rows``: row sums kept). Where the
        rows are not this rank's contiguous range from ``first_row`` they come back
        as they are (every rank still gets rows: the matrix is a collective)."""
        indptr, cols, vals = self.indptr, self.cols, self.vals
        if self.first_row is not None:
            lumped = kernels.lumped_rows(indptr, cols, vals, int(self.first_row), float(threshold))
            if len(lumped[0]):
                indptr, cols, vals = lumped
        rows = CSRRows(indptr, cols, vals, self.rhs, self.n_global, self.first_row)
        rows.symmetric = self.symmetric
        return rows

    def release(self) -> None:
        """Drop the CSR arrays (after :meth:`matrix`); ``rhs`` stays."""
        self.indptr = self.cols = self.vals = None

    def to_scipy(self):
        """This rank's rows as a scipy CSR matrix (tests and diagnostics)."""
        from scipy.sparse import csr_matrix

        return csr_matrix((self.vals, self.cols, self.indptr), shape=(self.n_local, self.n_global))


class LinearSystem(CSRRows):
    """Local rows of −L P = −s in CSR form with global columns."""

    def __init__(self, indptr, cols, vals, rhs, dirichlet_row, n_global, first_row=None, scale=1.0):
        """``scale``: the size of an interior row's diagonal (the lattice's), against
        which ``-ppe_pmat_lump_tol`` is read."""
        super().__init__(indptr, cols, vals, rhs, n_global, first_row)
        self.dirichlet_row = dirichlet_row
        self.scale = float(scale)


def assemble(pairs: Pairs, coef: np.ndarray, source: np.ndarray, unknown: np.ndarray,
             dirichlet: np.ndarray, row: np.ndarray, n_global: int, diagonal: float,
             symmetric: bool = True) -> LinearSystem:
    """Build this rank's rows of the PPE.

    The rows are those of i's own coefficients whatever their symmetry: row i is
    Σ_j a_ij P_i − Σ_j a_ij P_j, with a_ij the coefficient of the pair (i, j) as i
    sees it. The original Laplacian has a_ij = a_ji, so −L is symmetric (and SPD once
    the Dirichlet columns are gone); the least-squares rows c_ij of
    :mod:`mps_petsc.lsmps` are not (c_ij ≠ c_ji): pass ``symmetric=False`` and the
    same rows are assembled with no symmetrisation, the Dirichlet columns moved to
    the right-hand side (P = 0 there, so they drop out), and PETSc is not told SPD.

    ``pairs``/``coef``: Laplacian pairs among particles that carry a pressure, with
    a_ij; ``source``: s_i per owned particle; ``unknown``: per local particle (owned +
    ghost), true for PPE particles; ``dirichlet``: per local particle; ``row``: global
    row of every local PPE particle; ``diagonal``: the value of a Dirichlet row.
    """
    n_own = pairs.n_own
    own_rows = np.nonzero(unknown[:n_own])[0]
    dir_own = dirichlet[own_rows]
    # Rows in one compiled pass over the pairs (grouped by i): the diagonal Σ_j a_ij,
    # and −a_ij for each non-Dirichlet unknown j of a non-Dirichlet row i, columns
    # ascending. The caller makes a row with no pressure-carrying neighbour Dirichlet.
    column = np.where(unknown & ~dirichlet, row, -1)  # one gather per pair in the kernel
    indptr, c, v = kernels.ppe_rows(pairs.i, pairs.j, coef, n_own, own_rows, row, column, dirichlet, diagonal)
    indptr, c = indptr.astype(PETSc.IntType, copy=False), c.astype(PETSc.IntType, copy=False)
    rhs = np.where(dir_own, 0.0, -source[own_rows])
    first_row = int(row[own_rows[0]]) if own_rows.size else 0  # rows are numbered in a run (Simulation.number_rows)
    system = LinearSystem(indptr, c, v, rhs, dir_own, n_global, first_row, scale=diagonal)
    system.symmetric = bool(symmetric)
    return system
