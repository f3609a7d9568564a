"""Checks that decide the MPS operators (docs/operators.md, docs/checks.md).

Arrangements: a 21×21 square lattice at l0 = 0.01 (r_e = 2.1 l0), and the same lattice
with each particle moved by a uniform random offset in [−0.1 l0, 0.1 l0] per component
(fixed seed). "Interior" particles are at least r_e + l0 from the lattice edge (grid
indices 4…16, judged on the unperturbed positions), so their whole r_e-neighbourhood is
inside the lattice.

Tolerances: checks that are exact on the lattice are held to round-off, written as a
relative tolerance of 1e-10. The largest cancellation in these sums is φ_i Σ_j r⃗ w/r²
(or φ_j − φ_i of a field of size ~1 over a spacing of 0.01): about 12 terms of size
|φ|/l0 ≈ 200 cancel to the answer ≈ 2, which loses ~2–3 digits of the 16, leaving errors
≈ 1e-13 relative (measured 1e-15…7e-13, run_scripts/operator_checks.py); 1e-10 leaves a
margin of ≥ 100 and still fails on any real inconsistency (those are ≥ 1e-3).
Perturbed-lattice checks use measured errors with the bound justified where asserted.
"""

import numpy as np
import pytest

from mps_petsc import operators as ops
from mps_petsc.geometry import square_lattice
from mps_petsc.neighbours import PairList

D = 2
L0 = 0.01
RATIO = 2.1
N = 21
SEED = 1
RTOL = 1e-10  # round-off, see the module docstring

A0, B, C = 1.3, 2.0, -0.7  # φ = a + b x + c y
GRAD = np.array([B, C])
AMAT = np.array([[0.8, -0.3], [0.5, 1.7]])  # u = A r


# --------------------------------------------------------------------------------------
# Arrangements
# --------------------------------------------------------------------------------------
def make_lattice(perturb=0.0, seed=SEED, n=N, l0=L0):
    return square_lattice(n, l0, perturb, seed)


def interior(idx, re, n=N, l0=L0):
    margin = int(np.ceil((re + l0) / l0 - 1e-12))  # 4 for r_e = 2.1 l0
    return np.all((idx >= margin) & (idx <= n - 1 - margin), axis=1)


def all_pairs(pos, re):
    """Every particle owned; candidate cut-off a little above r_e, pairs kept at r < r_e."""
    return PairList(pos, len(pos), 1.2 * re).at(pos, re)


def phi_min(pairs, phi):
    return pairs.min_i(phi[pairs.j], phi)


def linear(pos):
    return A0 + B * pos[:, 0] + C * pos[:, 1]


@pytest.fixture(scope="module")
def ref():
    return ops.Reference.from_lattice(L0, RATIO)


@pytest.fixture(scope="module")
def regular(ref):
    pos, idx = make_lattice()
    inner = interior(idx, ref.re)
    assert inner.sum() == 13 * 13
    return pos, all_pairs(pos, ref.re), inner


@pytest.fixture(scope="module")
def perturbed(ref):
    pos, idx = make_lattice(perturb=0.1)
    return pos, all_pairs(pos, ref.re), interior(idx, ref.re)


def rel_err(g, exact):
    return np.linalg.norm(g - exact, axis=-1) / np.linalg.norm(exact)


# --------------------------------------------------------------------------------------
# 8. weight
# --------------------------------------------------------------------------------------
def test_weight():
    re = RATIO * L0
    r = np.linspace(0.05, 0.999, 200) * re
    # same arithmetic as the definition: exact equality up to one rounding (1e-15 rel)
    np.testing.assert_allclose(ops.weight(r, re), re / r - 1.0, rtol=1e-15, atol=0)
    assert ops.weight(np.array([re]), re)[0] == 0.0  # zero AT r_e (strict r < r_e)
    assert np.all(ops.weight(np.linspace(1.0, 3.0, 50) * re, re) == 0.0)
    # continuous at r_e: just below it w ≈ 1e-12, no jump
    assert 0.0 < ops.weight(np.array([re * (1 - 1e-12)]), re)[0] < 1e-11


