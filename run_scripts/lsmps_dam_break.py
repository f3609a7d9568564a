"""The dam break with the least-squares preset against the grid solver's front
(docs/results/lsmps_dam_break.md).

    python run_scripts/lsmps_dam_break.py --run OUTDIR [NAME ...]   # the runs (1 rank, one at a time;
                                                                    # all, or the named ones), then the table
    python run_scripts/lsmps_dam_break.py OUTDIR         # the table from runs already there

Runs (cases/dam_break.yaml, time.dt = 1e-3 s at l0 = 12 mm and 5e-4 s at 6 mm, fixed (time.cfl=null), the same
Courant number; 2.5e-4 s at 3 mm): the preset (``scheme.preset=lsmps``) to the case's end, 1 s (at 3 mm to
0.35 s, the reference's end), and again with ``SURFACE`` (the centroid surface test, β = 0.8), the
case as shipped (original MPS) to 0.6 s (past the reference's end, 0.33 s, and past the impact for the
wall pressure), and the shipped case with particle shifting (``scheme.shifting.enabled=true``) to 0.6 s.

Columns: how far the run got; the front's RMS of Z = x/a against the interFoam front of
/work/shared/reference (its α = 0.5 and α = 0.1 levels, the model's Z interpolated at
the reference's times, T <= 3.15); against Martin & Moyce (mps_petsc.post.plot.front_error,
raw and with the experiment's T shifted by 0.175); the pressure of the far wall's first
layer at y = 0.016 m (the wall particles within 0.75 l0 of that height, their mean per
snapshot; no pressure probe exists in mps_petsc.diagnostics), mean and standard
deviation over the snapshots from 0.05 s after the front reaches the wall (Z >= 3.95)
to the run's end or 0.6 s.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np

REFERENCE = "/work/shared/reference/dam_break_interfoam_front.csv"
A = 0.216
G = 9.81
RUNS = {  # name: (spacing, dt, end, overrides)
    "lsmps_12": (0.012, 1e-3, 1.0, ["scheme.preset=lsmps"]),
    "lsmps_6": (0.006, 5e-4, 1.0, ["scheme.preset=lsmps"]),
    "original_12": (0.012, 1e-3, 0.6, []),
    "original_6": (0.006, 5e-4, 0.6, []),
    "original_3": (0.003, 2.5e-4, 0.6, []),
    "shifted_12": (0.012, 1e-3, 0.6, ["scheme.shifting.enabled=true"]),
    "shifted_6": (0.006, 5e-4, 0.6, ["scheme.shifting.enabled=true"]),
    "shifted_3": (0.003, 2.5e-4, 0.6, ["scheme.shifting.enabled=true"]),
    # the preset at 3 mm to the reference's end (T = 3.15 is t = 0.33 s)
    "lsmps_3": (0.003, 2.5e-4, 0.35, ["scheme.preset=lsmps"]),
}
# the preset with the centroid surface test and the pnd test at β = 0.8 (docs/results/lsmps_square.md):
# 12 and 3 mm unjittered, 6 mm with four jittered starts, as the preset's own 6 mm runs
SURFACE = ["scheme.preset=lsmps", "scheme.free_surface.centroid=0.2", "scheme.free_surface.beta=0.8"]
RUNS["surface_12"] = (0.012, 1e-3, 1.0, SURFACE)
for seed in (1, 2, 3, 4):
    RUNS[f"surface_6_seed{seed}"] = (0.006, 5e-4, 1.0, [*SURFACE, "particles.jitter=1e-6", f"particles.seed={seed}"])
RUNS["surface_3"] = (0.003, 2.5e-4, 0.35, SURFACE)
for seed in (1, 2, 3, 4):  # the preset alone from the same starts, to the reference's end
    RUNS[f"lsmps_6_seed{seed}"] = (0.006, 5e-4, 0.35, ["scheme.preset=lsmps", "particles.jitter=1e-6",
                                                       f"particles.seed={seed}"])


def run_all(outdir: str, names=()) -> None:
    for name, (l0, dt, end, extra) in RUNS.items():
        if names and name not in names:
            continue
        cmd = [sys.executable, "-m", "mps_petsc", "cases/dam_break.yaml", *extra, f"particles.spacing={l0}",
               f"time.dt={dt}", "time.cfl=null", f"time.end={end}", "output.every=0.01", f"output.dir={os.path.join(outdir, name)}"]
        print(" ".join(cmd[1:]), flush=True)
        subprocess.run(cmd, check=False, stdout=subprocess.DEVNULL)


def reference_front():
    data = np.genfromtxt(REFERENCE, delimiter=",", names=True)
    return data["T"], data["Z"], data["Z_alpha01"]


def front_against_reference(run, reference=None):
    """The run's front (t, x_front, Z = x/a) and its RMS of Z against the interFoam
    front's α = 0.5 and α = 0.1 levels, the model's Z interpolated at the reference's
    times T <= 3.15 (and <= the run's end)."""
    Tr, Z5, Z1 = reference if reference is not None else reference_front()
    d = run.diagnostics
    t, xf = np.asarray(d["time"]), np.asarray(d["front_x"])
    T, Z = t * math.sqrt(2 * G / A), xf / A
    keep = Tr <= min(3.15, T[-1])
    zm = np.interp(Tr[keep], T, Z)
    rms5 = float(np.sqrt(np.mean((zm - Z5[keep]) ** 2)))
    rms1 = float(np.sqrt(np.mean((zm - Z1[keep]) ** 2)))
    return t, xf, Z, rms5, rms1


def wall_pressure(run, l0: float, t_impact: float):
    """Mean and std of the far wall's first-layer pressure at y = 0.016 m (module docstring)."""
    values = []
    for k, t in enumerate(run.times):
        if t < t_impact + 0.05 or t > 0.6:
            continue
        s = run.snapshot(k)
        x, kind = s["position"], s["kind"]
        first = (kind == 1) & (np.abs(x[:, 0] - (4 * A + 0.5 * l0)) < 0.25 * l0) & (np.abs(x[:, 1] - 0.016) < 0.75 * l0)
        if first.any():
            values.append(float(s["pressure"][first].mean()))
    if not values:
        return math.nan, math.nan, 0
    return float(np.mean(values)), float(np.std(values)), len(values)


def report(outdir: str) -> None:
    from mps_petsc import load
    from mps_petsc.post.plot import front_error

    reference = reference_front()
    print("| run | l0 (mm) | Δt (s) | reached (s) | status | RMS Z vs interFoam α=0.5 | α=0.1 | "
          "RMS Z vs Martin & Moyce (raw / T−0.175) | far wall P at 0.016 m: mean ± std (Pa, n) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, (l0, dt, end, _) in RUNS.items():
        path = os.path.join(outdir, name)
        if not os.path.exists(os.path.join(path, "run.json")):
            continue
        run = load(path)
        summary = json.load(open(os.path.join(path, "run.json")))
        t, xf, Z, rms5, rms1 = front_against_reference(run, reference)
        mm_raw = front_error(t, xf, A, [0.0, -G])
        mm_sh = front_error(t, xf, A, [0.0, -G], shift=0.175)
        hit = np.nonzero(Z >= 3.95)[0]
        p_mean, p_std, n = wall_pressure(run, l0, t[hit[0]]) if len(hit) else (math.nan, math.nan, 0)
        fail = summary.get("failure") or {}
        status = summary.get("status", "?") + (f" ({fail.get('quantity')})" if fail else "")
        print(f"| {name} | {l0 * 1e3:g} | {dt:g} | {t[-1]:.4g} | {status} | {rms5:.3f} | {rms1:.3f} | "
              f"{mm_raw:.3f} / {mm_sh:.3f} | {p_mean:.0f} ± {p_std:.0f} ({n}) |")


if __name__ == "__main__":
    args = sys.argv[1:]
    if args and args[0] == "--run":
        run_all(args[1], args[2:])
        args = args[1:]
    report(args[0])
