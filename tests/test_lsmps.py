"""Least-squares MPS operators (mps_petsc.lsmps; issue 16 item 1; docs/lsmps.md).

What decides them:
1. exactness: every quadratic field is reproduced (∂x, ∂y, ∂xx, ∂xy, ∂yy, ∇², ∇·) at
   every particle whose 5-term fit is kept, on the lattice and on lattices perturbed
   by ±0.1 and ±0.25 l0 (seeded), interior and edges alike;
2. observed orders on f = sin(kx)cos(ky) over l0 = λ/40, λ/80, λ/160: gradient ≥ 1.8,
   Laplacian ≥ 0.9, in the interior, near a wall (complete and truncated
   neighbourhoods) and near a curved free surface, each asserted separately;
3. the fallback: none in the interior or at a surface; where a splash makes the fit
   degenerate, the first-order gradient (exact for linear fields), no fit for an
   isolated particle or a straight row, and the original MPS Laplacian row; counted;
4. plumbing: the registry entries, the reach check, the cache, ``select``, the
   non-symmetry of the rows.

Round-off tolerance (used in 1): a fitted derivative is D_i f = Σ_j c_ij (f_j − f_i),
so rounding of the data, |δ(f_j − f_i)| ≤ a few eps·max|f| (f evaluated with ~6
operations, then one subtraction), reaches D_i f amplified by the row's 1-norm Σ_j|c_ij|,
which is what the fit's conditioning does to the data; the rounding inside the
Cholesky inverse is relative κ₁·eps on the coefficients, i.e. ≤ eps·|D f|/rcond₁. The
bound used is tol_i = 16 eps (Σ_j |c_ij| max|f| + |D f_i| / rcond₁,i); measured errors
are ≤ 0.86 eps Σ_j|c_ij| max|f| (l0 = 0.01, all three lattices), a margin ≥ 18, while
a wrong coefficient gives errors of O(1) relative (≥ 1e8 × the bound).
"""

from __future__ import annotations

import numpy as np
import pytest

from mps_petsc import lsmps, operators as ops
from mps_petsc.errors import CaseError
from mps_petsc.geometry import square_lattice
from mps_petsc.neighbours import PairList

EPS = np.finfo(float).eps
L0 = 0.01
RATIO = lsmps.RADIUS_RATIO  # 3.1
N = 21
SEED = 1
PERTURBATIONS = (0.0, 0.1, 0.25)

# f = a + b x + c y + d x² + e xy + g y², and its derivatives (x, y, xx, xy, yy)
QA, QB, QC, QD, QE, QG = 1.3, 2.0, -0.7, 3.0, -1.5, 0.8
AMAT = np.array([[0.8, -0.3], [0.5, 1.7]])  # u = A r + quadratic part, ∇·u = tr A + ...


def quadratic(pos):
    x, y = pos[:, 0], pos[:, 1]
    f = QA + QB * x + QC * y + QD * x * x + QE * x * y + QG * y * y
    d = np.stack([QB + 2 * QD * x + QE * y, QC + QE * x + 2 * QG * y,
                  np.full_like(x, 2 * QD), np.full_like(x, QE), np.full_like(x, 2 * QG)], axis=1)
    return f, d


def pairs_at(pos, re, n_own=None):
    return PairList(pos, len(pos) if n_own is None else n_own, 1.05 * re).at(pos, re)


def interior(idx, re, n=N, l0=L0):
    """Grid indices at least r_e + l0 from the lattice edge (5…15 for r_e = 3.1 l0)."""
    margin = int(np.ceil((re + l0) / l0 - 1e-12))
    return np.all((idx >= margin) & (idx <= n - 1 - margin), axis=1)


@pytest.fixture(scope="module")
def ref():
    return ops.Reference.from_lattice(L0, RATIO)


@pytest.fixture(scope="module", params=PERTURBATIONS, ids=lambda p: f"perturb{p}")
def lattice(request, ref):
    pos, idx = square_lattice(N, L0, request.param, SEED)
    pairs = pairs_at(pos, ref.re)
    return pos, pairs, interior(idx, ref.re), lsmps.fit_for(pairs, ref)


def roundoff_tol(fit, pairs, f, exact_k, k):
    """16 eps (Σ_j |c_ij| max|f| + |D f_i| / rcond₁,i): see the module docstring."""
    row_norm = pairs.sum_i(np.abs(fit.coef[:, k]))
    return 16 * EPS * (row_norm * np.abs(f).max() + np.abs(exact_k) / fit.rcond)


