"""The work-precision table and picture of the peers benchmark.

    .venv/bin/python run_scripts/peers/report.py OUT

Reads every OUT/<tool>/<run>/result.json + front.csv (the contract in README.md here)
and writes OUT/work_precision.md, OUT/work_precision.csv and OUT/work_precision.png:
for each run its wall time and the front errors of front.py —
- ``vs_foam``: RMS of Z over T in [0.3, 3] against the finest interFoam run of this
  benchmark (its α = 0.5 front; ``vs_foam_band`` is the distance to the band between
  its α = 0.1 and 0.9 fronts, zero inside it);
- ``vs_ref``: the same against the shipped grid-solver reference
  (/work/shared/reference, interFoam at a/96, α = 0.5);
- ``vs_mm`` / ``vs_mm_shift``: RMS against Martin & Moyce, raw and with the
  experiment's T − 0.175 (its gate opening; front.martin_moyce_rms).
Wall time is each tool's solve, start-up excluded (``solve_seconds``); the CSV
keeps each runner's ``wall_s`` too (interFoam: meshing and set-up included). Then the target of the issue: for each accuracy level a peer reaches (each peer run's
``vs_foam``), the fastest mps_petsc run at least as accurate, and its wall time over the
fastest peer run that reaches that level.
"""

from __future__ import annotations

import csv
import glob
import json
import math
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.dirname(os.path.dirname(HERE)))

import front  # noqa: E402

REFERENCE = "/work/shared/reference/dam_break_interfoam_front.csv"
GATE_SHIFT = -0.175


def solve_seconds(r):
    """The solve's wall time, start-up excluded, by each runner's own clock: mps_petsc
    run.json wall_s, PySPH Solver.solve(), interFoam the interFoam process."""
    return float(r.get("solver_wall_s", r["wall_s"]))


def load_runs(out):
    runs = []
    for path in sorted(glob.glob(os.path.join(out, "*", "*", "result.json"))):
        d = os.path.dirname(path)
        r = json.load(open(path))
        r["dir"] = os.path.relpath(d, out)
        fpath = os.path.join(d, "front.csv")
        r["front"] = np.genfromtxt(fpath, delimiter=",", names=True) if os.path.exists(fpath) else None
        r["solve_s"] = solve_seconds(r)
        runs.append(r)
    return runs


def band_distance(T, Z, T_ref, lo, hi, window=front.T_WINDOW):
    """RMS over T_ref in the window of the distance of Z(T_ref) outside [min, max] of
    the two band edges (zero inside the band)."""
    keep = (T_ref >= window[0]) & (T_ref <= window[1])
    if len(T) == 0 or T[-1] < window[1] - 1e-9:
        return math.nan
    z = np.interp(T_ref[keep], T, Z)
    a, b = np.minimum(lo[keep], hi[keep]), np.maximum(lo[keep], hi[keep])
    d = np.where(z < a, a - z, np.where(z > b, z - b, 0.0))
    return float(np.sqrt(np.mean(d * d)))


def score(runs):
    """Scores ``runs``; returns the finest interFoam run (the yardstick) or None."""
    foam = [r for r in runs if r["tool"].startswith("OpenFOAM") and r["status"] == "ok" and r["front"] is not None]
    finest = min(foam, key=lambda r: (r["spacing_m"], r["workers"])) if foam else None
    for r in foam:  # the finest grid is the yardstick, not a competitor
        r["is_reference"] = abs(r["spacing_m"] - finest["spacing_m"]) < 1e-12
    score_against(runs, finest)
    return finest


