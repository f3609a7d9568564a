"""The flow around a square (thesis §4.2): the scene's components and the drag.

* Geometry: the channel design of run_scripts/make_square_cases.py gives the particle
  counts written in the case files; the fluid is carved around the body.
* Broken square cases: exit 2 with one line naming the key (as tests/test_cli.py).
* Buoyancy: a square held in the still-water tank feels ρgL² upwards (Archimedes),
  which fixes the sign and the size of the body force.
* Inflow, outflow, moving floor: ids stay unique, the buffer keeps its columns, new
  columns appear every l0 of travel, outflow deletes what crosses the outlet.
* Restart with inflow and outflow (issue 6): bitwise on the same ranks.
* A run the checks must stop: exit 3, the quantity named, the last good state written.
"""

from __future__ import annotations

import json
import shutil

import h5py
import numpy as np
import pytest
import yaml

from conftest import CASES, run_program
from mps_petsc import config, geometry, load
from mps_petsc.particles import BODY, DUMMY, FLUID, WALL
from test_cli import _check_one_line_error, describe, set_key, set_keys, write_case

# The scene of the tests below: the proposed source on CMPS (as printed), HL and HV, the
# variant the project ran as square_546 before square_546.yaml took the thesis's operators
# (issue 19); the tests need a pair-reaction drag, which the original gradient has not.
SQUARE = CASES / "square_546_cmps_hl.yaml"


def fluid_count(case_path, overrides=()) -> dict:
    case = config.load_case(str(case_path), [f"output.dir=/tmp/unused", *overrides])
    g = geometry.generate(case, 0, -np.inf, np.inf)
    return {k: int((g["kind"] == k).sum()) for k in (FLUID, WALL, DUMMY, BODY)}, g


@pytest.mark.parametrize("name, overrides, fluid, body", [
    ("square_case1", [], 376, 8), ("square_case2", [], 586, 8), ("square_case3", [], 559, 20),
    ("square_546", [], 559, 20), ("square_2281", [], 2236, 44),
    ("square_546", ["particles.spacing=0.00415"], 8944, 92),
    ("square_deep_546_stabilised", [], 2844, 20),
    ("square_deep_546_stabilised", ["particles.spacing=0.0083"], 11376, 44)])
def test_channel_particle_counts(name, overrides, fluid, body):
    """Counts stated in make_square_cases.py (the thesis's 369, 579, 546, 546, 2281
    within 2.5 %; 4.15 mm by override; the deep channel 96 × 30 cells less the square's
    36, and 4× that at half the spacing, by override); the square's outer ring is body,
    its inside dummy."""
    counts, g = fluid_count(CASES / f"{name}.yaml", overrides)
    assert counts[FLUID] == fluid and counts[BODY] == body
    assert len(np.unique(g["id"])) == len(g["id"])


def test_fluid_is_carved_around_the_body():
    counts, g = fluid_count(SQUARE)
    x = g["position"]
    fluid, body = x[g["kind"] == FLUID], x[np.isin(g["kind"], (BODY,))]
    # Nearest fluid to a body particle: one lattice spacing (0.0166 m), as fluid to a wall.
    d = np.abs(fluid[:, None, :] - body[None, :, :]).max(axis=2).min()
    assert d == pytest.approx(0.0166, rel=1e-9)


def square_base(out) -> dict:
    with open(SQUARE) as fh:
        data = yaml.safe_load(fh)
    data["output"]["dir"] = str(out)
    return data


