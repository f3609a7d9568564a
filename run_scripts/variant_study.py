"""The variant study of thesis §4.2: every MPS model on the square, at Δt = 1e-3 and 1e-4 s.

    .venv/bin/python run_scripts/variant_study.py [--ranks 2] [--out out/variant_study] [--only NAME ...]

Each row is an ordinary run (``mpirun -n RANKS python -m mps_petsc CASE overrides``)
in its own output directory. What the table reports comes from the run's own files:
the survival time and the failure from run.json (the stability checks name the
quantity: particles through a wall or body, particles leaving the domain, pressure or
velocity blow-up, pnd collapse, KSP divergence), the mean C_d from diagnostics.csv
(over all steps, as the thesis averages, and over t ≥ 0.2 s where the run got there).
The thesis's numbers (Figs. 4.5–4.10, §4.2.4) stand beside ours. Writes
``variant_study.md``, ``variant_study.csv`` and ``cd_dt_1e-3.png``, ``cd_dt_1e-4.png``.
"""

from __future__ import annotations

import argparse
import csv
import os
import shutil
import subprocess
import sys
import time

from launch import mpirun, tree_env

import mps_petsc  # noqa: E402  (this tree's: launch puts it first on sys.path)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PY = os.path.join(ROOT, ".venv", "bin", "python")
if not os.path.exists(PY):
    PY = sys.executable

SCEN1 = ["scheme.laplacian=original", "scheme.viscosity=original", "scheme.source=high_source"]
SCEN2 = ["scheme.source=high_source"]

# name, case, overrides, thesis (survival at 1e-3, 1e-4; mean Cd at 1e-3, 1e-4; observation)
ROWS = [
    ("scenario 1: CMPS+HS (Case 3 set-up)", "square_case3", SCEN1,
     (None, None, None, None, "particles penetrate domain boundaries")),
    ("scenario 2: CMPS+HS+HL+HV (Case 3 set-up)", "square_case3", SCEN2,
     (None, None, None, None, "particles leave suddenly the domain")),
    ("scenario 3 = Case 3: CMPS+HS+HL+HV+ECS", "square_case3", [],
     ("72 ms", "63 ms", 4.31, 17.06, "better, still the issues above")),
    ("Case 1 (369 particles, v = 2.081 m/s)", "square_case1", [],
     ("495 ms", "189 ms", 0.47, 0.62, "solid penetration, particles leave")),
    ("Case 2 (579 particles, deeper)", "square_case2", [],
     ("873 ms", "54 ms", 0.47, 4.95, "solid penetration, blow-up at 1e-4")),
    ("proposed model, 546", "square_546", [],
     (None, "1 s", None, 2.1, "stable (dt = 1e-4 only)")),
    ("proposed model, 2281 (l0 = 0.0083 m)", "square_2281", [],
     (None, "1 s", None, None, "stable (dt = 1e-4 only)")),
    ("proposed source on CMPS+HL+HV (the project's pairing, not the thesis's), 546", "square_546_cmps_hl", [],
     (None, None, None, None, "not in the thesis")),
    # The stabilised case runs 8 s as shipped (it studies C_d); this table is the thesis's 1 s.
    ("proposed, stabilised (beyond the thesis), 546", "square_546_stabilised", ["time.end=1.0"],
     (None, None, None, None, "not in the thesis")),
    ("proposed, stabilised (beyond the thesis), 2281", "square_546_stabilised",
     ["particles.spacing=0.0083", "scheme.source_params.relaxation_time=0.00112", "time.end=1.0"],  # tau_for(l0)
     (None, None, None, None, "not in the thesis")),
]
DTS = (1e-3, 1e-4)


def slug(name: str, dt: float) -> str:
    keep = "".join(c if c.isalnum() else "_" for c in name.lower())
    return f"{'_'.join(filter(None, keep.split('_')))[:60]}__dt_{dt:.0e}"


