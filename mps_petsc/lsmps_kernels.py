"""Compiled passes of the least-squares operators (numba).

The kernels of :mod:`mps_petsc.lsmps`, kept beside :mod:`mps_petsc.kernels` (the
project's other numba module) so that the least-squares scheme is one brick of its
own. All work on a pair list grouped by i (CSR offsets ``indptr``).

The fit is kept per particle, not per pair: :func:`lsmps_moments` accumulates each
5 × 5 moment matrix M_i, inverts it by Cholesky, measures its reciprocal condition
number (1-norm) and keeps M_i⁻¹ (n × 25 numbers) and the inverse of its 2 × 2 block
by the determinant (the first-order rows, 3 numbers). The coefficient of a pair,
c_ij = σ_k w_ij (M_i⁻¹ p(s_ij))_k (formulas in :mod:`mps_petsc.lsmps`), is then
recomputed where a row is wanted (:func:`lsmps_rows`, :func:`lsmps_laplacian`); the
operators applied to a field (:func:`lsmps_apply`) form no coefficient at all but the
fit's own moment vector b_i = Σ_j w_ij p(s_ij)(φ_j − φ_i) and M_i⁻¹ b_i, the same linear
map summed in another order: equal to the rows' results to round-off, not bit for
bit. Why: the stored rows were an (m, 5) array, 40 bytes a pair (about 1.1 kB a
particle at 27 pairs), written once and read by each operator; the per-particle
inverse is 200 bytes a particle and lets the fit outlive the pair list's geometry
while the PPE is solved (mps_petsc.timestep drops dx, r, w then). Measured, dam
break at 1e5 particles, 1 rank: the fit 0.20 s a call, three calls a step, against
0.07 s for the moments alone (then); the moment-vector form made the three calls
53–68 → 10–13 ms each (`python run_scripts/bench_lsmps_kernels.py`).

Each pass forms 1/r_ls and 1/r_s once and multiplies by them (:func:`_weight_basis`), and
the fit's 5 × 5 inverse is written out on scalars (:func:`_cholesky_inverse5`): three
divisions a pair, and a factorisation run through scratch arrays that every store might
alias, were a quarter of the fit and two fifths of the Laplacian rows. Measured (the
lattice of run_scripts/bench_lsmps_kernels.py, ``--against 19ec527``: the old and new
kernels alternated in one process, best of 20, the other core busy): fit 45.2 → 33.4 ms,
two fields' gradients 14.6 → 11.5, Laplacian rows 15.3 → 8.8. The numbers change at round-off
(the reciprocal is rounded once more than the quotient).

The wall rows of :mod:`mps_petsc.lsmps_walls` (the fluid side of each wall particle,
the extrapolated rows with the normal-velocity term) and the PPE rows' sum bound
(:func:`mps_petsc.lsmps.positive_rows`) are single passes here too: their numpy
forms made a dozen temporaries of the pair list's length, (m, 2) gathers among them
(0.75 s a step at 1e5 particles, measured).

Every sum runs over the pairs of a row in order, as the numpy forms' compiled
reductions (mps_petsc.kernels.sum_rows) did, and pairs whose term is a zero are
skipped, which leaves a sum started at +0 unchanged: the wall rows, the row bound and
the first-order gradient are those of the numpy forms bit for bit (checked in
tests/test_lsmps.py).

``cache=True`` as in :mod:`mps_petsc.kernels`.
"""
from __future__ import annotations

import numpy as np
from numba import njit

FULL, FIRST_ORDER, NO_FIT = 0, 1, 2  # status of a particle's fit


