"""Blocks of the PPE with no Dirichlet row (mps_petsc.ppe_blocks, issue 19 part 2).

System: a 12×8 square lattice at l0 = 0.01 (r_e = 2.1 l0, original Laplacian) with its
top row Dirichlet, plus a detached pair (1 l0 apart) and a detached single particle,
each more than r_e from everything else, assembled by mps_petsc.ppe.assemble as the
step does. The source is random (fixed seed), so the detached blocks' sources do not
sum to zero and their unpinned systems have no solution at all.

Tolerances: the systems are solved directly (scipy's sparse LU), so two solutions of
the main block agree to round-off times the condition number: 1e-10 relative leaves
a margin of ~1e3 over what was measured (~1e-13). The CG solve through PETSc is held
to its own rtol (1e-12) times 1e3 for the condition number of the preconditioned
operator, as in tests/test_ppe_reuse.py.
"""

import numpy as np
import pytest
from petsc4py import PETSc
from scipy.sparse.linalg import spsolve

from mps_petsc import operators as ops
from mps_petsc.neighbours import PairList
from mps_petsc.parallel import world
from mps_petsc.ppe import PressureSolver, assemble
from mps_petsc.ppe_blocks import find_and_pin

L0, RATIO = 0.01, 2.1
RTOL_LU = 1e-10  # round-off of a direct solve (module docstring)
RTOL_CG = 1e-12


pytestmark = pytest.mark.usefixtures("clean_ppe_options")  # tests/conftest.py


def arrangement(detached=True, nx=12, ny=8):
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    pos = L0 * np.stack([ix.ravel(), iy.ravel()], axis=1).astype(float)
    top = iy.ravel() == ny - 1
    if detached:
        far = L0 * np.array([[nx + 5.0, 2.0], [nx + 6.0, 2.0], [nx + 12.0, 2.0]])  # pair, single
        pos = np.vstack([pos, far])
        top = np.concatenate([top, [False, False, False]])
    return pos, top


def build(pos, dirichlet, source):
    ref = ops.Reference.from_lattice(L0, RATIO)
    n = len(pos)
    pairs = PairList(pos, n, 1.1 * ref.re).at(pos, ref.re)
    coef = ops.laplacian_original(pairs, ref)
    rows = np.arange(n, dtype=np.int64)
    system = assemble(pairs, coef, source, np.ones(n, bool), dirichlet, rows, n, diagonal=2.0 * 2 / ref.lam)
    return pairs, system


def test_detached_blocks_pinned_rest_unchanged():
    pos, top = arrangement()
    n = len(pos)
    source = np.random.default_rng(3).uniform(0.5, 1.5, n)
    ids = np.arange(100, 100 + n, dtype=np.int64)
    pairs, unpinned = build(pos, top, source)
    # Without pins the matrix is singular: two blocks with zero row sums.
    dense = unpinned.to_scipy().toarray()
    assert np.linalg.matrix_rank(dense) == n - 2

    pins = find_and_pin(pairs, np.ones(n, bool), top, ids, world())
    assert (pins.n_blocks, pins.n_pinned) == (3, 2)
    # The pin of each detached block is its member with the smallest id.
    assert np.nonzero(pins.pinned)[0].tolist() == [n - 3, n - 1]
    assert pins.member[n - 3 :].all() and not pins.member[: n - 3].any()

    _, system = build(pos, top | pins.pinned, source)
    p = spsolve(system.to_scipy().tocsc(), system.rhs)
    p[system.dirichlet_row] = 0.0
    assert np.isfinite(p).all()

    main_pos, main_top = arrangement(detached=False)
    _, alone = build(main_pos, main_top, source[: n - 3])
    q = spsolve(alone.to_scipy().tocsc(), alone.rhs)
    q[alone.dirichlet_row] = 0.0
    assert np.max(np.abs(p[: n - 3] - q)) <= RTOL_LU * np.max(np.abs(q))

    # The pair's pressures satisfy the free row of the pair: a (P_j − P_i) = −s_i with
    # the pin at 0; the level is then moved to the previous mean.
    prev = np.zeros(n)
    prev[n - 3 : n - 1] = [40.0, 60.0]
    prev[n - 1] = 7.0
    levelled = pins.level(world(), p, prev)
    np.testing.assert_allclose(levelled[n - 3 : n - 1].mean(), 50.0, rtol=1e-12)
    # atol: adding 50 rounds each value to 50·2⁻⁵² ≈ 1e-14; the difference keeps that.
    np.testing.assert_allclose(np.diff(levelled[n - 3 : n - 1]), np.diff(p[n - 3 : n - 1]), rtol=0, atol=1e-12)
    assert abs(np.diff(p[n - 3 : n - 1])[0]) > 1e-6  # the pair's own source gives it a gradient
    assert levelled[n - 1] == 7.0
    np.testing.assert_array_equal(levelled[: n - 3], p[: n - 3])


