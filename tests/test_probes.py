"""Pressure probes (``diagnostics.pressure_probes``, mps_petsc.diagnostics.PressureProbes).

The probe's rule is the mean of P over the pressure-carrying particles of its kind
within its radius; the test holds the column to that rule against the run's own
snapshot at the same step, so the tolerance is round-off (the same numbers summed in
another order: 1e-12 relative), and checks a dry probe and a bad name.
"""

import csv
import math

import h5py
import numpy as np

from conftest import CASES, run_program
from mps_petsc.particles import FLUID, WALL

PROBES = ("diagnostics.pressure_probes={floor: {at: [0.15, -0.005], kind: wall, radius: 0.0075}, "
          "mid: {at: [0.15, 0.15], kind: fluid}, dry: {at: [0.15, 0.4]}}")


def test_probe_columns_follow_their_rule(tmp_path):
    out = tmp_path / "tank"
    proc = run_program([CASES / "hydrostatic.yaml", "time.end=0.05", "output.every=0.05", "diagnostics.every=1",
                        f"output.dir={out}", PROBES])
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = list(csv.DictReader(open(out / "diagnostics.csv")))
    last = rows[-1]
    with h5py.File(out / "particles.h5") as f:
        snaps = f["snapshots"]
        s = snaps[max(snaps, key=int)]
        assert math.isclose(s.attrs["time"], float(last["time"]), rel_tol=1e-12)
        x, kind, p = s["position"][:], s["kind"][:], s["pressure"][:]
    floor = (kind == WALL) & (np.hypot(x[:, 0] - 0.15, x[:, 1] + 0.005) <= 0.0075)
    mid = (kind == FLUID) & (np.hypot(x[:, 0] - 0.15, x[:, 1] - 0.15) <= 0.01)
    assert floor.sum() == 2 and mid.sum() >= 1  # the floor's first layer: x = 0.145 and 0.155
    assert math.isclose(float(last["p_floor"]), p[floor].mean(), rel_tol=1e-12)
    assert math.isclose(float(last["p_mid"]), p[mid].mean(), rel_tol=1e-12)
    assert float(last["p_floor"]) > float(last["p_mid"]) > 0.0  # deeper is higher, in a still tank
    assert all(math.isnan(float(r["p_dry"])) for r in rows)  # above the water: no particle


def test_a_probe_name_that_cannot_name_a_column_is_refused(tmp_path):
    proc = run_program([CASES / "hydrostatic.yaml", "--check", "diagnostics.pressure_probes={far wall: {at: [0.1, 0.1]}}"])
    assert proc.returncode == 2
    assert "diagnostics.pressure_probes.far wall" in proc.stderr