@njit(cache=True, inline="always")
def _cholesky_inverse(m, n, inv, low, li):
    """Inverse of the symmetric n × n matrix m[:n, :n] by Cholesky (into inv[:n, :n]),
    ``low`` and ``li`` 5 × 5 scratch (the caller's: two allocations per particle were a
    third of the fit's pass, 62 → 39 ms at 1e5 particles, measured).
    Returns False where a pivot is not positive (singular to working precision).

    Each pivot's reciprocal 1/L_cc is formed once, as L⁻¹'s diagonal, and multiplies
    where the textbook form divides (5 divisions instead of 25 at n = 5). The general
    form: the fit takes it for the 2 × 2 fallback, and it is the reference that the
    written-out 5 × 5 form (:func:`_cholesky_inverse5`) is tested against."""
    for c in range(n):
        d = m[c, c]
        for k in range(c):
            d -= low[c, k] * low[c, k]
        if not d > 0.0:
            return False
        low[c, c] = np.sqrt(d)
        li[c, c] = 1.0 / low[c, c]
        for r in range(c + 1, n):
            v = m[r, c]
            for k in range(c):
                v -= low[r, k] * low[c, k]
            low[r, c] = v * li[c, c]
    # L⁻¹ (lower triangular), then M⁻¹ = L⁻ᵀ L⁻¹
    for c in range(n):
        for r in range(c + 1, n):
            v = 0.0
            for k in range(c, r):
                v -= low[r, k] * li[k, c]
            li[r, c] = v * li[r, r]
    for a in range(n):
        for b in range(a, n):
            v = 0.0
            for k in range(b, n):
                v += li[k, a] * li[k, b]
            inv[a, b] = v
            inv[b, a] = v
    return True


@njit(cache=True, inline="always")
def _cholesky_inverse5(m00, m01, m02, m03, m04, m11, m12, m13, m14, m22, m23, m24, m33, m34, m44, inv):
    """:func:`_cholesky_inverse` for n = 5 written out on scalars (the 15 distinct entries
    m_uv, u ≤ v, of the symmetric matrix; M⁻¹ into inv[:5, :5]): the same operations in
    the same order, so the same numbers bit for bit (tests/test_lsmps.py). Why: with
    the factor in 5 × 5 scratch arrays every store may alias every load, and the
    factorisation ran through memory; on scalars it stays in registers (the fit's pass
    at 1e5 particles, measured in the module docstring). One line per entry of L, L⁻¹
    and M⁻¹; the sums start from +0 as the loop's do, which keeps the bits the same."""
    p = m00
    if not p > 0.0:
        return False
    l00 = np.sqrt(p)
    d0 = 1.0 / l00
    l10 = m01 * d0
    l20 = m02 * d0
    l30 = m03 * d0
    l40 = m04 * d0
    p = m11 - l10 * l10
    if not p > 0.0:
        return False
    l11 = np.sqrt(p)
    d1 = 1.0 / l11
    l21 = (m12 - l20 * l10) * d1
    l31 = (m13 - l30 * l10) * d1
    l41 = (m14 - l40 * l10) * d1
    p = (m22 - l20 * l20) - l21 * l21
    if not p > 0.0:
        return False
    l22 = np.sqrt(p)
    d2 = 1.0 / l22
    l32 = ((m23 - l30 * l20) - l31 * l21) * d2
    l42 = ((m24 - l40 * l20) - l41 * l21) * d2
    p = ((m33 - l30 * l30) - l31 * l31) - l32 * l32
    if not p > 0.0:
        return False
    l33 = np.sqrt(p)
    d3 = 1.0 / l33
    l43 = (((m34 - l40 * l30) - l41 * l31) - l42 * l32) * d3
    p = (((m44 - l40 * l40) - l41 * l41) - l42 * l42) - l43 * l43
    if not p > 0.0:
        return False
    l44 = np.sqrt(p)
    d4 = 1.0 / l44
    k10 = (0.0 - l10 * d0) * d1
    k20 = ((0.0 - l20 * d0) - l21 * k10) * d2
    k30 = (((0.0 - l30 * d0) - l31 * k10) - l32 * k20) * d3
    k40 = ((((0.0 - l40 * d0) - l41 * k10) - l42 * k20) - l43 * k30) * d4
    k21 = (0.0 - l21 * d1) * d2
    k31 = ((0.0 - l31 * d1) - l32 * k21) * d3
    k41 = (((0.0 - l41 * d1) - l42 * k21) - l43 * k31) * d4
    k32 = (0.0 - l32 * d2) * d3
    k42 = ((0.0 - l42 * d2) - l43 * k32) * d4
    k43 = (0.0 - l43 * d3) * d4
    inv[0, 0] = (((((0.0 + d0 * d0) + k10 * k10) + k20 * k20) + k30 * k30) + k40 * k40)
    inv[0, 1] = inv[1, 0] = ((((0.0 + k10 * d1) + k20 * k21) + k30 * k31) + k40 * k41)
    inv[0, 2] = inv[2, 0] = (((0.0 + k20 * d2) + k30 * k32) + k40 * k42)
    inv[0, 3] = inv[3, 0] = ((0.0 + k30 * d3) + k40 * k43)
    inv[0, 4] = inv[4, 0] = (0.0 + k40 * d4)
    inv[1, 1] = ((((0.0 + d1 * d1) + k21 * k21) + k31 * k31) + k41 * k41)
    inv[1, 2] = inv[2, 1] = (((0.0 + k21 * d2) + k31 * k32) + k41 * k42)
    inv[1, 3] = inv[3, 1] = ((0.0 + k31 * d3) + k41 * k43)
    inv[1, 4] = inv[4, 1] = (0.0 + k41 * d4)
    inv[2, 2] = (((0.0 + d2 * d2) + k32 * k32) + k42 * k42)
    inv[2, 3] = inv[3, 2] = ((0.0 + k32 * d3) + k42 * k43)
    inv[2, 4] = inv[4, 2] = (0.0 + k42 * d4)
    inv[3, 3] = ((0.0 + d3 * d3) + k43 * k43)
    inv[3, 4] = inv[4, 3] = (0.0 + k43 * d4)
    inv[4, 4] = (0.0 + d4 * d4)
    return True


