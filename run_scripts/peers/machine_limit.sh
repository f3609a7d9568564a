#!/usr/bin/env bash
# The machine's limit for two ranks: how much faster can 2 processes be than 1 on this
# machine, measured on the memory bandwidth (STREAM-like triad, C) and on the PPE's own
# kernels (MatMult, BoomerAMG set-up, one V-cycle) on matrices dumped by the solver.
#
#   usage: bash run_scripts/peers/machine_limit.sh [OUT]      (default out/peers/machine_limit)
#
# Steps:
#   1. builds run_scripts/peers/stream_triad.c (gcc -O2 -march=native, no OpenMP) into OUT/bin;
#   2. dumps the PPE matrix and right-hand side of the dam break's first step, 1 rank,
#      with PETSc's viewer options on the solver's prefix (-ppe_ksp_view_mat binary:...),
#      for each scheme (original, lsmps = scheme.preset=lsmps) and size (1e5: l0 = 1 mm,
#      dt 8.3e-5 s; 1e6: l0 = 0.3 mm, dt 2.5e-5 s) whose dump is not in DUMPS yet; a
#      dump that takes over DUMP_TIMEOUT seconds is skipped (and said so in the report);
#   3. runs the triad on 1 process, then on 2 at once (forked, each with its own arrays,
#      every repetition started together at a shared barrier);
#   4. runs run_scripts/peers/ppe_kernels.py on 1 and on 2 ranks for each dumped matrix;
#   5. writes OUT/machine_limit.md (tables, load average before and after, CPU model,
#      caches) and OUT/machine_limit.csv (one row per measurement).
#
# Environment:
#   SIZES="1e5 1e6"        sizes to dump and time (1e5, 1e6)
#   SCHEMES="orig lsmps"   schemes
#   DUMPS=OUT/dumps        where the dumps are kept (reused when present)
#   DUMP_TIMEOUT=180       seconds a dump may take before it is skipped
#   STREAM_REPS=20         triad repetitions (best one kept; >= 10)
#   REPEAT=1               runs of each kernel measurement (1 and 2 ranks alternating);
#                          the report takes the median over them
#   MATMULT_REPS=50 VCYCLE_REPS=20
# Figures are only as good as the machine is quiet: the report records the load average.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
out=${1:-out/peers/machine_limit}
py=${PYTHON:-.venv/bin/python}
SIZES=${SIZES:-"1e5 1e6"}
SCHEMES=${SCHEMES:-"orig lsmps"}
DUMPS=${DUMPS:-$out/dumps}
DUMP_TIMEOUT=${DUMP_TIMEOUT:-180}
STREAM_REPS=${STREAM_REPS:-20}
REPEAT=${REPEAT:-1}
MATMULT_REPS=${MATMULT_REPS:-50}
VCYCLE_REPS=${VCYCLE_REPS:-20}
if ((STREAM_REPS < 10)); then echo "machine_limit: STREAM_REPS must be >= 10" >&2; exit 2; fi
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
mkdir -p "$out/bin" "$DUMPS"
load_before=$(cat /proc/loadavg)
started=$(date -u +%Y-%m-%dT%H:%M:%SZ)
log() { echo "[machine_limit] $*" >&2; }

eval "mpi1=($("$py" -m mps_petsc.launch 1))"
eval "mpi2=($("$py" -m mps_petsc.launch 2))"

# 1. build
gcc -O2 -march=native -pthread -Wall -o "$out/bin/stream_triad" run_scripts/peers/stream_triad.c

