"""MPS operators (thesis §2.2) as array operations over a pair list.

Notation: r_ij⃗ = r_j − r_i (``pairs.dx``), r_ij = |r_ij⃗|, φ_ij = φ_j − φ_i, d = 2.
Every operator returns one value per owned particle i, summed over the pairs (i, j)
it is given; which j take part (all kinds for the pnd, particles that carry a
pressure for the gradient and the Laplacian) is decided by the caller's subset.

The registries GRADIENTS, LAPLACIANS and VISCOSITIES map the case-file names of
``scheme.gradient``, ``scheme.laplacian`` and ``scheme.viscosity`` to functions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels, lsmps
from .neighbours import Pairs

DIM = 2


def weight(r: np.ndarray, re: float) -> np.ndarray:
    """Weight function (thesis eq. 2.18): w(r) = r_e/r − 1 for r < r_e, else 0."""
    with np.errstate(divide="ignore"):
        return np.where(r < re, re / r - 1.0, 0.0)


@dataclass(frozen=True)
class Reference:
    """Constants of the initial lattice: n0 (pnd of an interior particle) and λ (eq. 2.23).

    ``count0`` is the number of neighbours of an interior lattice particle.
    ``ns0`` is the mean initial pnd of the top row of a fluid lattice (the free-surface
    reference of the proposed model, thesis eq. 3.6b); ``hl_sum`` is Σ 3 r_e / r_ij
    over the lattice, used to renormalise the high-order Laplacian.
    """

    l0: float
    re: float
    n0: float
    lam: float
    ns0: float
    hl_sum: float
    count0: int  # neighbours of an interior lattice particle within r_e

    @classmethod
    def from_lattice(cls, l0: float, ratio: float, lattice: str = "square") -> "Reference":
        """The constants of an interior particle of the ``lattice`` (square, or
        triangular: rows √3/2·l0 apart, odd rows shifted by ½ l0)."""
        re = ratio * l0
        m = int(np.ceil(ratio)) + 2
        ix, iy = np.meshgrid(np.arange(-m, m + 1), np.arange(-m, m + 1), indexing="ij")
        ix, iy = ix.ravel(), iy.ravel()
        if lattice == "triangular":
            r = l0 * np.hypot(ix + 0.5 * np.mod(iy, 2), iy * np.sqrt(3.0) / 2.0)
        else:
            r = l0 * np.hypot(ix, iy)
        inside = (r > 0) & (r < re)
        w = weight(r[inside], re)
        n0 = float(w.sum())
        lam = float((r[inside] ** 2 * w).sum() / w.sum())
        # Top row of a fluid lattice: neighbours at iy <= 0 only.
        ns0 = float(weight(r[inside & (iy <= 0)], re).sum())
        hl_sum = float((3.0 * re / r[inside]).sum())
        return cls(l0, re, n0, lam, ns0, hl_sum, int(inside.sum()))


# --------------------------------------------------------------------------------------
# Particle number density and its rate
# --------------------------------------------------------------------------------------
def pnd(pairs: Pairs) -> np.ndarray:
    """Particle number density (eq. 2.19): n_i = Σ_{j≠i} w(r_ij)."""
    return pairs.sum_i(pairs.w)


def pnd_at(pairs: Pairs, radius: float) -> np.ndarray:
    """n_i = Σ_j w(r_ij) (eq. 2.19) with the weight of eq. 2.18 at ``radius`` ≤ the pair
    list's r_e: ``pairs.sum_i(weight(pairs.r, radius))`` in one compiled pass, the same
    numbers (the free-surface test's own pnd, scheme.free_surface.radius)."""
    return kernels.pnd_rows(pairs.i, np.ascontiguousarray(pairs.r, dtype=np.float64), float(radius), pairs.n_own)


def pnd_rate(pairs: Pairs, u: np.ndarray, re: float) -> np.ndarray:
    """Dn/Dt (eqs. 2.27–2.29 with the cube the print dropped):
    Σ_j w′(r_ij) (r_ij⃗·u_ij)/r_ij = −Σ_j (r_e/r_ij³)(r_ij⃗·u_ij)."""
    return -re * kernels.pair_rate(pairs.i, pairs.j, pairs.dx, pairs.r, np.ascontiguousarray(u), pairs.n_own)


def divergence(pairs: Pairs, u: np.ndarray, ref: Reference) -> np.ndarray:
    """∇·u_i = (d/n0) Σ_j (u_ij · r_ij⃗)/r_ij² w_ij (used by eq. 2.33)."""
    return DIM / ref.n0 * kernels.pair_divergence(pairs.i, pairs.j, pairs.dx, pairs.r, pairs.w,
                                                  np.ascontiguousarray(u), pairs.n_own)


# --------------------------------------------------------------------------------------
# Gradients: each returns (n_own, 2). ``phi_min`` is φ̂ (min over i and its neighbours)
# for every particle in ``phi``'s index space; only CMPS reads it at j.
#
# ``select`` (optional, one 0/1 per pair) keeps only the selected pairs' terms of the
# sum while everything that belongs to particle i as a whole (φ̂_i, GC's C_i and Σ_k
# w_ik) still comes from all its pairs: the share of the gradient due to some
# neighbours (a body's particles, for the drag). By linearity the shares of a
# partition of the pairs add up to the full gradient.
# --------------------------------------------------------------------------------------
def _pair_sum(pairs: Pairs, a: np.ndarray, b: np.ndarray, select=None) -> np.ndarray:
    """Σ_j (a_j − b_i)/r_ij² r_ij⃗ w_ij (one compiled pass, kernels.sum_gradient)."""
    select = np.zeros(0, np.bool_) if select is None else np.ascontiguousarray(select, dtype=np.bool_)
    a = np.ascontiguousarray(a, dtype=np.float64)
    b = np.ascontiguousarray(b, dtype=np.float64)
    return kernels.sum_gradient(pairs.i, pairs.j, a, b, select, pairs.w, pairs.r, pairs.dx, pairs.n_own)


def _pair_gradient(pairs: Pairs, a: np.ndarray, b: np.ndarray, ref: Reference, select=None) -> np.ndarray:
    """(d/n0) Σ_j (a_j − b_i)/r_ij² r_ij⃗ w_ij: every gradient below is this sum for
    its own per-particle a and b."""
    return DIM / ref.n0 * _pair_sum(pairs, a, b, select)


def gradient_original(pairs: Pairs, phi, phi_min, ref: Reference, select=None) -> np.ndarray:
    """Original MPS gradient (eq. 2.21): (d/n0) Σ_j (φ_j − φ̂_i)/r_ij² r_ij⃗ w_ij."""
    return _pair_gradient(pairs, phi, phi_min, ref, select)


def gradient_cmps_printed(pairs: Pairs, phi, phi_min, ref: Reference, select=None) -> np.ndarray:
    """CMPS gradient as printed (thesis eq. 2.26; Khayyer & Gotoh 2008):
    (d/n0) Σ_j ((φ_i+φ_j) − (φ̂_i+φ̂_j))/r_ij² r_ij⃗ w_ij, φ̂ the minimum over each
    particle's own neighbourhood. The pair term is symmetric in i and j while r_ij⃗ is
    antisymmetric, so pair forces cancel (momentum kept). It is not a gradient of φ:
    φ̂ varies over the stencil as φ does, so the sum gives ∇(φ − φ̂), which is 0 for a
    linear field on a lattice (tests/test_operators.py). As a_j − b_i: a = φ − φ̂,
    b = φ̂ − φ."""
    excess = phi - phi_min
    return _pair_gradient(pairs, excess, -excess, ref, select)


def gradient_cmps(pairs: Pairs, phi, phi_min, ref: Reference, select=None) -> np.ndarray:
    """Consistent CMPS: (d/n0) Σ_j ((φ_i − φ̌) + (φ_j − φ̌))/r_ij² r_ij⃗ w_ij, with one φ̌
    for all pairs: the minimum of φ over every particle that carries a pressure
    (the minimum of ``phi_min``; the step passes the minimum over all ranks).

    Khayyer & Gotoh (2008) make the original gradient (2.21) conserve momentum by
    giving the pair (i, j) the symmetric coefficient (φ_i − φ̂_i) + (φ_j − φ̂_j) in
    place of φ_j − φ̂_i (eq. 2.26). A symmetric coefficient c_ij times the antisymmetric
    r_ij⃗ is the only way a pair sum conserves momentum, and on a lattice, where
    Σ_j r_ij⃗ w_ij/r_ij² = 0, Σ_j c_ij r_ij⃗ w_ij/r_ij² takes the gradient of whatever
    c_ij holds at the pair's midpoint: (φ_i + φ_j) − (φ̂_i + φ̂_j) ≈ 2(φ − φ̂) there, so
    (2.26) gives ∇(φ − φ̂), and a φ̂ that varies over the stencil as φ does (any local
    minimum does, for a linear field) takes its own gradient away. The reference that
    keeps ∇φ must therefore not vary over the stencil: one constant. Taking the smallest
    pressure keeps what the minimum does in (2.26): every coefficient c_ij ≥ 0 (pair
    forces repulsive), and the gradient is unchanged by a constant added to φ (the
    Tanaka–Masunaga sum (2.34), which this is with φ measured from φ̌, is not).

    Exact for a linear field in the interior of a lattice; pair terms equal and
    opposite. Off the lattice no antisymmetric pair sum with kernel weights is exact:
    for φ = a + b·r the sum is 2(φ_i − φ̌)(d/n0)Σ_j r_ij⃗ w_ij/r_ij² plus the moment
    error of (d/n0)Σ_j (b·r_ij⃗) r_ij⃗ w_ij/r_ij², and the first term vanishes only where
    Σ_j r_ij⃗ w_ij/r_ij² does (it is the force that drives particles back towards a
    regular arrangement). GC (2.37–2.39) is exact there and does not conserve momentum."""
    phi = np.asarray(phi, dtype=np.float64)
    floor = float(np.min(phi_min)) if len(phi_min) else 0.0
    shifted = phi - floor
    return _pair_gradient(pairs, shifted, -shifted, ref, select)


def gradient_tanaka_masunaga(pairs: Pairs, phi, phi_min, ref: Reference, select=None) -> np.ndarray:
    """Tanaka & Masunaga 2010 gradient (eq. 2.34): (d/n0) Σ_j (φ_i+φ_j)/r_ij² r_ij⃗ w_ij
    (a = φ, b = −φ)."""
    return _pair_gradient(pairs, phi, -phi, ref, select)


def gc_matrix(pairs: Pairs, cond_max: float = 1e3):
    """Corrective matrix of Khayyer & Gotoh 2011 (eqs. 2.38–2.39):
    C_i = (Σ_j w_ij r_ij⃗⊗r_ij⃗ / (r_ij² Σ_k w_ik))^{-1}.

    Returns (C, ok): where the moment matrix is near-singular (sparse neighbourhoods at
    the surface, condition number above ``cond_max``) ``ok`` is false and C is the
    identity scaled by d (which makes the GC gradient the uncorrected one on a lattice).
    """
    sw = pairs.sum_i(pairs.w)
    e = pairs.dx / pairs.r[:, None]
    m = np.zeros((pairs.n_own, 2, 2))
    for a in range(2):
        for b in range(a, 2):
            m[:, a, b] = pairs.sum_i(pairs.w * e[:, a] * e[:, b])
    m[:, 1, 0] = m[:, 0, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        m /= sw[:, None, None]
    det = m[:, 0, 0] * m[:, 1, 1] - m[:, 0, 1] ** 2
    tr = m[:, 0, 0] + m[:, 1, 1]
    disc = np.sqrt(np.maximum(tr**2 / 4 - det, 0.0))
    lmin, lmax = tr / 2 - disc, tr / 2 + disc
    ok = (sw > 0) & (lmin > 0) & (lmax < cond_max * np.maximum(lmin, 1e-300))
    c = np.zeros_like(m)
    c[:, 0, 0], c[:, 1, 1] = DIM, DIM
    safe = np.where(ok, det, 1.0)
    c[ok, 0, 0] = (m[:, 1, 1] / safe)[ok]
    c[ok, 1, 1] = (m[:, 0, 0] / safe)[ok]
    c[ok, 0, 1] = c[ok, 1, 0] = (-m[:, 0, 1] / safe)[ok]
    return c, ok, sw


def gradient_gc(pairs: Pairs, phi, phi_min, ref: Reference, select=None) -> np.ndarray:
    """Gradient with the corrective matrix (Khayyer & Gotoh 2011, eqs. 2.37–2.39, in the
    consistent form): ∇φ_i = C_i Σ_j φ_ij r_ij⃗ w_ij / (r_ij² Σ_k w_ik). Exact for linear
    fields wherever C_i exists; falls back to C_i = d·I (the plain gradient with the
    local Σw in place of n0) where the moment matrix is near-singular."""
    c, ok, sw = gc_matrix(pairs)
    raw = _pair_sum(pairs, phi, phi, select)  # Σ_j φ_ij r_ij⃗ w_ij / r_ij²
    with np.errstate(divide="ignore", invalid="ignore"):
        raw = np.where(sw[:, None] > 0, raw / sw[:, None], 0.0)
    return np.einsum("nab,nb->na", c, raw)


def gradient_gc_printed(pairs: Pairs, phi, phi_min, ref: Reference, select=None) -> np.ndarray:
    """GC as printed in the thesis (eq. 2.37): (d/n0) Σ_j (φ_i+φ_j)/r_ij² C_i r_ij⃗ w_ij.
    Kept for comparison; it is not exact for linear fields (off by d on a lattice)."""
    c, _, _ = gc_matrix(pairs)
    g = _pair_gradient(pairs, phi, -phi, ref, select)
    return np.einsum("nab,nb->na", c, g)


GRADIENTS = {
    "original": gradient_original,
    "cmps": gradient_cmps,
    "cmps_printed": gradient_cmps_printed,
    "tanaka_masunaga": gradient_tanaka_masunaga,
    "gc": gradient_gc,
    "gc_printed": gradient_gc_printed,
    "lsmps": lsmps.gradient,  # least squares, Tamai & Koshizuka 2014 (mps_petsc.lsmps); needs r_e ≥ 3.1 l0
}


# --------------------------------------------------------------------------------------
# Laplacians, as pair coefficients a_ij: ∇²φ_i = Σ_j a_ij (φ_j − φ_i). The PPE matrix
# is built from the same coefficients, so the operator and the matrix cannot disagree.
# --------------------------------------------------------------------------------------
def laplacian_original(pairs: Pairs, ref: Reference) -> np.ndarray:
    """Original Laplacian (eqs. 2.22–2.23): a_ij = 2d/(λ n0) w_ij."""
    return 2.0 * DIM / (ref.lam * ref.n0) * pairs.w


def laplacian_high_order(pairs: Pairs, ref: Reference) -> np.ndarray:
    """High-order Laplacian, Khayyer & Gotoh 2010, 2D, as published:
    a_ij = 3 r_e / (n0 r_ij³) (the thesis's eq. 2.31 lost the φ_ij and the r_e).
    Not consistent: gives 8.50 instead of 4 for x²+y² on the r_e = 2.1 l0 lattice."""
    return 3.0 * ref.re / (ref.n0 * pairs.r**3)


def laplacian_high_order_renormalised(pairs: Pairs, ref: Reference) -> np.ndarray:
    """The high-order Laplacian scaled so that x²+y² gives exactly 4 on the initial
    lattice: a_ij = (2d n0 / Σ_lattice 3r_e/r) · 3 r_e / (n0 r_ij³)."""
    return 2.0 * DIM * ref.n0 / ref.hl_sum * laplacian_high_order(pairs, ref)


LAPLACIANS = {
    "original": laplacian_original,
    "high_order": laplacian_high_order,
    "high_order_renormalised": laplacian_high_order_renormalised,
    "lsmps": lsmps.laplacian,  # not symmetric: not for the PPE's CG yet (mps_petsc.lsmps)
}

# Viscous term ν∇²u with the same Laplacians (HV = HL applied to each component).
# "implicit": the original Laplacian taken at the new velocity (backward Euler, solved
# by mps_petsc.viscous with its own KSP, prefix visc_).
VISCOSITIES = dict(LAPLACIANS)
VISCOSITIES["implicit"] = laplacian_original
IMPLICIT_VISCOSITIES = ("implicit",)


def apply_laplacian(pairs: Pairs, coef: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Σ_j a_ij (φ_j − φ_i) for a scalar (n,) or vector (n, 2) field."""
    if phi.ndim == 1:
        return pairs.sum_i(coef * (phi[pairs.j] - phi[pairs.i]))
    return kernels.laplacian_vector(pairs.i, pairs.j, coef, np.ascontiguousarray(phi), pairs.n_own)
