"""The far wall's pressure in the dam break after the impact, and its noise, from a
pressure probe (``diagnostics.pressure_probes``) read every step, for both schemes
at three spacings (issue 16; docs/results/dam_break.md, "The far wall's pressure").

    python run_scripts/dam_break_wall_pressure.py --run OUTDIR [NAME ...]   # the runs (1 rank, one at a time), then the table
    python run_scripts/dam_break_wall_pressure.py OUTDIR                    # the table from runs already there

Runs: ``cases/dam_break.yaml`` as shipped (original MPS, adaptive Δt at Courant 0.15, its
cap scaled with l0) at l0 = 12, 6, 3 mm, and the ``lsmps`` preset at its measured fixed
Δt (1e-3 s · l0 / 12 mm, ``time.cfl=null``; docs/results/lsmps_dam_break.md), each to
t = 0.6 s, with one probe: ``far_wall`` at the far wall's first-layer centre line
(x = 4a + l0/2), y = 0.016 m, wall particles within 0.75 l0 (one or two of them).

Columns: the impact time t_i (the front, ``front_x``, first at Z = x/a >= 3.95); over
t_i + 0.05 s … 0.6 s, the probe's mean, and its noise: the standard deviation of
p − p̄₅, p̄₅ the mean of the probe's samples within ±2.5 ms (a 5 ms moving mean, every
step a sample); and the 5 ms mean's own range over the window (the signal the noise
rides on). No reference pressure is at hand.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np

A = 0.216
END = 0.6

RUNS = {}  # name: (scheme, spacing, overrides)
for l0 in (0.012, 0.006, 0.003):
    RUNS[f"original_{l0 * 1e3:g}"] = ("original", l0, [f"time.dt={1e-3 * l0 / 0.012:g}"])
for l0 in (0.012, 0.006):
    RUNS[f"lsmps_{l0 * 1e3:g}"] = ("lsmps", l0, ["scheme.preset=lsmps", f"time.dt={1e-3 * l0 / 0.012:g}", "time.cfl=null"])


def probe(l0: float) -> str:
    return (f"diagnostics.pressure_probes={{far_wall: {{at: [{4 * A + 0.5 * l0!r}, 0.016], kind: wall, "
            f"radius: {0.75 * l0!r}}}}}")


def run_all(outdir: str, names=()) -> None:
    for name, (_, l0, extra) in RUNS.items():
        if names and name not in names:
            continue
        cmd = [sys.executable, "-m", "mps_petsc", "cases/dam_break.yaml", *extra, f"particles.spacing={l0}",
               f"time.end={END}", "diagnostics.every=1", "output.every=0.01", probe(l0),
               f"output.dir={os.path.join(outdir, name)}"]
        print(" ".join(cmd[1:]), flush=True)
        subprocess.run(cmd, check=False, stdout=subprocess.DEVNULL, stdin=subprocess.DEVNULL)


def moving_mean(t: np.ndarray, p: np.ndarray, width: float) -> np.ndarray:
    """Mean of the samples within ±width/2 of each sample's time (t ascending)."""
    lo = np.searchsorted(t, t - 0.5 * width, side="left")
    hi = np.searchsorted(t, t + 0.5 * width, side="right")
    c = np.r_[0.0, np.cumsum(p)]
    return (c[hi] - c[lo]) / (hi - lo)


def report(outdir: str) -> None:
    import csv

    print("| run | scheme | l0 (mm) | reached (s) | status | steps | wall s | impact t_i (s) | samples | "
          "mean P (Pa) | noise about the 5 ms mean (Pa) | 5 ms mean min–max (Pa) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name, (scheme, l0, _) in RUNS.items():
        path = os.path.join(outdir, name)
        if not os.path.exists(os.path.join(path, "run.json")):
            continue
        summary = json.load(open(os.path.join(path, "run.json")))
        rows = list(csv.DictReader(open(os.path.join(path, "diagnostics.csv"))))
        t = np.array([float(r["time"]) for r in rows])
        x = np.array([float(r["front_x"]) for r in rows])
        p = np.array([float(r["p_far_wall"]) for r in rows])
        hit = np.nonzero(x / A >= 3.95)[0]
        status = summary.get("status", "?")
        fail = summary.get("failure") or {}
        if fail:
            status += f" ({fail.get('quantity')})"
        cells = ["–"] * 5
        if len(hit):
            ti = t[hit[0]]
            ok = np.isfinite(p)
            tt, pp = t[ok], p[ok]
            mean5 = moving_mean(tt, pp, 0.005)
            w = (tt >= ti + 0.05) & (tt <= END)
            if w.sum() > 1:
                cells = [f"{ti:.4f}", f"{int(w.sum())}", f"{pp[w].mean():.0f}", f"{(pp[w] - mean5[w]).std():.0f}",
                         f"{mean5[w].min():.0f}–{mean5[w].max():.0f}"]
            else:
                cells[0] = f"{ti:.4f}"
        print(f"| {name} | {scheme} | {l0 * 1e3:g} | {t[-1]:.4g} | {status} | {summary.get('steps')} | "
              f"{summary.get('wall_s', math.nan):.0f} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    args = sys.argv[1:]
    if args and args[0] == "--run":
        run_all(args[1], args[2:])
        args = args[1:]
    report(args[0])
