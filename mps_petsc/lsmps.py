"""Least-squares MPS operators (LSMPS, type A, second order, 2D): issue 16 item 1.

Tamai & Koshizuka, "Least squares moving particle semi-implicit method", Comp. Part.
Mech. 1 (2014) 277–305, doi:10.1007/s40571-014-0027-2; the formulas as in
docs/lsmps.md, checked by tests/test_lsmps.py.

For particle i and its neighbours j with r_ij < r_ls (the fit's own radius,
``radius``, default 3.1 l0: about 28 neighbours on a square lattice):

- weight        w_ij = (1 − r_ij/r_ls)²,
- scaled offset s_ij = (x_j − x_i)/r_s, r_s = l0,
- basis         p(s) = [s_x, s_y, s_x², s_x s_y, s_y²]ᵀ (no constant term: f_i is known),
- moments       M_i = Σ_j w_ij p(s_ij) p(s_ij)ᵀ (5 × 5, symmetric),
- fit           a_i = M_i⁻¹ Σ_j w_ij p(s_ij) (f_j − f_i),

and from the Taylor expansion f_j − f_i = r_s(f_x s_x + f_y s_y) + r_s²(½f_xx s_x² +
f_xy s_x s_y + ½f_yy s_y²) + O(r³):

    ∂x = a₁/r_s, ∂y = a₂/r_s, ∂xx = 2a₃/r_s², ∂xy = a₄/r_s², ∂yy = 2a₅/r_s².

Each derivative is a row of weights over the pair list, D_i f = Σ_j c_ij (f_j − f_i),
with c_ij = σ_k w_ij (M_i⁻¹ p(s_ij))_k, σ = (1/r_s, 1/r_s, 2/r_s², 1/r_s², 2/r_s²), and
the Laplacian's row is c_xx + c_yy. The rows are not symmetric (c_ij ≠ c_ji): a PPE
built from them needs a non-symmetric matrix and solver (see :func:`laplacian`).
The fit reproduces every quadratic field exactly wherever M_i is invertible,
whatever the arrangement (a one-sided neighbourhood too); the truncation error is
the cubic remainder, O(r_s²) for the gradient and O(r_s) for second derivatives.

Fallback, where the 5-term fit is not trusted (sparse or one- or two-row
neighbourhoods: splashes): fewer than ``min_neighbours`` (6: five unknowns need at
least five neighbours, one more so that the fit is a least-squares one) or a
reciprocal condition number rcond₁(M_i) = 1/(‖M_i‖₁‖M_i⁻¹‖₁) below ``rcond_min``
(1e-3). Measured rcond₁ (r_ls = 3.1 l0, square lattice): interior 0.26 (±0.25 l0
perturbation: ≥ 0.16), top row of a block (half plane) 0.011, lattice corner
(quarter plane) 0.008 (±0.25 l0: ≥ 0.0029), a strip of three rows ≥ 0.0077; a strip
of two rows is singular on the lattice and 2e-4…6e-4 at ±0.1 l0 (its curvature
across the strip comes from the perturbation alone). 1e-3 keeps every neighbourhood
of three rows or more (a margin of ≥ 2.9 below the worst of them) and rejects
degenerate strips; it bounds the fit's amplification of the data's error at
κ₁ ≤ 1e3, ~250 times the interior's. Such a particle gets
- the gradient of the first-order fit (basis [s_x, s_y], the 2 × 2 block of M_i),
  if that block has ≥ 2 neighbours and rcond₁ ≥ ``rcond_min``: exact for linear
  fields, O(r_s) (status FIRST_ORDER, second derivatives 0);
- otherwise none (status NO_FIT, every coefficient 0: an isolated particle or a
  single straight row, whose gradient across the row is undefined);
- for the Laplacian, the caller's ``fallback_laplacian`` row (the registry gives the
  original MPS row 2d/(λ n0) w_ij, thesis eqs. 2.22–2.23, over the pairs given).
``fallbacks`` counts the particles that are not FULL, for the diagnostics.

Reach: the fit uses the pairs with r < r_ls, so the pair list must reach r_ls (the
registry entries check r_e of the case ≥ r_ls and raise a CaseError otherwise:
set ``particles.radius_ratio`` to 3.1 or more for ``lsmps``).
"""

from __future__ import annotations