# --------------------------------------------------------------------------------------
# 1. exactness
# --------------------------------------------------------------------------------------
def test_quadratic_exact_every_full_fit(lattice):
    pos, pairs, inner, fit = lattice
    assert fit.fallbacks == 0  # a lattice block: every neighbourhood has ≥ 3 rows (rcond ≥ 0.0029)
    # the fit's reach: 28 neighbours within 3.1 l0 on the lattice (measured 27…33 at ±0.1 l0,
    # 26…33 at ±0.25 l0): ≥ 24, four times the minimum of 6
    assert np.all(fit.count[inner] >= 24)
    assert fit.count[inner].max() >= 28
    f, exact = quadratic(pos)
    d = fit.derivatives(f)
    for k in range(5):
        err = np.abs(d[:, k] - exact[:, k])
        assert np.all(err <= roundoff_tol(fit, pairs, f, exact[:, k], k)), lsmps.COMPONENTS[k]


def test_registry_entries_quadratic_exact(lattice, ref):
    """The registry's gradient and Laplacian rows (the PPE/viscosity form) give the same."""
    pos, pairs, inner, fit = lattice
    f, exact = quadratic(pos)
    g = ops.GRADIENTS["lsmps"](pairs, f, None, ref)
    for k in range(2):
        assert np.all(np.abs(g[:, k] - exact[:, k]) <= roundoff_tol(fit, pairs, f, exact[:, k], k))
    lap = ops.apply_laplacian(pairs, ops.LAPLACIANS["lsmps"](pairs, ref), f)
    tol = roundoff_tol(fit, pairs, f, exact[:, 2], 2) + roundoff_tol(fit, pairs, f, exact[:, 4], 4)
    assert np.all(np.abs(lap - (exact[:, 2] + exact[:, 4])) <= tol)


def test_divergence_quadratic_velocity(lattice, ref):
    pos, pairs, inner, fit = lattice
    f, exact = quadratic(pos)
    u = pos @ AMAT.T + np.stack([f, -f], axis=1)
    dv = lsmps.divergence(pairs, u, ref)
    tol = roundoff_tol(fit, pairs, f, exact[:, 0], 0) + roundoff_tol(fit, pairs, f, exact[:, 1], 1)
    # the A r part adds |A|·r ≲ 0.3 to max|f| ≈ 3.6: covered by the factor 16
    assert np.all(np.abs(dv - (np.trace(AMAT) + exact[:, 0] - exact[:, 1])) <= tol)


def test_rows_not_symmetric_off_the_lattice(ref):
    """The PPE would need a non-symmetric solver: on the regular lattice the interior
    Laplacian rows are symmetric (M_i is the same everywhere and its odd moments
    vanish, so c_ij depends on p's quadratic part only), off it they are not."""

    def asymmetry(perturb):
        pos, idx = square_lattice(N, L0, perturb, SEED)
        pairs = pairs_at(pos, ref.re)
        c = lsmps.fit_for(pairs, ref).laplacian
        inner = interior(idx, ref.re)
        both = inner[pairs.i] & inner[pairs.j]
        lookup = {(a, b): v for a, b, v in zip(pairs.i[both], pairs.j[both], c[both])}
        return max(abs(v - lookup[(b, a)]) for (a, b), v in lookup.items()) / np.abs(c[both]).max()

    # round-off on the lattice (coefficients ~1e4, cancellation of ~28 terms): 1e-10
    assert asymmetry(0.0) < 1e-10
    assert asymmetry(0.1) > 1e-2  # measured 0.17 (0.33 at ±0.25 l0)


# --------------------------------------------------------------------------------------
# 2. observed orders on a smooth field
# --------------------------------------------------------------------------------------
K = 2.0 * np.pi
SPACINGS = (40, 80, 160)  # particles per wavelength λ = 1
PAD = 4  # wall/dummy layers below y = 0: ⌈3.1⌉ + 1 fill the fit's reach
REGIONS = ("interior", "wall, complete", "wall, truncated", "surface, disc")


def smooth(pos):
    x, y = pos[:, 0], pos[:, 1]
    f = np.sin(K * x) * np.cos(K * y)
    g = np.stack([K * np.cos(K * x) * np.cos(K * y), -K * np.sin(K * x) * np.sin(K * y)], axis=1)
    return f, g, -2.0 * K * K * f