def test_pnd_at_a_shorter_radius_is_the_sum_of_its_weights():
    """ops.pnd_at (one compiled pass) gives pairs.sum_i(weight(r, R)) bit for bit, R below
    the list's r_e (the free-surface test's own pnd), on a perturbed lattice."""
    rng = np.random.default_rng(4)
    g = np.stack(np.meshgrid(np.arange(12), np.arange(12)), -1).reshape(-1, 2) * L0
    g = g + rng.uniform(-0.2, 0.2, g.shape) * L0
    pairs = PairList(g, len(g), 3.2 * L0).at(g, 3.1 * L0)
    for radius in (2.1 * L0, 3.1 * L0):
        got = ops.pnd_at(pairs, radius)
        assert np.array_equal(got, pairs.sum_i(ops.weight(pairs.r, radius)))
    assert ops.pnd_at(pairs, 2.1 * L0).max() < ops.pnd_at(pairs, 3.1 * L0).max()  # the radius is used


# --------------------------------------------------------------------------------------
# 1. pnd and the reference constants
# --------------------------------------------------------------------------------------
def test_pnd_interior_equals_n0(ref, regular):
    _, pairs, inner = regular
    n_i = ops.pnd(pairs)[inner]
    # 12 positive terms of size ≤ 1.1: summation round-off ~1e-15 relative
    np.testing.assert_allclose(n_i, ref.n0, rtol=RTOL, atol=0)
    counts = np.bincount(pairs.i, minlength=pairs.n_own)[inner]
    assert np.all(counts == ref.count0)