def test_cg_converges_with_pins():
    """The KSP (CG + AMG) of the step solves the pinned system to its tolerance."""
    pos, top = arrangement()
    n = len(pos)
    source = np.random.default_rng(4).uniform(0.5, 1.5, n)
    pairs, _ = build(pos, top, source)
    pins = find_and_pin(pairs, np.ones(n, bool), top, np.arange(n, dtype=np.int64), world())
    _, system = build(pos, top | pins.pinned, source)
    exact = spsolve(system.to_scipy().tocsc(), system.rhs)
    exact[system.dirichlet_row] = 0.0
    solver = PressureSolver(PETSc.COMM_WORLD, {"ksp_rtol": RTOL_CG})
    p = solver.solve(system, np.zeros(n))
    assert solver.last_reason > 0
    assert np.max(np.abs(p - exact)) <= 1e3 * RTOL_CG * np.max(np.abs(exact))


def test_closed_single_block_left_to_the_null_space():
    """No Dirichlet row anywhere and one block: nothing pinned (the solver's constant
    null space handles it, module ppe); with a second block, both are pinned."""
    pos, _ = arrangement(detached=False)
    n = len(pos)
    pairs, _ = build(pos, np.zeros(n, bool), np.ones(n))
    pins = find_and_pin(pairs, np.ones(n, bool), np.zeros(n, bool), np.arange(n), world())
    assert (pins.n_blocks, pins.n_pinned) == (1, 0)
    pos, _ = arrangement(detached=True)
    n = len(pos)
    pairs, _ = build(pos, np.zeros(n, bool), np.ones(n))
    pins = find_and_pin(pairs, np.ones(n, bool), np.zeros(n, bool), np.arange(n), world())
    assert (pins.n_blocks, pins.n_pinned) == (3, 3)


@pytest.mark.parametrize("n", [2, 3])
def test_blocks_across_ranks(n, tmp_path):
    """tests/mpi_scripts/check_ppe_blocks.py on 1 and n ranks: the detached pair
    straddles a rank cut, the detached chain crosses every cut, and the main block's
    only Dirichlet rows lie on rank 0; the same blocks are pinned (at their smallest
    ids) and the pressures by id agree to the CG tolerance (rtol 1e-12, times 1e3 for
    the conditioning, as above; the AMG hierarchies of 1 and n ranks differ)."""
    from conftest import run_script

    got = {}
    for ranks in (1, n):
        out = tmp_path / f"b{ranks}.npz"
        proc = run_script("check_ppe_blocks.py", [out], n=ranks)
        assert proc.returncode == 0, proc.stdout[-1000:] + proc.stderr[-3000:]
        got[ranks] = np.load(out)
    for g in got.values():
        assert int(g["n_pinned"]) == 3 and int(g["n_blocks"]) == 4
        np.testing.assert_array_equal(g["pinned"], g["expect_pins"])
        np.testing.assert_array_equal(g["members"], g["expect_members"])
    assert int(got[n]["iterations"]) > 2  # the flags and labels did cross the cuts
    a, b = got[1], got[n]
    np.testing.assert_array_equal(np.sort(a["ids"]), np.sort(b["ids"]))
    ids = np.sort(a["ids"])
    pa = a["p"][np.argsort(a["ids"])]
    pb = b["p"][np.argsort(b["ids"])]
    detached = np.isin(ids, a["expect_members"])
    for part in (detached, ~detached):  # each to its own scale (levels ~6, main ~1e-3)
        assert np.max(np.abs(pa[part] - pb[part])) <= 1e3 * RTOL_CG * np.max(np.abs(pa[part]))


