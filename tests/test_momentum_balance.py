"""The open-channel momentum balance (mps_petsc/momentum_balance.py, issue 17).

* The hat kernel of integer half-width sums to one over a lattice at any offset, which
  makes the section fluxes free of column-crossing noise.
* A channel without a body over the moving floor: S(up) − S(down) − dM/dt = 0 within
  the sampling error; a held square: the balance equals the measured body force within
  the sampling error. The sampling error is measured, not assumed: the 95 % interval of
  the residual's mean from 5 batch means (mps_petsc/statistics.py) combined with the
  uncertainty of the momentum-change term, √2·sd(M)/T (two samples of M, each
  uncertain by M's own fluctuation). MPS pressure is noisy (±20 % of S per sample), so
  the bound is what 0.2 s of flow can resolve; longer windows tighten it
  (docs/results for the 8 s runs).
* The budget (``budget: true``) accounts for the control volume's momentum stage by
  stage: its closure residual is round-off, on 1 and 2 ranks, with every stage acting.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import yaml

from conftest import CASES, run_program
from mps_petsc.momentum_balance import hat_weights
from mps_petsc.statistics import batch_means, t975

SQUARE = CASES / "square_546_stabilised.yaml"


@pytest.mark.parametrize("half", [1, 2, 3])
def test_hat_is_a_partition_of_unity_on_the_lattice(half):
    l0 = 0.01
    for offset in np.linspace(0.0, 1.0, 11):
        x = (np.arange(-50, 50) + offset) * l0
        assert l0 * hat_weights(x, 0.0, half * l0).sum() == pytest.approx(1.0, abs=1e-12)
    # A half-width that is not a whole number of spacings is not exact (so the rule matters).
    x = (np.arange(-50, 50) + 0.3) * l0
    assert abs(l0 * hat_weights(x, 0.0, 1.5 * l0).sum() - 1.0) > 1e-3


def test_batch_means_interval_covers_a_known_mean():
    """Over 400 series of white noise about 2.0, the 95 % interval covers 2.0 in about
    95 % of them: binomial sd √(0.95·0.05/400) = 1.1 %, so 90–99 % is a ±4 sd band."""
    rng = np.random.default_rng(3)
    t = np.arange(1000) * 1e-3
    covered = [abs((r := batch_means(t, 2.0 + rng.normal(size=1000), 5))["mean"] - 2.0) <= r["half_width_95"]
               for _ in range(400)]
    assert 0.90 <= np.mean(covered) <= 0.99
    r = batch_means(t, np.r_[np.zeros(500), np.ones(500)], 4)
    assert r["batch_means"] == [0.0, 0.0, 1.0, 1.0] and r["mean"] == 0.5
    assert t975(4) == pytest.approx(2.776)


def _channel(tmp_path, body: bool):
    case = yaml.safe_load(SQUARE.read_text())
    if not body:
        case["geometry"] = [g for g in case["geometry"] if g["type"] != "square_body"]
        del case["diagnostics"]["drag"]
    # Sections 3 l0 inside the inflow and 5 l0 from the outlet's buffer; strip 4 l0.
    case["diagnostics"]["momentum_balance"] = {"upstream_x": 0.48, "downstream_x": 0.08, "strip": 0.0664,
                                               "average_from": 0.2}
    case["time"]["end"] = 0.4
    path = tmp_path / "case.yaml"
    path.write_text(yaml.safe_dump(case, sort_keys=False))
    return path


@pytest.mark.parametrize("body, ranks", [(False, 1), (True, 2)])
def test_momentum_balance_closes_within_its_sampling_error(tmp_path, body, ranks):
    out = tmp_path / "out"
    r = run_program([_channel(tmp_path, body), f"output.dir={out}"], n=ranks, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    summary = json.loads((out / "run.json").read_text())
    mb = summary["momentum_balance"]
    rows = list(csv.DictReader(open(out / "diagnostics.csv")))
    t = np.array([float(x["time"]) for x in rows])
    w = t >= 0.2
    col = {k: np.array([float(x[k]) for x in rows])[w] for k in ("s_up", "s_down", "f_body", "momentum_cv", "h_up")}
    assert np.all(col["h_up"] > 0.25), "the upstream level is the channel's depth, 0.28 m"
    if not body:
        assert np.all(col["f_body"] == 0.0)
    residual = col["s_up"] - col["s_down"] - col["f_body"]
    stats = batch_means(t[w], residual, 5)
    span = t[w][-1] - t[w][0]
    rate_unc = np.sqrt(2.0) * col["momentum_cv"].std() / span
    bound = np.hypot(stats["half_width_95"], 2.0 * rate_unc)  # ~95 % for both terms
    gap = mb["mean_balance"] - mb["mean_drag"]
    assert abs(gap) <= bound, (gap, bound, mb)
    # The run.json figures are those of the columns (weights Δt against rows every 10 steps).
    assert mb["mean_s_up"] == pytest.approx(col["s_up"].mean(), rel=0.05)
    assert summary["momentum_balance_error"] == pytest.approx(
        gap / (abs(mb["mean_drag"]) if body else abs(mb["mean_s_up"])), rel=1e-9)


@pytest.mark.parametrize("ranks", [1, 2])
def test_momentum_budget_accounts_for_every_stage(tmp_path, ranks):
    """Dam break at 12 mm to 0.1 s with shifting on and the collision widened to 0.9 l0,
    so that pressure, viscous, collision and shifting impulses all act on the water
    between two sections. The stages' impulses plus the momentum carried across the
    sections must equal the sampled change of M (module docstring): the closure is a sum
    of ~10^3 terms of up to ~10^3 N/m, so round-off is ~1e-10 of S_up; a stage the step
    forgot to record would leave its whole mean there (collision: ~1 N/m here)."""
    out = tmp_path / "out"
    budget = "{upstream_x: 0.03, downstream_x: 0.25, strip: 0.024, average_from: 0.02, budget: true, bands: [0.05, 0.2]}"
    r = run_program([CASES / "dam_break.yaml", "time.end=0.1", f"diagnostics.momentum_balance={budget}",
                     "scheme.shifting.enabled=true", "scheme.collision.distance=0.9",
                     "scheme.collision.solid_distance=0.9", f"output.dir={out}"], n=ranks, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    mb = json.loads((out / "run.json").read_text())["momentum_balance"]
    parts = mb["budget"]["parts"]
    assert abs(parts["closure"]) <= 1e-10 * abs(mb["mean_s_up"]), parts
    assert sum(parts.values()) == pytest.approx(mb["budget"]["gap"], abs=1e-9 * abs(mb["mean_s_up"]))
    assert mb["budget"]["gap"] == pytest.approx(mb["mean_balance"] - mb["mean_drag"], abs=1e-9 * abs(mb["mean_s_up"]))
    # The slabs below 0.05 m, 0.05–0.2 m and above split the pressure part: their values
    # less the body's pressure force (none here) add up to it, and their impulses to the
    # control volume's, to round-off.
    bands = mb["budget"]["bands"]
    assert [b["y"] for b in bands] == [[None, 0.05], [0.05, 0.2], [0.2, None]]
    assert sum(b["pressure"] for b in bands) - mb["budget"]["mean_drag_pressure"] == pytest.approx(
        parts["pressure"], abs=1e-9 * abs(mb["mean_s_up"]))
    assert sum(b["cv_pressure"] for b in bands) == pytest.approx(
        mb["budget"]["cv_means"]["cv_pressure"], abs=1e-9 * abs(mb["mean_s_up"]))
    assert all(b["d_s_pressure"] != 0.0 for b in bands[:2])  # the column fills the lower two
    rows = list(csv.DictReader(open(out / "diagnostics.csv")))
    for stage in ("cv_pressure", "cv_collision", "cv_shifting"):  # each stage acted
        assert any(float(x[stage]) != 0.0 for x in rows), stage


def test_control_volumes_side_by_side_add_up(tmp_path):
    """The thesis's channel to 0.05 s, one control volume with the square and the same
    flow cut at x = 0.36 (clear of the square, 0.2158–0.3154 m) into one beside it and
    one with it: gaps and every part add up to round-off (S at the shared section
    cancels, M and the impulses add), which holds only if the square's force is booked
    in the control volume that holds it and in no other."""
    def budget(name, up, down):
        out = tmp_path / name
        mb = f"{{upstream_x: {up}, downstream_x: {down}, strip: 0.0664, average_from: 0.01, budget: true}}"
        r = run_program([SQUARE, "time.end=0.05", "diagnostics.drag.average_from=0.01",
                         f"diagnostics.momentum_balance={mb}", f"output.dir={out}"])
        assert r.returncode == 0, r.stderr[-2000:]
        return json.loads((out / "run.json").read_text())["momentum_balance"]

    whole, beside, holding = budget("whole", 0.4814, 0.083), budget("beside", 0.4814, 0.36), budget("holding", 0.36, 0.083)
    assert beside["relative_to"] == "mean_s_up" and holding["relative_to"] == "mean_drag"
    scale = 1e-9 * whole["mean_s_up"]  # round-off of sums of ~500 terms of ~10^3 N/m
    assert beside["budget"]["gap"] + holding["budget"]["gap"] == pytest.approx(whole["budget"]["gap"], abs=scale)
    for part, value in whole["budget"]["parts"].items():
        assert beside["budget"]["parts"][part] + holding["budget"]["parts"][part] == pytest.approx(value, abs=scale), part


def test_a_section_through_the_body_is_a_case_error(tmp_path):
    r = run_program([SQUARE, "diagnostics.momentum_balance.upstream_x=0.25", "--check"])
    assert r.returncode != 0
    assert "cuts the body 'square'" in r.stderr and "upstream_x" in r.stderr


@pytest.mark.parametrize("bands, words", [("[0.1, 0.1]", "distinct heights"), ("0.1", "distinct heights"),
                                           ("[0.1]", "needs budget: true")])
def test_bad_bands_are_a_case_error(bands, words):
    budget = "" if words == "needs budget: true" else ", budget: true"
    mb = f"{{upstream_x: 0.4814, downstream_x: 0.36, strip: 0.0664, bands: {bands}{budget}}}"
    r = run_program([SQUARE, f"diagnostics.momentum_balance={mb}", "--check"])
    assert r.returncode == 2 and "diagnostics.momentum_balance.bands" in r.stderr and words in r.stderr, r.stderr


def test_budget_columns_only_when_asked(tmp_path):
    """Without ``budget`` the step keeps no impulses and the columns are today's."""
    out = tmp_path / "out"
    r = run_program([_channel(tmp_path, True), "time.end=0.002", "diagnostics.momentum_balance.average_from=0.0",
                     f"output.dir={out}"])
    assert r.returncode == 0, r.stderr[-2000:]
    header = open(out / "diagnostics.csv").readline().strip().split(",")
    assert "s_up" in header and not any(c.startswith("cv_") for c in header)
    mb = json.loads((out / "run.json").read_text())["momentum_balance"]
    assert "mean_balance" in mb and "budget" not in mb