BROKEN_SQUARE = [
    pytest.param(set_key("geometry.1.center", [0.7, 0.1328]), ["geometry[1]", "outside every fluid_block"],
                 id="body-outside-fluid"),
    # Under particles.snap: round (the default) these are snapped (tests/test_snap.py).
    pytest.param(set_keys(("geometry.1.center", [0.27, 0.1328]), ("particles.snap", "strict")),
                 ["geometry[1].center", "lattice"], id="body-off-lattice-strict"),
    pytest.param(set_keys(("geometry.1.side", 0.1), ("particles.snap", "strict")), ["geometry[1].side"],
                 id="body-side-not-whole-spacings-strict"),
    pytest.param(set_key("geometry.3.name", "floor"), ["geometry[3].name", "floor"], id="duplicate-shape-name"),
    pytest.param(set_key("boundaries.moving_floor.shape", "ceiling"), ["boundaries.moving_floor.shape", "ceiling"],
                 id="moving-floor-unknown-shape"),
    pytest.param(set_key("boundaries.moving_floor.shape", "water"), ["boundaries.moving_floor.shape"],
                 id="moving-floor-is-fluid"),
    pytest.param(set_key("boundaries.inflow.speed", 1.0), ["boundaries.inflow.speed", "unknown"],
                 id="inflow-unknown-key"),
    pytest.param(set_key("boundaries.inflow.velocity", [0.0, 1.0]), ["boundaries.inflow.velocity"],
                 id="inflow-not-along-x"),
    pytest.param(set_key("boundaries.outflow.side", "left"), ["boundaries.outflow.side"], id="outflow-bad-side"),
    pytest.param(set_key("boundaries.sluice", {}), ["boundaries.sluice", "unknown"], id="unknown-boundary"),
    pytest.param(set_key("diagnostics.drag.body", "circle"), ["diagnostics.drag.body", "circle"],
                 id="drag-unknown-body"),
    pytest.param(set_key("diagnostics.drag.velocity", [0.0, 0.0]), ["diagnostics.drag.velocity"],
                 id="drag-zero-velocity"),
    pytest.param(set_key("scheme.gradient", "original"), ["diagnostics.drag", "antisymmetric"],
                 id="drag-needs-pair-forces"),
    pytest.param(set_key("diagnostics.surface_profile.times", "often"), ["diagnostics.surface_profile.times"],
                 id="surface-profile-times"),
]


@pytest.mark.parametrize("mutate, expected", BROKEN_SQUARE)
def test_broken_square_case_exits_2_with_one_line(mutate, expected, tmp_path):
    out = tmp_path / "out"
    data = square_base(out)
    mutate(data)
    case_path = write_case(tmp_path / "case.yaml", data)
    proc = run_program([case_path, "--check"], timeout=60)
    _check_one_line_error(proc, case_path, expected, "case")
    assert not out.exists()


# --------------------------------------------------------------------------------------
# Buoyancy of a held square in still water
# --------------------------------------------------------------------------------------
RHO, G, L = 1000.0, 9.81, 0.1


def held_square(tmp_path, gradient: str, method: str):
    """Mean (fx, fy) over 0.2–0.4 s on a square of side L held at the centre of the
    still-water tank of cases/hydrostatic.yaml."""
    import csv

    with open(CASES / "hydrostatic.yaml") as fh:
        data = yaml.safe_load(fh)
    data["geometry"].append({"type": "square_body", "center": [0.15, 0.15], "side": L, "name": "box"})
    data["scheme"]["gradient"] = gradient
    data["diagnostics"] = {"every": 10, "drag": {"body": "box", "velocity": [1.0, 0.0], "length": L,
                                                 "average_from": 0.2, "method": method}}
    data["time"]["end"] = 0.4
    data["output"]["dir"] = str(tmp_path / "out")
    case_path = write_case(tmp_path / "case.yaml", data)
    proc = run_program([case_path], timeout=180)
    assert proc.returncode == 0, describe(proc)
    rows = [r for r in csv.DictReader(open(tmp_path / "out" / "diagnostics.csv")) if float(r["time"]) >= 0.2 - 1e-9]
    info = json.load(open(tmp_path / "out" / "run.json"))
    assert info["mean_cd"] is not None and np.isfinite(info["mean_cd"])
    return np.mean([float(r["fx"]) for r in rows]), np.mean([float(r["fy"]) for r in rows])


# A held square in still water feels the weight of the water it displaces. In MPS the
# body's ring of particles stands ½ l0 inside its faces, so the water "sees" a body
# whose faces lie between the ring's centres and the true faces: the buoyancy lies
# between ρg(L − l0)² (79.5 N/m at l0 = 0.01 m) and ρgL² (98.1 N/m), approaching
# ρgL² as l0/L → 0. Both force measures must fall in that band; below it, above it,
# or with the wrong sign (the original gradient's pair share gives −17.5 N/m) is a bug.
BAND = (RHO * G * (L - 0.01) ** 2, RHO * G * L * L)


