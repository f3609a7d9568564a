#!/usr/bin/env bash
# Dam break at l0 = 0.012, 0.006, 0.003 m on 1 and 2 ranks, then a table of the front
# error against Martin & Moyce, wall time and KSP iterations (a validation run, not a
# test: about 20 minutes on 2 cores).  usage: run_scripts/validate_dam_break.sh [OUTROOT]
set -euo pipefail
cd "$(dirname "$0")/.."
root=${1:-out/validation}
run_scripts/setup.sh --check >/dev/null || run_scripts/setup.sh
dirs=()
# One case file at three spacings (mps_petsc/snap.py), dt scaled with l0 and fixed
# (time.cfl=null: docs/results/dam_break.md was measured so, before the case went adaptive).
for spec in "dam_break 0.012 1.0e-3" "dam_break_l0_006 0.006 5.0e-4" "dam_break_l0_003 0.003 2.5e-4"; do
  read -r c l0 dt <<<"$spec"
  for np in 1 2; do
    d="$root/${c}_np$np"
    NP=$np run_scripts/run.sh cases/dam_break.yaml "output.dir=$d" particles.spacing=$l0 time.dt=$dt time.cfl=null \
        diagnostics.progress_seconds=60 || echo "$d: exit status $?"
    dirs+=("$d")
  done
done
.venv/bin/python run_scripts/summarize_runs.py "${dirs[@]}" | tee "$root/summary.md"