def arrangement(name, n, perturb, seed=SEED):
    """(positions, region) at l0 = 1/n: the unit box's lattice, centres (i + ½) l0;
    'interior': particles in [¼, ¾]²; 'wall, complete': the box plus PAD layers below
    y = 0 carrying the same field, particles with x in [¼, ¾] within r_ls of y = 0;
    'wall, truncated': the box alone, same region (one-sided, as at a wall whose outer
    layers carry no pressure or at a flat free surface); 'surface, disc': the lattice
    points within R = 3/8 of (½, ½), particles within r_ls of the circle (a curved
    surface with the lattice's staircase). Region judged on the unmoved centres."""
    l0 = 1.0 / n
    ix, iy = np.meshgrid(np.arange(n), np.arange(-PAD if name == "wall, complete" else 0, n), indexing="ij")
    centre = l0 * (np.stack([ix.ravel(), iy.ravel()], axis=1) + 0.5)
    if name == "surface, disc":
        dist = np.hypot(centre[:, 0] - 0.5, centre[:, 1] - 0.5)
        centre, dist = centre[dist < 0.375], dist[dist < 0.375]
        region = 0.375 - dist < RATIO * l0
    elif name == "interior":
        region = np.all((centre >= 0.25) & (centre <= 0.75), axis=1)
    else:
        region = ((centre[:, 0] >= 0.25) & (centre[:, 0] <= 0.75) & (centre[:, 1] > 0)
                  & (centre[:, 1] < RATIO * l0))
    rng = np.random.default_rng(seed)
    return centre + rng.uniform(-perturb * l0, perturb * l0, centre.shape), region


def slope(errors):
    """Least-squares slope of log₂ e against log₂(1/l0) over the halving spacings."""
    return -np.polyfit(np.arange(len(errors)), np.log2(errors), 1)[0]


@pytest.fixture(scope="module")
def orders():
    """{(perturb, region): (rms ∇ errors, rms ∇² errors, max ∇, max ∇², fallbacks)}
    for LSMPS, plus the original MPS operators (r_e = 2.1 l0) in the interior."""
    out = {}
    for perturb in PERTURBATIONS:
        for name in REGIONS:
            rec = {"g": [], "l": [], "gmax": [], "lmax": [], "fb": 0, "orig_l": []}
            for n in SPACINGS:
                l0 = 1.0 / n
                pos, region = arrangement(name, n, perturb)
                f, g, lap = smooth(pos)
                r = ops.Reference.from_lattice(l0, RATIO)
                pairs = pairs_at(pos, r.re)
                fit = lsmps.fit_for(pairs, r)
                eg = np.linalg.norm(fit.gradient(f) - g, axis=1)[region] / K
                el = np.abs(fit.apply_laplacian(f) - lap)[region] / (2 * K * K)
                rec["g"].append(np.sqrt(np.mean(eg**2)))
                rec["l"].append(np.sqrt(np.mean(el**2)))
                rec["gmax"].append(eg.max())
                rec["lmax"].append(el.max())
                rec["fb"] += int(np.count_nonzero(fit.status[region] != lsmps.FULL))
                if name == "interior":
                    r21 = ops.Reference.from_lattice(l0, 2.1)
                    p21 = pairs_at(pos, r21.re)
                    lm = ops.apply_laplacian(p21, ops.laplacian_original(p21, r21), f)
                    rec["orig_l"].append(np.sqrt(np.mean(((lm - lap)[region] / (2 * K * K)) ** 2)))
            out[(perturb, name)] = rec
    return out


