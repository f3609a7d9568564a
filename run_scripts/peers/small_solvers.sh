#!/usr/bin/env bash
# Benchmark (not a test): BoomerAMG against block-Jacobi ICC(0) for the original scheme's
# PPE on the benchmark's dam break, at the small sizes where a run's fixed costs count.
#   usage: run_scripts/peers/small_solvers.sh [OUT]     (default OUT = out/small_solvers)
#   env:   DXS="0.012 0.006 0.003"  RANKS="1 2"  END=0.35
# Each run is run_scripts/peers/mps_dam_break.py (the benchmark's runner and front rule);
# the table: wall time (run.json wall_s), CG iterations a step, status, and the front's
# RMS of Z over T = 0.3-3 against the shipped interFoam reference (NaN if the run stopped
# before T = 3). Run it on an otherwise idle machine.
set -euo pipefail
cd "$(dirname "$0")/../.."
out=${1:-out/small_solvers}
mkdir -p "$out"
echo "machine load before: $(cut -d' ' -f1-3 /proc/loadavg), $(nproc) cores"
dirs=()
for dx in ${DXS:-0.012 0.006 0.003}; do
  for np in ${RANKS:-1 2}; do
    for pc in hypre icc; do
      extra=()
      [[ $pc == icc ]] && extra=(-ppe_pc_type bjacobi -ppe_sub_pc_type icc)
      d="$out/dx${dx}_np${np}_$pc"
      .venv/bin/python run_scripts/peers/mps_dam_break.py "$d" --dx "$dx" --ranks "$np" --end "${END:-0.35}" \
        "${extra[@]}" </dev/null >/dev/null 2>&1 || true
      dirs+=("$d")
    done
  done
done
echo "machine load after: $(cut -d' ' -f1-3 /proc/loadavg)"
.venv/bin/python - "${dirs[@]}" <<'EOF'
import json, os, sys
import numpy as np
sys.path.insert(0, "run_scripts/peers")
import front
from report import REFERENCE
ref = np.genfromtxt(REFERENCE, delimiter=",", names=True)
print("| run | particles | ranks | PPE preconditioner | wall (s) | CG it/step | status | RMS Z vs reference |")
print("|---|---|---|---|---|---|---|---|")
for d in sys.argv[1:]:
    r = json.load(open(os.path.join(d, "result.json")))
    f = np.genfromtxt(os.path.join(d, "front.csv"), delimiter=",", names=True)
    T, Z = front.to_TZ(f["t_s"], f["x_m"])
    e = front.rms_against(T, Z, ref["T"], ref["Z"]) if r["status"] == "ok" else float("nan")
    pc = "bjacobi + ICC(0)" if "icc" in " ".join(r["settings"]["extra"]) else "BoomerAMG"
    print(f"| {os.path.basename(d)} | {r['size']} | {r['workers']} | {pc} | {r['wall_s']:.2f} | "
          f"{r['settings']['ksp_iterations_mean']:.1f} | {r['status']} | {e:.4f} |")
EOF
