"""Which particles carry a run's largest pressures, and what reaches them: from the last
snapshot of a least-squares run (a diagnosis script, docs/results/dam_break_band.md, "The wall
rows' normal-velocity term over a sparse support").

    python run_scripts/lsmps_wall_rows.py RUN_DIR L0 [COUNT]

For the COUNT (default 8) particles of RUN_DIR/particles.h5's last snapshot with the largest
pressure: kind (0 fluid, 1 wall, 2 dummy, 3 body), pressure, position in l0, and their fluid
neighbours within r_e = 3.1 l0 at the snapshot's positions: how many, their distances, Σ w
against n0 (the interior lattice's, operators.Reference) and each one's pressure and velocity.
A wall or dummy row extrapolated from one fluid particle at the kernel's edge (Σ w ≪ n0) with
the normal-velocity term (scheme.wall_normal_velocity: full, ω = 1 for that particle) holds
(ρ/Δt) v d, d ≈ 3 l0: the signature of the blow-ups this script was written for. The
snapshot's positions, not the step's r*: approximate, enough to tell a sparse support.
"""
from __future__ import annotations

import os
import sys

import numpy as np

sys.path.insert(0, os.getcwd())

from mps_petsc.neighbours import PairList  # noqa: E402
from mps_petsc.operators import Reference, weight  # noqa: E402
from mps_petsc.post.results import load  # noqa: E402

RATIO = 3.1  # the least-squares preset's r_e / l0


def main(run_dir: str, l0: float, count: int = 8) -> None:
    snap = load(run_dir).snapshot(-1, ("position", "kind", "id", "pressure", "velocity"))
    t = snap.time
    pos, kind, ids, p, vel = (snap[k] for k in ("position", "kind", "id", "pressure", "velocity"))
    re, n0 = RATIO * l0, Reference.from_lattice(l0, RATIO).n0
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    pairs = PairList(pos, len(pos), 1.05 * re).at(pos, re)
    print(f"{run_dir}: last snapshot t = {t:.6g} s, {len(pos)} particles, l0 = {l0:g} m, n0 = {n0:.3f}")
    for a in np.argsort(-p)[:count]:
        sel = pairs.i == a
        js, r = pairs.j[sel], pairs.r[sel]
        fluid = kind[js] == 0
        w = weight(r[fluid], re)
        print(f"id {ids[a]} kind {kind[a]} P {p[a]:.0f} Pa at {np.round(pos[a] / l0, 2)} l0: "
              f"{fluid.sum()} fluid neighbours, Σw {w.sum():.3f} ({w.sum() / n0:.4f} n0), "
              f"r/l0 {np.round(r[fluid] / l0, 2)}")
        for b in js[fluid]:
            print(f"    fluid {ids[b]} P {p[b]:.0f} Pa, u {np.round(vel[b], 3)} m/s, at {np.round(pos[b] / l0, 2)} l0")


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    main(sys.argv[1], float(sys.argv[2]), int(sys.argv[3]) if len(sys.argv) > 3 else 8)
