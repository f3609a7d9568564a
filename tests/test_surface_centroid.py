"""The neighbourhood-centroid free-surface test (``scheme.free_surface.centroid``;
mps_petsc.timestep.neighbour_centroid; Tsukamoto, Cheng & Motezuki 2016).

- On a square lattice with a flat top at the surface radius 2.1 l0: the top row's
  centroid lies 0.49 l0 below it, the row under it 0.0154 l0, every deeper row 0 (to
  round-off). So a threshold of 0.2 l0 marks the top row and nothing else.
- A compressed surface particle (its neighbours within 0.85 l0 on one side) passes
  the pnd test n < 0.97 n0 but not the centroid test: the case the pnd rule misses.
- Through a run: null is the default (bitwise the same run), a value out of (0, 1) is
  refused in one line, and the dam break runs with it under both schemes.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from mps_petsc import operators as ops
from mps_petsc.geometry import square_lattice
from mps_petsc.neighbours import PairList
from mps_petsc.timestep import cone_occupied, neighbour_centroid

L0 = 0.01
RADIUS = 2.1 * L0
ROUND_OFF = 1e-12  # in l0: sums of O(1) terms


def pairs_of(pos):
    return PairList(pos, len(pos), 1.2 * RADIUS).at(pos, RADIUS)


def test_lattice_rows():
    pos, _ = square_lattice(30, L0)
    pairs = pairs_of(pos)
    c = neighbour_centroid(pairs, pairs.w, L0)  # w at r_e = 2.1 l0
    top = pos[:, 1].max()
    depth = np.rint((top - pos[:, 1]) / L0).astype(int)
    inner = (pos[:, 0] > 2.5 * L0) & (pos[:, 0] < 26.5 * L0) & (pos[:, 1] > 2.5 * L0)  # away from the other sides
    # the same sums by hand over the lattice offsets (dx, dy) within 2.1 l0, w = 2.1/r − 1
    offsets = [(a, b) for a in range(-2, 3) for b in range(-2, 3) if 0 < np.hypot(a, b) < 2.1]
    w = {o: 2.1 / np.hypot(*o) - 1.0 for o in offsets}
    below = [o for o in offsets if o[1] <= 0]  # the top row sees nothing above it
    top_row = abs(sum(w[o] * o[1] for o in below)) / sum(w[o] for o in below)
    w2 = 2.1 / 2 - 1.0  # the row under it misses only (0, 2)
    second_row = 2 * w2 / (sum(w.values()) - w2)
    assert np.allclose(c[inner & (depth == 0)], top_row, atol=ROUND_OFF)
    assert np.allclose(c[inner & (depth == 1)], second_row, atol=ROUND_OFF)
    assert abs(top_row - 0.4909) < 1e-4 and abs(second_row - 0.0154) < 1e-4  # the docstring's figures
    deep = inner & (depth >= 2)
    assert deep.sum() > 100
    assert np.abs(c[deep]).max() < ROUND_OFF
    # 0.2 l0 marks the top row only
    assert np.array_equal(c[inner] > 0.2, depth[inner] == 0)


def test_compressed_surface_particle():
    """A particle with neighbours on its lower side only, packed at 0.85 l0: its pnd
    reaches n0 (the pnd test calls it interior), its centroid is ~0.5 l0 off."""
    s = 0.85 * L0
    below = np.array([(i * s, -j * s) for i in range(-4, 5) for j in range(0, 5) if (i, j) != (0, 0)])
    pos = np.vstack([[0.0, 0.0], below])
    pairs = pairs_of(pos)
    n0 = ops.Reference.from_lattice(L0, 2.1, "square").n0
    pnd = ops.pnd(pairs)
    assert pnd[0] >= 0.97 * n0  # the pnd test misses it
    assert neighbour_centroid(pairs, pairs.w, L0)[0] > 0.4  # the centroid test does not


def test_cone_keeps_the_surface_rows():
    """With the cone test (free_surface.cone) the centroid rule still marks the flat
    lattice's top row and nothing else, and the compressed surface particle above: both
    have empty space beyond them (no neighbour at all above their level)."""
    pos, _ = square_lattice(30, L0)
    pairs = pairs_of(pos)
    c = neighbour_centroid(pairs, pairs.w, L0)
    occupied = cone_occupied(pairs, pairs.w)
    top = pos[:, 1].max()
    depth = np.rint((top - pos[:, 1]) / L0).astype(int)
    inner = (pos[:, 0] > 2.5 * L0) & (pos[:, 0] < 26.5 * L0) & (pos[:, 1] > 2.5 * L0)
    assert not occupied[inner & (depth == 0)].any()
    assert np.array_equal((c > 0.2) & ~occupied, c > 0.2)  # every row the centroid marks keeps its mark
    s = 0.85 * L0
    below = np.array([(i * s, -j * s) for i in range(-4, 5) for j in range(0, 5) if (i, j) != (0, 0)])
    one_sided = pairs_of(np.vstack([[0.0, 0.0], below]))
    assert not cone_occupied(one_sided, one_sided.w)[0]


def test_cone_clears_a_compressed_cluster():
    """A particle inside a density gradient, fluid on every side: columns at 0.6 l0 on
    its left (x ≤ 0), at l0 on its right, as the cluster packed against the far wall's
    corner in the 3 mm dam break. Its centroid lies > 0.2 l0 towards the dense side, so
    the centroid test alone marks it (P = 0); the cone away from the centroid holds the
    sparse side's particles, so with the cone test it is not marked."""
    dense = [(-i * 0.6 * L0, j * 0.6 * L0) for i in range(0, 7) for j in range(-6, 7)]
    sparse = [(i * L0, j * L0) for i in range(1, 5) for j in range(-4, 5)]
    pos = np.array(dense + sparse)
    centre = int(np.nonzero((pos[:, 0] == 0) & (pos[:, 1] == 0))[0][0])
    pos[[0, centre]] = pos[[centre, 0]]
    pairs = pairs_of(pos)
    assert neighbour_centroid(pairs, pairs.w, L0)[0] > 0.2
    assert cone_occupied(pairs, pairs.w)[0]
    n0 = ops.Reference.from_lattice(L0, 2.1, "square").n0
    assert ops.pnd(pairs)[0] >= n0  # compressed: the step lifts its mark (timestep._free_surface)


