"""Seed a particle-scale mode into the still tank and print its amplitude (docs/lsmps.md,
"The modes beside walls and below the free surface").

cases/hydrostatic.yaml with scheme.preset=lsmps (and any overrides), run in-process on
one rank. At rest, the pattern's velocity is added and the step loop runs:

- ``wall``: the normal velocity (x) of the first fluid column beside each side wall,
  +a, −a, … row by row (into the fluid on even rows);
- ``surface``: the vertical velocity of the row below the top row, ±a column by column.

Every EVERY steps it prints the pattern's amplitude (the mean of the pattern's sign
times the velocity over its particles), the largest drift (in l0) and v_max, and at
the end the growth rate fitted over the second half (log amplitude against t).

    usage: python run_scripts/lsmps_modes_seed.py wall|surface [STEPS [EVERY [AMPLITUDE]]] [key=value ...]
    e.g.   python run_scripts/lsmps_modes_seed.py wall 150 50 1e-6 scheme.dummy_pressure=false
"""

import sys
from pathlib import Path

import numpy as np
import petsc4py

petsc4py.init([sys.argv[0]])
from petsc4py import PETSc  # noqa: E402

from mps_petsc.config import load_case  # noqa: E402
from mps_petsc.parallel import world  # noqa: E402
from mps_petsc.particles import FLUID  # noqa: E402
from mps_petsc.simulation import Simulation  # noqa: E402

CASE = Path(__file__).resolve().parents[1] / "cases" / "hydrostatic.yaml"


def main(argv):
    what = argv[0]
    nums = [a for a in argv[1:] if "=" not in a]
    overrides = [a for a in argv[1:] if "=" in a]
    steps = int(nums[0]) if len(nums) > 0 else 150
    every = int(nums[1]) if len(nums) > 1 else 50
    amp0 = float(nums[2]) if len(nums) > 2 else 1e-6
    case = load_case(str(CASE), ["scheme.preset=lsmps", "output.dir=/tmp/lsmps_modes_unused"] + overrides)
    sim = Simulation(case, world(), PETSc.COMM_WORLD)
    ps, n = sim.particles, sim.particles.n_own
    l0 = case["particles"]["spacing"]
    fl = ps["kind"][:n] == FLUID
    x0, ids0 = ps["position"][:n].copy(), ps["id"][:n].copy()
    col = np.rint((x0[:, 0] - x0[fl, 0].min()) / l0).astype(int)
    row = np.rint((x0[:, 1] - x0[fl, 1].min()) / l0).astype(int)
    if what == "wall":
        on = fl & ((col == 0) | (col == col[fl].max()))
        sign = (-1.0) ** row * np.where(col == 0, 1.0, -1.0)  # along the normal into the fluid
        comp = 0
    elif what == "surface":
        on = fl & (row == row[fl].max() - 1)
        sign, comp = (-1.0) ** col, 1
    else:
        raise SystemExit("the pattern is wall or surface")
    ps["velocity"][:n][on, comp] += amp0 * sign[on]

    def amplitude():
        order = np.argsort(ps["id"][: ps.n_own])
        idx = order[np.searchsorted(ps["id"][: ps.n_own][order], ids0)]
        u, x = ps["velocity"][: ps.n_own][idx], ps["position"][: ps.n_own][idx]
        drift = np.hypot(*(x - x0)[fl].T).max() / l0
        return float(np.mean((sign * u[:, comp])[on])), drift, float(np.hypot(*u[fl].T).max())

    hist = []
    print(f"pattern {what}, amplitude {amp0:g} m/s, overrides {overrides}")
    for k in range(1, steps + 1):
        sim.step()
        if k % every == 0:
            a, drift, vmax = amplitude()
            hist.append((sim.time, a))
            print(f"step {k:5d}  t = {sim.time:.3f} s  amplitude {a:+.3e} m/s  drift {drift:.2e} l0  "
                  f"v_max {vmax:.2e} m/s", flush=True)
    h = np.array(hist)
    half = h[len(h) // 2:]
    if len(half) >= 2 and np.all(half[:, 1] != 0):
        rate = np.polyfit(half[:, 0], np.log(np.abs(half[:, 1])), 1)[0]
        doubling = f"doubling {np.log(2) / rate:.3f} s" if rate > 0 else f"halving {np.log(2) / -rate:.3f} s"
        print(f"growth rate {rate:+.2f} /s ({doubling}); amplitude x{h[-1, 1] / amp0:.3g} over {h[-1, 0]:.3f} s")


if __name__ == "__main__":
    main(sys.argv[1:])
