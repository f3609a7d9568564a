"""One mps_petsc run of the benchmark's dam break, scored by the benchmark's front rule.

    .venv/bin/python run_scripts/peers/mps_dam_break.py OUTDIR --scheme {original,lsmps} --dx DX --ranks N [--end 0.35]
        [--courant C]

Runs ``cases/dam_break.yaml`` (the Martin & Moyce column, a = 0.216 m, tank 4a) with
``scheme.preset=<scheme>``, ``particles.spacing=DX``, Δt = 1e-3 s · DX / 0.012 m (the
Courant number of the thesis's Δt at every spacing, fixed: time.cfl=null, as
the benchmark was measured; the shipped case is adaptive since 2026-12-23; ``--courant C``
makes Δt adaptive as the shipped case is, v_max Δt / l0 ≤ C under that cap: the shipped
case's C is 0.15), to ``--end`` with a snapshot every
0.005 s, on N ranks (``python -m mps_petsc.launch N`` gives the mpirun line; one rank runs
without mpirun). The wall time ``wall_s``
is the run's own clock (run.json: set-up, steps, output; the interpreter's start-up
excluded, as for the peers), ``process_wall_s`` the whole command.
Then the front of each snapshot by ``front.particle_front`` (the rule every tool is
scored by) goes to OUTDIR/front.csv, and OUTDIR/result.json holds the run's record in
the benchmark's contract (README.md here).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, HERE)
sys.path.insert(0, ROOT)

from front import particle_front  # noqa: E402


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    p.add_argument("outdir")
    p.add_argument("--scheme", choices=("original", "lsmps"), default="original")
    p.add_argument("--dx", type=float, required=True)
    p.add_argument("--ranks", type=int, default=1)
    p.add_argument("--end", type=float, default=0.35)
    p.add_argument("--courant", type=float, default=None,
                   help="adaptive Δt at this Courant number (the shipped case: 0.15); default fixed Δt")
    # Anything else (case overrides key=value, PETSc flags -ppe_...) goes to the run as it is.
    a, extra = p.parse_known_args(argv)
    a.extra = extra
    out = os.path.abspath(a.outdir)
    run_dir = os.path.join(out, "run")
    os.makedirs(out, exist_ok=True)
    dt = 1e-3 * a.dx / 0.012
    launch = []  # one rank: plain python, as a user runs it
    if a.ranks > 1:
        launch = subprocess.run([sys.executable, "-m", "mps_petsc.launch", str(a.ranks)], cwd=ROOT,
                                capture_output=True, text=True, check=True).stdout.split()
    cmd = [*launch, sys.executable, "-m", "mps_petsc", "cases/dam_break.yaml", f"scheme.preset={a.scheme}",
           f"particles.spacing={a.dx:g}", f"time.dt={dt:.6g}",
           "time.cfl=null" if a.courant is None else f"time.cfl={a.courant:g}", f"time.end={a.end:g}", "output.every=0.005",
           "diagnostics.progress_seconds=60", f"output.dir={run_dir}", *a.extra]
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    t0 = time.perf_counter()
    with open(os.path.join(out, "log.txt"), "w") as log:
        rc = subprocess.run(cmd, cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT).returncode
    wall = time.perf_counter() - t0

    from mps_petsc import load
    from mps_petsc.particles import FLUID

    summary = {}
    if os.path.exists(os.path.join(run_dir, "run.json")):
        summary = json.load(open(os.path.join(run_dir, "run.json")))
    rows, n_fluid, size = [], 0, 0
    if os.path.exists(os.path.join(run_dir, "particles.h5")):
        run = load(run_dir)
        for k, t in enumerate(run.times):
            s = run.snapshot(k)
            fluid = s["kind"] == FLUID
            if k == 0:
                n_fluid, size = int(fluid.sum()), int(len(fluid))
            x = s["position"][fluid]
            rows.append((float(t), particle_front(x[:, 0], x[:, 1], a.dx)))
    with open(os.path.join(out, "front.csv"), "w") as f:
        f.write("t_s,x_m\n")
        for t, x in rows:
            f.write(f"{t:.6g},{x:.6g}\n")
    reached = rows[-1][0] if rows else 0.0
    ok = rc == 0 and reached >= a.end - 1e-9
    status = "ok" if ok else f"failed: exit {rc}, reached t = {reached:g} s" + (
        f" ({summary['failure'].get('quantity')})" if summary.get("failure") else "")
    steps = summary.get("steps")
    ksp_mean = None
    if os.path.exists(os.path.join(run_dir, "diagnostics.csv")):
        d = np.genfromtxt(os.path.join(run_dir, "diagnostics.csv"), delimiter=",", names=True)
        ksp_mean = float(np.mean(np.atleast_1d(d["ksp_iterations"])))
    result = {
        "tool": "mps_petsc", "method": f"MPS, scheme.preset={a.scheme}", "scheme": a.scheme,
        "resolution": f"dx={a.dx * 1e3:g}mm", "spacing_m": a.dx, "workers": a.ranks, "worker_kind": "ranks",
        "size": size, "size_kind": "particles", "n_fluid": n_fluid, "end_time_s": a.end,
        # The solve as the run's own clock has it (run.json wall_s: from the set-up of the
        # particles to the last output; the interpreter's start-up and imports excluded, as
        # PySPH's Solver.solve() is timed), and the whole command beside it.
        "wall_s": float(summary.get("wall_s", wall)), "process_wall_s": wall,
        "time_steps": steps, "status": status, "command": " ".join(cmd),
        "settings": {"dt_s": dt, "courant": a.courant, "preset": a.scheme, "extra": a.extra,
                     "petsc_options": summary.get("petsc_options"), "ksp_iterations_mean": ksp_mean,
                     "peak_rss_mb": summary.get("peak_rss_mb")},
    }
    json.dump(result, open(os.path.join(out, "result.json"), "w"), indent=1)
    print(f"mps_petsc {a.scheme} dx={a.dx:g} ranks={a.ranks}: {status}, wall {wall:.1f} s, {size} particles")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