@njit(cache=True, inline="always")
def _norm1(m, n):
    """1-norm (largest column sum of |m|) of the n × n block m[:n, :n]."""
    best = 0.0
    for c in range(n):
        s = 0.0
        for r in range(n):
            s += abs(m[r, c])
        best = max(best, s)
    return best


@njit(cache=True, inline="always")
def _weight_basis(dx0, dx1, r, inv_radius, inv_rs):
    """w = (1 − r/radius)² and p = (s_x, s_y, s_x², s_x s_y, s_y²) of one pair, s = dx/rs,
    as scalars (kept in registers: a length-5 scratch array written and read back per
    pair cost a third of every pass, measured), from the reciprocals 1/radius and 1/rs
    that the caller forms once: three divisions a pair were a fifth of the fit's pass
    (measured, module docstring)."""
    q = 1.0 - r * inv_radius
    sx, sy = dx0 * inv_rs, dx1 * inv_rs
    return q * q, sx, sy, sx * sx, sx * sy, sy * sy


@njit(cache=True, inline="always")
def _pair_coef(inv, order, scale, w, p0, p1, p2, p3, p4, u):
    """c_u = σ_u w (M⁻¹ p)_u of one pair (``inv`` the particle's M⁻¹, ``order`` 5 or 2;
    0 for u ≥ order): the sum v = Σ_k inv[u, k] p_k from +0 in k order, then (σ_u w) v,
    the operations of the stored rows in their order (unrolled for the two orders)."""
    if u >= order:
        return 0.0
    if order == 5:
        v = 0.0 + inv[u, 0] * p0
        v = v + inv[u, 1] * p1
        v = v + inv[u, 2] * p2
        v = v + inv[u, 3] * p3
        v = v + inv[u, 4] * p4
    else:
        v = 0.0 + inv[u, 0] * p0
        v = v + inv[u, 1] * p1
    return scale[u] * w * v


@njit(cache=True)
def _scale(rs):
    return np.array([1.0 / rs, 1.0 / rs, 2.0 / (rs * rs), 1.0 / (rs * rs), 2.0 / (rs * rs)])


@njit(cache=True)
def csr_offsets(i, n_own):
    """(indptr (n_own + 1,), grouped): the CSR offsets of a pair list by its rows i, one
    pass; ``grouped`` false if i ever decreases or leaves 0 ≤ i < n_own (indptr is then
    meaningless)."""
    indptr = np.zeros(n_own + 1, np.int64)
    for s in range(i.shape[0]):
        if (s > 0 and i[s] < i[s - 1]) or i[s] < 0 or i[s] >= n_own:
            return indptr, False
        indptr[i[s] + 1] += 1
    for a in range(n_own):
        indptr[a + 1] += indptr[a]
    return indptr, True


@njit(cache=True)
def fit_order(status):
    """5, 2 or 0 terms of each particle's fit (FULL, FIRST_ORDER, NO_FIT)."""
    out = np.empty(status.shape[0], np.int64)
    for a in range(status.shape[0]):
        out[a] = 5 if status[a] == FULL else (2 if status[a] == FIRST_ORDER else 0)
    return out