# Observed orders (least-squares slope of the rms error over λ/40, λ/80, λ/160, seed 1;
# the pairwise orders of max and rms for λ/20 … λ/160 are in run_scripts/operator_orders.py):
#   gradient   δ = 0:    interior 1.99, wall complete 1.99, wall truncated 1.99, disc 1.95
#              δ = 0.1:  1.99, 1.99, 2.00, 1.95;   δ = 0.25: 1.99, 2.00, 2.00, 1.96
#   Laplacian  δ = 0:    2.00, 1.97, 1.98, 1.01
#              δ = 0.1:  1.84, 1.89, 1.77, 1.01;   δ = 0.25: 1.56, 1.72, 1.43, 1.01
#   interior, slope of the max: gradient 1.99, 1.99, 2.01; Laplacian 1.99, 1.58, 1.23.
# The Laplacian tends to order 1 as the perturbation's O(l0) term takes over (δ > 0) and
# is order 1 at the disc's staircase surface even on the lattice; the gradient is 2.
# The rms, not the max, is asserted at the boundaries: the max over a region whose
# particle count grows with n samples further into the perturbation's tail, which
# mixes convergence with sample size (truncated wall, δ = 0.25: max orders 1.24, 0.78).
# The interior's max is asserted too. λ/20 is left out: there r_ls = 0.155 λ and the
# one-sided fits are not yet asymptotic (disc, rms gradient order 1.75 from λ/20 to λ/40).
@pytest.mark.parametrize("perturb", PERTURBATIONS)
@pytest.mark.parametrize("name", REGIONS)
def test_observed_orders(orders, perturb, name):
    rec = orders[(perturb, name)]
    assert slope(rec["g"]) >= 1.8, rec["g"]
    assert slope(rec["l"]) >= 0.9, rec["l"]
    if name == "interior":
        assert slope(rec["gmax"]) >= 1.8, rec["gmax"]
        assert slope(rec["lmax"]) >= 0.9, rec["lmax"]
    # no neighbourhood of these arrangements is degenerate: no fallback anywhere
    assert rec["fb"] == 0


@pytest.mark.parametrize("perturb", [0.1, 0.25])
def test_original_laplacian_does_not_converge_off_the_lattice(orders, perturb):
    """The order check can fail: the original MPS Laplacian (r_e = 2.1 l0) is not
    consistent on a perturbed lattice, its error grows like 1/l0 (measured rms slopes
    −1.0 and −1.0)."""
    assert slope(orders[(perturb, "interior")]["orig_l"]) < 0.0


# --------------------------------------------------------------------------------------
# 3. fallback at a splash
# --------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def splash(ref):
    """A fluid disc (R = 8 l0) and, far from it (> r_ls) and from each other, a splash:
    a two-row strip perturbed by ±0.1 l0 (its fit across the strip is degenerate:
    rcond₁ 2.9e-6…7.0e-4, 6…12 neighbours), a straight single row (3…6 neighbours,
    M_i singular), and an isolated particle."""
    rng = np.random.default_rng(SEED)
    ix, iy = np.meshgrid(np.arange(-8, 9), np.arange(-8, 9), indexing="ij")
    disc = L0 * np.stack([ix.ravel(), iy.ravel()], axis=1).astype(float)
    disc = disc[np.hypot(disc[:, 0], disc[:, 1]) <= 8 * L0]
    sx, sy = np.meshgrid(np.arange(12), np.arange(2), indexing="ij")
    strip = L0 * np.stack([sx.ravel() + 15.0, sy.ravel() + 15.0], axis=1)
    strip += rng.uniform(-0.1 * L0, 0.1 * L0, strip.shape)
    row = L0 * np.stack([np.arange(10) - 5.0, np.full(10, 15.0)], axis=1)
    lone = L0 * np.array([[15.0, -15.0]])
    pos = np.concatenate([disc, strip, row, lone])
    kind = np.repeat([0, 1, 2, 3], [len(disc), len(strip), len(row), len(lone)])
    pairs = pairs_at(pos, ref.re)
    return pos, kind, pairs, lsmps.fit_for(pairs, ref)


def test_fallback_where_the_fit_degenerates(splash):
    pos, kind, pairs, fit = splash
    assert np.all(fit.status[kind == 0] == lsmps.FULL)  # the disc, its surface included
    assert np.all(fit.status[kind == 1] == lsmps.FIRST_ORDER)
    assert np.all(fit.rcond[kind == 1] < lsmps.RCOND_MIN)
    assert np.all(fit.status[kind >= 2] == lsmps.NO_FIT)  # straight row, lone particle
    assert fit.fallbacks == np.count_nonzero(kind >= 1) > 0


def test_fallback_rows(splash, ref):
    pos, kind, pairs, fit = splash
    x, y = pos[:, 0], pos[:, 1]
    f = QA + QB * x + QC * y
    g = fit.gradient(f)
    strip = kind == 1
    # first-order fit: exact for linear fields; its 2 × 2 block is well conditioned here
    # (the strip is 12 l0 long, 2 rows): round-off of Σ|c|·|δf| ≈ 1e2·1e-16·4 ≈ 1e-13
    np.testing.assert_allclose(g[strip], np.broadcast_to([QB, QC], g[strip].shape), rtol=0, atol=1e-10)
    assert np.all(g[kind >= 2] == 0.0)  # no fit: every coefficient 0
    d = fit.derivatives(f)
    assert np.all(d[kind >= 1][:, 2:] == 0.0)  # no second derivatives where it fell back
    # the Laplacian of a fallback particle is the original MPS row over the same pairs
    fb = fit.status[pairs.i] != lsmps.FULL
    np.testing.assert_array_equal(fit.laplacian[fb], ops.laplacian_original(pairs, ref)[fb])
    # the rest keep their 5-term rows: c_xx + c_yy to round-off (≤ 32 eps of the terms, see
    # test_operators_are_the_rows_applied_to_round_off; 1e-12 of the largest entry is above it)
    np.testing.assert_allclose(fit.laplacian[~fb], (fit.coef[:, 2] + fit.coef[:, 4])[~fb],
                               rtol=0, atol=1e-12 * np.abs(fit.laplacian).max())


