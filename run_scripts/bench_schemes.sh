#!/usr/bin/env bash
# Benchmark (not a test): the least-squares preset's step against the original scheme's,
# the two alternated in one sitting, so that both see the same machine.
#   usage: run_scripts/bench_schemes.sh [OUTROOT]     (default out/bench_schemes)
#   env:   ROUNDS=6  NP=1  SPACING=0.001 (1e5 particles)  STEPS=20  EXTRA="...": flags for both
# Each round runs the dam break from rest with each preset, the order flipped every round
# (the machine's speed drifts by tens of per cent within minutes, and a fixed order lets
# the drift favour one scheme), and prints for each round the seconds a step over steps
# 2..STEPS (diagnostics.csv wall_s; step 1 carries the one-off set-up) and the ratio
# lsmps / original, then the medians. The issue's target is a ratio of at most 2 on 1 rank.
set -euo pipefail
cd "$(dirname "$0")/.."
root=${1:-out/bench_schemes}
rounds=${ROUNDS:-6}
np=${NP:-1}
l0=${SPACING:-0.001}
steps=${STEPS:-20}
run_scripts/setup.sh --check >/dev/null || run_scripts/setup.sh
dt=$(python3 -c "print(1e-3 * $l0 / 0.012)")   # the thesis case's Courant number
mkdir -p "$root"
echo "dx = $l0, $np rank(s), $steps steps, $rounds rounds; machine load before: $(cut -d' ' -f1-3 /proc/loadavg), $(date -u +%H:%M) UTC"
for r in $(seq 1 "$rounds"); do
  order="lsmps original"
  (( r % 2 == 0 )) && order="original lsmps"
  for scheme in $order; do
    d="$root/${scheme}_$r"
    rm -rf "$d"
    NP=$np run_scripts/run.sh cases/dam_break.yaml "scheme.preset=$scheme" "output.dir=$d" "particles.spacing=$l0" \
      "time.dt=$dt" "time.max_steps=$steps" output.every=100.0 diagnostics.progress_seconds=600 ${EXTRA:-} \
      </dev/null >"$root/${scheme}_$r.log" 2>&1
  done
done
echo "machine load after: $(cut -d' ' -f1-3 /proc/loadavg), $(date -u +%H:%M) UTC"
.venv/bin/python - "$root" "$rounds" <<'EOF'
import json
import sys

import numpy as np

root, rounds = sys.argv[1], int(sys.argv[2])


def per_step(d):
    """s a step over steps 2..N (diagnostics.csv), and the particles (run.json, walls
    and dummies included, as bench.sh counts them)."""
    a = np.genfromtxt(f"{d}/diagnostics.csv", delimiter=",", names=True)
    return (a["wall_s"][-1] - a["wall_s"][1]) / (len(a) - 2), int(json.load(open(f"{d}/run.json"))["n_particles"])


lsmps = [per_step(f"{root}/lsmps_{r}") for r in range(1, rounds + 1)]
orig = [per_step(f"{root}/original_{r}") for r in range(1, rounds + 1)]
print("| round | lsmps s/step | original s/step | ratio |")
print("|---|---|---|---|")
for r, ((l, _), (o, _)) in enumerate(zip(lsmps, orig), 1):
    print(f"| {r} | {l:.3f} | {o:.3f} | {l / o:.2f} |")
L, O = np.array([x for x, _ in lsmps]), np.array([x for x, _ in orig])
print(f"\nmedian lsmps {np.median(L):.3f} s/step ({L.min():.3f}-{L.max():.3f}; {1e6 * np.median(L) / lsmps[0][1]:.2f} us "
      f"per particle-step), original {np.median(O):.3f} ({O.min():.3f}-{O.max():.3f}; "
      f"{1e6 * np.median(O) / orig[0][1]:.2f} us); median of the rounds' ratios {np.median(L / O):.2f} "
      f"({(L / O).min():.2f}-{(L / O).max():.2f})")
EOF
