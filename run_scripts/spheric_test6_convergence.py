"""SPHERIC Test 6 (Re = 100): the ensemble mean C_D over t = 3-7 against D/l0, one curve
per refinement path, from the member runs of studies/spheric_test6_ensemble.yaml
(docs/results/spheric_test6.md, "Refined at a fixed Courant number, and with shifting").

    python run_scripts/spheric_test6_convergence.py [RUNS_DIR] [--out PNG]

Paths (group, variant, case): the shipped case (Δt = min(0.01, Courant 0.2)), the case at
Δt = 0.1 l0/U (the groups coarse/D10 and courant_*), and the case with particle shifting
(groups shift*). Each point: the mean of run.json ``mean_cd`` over the members that
reached t = 7 in one piece, with the 95 % interval of that mean (Student's t, n − 1
degrees of freedom; no bar for one member); the reference's 1.87 as a line. Prints the
table it plots. "In one piece": |C_D| < 50 over the member's last 0.1 time units (the
start-up peak is ~10, the plateau's noise ±3); one shipped-case member at D/l0 = 20
reached t = 7 while blowing up (its last steps −30, −219, −379) and is counted as stopped.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path

from mps_petsc.statistics import t975

REFERENCE = 1.87
PATHS = {  # label: the (group, variant) cells that make it, by case name D<D/l0>
    "shipped case (Δt ≤ 0.01, Courant 0.2)": [("coarse", "original"), ("fine", "original")],
    "Δt = 0.1 l0/U": [("coarse", "original", "D10"), ("courant_fine", "c01"), ("courant_finest", "c01")],
    "particle shifting": [("shift", "shifting"), ("shift_finest", "shifting")],
}


BLOWN_UP = 50.0  # |C_D| over the last 0.1 time units (module docstring)


def member_mean(outdir: Path) -> tuple | None:
    """run.json (mean_cd, mean_cd_pressure, mean_cd_viscous) of a member that reached its
    end in one piece, else None."""
    try:
        summary = json.loads((outdir / "run.json").read_text())
        with open(outdir / "diagnostics.csv") as fh:
            rows = list(csv.DictReader(fh))
    except (OSError, ValueError):
        return None
    if summary.get("status") != "finished" or not rows:
        return None
    t_end = float(rows[-1]["time"])
    tail = [abs(float(r["cd"])) for r in rows if float(r["time"]) >= t_end - 0.1]
    if max(tail) >= BLOWN_UP:
        return None
    return tuple(float(summary[k]) for k in ("mean_cd", "mean_cd_pressure", "mean_cd_viscous"))


def points(runs: Path, members):
    """(D/l0, mean, half-width, n, planned, pressure part, viscous part) for the cells of
    one path, by D/l0."""
    out = []
    for m in members:
        for case_dir in sorted((runs / m[0]).glob(f"{m[2] if len(m) > 2 else 'D*'}__{m[1]}__case__np1__m00")):
            case = case_dir.name.split("__")[0]
            dirs = sorted(case_dir.parent.glob(f"{case}__{m[1]}__case__np1__m*"))
            parts = [v for v in (member_mean(d) for d in dirs) if v is not None]
            if not parts:
                continue
            means = [v[0] for v in parts]
            n = len(means)
            mean = sum(means) / n
            sd = math.sqrt(sum((v - mean) ** 2 for v in means) / (n - 1)) if n > 1 else math.nan
            half = t975(n - 1) * sd / math.sqrt(n) if n > 1 else math.nan
            out.append((int(case[1:]), mean, half, n, len(dirs), sum(v[1] for v in parts) / n,
                        sum(v[2] for v in parts) / n))
    return sorted(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="?", default="out/studies/spheric_test6_ensemble/runs",
                    help="the study's runs folder")
    ap.add_argument("--out", default="out/studies/spheric_test6_ensemble/cd_convergence.png")
    args = ap.parse_args()
    runs = Path(args.runs)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    print("| path | D/l0 | members at t = 7 (of those run) | mean C_D 3–7 | ± 95 % | pressure | viscous | − 1.87 |")
    print("|---|---|---|---|---|---|---|---|")
    for k, (label, members) in enumerate(PATHS.items()):
        pts = points(runs, members)
        for d, mean, half, n, planned, cd_p, cd_v in pts:
            bar = "–" if math.isnan(half) else f"{half:.3f}"
            print(f"| {label} | {d} | {n} of {planned} | {mean:.3f} | {bar} | {cd_p:.3f} | {cd_v:.3f} | "
                  f"{100 * (mean / REFERENCE - 1):+.1f} % |")
        if pts:
            x = [p[0] * (1 + 0.015 * (k - 1)) for p in pts]  # a small offset keeps the bars apart
            ax.errorbar(x, [p[1] for p in pts], yerr=[0 if math.isnan(p[2]) else p[2] for p in pts],
                        marker="o", capsize=3, label=label)
    ax.axhline(REFERENCE, color="k", lw=0.8, ls="--", label="reference 1.87")
    ax.set_xscale("log")
    ax.set_xticks([10, 15, 20, 30])
    ax.set_xticklabels(["10", "15", "20", "30"])
    ax.set_xlabel("D / l0")
    ax.set_ylabel("mean C_D, t = 3–7 (members' mean, 95 % interval)")
    ax.set_title("SPHERIC Test 6, Re = 100, original scheme", fontsize=10)
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=130)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
