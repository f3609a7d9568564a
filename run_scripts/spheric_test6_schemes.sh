#!/usr/bin/env bash
# SPHERIC Test 6 at Re = 100 under the two schemes (docs/results/spheric_test6.md,
# "Re = 100 with intervals, and the least-squares preset"): the case as shipped
# (original scheme) at D/l0 = 10, 15, 20, 30 on 1 rank; the least-squares preset at
# D/l0 = 10 with its wall term (and Δt halved to t = 3); the preset with the wall rows'
# normal velocity in the divergence instead (scheme.wall_divergence: normal,
# wall_normal_velocity: none) at D/l0 = 10, 15 on 1 rank and 20 on 2 ranks; then the
# table (run_scripts/spheric_test6_report.py) and the C_D(t) pictures.
# Usage: bash run_scripts/spheric_test6_schemes.sh [OUT]   (about 35 min on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-out/spheric_schemes}
PY=.venv/bin/python
mkdir -p "$OUT"
run() {  # name ranks D/l0 end overrides...
  local name=$1 np=$2 n=$3 end=$4; shift 4
  local sp; sp=$($PY -c "print(1/$n)")
  echo "== $name (D/l0 = $n, $np rank(s), to t = $end)"
  # shellcheck disable=SC2046
  $($PY -m mps_petsc.launch "$np") $PY -m mps_petsc cases/spheric_test6_re100.yaml particles.spacing="$sp" \
      time.end="$end" output.every=0.5 output.dir="$OUT/$name" "$@" > "$OUT/$name.log" 2>&1 \
      || echo "   $name stopped: $(tail -n 1 "$OUT/$name.log")"
}
for n in 10 15 20 30; do run original_$n 1 $n 7.0; done
run lsmps_10 1 10 7.0 scheme.preset=lsmps
run lsmps_10_dt5 1 10 3.0 scheme.preset=lsmps time.dt=0.005
NORMAL=(scheme.preset=lsmps scheme.wall_normal_velocity=none scheme.wall_divergence=normal)
run normal_10 1 10 7.0 "${NORMAL[@]}"
run normal_10_dt5 1 10 3.0 "${NORMAL[@]}" time.dt=0.005
run normal_15 1 15 7.0 "${NORMAL[@]}"
run normal_20 2 20 7.0 "${NORMAL[@]}"
$PY run_scripts/spheric_test6_report.py "$OUT"/original_{10,15,20} "$OUT"/lsmps_10 "$OUT"/normal_{10,15,20} \
    --out "$OUT/figures" --labels "original 10" "original 15" "original 20" "lsmps 10" "normal 10" "normal 15" "normal 20"