def test_threshold_decides(splash, ref):
    """With rcond_min = 0 the strip keeps its (degenerate) 5-term fit: the threshold,
    not a failed factorisation, is what sends it to the fallback."""
    pos, kind, pairs, _ = splash
    fit = lsmps.LeastSquares(pairs, L0, ref.re, rcond_min=0.0)
    assert np.all(fit.status[kind == 1] == lsmps.FULL)
    # too few neighbours still falls back whatever the threshold (the single row has 3…6)
    assert np.all(lsmps.LeastSquares(pairs, L0, ref.re, rcond_min=0.0, min_neighbours=7).status[kind == 2]
                  != lsmps.FULL)


# --------------------------------------------------------------------------------------
# 4. plumbing
# --------------------------------------------------------------------------------------
def test_reach_too_short_is_a_case_error():
    ref21 = ops.Reference.from_lattice(L0, 2.1)
    pos, _ = square_lattice(9, L0)
    pairs = pairs_at(pos, ref21.re)
    for call in (lambda: ops.GRADIENTS["lsmps"](pairs, pos[:, 0], None, ref21),
                 lambda: ops.LAPLACIANS["lsmps"](pairs, ref21),
                 lambda: lsmps.divergence(pairs, pos, ref21)):
        with pytest.raises(CaseError, match="radius_ratio >= 3.1"):
            call()


def test_fit_is_cached_per_pair_list(lattice, ref):
    pos, pairs, inner, fit = lattice
    assert lsmps.fit_for(pairs, ref) is fit
    other = pairs_at(pos, ref.re)
    assert lsmps.fit_for(other, ref) is not fit


def test_row_offsets_are_kept_while_the_rows_are_the_same(ref):
    """lsmps.row_offsets: counted once per pair list, counted again for a narrowed one
    (a new i), and the offsets are those of the rows in either case."""
    pos, _ = square_lattice(10, L0, 0.1, 3)
    pairs = pairs_at(pos, ref.re)
    first = lsmps.row_offsets(pairs)
    assert lsmps.row_offsets(pairs) is first
    np.testing.assert_array_equal(first, np.concatenate([[0], np.cumsum(np.bincount(pairs.i, minlength=len(pos)))]))
    keep = np.arange(len(pos)) % 2 == 0
    narrowed = pairs.narrow(np.ones(len(pos), bool), keep)
    again = lsmps.row_offsets(narrowed)
    assert again is not first
    np.testing.assert_array_equal(again, np.concatenate([[0], np.cumsum(np.bincount(narrowed.i, minlength=len(pos)))]))


def test_fit_outlives_a_dropped_geometry_and_no_cycle_keeps_it(ref):
    """The fit is kept per particle (lsmps_kernels): it serves the pair list again after
    drop_geometry/restore_geometry at the same positions (the step's solve), is built
    afresh if the positions moved, and is freed with its pair list without the cycle
    collector (the cached fit holds the pairs weakly)."""
    import gc
    import weakref

    pos, _ = square_lattice(9, L0, 0.1, SEED)
    pairs = pairs_at(pos, ref.re)
    fit = lsmps.fit_for(pairs, ref)
    g = fit.gradient(pos[:, 0] ** 2)
    pairs.drop_geometry()
    pairs.restore_geometry(pos, ref.re)
    assert lsmps.fit_for(pairs, ref) is fit
    np.testing.assert_array_equal(fit.gradient(pos[:, 0] ** 2), g)
    moved = pos.copy()
    moved[3] += 0.1 * L0
    pairs.restore_geometry(moved, ref.re)
    assert lsmps.fit_for(pairs, ref) is not fit
    gone = weakref.ref(lsmps.fit_for(pairs, ref))
    enabled = gc.isenabled()
    gc.disable()
    try:
        del pairs, fit
        assert gone() is None
    finally:
        if enabled:
            gc.enable()


