"""``scheme.dry_row_damping`` ε: the PPE rows of wall, body and dummy particles with no
fluid neighbour (lsmps_walls.dry_row_diagonal), (1 + ε) P_w = Σ w P / Σ w instead of
the plain mean (the lsmps preset: ε = 0.1).

No fluid row and no fluid fit reads those particles' pressure, so the fluid's
pressure must be the same whatever ε to the solver's tolerance; only the dry rows'
own pressure changes, and the matrix loses the slow mode of the strip of walls above
the water (lsmps_walls.dry_row_diagonal's docstring). In a closed domain ε is left at
0 (the constant must stay the null vector).
"""

import numpy as np
import pytest

from conftest import CASES, run_program
from mps_petsc import kernels
from mps_petsc.particles import FLUID


def test_ppe_rows_add_the_extra_diagonal():
    """Two unknowns and a Dirichlet one: the extra goes onto the diagonal of the
    non-Dirichlet rows only; no extra (length 0) gives Σ a_ij."""
    i = np.array([0, 0, 1, 1, 2], np.int64)
    j = np.array([1, 2, 0, 2, 0], np.int64)
    coef = np.array([1.0, 2.0, 1.0, 3.0, 2.0])
    row = np.arange(3, dtype=np.int64)
    dirichlet = np.array([False, False, True])
    column = np.where(dirichlet, -1, row)
    own = np.arange(3)
    args = (i, j, coef, 3, own, row, column, dirichlet, 7.0)
    _, _, plain = kernels.ppe_rows(*args, np.zeros(0))
    _, _, extra = kernels.ppe_rows(*args, np.array([0.5, 0.25, 9.0]))
    assert plain.tolist() == [3.0, -1.0, -1.0, 4.0, 7.0]
    assert extra.tolist() == [3.5, -1.0, -1.0, 4.25, 7.0]


def first_step(tmp_path, damping: float):
    from mps_petsc import load

    out = tmp_path / f"eps{damping}"
    proc = run_program([CASES / "dam_break.yaml", "scheme.preset=lsmps", f"scheme.dry_row_damping={damping}",
                        "time.max_steps=1", "output.every=1.0", f"output.dir={out}", "-ppe_ksp_rtol", "1e-12"])
    assert proc.returncode == 0, proc.stderr[-3000:]
    snap = load(out).snapshot(-1)
    assert snap.time > 0  # the step's pressure, not the initial state's
    return snap


def test_the_fluids_pressure_is_the_same_whatever_the_damping(tmp_path):
    """The dam break's first step with the lsmps preset at l0 = 12 mm, ε = 0 and 0.3,
    GMRES to a true residual of 1e-12 of |b|. Bound on the fluid's P: the two systems
    share the fluid rows and differ only in rows no fluid row reads, so the exact
    fluid pressures are equal; each solve is within κ·1e-12 of its exact answer, and
    κ of these 1.4e3-row systems is below 1e5 (the 3 mm one, 9.6 times the rows,
    measured ~1e6 with the dry strip undamped), so 1e-6 of max |P| leaves an order
    above that and is far below the effect of any changed fluid row (O(1) of the local
    pressure)."""
    mean, damped = first_step(tmp_path, 0.0), first_step(tmp_path, 0.3)
    assert np.array_equal(mean["id"], damped["id"])
    fluid = mean["kind"] == FLUID
    scale = np.abs(mean["pressure"][fluid]).max()
    diff = np.abs(mean["pressure"][fluid] - damped["pressure"][fluid]).max()
    print(f"fluid P: max difference {diff:.3e} of max |P| {scale:.4g} Pa")
    assert diff <= 1e-6 * scale
    # the test is not moot: the dry rows did change (the walls above the water)
    solid = ~fluid
    assert np.abs(mean["pressure"][solid] - damped["pressure"][solid]).max() > 1e-3 * scale


def test_a_closed_domain_keeps_the_mean_rows(tmp_path):
    """SPHERIC Test 6 (a closed box, no free surface) with the preset, D/l0 = 10, 20
    steps: with no free-surface row the dry rows stay their neighbours' mean (the
    damped rows would take the constant out of the singular system's null space), so
    ε = 0.1 and ε = 0 are the same run, bit for bit."""
    from mps_petsc import load

    snaps = {}
    for damping in (0.0, 0.1):
        out = tmp_path / f"eps{damping}"
        proc = run_program([CASES / "spheric_test6_re100.yaml", "scheme.preset=lsmps", "particles.spacing=0.1",
                            "time.max_steps=20", "output.every=0.2", f"scheme.dry_row_damping={damping}",
                            f"output.dir={out}"], timeout=300)
        assert proc.returncode == 0, proc.stderr[-3000:]
        snaps[damping] = load(out).snapshot(-1)
    assert snaps[0.0].time > 0
    for field in ("position", "velocity", "pressure"):
        assert np.array_equal(snaps[0.0][field], snaps[0.1][field]), field


def test_refused_without_the_dummies_pressure():
    from mps_petsc.config import load_case
    from mps_petsc.errors import CaseError

    with pytest.raises(CaseError, match="dry_row_damping"):
        load_case(CASES / "dam_break.yaml", ["scheme.dry_row_damping=0.1"])