# 2. dumps
spacing_of() { case $1 in 1e5) echo 0.001 ;; 1e6) echo 0.0003 ;; *) log "unknown size $1"; exit 2 ;; esac; }
dt_of() { case $1 in 1e5) echo 8.3e-5 ;; 1e6) echo 2.5e-5 ;; esac; }
preset_of() { case $1 in orig) echo original ;; lsmps) echo lsmps ;; *) log "unknown scheme $1"; exit 2 ;; esac; }
: >"$out/skipped.txt"
matrices=()
for size in $SIZES; do
  for scheme in $SCHEMES; do
    tag=${scheme}_${size}
    mat=$DUMPS/ppe_$tag.bin
    if [[ ! -s $mat || ! -s $DUMPS/ppe_${tag}_rhs.bin ]]; then
      log "dumping $tag (l0 = $(spacing_of "$size") m, 1 rank, limit ${DUMP_TIMEOUT} s) ..."
      part=$DUMPS/partial_$tag
      rm -rf "$part.bin" "$part.bin.info" "${part}_rhs.bin" "${part}_rhs.bin.info" "$DUMPS/run_$tag"
      rc=0
      timeout "$DUMP_TIMEOUT" "$py" -m mps_petsc cases/dam_break.yaml "scheme.preset=$(preset_of "$scheme")" \
        "particles.spacing=$(spacing_of "$size")" "time.dt=$(dt_of "$size")" time.max_steps=1 \
        "output.dir=$DUMPS/run_$tag" \
        -ppe_ksp_view_mat "binary:$part.bin" -ppe_ksp_view_rhs "binary:${part}_rhs.bin" \
        >"$DUMPS/dump_$tag.log" 2>&1 || rc=$?
      rm -f "$DUMPS/run_$tag/particles.h5" "$DUMPS/run_$tag/particles.xdmf"
      if [[ $rc -ne 0 ]]; then
        if [[ $rc -eq 124 ]]; then why="the dump took over ${DUMP_TIMEOUT} s"; else why="the dump failed (exit $rc, $DUMPS/dump_$tag.log)"; fi
        log "$tag skipped: $why"
        echo "$tag: skipped, $why" >>"$out/skipped.txt"
        rm -f "$part.bin" "$part.bin.info" "${part}_rhs.bin" "${part}_rhs.bin.info"
        continue
      fi
      for f in .bin .bin.info _rhs.bin _rhs.bin.info; do
        [[ -e $part$f ]] && mv "$part$f" "$DUMPS/ppe_$tag$f"
      done
    fi
    matrices+=("$tag")
  done
done

# 3. STREAM triad: 1 process, then 2 at once
log "triad, 1 process ..."
"$out/bin/stream_triad" -p 1 -r "$STREAM_REPS" >"$out/stream_1.txt"
log "triad, 2 processes ..."
"$out/bin/stream_triad" -p 2 -r "$STREAM_REPS" >"$out/stream_2.txt"

# 4. PPE kernels, 1 and 2 ranks
kcsv=$out/ppe_kernels.csv
rm -f "$kcsv"
for tag in "${matrices[@]}"; do
  for ((k = 1; k <= REPEAT; k++)); do
    for n in 1 2; do
      log "ppe_kernels $tag, $n rank(s), run $k/$REPEAT ..."
      if [[ $n -eq 1 ]]; then launch=("${mpi1[@]}"); else launch=("${mpi2[@]}"); fi
      "${launch[@]}" "$py" run_scripts/peers/ppe_kernels.py "$DUMPS/ppe_$tag.bin" --rhs "$DUMPS/ppe_${tag}_rhs.bin" \
        --name "$tag" --csv "$kcsv" --matmult-reps "$MATMULT_REPS" --vcycle-reps "$VCYCLE_REPS" >/dev/null
    done
  done
done
load_after=$(cat /proc/loadavg)

# 5. report
OUT="$out" DUMPS="$DUMPS" LOAD_BEFORE="$load_before" LOAD_AFTER="$load_after" STARTED="$started" \
STREAM_REPS="$STREAM_REPS" REPEAT="$REPEAT" "$py" - <<'EOF'
import csv, json, os, statistics, subprocess, sys
sys.path.insert(0, "run_scripts/peers")
from ppe_kernels import table as kernel_table

out, dumps = os.environ["OUT"], os.environ["DUMPS"]

def kv(path):
    d = {"per_proc": []}
    for line in open(path):
        parts = line.split()
        if parts[0] == "proc":
            d["per_proc"].append(dict(zip(parts[2::2], map(float, parts[3::2]))))
        elif len(parts) == 2:
            d[parts[0]] = float(parts[1])
    return d

s1, s2 = kv(f"{out}/stream_1.txt"), kv(f"{out}/stream_2.txt")
lscpu = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
def lscpu_field(name):
    for line in lscpu.splitlines():
        if line.split(":")[0].strip() == name:
            return line.split(":", 1)[1].strip()
    return "?"

