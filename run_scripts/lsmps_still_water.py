"""Summary of run_scripts/lsmps_still_water.sh's runs (docs/results/lsmps_still_water.md):
per run, the largest drift of any fluid particle over all snapshots (in l0), the bottom
row's pressure error after settling (snapshots at t >= 0.5 s; mean over the snapshots
of the row's mean error, and the largest error of any bottom particle) against ρg(h − y)
with h the block's depth (as mps_petsc.post.analysis) and with h the top particles'
height (where P = 0 is imposed), the kinetic energy per unit mass at the end and the
largest speed at the end.
    usage: python run_scripts/lsmps_still_water.py RUNDIR [RUNDIR ...]"""

import sys

import numpy as np

from mps_petsc import load
from mps_petsc.post.analysis import hydrostatic

SETTLED = 0.5  # s: the tank is hydrostatic from the first step; the first half second is left out


def summary(d: str) -> str:
    run = load(d)
    rows = hydrostatic(run)
    first, last = run.snapshot(0), run.snapshot(-1)
    fl0 = first["kind"] == 0
    y0 = first["position"][fl0, 1]
    l0 = run.case["particles"]["spacing"]
    h_top = y0.max() - y0.min() + 0.5 * l0  # top particles' height above the floor
    block = next(s for s in run.case["geometry"] if s["type"] == "fluid_block")
    h_block = block["max"][1] - block["min"][1]
    late = [r for r in rows if r.time >= SETTLED - 1e-9]
    mean = np.mean([r.mean_rel_error for r in late])
    worst = max(r.max_rel_error for r in late)
    # the same against h_top: P/(ρg(h_top − y)) = (1 + e) (h_block − y)/(h_top − y), y = l0/2
    f = (h_block - 0.5 * l0) / (h_top - 0.5 * l0)
    mean_top = np.mean([(1 + r.mean_rel_error) * f - 1 for r in late])
    drift = max(r.max_drift for r in rows)
    fl = last["kind"] == 0
    vmax = np.hypot(*last["velocity"][fl].T).max()
    return (f"| {h_block:g} | {l0 * 1000:g} | "
            f"{last.time:g} | {drift:.2e} | {mean:+.4f} | {worst:.4f} | {mean_top:+.2e} | "
            f"{rows[-1].kinetic_energy:.2e} | {vmax:.2e} |")


if __name__ == "__main__":
    print("| depth (m) | l0 (mm) | t end (s) | largest drift (l0) | bottom P error, mean (h block) | max | "
          "mean (h top particles) | KE end (J/kg) | v_max end (m/s) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for d in sys.argv[1:]:
        print(summary(d))