TWO_TANKS = """
name: two_tanks
physics:   {density: 1000.0, viscosity: 1.0e-6, gravity: [0.0, -9.81]}
particles: {spacing: 0.01, radius_ratio: 2.1}
time:      {end: 0.02, dt: 1.0e-3, cfl: null}
scheme:
  gradient: original
  laplacian: original
  viscosity: original
  source: original
  source_params: {relaxation: 0.2}
  free_surface: {beta: 0.97}
  negative_pressure: clamp
  gradient_condition: null
  collision: {distance: 0.5, restitution: 0.2}
domain: {min: [-0.1, -0.1], max: [0.6, 0.4]}
geometry:
  - {type: fluid_block, min: [0.0, 0.0], max: [0.2, 0.15]}
  - {type: wall_box, min: [0.0, 0.0], max: [0.2, 0.25], open_top: true}
  - {type: fluid_block, min: [0.35, 0.0], max: [0.45, 0.1]}
  - {type: wall_box, min: [0.35, 0.0], max: [0.45, 0.1], open_top: false}
boundaries: {}
diagnostics: {every: 1}
output: {dir: out/two_tanks, every: 1.0}
"""


def test_step_pins_a_closed_tank(tmp_path):
    """The step itself: an open tank beside a closed one filled with water (more than
    r_e apart). The closed tank's water and walls are a PPE block with no free surface,
    so no Dirichlet row: every step pins it (diagnostics.csv ``pinned_blocks`` = 1,
    run.json ``pinned_blocks_total`` = steps) and the solves converge, on 1 and on 3 ranks; the pressures and positions of the
    two agree (solves to rtol 1e-12: the parity bound of tests/test_parallel.py,
    1e-9 m, and 1e-6 of the largest pressure for P)."""
    import csv

    import mps_petsc
    from conftest import run_program

    case = tmp_path / "two_tanks.yaml"
    case.write_text(TWO_TANKS)
    last = {}
    for ranks in (1, 3):
        out = tmp_path / f"out{ranks}"
        proc = run_program([case, f"output.dir={out}", "output.every=0.02", "-ppe_ksp_rtol", "1e-12"], n=ranks)
        assert proc.returncode == 0, proc.stderr[-2000:]
        rows = list(csv.DictReader(open(out / "diagnostics.csv")))[1:]  # row 0: the start
        assert len(rows) == 20
        assert all(int(r["pinned_blocks"]) == 1 for r in rows)
        assert all(int(r["ksp_reason"]) > 0 for r in rows)
        run = mps_petsc.load(out)
        # run.json counts every step's pins: one block in each of the run's steps
        assert run.summary["pinned_blocks_total"] == run.summary["steps"] == run.summary["steps_with_pinned_blocks"]
        last[ranks] = run.snapshot(-1)
    a, b = last[1], last[3]
    np.testing.assert_array_equal(a["id"], b["id"])
    assert np.abs(a["position"] - b["position"]).max() < 1e-9
    assert np.abs(a["pressure"] - b["pressure"]).max() < 1e-6 * np.abs(a["pressure"]).max()


def test_min_neighbours_is_off_by_default(tmp_path):
    """``scheme.free_surface.min_neighbours`` defaults to 0 (off: the pins above make
    the PPE well posed without it); 0 is accepted, 1 and negative values are not."""
    from mps_petsc.config import load_case
    from mps_petsc.errors import CaseError

    case = tmp_path / "two_tanks.yaml"
    case.write_text(TWO_TANKS)
    assert load_case(str(case))["scheme"]["free_surface"]["min_neighbours"] == 0.0
    assert load_case(str(case), ["scheme.free_surface.min_neighbours=0.5"])["scheme"]["free_surface"][
        "min_neighbours"] == 0.5
    for bad in ("1.0", "-0.1"):
        with pytest.raises(CaseError):
            load_case(str(case), [f"scheme.free_surface.min_neighbours={bad}"])


