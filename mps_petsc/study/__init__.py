"""Studies: a matrix of ordinary runs, their error against their cost.

Usage::

    python -m mps_petsc.study STUDY.yaml [--out DIR] [--dry-run] [--reuse] [--group NAME ...] [--report]

A study file names base cases (resolutions), variants (named sets of ``key=value``
overrides), solver option sets (named lists of PETSc flags), rank counts and one error
metric (:mod:`mps_petsc.study.metrics`), at the top level or per entry of ``groups``
(a group takes the top level's value for a key it does not set)::

    name: solvers
    output: out/studies/solvers        # default out/studies/<name>
    timeout_s: 3600                    # per run
    overrides: [time.end=1.0]          # for every run
    cases: [cases/dam_break.yaml]
    variants: {original: []}           # name -> [key=value, ...] or {key: value}
    solvers: {cg_hypre: -ppe_ksp_type cg -ppe_pc_type hypre}   # name -> flags
    ranks: [2]
    metric: front_rms                  # or {name: hydrostatic, settle_time: 0.2}

Every combination is one run of ``mpirun -n R python -m mps_petsc CASE overrides
output.dir=OUT/runs/<group>/<case>__<variant>__<solver>__np<R> flags``, one after
the other (timings are then comparable). Per run the study collects case, variant,
solver, ranks, particles, steps, wall time, KSP iterations, status and the error, and
after each run rewrites ``study.csv``, ``study.md`` and ``error_vs_time.png`` in
OUT (:mod:`mps_petsc.study.report`). A run that fails is a row with its status and
reason. Where a group has several solvers, each run's pressure is compared particle
by particle with the first solver's run of the same case, variant and ranks.

The study file is checked before anything runs, every case with every variant's
overrides included (:mod:`mps_petsc.study.file`); a mistake is one line on stderr
naming the file and the key, exit status 2. Exit status 0 when the study ran to the
end (whatever its runs did), 130 when interrupted. Nothing here imports mpi4py or
initialises PETSc: every run, and the case check, is a subprocess.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time

from ..errors import CaseError
from ..launch import mpirun_command
from .file import RunSpec, Study, load_study, plan  # noqa: F401  (the API, re-exported)

EXIT_OK, EXIT_USAGE, EXIT_INTERRUPTED = 0, 2, 130

# --------------------------------------------------------------------- running


def command(run: RunSpec, python: str = sys.executable) -> list[str]:
    """The run's command line: :func:`mps_petsc.launch.mpirun_command` and the solver."""
    return (mpirun_command(run.ranks) + [python, "-m", "mps_petsc", run.case_path] + run.overrides
            + [f"output.dir={run.outdir}"] + run.flags)


def _kill(proc, grace=10.0):
    """SIGTERM the run's process group (mpirun forwards it), then SIGKILL."""
    for sig, wait in ((signal.SIGTERM, grace), (signal.SIGKILL, 5.0)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=wait)
            return
        except subprocess.TimeoutExpired:
            continue


def finished_before(run: RunSpec) -> dict | None:
    """The result an earlier study recorded for ``run`` (its ``study_run.json``), if that
    was the same command and left a run.json; else None."""
    marker = run.outdir / "study_run.json"
    if not marker.is_file() or not (run.outdir / "run.json").is_file():
        return None
    try:
        old = json.loads(marker.read_text())
    except ValueError:
        return None
    cmd = command(run)
    if old.get("command") != cmd[cmd.index("-m"):]:
        return None
    return {**old["result"], "reused": True}


