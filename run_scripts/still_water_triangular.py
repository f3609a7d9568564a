"""Still water on a triangular start lattice against the square one (issue 2).

A validation experiment, not a test. The periodic tank of
cases/still_water_periodic.yaml (0.1 m wide, 0.3 m deep, no side walls, one wall
layer and two dummy layers as the floor) is filled either as the case generates it
(square lattice, spacing l0) or, with ``--lattice triangular``, with rows √3/2·l0
apart, odd rows shifted by l0/2 (nearest neighbours l0 apart), floor rows on the same
lattice; n0, λ and N0 then come from the triangular lattice. Every 0.1 s it prints
the largest drift of a fluid particle from its start (in l0, the periodic shift
removed), the mean ½|u|², and the bottom-row pressure against ρg(H − y).

Why: run_scripts/still_water_modes.py shows the square lattice unstable against rows
sliding under the original gradient's uniform P − P̂ repulsion; the same stiffness
sum for the triangular lattice (``still_water_modes.py --shear``) is negative, i.e.
restoring. The geometry module builds square lattices only; a triangular one for
walled tanks (zig-zag side walls) is not built yet.

usage: still_water_triangular.py [--lattice square|triangular] [--end 1.0] [key=value ...]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

CASE = "cases/still_water_periodic.yaml"


def triangular_tank(l0: float, width: float, depth: float):
    """Positions and kinds of fluid rows 0…, one wall row and two dummy rows below."""
    from mps_petsc.particles import DUMMY, FLUID, WALL

    h = np.sqrt(3) / 2 * l0
    ncol = int(round(width / l0))

    def rows(k0, k1):
        k = np.arange(k0, k1)[:, None]
        c = np.arange(ncol)[None, :]
        x = (c + 0.5 + 0.5 * (k % 2)) * l0
        y = (k + 0.5) * h + 0 * c
        return np.stack([x.ravel(), y.ravel()], axis=1)

    nrow = int(depth / h + 1e-9)
    parts = [(rows(0, nrow), FLUID), (rows(-1, 0), WALL), (rows(-3, -1), DUMMY)]
    pos = np.concatenate([p for p, _ in parts])
    kind = np.concatenate([np.full(len(p), k, np.int8) for p, k in parts])
    return pos, kind, nrow * h


def triangular_reference(l0: float, ratio: float):
    """n0, λ, N0, the top-row pnd and the high-order sum on the triangular lattice."""
    from mps_petsc import operators as ops

    re = ratio * l0
    m = int(np.ceil(ratio)) + 2
    a, b = np.meshgrid(np.arange(-m, m + 1), np.arange(-m, m + 1), indexing="ij")
    a, b = a.ravel(), b.ravel()
    r = l0 * np.hypot(a + 0.5 * (b % 2), b * np.sqrt(3) / 2)
    inside = (r > 0) & (r < re)
    w = ops.weight(r[inside], re)
    return ops.Reference(l0, re, float(w.sum()), float((r[inside] ** 2 * w).sum() / w.sum()),
                         float(ops.weight(r[inside & (b <= 0)], re).sum()),
                         float((3 * re / r[inside]).sum()), int(inside.sum()))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--lattice", choices=("square", "triangular"), default="triangular")
    ap.add_argument("--end", type=float, default=1.0)
    ap.add_argument("overrides", nargs="*")
    args = ap.parse_intermixed_args(argv)

    import petsc4py

    petsc4py.init([sys.argv[0]])
    from petsc4py import PETSc

    from mps_petsc.config import load_case
    from mps_petsc.parallel import world
    from mps_petsc.particles import FLUID, ParticleSet
    from mps_petsc.simulation import Simulation

    case = load_case(CASE, args.overrides + ["output.dir=/tmp/still_water_triangular", "time.end=1e9"])
    sim = Simulation(case, world(), PETSc.COMM_WORLD)
    l0 = sim.ref.l0
    width = case["domain"]["max"][0] - case["domain"]["min"][0]
    fluid_shape = case["geometry"][0]
    depth = fluid_shape["max"][1] - fluid_shape["min"][1]
    if args.lattice == "triangular":
        pos, kind, depth = triangular_tank(l0, width, depth)
        n = len(pos)
        sim.particles = ParticleSet({"id": np.arange(n), "kind": kind, "position": pos})
        sim.ref = triangular_reference(l0, case["particles"]["radius_ratio"])
    ps = sim.particles
    order = np.argsort(ps.owned("id"))
    start = ps.owned("position")[order].copy()
    rho, g = case["physics"]["density"], float(np.hypot(*case["physics"]["gravity"]))
    print(f"{args.lattice} lattice, l0 = {l0:g} m, dt = {sim.dt:g} s: {int((ps.owned('kind') == FLUID).sum())} "
          f"fluid particles, n0 = {sim.ref.n0:.3f}, N0 = {sim.ref.count0}")
    worst, every = 0.0, 0.1
    nxt = every
    while sim.time < args.end - 1e-12:
        sim.step()
        if sim.time < nxt - 1e-9:
            continue
        nxt += every
        ps = sim.particles
        o = np.argsort(ps.owned("id"))
        fluid = ps.owned("kind")[o] == FLUID
        d = ps.owned("position")[o][fluid] - start[fluid]
        d[:, 0] -= width * np.round(d[:, 0] / width)  # periodic images
        drift = float(np.sqrt((d**2).sum(axis=1)).max() / l0)
        worst = max(worst, drift)
        u = ps.owned("velocity")[o][fluid]
        y = ps.owned("position")[o][fluid][:, 1]
        bottom = y < y.min() + 0.25 * l0
        p_exact = rho * g * (depth - y[bottom])
        err = (ps.owned("pressure")[o][fluid][bottom] - p_exact) / p_exact
        print(f"t = {sim.time:4.2f} s: max drift {drift:6.3f} l0, mean ½|u|² {0.5 * (u**2).sum(axis=1).mean():.2e} J/kg, "
              f"bottom-row P error mean {100 * err.mean():+.2f} %, max {100 * np.abs(err).max():.2f} %", flush=True)
    print(f"largest drift over {args.end:g} s: {worst:.3f} l0 ({'under' if worst < 0.5 else 'over'} the 0.5 l0 of notes §4)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
