"""The stress suite: stiff and extreme cases that must either finish or be stopped by a
named check, never hang and never write a non-finite number.

    .venv/bin/python run_scripts/stress.py --write      # (re)write cases/stress/*.yaml
    .venv/bin/python run_scripts/stress.py [--ranks 2] [--only NAME ...]   # run, tabulate

Each case is an ordinary case file in ``cases/stress/`` (written from the shipped
cases by ``--write``, so that what they change is stated in one place). A run's row:
finished or caught, the reason (run.json), the time reached, wall seconds, and
whether every number in particles.h5 and diagnostics.csv is finite. Writes
``out/stress/stress.md`` and ``stress.csv``.
"""

from __future__ import annotations

import argparse
import copy
import csv
import os
import subprocess
import sys
import time

import yaml

from launch import mpirun, tree_env

import mps_petsc  # noqa: E402  (this tree's: launch puts it first on sys.path)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CASES = os.path.join(ROOT, "cases")
STRESS = os.path.join(CASES, "stress")
PY = os.path.join(ROOT, ".venv", "bin", "python")
if not os.path.exists(PY):
    PY = sys.executable

PROPOSED = {"source": "proposed", "source_params": {}, "negative_pressure": "allow", "gradient_condition": 0.95}


def load(name):
    with open(os.path.join(CASES, name)) as fh:
        return yaml.safe_load(fh)


def dam(dt, end, scheme=None, **physics):
    c = load("dam_break.yaml")
    c["time"].update(dt=dt, end=end, cfl=None)  # the Δt under test, not an adaptive one
    c["scheme"].update(scheme or {})
    c["physics"].update(physics)
    c["output"]["every"] = end / 4
    return c


def cases() -> dict:
    """name -> (why, case dict). End times keep each run within minutes on 2 cores."""
    out = {}
    for dt, tag in ((1e-3, "1e-3"), (1e-4, "1e-4"), (1e-5, "1e-5")):
        out[f"dt_{tag}_original"] = (f"dam break, original MPS as shipped (relaxation 0.2), dt = {tag} s", dam(dt, 0.1))
        out[f"dt_{tag}_original_tau"] = (
            f"dam break, original MPS with the relaxation written as a time, tau = 2.24 ms, dt = {tag} s",
            dam(dt, 0.1, {"source_params": {"relaxation_time": 2.24e-3}}))
        out[f"dt_{tag}_proposed"] = (f"dam break, the thesis's proposed model, dt = {tag} s", dam(dt, 0.1, PROPOSED))
    col = dam(1e-3, 0.5)
    col["geometry"][0]["max"] = [0.108, 0.432]
    out["column_aspect_4"] = ("a water column 0.108 m wide and 0.432 m high (aspect 4), original MPS", col)
    fast = load("square_546_stabilised.yaml")
    for key in ("boundaries", "diagnostics"):
        fast[key] = copy.deepcopy(fast[key])
    fast["geometry"][0]["velocity"] = [-5.0, 0.0]
    fast["boundaries"]["inflow"]["velocity"] = [-5.0, 0.0]
    fast["boundaries"]["outflow"]["velocity"] = [-5.0, 0.0]
    fast["boundaries"]["moving_floor"]["velocity"] = [-5.0, 0.0]
    fast["diagnostics"]["drag"]["velocity"] = [-5.0, 0.0]
    fast["time"]["end"] = 0.3
    out["square_inflow_5ms"] = ("square_546_stabilised with the stream at 5 m/s (Courant 0.03 at dt 1e-4)", fast)
    for visc, tag in (("original", "explicit"), ("implicit", "implicit")):
        out[f"viscosity_1e-2_{tag}"] = (f"dam break at nu = 1e-2 m^2/s, {tag} viscosity (nu dt/l0^2 = 0.07)",
                                        dam(1e-3, 0.3, {"viscosity": visc}, viscosity=1e-2))
        out[f"viscosity_1e-1_{tag}"] = (f"dam break at nu = 1e-1 m^2/s, {tag} viscosity (nu dt/l0^2 = 0.69, above "
                                        "the explicit limit ~0.5)", dam(1e-3, 0.3, {"viscosity": visc}, viscosity=1e-1))
    fine = dam(1e-4, 0.01)
    fine["particles"]["spacing"] = 0.001
    out["dam_break_l0_1mm"] = ("dam break at l0 = 1 mm (93 312 fluid particles), dt = 1e-4 s, to t = 0.01 s", fine)
    out["dt_far_too_large"] = ("dam break at dt = 0.02 s (20x the thesis's): must be caught", dam(0.02, 1.0))
    for name, (why, c) in out.items():
        c["name"] = f"stress_{name}"
        c["output"]["dir"] = f"out/stress/{name}"
    return out