@njit(cache=True)
def pair_moments(indptr, dx, r, radius, rs):
    """The moments of every particle's fit, one pass over a pair list grouped by i:
    mom (n, 15), the distinct entries of M_i = Σ_j w_ij p(s_ij) p(s_ij)ᵀ (u ≤ v, row
    by row: 00 01 02 03 04 11 12 13 14 22 23 24 33 34 44) over the pairs with r <
    ``radius``, w = (1 − r/radius)², s = dx/rs; count (n,) those pairs; and the pairs'
    :func:`geometry_print`, in the same pass.

    Each sum runs from +0 in pair order. A pair beyond the radius enters with w = 0
    (its terms ±0, which leave a sum begun at +0 bit for bit as it is): no branch on the
    pair. Why a pass of its own, apart from the inverse: the fused loop of moments,
    Cholesky inverse and condition number took 34.1 ms where the two passes take 22.7
    (``python run_scripts/bench_lsmps_kernels.py --against 902843f --rounds 20``)."""
    n = indptr.shape[0] - 1
    mom = np.zeros((n, 15))
    count = np.zeros(n, np.int64)
    inv_radius, inv_rs = 1.0 / radius, 1.0 / rs
    rb, db = r.view(np.uint64), dx.reshape(dx.size).view(np.uint64)  # 1-D views: the 2-D one indexed 5x slower
    three, seven = np.uint64(3), np.uint64(7)
    h = np.uint64(0)
    for a in range(n):
        m00 = m01 = m02 = m03 = m04 = m11 = m12 = m13 = m14 = 0.0
        m22 = m23 = m24 = m33 = m34 = m44 = 0.0
        nb = 0
        for s in range(indptr[a], indptr[a + 1]):
            h += rb[s] + three * db[2 * s] + seven * db[2 * s + 1]
            inside = r[s] < radius
            nb += 1 if inside else 0
            w, p0, p1, p2, p3, p4 = _weight_basis(dx[s, 0], dx[s, 1], r[s], inv_radius, inv_rs)
            w = w if inside else 0.0
            a0, a1, a2, a3, a4 = w * p0, w * p1, w * p2, w * p3, w * p4
            m00 += a0 * p0; m01 += a0 * p1; m02 += a0 * p2; m03 += a0 * p3; m04 += a0 * p4
            m11 += a1 * p1; m12 += a1 * p2; m13 += a1 * p3; m14 += a1 * p4
            m22 += a2 * p2; m23 += a2 * p3; m24 += a2 * p4
            m33 += a3 * p3; m34 += a3 * p4
            m44 += a4 * p4
        o = mom[a]
        o[0], o[1], o[2], o[3], o[4] = m00, m01, m02, m03, m04
        o[5], o[6], o[7], o[8] = m11, m12, m13, m14
        o[9], o[10], o[11] = m22, m23, m24
        o[12], o[13], o[14] = m33, m34, m44
        count[a] = nb
    return mom, count, h


@njit(cache=True)
def first_order_inverse(mom):
    """(n, 3): the first-order rows' inverse of each 2 × 2 block of M_i by its
    determinant, (myy, −mxy, mxx)/det, 0 where det ≤ 1e-12 mxx myy (lsmps.first_order_rows)."""
    n = mom.shape[0]
    first = np.zeros((n, 3))
    for a in range(n):
        mxx, mxy, myy = mom[a, 0], mom[a, 1], mom[a, 5]
        det = mxx * myy - mxy * mxy
        if det > 1e-12 * max(mxx * myy, 1e-300):
            d = 1.0 / det
            first[a, 0], first[a, 1], first[a, 2] = myy * d, -mxy * d, mxx * d
    return first


