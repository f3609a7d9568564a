"""How far the grid solver's own dam-break front moves with physics the particle runs
leave out: interFoam with free-slip walls, with a lighter air, and both, against its own
run with the reference's settings (no-slip walls, air ρ = 1) on the same grid
(docs/results/dam_break_band.md, "The grid solver's own physics").

    python run_scripts/interfoam_front_sensitivity.py --run OUTDIR N [N ...]   # the runs (a/N cells, 1 rank each, one after another), then the table
    python run_scripts/interfoam_front_sensitivity.py OUTDIR                   # the table of the runs in OUTDIR

Runs (run_scripts/peers/interfoam_dam_break.py, OpenFOAM v1912 from Debian's ``openfoam``
package, to t = 0.35 s): ``noslip_N`` (the reference's settings), ``slip_N`` (``--walls
slip``), ``air_N`` (``--rho-air 0.01``), ``slipair_N`` (both). Columns, over the reference's
times with T = t sqrt(2g/a) in [0.3, 3] (issue 16's window), for the α = 0.1, 0.5 and 0.9
fronts (the furthest x along the first cell row where the water fraction passes the level):
the mean of Z − Z_ref(α = 0.1), Z_ref the stored a/96 reference
(/work/shared/reference/dam_break_interfoam_front.csv), and the mean and RMS of Z − Z of the
same level in ``noslip_N`` (the same grid), with the run's time steps and wall time.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np

from dam_break_band import A, REFERENCE, WINDOW  # the particle runs' column, reference and window
VARIANTS = {"noslip": [], "slip": ["--walls", "slip"], "air": ["--rho-air", "0.01"],
            "slipair": ["--walls", "slip", "--rho-air", "0.01"]}
LEVELS = (("x_alpha01_m", "α = 0.1"), ("x_m", "α = 0.5"), ("x_alpha09_m", "α = 0.9"))
HERE = os.path.dirname(os.path.abspath(__file__))


def run_all(outdir: str, grids) -> None:
    for n in grids:
        for name, flags in VARIANTS.items():
            cmd = [sys.executable, os.path.join(HERE, "peers", "interfoam_dam_break.py"),
                   os.path.join(outdir, f"{name}_{n}"), "--cells-per-a", str(n), *flags]
            print(" ".join(cmd), flush=True)
            subprocess.run(cmd, check=False, stdin=subprocess.DEVNULL)


def fronts(path: str, t_ref):
    d = np.genfromtxt(os.path.join(path, "front.csv"), delimiter=",", names=True)
    return {key: np.interp(t_ref, d["t_s"], d[key]) / A for key, _ in LEVELS}


def report(outdir: str) -> None:
    ref = np.genfromtxt(REFERENCE, delimiter=",", names=True)
    keep = (ref["T"] >= WINDOW[0]) & (ref["T"] <= WINDOW[1])
    t_ref, z1 = ref["t_s"][keep], ref["Z_alpha01"][keep]
    runs = [d for d in os.listdir(outdir) if os.path.exists(os.path.join(outdir, d, "front.csv"))]
    print("| run | grid | steps | wall s | level | mean Z − Z_ref(α=0.1) | vs no-slip, same grid: mean | RMS |")
    print("|---|---|---|---|---|---|---|---|")
    for name in sorted(runs, key=lambda r: (int(r.rsplit("_", 1)[1]), list(VARIANTS).index(r.rsplit("_", 1)[0]))):
        variant, n = name.rsplit("_", 1)
        z = fronts(os.path.join(outdir, name), t_ref)
        base = os.path.join(outdir, f"noslip_{n}")
        zb = fronts(base, t_ref) if os.path.exists(os.path.join(base, "front.csv")) else None
        info = json.load(open(os.path.join(outdir, name, "result.json")))
        for key, label in LEVELS:
            vs = ["–", "–"]
            if zb is not None:
                e = z[key] - zb[key]
                vs = [f"{e.mean():+.4f}", f"{math.sqrt(float(np.mean(e * e))):.4f}"]
            print(f"| {variant} | a/{n} | {info.get('time_steps')} | {info.get('wall_s', math.nan):.0f} | {label} | "
                  f"{np.mean(z[key] - z1):+.4f} | " + " | ".join(vs) + " |")


if __name__ == "__main__":
    args = sys.argv[1:]
    if args and args[0] == "--run":
        run_all(args[1], [int(a) for a in args[2:]])
        args = [args[1]]
    if len(args) != 1:
        sys.exit(__doc__.split("\n\n")[1])
    report(args[0])