def write_cases() -> None:
    os.makedirs(STRESS, exist_ok=True)
    for name, (why, c) in cases().items():
        with open(os.path.join(STRESS, f"{name}.yaml"), "w") as fh:
            fh.write(f"# Stress suite (run_scripts/stress.py writes this file): {why}.\n")
            fh.write(yaml.safe_dump(c, sort_keys=False, default_flow_style=None, width=110))


def all_finite(out: str) -> bool:
    """Every floating-point number in particles.h5 and diagnostics.csv is finite
    (an empty diagnostics cell reads as NaN, and counts as not finite)."""
    import numpy as np

    if not os.path.isdir(out):
        return True
    r = mps_petsc.load(out)
    ok = all(bool(np.isfinite(v).all()) for v in r.diagnostics.values() if v.dtype.kind == "f")
    for snap in r:
        ok &= all(bool(np.isfinite(v).all()) for v in snap.values() if v.dtype.kind == "f")
    return ok


def run(names, ranks: int, timeout: float) -> list[dict]:
    rows = []
    env = tree_env(ROOT)
    for name in names:
        path = os.path.join(STRESS, f"{name}.yaml")
        with open(path) as fh:
            out = os.path.join(ROOT, yaml.safe_load(fh)["output"]["dir"])
        cmd = mpirun(ranks) + [PY, "-m", "mps_petsc", path, f"output.dir={out}", "diagnostics.progress_seconds=60"]
        print(f"[stress] {name} ...", flush=True)
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                  timeout=timeout, env=env, start_new_session=True)
            code, hung = proc.returncode, False
        except subprocess.TimeoutExpired:
            code, hung = None, True
        wall = time.perf_counter() - t0
        info = mps_petsc.load(out).summary if os.path.isdir(out) else {}
        status = "HUNG" if hung else {"finished": "finished", "failed": "caught"}.get(info.get("status"), f"exit {code}")
        failure = (info.get("failure") or {}).get("quantity", "")
        row = {"name": name, "status": status, "exit": code, "quantity": failure, "reason": info.get("reason", ""),
               "time": info.get("time", 0.0), "steps": info.get("steps", 0), "wall_s": wall,
               "finite": all_finite(out), "ranks": ranks, "n_particles": info.get("n_particles", 0)}
        print(f"    {status} ({failure or 'no failure'}) at t = {row['time']:.4g} s, {wall:.0f} s wall, "
              f"finite: {row['finite']}", flush=True)
        rows.append(row)
    return rows


def report(rows, out: str) -> None:
    os.makedirs(out, exist_ok=True)
    cols = ["name", "status", "exit", "quantity", "time", "steps", "wall_s", "finite", "ranks", "n_particles", "reason"]
    with open(os.path.join(out, "stress.csv"), "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for r in rows:
            w.writerow([r[c] for c in cols])
    lines = ["| case | outcome | quantity | t reached (s) | steps | wall (s) | outputs finite | reason |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        reason = r["reason"].replace("|", "/")[:160]
        lines.append(f"| {r['name']} | {r['status']} | {r['quantity'] or '–'} | {r['time']:.4g} | {r['steps']} "
                     f"| {r['wall_s']:.0f} | {'yes' if r['finite'] else 'NO'} | {reason} |")
    with open(os.path.join(out, "stress.md"), "w") as fh:
        fh.write("# Stress suite\n\n" + "\n".join(lines) + "\n")
    print("\n".join(lines))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="rewrite cases/stress/*.yaml and stop")
    ap.add_argument("--ranks", type=int, default=2)
    ap.add_argument("--only", nargs="*")
    ap.add_argument("--timeout", type=float, default=1800.0, help="seconds before a run counts as hung")
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "stress"))
    args = ap.parse_args(argv)
    if args.write:
        write_cases()
        return 0
    names = [n for n in cases() if not args.only or n in args.only]
    rows = run(names, args.ranks, args.timeout)
    report(rows, args.out)
    return 0 if all(r["status"] in ("finished", "caught") and r["finite"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