@njit(cache=True)
def lsmps_moments(indptr, dx, r, radius, rs, rcond_min, min_count):
    """The fit of every particle of a pair list grouped by i, kept per particle.

    indptr (n + 1,): pairs of particle a are indptr[a]:indptr[a+1]; dx (m, 2) = x_j − x_i;
    r (m,) = |dx|. Only pairs with r < ``radius`` take part (weight (1 − r/radius)²;
    the moments by :func:`pair_moments`).
    Returns (inv (n, 5, 5), status (n,) int8, rcond (n,), count (n,), first (n, 3),
    print): inv M⁻¹ of the chosen fit (the 5 × 5 one for FULL, the 2 × 2 block's in
    inv[:2, :2] for FIRST_ORDER, 0 elsewhere and for NO_FIT); status FULL (5-term
    fit), FIRST_ORDER (2-term fit, second derivatives 0) or NO_FIT (every coefficient
    0); rcond the 1-norm reciprocal condition number of the 5 × 5 M (0 where it is
    singular); count the neighbours within ``radius``; first the first-order rows'
    inverse of the 2 × 2 block (:func:`first_order_inverse`), whatever the status;
    print the pairs' :func:`geometry_print` (all of them: indptr[-1] = m).
    """
    moments, count, t = pair_moments(indptr, dx, r, radius, rs)
    first = first_order_inverse(moments)
    n = indptr.shape[0] - 1
    invs = np.zeros((n, 5, 5))
    status = np.empty(n, np.int8)
    rcond = np.zeros(n)
    mom = np.zeros((5, 5))
    inv = np.zeros((5, 5))
    low, li = np.zeros((5, 5)), np.zeros((5, 5))  # the Cholesky factor's scratch
    for a in range(n):
        m00, m01, m02, m03, m04 = moments[a, 0], moments[a, 1], moments[a, 2], moments[a, 3], moments[a, 4]
        m11, m12, m13, m14 = moments[a, 5], moments[a, 6], moments[a, 7], moments[a, 8]
        m22, m23, m24 = moments[a, 9], moments[a, 10], moments[a, 11]
        m33, m34, m44 = moments[a, 12], moments[a, 13], moments[a, 14]
        upper = ((m00, m01, m02, m03, m04), (m01, m11, m12, m13, m14), (m02, m12, m22, m23, m24),
                 (m03, m13, m23, m33, m34), (m04, m14, m24, m34, m44))
        for u in range(5):
            for v in range(5):
                mom[u, v] = upper[u][v]
        nb = count[a]
        order = 0
        if nb >= min_count and _cholesky_inverse5(m00, m01, m02, m03, m04, m11, m12, m13, m14, m22, m23, m24,
                                                  m33, m34, m44, inv):
            rc = 1.0 / (_norm1(mom, 5) * _norm1(inv, 5))
            rcond[a] = rc
            if rc >= rcond_min:
                order = 5
        if order == 0 and nb >= 2 and _cholesky_inverse(mom, 2, inv, low, li):
            if 1.0 / (_norm1(mom, 2) * _norm1(inv, 2)) >= rcond_min:
                order = 2
        status[a] = FULL if order == 5 else (FIRST_ORDER if order == 2 else NO_FIT)
        for u in range(order):
            for v in range(order):
                invs[a, u, v] = inv[u, v]
    return invs, status, rcond, count, first, t


@njit(cache=True)
def lsmps_rows(indptr, dx, r, radius, rs, invs, order, cols):
    """The stored form of the fit: coef (m, len(cols)), column c the coefficients of
    derivative cols[c] (0 ∂x, 1 ∂y, 2 ∂xx, 3 ∂xy, 4 ∂yy) of every pair, so that
    ∂f_a ≈ Σ_s coef[s] (f_j − f_a); pairs at r ≥ ``radius`` get 0."""
    n = indptr.shape[0] - 1
    coef = np.zeros((dx.shape[0], cols.shape[0]))
    inv_radius, inv_rs = 1.0 / radius, 1.0 / rs
    scale = _scale(rs)
    for a in range(n):
        if order[a] == 0:
            continue
        inv, o = invs[a], order[a]  # one view per particle, not per pair
        for s in range(indptr[a], indptr[a + 1]):
            if r[s] < radius:
                w, p0, p1, p2, p3, p4 = _weight_basis(dx[s, 0], dx[s, 1], r[s], inv_radius, inv_rs)
                for c in range(cols.shape[0]):
                    coef[s, c] = _pair_coef(inv, o, scale, w, p0, p1, p2, p3, p4, cols[c])
    return coef