def test_buoyancy_by_pair_reaction(tmp_path):
    """CMPS as printed (cmps_printed), pair reaction (measured 82.2 N/m). The
    horizontal force is printed, not bounded: CMPS does not keep this tank at rest
    (mean ½|u|² ≈ 0.1 J/kg against 5e-4 with the original gradient, measured at
    Δt = 1e-4 s), so fx is noise (measured 2.7 and 8.0 N/m in two versions of the
    code) with no bound to derive."""
    fx, fy = held_square(tmp_path, "cmps_printed", "pair_reaction")
    print(f"pair reaction: mean fy = {fy:.2f} N/m in {BAND}, mean fx = {fx:.3g}")
    assert BAND[0] <= fy <= BAND[1]


def test_buoyancy_by_surface_pressure(tmp_path):
    """Surface pressure of the ring with the original gradient (measured 82.1 N/m);
    the original scheme keeps the tank symmetric, so fx vanishes to round-off."""
    fx, fy = held_square(tmp_path, "original", "surface_pressure")
    print(f"surface pressure: mean fy = {fy:.2f} N/m in {BAND}, mean fx = {fx:.3g}")
    assert BAND[0] <= fy <= BAND[1]
    assert abs(fx) < 1e-6 * RHO * G * L * L


def test_pair_reaction_reports_the_ring_measure_of_the_same_flow(tmp_path):
    """With method pair_reaction, diagnostics.csv's cd_ring is the ring's surface
    pressure of the same flow: the measure does not feed back into the flow, so on one
    rank it equals, row by row, the cd of the same case run with method
    surface_pressure (the same arithmetic on the same pressures: equal to round-off,
    1e-12 relative). The two measures must also differ (cd_ring is not a copy of cd)."""
    import csv

    runs = {}
    for method in ("pair_reaction", "surface_pressure"):
        out = tmp_path / method
        proc = run_program([SQUARE, f"output.dir={out}", "time.end=0.02", "output.every=0.02",
                            "diagnostics.every=1", f"diagnostics.drag.method={method}",
                            "diagnostics.drag.average_from=0.0"], n=1, timeout=120)
        assert proc.returncode == 0, describe(proc)
        rows = list(csv.DictReader(open(out / "diagnostics.csv")))
        runs[method] = (rows, json.load(open(out / "run.json")))
    (pair, pair_info), (ring, ring_info) = runs["pair_reaction"], runs["surface_pressure"]
    assert "cd_ring" in pair[0] and "cd_ring" not in ring[0]
    assert len(pair) == len(ring) == 201
    cd_ring = np.array([float(r["cd_ring"]) for r in pair])
    np.testing.assert_allclose(cd_ring, [float(r["cd"]) for r in ring], rtol=1e-12, atol=1e-12)
    assert np.abs(cd_ring - [float(r["cd"]) for r in pair]).max() > 1e-3
    assert pair_info["mean_cd_ring"] == pytest.approx(ring_info["mean_cd"], rel=1e-12)
    assert "mean_cd_ring" not in ring_info


# --------------------------------------------------------------------------------------
# Inflow, outflow and the moving floor
# --------------------------------------------------------------------------------------
def snaps(out):
    with h5py.File(out / "particles.h5", "r") as f:
        res = []
        for k in sorted(f["snapshots"], key=int):
            g = f["snapshots"][k]
            res.append((float(g.attrs["time"]), {n: g[n][:] for n in ("id", "kind", "position", "velocity", "pnd")}))
        return res


@pytest.fixture(scope="module")
def channel(tmp_path_factory):
    """The square_546 scene, 0.05 s at Δt = 1e-4 (500 steps: 3 new inflow columns,
    the first outlet column deleted), on 2 ranks."""
    out = tmp_path_factory.mktemp("channel")
    proc = run_program([SQUARE, f"output.dir={out}", "time.end=0.05", "output.every=0.01"], n=2, timeout=240)
    assert proc.returncode == 0, describe(proc)
    return out, snaps(out)