def run_one(case: str, overrides: list[str], dt: float, out: str, ranks: int) -> dict:
    if os.path.exists(out):
        shutil.rmtree(out)
    cmd = mpirun(ranks) + [PY, "-m", "mps_petsc", os.path.join(ROOT, "cases", f"{case}.yaml"),
                           f"output.dir={out}", f"time.dt={dt}", "diagnostics.every=1",
                           "diagnostics.progress_seconds=60", *overrides]
    t0 = time.perf_counter()
    env = tree_env(ROOT)  # this tree's package, even from a frozen copy
    proc = subprocess.run(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    wall = time.perf_counter() - t0
    result = mps_petsc.load(out) if os.path.isdir(out) else None
    info = result.summary if result is not None else {}
    diag = result.diagnostics if result is not None else {}
    after = diag["step"] > 0 if "cd" in diag else []
    cds = [float(c) for c in diag["cd"][after]] if "cd" in diag else []
    late = [float(c) for c, t in zip(diag["cd"][after], diag["time"][after]) if t >= 0.2 - 1e-9] if cds else []
    failure = info.get("failure") or {}
    if not info or info.get("status") == "running":  # the program itself broke: say so
        failure = {"quantity": f"crashed (exit {proc.returncode}): {proc.stderr.strip().splitlines()[-1:]}"}
        info = {**info, "status": "failed"}
    return {"exit": proc.returncode, "status": info.get("status", "no run.json"),
            "survived": failure.get("time", info.get("time", 0.0)),
            "failure": failure.get("quantity", "") if info.get("status") == "failed" else "",
            "reason": info.get("reason", ""), "mean_cd_all": sum(cds) / len(cds) if cds else float("nan"),
            "mean_cd_02": sum(late) / len(late) if late else float("nan"), "wall_s": wall,
            "steps": info.get("steps", 0), "ranks": ranks, "n_particles": info.get("n_particles", 0),
            "times": [float(t) for t in diag["time"][after]] if cds else [], "cds": cds}


def fmt(v, spec=".3g"):
    return "–" if v is None or v != v else format(v, spec)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ranks", type=int, default=1, help="ranks of the literature-variant rows (default 1)")
    ap.add_argument("--proposed-ranks", type=int, default=2, help="ranks of the proposed model's rows (default 2)")
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "variant_study"))
    ap.add_argument("--only", nargs="*", help="run only rows whose case name is listed")
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    results = []
    for name, case, overrides, thesis in ROWS:
        if args.only and case not in args.only:
            continue
        for k, dt in enumerate(DTS):
            out = os.path.join(args.out, "runs", slug(name, dt))
            print(f"[variant study] {name}, dt = {dt:g} s ...", flush=True)
            ranks = args.proposed_ranks if "proposed" in name else args.ranks
            r = run_one(case, overrides, dt, out, ranks)
            r.update(name=name, case=case, dt=dt, overrides=" ".join(overrides),
                     thesis_survived=thesis[k], thesis_cd=thesis[2 + k], thesis_obs=thesis[4])
            print(f"    {r['status']}: t = {r['survived']:.4g} s, {r['failure'] or 'no failure'}, "
                  f"mean Cd {fmt(r['mean_cd_all'])} (all) {fmt(r['mean_cd_02'])} (t >= 0.2 s), "
                  f"{r['wall_s']:.0f} s wall", flush=True)
            results.append(r)
    write_outputs(results, args.out)
    return 0


def write_outputs(results: list[dict], out: str) -> None:
    cols = ["name", "case", "overrides", "dt", "ranks", "n_particles", "status", "survived", "failure",
            "mean_cd_all", "mean_cd_02", "steps", "wall_s", "thesis_survived", "thesis_cd", "thesis_obs", "reason"]
    with open(os.path.join(out, "variant_study.csv"), "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for r in results:
            w.writerow([r[c] for c in cols])
    lines = ["| model | Δt (s) | survived (s) | failure detected | mean C_d (all steps) | mean C_d (t ≥ 0.2 s) "
             "| thesis: survived | thesis: mean C_d | thesis: observation | wall (s), ranks |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| {r['name']} | {r['dt']:g} | {r['survived']:.4g} | {r['failure'] or 'none (finished)'} "
                     f"| {fmt(r['mean_cd_all'])} | {fmt(r['mean_cd_02'])} | {r['thesis_survived'] or '–'} "
                     f"| {fmt(r['thesis_cd'])} | {r['thesis_obs']} | {r['wall_s']:.0f}, {r['ranks']} |")
    with open(os.path.join(out, "variant_study.md"), "w") as fh:
        fh.write("# Variant study: the square of thesis §4.2\n\n" + "\n".join(lines) + "\n")
    print("\n".join(lines))
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:  # pragma: no cover
        return
    for dt in DTS:
        rs = [r for r in results if r["dt"] == dt and r["cds"]]
        if not rs:
            continue
        fig, ax = plt.subplots(figsize=(8, 4.5))
        for r in rs:
            ax.plot(r["times"], r["cds"], lw=0.7, label=f"{r['name']} ({r['survived']:.3g} s)")
        # the thesis's 1 s mean at 546 particles; no band: the channel is choked, so no
        # literature value is a target here (docs/results/channel_momentum.md)
        ax.axhline(2.1, color="0.5", ls="--", lw=0.8, label="thesis, proposed model, 546: 2.1")
        ax.set_ylim(-10, 30)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("C_d")
        ax.set_title(f"Drag coefficient of the square, Δt = {dt:g} s")
        ax.legend(fontsize=6)
        fig.tight_layout()
        fig.savefig(os.path.join(out, f"cd_dt_{dt:.0e}.png"), dpi=120)
        plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
