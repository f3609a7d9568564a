#!/usr/bin/env bash
# Benchmark (not a test): the dam break at ~1e4, ~1e5 (and with BIG=1 ~1e6) fluid
# particles, a fixed number of steps, on 1 and 2 ranks; prints per step the wall time,
# µs per particle-step, each phase's share (PETSc -log_view events), KSP iterations.
#   usage: run_scripts/bench.sh [OUTROOT]      (env: STEPS=20, BIG=0, SPACINGS="0.003 0.001", REPEAT=1,
#                                               SCHEME=original or lsmps: scheme.preset,
#                                               EXTRA="...": further overrides or PETSc flags)
# REPEAT=3 runs each size and rank count three times, interleaved, and the table keeps
# the run of median step time (this machine's timings vary by 10-25 % run to run).
set -euo pipefail
cd "$(dirname "$0")/.."
root=${1:-out/bench}
steps=${STEPS:-20}
spacings=${SPACINGS:-"0.003 0.001"}
[[ "${BIG:-0}" == 1 ]] && spacings="$spacings 0.0003"
run_scripts/setup.sh --check >/dev/null || run_scripts/setup.sh
echo "machine load before: $(cut -d' ' -f1-3 /proc/loadavg), $(nproc) cores"
repeat=${REPEAT:-1}
scheme=${SCHEME:-original}
dirs=()
for l0 in $spacings; do
  dt=$(python3 -c "print(1e-3 * $l0 / 0.012)")   # Courant number as the thesis case
  for r in $(seq 1 "$repeat"); do
    for np in 1 2; do
      d="$root/l0_${l0}_np$np"
      [[ $repeat -gt 1 ]] && d="${d}_r$r"
      mkdir -p "$d"
      NP=$np run_scripts/run.sh cases/dam_break.yaml "scheme.preset=$scheme" "output.dir=$d" "particles.spacing=$l0" "time.dt=$dt" \
        "time.max_steps=$steps" output.every=100.0 diagnostics.progress_seconds=60 ${EXTRA:-} -log_view ":$d/log_view.txt"
      dirs+=("$d")
    done
  done
done
echo "machine load after: $(cut -d' ' -f1-3 /proc/loadavg)"
.venv/bin/python run_scripts/bench_report.py "$root/bench.md" "$root/bench.csv" "${dirs[@]}"
