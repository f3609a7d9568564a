"""The PPE's lumped preconditioning matrix (``-ppe_pmat_lump_tol τ``, mps_petsc.ppe) on
the dam break: error against time for each scheme and τ (docs/results/performance.md).

    python run_scripts/pmat_lumping.py --run OUTDIR [NAME ...]   # the runs (1 rank, one at a time), then the table
    python run_scripts/pmat_lumping.py OUTDIR                    # the table from runs already there

Runs: cases/dam_break.yaml at l0 = 12, 6 and 3 mm with Δt = 1e-3, 5e-4, 2.5e-4 s
fixed (time.cfl=null: the same Courant number, and the same steps whatever τ), to
0.35 s (the interFoam reference's end), with the original scheme (the case as
shipped) and the least-squares preset, for each τ of TAUS. The solve is to the same
tolerance whatever τ (rtol 1e-8; GMRES on the true residual, CG on the preconditioned
one), so τ changes the answer by the solver's tolerance only, and the front by what
that does to the run.

Columns: scheme, l0, τ, how far the run got and why it stopped, the front's RMS of
Z = x/a against the interFoam front (α = 0.5, run_scripts/lsmps_dam_break.py), the
run's wall time, the solve phase (``mps:solve`` of ``-log_view``: the matrices, the
AMG set-up and the Krylov iterations) and its share per step, the mean KSP
iterations per step.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from lsmps_dam_break import front_against_reference, reference_front  # noqa: E402

SPACINGS = ((0.012, 1e-3), (0.006, 5e-4), (0.003, 2.5e-4))
TAUS = {"original": (0.0, 0.03, 0.06), "lsmps": (0.0, 0.02, 0.03)}
SCHEME_KEYS = {"original": [], "lsmps": ["scheme.preset=lsmps"]}
END = 0.35
RUNS = {f"{scheme}_{l0 * 1000:g}mm_tau{tau:g}": (scheme, l0, dt, tau)
        for scheme, taus in TAUS.items() for l0, dt in SPACINGS for tau in taus}


def run_all(outdir: str, names=()) -> None:
    for name, (scheme, l0, dt, tau) in RUNS.items():
        if names and name not in names:
            continue
        d = os.path.join(outdir, name)
        os.makedirs(d, exist_ok=True)
        cmd = [sys.executable, "-m", "mps_petsc", "cases/dam_break.yaml", *SCHEME_KEYS[scheme],
               f"particles.spacing={l0}", f"time.dt={dt}", "time.cfl=null", f"time.end={END}",
               "output.every=0.01", f"output.dir={d}", "-ppe_pmat_lump_tol", str(tau),
               "-log_view", f":{os.path.join(d, 'log_view.txt')}"]
        print(" ".join(cmd[1:]), flush=True)
        subprocess.run(cmd, check=False, stdout=subprocess.DEVNULL, stdin=subprocess.DEVNULL)


def solve_seconds(path: str) -> float:
    """``mps:solve``'s time (max over ranks) from the run's -log_view file."""
    try:
        text = open(os.path.join(path, "log_view.txt")).read()
    except OSError:
        return float("nan")
    m = re.search(r"^mps:solve\s+\d+\s+\S+\s+(\S+)", text, re.M)
    return float(m.group(1)) if m else float("nan")


def report(outdir: str) -> None:
    from mps_petsc import load

    reference = reference_front()
    print("| scheme | l0 (mm) | τ | particles | reached (s) | status | RMS Z vs interFoam (α = 0.5) | wall (s) | "
          "solve (s) | solve per step (ms) | KSP it/step |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, (scheme, l0, dt, tau) in RUNS.items():
        path = os.path.join(outdir, name)
        if not os.path.exists(os.path.join(path, "run.json")):
            continue
        summary = json.load(open(os.path.join(path, "run.json")))
        run = load(path)
        d = run.diagnostics
        _, _, _, rms5, _ = front_against_reference(run, reference)
        steps = max(1, int(summary.get("steps", len(d["step"]))))
        solve = solve_seconds(path)
        status = summary.get("status", "?")
        if status != "finished":
            status = f"{status}: {summary.get('reason', '')}"[:60]
        print(f"| {scheme} | {l0 * 1000:g} | {tau:g} | {summary.get('n_particles', '')} | {d['time'][-1]:.4g} | "
              f"{status} | {rms5:.4f} | {summary['wall_s']:.1f} | {solve:.2f} | {1000 * solve / steps:.2f} | "
              f"{np.mean(d['ksp_iterations']):.2f} |")


if __name__ == "__main__":
    args = sys.argv[1:]
    if not args:
        sys.exit(__doc__)
    if args[0] == "--run":
        run_all(args[1], args[2:])
        report(args[1])
    else:
        report(args[0])