def test_singular_cg_tests_the_true_residual():
    """A closed block (no Dirichlet row: the constant null space) is solved by CG with
    the convergence test on ||b − Ax||, not on the preconditioned residual (module ppe,
    _new_ksp: on such systems BoomerAMG's output keeps a noise floor that stopped CG
    with DIVERGED_INDEFINITE_PC while the true residual was 3e-10 of ||b||). The
    answer meets that test: ||b̃ − A p|| ≤ rtol ||b̃|| (b̃ the source with its mean
    removed, the system's range), to round-off. A system with a Dirichlet row keeps
    PETSc's default (preconditioned) norm, and a norm type given as a flag wins."""
    closed, _ = arrangement(detached=False)
    n = len(closed)
    source = np.random.default_rng(5).uniform(0.5, 1.5, n)
    _, system = build(closed, np.zeros(n, bool), source)
    A = system.to_scipy()
    b = system.rhs - system.rhs.mean()
    solver = PressureSolver(PETSc.COMM_WORLD, {"ksp_rtol": 1e-8})
    p = solver.solve(system, np.zeros(n))
    assert solver.last_reason > 0
    assert solver.ksp.getNormType() == PETSc.KSP.NormType.UNPRECONDITIONED
    assert np.linalg.norm(b - A @ p) <= 1e-8 * np.linalg.norm(b) * (1 + 1e-6)

    pos, top = arrangement(detached=False)
    _, open_system = build(pos, top, source)
    solver.solve(open_system, np.zeros(n))
    assert solver.ksp.getNormType() == PETSc.KSP.NormType.PRECONDITIONED

    PETSc.Options().setValue("ppe_ksp_norm_type", "preconditioned")
    try:
        _, system = build(closed, np.zeros(n, bool), source)  # (a solve releases its rows)
        flagged = PressureSolver(PETSc.COMM_WORLD, {"ksp_rtol": 1e-8})
        flagged.solve(system, np.zeros(n))
        assert flagged.ksp.getNormType() == PETSc.KSP.NormType.PRECONDITIONED
    finally:
        PETSc.Options().delValue("ppe_ksp_norm_type")


def test_gmres_is_right_preconditioned_where_the_system_is_not_singular():
    """The non-symmetric PPE's GMRES is preconditioned on the right (module ppe,
    _new_ksp), so its test is on ||b − Ax||: on the left, with HMIS + ext+i BoomerAMG,
    a solve of the lsmps dam break stopped at a true residual of 1.6e-2 of ||b||
    (measured). The answer meets the test: ||b − A p|| ≤ rtol ||b|| from a zero guess,
    to round-off. A singular system keeps the left side (right-preconditioned GMRES
    broke down there, measured), and a side given as a flag wins."""
    pos, top = arrangement(detached=False)
    n = len(pos)
    source = np.random.default_rng(7).uniform(0.5, 1.5, n)
    _, system = build(pos, top, source)
    A, b = system.to_scipy(), system.rhs.copy()
    solver = PressureSolver(PETSc.COMM_WORLD, {"ksp_rtol": 1e-8}, symmetric=False)
    p = solver.solve(system, np.zeros(n))
    assert solver.last_reason > 0
    assert solver.ksp.getType() == "gmres" and solver.ksp.getPCSide() == PETSc.PC.Side.RIGHT
    free = ~system.dirichlet_row
    assert np.linalg.norm((b - A @ p)[free]) <= 1e-8 * np.linalg.norm(b) * (1 + 1e-6)

    closed, _ = arrangement(detached=False)
    _, singular = build(closed, np.zeros(n, bool), source)
    solver.solve(singular, np.zeros(n))
    assert solver.ksp.getPCSide() == PETSc.PC.Side.LEFT

    PETSc.Options().setValue("ppe_ksp_pc_side", "left")
    try:
        _, system = build(pos, top, source)
        flagged = PressureSolver(PETSc.COMM_WORLD, {"ksp_rtol": 1e-8}, symmetric=False)
        flagged.solve(system, np.zeros(n))
        assert flagged.ksp.getPCSide() == PETSc.PC.Side.LEFT
    finally:
        PETSc.Options().delValue("ppe_ksp_pc_side")
