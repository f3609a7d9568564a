"""The PPE's kernels on a dumped pressure matrix, on as many ranks as it is started on:
MatMult, the set-up of hypre BoomerAMG with PETSc's defaults (what the solver uses,
``-ppe_pc_type hypre``) and one V-cycle (PCApply). Part of
run_scripts/peers/machine_limit.sh, "the machine's limit for two ranks".

Time one matrix (appends a row to CSV when given; prints the row):

    .venv/bin/python run_scripts/peers/ppe_kernels.py MAT.bin [--rhs RHS.bin] [--name NAME] [--csv FILE]
    mpirun -n 2 .venv/bin/python run_scripts/peers/ppe_kernels.py MAT.bin ...   # 2 ranks

Table of all rows of a CSV, with the 1 → 2 rank speedups (no MPI, no PETSc):

    .venv/bin/python run_scripts/peers/ppe_kernels.py --table FILE

The matrix is a PETSc binary file written by the solver, e.g.
``python -m mps_petsc cases/dam_break.yaml time.max_steps=1
-ppe_ksp_view_mat binary:ppe.bin -ppe_ksp_view_rhs binary:ppe_rhs.bin``; it is loaded
with PETSc's default layout (rows split evenly and contiguously over the ranks in
the file's order, i.e. in the order of the dumping run's rows). The right-hand side,
if given, is the vector the V-cycle is applied to and MatMult multiplies (else a
vector of ones).

Timing: every timed call is preceded by a barrier; each rank times its own call and
the figure of a repetition is the maximum over ranks; MatMult is the median of
``--matmult-reps`` (default 50) after 3 untimed calls, the V-cycle the median of
``--vcycle-reps`` (default 20) after 1 untimed call, PCSetUp is timed once, on a fresh
PC (as the solver sets one up afresh each step; it includes PETSc's conversion of the
AIJ matrix to hypre's ParCSR, which ``convert_ms`` times on its own, separately).
``matmult_rank_ms``, ``vcycle_rank_ms``: each rank's own median, ranks joined by ``/``
(one rank far slower than the other: imbalance, or a core shared with other work).
``ghosts_max``: the largest number of off-rank columns a rank's rows touch (the
vector entries MatMult receives), 0 on one rank.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import time

FIELDS = ["name", "file", "rows", "nnz", "nnz_per_row", "ranks", "rows_per_rank_max", "ghosts_max",
          "matmult_ms", "matmult_min_ms", "convert_ms", "pcsetup_ms", "vcycle_ms", "vcycle_min_ms",
          "pc", "loadavg_1min_before", "loadavg_1min_after", "matmult_rank_ms", "vcycle_rank_ms"]


def _median(xs):
    s = sorted(xs)
    n = len(s)
    return s[n // 2] if n % 2 else 0.5 * (s[n // 2 - 1] + s[n // 2])


def measure(args) -> dict:
    import petsc4py
    petsc4py.init([sys.argv[0]] + args.petsc)
    from petsc4py import PETSc
    from mpi4py import MPI
    import numpy as np

    comm = MPI.COMM_WORLD
    pcomm = PETSc.COMM_WORLD
    load_before = os.getloadavg()[0]

    viewer = PETSc.Viewer().createBinary(args.matrix, "r", comm=pcomm)
    A = PETSc.Mat().create(comm=pcomm)
    A.setType(PETSc.Mat.Type.AIJ)
    A.load(viewer)
    viewer.destroy()
    N = A.getSize()[0]
    info = A.getInfo(PETSc.Mat.InfoType.GLOBAL_SUM)
    nnz = int(info["nz_used"])
    r0, r1 = A.getOwnershipRange()
    indptr, cols, _ = A.getValuesCSR()
    ghosts = int(np.unique(cols[(cols < r0) | (cols >= r1)]).size)
    ghosts_max = comm.allreduce(ghosts, op=MPI.MAX)
    rows_max = comm.allreduce(r1 - r0, op=MPI.MAX)
    del indptr, cols

    if args.rhs:
        viewer = PETSc.Viewer().createBinary(args.rhs, "r", comm=pcomm)
        b = A.createVecLeft()
        b.load(viewer)
        viewer.destroy()
        if b.getSize() != N:
            raise SystemExit(f"ppe_kernels: {args.rhs} has {b.getSize()} entries, the matrix {N} rows")
    else:
        b = A.createVecLeft()
        b.set(1.0)
    y = A.createVecLeft()

    def timed(fn, reps):
        """Per repetition: barrier, time fn on each rank; the max over ranks per repetition (s)."""
        local = np.empty(reps)
        for k in range(reps):
            comm.Barrier()
            t0 = time.perf_counter()
            fn()
            local[k] = time.perf_counter() - t0
        worst = np.empty(reps)
        comm.Allreduce(local, worst, op=MPI.MAX)
        medians.append(comm.gather(float(np.median(local)), root=0))
        return worst

    medians = []  # per timed section, each rank's own median (rank 0 only): imbalance or a shared core

    # (a) MatMult
    for _ in range(3):
        A.mult(b, y)
    t_mult = timed(lambda: A.mult(b, y), args.matmult_reps)

    # the AIJ -> hypre conversion PCSetUp does first, timed on its own (not part of (b)'s figure)
    # (petsc4py's convert() without ``out`` converts A in place: a new Mat is given)
    H = PETSc.Mat()
    t_conv = timed(lambda: A.convert(PETSc.Mat.Type.HYPRE, out=H), 1)
    H.destroy()

    # (b) PCSetUp, once, fresh PC with PETSc's hypre defaults (BoomerAMG)
    pc = PETSc.PC().create(comm=pcomm)
    pc.setOptionsPrefix(args.prefix)
    pc.setType(PETSc.PC.Type.HYPRE)
    pc.setOperators(A, A)
    pc.setFromOptions()  # lets -ppe_pc_hypre_* on the command line change the defaults
    t_setup = timed(pc.setUp, 1)
    pc_desc = pc.getType() + ("/" + pc.getHYPREType() if hasattr(pc, "getHYPREType") else "")

    # (c) PCApply: one V-cycle
    pc.apply(b, y)
    t_vc = timed(lambda: pc.apply(b, y), args.vcycle_reps)
    if not np.isfinite(y.norm()):
        raise SystemExit("ppe_kernels: the V-cycle gave a non-finite vector")

    pc.destroy(), A.destroy(), b.destroy(), y.destroy()
    row = {
        "name": args.name or os.path.splitext(os.path.basename(args.matrix))[0],
        "file": args.matrix, "rows": N, "nnz": nnz, "nnz_per_row": f"{nnz / N:.2f}",
        "ranks": comm.size, "rows_per_rank_max": rows_max, "ghosts_max": ghosts_max,
        "matmult_ms": f"{1e3 * _median(t_mult):.4f}", "matmult_min_ms": f"{1e3 * t_mult.min():.4f}",
        "convert_ms": f"{1e3 * t_conv[0]:.3f}", "pcsetup_ms": f"{1e3 * t_setup[0]:.3f}",
        "vcycle_ms": f"{1e3 * _median(t_vc):.4f}", "vcycle_min_ms": f"{1e3 * t_vc.min():.4f}",
        "pc": pc_desc, "loadavg_1min_before": f"{load_before:.2f}",
        "matmult_rank_ms": "/".join(f"{1e3 * t:.4f}" for t in medians[0]) if comm.rank == 0 else "",
        "vcycle_rank_ms": "/".join(f"{1e3 * t:.4f}" for t in medians[3]) if comm.rank == 0 else "",
        "loadavg_1min_after": f"{os.getloadavg()[0]:.2f}",
    }
    return row if comm.rank == 0 else None


def read_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def table(rows) -> str:
    """Markdown table of the kernel rows, each 2-rank row with its speedups over the
    1-rank row of the same matrix (t1 / t2; > 1: faster on 2)."""
    one = {r["name"]: r for r in rows if int(r["ranks"]) == 1}
    out = ["| matrix | rows | nnz | nnz/row | ranks | ghosts (max/rank) | MatMult ms | PCSetUp ms | "
           "(of which AIJ→hypre ms) | V-cycle ms | MatMult speedup | PCSetUp speedup | V-cycle speedup |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        sp = ["", "", ""]
        base = one.get(r["name"])
        if base is not None and int(r["ranks"]) > 1:
            sp = [f"{float(base[k]) / float(r[k]):.2f}" for k in ("matmult_ms", "pcsetup_ms", "vcycle_ms")]
        out.append(f"| {r['name']} | {r['rows']} | {r['nnz']} | {r['nnz_per_row']} | {r['ranks']} | "
                   f"{r['ghosts_max']} | {float(r['matmult_ms']):.3f} | {float(r['pcsetup_ms']):.1f} | "
                   f"{float(r['convert_ms']):.1f} | {float(r['vcycle_ms']):.2f} | " + " | ".join(sp) + " |")
    return "\n".join(out)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                epilog="Other arguments go to PETSc (e.g. -ppe_pc_hypre_boomeramg_coarsen_type HMIS).")
    p.add_argument("matrix", nargs="?", help="PETSc binary matrix file")
    p.add_argument("--rhs", help="PETSc binary vector file (the PPE's right-hand side)")
    p.add_argument("--name", help="label in the table (default: the file's stem)")
    p.add_argument("--csv", help="append the row to this CSV (header written if new)")
    p.add_argument("--table", metavar="CSV", help="print the markdown table of CSV and exit")
    p.add_argument("--matmult-reps", type=int, default=50)
    p.add_argument("--vcycle-reps", type=int, default=20)
    p.add_argument("--prefix", default="ppe_", help="options prefix of the PC (default ppe_)")
    args, petsc = p.parse_known_args(argv)
    args.petsc = petsc
    if args.table:
        print(table(read_rows(args.table)))
        return 0
    if not args.matrix:
        p.error("a matrix file (or --table CSV) is needed")
    if args.matmult_reps < 1 or args.vcycle_reps < 1:
        p.error("repetitions must be >= 1")
    row = measure(args)
    if row is not None:
        if args.csv:
            new = not os.path.exists(args.csv) or os.path.getsize(args.csv) == 0
            with open(args.csv, "a", newline="") as f:
                w = csv.DictWriter(f, fieldnames=FIELDS)
                if new:
                    w.writeheader()
                w.writerow(row)
        print(table([row]))
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
