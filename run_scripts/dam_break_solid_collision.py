"""The shipped dam break with the collision model's distance against walls at 0.5 l0
(the fluid pairs' distance) and 0.7 l0 (``scheme.collision.solid_distance``), over
jittered runs at 12 and 6 mm and one 3 mm run (docs/results/dam_break.md, "Droplets on
the wall's top").

    python run_scripts/dam_break_solid_collision.py --run OUTDIR   # the runs (1 rank, one at a time), then the table
    python run_scripts/dam_break_solid_collision.py OUTDIR         # the table from runs already there

Each run: ``cases/dam_break.yaml`` (adaptive Δt, Courant 0.15) with
``particles.spacing``, the case's Δt cap scaled with l0, ``particles.jitter=1e-6
particles.seed=S`` (S = 1..4; the 3 mm run unjittered) and the solid distance. Columns:
how far it got and why it stopped; the front's RMS of Z = x/a against the interFoam
front (α = 0.5, T <= 3.15; run_scripts/lsmps_dam_break.py); the far wall's pressure at
0.016 m after impact, mean ± std over the snapshots to 0.6 s (the same script).
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import subprocess
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
_spec = importlib.util.spec_from_file_location("lsmps_dam_break", os.path.join(HERE, "lsmps_dam_break.py"))
ldb = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ldb)

RUNS = {}  # name: (spacing, overrides)
for distance in (0.5, 0.7):
    for l0, seeds in ((0.012, (1, 2, 3, 4)), (0.006, (1, 2, 3, 4)), (0.003, (None,))):
        for seed in seeds:
            extra = [f"scheme.collision.solid_distance={distance}", f"time.dt={1e-3 * l0 / 0.012:g}"]
            if seed is not None:
                extra += ["particles.jitter=1e-6", f"particles.seed={seed}"]
            RUNS[f"d{distance:g}_l{l0 * 1e3:g}_s{seed or 0}"] = (l0, extra)


def run_all(outdir: str) -> None:
    for name, (l0, extra) in RUNS.items():
        path = os.path.join(outdir, name)
        if os.path.exists(os.path.join(path, "run.json")):
            continue  # done before: keep it
        cmd = [sys.executable, "-m", "mps_petsc", "cases/dam_break.yaml", f"particles.spacing={l0}", *extra,
               "output.every=0.01", f"output.dir={path}"]
        print(" ".join(cmd[1:]), flush=True)
        subprocess.run(cmd, check=False, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL)


def report(outdir: str) -> None:
    from mps_petsc import load

    reference = ldb.reference_front()
    print("| run | l0 (mm) | solid distance (l0) | seed | reached (s) | status | steps | wall s | RMS Z vs interFoam α=0.5 "
          "| far wall P at 0.016 m (Pa, n) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, (l0, extra) in RUNS.items():
        path = os.path.join(outdir, name)
        if not os.path.exists(os.path.join(path, "run.json")):
            continue
        run = load(path)
        summary = json.load(open(os.path.join(path, "run.json")))
        t, _, Z, rms, _ = ldb.front_against_reference(run, reference)
        hit = np.nonzero(Z >= 3.95)[0]
        p_mean, p_std, n = ldb.wall_pressure(run, l0, t[hit[0]]) if len(hit) else (math.nan, math.nan, 0)
        fail = summary.get("failure") or {}
        status = summary.get("status", "?") + (f" ({fail.get('quantity')})" if fail else "")
        distance, seed = name.split("_")[0][1:], name.split("_s")[-1]
        print(f"| {name} | {l0 * 1e3:g} | {distance} | {seed} | {t[-1]:.4g} | {status} | {summary.get('steps')} | {summary.get('wall_s', math.nan):.0f} | {rms:.4f} | "
              f"{p_mean:.0f} ± {p_std:.0f} ({n}) |")


if __name__ == "__main__":
    args = sys.argv[1:]
    if args and args[0] == "--run":
        run_all(args[1])
        args = args[1:]
    report(args[0])