def test_reference_matches_brute_force(ref):
    pos, idx = make_lattice()
    centre = np.flatnonzero((idx[:, 0] == N // 2) & (idx[:, 1] == N // 2))[0]
    re = RATIO * L0
    n0 = lam_num = hl = 0.0
    count = 0
    for k in range(len(pos)):
        if k == centre:
            continue
        r = float(np.hypot(*(pos[k] - pos[centre])))
        if r < re:
            w = re / r - 1.0
            n0 += w
            lam_num += r * r * w
            hl += 3.0 * re / r
            count += 1
    # different summation order and positions l0·k instead of offsets: round-off only
    assert count == ref.count0 == 12
    assert ref.n0 == pytest.approx(n0, rel=RTOL)
    assert ref.lam == pytest.approx(lam_num / n0, rel=RTOL)
    assert ref.hl_sum == pytest.approx(hl, rel=RTOL)
    # closed form at r_e = 2.1 l0: neighbours at l0 (4), √2 l0 (4), 2 l0 (4)
    n0_closed = 4 * (2.1 - 1) + 4 * (2.1 / np.sqrt(2) - 1) + 4 * (2.1 / 2 - 1)
    assert ref.n0 == pytest.approx(n0_closed, rel=RTOL)


def test_reference_ns0_is_top_row_pnd(ref):
    """n_s0: pnd of a top-row particle of a fluid lattice (neighbours at iy ≤ 0 only)."""
    pos, idx = make_lattice()
    pairs = all_pairs(pos, ref.re)
    top = np.flatnonzero((idx[:, 1] == N - 1) & (idx[:, 0] == N // 2))[0]
    assert ops.pnd(pairs)[top] == pytest.approx(ref.ns0, rel=RTOL)
    assert ref.ns0 / ref.n0 == pytest.approx(0.68, abs=0.01)  # docs/operators.md, n_s0


# --------------------------------------------------------------------------------------
# 2. gradients on a linear field
# --------------------------------------------------------------------------------------
def test_gradient_original_linear_exact_on_lattice(ref, regular):
    pos, pairs, inner = regular
    phi = linear(pos)
    g = ops.gradient_original(pairs, phi, phi_min(pairs, phi), ref)[inner]
    assert rel_err(g, GRAD).max() < RTOL


def test_gradient_original_linear_perturbed_error(ref, perturbed):
    """Not exact off the lattice: φ_i − φ̂_i ≈ |∇φ|·l0…2l0 multiplies (d/n0) Σ r⃗ w/r²,
    which no longer vanishes. Measured with seed 1: max relative error 0.944, mean 0.364
    (0.193 max without the φ̂ shift). Rigorous bound: |g| ≤ (d/n0)·Σ|φ_j − φ̂_i| w/r ≤
    (d/n0)·2r_e|∇φ|·Σ w/r, which is 6.4…9.1 |∇φ| on these neighbourhoods, so the relative
    error is ≤ 10.1. Asserted: the measured order of magnitude, 0.1 < max < 3 (a factor
    ~3 either side of 0.944) and 0.05 < mean < 1."""
    pos, pairs, inner = perturbed
    phi = linear(pos)
    err = rel_err(ops.gradient_original(pairs, phi, phi_min(pairs, phi), ref)[inner], GRAD)
    assert 0.1 < err.max() < 3.0
    assert 0.05 < err.mean() < 1.0


def test_gradient_cmps_printed_linear_vanishes_on_lattice(ref, regular, perturbed):
    """CMPS as printed (eq. 2.26, ``cmps_printed``, φ̂ = min over each particle's neighbourhood) is NOT a
    consistent gradient: on a lattice Σ_j (φ_j − φ̂_j) r⃗ w/r² gives ∇(φ − φ̂), and for a
    linear field in the interior φ̂ = φ − const, so the result is 0, not ∇φ.
    This documents what the operator gives (round-off zero); see the report."""
    pos, pairs, inner = regular
    phi = linear(pos)
    g = ops.gradient_cmps_printed(pairs, phi, phi_min(pairs, phi), ref)[inner]
    assert np.abs(g).max() < RTOL * np.linalg.norm(GRAD)
    # On the perturbed lattice the result is noise around zero, not ∇φ:
    pos, pairs, inner = perturbed
    phi = linear(pos)
    g = ops.gradient_cmps_printed(pairs, phi, phi_min(pairs, phi), ref)[inner]
    assert np.linalg.norm(g.mean(axis=0)) < 0.05 * np.linalg.norm(GRAD)  # measured 0.004


def test_gradient_cmps_linear_exact_on_lattice(ref, regular):
    """Consistent CMPS (one reference φ̌ = min φ for every pair): exact for a linear
    field in the interior of the lattice, as the original gradient is, and unchanged by
    a constant added to φ (φ̌ moves with it). Round-off: φ − φ̌ ≤ 0.6 here, as the
    Tanaka–Masunaga sum's 2φ_i ≤ 2.6 (see the module docstring); the shift by 10 adds
    10·2⁻⁵² ≈ 2e-15 to each φ − φ̌, 1e-13 relative after the 12-term cancellation."""
    pos, pairs, inner = regular
    phi = linear(pos)
    g = ops.gradient_cmps(pairs, phi, phi_min(pairs, phi), ref)
    assert rel_err(g[inner], GRAD).max() < RTOL
    shifted = ops.gradient_cmps(pairs, phi + 10.0, phi_min(pairs, phi + 10.0), ref)
    assert rel_err(shifted[inner], GRAD).max() < RTOL
    # while the Tanaka–Masunaga sum sees the constant at the lattice's edges:
    tm = ops.gradient_tanaka_masunaga(pairs, phi + 10.0, phi_min(pairs, phi + 10.0), ref)
    assert rel_err(tm[~inner], GRAD).max() > 1.0


@pytest.mark.parametrize("perturb", [0.1, 0.25])
def test_gradient_cmps_perturbed_is_its_two_error_terms(ref, perturb):
    """Off the lattice no antisymmetric pair sum with kernel weights is exact (operators
    docstring): consistent CMPS gives, for φ = a + b·r,
    2(φ_i − φ̌)·(d/n0)Σ_j r_ij⃗ w/r² + M_i b with M_i = (d/n0)Σ_j r_ij⃗⊗r_ij⃗ w/r².
    Checked to round-off (1e-10 of the terms' size), so a φ̂ read per neighbourhood or
    per rank would fail it; then M_i b is the moment error only, measured max relative
    0.19 at ±0.1 l0 and 0.66 at ±0.25 l0 (seed 1): asserted below 2× that, the order
    of magnitude. The first term dominates (measured max error 18 and 57 × |∇φ|)."""
    pos, idx = make_lattice(perturb=perturb)
    pairs = all_pairs(pos, ref.re)
    inner = interior(idx, ref.re)
    phi = linear(pos)
    g = ops.gradient_cmps(pairs, phi, phi_min(pairs, phi), ref)
    e = pairs.dx / pairs.r[:, None] ** 2 * pairs.w[:, None]
    s = D / ref.n0 * pairs.sum_i(e)
    m = np.zeros((pairs.n_own, 2, 2))
    for a in range(2):
        for b in range(2):
            m[:, a, b] = D / ref.n0 * pairs.sum_i(e[:, a] * pairs.dx[:, b])
    moment = m @ GRAD
    predicted = 2.0 * (phi - phi.min())[:, None] * s + moment
    scale = np.abs(2.0 * (phi - phi.min())[:, None] * s).max() + np.abs(moment).max()
    np.testing.assert_allclose(g, predicted, rtol=0, atol=RTOL * scale)
    bound = {0.1: 0.4, 0.25: 1.3}[perturb]
    assert rel_err(moment[inner], GRAD).max() < bound
    assert rel_err(g[inner], GRAD).max() > 1.0  # not exact: the Σ r⃗ w/r² term


def test_gradient_tanaka_masunaga_linear_exact_on_lattice(ref, regular):
    pos, pairs, inner = regular
    phi = linear(pos)
    g = ops.gradient_tanaka_masunaga(pairs, phi, phi_min(pairs, phi), ref)[inner]
    # the 2φ_i Σ r⃗ w/r² term cancels only to round-off of 2|φ_i|/l0 per term: 1e-10 holds
    assert rel_err(g, GRAD).max() < RTOL


@pytest.mark.parametrize("which", ["regular", "perturbed"])
def test_gradient_gc_linear_exact(ref, regular, perturbed, which):
    """GC is exact for linear fields wherever C_i exists, on any arrangement."""
    pos, pairs, inner = regular if which == "regular" else perturbed
    phi = linear(pos)
    c, ok, _ = ops.gc_matrix(pairs)
    assert ok[inner].all()  # full neighbourhoods: well conditioned
    g = ops.gradient_gc(pairs, phi, phi_min(pairs, phi), ref)
    # C_i has condition number ≤ 1.3 (interior) and ≤ 2.3 (anywhere ok) on the perturbed
    # lattice, so round-off is not amplified
    assert rel_err(g[inner], GRAD).max() < RTOL
    # and at every well-conditioned particle, edges and corners included
    assert rel_err(g[ok], GRAD).max() < RTOL


# --------------------------------------------------------------------------------------
# 3. GC as printed: off by d on the lattice
# --------------------------------------------------------------------------------------
def test_gradient_gc_printed_is_d_times_exact_on_lattice(ref, regular, perturbed):
    pos, pairs, inner = regular
    phi = linear(pos)
    c, _, _ = ops.gc_matrix(pairs)
    # on the lattice Σ w e⊗e / Σ w = I/d, so C_i = d·I (round-off)
    np.testing.assert_allclose(c[inner], np.broadcast_to(D * np.eye(2), c[inner].shape), rtol=0, atol=RTOL * D)
    g = ops.gradient_gc_printed(pairs, phi, phi_min(pairs, phi), ref)[inner]
    # (d/n0)Σ(φ_i+φ_j) r⃗ w/r² = ∇φ on the lattice, then × C_i = d·I: d·∇φ
    assert rel_err(g, D * GRAD).max() < RTOL
    # Off the lattice it also depends on the constant a (φ_i+φ_j, not φ_j−φ_i): measured
    # max relative error 1.6e2 at a = 1.3; it is not a gradient there at all.
    pos, pairs, inner = perturbed
    phi = linear(pos)
    g = ops.gradient_gc_printed(pairs, phi, phi_min(pairs, phi), ref)[inner]
    assert rel_err(g, GRAD).max() > 1.0


# --------------------------------------------------------------------------------------
# 4. antisymmetry (momentum conservation) on a random cloud
# --------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def cloud(ref):
    rng = np.random.default_rng(7)
    pos = rng.uniform(0.0, 0.15, size=(300, 2))  # ≈ 1.3 particles per l0²
    pairs = all_pairs(pos, ref.re)
    phi = rng.uniform(0.0, 1.0, len(pos)) + 5.0  # random, with a pressure-like offset
    return pos, pairs, phi


@pytest.mark.parametrize("name", ["cmps", "cmps_printed", "tanaka_masunaga"])
def test_gradient_antisymmetric_pair_forces(ref, cloud, name):
    _, pairs, phi = cloud
    g = ops.GRADIENTS[name](pairs, phi, phi_min(pairs, phi), ref)
    total = np.linalg.norm(g.sum(axis=0))
    scale = np.linalg.norm(g, axis=1).sum()
    # pair terms cancel exactly in exact arithmetic; ~4900 pair terms summed: round-off
    # ≲ 1e-15·√N·scale. Measured ~1e-17 relative; 1e-12 leaves margin.
    assert total < 1e-12 * scale


def test_gradient_original_not_antisymmetric(ref, cloud):
    """The check can fail: the original gradient's pair terms (φ_j − φ̂_i) are not
    symmetric, so Σ_i ∇φ_i is O(1e-2) of Σ|∇φ_i| (measured 2.4e-2 relative on this cloud)."""
    _, pairs, phi = cloud
    g = ops.gradient_original(pairs, phi, phi_min(pairs, phi), ref)
    total = np.linalg.norm(g.sum(axis=0))
    scale = np.linalg.norm(g, axis=1).sum()
    assert total > 1e-4 * scale  # 1e8 × the round-off level of the conserving forms


# --------------------------------------------------------------------------------------
# 5. divergence
# --------------------------------------------------------------------------------------
def test_divergence_linear_velocity_gives_trace(ref, regular):
    pos, pairs, inner = regular
    u = pos @ AMAT.T
    dv = ops.divergence(pairs, u, ref)[inner]
    np.testing.assert_allclose(dv, np.trace(AMAT), rtol=RTOL, atol=0)


# --------------------------------------------------------------------------------------
# 6. Laplacians
# --------------------------------------------------------------------------------------
def test_laplacians_quadratic(ref, regular):
    pos, pairs, inner = regular
    q = pos[:, 0] ** 2 + pos[:, 1] ** 2

    def lap(name):
        return ops.apply_laplacian(pairs, ops.LAPLACIANS[name](pairs, ref), q)[inner]

    # original: (2d/(λ n0)) Σ w r² = 2d = 4 exactly (the linear part 2 r_i·r⃗ cancels)
    np.testing.assert_allclose(lap("original"), 4.0, rtol=RTOL, atol=0)
    hl = lap("high_order")
    # published Khayyer–Gotoh form: Σ 3r_e/r / n0 = 8.5048 on this lattice (docs/operators.md)
    np.testing.assert_allclose(hl, 8.50, rtol=0, atol=0.01)
    np.testing.assert_allclose(hl, ref.hl_sum / ref.n0, rtol=RTOL, atol=0)
    np.testing.assert_allclose(lap("high_order_renormalised"), 4.0, rtol=RTOL, atol=0)


# entries that need a longer pair list (lsmps: r_e ≥ 3.1 l0) are tested in their own files
@pytest.mark.parametrize("name", sorted(k for k, f in ops.LAPLACIANS.items()
                                        if getattr(f, "min_radius_ratio", 0.0) <= RATIO))
def test_laplacians_linear_zero(ref, regular, name):
    pos, pairs, inner = regular
    phi = linear(pos)
    lap = ops.apply_laplacian(pairs, ops.LAPLACIANS[name](pairs, ref), phi)[inner]
    # exact value 0; the individual terms a_ij φ_ij are ~|∇φ|/l0 (≈ 200 here), so
    # round-off is measured against that scale
    assert np.abs(lap).max() < RTOL * np.linalg.norm(GRAD) / L0


# --------------------------------------------------------------------------------------
# 7. Dn/Dt against the derivative of the discrete pnd
# --------------------------------------------------------------------------------------
def test_pnd_rate_matches_finite_difference(ref):
    pos, idx = make_lattice(perturb=0.1, seed=SEED)
    re = ref.re
    rng = np.random.default_rng(SEED + 200)
    u = rng.uniform(-1.0, 1.0, pos.shape)  # m/s
    delta = 1e-7 * L0 / np.linalg.norm(u, axis=1).max()  # largest displacement 1e-7 l0
    plist = PairList(pos, len(pos), re + 0.01 * L0)  # complete at r and at r + δu
    p0, p1 = plist.at(pos, re), plist.at(pos + delta * u, re)
    rate = ops.pnd_rate(p0, u, re)
    fd = (ops.pnd(p1) - ops.pnd(p0)) / delta

    # w has a kink at r_e: leave out particles with a candidate pair within 1e-3 l0 of it
    rc = np.linalg.norm(pos[plist.j] - pos[plist.i], axis=1)
    near = np.abs(rc - re) < 1e-3 * L0
    keep = np.ones(len(pos), bool)
    keep[plist.i[near]] = False
    keep &= interior(idx, re)
    if keep.sum() < 50:
        pytest.skip("too few particles away from the r_e kink")

    # forward difference: truncation ≈ (δ/2)|d²n/dt²| ~ (δ|u|/l0)·O(10)·|Dn/Dt| ≈ 1e-6
    # relative; round-off ≈ 1e-16·n0/δ ≈ 1e-6 absolute against |Dn/Dt| ~ 1e2…1e3.
    # Measured 1.6e-7 relative to max|Dn/Dt| (159 particles kept); 1e-5 is a 10× margin
    # on the estimate.
    scale = np.abs(rate[keep]).max()
    assert np.abs(rate - fd)[keep].max() < 1e-5 * scale