def execute(run: RunSpec, timeout_s: float, reuse: bool = False) -> dict:
    """Run one case (or reuse a finished one with the same command); return
    ``{exit_code, elapsed_s, timed_out, load_before, reused}``. The run's stdout and
    stderr go to ``study.log`` in its output dir; ``study_run.json`` records the
    command so that ``--reuse`` knows what made the directory."""
    cmd = command(run)
    marker = run.outdir / "study_run.json"
    if reuse:
        old = finished_before(run)
        if old is not None:
            return old
    if run.outdir.exists():
        shutil.rmtree(run.outdir)  # no stale file of an earlier run may be read as this one's
    run.outdir.mkdir(parents=True)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    t0 = time.monotonic()
    timed_out = False
    with open(run.outdir / "study.log", "w") as log:
        log.write("$ " + shlex.join(cmd) + "\n")
        log.flush()
        # env: this interpreter's start-up environment. Should anything here have
        # initialised MPI, its singleton variables (PMIX_*, OMPI_MCA_ess) are in the C
        # environment only, and a child mpirun that inherited them would exit 1 at once.
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True, env=dict(os.environ))
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            timed_out = True
            _kill(proc)
        except BaseException:  # Ctrl-C: take the run down with the study
            _kill(proc, grace=3.0)
            raise
    result = {"exit_code": proc.returncode, "elapsed_s": time.monotonic() - t0,
              "timed_out": timed_out, "load_before": load}
    # The command from "-m" on: the mpirun path and the interpreter may differ between
    # machines without making the run another one.
    marker.write_text(json.dumps({"command": cmd[cmd.index("-m"):], "result": result}, indent=1))
    return {**result, "reused": False}


# ------------------------------------------------------------------------ main


def _parser():
    p = argparse.ArgumentParser(
        prog="python -m mps_petsc.study",
        description="Run a study (a matrix of cases, variants, PETSc option sets and rank "
                    "counts) and write study.csv, study.md and error_vs_time.png.")
    p.add_argument("study", help="the study file (YAML)")
    p.add_argument("--out", metavar="DIR", help="output directory (default: the study's output key)")
    p.add_argument("--dry-run", action="store_true", help="check the study and print its runs; run nothing")
    p.add_argument("--reuse", action="store_true",
                   help="keep runs whose directory holds a run of the same command")
    p.add_argument("--group", action="append", metavar="NAME",
                   help="run only this group (repeatable); the tables also hold the other groups' "
                        "runs that an earlier or concurrent study finished")
    p.add_argument("--report", action="store_true",
                   help="run nothing: rewrite the tables from the runs already in the output directory")
    return p


def _say(text):
    print(f"[study] {text}", flush=True)


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        study = load_study(args.study, args.out)
        runs = plan(study)
    except CaseError as exc:
        print(f"mps_petsc.study: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if args.group:
        unknown = sorted(set(args.group) - {g.name for g in study.groups})
        if unknown:
            print(f"mps_petsc.study: {study.path}: --group: no group named {', '.join(unknown)} "
                  f"(groups: {', '.join(g.name for g in study.groups)})", file=sys.stderr)
            return EXIT_USAGE
    if args.dry_run:
        for i, r in enumerate(runs, 1):
            print(f"{i:3d} {r.label}  (l0 = {r.spacing:g} m, metric {r.group.metric})")
            print("    " + shlex.join(command(r)))
        _say(f"{study.path}: valid, {len(runs)} runs")
        return EXIT_OK
    from . import report as study_report

    study.output.mkdir(parents=True, exist_ok=True)
    todo = [] if args.report else [r for r in runs if not args.group or r.group.name in args.group]
    chosen = {id(r) for r in todo}
    for r in runs:  # what is already there (other groups, --report): rows, not runs
        if id(r) not in chosen:
            old = finished_before(r)
            if old is not None:
                r.row = study_report.collect(r, old)
    _say(f"{study.name}: {len(todo)} of {len(runs)} runs into {study.output}")
    status = EXIT_OK
    try:
        for i, r in enumerate(todo, 1):
            _say(f"{i}/{len(todo)} {r.label} ...")
            r.row = study_report.collect(r, execute(r, study.timeout_s, args.reuse))
            study_report.finish(study, runs)
            _say(f"{i}/{len(todo)} {r.label}: {study_report.one_line(r.row)}")
    except KeyboardInterrupt:
        _say("interrupted: the table holds the runs that finished")
        status = EXIT_INTERRUPTED
    paths = study_report.finish(study, runs)
    print(paths["md"].read_text())
    for line in study_report.order_lines(runs):
        _say(line)
    for p in paths.values():
        _say(f"wrote {p}")
    return status