rows = []
if os.path.exists(f"{out}/ppe_kernels.csv"):
    with open(f"{out}/ppe_kernels.csv", newline="") as f:
        rows = list(csv.DictReader(f))
# median over the REPEAT runs of each (matrix, ranks)
num = ["matmult_ms", "matmult_min_ms", "convert_ms", "pcsetup_ms", "vcycle_ms", "vcycle_min_ms",
       "loadavg_1min_before", "loadavg_1min_after"]
groups = {}
for r in rows:
    groups.setdefault((r["name"], int(r["ranks"])), []).append(r)
merged = []
for (name, ranks), rs in groups.items():
    m = dict(rs[0])
    for k in num:
        m[k] = f"{statistics.median(float(r[k]) for r in rs):.4f}"
    m["runs"] = len(rs)
    merged.append(m)
one = {r["name"]: r for r in merged if int(r["ranks"]) == 1}
for r in merged:
    b = one.get(r["name"])
    for k in ("matmult_ms", "pcsetup_ms", "vcycle_ms"):
        r["speedup_" + k[:-3]] = f"{float(b[k]) / float(r[k]):.3f}" if b is not None and int(r["ranks"]) > 1 else ""

dump_info = []
for r in merged:
    if int(r["ranks"]) != 1:
        continue
    run = os.path.join(dumps, "run_" + r["name"], "run.json")
    j = json.load(open(run)) if os.path.exists(run) else {}
    dump_info.append((r["name"], j.get("n_particles", "?"), int(r["rows"]), j.get("wall_s"), j.get("peak_rss_mb")))

# CSV: one row per measurement (stream rows, then kernel rows)
fields = ["test", "name", "ranks", "rows", "nnz", "nnz_per_row", "ghosts_max", "runs", "matmult_ms", "matmult_min_ms",
          "convert_ms", "pcsetup_ms", "vcycle_ms", "vcycle_min_ms", "speedup_matmult", "speedup_pcsetup",
          "speedup_vcycle", "matmult_rank_ms", "vcycle_rank_ms", "triad_GBps", "triad_concurrent_GBps", "triad_ratio",
          "loadavg_1min_before", "loadavg_1min_after"]
with open(f"{out}/machine_limit.csv", "w", newline="") as f:
    w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
    w.writeheader()
    for s, p in ((s1, 1), (s2, 2)):
        w.writerow({"test": "stream_triad", "name": f"triad_n{int(s['n'])}", "ranks": p,
                    "triad_GBps": f"{s['aggregate_GBps']:.3f}", "triad_concurrent_GBps": f"{s['concurrent_GBps']:.3f}",
                    "triad_ratio": f"{s['aggregate_GBps'] / s1['aggregate_GBps']:.3f}" if p > 1 else "", "runs": 1})
    for r in merged:
        w.writerow(dict(r, test="ppe_kernels"))

L = []
L.append("# The machine's limit for two ranks\n")
L.append(f"`bash run_scripts/peers/machine_limit.sh {out}`, started {os.environ['STARTED']}.\n")
L.append("| | |\n|---|---|")
L.append(f"| CPU model (lscpu) | {lscpu_field('Model name')} |")
L.append(f"| CPUs, cores per socket, threads per core | {lscpu_field('CPU(s)')}, {lscpu_field('Core(s) per socket')}, {lscpu_field('Thread(s) per core')} |")
L.append(f"| hypervisor | {lscpu_field('Hypervisor vendor')} |")
L.append(f"| L1d / L1i / L2 / L3 (lscpu) | {lscpu_field('L1d cache')} / {lscpu_field('L1i cache')} / {lscpu_field('L2 cache')} / {lscpu_field('L3 cache')} |")
L.append(f"| last-level cache read by stream_triad (/sys, cpu0) | L{int(s1['llc_level'])}, {s1['llc_bytes'] / 2**20:.0f} MiB |")
L.append(f"| load average before (/proc/loadavg) | {os.environ['LOAD_BEFORE']} |")
L.append(f"| load average after | {os.environ['LOAD_AFTER']} |")
L.append("")
L.append("## Memory bandwidth: triad a[i] = b[i] + s·c[i]\n")
L.append(f"gcc -O2 -march=native, one thread per process; three arrays of {int(s1['n'])} doubles "
         f"({s1['array_mib']:.0f} MiB each, {s1['three_arrays_over_llc']:.2f}× the last-level cache) per process; "
         f"best of {int(s1['reps'])} repetitions; 3 × 8 bytes per element counted (as STREAM). "
         "2 processes: forked, each with its own arrays, pinned to CPU 0 and 1, every repetition started at a "
         "shared barrier; aggregate = sum of each process's best; concurrent = best over repetitions of "
         "2 × bytes / the slower process's time.\n")
