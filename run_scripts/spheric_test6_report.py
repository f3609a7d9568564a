"""SPHERIC Test 6 figures from finished runs: a Markdown table and C_D(t) pictures.

Usage::

    python run_scripts/spheric_test6_report.py RUNDIR [RUNDIR ...] [--out DIR] [--labels A B ...]

Per run (its diagnostics.csv, run.json and case): particles, steps, wall seconds, ranks;
the mean C_D over the case's window [average_from, average_to] in total, pressure and
viscous parts (run.json mean_cd, mean_cd_pressure, mean_cd_viscous) and the total's
difference from the reference plateau 1.87, with the total's 95 % interval from 8
batch means of 0.5 time units (mps_petsc.post.analysis.drag_mean; the shedding period
at Re = 100, about 7, is longer than the window, so the batches carry the particle
pressure noise and the plateau's slow drift, not whole shedding cycles); the start-up peak (largest C_D for
t ≤ 1) raw and after the moving average over 0.1 time units (the notes' stated
smoothing, mps_petsc.post.plot.moving_average), with its time. The peak is sought
over t ≤ 1 (the reference's start-up peak is at 0.56; later isolated spikes of the
raw C_D, a step or two long, are not the start-up). Writes cd.png per run
(mps_petsc.post.plot.plot_cd, reference marked) into --out and, with several runs,
cd_compare.png (smoothed C_D of every run).

Reference (Re = 100; docs/spheric-test6.md): peak ≈ 8.9 near
t = 0.56, mean over 3–7 ≈ 1.87 (pressure ≈ 1.69, viscous ≈ 0.18).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import mps_petsc
from mps_petsc.post import analysis, plot

REF = plot.CD_REFERENCES["spheric_test6_re100"]
SMOOTH = 0.1  # time units: the notes' suggested moving average


def figures(run) -> dict:
    d, s, case = run.diagnostics, run.summary, run.case
    t, cd = d["time"].astype(float), d["cd"].astype(float)
    start = t <= 1.0
    sm = plot.moving_average(t, cd, SMOOTH)
    i, j = np.argmax(np.where(start, cd, -np.inf)), np.argmax(np.where(start, sm, -np.inf))
    mean = s.get("mean_cd")
    try:  # over run.json's cd_window, as mean_cd
        half = analysis.drag_mean(run, batches=8).half_width_95
    except ValueError:  # too few samples for 8 batches (a run that stopped early)
        half = None
    return {
        "run": run.outdir.name, "l0": case["particles"]["spacing"],
        "D/l0": 1.0 / case["particles"]["spacing"], "particles": s.get("n_particles"),
        "ranks": s.get("ranks"), "steps": s.get("steps"), "wall_s": s.get("wall_s"), "status": s.get("status"),
        "mean_cd": mean, "mean_cd_p": s.get("mean_cd_pressure"), "mean_cd_v": s.get("mean_cd_viscous"),
        "diff": None if mean is None else mean - REF["mean"], "half": half,
        "peak_raw": cd[i], "t_peak_raw": t[i], "peak_avg": sm[j], "t_peak_avg": t[j],
    }


def fmt(v, f="{:.3f}"):
    return "–" if v is None else (f.format(v) if isinstance(v, float) else str(v))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+")
    p.add_argument("--out", default=None, help="where the pictures go (default: each run's directory)")
    p.add_argument("--labels", nargs="*")
    a = p.parse_args(argv)
    runs = [mps_petsc.load(r) for r in a.runs]
    out = Path(a.out) if a.out else None
    if out:
        out.mkdir(parents=True, exist_ok=True)
    print("| run | D/l0 | particles | ranks | steps | wall s | mean C_D 3–7 | pressure | viscous | − 1.87 "
          "| ± 95 % | peak raw (t) | peak, 0.1-average (t) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in runs:
        f = figures(r)
        print(f"| {f['run']} | {f['D/l0']:.0f} | {fmt(f['particles'])} | {fmt(f['ranks'])} | {fmt(f['steps'])} "
              f"| {fmt(f['wall_s'], '{:.0f}')} | {fmt(f['mean_cd'])} | {fmt(f['mean_cd_p'])} | {fmt(f['mean_cd_v'])} "
              f"| {fmt(f['diff'], '{:+.3f}')} | {fmt(f['half'])} | {f['peak_raw']:.2f} ({f['t_peak_raw']:.3f}) "
              f"| {f['peak_avg']:.2f} ({f['t_peak_avg']:.3f}) |")
        plot.plot_cd(r, (out or r.outdir) / (f"cd_{f['run']}.png" if out else "cd.png"), reference=REF,
                     smooth=SMOOTH)
    if len(runs) > 1:
        dest = (out or runs[0].outdir) / "cd_compare.png"
        plot.plot_cd_compare(runs, dest, labels=a.labels or None, smooth=SMOOTH, reference=REF, ylim=(-1, 12))
        print(f"\n{dest}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