def test_shedding_period_of_a_noisy_sine():
    """A lift sin(2π t / 0.74) with noise of the same amplitude over 8 s: both estimates
    find 0.74 s (the spectral peak to its resolution 1/8 s⁻¹ in frequency, ±7 % in period
    here; crossings to 2 %) and the window covers 10.8 periods."""
    from mps_petsc.statistics import shedding_periods

    rng = np.random.default_rng(5)
    t = np.arange(0.0, 8.0, 1e-3)
    lift = np.sin(2 * np.pi * t / 0.74) + rng.normal(size=len(t))
    s = shedding_periods(t, lift, smooth=0.05)
    assert s["period_crossings"] == pytest.approx(0.74, rel=0.02)
    assert s["period_spectrum"] == pytest.approx(0.74, rel=0.07)
    assert s["periods"] == pytest.approx(8.0 / 0.74, rel=0.02)
    # Plain zero crossings of the raw signal would count the noise (over 1000 here);
    # the hysteresis keeps the count at the number of periods.
    assert abs(s["crossings"] - 8.0 / 0.74) <= 1.5


def test_no_shedding_period_from_noise_outside_the_band():
    """White noise over 4 s with the band of St 0.05–0.5 at U = D = 1 (SPHERIC Test 6's
    window, whose shedding period, about 7 s, is longer than the window): the window
    holds no two periods of the band, so no spectral peak is searched, and the raw
    noise's crossings (spaced ~10 ms here) are not a shedding period. Before the band
    filter the analysis reported 32 periods in such a window. A sine of period 1 s
    under the same noise, with a band that holds it (St up to 2), is still found by its
    crossings (5 %: four periods in the window, the crossings' mean spacing)."""
    from mps_petsc.statistics import shedding_periods

    rng = np.random.default_rng(7)
    t = np.arange(3.0, 7.0, 5e-3)
    noise = rng.normal(size=len(t))
    s = shedding_periods(t, noise, band=(0.05, 0.5))
    assert s["period_crossings"] is None and s["periods"] == 0.0
    s = shedding_periods(t, 3 * np.sin(2 * np.pi * t / 1.0) + noise, band=(0.05, 2.0))
    assert s["period_crossings"] == pytest.approx(1.0, rel=0.05)
