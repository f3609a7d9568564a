#!/usr/bin/env bash
# The still tank (cases/hydrostatic.yaml: 0.3 m of water in a 0.3 m wide walled box)
# under the thesis's proposed model with the thesis's operators (issue 19): source
# (3.6) with alpha = 0.1, beta1 = beta2 = 0.01, gamma = 0.97, original gradient,
# Laplacian and viscosity, negative pressure allowed, gradient condition (3.7) at
# 0.95 n0, Dirichlet exactly as (2.25) (no neighbour-count rule), no collision model,
# dt = 1e-4 s as the thesis's square; 2 s at l0 = 10 and 5 mm, 1 rank. Prints the
# bottom pressure, drift and kinetic energy of each snapshot
# (mps_petsc.post.analysis hydrostatic). About 15 min on one core.
#   usage: run_scripts/still_water_thesis.sh [OUTROOT]     (default out/still_water_thesis)
set -euo pipefail
cd "$(dirname "$0")/.."
root=${1:-out/still_water_thesis}
bash run_scripts/setup.sh --check >/dev/null || bash run_scripts/setup.sh
model=(scheme.source=proposed "scheme.source_params={alpha: 0.1, beta1: 0.01, beta2: 0.01, gamma: 0.97}"
       scheme.negative_pressure=allow scheme.gradient_condition=0.95 scheme.free_surface.min_neighbours=0
       scheme.collision.distance=null time.dt=1e-4 time.end=2 output.every=0.05 diagnostics.progress_seconds=120)
for l0 in 0.01 0.005; do
  d="$root/l0_$l0"
  # a run that a check stops exits 3: keep going, its outputs up to the stop are the result
  .venv/bin/python -m mps_petsc cases/hydrostatic.yaml "${model[@]}" particles.spacing=$l0 output.dir="$d" || true
  echo "== l0 = $l0 m: $(.venv/bin/python -c "import json,sys; r=json.load(open(sys.argv[1])); print(r['status'], 't =', r['time'], r.get('reason',''))" "$d/run.json")"
  .venv/bin/python -m mps_petsc.post.analysis hydrostatic "$d"
done