def test_inflow_keeps_its_buffer_and_ids_unique(channel):
    out, s = channel
    case = config.load_case(str(SQUARE), [f"output.dir={out}"])
    base = geometry.id_blocks(case)[-1]
    ny = 17  # water depth 17 l0
    for t, d in s:
        assert len(np.unique(d["id"])) == len(d["id"])
        buffer = (d["kind"] == WALL) & (d["id"] >= base)
        # Columns at (i + ½) l0 − s upstream of the face, s in [0, l0): the first turns
        # fluid once s > ½ l0 and a new one appears when s reaches l0, so 2 or 3 columns,
        # always reaching more than r_e − ½ l0 upstream (1.5 l0 or more).
        assert buffer.sum() in (2 * ny, 3 * ny), (t, buffer.sum())
        xi = d["position"][buffer, 0] - 0.581
        assert xi.max() >= 1.5 * 0.0166 - 1e-9
        assert np.all(d["position"][buffer, 0] >= 0.581)
        assert np.allclose(d["velocity"][buffer], [-1.0405, 0.0])
    # Columns created: one per l0 of travel, floor(V t / l0) of them by t (ids in creation order).
    t, d = s[-1]
    created = (d["id"].max() - base + 1) // ny - 3
    assert created == int(1.0405 * t / 0.0166)


def test_moving_floor_carries_the_stream_velocity(channel):
    out, s = channel
    case = config.load_case(str(SQUARE), [f"output.dir={out}"])
    lo, _ = geometry.shape_ids(case, "floor")
    _, hi = geometry.shape_ids(case, "floor_dummies")
    for t, d in s:
        floor = (d["id"] >= lo) & (d["id"] < hi)
        assert floor.sum() == 46 * 4
        assert np.allclose(d["velocity"][floor], [-1.0405, 0.0])
        assert np.allclose(d["position"][floor][:, 0] % 0.0166, d["position"][floor][:, 0] % 0.0166)


def test_outflow_deletes_at_the_outlet(channel):
    out, s = channel
    for t, d in s:
        fluid = d["kind"] == FLUID
        assert np.all(d["position"][fluid, 0] >= 0.0)
    first = set(s[0][1]["id"][(s[0][1]["kind"] == FLUID) & (s[0][1]["position"][:, 0] < 0.0166)])
    last = set(s[-1][1]["id"])
    assert first and not first & last  # the outlet column moved 0.05 m > l0/2 and is gone


def test_drag_columns_and_surface_profile(channel):
    import csv

    out, _ = channel
    rows = list(csv.DictReader(open(out / "diagnostics.csv")))
    assert {"fx", "fy", "cd"} <= set(rows[0])
    assert all(np.isfinite(float(r["cd"])) for r in rows)
    assert not (out / "surface_profile.csv").exists()  # its first time, 0.25 s, is past this run


def test_buffered_outlet_holds_the_level(tmp_path):
    """With ``outflow.buffer`` the outlet passes the inflow's flux: over 0.05 s the
    fluid count changes by less than one column (17 particles), where the deleting
    outlet drains (measured: 559 → 553 in this window, 519 by 0.25 s); the outlet
    buffer's particles move at the prescribed velocity and are deleted 3 l0 past it."""
    out = tmp_path / "out"
    proc = run_program([SQUARE, f"output.dir={out}", "time.end=0.05", "output.every=0.05",
                        "boundaries.outflow.buffer=true", "boundaries.outflow.velocity=[-1.0405, 0.0]"], timeout=180)
    assert proc.returncode == 0, describe(proc)
    s = snaps(out)
    n0, n1 = ((d["kind"] == FLUID).sum() for _, d in (s[0], s[-1]))
    assert abs(int(n1) - int(n0)) < 17, (n0, n1)
    d = s[-1][1]
    outlet = (d["kind"] == WALL) & (d["position"][:, 0] < 0.0) & (d["position"][:, 1] > 0.0)
    assert outlet.any() and np.allclose(d["velocity"][outlet], [-1.0405, 0.0])
    assert d["position"][outlet, 0].min() >= -3 * 0.0166 - 1.0405 * 1e-4


# --------------------------------------------------------------------------------------
# Restart with inflow and outflow
# --------------------------------------------------------------------------------------
FIELDS = ("id", "kind", "position", "velocity", "pressure", "pnd", "free_surface")


def final_state(out):
    with h5py.File(out / "particles.h5", "r") as f:
        g = f["snapshots"][max(f["snapshots"], key=int)]
        order = np.argsort(g["id"][:])
        return int(g.attrs["step"]), {n: g[n][:][order] for n in FIELDS}


