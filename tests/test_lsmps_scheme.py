"""The least-squares scheme beyond its operators (issue 16): ``scheme.preset: lsmps``.

1. Preset resolution (mps_petsc.presets): the file's preset fills what nothing
   writes; keys beside it win; a command-line preset replaces the file's values of
   its keys; ``original`` is today's default scheme; one-line refusals (short reach,
   CG for a non-symmetric Laplacian).
2. The non-symmetric PPE (mps_petsc.ppe, symmetric=False): assembled from the
   least-squares rows of a perturbed lattice, it is not symmetric, and GMRES +
   BoomerAMG returns a manufactured solution to the solver's tolerance.
3. The source divergence_relaxed (mps_petsc.sources): sign and τ.
4. The still tank (cases/hydrostatic.yaml, l0 = 10 mm, walls and dummies with the
   extrapolated rows of mps_petsc.lsmps_walls, the first-order gradient in the surface
   band) with the preset: 2 s, drift and bottom pressure.
5. The preset on 1 and 3 ranks, and restart.
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from conftest import CASES, run_program
from mps_petsc import lsmps, operators as ops, presets
from mps_petsc.config import load_case
from mps_petsc.errors import CaseError
from mps_petsc.geometry import square_lattice
from mps_petsc.neighbours import PairList
from mps_petsc.sources import SOURCES, SourceState

HYDRO = CASES / "hydrostatic.yaml"


# --------------------------------------------------------------------------------------
# 1. Preset resolution
# --------------------------------------------------------------------------------------
def case_file(tmp_path, scheme: dict, **top):
    """cases/hydrostatic.yaml with its scheme section replaced by ``scheme`` (and
    its solver section by ``top['solver']`` if given)."""
    data = yaml.safe_load(HYDRO.read_text())
    data["scheme"] = scheme
    data.update(top)
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_preset_in_the_file_fills_what_is_not_written(tmp_path):
    """The preset in the file: every key it lists takes the preset's value unless the
    file (or the command line) writes it."""
    path = case_file(tmp_path, {"preset": "lsmps", "viscosity": "original"}, solver={})
    data = yaml.safe_load(path.read_text())
    del data["particles"]["radius_ratio"]
    path.write_text(yaml.safe_dump(data))
    case = load_case(str(path), ["output.dir=/tmp/unused"])
    s = case["scheme"]
    assert (s["gradient"], s["laplacian"], s["source"]) == ("lsmps", "lsmps", "divergence_relaxed")
    assert s["viscosity"] == "original"  # written beside the preset: it wins
    assert case["particles"]["radius_ratio"] == 3.1
    assert case["solver"]["ksp_type"] == "gmres" and s["wall_condition"] == "extrapolated"
    assert s["collision"]["distance"] == 0.5 and s["collision"]["restitution"] == 0.2  # the preset's, the default
    assert s["wall_normal_velocity"] == "full" and s["row_sum_min"] == 0.25
    # the file's own radius_ratio (2.1) beside the preset wins, and is refused in one line
    path = case_file(tmp_path, {"preset": "lsmps"}, solver={})
    with pytest.raises(CaseError) as err:
        load_case(str(path), ["output.dir=/tmp/unused"])
    assert err.value.key == "particles.radius_ratio"


def test_preset_on_the_command_line_replaces_the_files_keys():
    """hydrostatic.yaml writes the original scheme and CG; scheme.preset=lsmps on the
    command line replaces them, and a later override still wins over the preset."""
    case = load_case(str(HYDRO), ["scheme.preset=lsmps", "scheme.viscosity=original", "output.dir=/tmp/u"])
    s = case["scheme"]
    assert s["preset"] == "lsmps" and s["gradient"] == "lsmps" and s["viscosity"] == "original"
    assert case["particles"]["radius_ratio"] == 3.1 and case["solver"]["ksp_type"] == "gmres"
    assert s["source_params"]["relaxation_time"] == pytest.approx(10 * case["time"]["dt"])  # τ = 10 Δt


def test_preset_keeps_its_collision_against_walls():
    """cases/dam_break.yaml sets the collision against walls at 0.7 l0 for the original
    scheme; the preset's figures were measured at its 0.5 l0 for every pair, and with
    0.7 it stopped at 0.331 s at 12 mm (pnd collapse, measured): on the command line
    the preset puts its own value (null: the pairs' distance) back."""
    shipped = load_case(str(DAM), ["output.dir=/tmp/u"])
    assert shipped["scheme"]["collision"]["solid_distance"] == 0.7
    case = load_case(str(DAM), ["scheme.preset=lsmps", "output.dir=/tmp/u"])
    assert case["scheme"]["collision"]["solid_distance"] is None
    assert case["scheme"]["collision"]["distance"] == 0.5


def test_original_preset_is_the_default_scheme(tmp_path):
    """A file that writes no scheme key: with ``preset: original`` (in it or on the
    command line) it resolves to the same case as without."""
    plain = load_case(str(case_file(tmp_path, {})), ["output.dir=/tmp/u"])
    assert plain["scheme"]["preset"] == "original"
    cli = load_case(str(case_file(tmp_path, {})), ["scheme.preset=original", "output.dir=/tmp/u"])
    named = load_case(str(case_file(tmp_path, {"preset": "original"})), ["output.dir=/tmp/u"])
    assert cli == plain and named == plain


@pytest.mark.parametrize("overrides,key", [
    (["scheme.gradient=lsmps"], "particles.radius_ratio"),  # r_e = 2.1 l0 < the fit's 3.1 l0
    (["scheme.preset=lsmps", "particles.radius_ratio=2.5"], "particles.radius_ratio"),
    (["scheme.preset=lsmps", "solver.ksp_type=cg"], "solver.ksp_type"),  # not symmetric
    # the original Laplacian, but wall rows extrapolated from the fluid: not symmetric either
    (["scheme.wall_condition=extrapolated", "particles.radius_ratio=3.1", "solver.ksp_type=cg"], "solver.ksp_type"),
    (["scheme.preset=lsmp"], "scheme.preset"),
    (["scheme.wall_divergence=normal"], "scheme.wall_divergence"),  # the thesis's wall rows have no ū*
    (["diagnostics.ppe_rows=true"], "diagnostics.ppe_rows"),  # counts least-squares rows: there are none
    (["scheme.row_gain_max=2"], "scheme.row_gain_max"),  # bounds least-squares rows
    (["scheme.preset=lsmps", "scheme.row_gain_max=0.5"], "scheme.row_gain_max"),  # a gain is >= 1
    (["scheme.surface_gradient_rcond=1e-3"], "scheme.surface_gradient_rcond"),  # no first-order gradient here
    (["scheme.wall_velocity_support=0.25"], "scheme.wall_velocity_support"),  # no normal-velocity term here
])
def test_refusals_are_one_line(overrides, key):
    with pytest.raises(CaseError) as err:
        load_case(str(HYDRO), overrides + ["output.dir=/tmp/u"])
    assert err.value.key == key and "\n" not in str(err.value)


def test_cli_refuses_cg_for_the_lsmps_ppe_in_one_line(tmp_path):
    """-ppe_ksp_type cg on the command line (the case's is refused at validation):
    the run stops before its first step with one line naming the option."""
    proc = run_program([HYDRO, "scheme.preset=lsmps", "time.max_steps=1", f"output.dir={tmp_path}/o",
                        "-ppe_ksp_type", "cg"], timeout=120)
    assert proc.returncode == 3, proc.stderr[-2000:]
    lines = [ln for ln in proc.stderr.splitlines() if "mps_petsc: simulation failed" in ln]
    assert len(lines) == 1 and "-ppe_ksp_type cg needs a symmetric matrix" in lines[0], proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr


# --------------------------------------------------------------------------------------
# 2. The non-symmetric PPE
# --------------------------------------------------------------------------------------
def test_wall_divergence_normal_takes_the_walls_normal_velocity():
    """scheme.wall_divergence: normal gives a wall row ū* with its normal part replaced
    by (u_w + Δt g)·m (lsmps_walls.divergence_velocity): a floor under fluid at rest
    after the prediction (ū* = Δt g) reads ū* unchanged, so the hydrostatic part is
    not imposed twice; a body face moving at U = 1 into the fluid, whose mean there
    moves at 0.6 with 0.2 along the face, reads (1, 0.2); fluid rows keep their u*."""
    from mps_petsc.lsmps_walls import FluidSide, divergence_velocity

    g, dt = np.array([0.0, -9.81]), 1e-3
    rows = np.array([True, True, False])
    m = np.array([[0.0, 1.0], [1.0, 0.0], [0.0, 0.0]])  # floor (normal up), face (normal +x), fluid
    u_bar = np.array([[0.0, -9.81e-3], [0.6, 0.2], [0.0, 0.0]])
    velocity = np.array([[0.0, 0.0], [1.0, 0.0], [0.3, -0.1]])  # the floor's, the body's, a fluid u*
    side = FluidSide(rows, m, u_bar)
    no_gravity = divergence_velocity(side, velocity, 3, "normal", (0.0, 0.0), dt)
    assert no_gravity[1] == pytest.approx([1.0, 0.2]) and no_gravity[2] == pytest.approx([0.3, -0.1])
    at_rest = divergence_velocity(side, velocity, 3, "normal", g, dt)
    assert at_rest[0] == pytest.approx(u_bar[0], abs=1e-15)  # round-off of 9.81e-3
    assert (divergence_velocity(side, velocity, 3) == np.where(rows[:, None], u_bar, velocity)).all()


def test_wall_velocity_support_weights_the_normal_velocity_term():
    """scheme.wall_velocity_support f (lsmps_walls.extrapolated_rows): the normal-velocity
    term's weights are w_wj / max(Σ_k w_wk, f n0). Two floor particles (normal +y): A
    with one fluid neighbour 3.05 l0 above it moving down at 3.8 m/s (the lone splash
    particle of the 1.5 mm dam break, docs/results/dam_break_band.md), B with a full
    fluid support (Σw > f n0). Without the key A's term is (ρ/Δt) v m·(x_w − x_j) with
    ω = 1 whatever w is; with it A's term is scaled by w / (f n0); B's is unchanged.
    The hydrostatic part (ρ g·dx) keeps ω = w/Σw in both."""
    from mps_petsc.lsmps_walls import FluidSide, extrapolated_rows
    from mps_petsc.neighbours import Pairs
    from mps_petsc.operators import Reference, weight
    from mps_petsc.particles import FLUID, WALL

    l0, rho, dt = 1.5e-3, 1000.0, 3.3e-5
    ref = Reference.from_lattice(l0, 3.1)
    g = np.array([0.0, -9.81])
    # particles: 0 = A, 1 = B (walls, owned), 2 = A's splash particle, 3.. = B's fluid
    b_dx = [(x * l0, y * l0) for x in (-2, -1, 0, 1, 2) for y in (1, 2, 3) if np.hypot(x, y) < 3.1]
    dx = np.array([(0.0, 3.05 * l0)] + b_dx)
    i = np.array([0] + [1] * len(b_dx))
    j = np.array([2] + list(range(3, 3 + len(b_dx))))
    r = np.hypot(dx[:, 0], dx[:, 1])
    pairs = Pairs(i, j, dx, r, weight(r, ref.re), 2)
    kind = np.array([WALL, WALL] + [FLUID] * (1 + len(b_dx)))
    velocity = np.zeros((kind.size, 2))
    velocity[2:, 1] = -3.8
    side = FluidSide(np.array([True, True]), np.array([[0.0, 1.0], [0.0, 1.0]]), np.zeros((2, 2)))
    coef, source = np.zeros(i.size), np.zeros(2)
    dirichlet = np.zeros(kind.size, dtype=bool)

    def rows(f):
        return extrapolated_rows(pairs, coef, source, kind, dirichlet, g, rho, 1.0, False, "full", side,
                                 velocity, dt, f * ref.n0)[1]

    v = -3.8 - dt * g[1]  # (u*_j − u_w − Δt g)·m
    hydro_a = rho * g[1] * 3.05 * l0
    w_b = pairs.w[1:]
    hydro_b = rho * g[1] * (w_b * dx[1:, 1]).sum() / w_b.sum()
    term_b = rho / dt * v * (w_b * dx[1:, 1]).sum() / w_b.sum()
    f = 0.25
    assert w_b.sum() > f * ref.n0  # B has a full support: the key leaves its row alone
    plain, supported = rows(0.0), rows(f)
    # s_w = k [ρ Σ ω g·dx + (ρ/Δt) Σ ω' v m·dx], dx = x_j − x_w; round-off of sums of ~10 terms
    assert plain[0] == pytest.approx(hydro_a + rho / dt * v * 3.05 * l0, rel=1e-12)
    assert supported[0] == pytest.approx(hydro_a + rho / dt * v * 3.05 * l0 * pairs.w[0] / (f * ref.n0), rel=1e-12)
    assert plain[1] == pytest.approx(hydro_b + term_b, rel=1e-12) and supported[1] == plain[1]
    # the lone particle's term falls by w(3.05 l0)/(f n0): over a hundredfold here
    assert abs(supported[0] - hydro_a) < 1e-2 * abs(plain[0] - hydro_a)


def test_gap_wall_term_holds_only_fluid_that_would_close_its_gap():
    """``scheme.wall_normal_velocity: gap`` (and ``near``, below): a fluid neighbour's approach speed enters the
    wall row only beyond what its gap to the wall less l0/2 allows within the step,
    e_j = min(v_j + max(m·(x_j − x_w) − l0/2, 0)/Δt, 0). One wall particle on the floor
    (m = +y) with three fluid neighbours, at heights 0.6, 1 and 2 l0 straight above and
    beside it, all moving down at 5 m/s: at Δt = 1e-4 s and l0 = 1 mm the gaps allow
    1, 5 and 15 m/s, so only the nearest is held, by its 4 m/s excess. At rest, and
    where every gap allows the approach, the row is the hydrostatic one (``none``) to
    the bit: the term adds exactly 0 there."""
    from mps_petsc.lsmps_walls import GAP_CLEARANCE, NEAR_REACH, FluidSide, extrapolated_rows
    from mps_petsc.neighbours import Pairs
    from mps_petsc.operators import Reference, weight
    from mps_petsc.particles import FLUID, WALL

    l0, rho, dt = 1e-3, 1000.0, 1e-4
    ref = Reference.from_lattice(l0, 3.1)
    g = np.array([0.0, -9.81])
    dx = np.array([(0.0, 0.6 * l0), (-1.0 * l0, 1.0 * l0), (1.5 * l0, 2.0 * l0)])
    r = np.hypot(dx[:, 0], dx[:, 1])
    pairs = Pairs(np.zeros(3, int), np.arange(1, 4), dx, r, weight(r, ref.re), 1)
    kind = np.array([WALL, FLUID, FLUID, FLUID])
    side = FluidSide(np.array([True]), np.array([[0.0, 1.0]]), np.zeros((1, 2)))
    coef, source, dirichlet = np.zeros(3), np.zeros(1), np.zeros(4, dtype=bool)

    def row(mode, velocity):
        return extrapolated_rows(pairs, coef, source, kind, dirichlet, g, rho, 1.0, False, mode, side,
                                 velocity, dt, 0.0, l0)[1][0]

    still = np.zeros((4, 2))
    falling = still.copy()
    falling[1:, 1] = -5.0
    hydrostatic = row("none", still)
    assert row("gap", still) == hydrostatic and row("gap", falling / 5.0) == hydrostatic  # 1 m/s: every gap allows it
    omega = pairs.w / pairs.w.sum()
    d = dx[:, 1]
    v = -5.0 - dt * g[1]  # (u*_j − u_w − Δt g)·m
    excess = np.minimum(v + np.maximum(d - GAP_CLEARANCE * l0, 0.0) / dt, 0.0)
    assert excess[0] < 0 and excess[1] == 0 and excess[2] == 0
    # s_w = ρ Σ ω g·dx + (ρ/Δt) Σ ω e m·dx; round-off of three-term sums
    assert row("gap", falling) == pytest.approx(hydrostatic + rho / dt * (omega * excess * d).sum(), rel=1e-12)
    # the full term holds all three by their whole 5 m/s: |e_j| <= |v_j|, strictly for the two further ones
    full = row("full", falling)
    assert full == pytest.approx(hydrostatic + rho / dt * (omega * v * d).sum(), rel=1e-12)
    assert abs(row("gap", falling) - hydrostatic) < abs(full - hydrostatic)
    # ``near``: the full v_j of the neighbours within NEAR_REACH l0 of the wall (0.6 and 1 l0), none above
    near = (d <= NEAR_REACH * l0) * v
    assert near[0] == v and near[1] == v and near[2] == 0
    assert row("near", falling) == pytest.approx(hydrostatic + rho / dt * (omega * near * d).sum(), rel=1e-12)
    predicted = still.copy()
    predicted[1:] = dt * g  # u* of fluid at rest: the prediction's Δt g, which v_j takes out
    assert row("near", predicted) == pytest.approx(hydrostatic, rel=1e-12)


def test_nonsymmetric_ppe_solves_a_manufactured_problem():
    """A 24×24 lattice perturbed by ±0.2 l0, r_e = 3.1 l0, least-squares rows; the
    outer three rings Dirichlet (P = 0, columns eliminated). P_exact = x² + y² − c
    inside (with P = 0 on the rings), s_i = Σ_j c_ij (P_exact,j − P_exact,i): the
    PPE's solution must be P_exact. Bound: GMRES stops at rtol 1e-12 of the
    preconditioned residual; the error is at most κ of that, and κ of this 500-row
    Laplacian is ~1e3 (h⁻² over the box), so 1e-8 of max|P| is a margin of ~10 above
    round-off and 1e4 below a wrong row (an O(1) error). The rows are checked to be
    non-symmetric first (a symmetric assembly would make the test moot)."""
    from petsc4py import PETSc

    from mps_petsc.ppe import CSRRows, assemble

    l0, n = 0.01, 24
    ref = ops.Reference.from_lattice(l0, lsmps.RADIUS_RATIO)
    pos, idx = square_lattice(n, l0, 0.2, 3)
    pairs = PairList(pos, len(pos), 1.05 * ref.re).at(pos, ref.re)
    coef = lsmps.laplacian(pairs, ref)
    ring = np.any((idx < 3) | (idx > n - 4), axis=1)
    x, y = pos[:, 0], pos[:, 1]
    p_exact = np.where(ring, 0.0, x**2 + y**2 - 0.1)
    source = pairs.sum_i(coef * (p_exact[pairs.j] - p_exact[pairs.i]))
    unknown = np.ones(len(pos), bool)
    rows = np.arange(len(pos))
    system = assemble(pairs, coef, source, unknown, ring, rows, len(pos), diagonal=2.0 * ops.DIM / ref.lam,
                      symmetric=False)
    a = system.to_scipy().toarray()
    off = np.abs(a - np.diag(np.diag(a))).max()
    asym = np.abs(a - a.T).max()
    print(f"max |A − Aᵀ| = {asym:.3g}, max |off-diagonal| = {off:.3g}")
    assert asym > 0.1 * off  # not symmetric: c_ij ≠ c_ji by O(1) of the entries, not round-off
    A = CSRRows.matrix(system, PETSc.COMM_SELF)
    assert not A.isSymmetric(1e-8)
    ksp = PETSc.KSP().create(PETSc.COMM_SELF)
    ksp.setOperators(A)
    ksp.setType("gmres")
    ksp.getPC().setType("hypre" if PETSc.Sys.hasExternalPackage("hypre") else "gamg")
    ksp.setTolerances(rtol=1e-12, atol=0.0, max_it=500)
    b, sol = A.createVecRight(), A.createVecRight()
    b.setArray(system.rhs)
    ksp.solve(b, sol)
    assert ksp.getConvergedReason() > 0
    err = np.abs(sol.getArray() - p_exact).max()
    print(f"non-symmetric PPE: {ksp.getIterationNumber()} GMRES iterations, max error {err:.2e}")
    assert err < 1e-8 * np.abs(p_exact).max()


# --------------------------------------------------------------------------------------
# 3. The source
# --------------------------------------------------------------------------------------
def test_divergence_relaxed_sign_and_tau():
    """s = (ρ/Δt)(∇·u* − e/τ), e = (n^k − n0)/n0 where > 0 (times ``expansion`` where
    < 0): converging flow and compression give s < 0 (P > 0, docs/sources.md);
    expansion is left alone by default; the correction's velocity (Δt/ρ)·s·l0 does not
    change with Δt at a fixed τ."""
    src = SOURCES["divergence_relaxed"]({"relaxation_time": 0.01, "relaxation_steps": 10.0, "expansion": 0.0,
                                         "correction": 1.0})
    n0 = 10.0
    n_k = np.array([10.0, 10.1, 9.9, 10.0])
    div = np.array([0.0, 0.0, 0.0, -1.0])

    def rhs(dt, n=n_k):
        return src.rhs(SourceState(n_star=n, dndt_star=None, n0=n0, dt=dt, density=1000.0, n_k=n,
                                   div_star=div))

    s = rhs(1e-3)
    assert s[0] == 0.0 and s[1] < 0 and s[2] == 0.0 and s[3] < 0
    assert s[1] == pytest.approx(-1000.0 / 1e-3 * 0.01 / 0.01)
    # the density correction's velocity Δt s / ρ (times a length) is Δt-independent
    assert 1e-3 * rhs(1e-3)[1] == pytest.approx(1e-4 * rhs(1e-4)[1], rel=1e-12)


# --------------------------------------------------------------------------------------
# Shifting (mps_petsc.shifting)
# --------------------------------------------------------------------------------------
def test_shifting_displacement():
    """∇C vanishes on the interior of a regular lattice (no shift there, to round-off
    of sums of ~28 terms of size 1/l0: 1e-10/l0); elsewhere δr = −D∇C with
    D = A l0|u|Δt + B l0²; at a surface particle the normal part (along ∇C) is gone;
    |δr| is capped at max·l0."""
    from mps_petsc import shifting

    l0 = 0.01
    ref = ops.Reference.from_lattice(l0, lsmps.RADIUS_RATIO)
    pos, idx = square_lattice(16, l0)
    pairs = PairList(pos, len(pos), 1.05 * ref.re).at(pos, ref.re)
    grad_c = shifting.concentration_gradient(pairs, ref.n0, len(pos))
    inner = np.all((idx >= 4) & (idx <= 11), axis=1)
    assert np.abs(grad_c[inner]).max() < 1e-10 / l0
    top = idx[:, 1] == 15
    assert np.all(grad_c[top][:, 1] < 0)  # C falls towards the free edge: ∇C points inwards
    params = {"coefficient": 2.0, "constant": 0.0, "max": 0.1}
    g = np.array([[3.0, -4.0], [3.0, -4.0], [3000.0, 0.0]])  # 1/m
    speed, dt = np.array([1.0, 1.0, 1.0]), 1e-3
    surface = np.array([False, True, False])
    dr = shifting.displacement(g, speed, dt, l0, params, surface, np.ones(3, bool))
    np.testing.assert_allclose(dr[0], -2.0 * l0 * 1.0 * dt * g[0], rtol=1e-12)
    # no normal part at the surface (n̂ from the same ∇C: no shift at all, to round-off)
    assert np.abs(dr[1]).max() < 1e-12 * np.hypot(*dr[0])
    assert np.hypot(*dr[2]) == pytest.approx(0.1 * l0, rel=1e-12)  # capped
    none = shifting.displacement(g, speed, dt, l0, params, surface, np.zeros(3, bool))
    assert not none.any()


def test_shifting_fit_over_the_original_schemes_reach_is_exact_for_quadratics():
    """Shifting corrects u by (δr·∇)u with the 5-term fit; under the original scheme
    the pair list reaches only r_e = 2.1 l0, so the fit is taken over r_e (module
    timestep, _shift). On a lattice perturbed by ±0.2 l0 the fit over 2.1 l0 still
    has 8+ neighbours for its 5 terms in the interior and gives the gradient of a
    quadratic to round-off (1e-9 against O(1) values: the moment matrices' condition
    at this radius is ~1e4 larger than at 3.1 l0)."""
    l0 = 0.01
    ref = ops.Reference.from_lattice(l0, 2.1)
    pos, idx = square_lattice(14, l0, 0.2, 3)
    pairs = PairList(pos, len(pos), 1.05 * ref.re).at(pos, ref.re)
    with pytest.raises(CaseError):  # the default 3.1 l0 is out of this list's reach
        lsmps.fit_for(pairs, ref)
    fit = lsmps.fit_for(pairs, ref, radius=ref.re)
    x, y = pos[:, 0] / l0, pos[:, 1] / l0
    grad = fit.gradient(x * x - 3.0 * x * y + 0.5 * y * y + 2.0 * x)
    exact = np.stack([2 * x - 3 * y + 2.0, -3 * x + y], axis=1) / l0
    inner = np.all((idx >= 3) & (idx <= 10), axis=1)
    assert np.abs(l0 * (grad[inner] - exact[inner])).max() < 1e-9


def test_shifting_runs_with_the_original_scheme(tmp_path):
    """`scheme.shifting.enabled=true` beside the original operators (r_e = 2.1 l0):
    SPHERIC Test 6 at D/l0 = 10 for 20 steps runs, and the fluid moves differently
    from the same run without shifting (the shift is applied: by 20 steps the square's
    start-up has made |u| > 0 and ∇C ≠ 0 beside it), by no more than the cap of
    0.1 l0 per step times the steps."""
    from mps_petsc import load

    case = CASES / "spheric_test6_re100.yaml"
    outs = {}
    for on in (False, True):
        out = tmp_path / f"shift_{on}"
        proc = run_program([case, "particles.spacing=0.1", "time.max_steps=20", "output.every=0.2",
                            f"scheme.shifting.enabled={str(on).lower()}", f"output.dir={out}"], timeout=300)
        assert proc.returncode == 0, proc.stderr[-3000:]
        outs[on] = load(out).snapshot(-1)
    a, b = outs[False], outs[True]
    order_a, order_b = np.argsort(a["id"]), np.argsort(b["id"])
    moved = np.hypot(*(a["position"][order_a] - b["position"][order_b]).T)
    # The runs are the same program but for the shift: 1e-9 m is far above round-off in
    # positions of order 1 m, far below the shift the run makes (measured: 3.0e-6 m by step 20, the
    # square still slow at t = 0.2).
    print("largest position difference with shifting (m):", moved.max())
    assert moved.max() > 1e-9
    assert moved.max() < 20 * 0.1 * 0.1  # at most the cap per step


# --------------------------------------------------------------------------------------
# 4. Taylor–Green (cases/taylor_green.yaml)
# --------------------------------------------------------------------------------------
TG = CASES / "taylor_green.yaml"
TG_SPACINGS = (1 / 16, 1 / 24, 1 / 32)


def tg_error(outdir) -> float:
    """Relative L2 error of the velocity at the particles against the exact field at
    their positions, at the last snapshot."""
    from mps_petsc import load
    from mps_petsc.initial import taylor_green_exact

    run = load(outdir)
    snap = run.snapshot(-1)
    u_exact, _ = taylor_green_exact(snap["position"], snap.time, run.case["physics"]["viscosity"],
                                    run.case["physics"]["density"])
    return float(np.sqrt(((snap["velocity"] - u_exact) ** 2).sum() / (u_exact**2).sum()))


def test_taylor_green_velocity_error_falls_with_order_at_least_1_5(tmp_path):
    """t = 0.05 at l0 = 1/16, 1/24, 1/32, Δt = 2.5e-4 at all three. Bound 1.5 on the
    least-squares slope of log e against log l0: the velocity error is set by the
    fitted pressure gradient, O(l0²) (tests/test_lsmps.py), and the viscous term
    (ν = 0.01, O(l0) Laplacian times a small ν); the first-order projection adds a
    Δt error that does not fall with l0 (measured at 1/32: halving Δt from 5e-4
    changes e by 25 %), which would flatten the slope, so 1.5 sits below the clean 2
    with that margin; a first-order fit or a broken PPE (the singular non-symmetric
    solve without its left null vector gave jumps of 10×) falls below it.
    Measured (the preset, shifting on): e = 2.43e-3, 9.58e-4, 4.93e-4, slope 2.3."""
    errors = []
    for l0 in TG_SPACINGS:
        out = tmp_path / f"tg{round(1 / l0)}"
        proc = run_program([TG, f"particles.spacing={l0!r}", "time.dt=2.5e-4", f"output.dir={out}"], timeout=300)
        assert proc.returncode == 0, proc.stderr[-3000:]
        errors.append(tg_error(out))
    slope = np.polyfit(np.log(TG_SPACINGS), np.log(errors), 1)[0]
    print("Taylor–Green velocity L2 errors", errors, "order", slope)
    assert errors[0] < 1e-2  # the coarsest is already resolved to 1 %
    assert slope >= 1.5


# --------------------------------------------------------------------------------------
# 5. The still tank with the preset (cases/hydrostatic.yaml, l0 = 10 mm)
# --------------------------------------------------------------------------------------
def test_still_tank_with_the_preset(tmp_path):
    """2 s (2000 steps) of the closed 0.3 m tank at l0 = 10 mm, 1 rank (~70 s).

    Bounds (issue 16) and why they are the right ones:

    - drift < 0.1 l0 for every fluid particle. Still water must not move; the modes
      this scheme had (docs/lsmps.md: the normal velocity of the first row beside a
      wall, and of the row below the free surface, alternating particle by particle)
      grow by 1.4-1.6 % per step from round-off (~1e-9 m/s), so by 2 s they have either
      decayed (the drift stays ~1e-6 l0) or moved particles by l0 and more (without
      scheme.dummy_pressure the run stops at 1.71 s, without scheme.surface_gradient at
      1.81 s, measured). Any bound between those decides it; 0.1 l0 is the issue's.
    - the bottom row's mean pressure within 1 % of ρg(h − y), h the height of the
      surface particles, where P = 0 is imposed: with both wall rows and the fits exact
      for a linear field the discrete column is hydrostatic to the solver's tolerance
      (rtol 1e-8), so 1 % (the issue's bound) only fails on a wrong wall or surface
      row. (Against the block's face, half a spacing higher, the same run is 1.69 %
      low: ρg l0/2 over ρg(h + l0/2), where the Dirichlet rows sit, not an error of the
      solve; docs/results/lsmps_still_water.md.)
    - 30 surface marks (the top row) at the end: the surface test still sees an
      undisturbed top row.
    - no solved fluid row off the 5-term fit (diagnostics.ppe_rows, on in the preset):
      every fit of a lattice with its walls is well conditioned (rcond₁ ≥ 0.008, the
      fallback's bound 1e-3) and every lattice row's sum is ≥ 0.725 of the MPS row's
      (row_sum_min 0.25), so a fallback or a replaced row here means a wrong bound.

    Measured: drift 3.9e-7 l0, bottom pressure 1.000000, 30 marks, v_max 1.3e-9 m/s."""
    from mps_petsc import load

    out = tmp_path / "still"
    proc = run_program([HYDRO, "scheme.preset=lsmps", "time.end=2.0", "output.every=1.0", f"output.dir={out}"],
                       timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    run = load(out)
    first, last = run.snapshot(0), run.snapshot(-1)
    assert last.time == pytest.approx(2.0)
    fluid = first["kind"] == 0
    assert np.array_equal(first["id"], last["id"])
    l0 = run.case["particles"]["spacing"]
    drift = np.hypot(*(last["position"][fluid] - first["position"][fluid]).T).max() / l0
    y0 = first["position"][fluid, 1]
    h = y0.max()
    bottom = y0 < y0.min() + 0.5 * l0
    p = last["pressure"][fluid]
    ratio = p[bottom].mean() / (1000.0 * 9.81 * (h - y0[bottom].mean()))
    marks = int(last["free_surface"][fluid].sum())
    vmax = np.hypot(*last["velocity"][fluid].T).max()
    print(f"still tank, preset lsmps, 2 s: drift {drift:.2e} l0, bottom P / rho g (h - y) = {ratio:.6f}, "
          f"{marks} surface marks, v_max {vmax:.2e} m/s")
    assert drift < 0.1
    assert abs(ratio - 1.0) < 0.01
    assert marks == 30
    d = run.diagnostics
    assert len(d["fit_fallbacks"]) >= 200 and not d["fit_fallbacks"].any() and not d["mps_rows"].any()


DAM = CASES / "dam_break.yaml"


def test_dam_break_with_the_preset(tmp_path):
    """cases/dam_break.yaml with the preset at l0 = 12 mm, 0.3 s (T = 2.86), 1 rank (~5 s),
    every check of the case on (penetration, pnd collapse, Courant, speed).

    Before scheme.wall_normal_velocity, scheme.row_sum_min and the collision model were
    in the preset a fluid particle passed into the floor at 0.128 s (exit status 3,
    measured; the same with the three keys put back to none, 0, null): the front's tip,
    a free-surface particle, fell onto the floor with nothing in the wall rows
    answering its normal velocity (docs/lsmps.md). Bounds and why:

    - exit status 0 and a last snapshot at 0.3 s: past the former failure by more than
      twice its time, and before the front reaches the far wall (about 0.33 s), so the
      test is about the run along the floor;
    - all 648 fluid particles still there: nothing may leave the domain box by then
      (the splash comes after the impact), and a particle deleted as an exit would hide
      a blow-up;
    - the front moving and inside the tank, 1 < Z = x/a < 4: a front left at the
      column's face or past the far wall is a broken run. Its accuracy is not bounded
      here: with this preset it lags the interFoam front (Z = 3.587 at 0.3 s against
      3.860, measured; docs/results/lsmps_dam_break.md).

    At the fixed Δt = 1e-3 s the preset was measured with (time.cfl=null). Under the
    case's adaptive Δt (Courant 0.15, smaller steps after 0.087 s) the preset stops at
    0.292 s on the velocity check (measured, 2026-12-23): it is Δt-sensitive, as on
    SPHERIC Test 6 (docs/lsmps.md)."""
    from mps_petsc import load

    out = tmp_path / "dam"
    proc = run_program([DAM, "scheme.preset=lsmps", "time.end=0.3", "time.cfl=null", "output.every=0.1",
                        f"output.dir={out}"],
                       timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    run = load(out)
    assert run.snapshot(-1).time == pytest.approx(0.3)
    d = run.diagnostics
    assert int(d["n_fluid"][-1]) == 648
    z = float(d["front_x"][-1]) / 0.216
    print(f"dam break with the preset, 0.3 s: front Z = {z:.4f} (interFoam 3.860)")
    assert 1.0 < z < 4.0


def test_first_order_rows_are_exact_for_a_linear_field():
    """lsmps.first_order_rows (scheme.surface_gradient: first_order): on a perturbed
    lattice, cut by a free edge (one-sided neighbourhoods), the rows give the gradient
    of a linear field to round-off (bound 1e-10 against O(1) values), and are really the
    linear fit: the gradient of f = y²/l0 (∂y f = 2y/l0) at the one-sided edge row is off
    by O(1), the curvature times the neighbourhood's mean offset (the 5-term fit
    would be exact there)."""
    l0 = 0.01
    ref = ops.Reference.from_lattice(l0, lsmps.RADIUS_RATIO)
    pos, idx = square_lattice(12, l0, 0.2, 5)
    pairs = PairList(pos, len(pos), 1.05 * ref.re).at(pos, ref.re)
    rows = lsmps.first_order_rows(pairs, l0)
    x, y = pos[:, 0], pos[:, 1]
    fit = lsmps.fit_for(pairs, ref)
    grad = fit.apply(rows, 3.0 * x - 2.0 * y + 1.0)
    assert np.abs(grad - [3.0, -2.0]).max() < 1e-10
    top = idx[:, 1] == 11  # one-sided: the free edge
    g2 = fit.apply(rows, y**2 / l0)  # ∂y = 2y/l0, O(1)
    err = np.abs(g2[top, 1] - 2 * y[top] / l0)
    print(f"first-order rows, quadratic field at the edge row: error {err.min():.3f} .. {err.max():.3f}")
    assert np.abs(fit.gradient(y**2 / l0)[top, 1] - 2 * y[top] / l0).max() < 1e-8  # the 5-term fit: exact
    assert err.max() > 0.1  # the quadratic's error at a one-sided row: first order, not exact
    assert err.max() < 3.0


# --------------------------------------------------------------------------------------
# 6. Ranks and restart with the preset (Taylor–Green at l0 = 1/32: flow, periodic
#    images across the cuts, the singular non-symmetric PPE and its left null vector)
# --------------------------------------------------------------------------------------
PARITY_BOUND_M = 1e-9  # tests/test_parallel.py: solver tolerance 1e-12 → 1e-9 m
TIGHT = ("-ppe_ksp_rtol", "1e-12", "-ppe_left_ksp_rtol", "1e-13")


def snapshot_by_id(out):
    from mps_petsc import load

    return load(out).snapshot(-1)


def test_preset_on_1_and_3_ranks_agrees_to_solver_tolerance(tmp_path):
    """20 steps of the vortex on 1 and 3 ranks (slabs along x, each a few r_e wide):
    positions by id within 1e-9 m (the parity bound of tests/test_parallel.py for KSP
    rtol 1e-12), velocities within 1e-7 of U (the same bound over Δt = 5e-4 and l0)."""
    runs = {}
    for n in (1, 3):
        out = tmp_path / f"r{n}"
        proc = run_program([TG, "time.max_steps=20", "output.every=0.01", f"output.dir={out}", *TIGHT], n=n,
                           timeout=300)
        assert proc.returncode == 0, proc.stderr[-3000:]
        runs[n] = snapshot_by_id(out)
    a, b = runs[1], runs[3]
    assert np.array_equal(a["id"], b["id"]) and a.step == b.step == 20
    dx = np.abs(a["position"] - b["position"]).max()
    du = np.abs(a["velocity"] - b["velocity"]).max()
    print(f"1 vs 3 ranks: max |dx| {dx:.2e} m, max |du| {du:.2e} m/s")
    assert dx < PARITY_BOUND_M and du < 1e-7


def test_preset_restart_is_bitwise(tmp_path):
    """40 steps straight against 20, a checkpoint, and a restart to 40 (1 rank): every
    field of the last snapshot identical."""
    straight, half = tmp_path / "straight", tmp_path / "half"
    common = ("output.every=0.01", *TIGHT)
    for out, args in ((straight, ["time.max_steps=40"]), (half, ["time.max_steps=20", "checkpoint.every_steps=20"])):
        proc = run_program([TG, *args, f"output.dir={out}", *common], timeout=300)
        assert proc.returncode == 0, proc.stderr[-3000:]
    proc = run_program([TG, "time.max_steps=40", f"output.dir={half}", "--restart",
                        half / "checkpoints" / "step_00000020.h5", *common], timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    a, b = snapshot_by_id(straight), snapshot_by_id(half)
    assert a.step == b.step == 40
    for name in ("id", "position", "velocity", "pressure", "pnd"):
        assert np.array_equal(a[name], b[name]), name


def test_preset_with_walls_on_1_and_3_ranks(tmp_path):
    """30 steps of the still tank with the preset on 1 and 3 ranks: the wall rows'
    fluid side (normals, ū*) crosses the cuts through the halo. Positions by id within
    the parity bound, pressures within 1e-6 of ρgh (rtol 1e-12 on a system whose
    pressures are ~3e3 Pa: 1e-9 relative would be the solver's own; 1e-6 leaves 1e3
    for the AMG's rank-dependent coarsening). Measured: 2e-15 m, 7.6e-10 Pa."""
    snaps = {}
    for n in (1, 3):
        out = tmp_path / f"w{n}"
        proc = run_program([HYDRO, "scheme.preset=lsmps", "time.max_steps=30", "output.every=0.01",
                            f"output.dir={out}", "-ppe_ksp_rtol", "1e-12"], n=n, timeout=300)
        assert proc.returncode == 0, proc.stderr[-3000:]
        snaps[n] = snapshot_by_id(out)
    a, b = snaps[1], snaps[3]
    assert np.array_equal(a["id"], b["id"]) and a.step == b.step == 30
    assert np.abs(a["position"] - b["position"]).max() < PARITY_BOUND_M
    assert np.abs(a["pressure"] - b["pressure"]).max() < 1e-6 * 1000.0 * 9.81 * 0.3
