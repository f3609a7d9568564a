"""How often the dam break with the lsmps preset survives the far wall's impact, and its
front, over jittered starts: one setting against another, the same starts for both
(docs/results/solvers.md, "The least-squares PPE's BoomerAMG").

    python run_scripts/lsmps_seeds.py --run OUTDIR [L0_MM [END [SEEDS]]]   # runs (1 rank, one at a time; those already there kept), then the table
    python run_scripts/lsmps_seeds.py OUTDIR                              # the table from runs already there
    (env SETTINGS=P_max0,agg_nl1: the settings run, by the first word of their names; default all)

Runs: cases/dam_break.yaml with ``scheme.preset=lsmps`` at l0 (default 12 mm; Δt =
1e-3 s × l0 / 12 mm, fixed), to END (default 1 s), from ``particles.jitter=1e-6``
with ``particles.seed`` = 1 … SEEDS (default 8), for each setting of SETTINGS. A
jitter of 1e-6 l0 is round-off for the flow but not for its survival: which starts
pass the impact (0.31–0.36 s) is decided by differences of that size.

Columns: setting, how many runs reached END, each run's end time, the mean front RMS
of Z against the interFoam front (α = 0.5, run_scripts/lsmps_dam_break.py) over the
runs, with its spread, and the mean wall time (run.json ``wall_s``) and GMRES
iterations a step of the runs that reached END.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from lsmps_dam_break import front_against_reference, reference_front  # noqa: E402

# The preset's BoomerAMG before 25 December 2026 (HMIS + ext+i, unbounded, symmetric sweeps),
# which the settings below but multipass (its BoomerAMG since, mps_petsc.ppe) were measured against
EXT_I = ["-ppe_pc_hypre_boomeramg_interp_type", "ext+i",
         "-ppe_pc_hypre_boomeramg_relax_type_down", "symmetric-SOR/Jacobi",
         "-ppe_pc_hypre_boomeramg_relax_type_up", "symmetric-SOR/Jacobi"]
# the interpolation and sweeps of mps_petsc.ppe.LEAST_SQUARES_BOOMERAMG (its HMIS coarsening is the preset's anyway)
MULTIPASS = ["-ppe_pc_hypre_boomeramg_interp_type", "multipass",
             "-ppe_pc_hypre_boomeramg_relax_type_down", "SOR/Jacobi",
             "-ppe_pc_hypre_boomeramg_relax_type_up", "backward-SOR/Jacobi"]
SETTINGS = {  # name: overrides and flags beside the preset
    "P_max0 (HMIS + ext+i, symmetric sweeps: the preset's BoomerAMG before 25 December 2026)": EXT_I,
    "P_max4 (interpolation bounded to 4 entries a row)": [*EXT_I, "-ppe_pc_hypre_boomeramg_P_max", "4"],
    # BoomerAMG's set-up is 70 % of the preset's solve in a developed flow (2 mm, t = 0.124 s,
    # docs/results/performance.md); aggressive coarsening on the first level cuts it about 3x
    "agg_nl1 (aggressive coarsening on the first level)": [*EXT_I, "-ppe_pc_hypre_boomeramg_agg_nl", "1"],
    # ext+i interpolation reads each row's neighbours' neighbours, a cost that grows as the
    # square of the rows' width (27 entries here): multipass interpolation reads one ring;
    # one forward sweep down and one backward up is half the symmetric sweeps' work
    "multipass (multipass interpolation, forward SOR down, backward up: the preset's since)": MULTIPASS,
    # the preset's multipass set-up with its interpolation bounded to 4 entries a row: 330 -> 273 ms
    # set-up + solve on the 1e5 dam break's first PPE, the same 15 iterations; over 16 starts it
    # passed the impact 9 times against 6, at the same cost (docs/results/performance.md)
    "mpP4 (multipass as the preset's, interpolation bounded to 4 entries a row)": [
        *MULTIPASS, "-ppe_pc_hypre_boomeramg_P_max", "4"],
    # ext+i-cc: ext+i that reaches a neighbour's neighbours only where two F points share no C point
    "cc (ext+i-cc interpolation)": ["-ppe_pc_hypre_boomeramg_interp_type", "ext+i-cc", *EXT_I[2:]],
    "sor (forward SOR down, backward up; ext+i kept)": [
        "-ppe_pc_hypre_boomeramg_interp_type", "ext+i",
        "-ppe_pc_hypre_boomeramg_relax_type_down", "SOR/Jacobi",
        "-ppe_pc_hypre_boomeramg_relax_type_up", "backward-SOR/Jacobi"],
}


def _chosen() -> dict:
    names = [n for n in os.environ.get("SETTINGS", "").split(",") if n]
    return {k: v for k, v in SETTINGS.items() if not names or _name(k) in names}


def _name(setting: str) -> str:
    return setting.split(" ")[0]


def run_all(outdir: str, l0_mm: float, end: float, seeds: int) -> None:
    l0, dt = l0_mm / 1000.0, 1e-3 * l0_mm / 12.0
    for seed in range(1, seeds + 1):  # alternate the settings, so that load hits both alike
        for setting, extra in _chosen().items():
            d = os.path.join(outdir, f"{_name(setting)}_seed{seed}")
            if os.path.exists(os.path.join(d, "run.json")):
                continue  # run already (more seeds added to a folder run before)
            cmd = [sys.executable, "-m", "mps_petsc", "cases/dam_break.yaml", "scheme.preset=lsmps",
                   f"particles.spacing={l0}", f"time.dt={dt}", "time.cfl=null", f"time.end={end}",
                   "particles.jitter=1e-6", f"particles.seed={seed}", "output.every=0.05", f"output.dir={d}", *extra]
            print(" ".join(cmd[1:]), flush=True)
            subprocess.run(cmd, check=False, stdout=subprocess.DEVNULL, stdin=subprocess.DEVNULL)


def report(outdir: str) -> None:
    from mps_petsc import load

    reference = reference_front()
    print("| setting | reached the end | end times (s) | front RMS vs interFoam, mean ± std (runs) | wall (s), mean of those that reached the end | GMRES it/step |")
    print("|---|---|---|---|---|---|")
    for setting in _chosen():
        ends, rms, finished, walls, its = [], [], 0, [], []
        for seed in range(1, 100):
            d = os.path.join(outdir, f"{_name(setting)}_seed{seed}")
            if not os.path.exists(os.path.join(d, "run.json")):
                break
            summary = json.load(open(os.path.join(d, "run.json")))
            run = load(d)
            ends.append(float(run.diagnostics["time"][-1]))
            done = summary.get("status") == "finished"
            finished += done
            rms.append(front_against_reference(run, reference)[3])
            if done:
                walls.append(summary["wall_s"])
                its.append(float(np.mean(run.diagnostics["ksp_iterations"][1:])))
        if not ends:
            continue
        print(f"| {setting} | {finished} of {len(ends)} | {', '.join(f'{t:.4g}' for t in ends)} | "
              f"{np.mean(rms):.4f} ± {np.std(rms):.4f} ({len(rms)}) | "
              f"{np.mean(walls) if walls else float('nan'):.1f} | {np.mean(its) if its else float('nan'):.2f} |")


if __name__ == "__main__":
    args = sys.argv[1:]
    if not args:
        sys.exit(__doc__)
    if args[0] == "--run":
        l0_mm = float(args[2]) if len(args) > 2 else 12.0
        end = float(args[3]) if len(args) > 3 else 1.0
        seeds = int(args[4]) if len(args) > 4 else 8
        run_all(args[1], l0_mm, end, seeds)
        report(args[1])
    else:
        report(args[0])