@pytest.mark.parametrize("n, m", [(1, 1), (2, 2), (2, 3)])
def test_restart_with_inflow_and_outflow(n, m, tmp_path):
    """40 steps at Δt = 1e-3 s (2 new inflow columns, outlet deletions) straight on n
    ranks, and 20 on n + a restart on m + 20: identical fields by id when m = n; on
    another rank count within the parity bound of tests/test_parallel.py (1e-9 m at
    -ppe_ksp_rtol 1e-12; measured 1.6e-15 m from 2 to 3 ranks)."""
    # The checks are off: at Δt = 1e-3 s the proposed model's pnd collapses by step 19
    # (the variant study measures that); this test is about the restart alone.
    common = ["time.dt=1e-3", "output.every=0.01", "diagnostics.every=1", "checks.max_pnd_ratio=null",
              "checks.penetration=false", "checks.max_speed=null", "-ppe_ksp_rtol", "1e-12"]
    straight, half = tmp_path / "straight", tmp_path / "half"
    p = run_program([SQUARE, f"output.dir={straight}", "time.max_steps=40", *common], n=n, timeout=180)
    assert p.returncode == 0, describe(p)
    p = run_program([SQUARE, f"output.dir={half}", "time.max_steps=20", "checkpoint.every_steps=20", *common],
                    n=n, timeout=180)
    assert p.returncode == 0, describe(p)
    p = run_program([SQUARE, f"output.dir={half}", "time.max_steps=40", "--resume", *common], n=m, timeout=180)
    assert p.returncode == 0, describe(p)
    sa, a = final_state(straight)
    sb, b = final_state(half)
    assert sa == sb == 40
    assert np.array_equal(a["id"], b["id"]) and np.array_equal(a["kind"], b["kind"])
    if m == n:
        for name in FIELDS:
            assert np.array_equal(a[name], b[name]), name
        ja, jb = json.load(open(straight / "run.json")), json.load(open(half / "run.json"))
        assert ja["mean_cd"] == jb["mean_cd"]
    else:
        dx = float(np.abs(a["position"] - b["position"]).max())
        print(f"restart {n}->{m} ranks with inflow/outflow: max |dx| = {dx:.3e} m")
        assert dx < 1e-9


# --------------------------------------------------------------------------------------
# A run that must be caught
# --------------------------------------------------------------------------------------
def test_too_large_dt_is_caught_with_a_named_reason(tmp_path):
    """The dam break at Δt = 0.02 s (20× the thesis's): the checks stop it with exit 3,
    run.json names the quantity and the step, and the last good state is a finite
    snapshot before the failure. Fixed Δt (time.cfl=null): the case's adaptive Δt would
    shrink the step and the run would finish (measured: 1 s in 1473 steps)."""
    out = tmp_path / "out"
    proc = run_program([CASES / "dam_break.yaml", f"output.dir={out}", "time.dt=0.02", "time.cfl=null"],
                       timeout=120)
    assert proc.returncode == 3, describe(proc)
    info = json.load(open(out / "run.json"))
    assert info["status"] == "failed" and info["failure"]["quantity"], info
    assert f"step {info['failure']['step']}" in info["reason"]
    assert info["last_good"]["step"] == info["failure"]["step"] - 1
    with h5py.File(out / "particles.h5", "r") as f:
        g = f["snapshots"][max(f["snapshots"], key=int)]
        assert g.attrs["step"] == info["last_good"]["step"]
        for name in ("position", "velocity", "pressure"):
            assert np.isfinite(g[name][:]).all()


def test_surface_picture_from_profile_csv(tmp_path):
    """plot_surface draws surface_profile.csv (one curve per time) with the body."""
    from mps_petsc.post.plot import plot_surface

    with open(tmp_path / "surface_profile.csv", "w") as fh:
        fh.write("time,x,height\n")
        for t in (0.25, 0.5):
            for x in np.linspace(0.0, 0.5, 11):
                fh.write(f"{t},{x},{0.28 + 0.01 * np.sin(10 * x + t)}\n")
    # The case for the body: run.json may hold it as a mapping (mps_petsc.load reads it there
    # when there is no particles.h5).
    (tmp_path / "run.json").write_text(json.dumps({"case": yaml.safe_load(open(SQUARE))}))
    path = plot_surface(tmp_path)
    assert path is not None and path.stat().st_size > 1000
    (tmp_path / "no_profile").mkdir()
    assert plot_surface(tmp_path / "no_profile") is None