L.append("| processes | aggregate GB/s | concurrent GB/s | per process GB/s (best) | ratio to 1 |")
L.append("|---|---|---|---|---|")
for s, p in ((s1, 1), (s2, 2)):
    per = ", ".join(f"{q['best_GBps']:.2f}" for q in s["per_proc"])
    L.append(f"| {p} | {s['aggregate_GBps']:.2f} | {s['concurrent_GBps']:.2f} | {per} | {s['aggregate_GBps'] / s1['aggregate_GBps']:.2f} |")
L.append("")
L.append("## PPE kernels (run_scripts/peers/ppe_kernels.py)\n")
L.append("MatMult: median of the per-repetition max over ranks; PCSetUp: hypre BoomerAMG with PETSc's defaults "
         "(`-pc_type hypre`), one fresh set-up, including the AIJ→hypre conversion (timed separately in the next "
         "column); V-cycle: one PCApply, median. Speedup = 1-rank time / 2-rank time. "
         f"Median over {os.environ['REPEAT']} run(s) of each.\n")
L.append(kernel_table(merged) if merged else "(no matrix dumped)")
L.append("")
L.append("Minimum instead of median, each rank's own median (ranks joined by /; first run), and the "
         "1-minute load average before and after each run (2 cores: above about 0.5 before a 2-rank run, "
         "other work shares a core with a rank):\n")
L.append("| matrix | ranks | MatMult min ms | V-cycle min ms | MatMult per rank ms | V-cycle per rank ms | load before | load after |")
L.append("|---|---|---|---|---|---|---|---|")
for r in merged:
    L.append(f"| {r['name']} | {r['ranks']} | {float(r['matmult_min_ms']):.3f} | {float(r['vcycle_min_ms']):.2f} | "
             f"{r.get('matmult_rank_ms', '')} | {r.get('vcycle_rank_ms', '')} | "
             f"{float(r['loadavg_1min_before']):.2f} | {float(r['loadavg_1min_after']):.2f} |")
L.append("")
L.append("## The dumped matrices\n")
L.append("First step of cases/dam_break.yaml on 1 rank (`-ppe_ksp_view_mat`, `-ppe_ksp_view_rhs`); "
         "orig: the original scheme (r_e = 2.1 l0, CG + BoomerAMG), lsmps: `scheme.preset=lsmps` "
         "(r_e = 3.1 l0, non-symmetric, GMRES + BoomerAMG). Rows are the particles that carry a pressure "
         "unknown (orig: fluid and wall; lsmps: also the dummies).\n")
L.append("| matrix | particles (run.json) | rows | rows / particles | dump wall s | dump peak RSS MB |")
L.append("|---|---|---|---|---|---|")
for name, npart, nrows, wall, rss in dump_info:
    ratio = f"{nrows / npart:.3f}" if isinstance(npart, int) else "?"
    L.append(f"| {name} | {npart} | {nrows} | {ratio} | {wall if wall is None else f'{wall:.1f}'} | "
             f"{rss if rss is None else f'{rss:.0f}'} |")
skipped = open(f"{out}/skipped.txt").read().strip()
if skipped:
    L.append("\nSkipped:\n")
    L += [f"- {line}" for line in skipped.splitlines()]
open(f"{out}/machine_limit.md", "w").write("\n".join(L) + "\n")
print("\n".join(L))
EOF
log "wrote $out/machine_limit.md and $out/machine_limit.csv"
