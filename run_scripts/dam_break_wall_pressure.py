"""The far wall's pressure in the dam break after the impact, and its noise, from a
pressure probe (``diagnostics.pressure_probes``) read every step, for both schemes
at three spacings (issue 16; docs/results/dam_break.md, "The far wall's pressure").

    python run_scripts/dam_break_wall_pressure.py --run OUTDIR [NAME ...]   # the runs (1 rank, one at a time), then the table
    python run_scripts/dam_break_wall_pressure.py OUTDIR                    # the table from runs already there
    python run_scripts/dam_break_wall_pressure.py --coherence OUTDIR        # one 6 mm run, five probes: how far the noise reaches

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

What the noise is made of (docs/results/dam_break.md, "What the far wall's noise is
not"): a second probe, ``far_wall_sensor``, at the same point with a fixed radius
(SENSOR, 9 mm: one, three and six wall particles at 12, 6, 3 mm), as a pressure sensor of
fixed size would read; the median of |p − p̄₅| beside the standard deviation (the
largest 5 % of the samples carry about half of the variance); and the lag-1
autocorrelation of p − p̄₅ (step-to-step alternation would make it negative). Besides
the two schemes: the original source with its strength held as a relaxation time
(``original_tau_*``), and single changes at 6 mm (``variant_6_*``): half the Courant
number, the collision at 0.5 l0 against walls too, the solver to 1e-10, and the
velocity-divergence source (``divergence_relaxed``, τ = 10 and 2.5 ms, at 12 and 6 mm).
"""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np

A = 0.216
END = 0.6
TAU = 1e-3 / math.sqrt(0.2)
SENSOR = 0.009  # a fixed sensor's radius (m), beside the one that scales with l0

RUNS = {}  # name: (scheme, spacing, overrides)
for l0 in (0.012, 0.006, 0.003):
    RUNS[f"original_{l0 * 1e3:g}"] = ("original", l0, [f"time.dt={1e-3 * l0 / 0.012:g}"])
for l0 in (0.012, 0.006, 0.003):
    # the same source with its strength as a relaxation time, tau = 1e-3 s / sqrt(0.2): the
    # shipped case's at 12 mm, and held as l0 (and with it dt) falls
    RUNS[f"original_tau_{l0 * 1e3:g}"] = ("original, tau", l0, [f"time.dt={1e-3 * l0 / 0.012:g}",
                                                             f"scheme.source_params={{relaxation_time: {TAU!r}}}"])
for l0 in (0.012, 0.006):
    RUNS[f"lsmps_{l0 * 1e3:g}"] = ("lsmps", l0, ["scheme.preset=lsmps", f"time.dt={1e-3 * l0 / 0.012:g}", "time.cfl=null"])
VARIANTS = {"cfl_0.075": ["time.cfl=0.075"], "solid_0.5": ["scheme.collision.solid_distance=null"],
            "rtol_1e-10": ["solver.ksp_rtol=1e-10"]}
for label, extra in VARIANTS.items():
    RUNS[f"variant_6_{label}"] = (f"original, {label}", 0.006, ["time.dt=0.0005", *extra])
for l0 in (0.012, 0.006):
    for tau in (0.01, 0.0025):
        RUNS[f"divergence_{tau:g}_{l0 * 1e3:g}"] = (f"divergence_relaxed, tau {tau * 1e3:g} ms", l0, [
            f"time.dt={1e-3 * l0 / 0.012:g}", "scheme.source=divergence_relaxed",
            f"scheme.source_params={{relaxation_time: {tau!r}}}"])