import weakref

import numpy as np

from . import lsmps_kernels as kern
from .errors import CaseError
from .lsmps_kernels import FIRST_ORDER, FULL, NO_FIT, apply_rows
from .neighbours import Pairs

RADIUS_RATIO = 3.1  # r_ls / l0, Tamai & Koshizuka's choice for a second-order basis in 2D
RCOND_MIN = 1e-3  # see the module docstring
MIN_NEIGHBOURS = 6
COMPONENTS = ("x", "y", "xx", "xy", "yy")

__all__ = ["LeastSquares", "fit_for", "first_order_rows", "positive_rows", "gradient", "divergence", "laplacian", "FULL", "FIRST_ORDER",
           "NO_FIT", "RADIUS_RATIO", "RCOND_MIN", "MIN_NEIGHBOURS"]


def csr_offsets(i: np.ndarray, n_own: int) -> np.ndarray:
    """indptr of a pair list grouped by i (pairs of a at indptr[a]:indptr[a+1]);
    refuses a list that is not grouped."""
    indptr, grouped = kern.csr_offsets(i, n_own)  # one compiled pass (searchsorted: 14 ms at 2.8e6 pairs)
    if not grouped:
        raise ValueError("LSMPS needs the pairs grouped by i (CSR order, as PairList.at gives them)")
    return indptr


def row_offsets(pairs: Pairs) -> np.ndarray:
    """:func:`csr_offsets` of ``pairs``, kept on the pair list while its ``i`` is the
    array counted. Why: the fit, the row bound and the two wall passes each asked for
    them, four passes of 4.5 ms over the same 2.8e6 pairs a step at 1e5 particles."""
    cached = getattr(pairs, "_row_offsets", None)
    if cached is not None and cached[0] is pairs.i and cached[1] == pairs.n_own:
        return cached[2]
    indptr = csr_offsets(pairs.i, pairs.n_own)
    pairs._row_offsets = (pairs.i, pairs.n_own, indptr)
    return indptr


