"""Turn the runs of run_scripts/bench.sh into a table (markdown and CSV).

For each run directory: particles, ranks, steps, wall seconds per step, µs per
particle-step, KSP iterations per step, and each phase's share of the step from the
PETSc log (`-log_view :DIR/log_view.txt`, time of the slowest rank).

The step time is the wall clock of the whole step (diagnostics.csv ``wall_s`` from
step 0 to the last step, divided by the steps), so time spent outside the named
phases (stability checks, the copy of the last good state, the handlers) counts;
``other_%`` is that remainder. ``steady_us_per_particle_step`` leaves out the first
step (zero initial pressure guess, hypre's first set-up, loading compiled kernels).

usage: bench_report.py OUT.md OUT.csv DIR [DIR ...]
"""

import csv
import sys

import mps_petsc

PHASES = ("mps:neighbours", "mps:halo", "mps:pnd", "mps:explicit", "mps:assembly", "mps:solve",
          "mps:correction", "mps:boundaries", "mps:diagnostics", "mps:output")


def phase_times(path, names=PHASES):
    """Seconds of each event in ``names`` (the max over ranks) from a -log_view file."""
    out = {}
    with open(path) as fh:
        for line in fh:
            parts = line.split()
            if parts and parts[0] in names and len(parts) > 3:
                out[parts[0]] = float(parts[3])
    return out


def median_runs(rows):
    """One row per (particles, ranks): the run of median step time, with the spread
    of µs per particle-step over the repeats (min and max; equal when run once)."""
    groups = {}
    for r in rows:
        groups.setdefault((r["particles"], r["ranks"]), []).append(r)
    out = []
    for group in groups.values():
        group.sort(key=lambda r: r["s_per_step"])
        pick = dict(group[(len(group) - 1) // 2])
        us = [r["us_per_particle_step"] for r in group]
        pick["repeats"] = len(group)
        pick["us_min"], pick["us_max"] = min(us), max(us)
        out.append(pick)
    return out


def main(md_path, csv_path, dirs):
    rows = []
    for d in dirs:
        result = mps_petsc.load(d)
        run, diag = result.summary, result.diagnostics
        its = [int(i) for i in diag["ksp_iterations"][diag["step"] > 0]]
        t = phase_times(f"{d}/log_view.txt")
        steps = run["steps"]
        wall = [float(w) for w in diag["wall_s"]]
        total = wall[-1] - wall[0]  # steps 1..N, whole steps
        steady = (wall[-1] - wall[1]) / (steps - 1) if steps > 1 else float("nan")
        t["other"] = max(total - sum(t.values()), 0.0)
        row = {"run": d, "particles": run["n_particles"], "ranks": run["ranks"], "steps": steps,
               "s_per_step": total / steps, "us_per_particle_step": 1e6 * total / steps / run["n_particles"],
               "steady_us_per_particle_step": 1e6 * steady / run["n_particles"],
               "ksp_mean": sum(its) / len(its), "ksp_max": max(its),
               "peak_rss_mb_per_rank": run.get("peak_rss_mb", float("nan")),
               "kb_per_particle": 1024 * run.get("peak_rss_mb", float("nan")) * run["ranks"] / run["n_particles"],
               "load_imbalance": run.get("load_imbalance", float("nan"))}
        for p in PHASES + ("other",):
            row[p.split(":")[-1] + "_%"] = 100 * t.get(p, 0.0) / total
        # Python-side phases together against the solve (issue 7's last target).
        row["python_side_%"] = 100 * (total - t.get("mps:solve", 0.0)) / total
        rows.append(row)
    rows = median_runs(rows)
    cols = list(rows[0])
    with open(csv_path, "w", newline="") as fh:
        w = csv.DictWriter(fh, cols)
        w.writeheader()
        w.writerows(rows)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        lines.append("| " + " | ".join(f"{v:.3g}" if isinstance(v, float) else str(v) for v in r.values()) + " |")
    open(md_path, "w").write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], sys.argv[3:])