@njit(cache=True)
def lsmps_laplacian(indptr, dx, r, radius, rs, invs, order, fallback, fallback_w, fallback_scale):
    """The Laplacian row of every pair, c_xx + c_yy where the 5-term fit holds; where it
    does not, ``fallback[s]`` (an (m,) array) or, with ``fallback`` empty,
    fallback_scale · fallback_w[s] (the MPS row k w_ij), or 0 with both empty.

    c_xx + c_yy = w_ij ℓ_i · p(s_ij) with ℓ_i = (2/r_s²)(M_i⁻¹[2, :] + M_i⁻¹[4, :]) (M_i⁻¹
    symmetric), formed once per particle: five multiply-adds a pair instead of ten
    (the same numbers to round-off, not bit for bit, as the sum of the two rows)."""
    n = indptr.shape[0] - 1
    lap = np.zeros(dx.shape[0])
    inv_radius, inv_rs = 1.0 / radius, 1.0 / rs
    k2 = 2.0 / (rs * rs)
    given, scaled = fallback.shape[0] > 0, fallback_w.shape[0] > 0
    for a in range(n):
        if order[a] != 5:
            if given:
                for s in range(indptr[a], indptr[a + 1]):
                    lap[s] = fallback[s]
            elif scaled:
                for s in range(indptr[a], indptr[a + 1]):
                    lap[s] = fallback_scale * fallback_w[s]
            continue
        # ℓ_i, the Laplacian's row of M_i⁻¹ (docstring)
        ell0 = k2 * (invs[a, 2, 0] + invs[a, 4, 0])
        ell1 = k2 * (invs[a, 2, 1] + invs[a, 4, 1])
        ell2 = k2 * (invs[a, 2, 2] + invs[a, 4, 2])
        ell3 = k2 * (invs[a, 2, 3] + invs[a, 4, 3])
        ell4 = k2 * (invs[a, 2, 4] + invs[a, 4, 4])
        for s in range(indptr[a], indptr[a + 1]):
            # every pair formed, the value kept where r < radius (0 beyond): no branch on the
            # pair, the same numbers (12.1 -> 10.1 ms, bench_lsmps_kernels --against 902843f)
            w, p0, p1, p2, p3, p4 = _weight_basis(dx[s, 0], dx[s, 1], r[s], inv_radius, inv_rs)
            v = w * (ell0 * p0 + ell1 * p1 + ell2 * p2 + ell3 * p3 + ell4 * p4)
            lap[s] = v if r[s] < radius else 0.0
    return lap


@njit(cache=True)
def lsmps_apply(indptr, j, dx, r, radius, rs, invs, order, cols, phi, select):
    """out[a, f, c] = Σ_s c_cols[c](s) (φ[j_s, f] − φ[a, f]) for every owned a, field
    column f of ``phi`` (n_local, nf ≤ 2) and derivative cols[c]; only the pairs where
    ``select`` holds (empty: every pair).

    As the fit itself, a = M_i⁻¹ b_i with b_i = Σ_s w_s p(s_s)(φ_j − φ_i): the moment
    vector b_i summed over the pairs (five multiply-adds a pair and field), then
    ∂_u φ_i = σ_u (M_i⁻¹ b_i)_u once per particle, the same linear map as the rows of
    :func:`lsmps_rows` summed in another order (equal to round-off, not bit for bit).
    Why: forming each pair's coefficient c_u(s) = σ_u w (M_i⁻¹ p)_u costs five
    multiply-adds per pair and derivative; measured at 1e5 particles (2.9e6 pairs,
    1 process), the gradient 53 → 10 ms, two fields' gradients 68 → 13 ms, the five
    derivatives 87 → 10 ms. The accumulators are scalars (registers) for one or two
    fields; :meth:`mps_petsc.lsmps.LeastSquares._apply_fit` splits wider ``phi``."""
    n = indptr.shape[0] - 1
    nf, nc = phi.shape[1], cols.shape[0]
    inv_radius, inv_rs = 1.0 / radius, 1.0 / rs
    two = nf == 2
    out = np.zeros((n, nf, nc))
    every = select.shape[0] == 0
    scale = _scale(rs)
    for a in range(n):
        o = order[a]
        if o == 0:
            continue
        b0 = b1 = b2 = b3 = b4 = 0.0  # b_i of the first field
        e0 = e1 = e2 = e3 = e4 = 0.0  # ... and of the second
        fa = phi[a, 0]
        ga = phi[a, 1] if two else 0.0
        for s in range(indptr[a], indptr[a + 1]):
            if r[s] < radius and (every or select[s]):
                w, p0, p1, p2, p3, p4 = _weight_basis(dx[s, 0], dx[s, 1], r[s], inv_radius, inv_rs)
                js = j[s]
                d = w * (phi[js, 0] - fa)
                b0 += d * p0; b1 += d * p1; b2 += d * p2; b3 += d * p3; b4 += d * p4
                if two:
                    e = w * (phi[js, 1] - ga)
                    e0 += e * p0; e1 += e * p1; e2 += e * p2; e3 += e * p3; e4 += e * p4
        for f in range(nf):
            bb = (b0, b1, b2, b3, b4) if f == 0 else (e0, e1, e2, e3, e4)
            for c in range(nc):
                u = cols[c]
                if u >= o:  # a first-order fit has no second derivatives
                    continue
                if o == 5:
                    v = (invs[a, u, 0] * bb[0] + invs[a, u, 1] * bb[1] + invs[a, u, 2] * bb[2]
                         + invs[a, u, 3] * bb[3] + invs[a, u, 4] * bb[4])
                else:
                    v = invs[a, u, 0] * bb[0] + invs[a, u, 1] * bb[1]
                out[a, f, c] = scale[u] * v
    return out


