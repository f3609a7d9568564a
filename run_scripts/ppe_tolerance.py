"""The PPE's KSP tolerance and BoomerAMG options against accuracy and time, from rest and from a
developed flow, original scheme (issue 18, "cheaper pressure solves at equal accuracy";
docs/results/performance.md, "the step in a developed flow").

    python run_scripts/ppe_tolerance.py seeds OUTDIR [--l0 0.003] [--seeds 4] [--end 0.35] [--rtols 1e-8 1e-6 1e-4]
                                         [--set NAME="-ppe_... -ppe_..." ...]
    python run_scripts/ppe_tolerance.py steps OUTDIR --checkpoint FILE [--steps 100] [--repeat 2] [--rtols ...]
                                         [--set NAME="-ppe_... -ppe_..." ...] [--no-onestep] [--ranks N]
    python run_scripts/ppe_tolerance.py report OUTDIR

``seeds``: cases/dam_break.yaml as shipped (adaptive Δt, Courant 0.15) at ``--l0``, from
``particles.jitter=1e-6`` starts (``particles.seed`` = 1 … SEEDS), once per ``-ppe_ksp_rtol``
and per ``--set`` of flags, 1 rank, one run at a time, the settings alternated within each seed
so that load hits them alike. A jitter of 1e-6 l0 is a sample of the same flow: the spread over the seeds is the
front's own run-to-run scatter, against which a tolerance's effect is judged. Per run: the
end reached, the front's RMS of Z = x/a against the interFoam front (α = 0.5 and 0.1,
run_scripts/lsmps_dam_break.front_against_reference), the mean CG iterations a step, the
whole run's wall time and the solve phase (``mps:solve`` of ``-log_view``).

``steps``: from a checkpoint of a developed flow (``--checkpoint``, e.g. the 1e5-particle dam
break at t = 0.14 s; any case: the runs use the case the checkpoint holds, on ``--ranks``),
(a) one step at each tolerance and at rtol 1e-12, whose pressures (sorted by particle id)
give the solver's own error, max |P − P_1e-12| / max P; (b) STEPS
steps at each tolerance (and each further ``--set`` of PETSc flags, e.g. BoomerAMG's), REPEAT
times, alternated, for the time a step and its phases.

``report``: the tables from the runs under OUTDIR (seeds/, onestep/, steps/).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.path.insert(0, ROOT)

from bench_report import phase_times  # noqa: E402
from launch import mpirun, tree_env  # noqa: E402
from lsmps_dam_break import front_against_reference, reference_front  # noqa: E402

EXACT_RTOL = 1e-12  # the one-step reference solve: four orders below the tightest tolerance studied


def _run(args: list[str], log: str, ranks: int = 1, case: str = "cases/dam_break.yaml") -> None:
    """One run of ``case``; more than one rank under the project's mpirun line (run_scripts/launch.py)."""
    launch = mpirun(ranks) if ranks > 1 else []
    cmd = [*launch, sys.executable, "-m", "mps_petsc", case, *args]
    print(" ".join(cmd), flush=True)
    env = tree_env(ROOT)  # this tree's package, even from a frozen copy
    with open(log, "w") as fh:
        subprocess.run(cmd, cwd=ROOT, stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, check=False, env=env)


def _tag(rtol: float) -> str:
    return f"rtol{rtol:g}"


def _settings(rtols: list[float], settings) -> list[tuple[str, list[str]]]:
    return [(_tag(r), ["-ppe_ksp_rtol", f"{r:g}"]) for r in rtols] + list(settings)


def run_seeds(out: str, l0: float, seeds: int, end: float, rtols: list[float], settings=()) -> None:
    for seed in range(1, seeds + 1):
        for name, flags in _settings(rtols, settings):
            d = os.path.join(out, "seeds", f"{name}_seed{seed}")
            os.makedirs(d, exist_ok=True)
            _run([f"particles.spacing={l0:g}", f"time.end={end:g}", "particles.jitter=1e-6", f"particles.seed={seed}",
                  "output.every=0.05", "diagnostics.progress_seconds=600", f"output.dir={d}",
                  *flags, "-log_view", f":{d}/log_view.txt"], os.path.join(d, "stdout.txt"))


