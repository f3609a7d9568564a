#!/usr/bin/env bash
# Run an mps_petsc case under MPI.
#
#   run_scripts/run.sh [CASE.yaml] [key.path=value ...] [--flags] [PETSc options]
#
# CASE defaults to cases/dam_break.yaml when the first argument is absent or does not end
# in .yaml/.yml. NP (environment) sets the number of ranks (default 2), SIGKILL_TIMEOUT
# the seconds the ranks get to checkpoint on a signal (default 10). Sets up the venv on
# first use (run_scripts/setup.sh).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$ROOT/run_scripts/setup.sh" --check || bash "$ROOT/run_scripts/setup.sh"

case_file="$ROOT/cases/dam_break.yaml"
if [[ $# -gt 0 && ( "$1" == *.yaml || "$1" == *.yml ) ]]; then
    case_file="$1"
    shift
fi

NP="${NP:-2}"
[[ "$NP" =~ ^[1-9][0-9]*$ ]] || { echo "run.sh: error: NP must be a positive integer, got '$NP'" >&2; exit 2; }

# The mpirun line comes from mps_petsc.launch (one function for every script): Debian's
# Open MPI binary, -q, --oversubscribe with mpi_yield_when_idle (more ranks than cores,
# and idle ranks yield the core instead of busy-polling: 4 ranks on 2 cores ran 50x
# slower without it, measured), --bind-to none (a rank pinned to a core another process
# wants cannot move: 10x slower beside another run, measured), --allow-run-as-root as root.
# odls_base_sigkill_timeout: on SIGINT/SIGTERM, Open MPI 4.1.4's mpirun sends the ranks
# SIGCONT, waits this long, sends SIGTERM, waits this long again, then SIGKILL, and exits 1
# itself (measured; default 1 s). 10 s leaves the ranks time to finish the step and write
# a checkpoint (run.json says "interrupted"); the signal takes effect 10 s late.
SIGKILL_TIMEOUT="${SIGKILL_TIMEOUT:-10}"
prefix="$("$ROOT/.venv/bin/python" -m mps_petsc.launch "$NP" --sigkill-timeout "$SIGKILL_TIMEOUT")"
eval "mpi=($prefix)"

exec "${mpi[@]}" "$ROOT/.venv/bin/python" -m mps_petsc "$case_file" "$@"
