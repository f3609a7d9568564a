"""Where the channels' momentum-balance gap goes, stage by stage (issue 17, item 3/5;
docs/results/channel_momentum.md, "the budget").

    python run_scripts/momentum_budget.py run OUTDIR [--channels thesis deep] [--l0 16.6 8.3]
                                           [--variants nogc base] [--end 2.0] [--ranks 1]
    python run_scripts/momentum_budget.py report OUTDIR

``run``: the stabilised square cases (``thesis``: cases/square_546_stabilised.yaml, 35 %
blockage; ``deep``: cases/square_deep_546_stabilised.yaml, 20 %) with
``diagnostics.momentum_balance.budget=true``, at each spacing in mm (the density relaxation
time scaled with l0, as the cases are written: 2.24 ms × l0 / 16.6 mm), as shipped
(``base``) and without the gradient condition (3.7) (``nogc``), to ``--end`` seconds, one
run at a time. Each run goes to OUTDIR/{channel}_{l0}_{variant}.

``report``: one table from the runs' run.json: mean drag, balance, gap and the gap's parts
(module mps_petsc.momentum_balance: pressure, convection, viscous, collision, shifting,
closure), in N/m and as a share of the drag, over the case's averaging window (0.2 s to
the end).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

from launch import ROOT, mpirun, tree_env  # this tree's package first on sys.path, the project's mpirun line

CHANNELS = {"thesis": "cases/square_546_stabilised.yaml", "deep": "cases/square_deep_546_stabilised.yaml"}
VARIANTS = {"base": [], "nogc": ["scheme.gradient_condition=null"]}
TAU_PER_L0 = 0.00224 / 0.0166  # the cases' relaxation time per metre of spacing (make_square_cases.py)
PARTS = ("pressure", "convection", "viscous", "collision", "shifting", "closure")


def _name(channel: str, l0_mm: float, variant: str) -> str:
    return f"{channel}_{l0_mm:g}_{variant}"


def run(args) -> None:
    os.makedirs(args.outdir, exist_ok=True)
    env = tree_env(ROOT)  # this tree's package, even from a frozen copy
    for channel in args.channels:
        for l0_mm in args.l0:
            for variant in args.variants:
                l0 = l0_mm / 1000.0
                out = os.path.join(args.outdir, _name(channel, l0_mm, variant))
                launch = mpirun(args.ranks) if args.ranks > 1 else []
                cmd = [*launch, sys.executable, "-m", "mps_petsc", CHANNELS[channel],
                       f"particles.spacing={l0:g}", f"scheme.source_params.relaxation_time={TAU_PER_L0 * l0:.3g}",
                       *VARIANTS[variant], f"time.end={args.end}",
                       "diagnostics.momentum_balance.budget=true", f"output.dir={out}"]
                print(" ".join(cmd), flush=True)
                with open(out + ".log", "w") as fh:
                    subprocess.run(cmd, cwd=ROOT, stdout=fh, stderr=subprocess.STDOUT,
                                   stdin=subprocess.DEVNULL, check=False, env=env)


def _spacing(snapshots: str) -> float:
    """particles.spacing of the resolved case the run stored with its snapshots."""
    import h5py
    import yaml

    with h5py.File(snapshots, "r") as f:
        return float(yaml.safe_load(f.attrs["case"])["particles"]["spacing"])


def report(args) -> None:
    rows = []
    for name in sorted(os.listdir(args.outdir)):
        path = os.path.join(args.outdir, name, "run.json")
        if not os.path.exists(path):
            continue
        j = json.load(open(path))
        mb = j.get("momentum_balance") or {}
        if "budget" not in mb:
            continue
        b, drag = mb["budget"], mb["mean_drag"]
        l0_mm = 1000.0 * _spacing(os.path.join(args.outdir, name, "particles.h5"))
        rows.append((name, l0_mm, j, mb, b, drag))
    if not rows:
        sys.exit(f"momentum_budget: no run with a budget under {args.outdir}")
    head = ["run", "l0 (mm)", "window (s)", "C_d", "drag", "balance", "gap"] + list(PARTS)
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for name, l0_mm, j, mb, b, drag in sorted(rows, key=lambda r: (r[0].split("_")[0], -r[1], r[0])):
        # A control volume beside the body has no drag to compare with: N/m alone.
        share = (lambda v: f"{v:+.1f} ({100 * v / abs(drag):+.0f} %)") if drag else (lambda v: f"{v:+.1f}")  # noqa: E731
        w = mb["window"]
        window = f"{w[0]:g}–{(w[1] if w[1] is not None else j['time']):g}"
        cells = [name, f"{l0_mm:g}", window, f"{j.get('mean_cd', float('nan')):.3f}", f"{drag:.1f}",
                 f"{mb['mean_balance']:.1f}", share(b["gap"])] + [share(b["parts"][p]) for p in PARTS]
        print("| " + " | ".join(cells) + " |")
    print("\nN/m, and in brackets as a share of the mean drag (none where the control volume does not hold the body);"
          " gap = balance − drag = the sum of the parts.")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("outdir")
    r.add_argument("--channels", nargs="+", default=["thesis", "deep"], choices=sorted(CHANNELS))
    r.add_argument("--l0", nargs="+", type=float, default=[16.6, 8.3], help="spacings in mm")
    r.add_argument("--variants", nargs="+", default=["nogc", "base"], choices=sorted(VARIANTS))
    r.add_argument("--end", type=float, default=2.0)
    r.add_argument("--ranks", type=int, default=1)
    p = sub.add_parser("report")
    p.add_argument("outdir")
    args = ap.parse_args(argv)
    run(args) if args.cmd == "run" else report(args)


if __name__ == "__main__":
    main()