@njit(cache=True)
def first_order_apply(indptr, j, dx, r, radius, rs, first, rows, phi):
    """The first-order fit's gradient Σ_s c_s (φ_j − φ_a), c_s = (1/rs) w (a s_x + b s_y,
    b s_x + c s_y) with (a, b, c) = ``first[a]`` (lsmps.first_order_rows), for the
    owned particles where ``rows`` holds (0 elsewhere); (n, 2)."""
    n = indptr.shape[0] - 1
    out = np.zeros((n, 2))
    inv_radius, inv_rs = 1.0 / radius, 1.0 / rs  # as the fit's moments (_weight_basis)
    for a in range(n):
        if not rows[a]:
            continue
        fa, fb, fc = first[a, 0], first[a, 1], first[a, 2]
        for s in range(indptr[a], indptr[a + 1]):
            if r[s] < radius:
                q = 1.0 - r[s] * inv_radius
                w = q * q
                sx, sy = dx[s, 0] * inv_rs, dx[s, 1] * inv_rs
                d = phi[j[s]] - phi[a]
                out[a, 0] += w * (fa * sx + fb * sy) / rs * d
                out[a, 1] += w * (fb * sx + fc * sy) / rs * d
    return out


@njit(cache=True)
def geometry_print(dx, r):
    """A checksum of a pair list's geometry: Σ_s (R_s + 3 X_s + 7 Y_s) mod 2⁶⁴ over the
    bit patterns R, X, Y of r_s, dx_s,x, dx_s,y (as unsigned 64-bit integers). Integer
    sums are exact in any order, so :func:`pair_moments` forms the same value in its own
    pass, however a compiler orders the sum; the same numbers give the same print, and a
    moved pair changes it unless its bit patterns' changes cancel exactly
    (lsmps.LeastSquares.fits; the fit also checks that the pair list and its rows are the
    ones fitted, so an order-blind sum is enough). As a pass of its own 2.4 ms at 2.9e6
    pairs, where the float form Σ_s (s mod 61 + 1)(r_s + 3 dx_s,x + 7 dx_s,y) took 6.8."""
    rb, db = r.view(np.uint64), dx.reshape(dx.size).view(np.uint64)  # 1-D views: the 2-D one indexed 5x slower
    three, seven = np.uint64(3), np.uint64(7)
    h = np.uint64(0)
    for s in range(r.shape[0]):
        h += rb[s] + three * db[2 * s] + seven * db[2 * s + 1]
    return h


@njit(cache=True)
def positive_rows(indptr, lap, w, k, eta, kappa):
    """lap with every row whose sum is below η Σ_j k w_ij, or (κ > 0) whose Σ_j |c_ij|
    exceeds κ Σ_j c_ij, replaced by k w_ij (lsmps.positive_rows); and which rows were."""
    n = indptr.shape[0] - 1
    out = lap.copy()
    replaced = np.zeros(n, np.bool_)
    for a in range(n):
        sl, sm, sa = 0.0, 0.0, 0.0
        for s in range(indptr[a], indptr[a + 1]):
            sl += lap[s]
            sm += k * w[s]
            sa += abs(lap[s])
        if sl < eta * sm or (kappa > 0.0 and sa > kappa * sl):
            replaced[a] = True
            for s in range(indptr[a], indptr[a + 1]):
                out[s] = k * w[s]
    return out, replaced


