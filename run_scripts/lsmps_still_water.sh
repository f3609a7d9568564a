#!/usr/bin/env bash
# The still tank under the least-squares scheme (scheme.preset: lsmps; issue 16):
# cases/hydrostatic.yaml (0.3 m wide walled box, dt = 1e-3 s), water 0.3 m deep as
# shipped and 0.6 m deep in a box 0.75 m tall, each at l0 = 10 and 5 mm, 5 s, 1 rank.
# Prints each run's end state and the bottom pressure, drift and kinetic energy of
# each snapshot (mps_petsc.post.analysis hydrostatic; h there is the block's depth,
# half a spacing above the top particles where P = 0 is imposed), then
# docs/results/lsmps_still_water.md's summary (run_scripts/lsmps_still_water.py).
# About 45 min on one core.
#   usage: run_scripts/lsmps_still_water.sh [OUTROOT]     (default out/lsmps_still_water)
set -euo pipefail
cd "$(dirname "$0")/.."
root=${1:-out/lsmps_still_water}
bash run_scripts/setup.sh --check >/dev/null || bash run_scripts/setup.sh
common=(scheme.preset=lsmps time.end=5 output.every=0.5 diagnostics.progress_seconds=120)
deep=("geometry.0.max=[0.3, 0.6]" "geometry.1.max=[0.3, 0.75]" "domain.max=[0.4, 0.85]")
for depth in 0.3 0.6; do
  for l0 in 0.01 0.005; do
    d="$root/h${depth}_l0_$l0"
    extra=()
    [ "$depth" = 0.6 ] && extra=("${deep[@]}")
    # a run that a check stops exits 3: keep going, its outputs up to the stop are the result
    .venv/bin/python -m mps_petsc cases/hydrostatic.yaml "${common[@]}" "${extra[@]}" particles.spacing=$l0 \
      output.dir="$d" || true
    echo "== depth $depth m, l0 = $l0 m: $(.venv/bin/python -c "import json,sys; r=json.load(open(sys.argv[1])); print(r['status'], 't =', r['time'], r.get('reason',''))" "$d/run.json")"
    .venv/bin/python -m mps_petsc.post.analysis hydrostatic "$d"
  done
done
.venv/bin/python run_scripts/lsmps_still_water.py "$root"/h*_l0_*
