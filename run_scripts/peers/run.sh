#!/usr/bin/env bash
# The peers benchmark (not a test), one invocation, on an otherwise idle machine:
#   1. the machine's limit for two ranks (machine_limit.sh: STREAM triad, the PPE's MatMult
#      and one BoomerAMG V-cycle on 1 and 2 ranks), and the whole step's 2-rank speedup at
#      1e5 and 1e6 particles per scheme (bench.sh, STEPS steps);
#   2. the Martin & Moyce dam break to t = 0.35 s with
#        mps_petsc   each shipped scheme (original, lsmps) x MPS_DX x 1 and 2 ranks,
#        PySPH       WCSPH (no update_h) and SISPH x PYSPH_DX x 1 and 2 threads,
#        interFoam   FOAM_N cells per column width x serial and 2 ranks;
#   3. the PPE tolerance and AMG choices on the mps_petsc dam break (KSP_DX, 1 rank);
#   4. the work-precision table and picture (report.py): OUT/work_precision.{md,csv,png}.
# It installs the peers first (install.sh: PySPH in its own venv, OpenFOAM from Debian).
#   usage: run_scripts/peers/run.sh [OUT]        (default out/peers)
#   env:   MPS_DX="0.012 0.006 0.003"  PYSPH_DX="0.012 0.006 0.003"  FOAM_N="24 48 96"
#          KSP_DX=0.006  STEPS=5  STEP_SPACINGS="0.001 0.0003"
#          MPS_CFL="" (fixed Δt ∝ dx, as first measured; 0.15: adaptive, as the shipped case)
#          SKIP="" (any of: limit step mps pysph foam ksp)
# Every run writes OUT/<group>/<run>/{result.json,front.csv}; a run that fails is recorded
# with its status and the benchmark goes on.
set -uo pipefail
cd "$(dirname "$0")/../.."
out=${1:-out/peers}
mkdir -p "$out"
py=.venv/bin/python
run_scripts/setup.sh --check >/dev/null || run_scripts/setup.sh
peers=$(run_scripts/peers/install.sh) || { echo "peers: install failed" >&2; exit 1; }
echo "$peers"
pysph_py=$(echo "$peers" | sed -n 's/^pysph: \([^ ]*\) .*/\1/p')
mps_dx=${MPS_DX:-"0.012 0.006 0.003"}
pysph_dx=${PYSPH_DX:-"0.012 0.006 0.003"}
foam_n=${FOAM_N:-"24 48 96"}
ksp_dx=${KSP_DX:-0.006}
skip=" ${SKIP:-} "
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
log() { echo "[peers $(date +%T)] $*"; }
{
  echo "started: $(date -Is)"
  echo "load before: $(cut -d' ' -f1-3 /proc/loadavg), $(nproc) cores, $(lscpu | sed -n 's/^Model name: *//p')"
} > "$out/machine.txt"
cat "$out/machine.txt"

if [[ $skip != *" limit "* ]]; then
  log "machine limit"
  bash run_scripts/peers/machine_limit.sh "$out/machine_limit"
fi

if [[ $skip != *" step "* ]]; then
  # The whole step's 2-rank speedup at 1e5 and 1e6 particles, per scheme (bench.sh).
  for scheme in original lsmps; do
    log "step speedup $scheme"
    SCHEME=$scheme STEPS=${STEPS:-5} SPACINGS=${STEP_SPACINGS:-"0.001 0.0003"} bash run_scripts/bench.sh "$out/step_$scheme" \
      || echo "step speedup $scheme: bench.sh failed (see above)"
  done
fi

if [[ $skip != *" mps "* ]]; then
  for scheme in original lsmps; do
    for dx in $mps_dx; do
      for np in 1 2; do
        log "mps_petsc $scheme dx=$dx ranks=$np"
        $py run_scripts/peers/mps_dam_break.py "$out/mps_petsc/${scheme}_dx${dx}_np$np" --scheme "$scheme" --dx "$dx" --ranks "$np" \
          ${MPS_CFL:+--courant "$MPS_CFL"}
      done
    done
  done
fi

if [[ $skip != *" pysph "* ]]; then
  for scheme in wcsph sisph; do
    for dx in $pysph_dx; do
      for th in 1 2; do
        d="$out/pysph/${scheme}_dx${dx}_th$th"
        log "PySPH $scheme dx=$dx threads=$th"
        "$pysph_py" run_scripts/peers/pysph_dam_break.py "$d" --scheme "$scheme" --dx "$dx" --threads "$th"
      done
    done
  done
fi

if [[ $skip != *" foam "* ]]; then
  for n in $foam_n; do
    for np in 1 2; do
      log "interFoam a/$n ranks=$np"
      $py run_scripts/peers/interfoam_dam_break.py "$out/interfoam/a${n}_np$np" --cells-per-a "$n" --ranks "$np"
    done
  done
fi

if [[ $skip != *" ksp "* ]]; then
  # The PPE's tolerance and BoomerAMG choices: does a cheaper solve keep the front?
  for scheme in original lsmps; do
    for rtol in 1e-4 1e-6 1e-8 1e-10; do
      log "ksp study $scheme rtol=$rtol"
      $py run_scripts/peers/mps_dam_break.py "$out/ksp/${scheme}_rtol$rtol" --scheme "$scheme" --dx "$ksp_dx" --ranks 1 \
        -ppe_ksp_rtol "$rtol"
    done
    log "ksp study $scheme: aggressive coarsening, strong threshold 0.5"
    $py run_scripts/peers/mps_dam_break.py "$out/ksp/${scheme}_aggnl1" --scheme "$scheme" --dx "$ksp_dx" --ranks 1 \
      -ppe_pc_hypre_boomeramg_agg_nl 1 -ppe_pc_hypre_boomeramg_strong_threshold 0.5
  done
fi

echo "load after: $(cut -d' ' -f1-3 /proc/loadavg); finished $(date -Is)" >> "$out/machine.txt"
tail -1 "$out/machine.txt"
$py run_scripts/peers/report.py "$out"
