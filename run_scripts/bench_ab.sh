#!/usr/bin/env bash
# Benchmark (not a test): the step's cost of this checkout against an earlier commit,
# interleaved on the same machine (this machine's timings vary by 10-25 % from run to
# run, so only runs taken side by side compare).
#
#   run_scripts/bench_ab.sh COMMIT [OUTROOT]
#     env: REPEAT=3 (runs each), STEPS=20, SPACING=0.001 (the dam break at ~1e5
#          particles; 0.0003 for ~1e6), NP=1 (ranks), SCHEME=original (scheme.preset),
#          EXTRA="..." (further overrides or PETSc flags, given to both)
#
# COMMIT is checked out with `git worktree` under OUTROOT (default out/bench_ab) and runs
# with this checkout's virtual environment; the runs alternate A (COMMIT), B (this
# checkout), A, B, ... after a warm-up step on each; each side's table comes from run_scripts/bench_report.py (median
# run, with the min-max of µs per particle-step), followed by the phases of every run.
# The worktree stays for the next call (git worktree remove OUTROOT/tree_SHA drops it).
set -euo pipefail
cd "$(dirname "$0")/.."
here=$(pwd)
commit=${1:?usage: run_scripts/bench_ab.sh COMMIT [OUTROOT]}
root=${2:-out/bench_ab}
repeat=${REPEAT:-3}
steps=${STEPS:-20}
l0=${SPACING:-0.001}
np=${NP:-1}
scheme=${SCHEME:-original}
run_scripts/setup.sh --check >/dev/null || run_scripts/setup.sh
sha=$(git rev-parse --short "$commit")
tree="$root/tree_$sha"
if [[ ! -d "$tree" ]]; then
  mkdir -p "$root"
  git worktree add --detach "$tree" "$sha" >/dev/null
fi
ln -sfn "$here/.venv" "$tree/.venv"
dt=$(python3 -c "print(1e-3 * $l0 / 0.012)")   # the thesis case's Courant number
echo "A = $sha, B = $(git rev-parse --short HEAD)$(git diff --quiet || echo ' + uncommitted changes'); dx = $l0, $np rank(s), $steps steps, $repeat runs each"
echo "machine load before: $(cut -d' ' -f1-3 /proc/loadavg), $(nproc) cores"
# A warm-up step on each side first: a fresh tree compiles its numba kernels on first use.
for src in "$tree" "$here"; do
  (cd "$src" && NP=$np bash run_scripts/run.sh cases/dam_break.yaml "scheme.preset=$scheme" \
    "output.dir=$here/$root/warmup" "particles.spacing=$l0" "time.dt=$dt" time.max_steps=1 output.every=100.0 \
    </dev/null >/dev/null 2>&1)
done
for r in $(seq 1 "$repeat"); do
  for side in A B; do
    src=$([[ $side == A ]] && echo "$tree" || echo "$here")
    d="$here/$root/${side}_$r"
    rm -rf "$d"; mkdir -p "$d"
    (cd "$src" && NP=$np bash run_scripts/run.sh cases/dam_break.yaml "scheme.preset=$scheme" "output.dir=$d" \
      "particles.spacing=$l0" "time.dt=$dt" "time.max_steps=$steps" output.every=100.0 \
      diagnostics.progress_seconds=600 ${EXTRA:-} -log_view ":$d/log_view.txt" </dev/null >"$d/stdout.txt" 2>&1)
  done
done
echo "machine load after: $(cut -d' ' -f1-3 /proc/loadavg)"
for side in A B; do
  echo; echo "== $side"
  .venv/bin/python run_scripts/bench_report.py "$root/$side.md" "$root/$side.csv" "$root/${side}"_[0-9]* >/dev/null
  cat "$root/$side.md"
done
echo; echo "phases (s over the run, PETSc -log_view, slowest rank):"
for d in "$root"/[AB]_[0-9]*; do
  printf '%s: %s\n' "$(basename "$d")" "$(grep -E '^(mps:[a-z]+|PCSetUp|KSPSolve) ' "$d/log_view.txt" | awk '{printf "%s %.3f  ", $1, $4}')"
done