def score_against(runs, finest):
    ref = np.genfromtxt(REFERENCE, delimiter=",", names=True)
    if finest is not None:
        f = finest["front"]
        Tf, Zf = front.to_TZ(f["t_s"], f["x_m"])
        _, Zf1 = front.to_TZ(f["t_s"], f["x_alpha01_m"])
        _, Zf9 = front.to_TZ(f["t_s"], f["x_alpha09_m"])
    for r in runs:
        r.update(vs_foam=math.nan, vs_foam_band=math.nan, vs_ref=math.nan, vs_mm=math.nan, vs_mm_shift=math.nan)
        if r["front"] is None or r["front"].size < 2:
            continue
        t, x = r["front"]["t_s"], r["front"]["x_m"]
        T, Z = front.to_TZ(t, x)
        r["vs_ref"] = front.rms_against(T, Z, ref["T"], ref["Z"])
        r["vs_mm"] = front.martin_moyce_rms(t, x)
        r["vs_mm_shift"] = front.martin_moyce_rms(t, x, GATE_SHIFT)
        if finest is not None:
            r["vs_foam"] = front.rms_against(T, Z, Tf, Zf)
            r["vs_foam_band"] = band_distance(T, Z, Tf, Zf1, Zf9)


def label(r):
    if r["tool"] == "mps_petsc":
        return f"mps_petsc {r.get('scheme', '')}"
    return r["tool"].split(" v")[0].replace(" 1.0b2", "") + " " + r["method"].split(" ")[0]


def series_key(r):
    return (label(r), r["workers"], r["worker_kind"])


def target(runs):
    """Rows (peer run, its error, fastest peer time at that error, fastest mps_petsc
    run at that error, ratio)."""
    ok = [r for r in runs if r["status"] == "ok" and math.isfinite(r["vs_foam"])]
    peers = [r for r in ok if r["tool"] != "mps_petsc" and not r.get("is_reference")]
    mine = [r for r in ok if r["tool"] == "mps_petsc"]
    rows = []
    for p in sorted(peers, key=lambda r: r["vs_foam"]):
        e = p["vs_foam"]
        fastest_peer = min(r["solve_s"] for r in peers if r["vs_foam"] <= e)
        cand = [m for m in mine if m["vs_foam"] <= e]
        best = min(cand, key=lambda m: m["solve_s"]) if cand else None
        rows.append((p, e, fastest_peer, best, best["solve_s"] / fastest_peer if best else math.nan))
    return rows


def write(out, runs, finest):
    cols = ["tool", "method", "resolution", "workers", "worker_kind", "size", "size_kind", "time_steps", "solve_s", "wall_s",
            "status", "vs_foam", "vs_foam_band", "vs_ref", "vs_mm", "vs_mm_shift", "dir"]
    with open(os.path.join(out, "work_precision.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in runs:
            w.writerow([r.get(c) for c in cols])

    def fmt(v, p=3):
        return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else (f"{v:.{p}f}" if isinstance(v, float) else str(v))

    lines = ["# Work-precision: the Martin & Moyce dam break to t = 0.35 s", ""]
    if finest is not None:
        lines += [f"Accuracy is scored against the finest interFoam run of this benchmark ({finest['resolution']}, "
                  f"{finest['workers']} {finest['worker_kind']}, `{finest['dir']}`): RMS of Z = x/a over T = 0.3–3; "
                  "band = distance outside its α = 0.1–0.9 band; ref = the shipped reference (interFoam a/96, α = 0.5); "
                  "M&M = Martin & Moyce, raw and with the experiment's T − 0.175. Front rule: front.py.", ""]
    lines += ["| tool | method | resolution | workers | size | steps | solve wall (s) | status | RMS vs finest interFoam | band | vs ref | vs M&M raw | M&M T−0.175 |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(runs, key=lambda r: (label(r), r["workers"], -r["spacing_m"])):
        lines.append(f"| {r['tool']} | {r['method']} | {r['resolution']} | {r['workers']} {r['worker_kind']} | "
                     f"{r['size']} {r['size_kind']} | {r.get('time_steps') or '–'} | {r['solve_s']:.1f} | {r['status']} | "
                     f"{fmt(r['vs_foam'])} | {fmt(r['vs_foam_band'])} | {fmt(r['vs_ref'])} | {fmt(r['vs_mm'])} | {fmt(r['vs_mm_shift'])} |")
    lines += ["", "## The target: mps_petsc's wall time at each accuracy a peer reaches", "",
              "| peer run | its RMS vs finest interFoam | fastest peer at that RMS (s) | fastest mps_petsc at that RMS | its wall (s) | ratio (target ≤ 1/3) |",
              "|---|---|---|---|---|---|"]
    for p, e, tp, best, ratio in target(runs):
        b = f"{best['method']} {best['resolution']} {best['workers']} {best['worker_kind']}" if best else "none reaches it"
        lines.append(f"| {p['method']} {p['resolution']} {p['workers']} {p['worker_kind']} | {e:.3f} | {tp:.1f} | {b} | "
                     f"{fmt(best['solve_s'], 1) if best else '–'} | {fmt(ratio, 2)} |")
    open(os.path.join(out, "work_precision.md"), "w").write("\n".join(lines) + "\n")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 5), sharex=True)
    series = {}
    for r in runs:
        if r["status"] == "ok":
            series.setdefault(series_key(r), []).append(r)
    markers = "osD^v<>ph*"
    for k, (key, rs) in enumerate(sorted(series.items())):
        rs = sorted(rs, key=lambda r: r["solve_s"])
        name = f"{key[0]}, {key[1]} {key[2]}"
        ls = "-" if key[1] == 1 else "--"
        for ax, col in zip(axes, ("vs_foam", "vs_mm")):
            # the yardstick's own grid scores ~0 against itself: left out of that panel
            pts = [(r["solve_s"], r[col]) for r in rs if math.isfinite(r[col]) and r[col] > 0
                   and not (col == "vs_foam" and r.get("is_reference"))]
            if pts:
                ax.plot(*zip(*pts), ls, marker=markers[k % len(markers)], label=name)
    for ax, title in zip(axes, ("RMS of Z vs the finest interFoam front", "RMS of Z vs Martin & Moyce (raw)")):
        if ax.lines:
            ax.set_xscale("log")
            ax.set_yscale("log")
        ax.set_xlabel("wall time of the solve (s)")
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle("Dam break (a = 0.216 m) to t = 0.35 s: front error against wall time, one invocation")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "work_precision.png"), dpi=130)