def run_steps(out: str, checkpoint: str, steps: int, repeat: int, rtols: list[float],
              settings: list[tuple[str, list[str]]] = (), onestep: bool = True, ranks: int = 1) -> None:
    from mps_petsc.checkpoint import read_header

    header = read_header(checkpoint)
    start = header.step
    # The case the checkpoint was written with, as resolved then (its overrides included).
    os.makedirs(out, exist_ok=True)
    case = os.path.join(out, "case.yaml")
    with open(case, "w") as fh:
        fh.write(header.case_yaml)
    common = ["--restart", checkpoint, "output.every=100.0", "diagnostics.progress_seconds=600",
              "checkpoint.every_steps=null"]
    for rtol in [EXACT_RTOL, *rtols] if onestep else []:  # (a) one step each
        d = os.path.join(out, "onestep", _tag(rtol))
        os.makedirs(d, exist_ok=True)
        _run([*common, f"time.max_steps={start + 1}", f"output.dir={d}", "-ppe_ksp_rtol", f"{rtol:g}"],
             os.path.join(d, "stdout.txt"), ranks, case)
    every = _settings(rtols, settings)
    for r in range(1, repeat + 1):  # (b) STEPS steps each, alternated
        for name, flags in every:
            d = os.path.join(out, "steps", f"{name}_np{ranks}_run{r}")
            os.makedirs(d, exist_ok=True)
            _run([*common, f"time.max_steps={start + steps}", f"output.dir={d}", *flags,
                  "-log_view", f":{d}/log_view.txt"], os.path.join(d, "stdout.txt"), ranks, case)


def _last_pressure(d: str):
    from mps_petsc import load

    run = load(d)
    s = run.snapshot(len(run.times) - 1)
    order = np.argsort(s["id"])
    return s["pressure"][order]