class LeastSquares:
    """The LSMPS fit of every owned particle of ``pairs``.

    ``coef`` (m, 5): c_ij of ∂x, ∂y, ∂xx, ∂xy, ∂yy (formula in the module docstring;
    pairs at r ≥ ``radius`` get 0); ``status`` (n_own,) FULL / FIRST_ORDER / NO_FIT;
    ``rcond`` the 1-norm reciprocal condition number of each M_i; ``count`` the
    neighbours within ``radius``; ``fallbacks`` the number of particles not FULL.
    ``fallback_laplacian`` (m,), a number k (the row k w_ij) or None: the Laplacian
    row used where the 5-term fit is not (None: those rows are 0).

    What is kept is per particle, M_i⁻¹ (module lsmps_kernels): ``coef`` and
    ``laplacian`` are computed when asked (a new array each time), and the operators
    sum the fit's moment vector from the pair list's geometry as they go (the rows'
    results to round-off; module lsmps_kernels). Why: 200 bytes a particle instead of
    48 a pair, and the fit lives through the PPE solve, while the pairs' geometry is dropped
    (mps_petsc.timestep), and serves the pressure gradient after it (fit_for).
    The fit holds its pair list weakly: the pair list holds the fit (fit_for's
    cache), and a cycle between them would keep both, and every array of the pair
    list, until Python's cycle collector runs (measured before: +0.5 GB a step at
    1e5 particles, 1 rank, over the first six steps).
    """

    def __init__(self, pairs: Pairs, l0: float, radius: float | None = None,
                 fallback_laplacian: np.ndarray | float | None = None, rcond_min: float = RCOND_MIN,
                 min_neighbours: int = MIN_NEIGHBOURS):
        self._pairs = weakref.ref(pairs)
        self.n_own = pairs.n_own
        self.l0 = float(l0)
        self.radius = RADIUS_RATIO * self.l0 if radius is None else float(radius)
        self.rcond_min, self.min_neighbours = float(rcond_min), int(min_neighbours)
        self.fallback_laplacian = fallback_laplacian
        self.indptr = row_offsets(pairs)
        dx, r = self._geometry(pairs)
        self.inverse, self.status, self.rcond, self.count, self._first, self.geometry = kern.lsmps_moments(
            self.indptr, dx, r, self.radius, self.l0, self.rcond_min, self.min_neighbours)
        self.order = kern.fit_order(self.status)
        self._fitted = (weakref.ref(pairs.i), weakref.ref(dx), weakref.ref(r))  # the arrays fitted

    @staticmethod
    def _geometry(pairs: Pairs):
        return _contiguous(pairs.dx), _contiguous(pairs.r)

    @property
    def pairs(self) -> Pairs:
        p = self._pairs()
        if p is None:
            raise RuntimeError("the pair list of this least-squares fit is gone")
        return p

    @property
    def fallbacks(self) -> int:
        """Particles whose fit is not the 5-term one (FIRST_ORDER or NO_FIT)."""
        return int(np.count_nonzero(self.status != FULL))

    @property
    def coef(self) -> np.ndarray:
        """(m, 5) rows c_ij of ∂x, ∂y, ∂xx, ∂xy, ∂yy (a new array: tests and scripts)."""
        dx, r = self._geometry(self.pairs)
        return kern.lsmps_rows(self.indptr, dx, r, self.radius, self.l0, self.inverse, self.order,
                               np.arange(5, dtype=np.int64))

    @property
    def laplacian(self) -> np.ndarray:
        """(m,) the Laplacian row c_xx + c_yy, the fallback row where the fit is not
        the 5-term one (a new array each time)."""
        p = self.pairs
        dx, r = self._geometry(p)
        fb, k = self.fallback_laplacian, 0.0
        given, scaled = np.zeros(0), np.zeros(0)
        if isinstance(fb, np.ndarray):
            given = np.ascontiguousarray(fb, dtype=np.float64)
        elif fb is not None:
            scaled, k = np.ascontiguousarray(p.w, dtype=np.float64), float(fb)
        return kern.lsmps_laplacian(self.indptr, dx, r, self.radius, self.l0, self.inverse, self.order,
                                    given, scaled, k)

    def apply(self, coef: np.ndarray, phi: np.ndarray, select=None) -> np.ndarray:
        """Σ_j c_ij (φ_j − φ_i) per owned i for given coefficient rows, one column (m,)
        or several (m, k); only pairs where ``select`` holds if given (one compiled pass)."""
        p = self.pairs
        out = apply_rows(p.i, p.j, coef if coef.ndim == 2 else coef[:, None], _contiguous(phi), _select(select),
                         p.n_own)
        return out if coef.ndim == 2 else out[:, 0]

    def _apply_fit(self, cols, phi: np.ndarray, select=None) -> np.ndarray:
        """(n_own, nf, len(cols)): derivatives ``cols`` of each column of ``phi``
        (n_local, nf), one pass over the pairs per two columns (the kernel keeps two
        fields' moment vectors in registers)."""
        p = self.pairs
        dx, r = self._geometry(p)
        cols, sel = np.asarray(cols, dtype=np.int64), _select(select)
        parts = [kern.lsmps_apply(self.indptr, p.j, dx, r, self.radius, self.l0, self.inverse, self.order,
                                  cols, np.ascontiguousarray(phi[:, k:k + 2]), sel)
                 for k in range(0, phi.shape[1], 2)]
        return parts[0] if len(parts) == 1 else np.concatenate(parts, axis=1)

    def gradient(self, phi: np.ndarray, select=None) -> np.ndarray:
        """(∂x φ, ∂y φ) per owned i, (n_own, 2)."""
        return self._apply_fit((0, 1), _contiguous(phi)[:, None], select)[:, 0, :]

    def gradients(self, phi: np.ndarray) -> np.ndarray:
        """(∂x, ∂y) of every column of ``phi`` (n_local, nf): (n_own, nf, 2), one pass
        (shifting: ∇u_x and ∇u_y)."""
        return self._apply_fit((0, 1), np.ascontiguousarray(phi, dtype=np.float64))

    def derivatives(self, phi: np.ndarray) -> np.ndarray:
        """All five fitted derivatives (∂x, ∂y, ∂xx, ∂xy, ∂yy), (n_own, 5); the
        second derivatives are 0 where the fit fell back."""
        return self._apply_fit(range(5), _contiguous(phi)[:, None])[:, 0, :]

    def divergence(self, u: np.ndarray) -> np.ndarray:
        """∇·u_i = Σ_j c^x_ij (u_x,j − u_x,i) + c^y_ij (u_y,j − u_y,i)."""
        d = self._apply_fit((0, 1), np.ascontiguousarray(u[:, :2], dtype=np.float64))
        return d[:, 0, 0] + d[:, 1, 1]

    def first_order_gradient(self, phi: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """The first-order fit's gradient (the rows of :func:`first_order_rows`, the
        same numbers) at the owned particles where ``rows`` holds, 0 elsewhere."""
        p = self.pairs
        dx, r = self._geometry(p)
        return kern.first_order_apply(self.indptr, p.j, dx, r, self.radius, self.l0, self._first,
                                      np.ascontiguousarray(rows, dtype=np.bool_), _contiguous(phi))

    def first_order_rcond(self) -> np.ndarray:
        """rcond₁ of each owned particle's first-order moment matrix M1 (the 2 × 2 block of
        M_i, which :meth:`first_order_gradient` inverts), 0 where it was not inverted.

        From the kept inverse (a, b, c) = (M1yy, −M1xy, M1xx)/det alone: M1 = det·[[c, −b],
        [−b, a]], so ‖M1‖₁ = det·‖M1⁻¹‖₁ and rcond₁ = 1/(det ‖M1⁻¹‖₁²) with 1/det = ac − b²."""
        a, b, c = self._first[:, 0], self._first[:, 1], self._first[:, 2]
        norm = np.maximum(np.abs(a) + np.abs(b), np.abs(b) + np.abs(c))
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(norm > 0, (a * c - b * b) / np.where(norm > 0, norm, 1.0) ** 2, 0.0)

    def apply_laplacian(self, phi: np.ndarray) -> np.ndarray:
        """∇²φ_i = Σ_j c^∇²_ij (φ_j − φ_i) with the fallback rows."""
        return self.apply(self.laplacian, phi)

    def fits(self, pairs: Pairs) -> bool:
        """Whether this is still the fit of ``pairs``: the same pair list, whose
        geometry is the one fitted (dropped and restored at the same positions, as
        mps_petsc.timestep does around the solve, gives the same numbers)."""
        if self._pairs() is not pairs or pairs.dx is None or self._fitted[0]() is not pairs.i:
            return False
        if self._fitted[1]() is pairs.dx and self._fitted[2]() is pairs.r:
            return True  # the very arrays fitted
        dx, r = self._geometry(pairs)
        if len(r) != self.indptr[-1] or kern.geometry_print(dx, r) != self.geometry:
            return False
        self._fitted = (self._fitted[0], weakref.ref(dx), weakref.ref(r))  # checked once per restore
        return True


def _contiguous(phi) -> np.ndarray:
    """``phi`` itself if it is a C-contiguous float64 array (np.ascontiguousarray with a
    dtype returns a new view of an array that has a base, and the fit's check that it
    still sees the arrays it fitted is by identity), else a float64 copy."""
    if isinstance(phi, np.ndarray) and phi.dtype == np.float64 and phi.flags.c_contiguous:
        return phi
    return np.ascontiguousarray(phi, dtype=np.float64)


def _select(select) -> np.ndarray:
    return np.zeros(0, np.bool_) if select is None else np.ascontiguousarray(select, dtype=np.bool_)


# --------------------------------------------------------------------------------------
# Registry entries (operators.GRADIENTS / LAPLACIANS call these): the fit over the
# pairs the caller gives, cached on that pair list.
# --------------------------------------------------------------------------------------
def _check_reach(ref, radius: float) -> None:
    if ref.re < radius * (1.0 - 1e-12):
        raise CaseError("case", "particles.radius_ratio",
                        f"the lsmps operators fit over r < {radius / ref.l0:.3g} l0 but the pair list "
                        f"reaches r_e = {ref.re / ref.l0:.3g} l0; set radius_ratio >= {radius / ref.l0:.3g}")


def mps_laplacian_scale(ref) -> float:
    """2d/(λ n0), d = 2: the original MPS Laplacian row is this times w_ij (eqs. 2.22–2.23)."""
    return 2.0 * 2 / (ref.lam * ref.n0)


def mps_laplacian_row(pairs: Pairs, ref) -> np.ndarray:
    """The original MPS Laplacian row 2d/(λ n0) w_ij (eqs. 2.22–2.23), d = 2: the fit's
    fallback. Written here, not taken from mps_petsc.operators, which imports this module."""
    return mps_laplacian_scale(ref) * pairs.w


def fit_for(pairs: Pairs, ref, radius: float | None = None) -> LeastSquares:
    """The fit of ``pairs`` (radius default 3.1 l0), with the original MPS Laplacian row
    2d/(λ n0) w_ij (eqs. 2.22–2.23, constants of ``ref``) as the Laplacian's fallback.
    Built once per pair list and reused while its geometry is the one fitted
    (:meth:`LeastSquares.fits`: through a drop and restore of the geometry too).
    Raises CaseError if the pair list (r_e of ``ref``) does not reach the radius."""
    radius = RADIUS_RATIO * ref.l0 if radius is None else radius
    _check_reach(ref, radius)
    cached = getattr(pairs, "_lsmps_fit", None)
    if cached is not None and cached[0] == (ref, radius) and cached[1].fits(pairs):
        return cached[1]
    fit = LeastSquares(pairs, ref.l0, radius, fallback_laplacian=mps_laplacian_scale(ref))
    pairs._lsmps_fit = ((ref, radius), fit)
    return fit


def first_order_rows(pairs: Pairs, l0: float, radius: float | None = None) -> np.ndarray:
    """(m, 2) rows of the first-order fit's gradient, the same weights and scaled offsets
    as the 5-term fit but the basis (s_x, s_y) alone (the 2 × 2 block of M_i):
    c_ij = (1/r_s) w_ij M1_i⁻¹ s_ij, M1_i = Σ_j w_ij s_ij s_ijᵀ (0 where M1_i is singular).
    Exact for linear fields, O(r_s ∂²φ) otherwise (the fallback the kernel uses where
    the 5-term fit is ill-conditioned). Used by ``scheme.surface_gradient: first_order``
    (mps_petsc.timestep: the pressure gradient in the band of a free surface)."""
    radius = RADIUS_RATIO * l0 if radius is None else float(radius)
    # M1_i from the fit's own moment pass (lsmps_kernels.pair_moments), so that these rows
    # are the compiled first-order gradient's bit for bit by construction
    dx, r = _contiguous(pairs.dx), _contiguous(pairs.r)
    first = kern.first_order_inverse(kern.pair_moments(row_offsets(pairs), dx, r, radius, l0)[0])
    # the reciprocals as the compiled fit forms them (lsmps_kernels._weight_basis): the same numbers
    w = np.where(r < radius, (1.0 - r * (1.0 / radius)) ** 2, 0.0)
    sx, sy = dx[:, 0] * (1.0 / l0), dx[:, 1] * (1.0 / l0)
    a, b, c = first[pairs.i, 0], first[pairs.i, 1], first[pairs.i, 2]
    return np.stack([w * (a * sx + b * sy), w * (b * sx + c * sy)], axis=1) / l0


def positive_rows(pairs: Pairs, lap: np.ndarray, ref, eta: float, kappa: float = 0.0, return_replaced: bool = False):
    """The PPE Laplacian rows ``lap`` with every row whose sum is small replaced by the
    original MPS row (the fit's own fallback, 2d/(λ n0) w_ij, eqs. 2.22–2.23):

        Σ_j c_ij < η Σ_j c^MPS_ij   ⇒   c_ij ← c^MPS_ij = 2d/(λ n0) w_ij,

    ``scheme.row_sum_min`` η (the lsmps preset: 0.25). Why: in the PPE's form
    Σ_j c_ij (P_j − P_i) = s_i the row sum Σ_j c_ij is the diagonal. Where every
    neighbour is a P = 0 row (a particle inside a splash, all of whose neighbours are
    free surface) P_i = −s_i / Σ_j c_ij: with Σ c_ij ≤ 0 compression gives tension, and
    as Σ c_ij → 0 any source an unbounded pressure. The 5-term fit guarantees no sign:
    its row sum is the Laplacian of nothing (the fit has no constant term), and at a
    sparse one-sided neighbourhood it can be negative while the fit passes the
    condition test (measured, dam break l0 = 12 mm: a row of 13 neighbours, rcond₁
    9.9e-3, with Σ c = −0.57 Σ c^MPS and P = 6.1e4 Pa, among neighbours at P = 0, a
    step before a velocity blow-up; docs/lsmps.md). On a regular lattice the ratio is
    0.725 at r_ls = 3.1 l0 (interior, beside walls with the dummies' rows, below a free
    surface; measured: the still tank's minimum is 0.725), so η = 0.25, a third of it,
    changes no row of a lattice; the MPS row has a positive diagonal by construction
    (positive w), the same fallback the fit takes where M_i is ill-conditioned. Only the
    diagonal's sign and size are bounded here (no source is cited for η: it is this
    module's choice, from the measured ratios above).

    ``kappa`` κ (``scheme.row_gain_max``, 0: off) bounds the row's gain too:

        Σ_j |c_ij| > κ Σ_j c_ij   ⇒   c_ij ← c^MPS_ij.

    Why: P_i = (Σ_j c_ij P_j − s_i) / Σ_j c_ij, so |P_i| ≤ G_i max_j |P_j| + |s_i| / Σ_j c_ij
    with G_i = Σ_j |c_ij| / Σ_j c_ij; G_i = 1 where every c_ij ≥ 0 (the discrete maximum
    principle), and negative coefficients let a row raise its pressure above every
    neighbour's. Measured: every fluid row of the dam break's lattice that is not on the
    surface has G = 1 (3 mm, t = 0); in the developed flow at the far wall's impact
    (3 mm, t = 0.359 s) the 99.9th percentile is 1.52 and the largest 2.86, the row of
    the particle that blew up a step later (P = 861 kPa among neighbours ≤ 191 kPa; its
    two nearest neighbours, 0.6 l0 away, had c = −3.6e4 and −1.1e4 against a row sum of
    5.1e4). Like η, κ is this module's choice, from those measured gains.

    Returns the rows, and with ``return_replaced`` also which owned particles' rows were
    replaced (n_own,) (diagnostics.ppe_rows)."""
    out, replaced = kern.positive_rows(row_offsets(pairs), np.ascontiguousarray(lap, dtype=np.float64),
                                       np.ascontiguousarray(pairs.w, dtype=np.float64), mps_laplacian_scale(ref),
                                       float(eta), float(kappa))
    return (out, replaced) if return_replaced else out


def gradient(pairs: Pairs, phi, phi_min, ref, select=None) -> np.ndarray:
    """LSMPS gradient (∂x, ∂y) = Σ_j (c^x_ij, c^y_ij)(φ_j − φ_i) (Tamai & Koshizuka 2014;
    module docstring). ``phi_min`` is not used. ``select`` keeps the selected pairs'
    terms while M_i comes from all pairs (the shares of a partition add up)."""
    return fit_for(pairs, ref).gradient(np.asarray(phi, dtype=np.float64), select)


def laplacian(pairs: Pairs, ref) -> np.ndarray:
    """LSMPS Laplacian row c_ij = c^xx_ij + c^yy_ij = (2/r_s²) w_ij (e₃ + e₅)ᵀ M_i⁻¹ p(s_ij)
    (Tamai & Koshizuka 2014), the original MPS row where the fit falls back.

    Not symmetric. mps_petsc.ppe assembles −L with the Dirichlet columns eliminated
    and solves it by CG, which assumes a symmetric matrix: the PPE with these rows
    needs a non-symmetric solver (GMRES or BiCGStab with BoomerAMG) before
    ``scheme.laplacian: lsmps`` is used for the pressure. The viscous term
    (apply_laplacian) takes the rows as they are."""
    return fit_for(pairs, ref).laplacian


laplacian.symmetric = False  # for the PPE: these rows do not make a symmetric matrix
# The pair list's reach (r_e / l0) these entries need; callers that try every registry
# entry at a shorter r_e (tests/test_operators.py, run_scripts/operator_checks.py) skip them.
gradient.min_radius_ratio = laplacian.min_radius_ratio = RADIUS_RATIO
gradient.reads_minimum = False  # phi_min unused: the step does not form φ̂ for it (timestep._pressure_minimum)


def divergence(pairs: Pairs, u: np.ndarray, ref) -> np.ndarray:
    """∇·u_i by the LSMPS gradient of each component (same signature as
    operators.divergence)."""
    return fit_for(pairs, ref).divergence(np.asarray(u, dtype=np.float64))