def probe(l0: float) -> str:
    at = f"at: [{4 * A + 0.5 * l0!r}, 0.016], kind: wall"
    return (f"diagnostics.pressure_probes={{far_wall: {{{at}, radius: {0.75 * l0!r}}}, "
            f"far_wall_sensor: {{{at}, radius: {SENSOR!r}}}}}")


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
    from mps_petsc.post.results import load

    print("| run | scheme | l0 (mm) | reached (s) | status | steps | wall s | impact t_i (s) | samples | "
          "mean P (Pa) | noise about the 5 ms mean (Pa) | 5 ms mean min–max (Pa) | "
          f"sensor r = {SENSOR * 1e3:g} mm: mean, noise (Pa) | median |p − p̄₅| (Pa) | lag-1 autocorrelation |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name, (scheme, l0, _) in RUNS.items():
        path = os.path.join(outdir, name)
        if not os.path.exists(os.path.join(path, "run.json")):
            continue
        run = load(path)
        summary, d = run.summary, run.diagnostics
        t, x, p = d["time"], d["front_x"], d["p_far_wall"]
        hit = np.nonzero(x / A >= 3.95)[0]
        status = summary.get("status", "?")
        fail = summary.get("failure") or {}
        if fail:
            status += f" ({fail.get('quantity')})"
        cells = ["–"] * 8
        sensor = d.get("p_far_wall_sensor", np.full(len(t), np.nan))
        if len(hit):
            ti = t[hit[0]]
            ok = np.isfinite(p)
            tt, pp = t[ok], p[ok]
            mean5 = moving_mean(tt, pp, 0.005)
            w = (tt >= ti + 0.05) & (tt <= END)
            if w.sum() > 1:
                res = pp[w] - mean5[w]
                cells = [f"{ti:.4f}", f"{int(w.sum())}", f"{pp[w].mean():.0f}", f"{res.std():.0f}",
                         f"{mean5[w].min():.0f}–{mean5[w].max():.0f}", "–", f"{np.median(np.abs(res)):.0f}",
                         f"{np.corrcoef(res[:-1], res[1:])[0, 1]:.2f}"]
                ok = np.isfinite(sensor)
                if ok.any():  # runs made before the sensor probe lack the column
                    ts, ps_ = t[ok], sensor[ok]
                    ws = (ts >= ti + 0.05) & (ts <= END)
                    cells[5] = f"{ps_[ws].mean():.0f}, {(ps_[ws] - moving_mean(ts, ps_, 0.005)[ws]).std():.0f}"
            else:
                cells[0] = f"{ti:.4f}"
        print(f"| {name} | {scheme} | {l0 * 1e3:g} | {t[-1]:.4g} | {status} | {summary.get('steps')} | "
              f"{summary.get('wall_s', math.nan):.0f} | " + " | ".join(cells) + " |")


COHERENCE = {"wall_16mm": (4 * A + 0.003, 0.016, "wall"), "wall_60mm": (4 * A + 0.003, 0.06, "wall"),
             "wall_100mm": (4 * A + 0.003, 0.10, "wall"), "floor": (0.6, -0.003, "wall"),
             "fluid": (0.8, 0.03, "fluid")}


def coherence(outdir: str) -> None:
    """The shipped case at 6 mm with the probes of COHERENCE (radius SENSOR), then the
    correlation of their p − p̄₅ after t = 0.36 s (the impact and 50 ms), a dry probe
    counted as 0."""
    from mps_petsc.post.results import load

    path = os.path.join(outdir, "coherence_6")
    probes = ", ".join(f"{k}: {{at: [{x!r}, {y!r}], kind: {kind}, radius: {SENSOR!r}}}"
                       for k, (x, y, kind) in COHERENCE.items())
    cmd = [sys.executable, "-m", "mps_petsc", "cases/dam_break.yaml", "particles.spacing=0.006", "time.dt=0.0005",
           f"time.end={END}", "diagnostics.every=1", "output.every=0.01",
           f"diagnostics.pressure_probes={{{probes}}}", f"output.dir={path}"]
    print(" ".join(cmd[1:]), flush=True)
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stdin=subprocess.DEVNULL)
    d = load(path).diagnostics
    t = d["time"]
    res = {}
    for k in COHERENCE:
        p = np.nan_to_num(d[f"p_{k}"])
        res[k] = (p - moving_mean(t, p, 0.005))[t > 0.36]
    corr = np.corrcoef([res[k] for k in COHERENCE])
    print("| probe | noise (Pa) | " + " | ".join(COHERENCE) + " |")
    print("|---|---|" + "---|" * len(COHERENCE))
    for a, k in enumerate(COHERENCE):
        print(f"| {k} | {res[k].std():.0f} | " + " | ".join(f"{c:.2f}" for c in corr[a]) + " |")


if __name__ == "__main__":
    args = sys.argv[1:]
    if args and args[0] == "--coherence":
        coherence(args[1])
        sys.exit(0)
    if args and args[0] == "--run":
        run_all(args[1], args[2:])
        args = args[1:]
    report(args[0])
