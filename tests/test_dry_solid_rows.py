"""``scheme.dry_solid_rows``: the PPE rows of wall, body and dummy particles that have no
fluid neighbour (mps_petsc.lsmps_walls.dry_solid), P = 0 (``dirichlet``, the lsmps
preset's) instead of their neighbours' mean.

No fluid row and no fluid fit reads those particles' pressure, so the fluid's
pressure must be the same either way to the solver's tolerance; only the dry rows'
own pressure changes (to 0), and the matrix loses the strip of walls above the water
that made it ill-conditioned (lsmps_walls.dry_solid's docstring).
"""

import numpy as np
import pytest

from conftest import CASES, run_program
from mps_petsc.lsmps_walls import dry_solid
from mps_petsc.neighbours import PairList
from mps_petsc.particles import DUMMY, FLUID, WALL

L0 = 0.01
RE = 3.1 * L0


def test_dry_solid_is_every_solid_beyond_the_fluids_reach():
    """A fluid block beside a wall column three particles wide and twice as tall, on
    a floor: the dry solids are the ones with no fluid particle within r_e (brute force)."""
    rng = np.random.default_rng(1)
    fluid = [(x, y) for x in range(3, 15) for y in range(3, 10)]
    wall = [(x, y) for x in range(0, 3) for y in range(0, 25)] + [(x, y) for x in range(3, 15) for y in range(0, 3)]
    pos = L0 * np.array(fluid + wall, float) + 0.05 * L0 * rng.uniform(-1, 1, (len(fluid) + len(wall), 2))
    kind = np.array([FLUID] * len(fluid) + [WALL, DUMMY, DUMMY] * (len(wall) // 3), np.int8)
    pairs = PairList(pos, len(pos), 1.05 * RE).at(pos, RE)
    dry = dry_solid(pairs, kind)
    d = np.hypot(*(pos[:, None, :] - pos[None, kind == FLUID, :]).transpose(2, 0, 1)).min(axis=1)
    expected = (kind != FLUID) & (d >= RE)
    assert np.array_equal(dry, expected)
    assert 0 < dry.sum() < (kind != FLUID).sum()  # the column's top is dry, its foot and the floor wet


def first_step(tmp_path, mode: str):
    from mps_petsc import load

    out = tmp_path / mode
    proc = run_program([CASES / "dam_break.yaml", "scheme.preset=lsmps", f"scheme.dry_solid_rows={mode}",
                        "time.max_steps=1", "output.every=1.0", f"output.dir={out}", "-ppe_ksp_rtol", "1e-12"])
    assert proc.returncode == 0, proc.stderr[-3000:]
    snap = load(out).snapshot(-1)
    assert snap.time > 0  # the step's pressure, not the initial state's
    return snap


def test_the_fluids_pressure_is_the_same_either_way(tmp_path):
    """The dam break's first step with the lsmps preset at l0 = 12 mm, both modes,
    GMRES to a true residual of 1e-12 of |b|. Bound on the fluid's P: the two systems
    share the fluid rows and differ only in rows no fluid row reads, so the exact fluid
    pressures are equal; each solve is within κ·1e-12 of its exact answer, and κ of
    these 1.4e3-row systems is below 1e5 (the 3 mm one, 9.6 times the rows, measured
    ~1e6 with the dry strip), so 1e-6 of max |P| leaves an order above that and is far
    below the effect of any changed fluid row (O(1) of the local pressure)."""
    mean, dirichlet = first_step(tmp_path, "mean"), first_step(tmp_path, "dirichlet")
    assert np.array_equal(mean["id"], dirichlet["id"])
    fluid = mean["kind"] == FLUID
    scale = np.abs(mean["pressure"][fluid]).max()
    diff = np.abs(mean["pressure"][fluid] - dirichlet["pressure"][fluid]).max()
    print(f"fluid P: max difference {diff:.3e} of max |P| {scale:.4g} Pa")
    assert diff <= 1e-6 * scale
    assert np.array_equal(mean["position"], dirichlet["position"]) or \
        np.abs(mean["position"] - dirichlet["position"]).max() < 1e-9  # the same motion to round-off
    # the walls above the water: P = 0 as Dirichlet rows, the neighbours' mean (not 0) before
    solid = ~fluid
    zero = solid & (dirichlet["pressure"] == 0.0)
    assert zero.sum() > 0
    assert np.abs(mean["pressure"][zero]).max() > 0.0  # the test is not moot: those rows changed
    assert not dirichlet["free_surface"][solid].any()  # P = 0 rows, not free-surface marks


def test_refused_with_the_thesis_wall_rows():
    from mps_petsc.config import load_case
    from mps_petsc.errors import CaseError

    with pytest.raises(CaseError, match="dry_solid_rows"):
        load_case(CASES / "dam_break.yaml", ["scheme.dry_solid_rows=dirichlet"])


def test_a_closed_domain_keeps_the_mean_rows(tmp_path):
    """SPHERIC Test 6 (a closed box, no free surface) with the preset, D/l0 = 10, 20
    steps: with no free-surface row the dry rows stay their neighbours' mean (the
    fluid's block would otherwise be singular beside Dirichlet rows it does not read),
    so `dirichlet` and `mean` are the same run, bit for bit."""
    from mps_petsc import load

    snaps = {}
    for mode in ("mean", "dirichlet"):
        out = tmp_path / mode
        proc = run_program([CASES / "spheric_test6_re100.yaml", "scheme.preset=lsmps", "particles.spacing=0.1",
                            "time.max_steps=20", "output.every=0.2", f"scheme.dry_solid_rows={mode}",
                            f"output.dir={out}"], timeout=300)
        assert proc.returncode == 0, proc.stderr[-3000:]
        snaps[mode] = load(out).snapshot(-1)
    assert snaps["mean"].time > 0
    for field in ("position", "velocity", "pressure"):
        assert np.array_equal(snaps["mean"][field], snaps["dirichlet"][field]), field