def test_compiled_rows_are_the_numpy_forms_bit_for_bit(ref):
    """The first-order gradient and the row-sum bound computed pair by pair in
    lsmps_kernels give the numbers of their numpy forms exactly (same operations, same
    order), on a lattice cut by a free edge (one-sided rows); the Laplacian with a given
    fallback row is the one with a scaled fallback."""
    pos, _ = square_lattice(12, L0, 0.2, 5)
    pairs = pairs_at(pos, ref.re)
    fit = lsmps.fit_for(pairs, ref)
    f = np.sin(pos[:, 0] / L0) + pos[:, 1] ** 2
    band = np.arange(len(pos)) % 3 != 0
    got = fit.first_order_gradient(f, band)
    want = fit.apply(lsmps.first_order_rows(pairs, L0), f)
    assert np.array_equal(got[band], want[band]) and not got[~band].any()
    lap = fit.laplacian
    mps_row = lsmps.mps_laplacian_row(pairs, ref)
    for eta in (0.25, 0.9):
        low = pairs.sum_i(lap) < eta * pairs.sum_i(mps_row)
        assert np.array_equal(lsmps.positive_rows(pairs, lap, ref, eta), np.where(low[pairs.i], mps_row, lap))
    assert np.array_equal(lsmps.LeastSquares(pairs, L0, ref.re, fallback_laplacian=mps_row).laplacian, lap)


def absolute_terms(fit, pairs, f, u):
    """T_i = Σ_j Σ_k σ_u w_ij |M_i⁻¹[u, k]| |p_k(s_ij)| |f_j − f_i|: the sum of the absolute
    values of every product that makes derivative u of f at i, in either form."""
    s = pairs.dx / L0
    w = np.where(pairs.r < fit.radius, (1.0 - pairs.r / fit.radius) ** 2, 0.0)
    basis = np.stack([s[:, 0], s[:, 1], s[:, 0] ** 2, s[:, 0] * s[:, 1], s[:, 1] ** 2], axis=1)
    sigma = (1 / L0, 1 / L0, 2 / L0**2, 1 / L0**2, 2 / L0**2)[u]
    inner = (np.abs(fit.inverse[pairs.i, u, :]) * np.abs(basis)).sum(axis=1)
    return pairs.sum_i(sigma * w * inner * np.abs(f[pairs.j] - f[pairs.i]))


def test_operators_are_the_rows_applied_to_round_off(ref):
    """The operators applied to a field (the fit's moment vector b_i = Σ_j w p (f_j − f_i),
    then M_i⁻¹ b_i: lsmps_kernels.lsmps_apply) give what the rows c_ij applied to it
    give (the same linear map summed in another order), and the Laplacian row, formed
    from M_i⁻¹'s rows 2 and 4 added first, is c_xx + c_yy, on a lattice cut by a free edge.

    Bound: each form is a sum of at most N + 8 rounded products and sums (N pairs
    within r_ls, the five basis terms, σ, w), so each is within γ_{N+8} T_i of the exact
    value, T_i the sum of the products' absolute values (:func:`absolute_terms`), and
    the two within 2 (N + 8) eps T_i (Higham, Accuracy and Stability of Numerical
    Algorithms, §3.1). A wrong term differs by O(T_i)."""
    pos, _ = square_lattice(12, L0, 0.2, 5)
    pairs = pairs_at(pos, ref.re)
    fit = lsmps.fit_for(pairs, ref)
    f = np.sin(pos[:, 0] / L0) + pos[:, 1] ** 2
    coef = fit.coef
    bound = 2 * (fit.count + 8) * EPS
    got, want = fit.gradient(f), fit.apply(coef[:, :2], f)
    for u in (0, 1):
        assert np.all(np.abs(got[:, u] - want[:, u]) <= bound * absolute_terms(fit, pairs, f, u))
    got = fit.divergence(pos)
    want = fit.apply(coef[:, 0], pos[:, 0]) + fit.apply(coef[:, 1], pos[:, 1])
    tol = bound * (absolute_terms(fit, pairs, pos[:, 0], 0) + absolute_terms(fit, pairs, pos[:, 1], 1))
    assert np.all(np.abs(got - want) <= tol)
    derivs, rows = fit.derivatives(f), fit.apply(coef, f)
    for u in range(5):
        assert np.all(np.abs(derivs[:, u] - rows[:, u]) <= bound * absolute_terms(fit, pairs, f, u))
    full = fit.status[pairs.i] == lsmps.FULL
    lap_rows = coef[:, 2] + coef[:, 4]
    # per pair, w Σ_k (a_k + b_k) p_k against w Σ a_k p_k + w Σ b_k p_k: ≤ 16 products and sums
    scale = (2 / L0**2) * np.where(pairs.r < fit.radius, (1.0 - pairs.r / fit.radius) ** 2, 0.0)
    s = pairs.dx / L0
    basis = np.abs(np.stack([s[:, 0], s[:, 1], s[:, 0] ** 2, s[:, 0] * s[:, 1], s[:, 1] ** 2], axis=1))
    terms = scale * ((np.abs(fit.inverse[pairs.i, 2, :]) + np.abs(fit.inverse[pairs.i, 4, :])) * basis).sum(axis=1)
    assert np.all(np.abs(fit.laplacian - lap_rows)[full] <= 32 * EPS * terms[full])
    assert np.abs(got).max() > 0.5 and np.abs(derivs).max() > 1.0  # the fields are not trivial there