@njit(cache=True)
def fluid_side(indptr, j, dx, w, fluid, solid, velocity):
    """Per owned row a: sw = Σ_{j fluid} w, m = Σ_{j fluid} w dx (unnormalised) and
    Σ_{j fluid} w u_j, for the rows where ``solid`` holds (0 elsewhere)
    (lsmps_walls.fluid_side)."""
    n = indptr.shape[0] - 1
    sw = np.zeros(n)
    m = np.zeros((n, 2))
    wu = np.zeros((n, 2))
    for a in range(n):
        if not solid[a]:
            continue
        for s in range(indptr[a], indptr[a + 1]):
            b = j[s]
            if fluid[b]:
                ws = w[s]
                sw[a] += ws
                m[a, 0] += ws * dx[s, 0]
                m[a, 1] += ws * dx[s, 1]
                wu[a, 0] += ws * velocity[b, 0]
                wu[a, 1] += ws * velocity[b, 1]
    return sw, m, wu


@njit(cache=True)
def extrapolated_rows(indptr, j, dx, w, coef, source, fluid, solid, dirichlet, g0, g1, density, scale,
                      dummies, term, m, velocity, dt, mode, support, clearance):
    """The wall rows of lsmps_walls.extrapolated_rows in one pass (formulas there):
    returns (coef, source, rows), new arrays. ``term``: the normal-velocity term on
    (m (n, 2) the unit normals; ``mode`` 0 full, 1 approach: only v_j < 0 kept, 2 gap:
    min(v_j + max(m·(x_j − x_w) − ``clearance``, 0)/Δt, 0), 3 near: v_j only where
    m·(x_j − x_w) ≤ ``clearance``; its weights
    w_wj / max(Σ_k w_wk, ``support``))."""
    n = indptr.shape[0] - 1
    out = coef.copy()
    src = source.copy()
    rows = np.zeros(n, np.bool_)
    for a in range(n):
        if not solid[a] or dirichlet[a]:
            continue
        sw = 0.0
        for s in range(indptr[a], indptr[a + 1]):
            if fluid[j[s]]:
                sw += w[s]
        if sw > 0.0:
            rows[a] = True
            sv = max(sw, support)
            acc = 0.0
            nv = 0.0
            for s in range(indptr[a], indptr[a + 1]):
                b = j[s]
                if fluid[b]:
                    om = w[s] / sw
                    out[s] = scale * om
                    acc += om * (dx[s, 0] * g0 + dx[s, 1] * g1)
                    if term:
                        v = (((velocity[b, 0] - velocity[a, 0]) - dt * g0) * m[a, 0]
                             + ((velocity[b, 1] - velocity[a, 1]) - dt * g1) * m[a, 1])
                        d = m[a, 0] * dx[s, 0] + m[a, 1] * dx[s, 1]
                        if mode == 1:
                            v = min(v, 0.0)
                        elif mode == 2:
                            v = min(v + max(d - clearance, 0.0) / dt, 0.0)
                        elif mode == 3 and d > clearance:
                            v = 0.0
                        nv += (w[s] / sv) * v * d
                else:
                    out[s] = 0.0
            rhs = scale * density * acc
            if term:
                rhs = rhs + scale * (density / dt * nv)
            src[a] = rhs
        elif dummies:  # no fluid neighbour: the mean of its PPE neighbours, P_w = Σ w P / Σ w
            sa = 0.0
            for s in range(indptr[a], indptr[a + 1]):
                sa += w[s]
            d = sa if sa > 0.0 else 1.0
            for s in range(indptr[a], indptr[a + 1]):
                out[s] = scale * w[s] / d
            src[a] = 0.0
    return out, src, rows


@njit(cache=True)
def apply_rows(i, j, coef, phi, select, n_own):
    """Σ_j coef[s, k] (φ_j − φ_i) per owned i for each column k of ``coef`` (m, ncol),
    only the pairs where ``select`` holds (``select`` empty: every pair). One pass."""
    ncol = coef.shape[1]
    out = np.zeros((n_own, ncol))
    every = select.shape[0] == 0
    for s in range(i.shape[0]):
        if every or select[s]:
            a = i[s]
            d = phi[j[s]] - phi[a]
            for k in range(ncol):
                out[a, k] += coef[s, k] * d
    return out
