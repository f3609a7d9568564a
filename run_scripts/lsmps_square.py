"""The least-squares preset on the stabilised square's channel (issue 16's square figures;
docs/results/lsmps_square.md).

    python run_scripts/lsmps_square.py --run OUTDIR [NAME ...] [--ranks N] [--resume]   # the runs (1 rank each unless --ranks, one after another), then the table
    python run_scripts/lsmps_square.py OUTDIR                    # the table from runs already there
    python run_scripts/lsmps_square.py OUTDIR --figure PNG       # and C_d(t) of the 8 s runs (0.25 s moving mean)

Runs: ``cases/square_546_stabilised.yaml`` (and ``deep_*``: ``cases/square_deep_546_stabilised.yaml``,
20 % blockage) with ``scheme.preset=lsmps`` and the four
changes the preset needs on this case (OVERRIDES, each measured: without any one of
them the run stops before t = 0.2 s at 16.6 or 8.3 mm), at l0 = 16.6, 8.3 and 4.15 mm,
to t = 1 s (16.6 and 8.3 mm to 8 s too), with the case's Δt = 1e-4 s and with an adaptive Δt
(≤ 1e-3 s, Courant 0.2; and 0.1 at 16.6 and 8.3 mm); and the adaptive set again with the
pnd surface test at β = 0.8 (``beta0.8_*``):

- ``scheme.free_surface.centroid=0.2``: a compressed particle at the surface that dips
  behind the square passes the pnd test, gets a one-sided least-squares row and its
  pressure grows without bound (30 → 130 kPa in 4 steps at 8.3 mm);
- ``scheme.collision.solid_distance=0.7``: a free-surface particle (P = 0) in the cavity
  under the square creeps into the body between two of its columns, as the dam break's
  droplets did into the wall (cases/dam_break.yaml);
- ``scheme.wall_normal_velocity=none scheme.wall_divergence=normal``: the body's normal
  velocity enters the source instead of the wall pressure's extrapolation; with the
  preset's ``full`` the ring and the first fluid row form a checkerboard and C_d over
  0.1–0.3 s is 46 (16.6 mm) and 10 (8.3 mm).

Each run writes a checkpoint every 10 wall minutes (the newest two kept); ``--resume``
continues each named run from its newest one (the 4.15 mm deep channel takes hours).

Columns: mean C_d over 0.2 s to the run's end (run.json's ``mean_cd``) with the 95 % batch-means
interval of ``mps_petsc.post.analysis.drag_mean``; the step to the
next coarser spacing; momentum-balance error, levels up- and downstream (run.json, and
the means of ``h_up``, ``h_down`` over the window).
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np

from launch import ROOT, mpirun, tree_env  # this tree's package first on sys.path, the project's mpirun line

FROM = 0.2
OVERRIDES = ["scheme.preset=lsmps", "scheme.free_surface.centroid=0.2", "scheme.collision.solid_distance=0.7",
             "scheme.wall_normal_velocity=none", "scheme.wall_divergence=normal"]
FIXED = ["time.dt=1e-4", "time.cfl=null"]  # the case's own Δt
ADAPTIVE = ["time.dt=1e-3", "time.cfl=0.2"]
THESIS, DEEP = "cases/square_546_stabilised.yaml", "cases/square_deep_546_stabilised.yaml"
RUNS = {  # name: (l0, Δt overrides, end, further overrides); the thesis's channel unless the name starts with deep_
    "dt1e-4_16.6": (0.0166, FIXED, 1.0, []), "dt1e-4_8.3": (0.0083, FIXED, 1.0, []),
    "cfl0.2_16.6": (0.0166, ADAPTIVE, 1.0, []), "cfl0.2_8.3": (0.0083, ADAPTIVE, 1.0, []),
    "cfl0.2_4.15": (0.00415, ADAPTIVE, 1.0, []),
    "cfl0.1_16.6": (0.0166, ["time.dt=1e-3", "time.cfl=0.1"], 1.0, []),
    "cfl0.1_8.3": (0.0083, ["time.dt=1e-3", "time.cfl=0.1"], 1.0, []),
    "cfl0.2_16.6_8s": (0.0166, ADAPTIVE, 8.0, []), "cfl0.2_8.3_8s": (0.0083, ADAPTIVE, 8.0, []),
    "cfl0.2_4.15_8s": (0.00415, ADAPTIVE, 8.0, []),
}
# the pnd test at β = 0.8 instead of the case's 0.97, the centroid test beside it: the wake's
# sparse but surrounded particles are no longer surface
BETA = ["scheme.free_surface.beta=0.8"]
for l0, end in ((0.0166, 1.0), (0.0083, 1.0), (0.00415, 1.0), (0.0166, 8.0), (0.0083, 8.0), (0.00415, 8.0)):
    RUNS[f"beta0.8_{l0 * 1e3:g}" + ("_8s" if end > 1 else "")] = (l0, ADAPTIVE, end, BETA)
# the deep channel (not choked), the same settings over 8 s
for l0 in (0.0166, 0.0083, 0.00415):
    RUNS[f"deep_beta0.8_{l0 * 1e3:g}_8s"] = (l0, ADAPTIVE, 8.0, BETA)


def case_of(name: str) -> str:
    return DEEP if name.startswith("deep_") else THESIS


def run_all(outdir: str, names=(), ranks: int = 1, resume: bool = False) -> None:
    env = tree_env(ROOT)
    for name, (l0, dt, end, extra) in RUNS.items():
        if names and name not in names:
            continue
        launch = mpirun(ranks) if ranks > 1 else []
        cmd = [*launch, sys.executable, "-m", "mps_petsc", case_of(name), *OVERRIDES, *dt, *extra,
               f"particles.spacing={l0}", f"time.end={end}", "output.every=0.01", "diagnostics.every=10",
               "checkpoint.every_seconds=600", f"output.dir={os.path.join(outdir, name)}", *(["--resume"] if resume else [])]
        print(" ".join(cmd), flush=True)
        subprocess.run(cmd, cwd=ROOT, check=False, stdout=subprocess.DEVNULL, stdin=subprocess.DEVNULL, env=env)


def report(outdir: str) -> None:
    from mps_petsc.post.analysis import drag_mean
    from mps_petsc.post.results import load

    print("| run | l0 (mm) | status | reached (s) | particles at the end | steps | wall s | mean C_d 0.2–end | 95 % interval | step from coarser | "
          "pressure, viscous | shedding period (s) | St | balance error | h_up, h_down (m) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    previous = {}  # the last mean C_d of each Δt rule, for the step from the coarser spacing
    for name, (l0, dt, end, extra) in RUNS.items():
        path = os.path.join(outdir, name)
        if not os.path.exists(os.path.join(path, "run.json")):
            continue
        run = load(path)
        summary, d = run.summary, run.diagnostics
        t = d["time"]
        status = summary.get("status", "?")
        fail = summary.get("failure") or {}
        if fail:
            status += f" ({fail.get('quantity')})"
        w = t >= FROM
        cells = ["–"] * 8
        if w.sum() > 10:
            m = drag_mean(run)  # run.json's window, 5 batches
            interval = f"{m.half_width_95:.3f}"
            # run.json's means (every step; the csv holds every tenth); a run still going: the csv's
            mean = summary.get("mean_cd", d["cd"][w].mean())
            rule = (case_of(name), tuple(dt), end, tuple(extra))
            step = f"{mean - previous[rule]:+.3f}" if rule in previous else "–"
            previous[rule] = mean
            h = [d[k][w].mean() for k in ("h_up", "h_down")]
            err = summary.get("momentum_balance_error")
            period = "–" if m.period_s is None else f"{m.period_s:.3g}"
            if m.period_spectrum_s is not None:
                period += f" ({m.period_spectrum_s:.3g})"
            cells = [f"{mean:.3f}", f"± {interval}", step, f"{summary.get('mean_cd_pressure', np.nan):.3f}, {summary.get('mean_cd_viscous', np.nan):.4f}",
                     period, "–" if m.strouhal is None else f"{m.strouhal:.3f}",
                     f"{err:+.0%}" if err is not None else "–", f"{h[0]:.3f}, {h[1]:.3f}"]
        print(f"| {name} | {l0 * 1e3:g} | {status} | {t[-1]:.4g} | {summary.get('n_particles')} | {summary.get('steps')} | {summary.get('wall_s', 0):.0f} | "
              + " | ".join(cells) + " |")


def figure(outdir: str, png: str) -> None:
    import matplotlib

    from mps_petsc.post.results import load

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 3.6))
    for name, (l0, dt, end, extra) in RUNS.items():
        path = os.path.join(outdir, name)
        if end < 8 or name.startswith("deep_") or not os.path.exists(os.path.join(path, "diagnostics.csv")):
            continue
        run = load(path)
        t, cd = run.diagnostics["time"], run.diagnostics["cd"]
        k = max(1, int(round(0.25 / np.median(np.diff(t)))))
        smooth = np.convolve(cd, np.ones(k) / k, mode="valid")  # full windows only (no edge dip)
        t = t[k // 2: k // 2 + len(smooth)]
        mean = run.summary["mean_cd"]
        label = f"l0 = {l0 * 1e3:g} mm{', β = 0.8' if extra else ''} (mean over 0.2–8 s {mean:.2f})"
        ax.plot(t, smooth, lw=1, label=label)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("C_d, 0.25 s moving mean")
    ax.set_title("lsmps preset + OVERRIDES, adaptive Δt, thesis's channel")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    print(png)


if __name__ == "__main__":
    args = sys.argv[1:]
    if "--figure" in args:
        i = args.index("--figure")
        png = args[i + 1]
        del args[i:i + 2]
        figure(args[-1], png)
    ranks = 1
    if "--ranks" in args:
        i = args.index("--ranks")
        ranks = int(args[i + 1])
        del args[i:i + 2]
    resume = "--resume" in args
    if resume:
        args.remove("--resume")
    if args and args[0] == "--run":
        run_all(args[1], args[2:], ranks, resume)
        args = args[1:]
    report(args[0])