def report(out: str) -> None:
    from mps_petsc import load

    seeds_dir = os.path.join(out, "seeds")
    if os.path.isdir(seeds_dir):
        reference = reference_front()
        print("| rtol | seed | reached (s) | status | steps | CG it/step | RMS Z vs interFoam α=0.5 | α=0.1 | wall (s) | solve (s) |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        groups: dict[str, list] = {}
        for name in sorted(os.listdir(seeds_dir)):
            d = os.path.join(seeds_dir, name)
            if not os.path.exists(os.path.join(d, "run.json")):
                continue
            summary = json.load(open(os.path.join(d, "run.json")))
            if summary["status"] == "running":
                continue
            run = load(d)
            rms5, rms1 = front_against_reference(run, reference)[3:5]
            it = float(np.mean(run.diagnostics["ksp_iterations"]))
            solve = phase_times(os.path.join(d, "log_view.txt")).get("mps:solve", float("nan"))
            rtol, seed = name.split("_seed")
            rtol = rtol[4:] if rtol.startswith("rtol") else rtol
            print(f"| {rtol} | {seed} | {summary['time']:.4g} | {summary['status']} | {summary['steps']} | {it:.2f} | "
                  f"{rms5:.4f} | {rms1:.4f} | {summary['wall_s']:.1f} | {solve:.1f} |")
            groups.setdefault(rtol, []).append((summary["status"] == "finished", rms5, it, summary["wall_s"], solve))
        print("\n| rtol | reached the end | RMS α=0.5, mean ± std | CG it/step | wall (s), mean | solve (s), mean |")
        print("|---|---|---|---|---|---|")
        for rtol, rows in groups.items():
            ok, rms, it, wall, solve = (np.array(c, float) for c in zip(*rows))
            print(f"| {rtol} | {int(ok.sum())} of {len(ok)} | {rms.mean():.4f} ± {rms.std(ddof=1) if len(rms) > 1 else 0:.4f} | "
                  f"{it.mean():.2f} | {wall.mean():.1f} | {solve.mean():.1f} |")
    one = os.path.join(out, "onestep")
    if os.path.isdir(one):
        p_exact = _last_pressure(os.path.join(one, _tag(EXACT_RTOL)))
        print(f"\nOne step from the checkpoint, against rtol {EXACT_RTOL:g} (max P = {p_exact.max():.6g} Pa):\n")
        print("| rtol | CG iterations | max abs(P − P_exact) (Pa) | / max P | RMS (Pa) |")
        print("|---|---|---|---|---|")
        for name in sorted(os.listdir(one), key=lambda n: -float(n[4:])):
            d = os.path.join(one, name)
            p = _last_pressure(d)
            diff = p - p_exact
            it = int(load(d).diagnostics["ksp_iterations"][-1])
            print(f"| {name[4:]} | {it} | {np.abs(diff).max():.3g} | {np.abs(diff).max() / p_exact.max():.2e} | "
                  f"{np.sqrt(np.mean(diff ** 2)):.3g} |")
    steps_dir = os.path.join(out, "steps")
    if os.path.isdir(steps_dir):
        print("\nSteps from the checkpoint (s a step: the run's steps' wall over their number; phases over the run):\n")
        print("| run | particles | steps | s/step | µs/particle-step | CG it/step | solve (s) | PCSetUp (s) | PCApply (s) |")
        print("|---|---|---|---|---|---|---|---|---|")
        for name in sorted(os.listdir(steps_dir)):
            d = os.path.join(steps_dir, name)
            if not os.path.exists(os.path.join(d, "run.json")):
                continue
            run = load(d)
            diag = run.diagnostics
            wall, step = np.asarray(diag["wall_s"]), np.asarray(diag["step"])
            n_steps = int(step[-1] - step[0])  # from the restart's first row (diagnostics.every apart)
            per_step = (wall[-1] - wall[0]) / n_steps
            n = int(run.summary["n_particles"])
            t = phase_times(os.path.join(d, "log_view.txt"), ("mps:solve", "PCSetUp", "PCApply"))
            print(f"| {name} | {n} | {n_steps} | {per_step:.4f} | {per_step / n * 1e6:.2f} | "
                  f"{np.mean(diag['ksp_iterations'][1:]):.2f} | {t.get('mps:solve', np.nan):.2f} | "
                  f"{t.get('PCSetUp', np.nan):.2f} | {t.get('PCApply', np.nan):.2f} |")


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    p.add_argument("what", choices=("seeds", "steps", "report"))
    p.add_argument("outdir")
    p.add_argument("--l0", type=float, default=0.003)
    p.add_argument("--seeds", type=int, default=4)
    p.add_argument("--end", type=float, default=0.35)
    p.add_argument("--rtols", type=float, nargs="+", default=[1e-8, 1e-6, 1e-4])
    p.add_argument("--checkpoint")
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--repeat", type=int, default=2)
    p.add_argument("--set", action="append", default=[], metavar="NAME=FLAGS",
                   help="a further setting, its PETSc flags in one string (repeatable)")
    p.add_argument("--no-onestep", action="store_true", help="steps: skip the one-step solver error")
    p.add_argument("--ranks", type=int, default=1, help="steps: ranks of each run")
    a = p.parse_args(argv)
    out = os.path.abspath(a.outdir)
    settings = [(text.split("=", 1)[0], text.split("=", 1)[1].split()) for text in a.set]
    if a.what == "seeds":
        run_seeds(out, a.l0, a.seeds, a.end, a.rtols, settings)
    elif a.what == "steps":
        if not a.checkpoint:
            p.error("steps needs --checkpoint FILE")
        run_steps(out, os.path.abspath(a.checkpoint), a.steps, a.repeat, a.rtols, settings, not a.no_onestep,
                  a.ranks)
    report(out)


if __name__ == "__main__":
    main()
