"""Benchmark (not a test): the least-squares fit's compiled passes on their own.

A square lattice of 316 × 316 particles (99 856, l0 = 1 mm) jittered by ±0.1 l0
(seed 1), its pairs within r_ls = 3.1 l0 (2.9e6), and the best of five calls of each
pass of mps_petsc.lsmps: the fit (moments, Cholesky inverse, rcond), the gradient
of one field, the gradients of two (shifting), the divergence, the Laplacian rows,
all five derivatives. 1 process; compare checkouts side by side on the same machine
(run it from each tree in turn). ``--save FILE.npz`` keeps the results, so that two
checkouts can be compared bit for bit (``--compare A.npz B.npz``).

    python run_scripts/bench_lsmps_kernels.py [--save FILE.npz]
    python run_scripts/bench_lsmps_kernels.py --compare A.npz B.npz
    python run_scripts/bench_lsmps_kernels.py --against COMMIT [--rounds 20]

``--against COMMIT``: mps_petsc/lsmps_kernels.py of COMMIT (``git show``, compiled
without numba's cache) and of this checkout, called on the same arrays in turn in one
process (which goes first flips every round), best of ``--rounds`` of each: the fit's moments and inverse, two fields'
gradients, the Laplacian rows. Both sides then share the machine's state at every
instant, which two processes run one after the other do not (the machine's speed moves
by tens of per cent within a minute).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
import types

import numpy as np

sys.path.insert(0, os.getcwd())  # the checkout it is run from (a worktree too)

from mps_petsc import lsmps  # noqa: E402
from mps_petsc.neighbours import PairList  # noqa: E402

L0, SIDE, JITTER, SEED, REPEATS = 0.001, 316, 0.1, 1, 5


def best_ms(call):
    times, out = [], None
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        out = call()
        times.append(time.perf_counter() - t0)
    return 1e3 * min(times), out


def kernels_of(commit: str) -> types.ModuleType:
    """lsmps_kernels as of ``commit``, compiled afresh (numba's cache keys on the file)."""
    src = subprocess.run(["git", "show", f"{commit}:mps_petsc/lsmps_kernels.py"], check=True,
                         capture_output=True, text=True).stdout
    mod = types.ModuleType(f"lsmps_kernels_{commit}")
    sys.modules[mod.__name__] = mod
    exec(compile(src.replace("cache=True", "cache=False"), f"{commit}:lsmps_kernels.py", "exec"), mod.__dict__)
    return mod


def against(commit: str, rounds: int, pairs, phi2) -> None:
    """The kernels of ``commit`` and of this checkout alternated (module docstring)."""
    from mps_petsc import lsmps_kernels

    indptr = lsmps.row_offsets(pairs)
    dx, r, re = np.ascontiguousarray(pairs.dx), np.ascontiguousarray(pairs.r), lsmps.RADIUS_RATIO * L0
    cols, every = np.arange(2, dtype=np.int64), np.zeros(0, np.bool_)
    sides = {}
    for name, k in ((commit, kernels_of(commit)), ("this checkout", lsmps_kernels)):
        inv, status = k.lsmps_moments(indptr, dx, r, re, L0, lsmps.RCOND_MIN, lsmps.MIN_NEIGHBOURS)[:2]
        order = k.fit_order(status)
        sides[name] = {
            "fit": lambda k=k: k.lsmps_moments(indptr, dx, r, re, L0, lsmps.RCOND_MIN, lsmps.MIN_NEIGHBOURS),
            "gradients_2": lambda k=k, inv=inv, order=order: k.lsmps_apply(indptr, pairs.j, dx, r, re, L0, inv,
                                                                           order, cols, phi2, every),
            "laplacian": lambda k=k, inv=inv, order=order: k.lsmps_laplacian(indptr, dx, r, re, L0, inv, order,
                                                                             np.zeros(0), np.zeros(0), 0.0)}
    best = {s: {p: np.inf for p in calls} for s, calls in sides.items()}
    for k in range(rounds):
        # the order flipped every round, so that neither side always runs in the other's
        # wake: identical kernels on the two sides measured up to 35 % apart
        for side, calls in (list(sides.items()) if k % 2 == 0 else list(sides.items())[::-1]):
            for p, call in calls.items():
                t0 = time.perf_counter()
                call()
                best[side][p] = min(best[side][p], time.perf_counter() - t0)
    print(f"best of {rounds} alternated rounds (ms):")
    for side, times in best.items():
        print(f"  {side:16s} " + "  ".join(f"{p} {1e3 * t:6.1f}" for p, t in times.items()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--save")
    ap.add_argument("--compare", nargs=2)
    ap.add_argument("--against", metavar="COMMIT")
    ap.add_argument("--rounds", type=int, default=20)
    args = ap.parse_args()
    if args.compare:
        a, b = (np.load(f) for f in args.compare)
        for k in a.files:
            print(f"{k:12s} {'bitwise equal' if np.array_equal(a[k], b[k]) else 'DIFFERENT'}")
        return
    g = np.stack(np.meshgrid(np.arange(SIDE), np.arange(SIDE)), -1).reshape(-1, 2) * L0
    g = g + np.random.default_rng(SEED).uniform(-JITTER, JITTER, g.shape) * L0
    re = lsmps.RADIUS_RATIO * L0
    pairs = PairList(g, len(g), 1.05 * re).at(g, re)
    phi = np.ascontiguousarray(np.sin(50 * g[:, 0]) * np.cos(30 * g[:, 1]))
    u = np.ascontiguousarray(np.stack([phi, 2 * phi], axis=1))
    if args.against:
        return against(args.against, args.rounds, pairs, u)
    lsmps.LeastSquares(pairs, L0, fallback_laplacian=1.0).gradient(phi)  # compile / load the kernels
    print(f"{len(g)} particles, {len(pairs.i)} pairs, best of {REPEATS} (ms):")
    results = {}
    ms, fit = best_ms(lambda: lsmps.LeastSquares(pairs, L0, fallback_laplacian=1.0))
    results["inverse"] = fit.inverse
    print(f"  fit (moments + inverse)  {ms:7.1f}")
    for name, call in (("gradient", lambda: fit.gradient(phi)), ("gradients_2", lambda: fit.gradients(u)),
                       ("divergence", lambda: fit.divergence(u)), ("laplacian", lambda: fit.laplacian),
                       ("derivatives", lambda: fit.derivatives(phi))):
        ms, results[name] = best_ms(call)
        print(f"  {name:24s} {ms:7.1f}")
    if args.save:
        np.savez(args.save, **results)


if __name__ == "__main__":
    main()