def run_json(args, tmp_path, name):
    out = tmp_path / name
    subprocess.run([sys.executable, "-m", "mps_petsc", *args, f"output.dir={out}"], check=True,
                   stdout=subprocess.DEVNULL, stdin=subprocess.DEVNULL)
    return out


def test_through_a_run(tmp_path):
    """The least-squares dam break at 12 mm to 0.05 s with the key null, absent and 0.2,
    and the original scheme's with 0.2."""
    import h5py

    base = ["cases/dam_break.yaml", "scheme.preset=lsmps", "time.cfl=null", "time.end=0.05", "output.every=0.05"]
    plain = run_json(base, tmp_path, "plain")
    null = run_json([*base, "scheme.free_surface.centroid=null"], tmp_path, "null")
    marked = run_json([*base, "scheme.free_surface.centroid=0.2"], tmp_path, "centroid")
    for run in (plain, null, marked):
        assert json.load(open(run / "run.json"))["status"] == "finished"

    def last(run):
        with h5py.File(run / "particles.h5", "r") as f:
            snaps = f["snapshots"]
            g = snaps[max(snaps, key=int)]
            return g["position"][:][np.argsort(g["id"][:])]

    assert np.array_equal(last(plain), last(null))
    # with the cone test as well (the key reaches the step; its effect: the unit tests above)
    cone = run_json([*base, "scheme.free_surface.centroid=0.2", "scheme.free_surface.cone=true"], tmp_path, "cone")
    assert json.load(open(cone / "run.json"))["status"] == "finished"
    # the original scheme has no surface radius of its own: the test reads the pairs' r_e weights
    original = run_json(["cases/dam_break.yaml", "time.end=0.05", "output.every=0.05",
                         "scheme.free_surface.centroid=0.2"], tmp_path, "original")
    assert json.load(open(original / "run.json"))["status"] == "finished"
    bad = subprocess.run([sys.executable, "-m", "mps_petsc", *base, "scheme.free_surface.centroid=1.5",
                          f"output.dir={tmp_path / 'bad'}"], capture_output=True, text=True, stdin=subprocess.DEVNULL)
    assert bad.returncode == 2
    assert "scheme.free_surface.centroid" in bad.stderr and "(0, 1)" in bad.stderr


def test_rank_parity_on_the_channel(tmp_path):
    """The preset on the thesis's channel with the surface rule of
    docs/results/lsmps_square.md, 50 steps on 1 and 2 ranks: the same surface marks and
    positions within test_parallel's parity bound (its derivation holds here: rtol 1e-12,
    Δt ≤ 1e-3 s, 50 steps)."""
    from conftest import CASES, run_program
    from test_parallel import PARITY_BOUND_M, last_snapshot

    keys = ["scheme.preset=lsmps", "scheme.free_surface.centroid=0.2", "scheme.free_surface.beta=0.8",
            "scheme.collision.solid_distance=0.7", "scheme.wall_normal_velocity=none",
            "scheme.wall_divergence=normal", "time.dt=1e-3", "time.cfl=0.2", "time.max_steps=50",
            "output.every=10.0", "diagnostics.every=50", "-ppe_ksp_rtol", "1e-12"]
    snaps = {}
    for n in (1, 2):
        out = tmp_path / f"np{n}"
        proc = run_program([CASES / "square_546_stabilised.yaml", *keys, f"output.dir={out}"], n=n)
        assert proc.returncode == 0, proc.stderr[-2000:]
        snaps[n], step = last_snapshot(out / "particles.h5")
        assert step == 50
    a, b = snaps[1], snaps[2]
    order_a, order_b = np.argsort(a["id"]), np.argsort(b["id"])
    assert np.array_equal(a["id"][order_a], b["id"][order_b])
    assert a["free_surface"][order_a].sum() > 0
    assert np.array_equal(a["free_surface"][order_a], b["free_surface"][order_b])
    assert np.abs(a["position"][order_a] - b["position"][order_b]).max() < PARITY_BOUND_M
