"""Benchmark (not a test): BoomerAMG settings on a dumped PPE (docs/results/solvers.md,
"Cheaper BoomerAMG set-ups").

    python -m mps_petsc CASE.yaml ... time.max_steps=N -ppe_ksp_view_mat binary:A.bin -ppe_ksp_view_rhs binary:b.bin
    [$(python -m mps_petsc.launch 2)] .venv/bin/python run_scripts/bench_boomeramg.py A.bin b.bin \\
        [--symmetric] [--repeat 5] [--error] "" "interp_type=multipass relax_type_down=SOR/Jacobi" ...

(The dump writes every solve of the run: stop it after the step wanted, e.g. one step from a
checkpoint.) Each further argument is one setting: words ``name=value`` of options under
``pc_hypre_boomeramg_`` (the empty string: the baseline alone). The baseline is the project's
own for that matrix: ``--symmetric`` CG with hypre's defaults (the original scheme's PPE), else
GMRES preconditioned on the right with its residual test on ||b − Ax|| and HMIS + ext+i (the
least-squares PPE's set-up before 25 December 2026; ``mps_petsc.ppe.LEAST_SQUARES_BOOMERAMG``
is its set-up now), rtol 1e-8. Each solve starts from a zero guess; the settings are
alternated REPEAT times so that load hits them alike, and the median set-up, solve and total
(ms) are printed with the iterations. ``--error``: also each setting's pressure against a solve
to 1e-13, max and median |P − P_ref| / max |P_ref|.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from petsc4py import PETSc

BASE = {"pc_type": "hypre", "pc_hypre_type": "boomeramg", "ksp_rtol": "1e-8", "ksp_max_it": "500"}
NONSYMMETRIC = {"ksp_type": "gmres", "ksp_pc_side": "right", "ksp_norm_type": "unpreconditioned",
                "pc_hypre_boomeramg_coarsen_type": "HMIS", "pc_hypre_boomeramg_interp_type": "ext+i"}


def _load(path: str, kind):
    return kind().load(PETSc.Viewer().createBinary(path, "r"))


def _solve(A, b, prefix: str, options: dict):
    opts = PETSc.Options()
    for k, v in options.items():
        opts[prefix + k] = v
    ksp = PETSc.KSP().create(A.getComm())
    ksp.setOptionsPrefix(prefix)
    ksp.setFromOptions()
    ksp.setOperators(A, A)
    x = b.duplicate()
    x.set(0.0)
    t0 = time.perf_counter()
    ksp.setUp()
    t1 = time.perf_counter()
    ksp.solve(b, x)
    t2 = time.perf_counter()
    result = (t1 - t0, t2 - t1, ksp.getIterationNumber(), ksp.getConvergedReason())
    ksp.destroy()
    return result, x


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("matrix")
    p.add_argument("rhs")
    p.add_argument("settings", nargs="*", default=[""])
    p.add_argument("--symmetric", action="store_true", help="CG with hypre's defaults (the original scheme's PPE)")
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--error", action="store_true", help="each pressure against a solve to 1e-13")
    a = p.parse_intermixed_args(argv)
    A, b = _load(a.matrix, PETSc.Mat), _load(a.rhs, PETSc.Vec)
    base = dict(BASE, **({"ksp_type": "cg"} if a.symmetric else NONSYMMETRIC))
    # each setting's full option set, built once
    settings = [dict(base, **{f"pc_hypre_boomeramg_{name}": v for name, v in (w.split("=", 1) for w in s.split())})
                for s in a.settings]
    rank0 = A.getComm().getRank() == 0
    n = A.getSize()[0]
    width = A.getInfo()["nz_used"] / n  # collective (a global sum): every rank asks
    if rank0:
        print(f"{a.matrix}: {n} rows, {width:.1f} entries a row, {A.getComm().getSize()} rank(s)")
    times = [[] for _ in settings]
    outcome = [None] * len(settings)
    solution = [None] * len(settings)  # the last repetition's, for --error
    for r in range(a.repeat):
        for k, options in enumerate(settings):
            (setup, solve, its, reason), solution[k] = _solve(A, b, f"s{r}_{k}_", options)
            times[k].append((setup, solve))
            outcome[k] = (its, reason)
    ref = None
    if a.error:
        _, ref = _solve(A, b, "ref_", dict(base, ksp_rtol="1e-13"))
    for k in range(len(settings)):
        t = 1e3 * np.array(times[k])
        line = (f"{' '.join(a.settings[k].split()) or 'baseline':70s} set-up {np.median(t[:, 0]):7.1f}  "
                f"solve {np.median(t[:, 1]):7.1f}  total {np.median(t.sum(axis=1)):7.1f} ms  "
                f"iterations {outcome[k][0]}  reason {outcome[k][1]}")
        if ref is not None:
            err = solution[k].copy()
            err.axpy(-1.0, ref)
            e = np.abs(err.getArray())
            scale = ref.norm(PETSc.NormType.INFINITY)
            line += f"  error max {err.norm(PETSc.NormType.INFINITY) / scale:.1e}"
            if A.getComm().getSize() == 1:
                line += f" median {np.median(e) / scale:.1e}"
        if rank0:
            print(line, flush=True)


if __name__ == "__main__":
    main()