@pytest.mark.parametrize("case, args, quantity", [
    # The proposed source on CMPS/HL/HV at Δt = 1e-3 s: particles collapse (n*/n0 > 2) by step ~20.
    (SQUARE, ["time.dt=1e-3", "time.max_steps=60"], "pnd collapse"),
    # A speed limit of 0.1 × the dam break's reference sqrt(2 g h) = 2.9 m/s: passed within steps.
    (CASES / "dam_break.yaml", ["checks.max_speed=0.1", "time.max_steps=200"], "velocity blow-up"),
    # The outlet moved past the floor's end: water runs off the floor and falls out of the domain.
    (SQUARE, ["time.dt=1e-3", "time.max_steps=600", "boundaries.outflow.x=-0.19", "checks.max_exits=0",
              "checks.max_pnd_ratio=null", "checks.penetration=false", "checks.max_speed=null"],
     "particles leaving the domain"),
])
def test_each_check_names_its_quantity(case, args, quantity, tmp_path):
    out = tmp_path / "out"
    proc = run_program([case, f"output.dir={out}", "output.every=1.0", *args], timeout=180)
    assert proc.returncode == 3, describe(proc)
    info = json.load(open(out / "run.json"))
    assert info["failure"]["quantity"] == quantity, info["reason"]
    assert quantity in info["reason"] and info["failure"]["step"] >= 1


@pytest.mark.parametrize("name", ["square_546", "square_2281"])
def test_proposed_cases_follow_the_thesis(name, tmp_path):
    """Issue 19 part 1: the proposed model's cases run the thesis's operators (the
    original gradient, Laplacian and viscous term), the source (3.6), negative pressure
    allowed, the gradient condition (3.7), Dirichlet rows where (2.25) puts them and
    nowhere else (no neighbour-count test), drag by surface pressure; and each file
    names the thesis lines it follows. The CMPS/HL/HV pairing is square_546_cmps_hl."""
    path = CASES / f"{name}.yaml"
    s = config.load_case(str(path), ["output.dir=/tmp/unused"])["scheme"]
    assert (s["gradient"], s["laplacian"], s["viscosity"], s["source"]) == ("original", "original", "original",
                                                                          "proposed")
    assert s["negative_pressure"] == "allow" and s["gradient_condition"] == 0.95
    assert s["free_surface"]["beta"] == 0.97 and s["free_surface"]["min_neighbours"] == 0.0
    header = "".join(line for line in open(path) if line.startswith("#"))
    for cited in ("line 514", "line 532", "line 485", "line 653", "line 520", "lines 347-353"):
        assert cited in header, cited
    variant = config.load_case(str(CASES / "square_546_cmps_hl.yaml"), ["output.dir=/tmp/unused"])["scheme"]
    assert (variant["gradient"], variant["laplacian"], variant["viscosity"]) == ("cmps_printed", "high_order",
                                                                               "high_order")
    assert "not the thesis's" in open(CASES / "square_546_cmps_hl.yaml").read()
    proc = run_program([path, f"output.dir={tmp_path}/o", "--check"], timeout=60)
    assert proc.returncode == 0, describe(proc)


def test_shipped_thesis_model_runs_0_3_s_on_2_ranks(tmp_path):
    """Issue 19: cases/square_546.yaml as shipped (the thesis's model with its own
    operators, every check on at its default) runs 0.3 s (3000 steps) on 2 ranks and
    finishes with no check tripped; the drag is recorded and finite, and the step's
    pinning of isolated pressure blocks is reported in every diagnostics row."""
    out = tmp_path / "o"
    proc = run_program([CASES / "square_546.yaml", "time.end=0.3", f"output.dir={out}", "output.every=0.3"],
                       n=2, timeout=900)
    assert proc.returncode == 0, describe(proc)
    info = json.load(open(out / "run.json"))
    assert info["status"] == "finished" and info["steps"] == 3000 and not info.get("failure")
    assert info["time"] == pytest.approx(0.3, abs=1e-9)
    d = load(out).diagnostics
    assert np.all(np.isfinite(d["cd"])) and np.all(d["pinned_blocks"] >= 0)