def test_fields_wider_than_two_go_two_columns_a_pass(ref):
    """LeastSquares.gradients of a three-column field (the kernel keeps two fields' moment
    vectors in registers; _apply_fit splits wider ones): each column's gradient is that
    column's own, bit for bit (the same pass over the same pairs)."""
    pos, _ = square_lattice(10, L0, 0.2, 6)
    pairs = pairs_at(pos, ref.re)
    fit = lsmps.fit_for(pairs, ref)
    fields = np.stack([np.sin(pos[:, 0] / L0), pos[:, 1] ** 2, pos[:, 0] * pos[:, 1]], axis=1)
    got = fit.gradients(fields)
    assert got.shape == (len(pos), 3, 2)
    for k in range(3):
        assert np.array_equal(got[:, k, :], fit.gradient(fields[:, k]))


def test_row_gain_bound(ref):
    """scheme.row_gain_max κ (lsmps.positive_rows): a row with Σ|c| > κ Σc takes the MPS
    row, every other row is kept. On a free block of lattice, regular and perturbed by
    ±0.25 l0, every row at least one row inside the edge has gain Σ|c|/Σc ≤ 1.075
    (measured: 1 on the lattice and from the second row in, 1.074 on the perturbed
    second row), so κ = 1.2 and 2 keep them all; the edge rows (one-sided fits, gain up
    to ∞ where Σc ≤ 0) are the ones replaced, each exactly where its gain exceeds κ."""
    for perturb in (0.0, 0.25):
        pos, _ = square_lattice(14, L0, perturb, SEED)
        pairs = pairs_at(pos, ref.re)
        lap = lsmps.fit_for(pairs, ref).laplacian
        sums, gains = pairs.sum_i(lap), pairs.sum_i(np.abs(lap))
        lo, hi = pos.min(axis=0), pos.max(axis=0)
        inside = np.min(np.concatenate([pos - lo, hi - pos], axis=1), axis=1) > 0.5 * L0
        mps_row = lsmps.mps_laplacian_row(pairs, ref)
        for kappa in (1.2, 2.0):
            high = gains > kappa * sums
            assert not high[inside].any() and high[~inside].any()
            got = lsmps.positive_rows(pairs, lap, ref, 0.0, kappa)
            assert np.array_equal(got, np.where(high[pairs.i], mps_row, lap))


def test_first_order_rcond(ref):
    """LeastSquares.first_order_rcond (scheme.surface_gradient_rcond) is rcond₁ of the
    2 × 2 moment matrix the first-order surface gradient inverts, computed directly here
    from M1 = Σ_j w_ij s_ij s_ijᵀ (agreement to round-off, 1e-12 relative). On free
    lattice blocks, regular and perturbed by ±0.1 and ±0.25 l0, every particle's M1 has
    rcond₁ ≥ 0.34 (measured 0.45, 0.40, 0.35), far above the fit's bound 1e-3; the splash
    particle of the 1.5 mm dam break (a fluid neighbour at (−1.59, 0.38) l0, a wall at
    (3.05, 0) l0) has 1.6e-4, below it."""
    for perturb in (0.0, 0.1, 0.25):
        pos, _ = square_lattice(14, L0, perturb, SEED)
        assert lsmps.fit_for(pairs_at(pos, ref.re), ref).first_order_rcond().min() >= 0.34
    pos = np.array([[0.0, 0.0], [-1.59, 0.38], [3.05, 0.0]]) * L0
    pairs = pairs_at(pos, ref.re, n_own=1)
    got = lsmps.fit_for(pairs, ref).first_order_rcond()[0]
    w = (1.0 - pairs.r / ref.re) ** 2
    s = pairs.dx / L0
    m1 = np.einsum("p,pi,pj->ij", w, s, s)
    want = 1.0 / (np.abs(m1).sum(axis=0).max() * np.abs(np.linalg.inv(m1)).sum(axis=0).max())
    assert got == pytest.approx(want, rel=1e-12) and got < lsmps.RCOND_MIN