def ksp_table(out, runs):
    """The PPE-choice runs (OUT/ksp): the same scores, with the mean KSP iterations."""
    lines = ["", "## The PPE's tolerance and AMG choices (mps_petsc, 1 rank)", "",
             "| run | scheme | extra flags | wall (s) | KSP it/step | status | RMS vs finest interFoam | vs ref | vs M&M raw |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(runs, key=lambda r: r["dir"]):
        s = r.get("settings", {})
        it = s.get("ksp_iterations_mean")
        lines.append(f"| {r['dir']} | {r.get('scheme')} | `{' '.join(s.get('extra', []))}` | {r['solve_s']:.1f} | "
                     f"{it if it is None else round(it, 2)} | {r['status']} | {r['vs_foam']:.4f} | {r['vs_ref']:.4f} | {r['vs_mm']:.4f} |")
    with open(os.path.join(out, "work_precision.md"), "a") as f:
        f.write("\n".join(lines) + "\n")


def main(out):
    every = load_runs(out)
    runs = [r for r in every if not r["dir"].startswith("ksp" + os.sep)]
    ksp = [r for r in every if r["dir"].startswith("ksp" + os.sep)]
    finest = score(runs)
    score_against(ksp, finest)
    write(out, runs, finest)
    if ksp:
        ksp_table(out, ksp)
    limit = os.path.join(out, "machine_limit", "machine_limit.md")
    with open(os.path.join(out, "work_precision.md"), "a") as f:
        if os.path.exists(os.path.join(out, "machine.txt")):
            f.write("\n## The machine\n\n```\n" + open(os.path.join(out, "machine.txt")).read() + "```\n")
        if os.path.exists(limit):
            f.write("\n" + open(limit).read())
        for scheme in ("original", "lsmps"):
            bench = os.path.join(out, f"step_{scheme}", "bench.md")
            if os.path.exists(bench):
                f.write(f"\n## The whole step, scheme {scheme} (run_scripts/bench.sh)\n\n" + open(bench).read())
    print(open(os.path.join(out, "work_precision.md")).read())


if __name__ == "__main__":
    main(sys.argv[1])