def test_written_out_cholesky_is_the_loop_bit_for_bit():
    """The fit's 5 × 5 inverse written out on scalars (lsmps_kernels._cholesky_inverse5)
    gives the loop form's numbers exactly (the same operations in the same order), on
    moment matrices of real fits and on random SPD matrices of condition up to 1e8, and
    refuses the matrices the loop refuses (a non-positive pivot). Its product with M is
    I to 5e-14 κ(M), about 450 u κ(M) with u the unit round-off: a Cholesky inverse's
    residual is a modest multiple of n u κ(M) (backward-stable Cholesky, Higham §10.1)."""
    from mps_petsc import lsmps_kernels as kern

    rng = np.random.default_rng(SEED)
    mats = []
    for _ in range(200):
        q, _ = np.linalg.qr(rng.normal(size=(5, 5)))
        mats.append((q * np.logspace(0, rng.uniform(0, 8), 5)) @ q.T)
    mats.append(np.ones((5, 5)))  # rank one: a zero pivot
    mats.append(np.diag([1.0, 1.0, -1.0, 1.0, 1.0]))  # indefinite
    pos, _ = square_lattice(8, L0, 0.25, SEED)
    p = pairs_at(pos, 3.1 * L0)
    s, w = p.dx / L0, (1.0 - p.r / (3.1 * L0)) ** 2
    basis = np.stack([s[:, 0], s[:, 1], s[:, 0] ** 2, s[:, 0] * s[:, 1], s[:, 1] ** 2], axis=1)
    mats += [np.einsum("p,pu,pv->uv", w[p.i == a], basis[p.i == a], basis[p.i == a]) for a in range(0, 64, 7)]
    scratch = [np.zeros((5, 5)) for _ in range(2)]  # the loop form's L and L⁻¹
    for m in mats:
        m = 0.5 * (m + m.T)
        loop, unrolled = np.zeros((5, 5)), np.zeros((5, 5))
        ok_loop = kern._cholesky_inverse(m.copy(), 5, loop, scratch[0], scratch[1])
        ok = kern._cholesky_inverse5(*(m[u, v] for u in range(5) for v in range(u, 5)), unrolled)
        assert ok == ok_loop
        if ok:
            assert np.array_equal(unrolled, loop)
            assert np.abs(unrolled @ m - np.eye(5)).max() <= 1e-15 * 50 * np.linalg.cond(m)


def test_select_shares_add_up(lattice, ref):
    """``select`` keeps the selected pairs' terms, M_i from all pairs: the shares of a
    partition sum to the full gradient (linearity: round-off of the sums, 1e-12 of it)."""
    pos, pairs, inner, fit = lattice
    f, _ = quadratic(pos)
    sel = pos[pairs.j, 0] > 0.1
    full = ops.GRADIENTS["lsmps"](pairs, f, None, ref)
    parts = ops.GRADIENTS["lsmps"](pairs, f, None, ref, sel) + ops.GRADIENTS["lsmps"](pairs, f, None, ref, ~sel)
    np.testing.assert_allclose(parts, full, rtol=0, atol=1e-12 * np.abs(full).max())
    assert np.abs(ops.GRADIENTS["lsmps"](pairs, f, None, ref, sel) - full).max() > 0.1  # a real share


def test_pairs_must_be_grouped_by_i(ref):
    pos, _ = square_lattice(9, L0)
    pairs = pairs_at(pos, ref.re)
    flipped = pairs.subset(np.ones(len(pairs.i), bool))
    flipped.i, flipped.j, flipped.dx = flipped.i[::-1].copy(), flipped.j[::-1].copy(), flipped.dx[::-1].copy()
    with pytest.raises(ValueError, match="grouped by i"):
        lsmps.LeastSquares(flipped, L0)
