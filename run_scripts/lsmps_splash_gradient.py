"""Why a lone splash particle blew up under the least-squares preset: the first-order
surface gradient it would get at r*, from a run's last good snapshot (a diagnosis script,
docs/results/dam_break_band.md, "A bound on the least-squares row's gain").

    python run_scripts/lsmps_splash_gradient.py RUN_DIR PARTICLE_ID L0 DT [WALL_X_MIN]

From the last snapshot of RUN_DIR/particles.h5 (the state before the failed step): r* ≈
r + Δt (u + Δt g) for every particle; the extrapolated pressure of each wall particle with
x > WALL_X_MIN (default: the largest wall x − l0, the far wall; normal m = −x) by
lsmps_walls' formula with the full normal-velocity term, P_w = Σ_j ω_j [P_j + ρ g·(x_w − x_j)
+ (ρ/Δt) v_j m·(x_w − x_j)], v_j = (u_j − Δt g)·m, over its fluid neighbours; the fluid at P = 0
(a splash: surface particles); then PARTICLE_ID's first-order fit (lsmps.first_order_rows: its
2 × 2 moment matrix M1, whose inverse the surface gradient uses wherever det M1 > 1e-12 M1xx M1yy)
and the velocity change −Δt ∇P / ρ that gradient gives. Approximate (the predicted positions
leave out the viscous term; the fluid's pressures are taken as 0), enough to tell a
one-sided fit from a large pressure.
"""
from __future__ import annotations

import os
import sys

import h5py
import numpy as np

sys.path.insert(0, os.getcwd())

from mps_petsc import lsmps  # noqa: E402
from mps_petsc.neighbours import PairList  # noqa: E402

RHO, G = 1000.0, np.array([0.0, -9.81])


def main(run_dir: str, pid: int, l0: float, dt: float, wall_x_min: float | None = None) -> None:
    snaps = h5py.File(os.path.join(run_dir, "particles.h5"), "r")["snapshots"]
    g = snaps[sorted(snaps.keys(), key=int)[-1]]
    pos, vel, kind, ids, p = (g[k][...] for k in ("position", "velocity", "kind", "id", "pressure"))
    print(f"snapshot t = {g.attrs['time']:.6g} s, step {g.attrs['step']}")
    a = int(np.nonzero(ids == pid)[0][0])
    star = pos + dt * (vel + dt * G)
    re = lsmps.RADIUS_RATIO * l0
    near = np.nonzero(np.hypot(*(star - star[a]).T) < 6 * re)[0]
    x, k, v, i0 = np.ascontiguousarray(star[near]), kind[near], vel[near], int(np.nonzero(near == a)[0][0])
    pairs = PairList(x, len(x), 1.05 * re).at(x, re)
    w = np.where(pairs.r < re, (1 - pairs.r / re) ** 2, 0.0)
    if wall_x_min is None:
        wall_x_min = pos[kind == 1, 0].max() - l0
    m = np.array([-1.0, 0.0])
    pw = np.zeros(len(x))
    for wi in np.nonzero((k == 1) & (x[:, 0] > wall_x_min))[0]:
        sel = (pairs.i == wi) & (k[pairs.j] == 0)
        if not sel.any():
            continue
        om, jj = w[sel] / w[sel].sum(), pairs.j[sel]
        dxw = x[wi] - x[jj]
        vj = (v[jj] - dt * G) @ m
        pw[wi] = np.sum(om * (RHO * (dxw @ G) + RHO / dt * vj * (dxw @ m)))
        if len(jj) <= 2:
            print(f"  wall {ids[near][wi]}: fluid neighbours {[int(t) for t in ids[near][jj]]}, P_w = {pw[wi]:.4g} Pa")
    sel = pairs.i == i0
    print(f"particle {pid} at r*: neighbours (id, kind, r/l0)",
          [(int(ids[near][j]), int(k[j]), round(float(r / l0), 2)) for j, r in zip(pairs.j[sel], pairs.r[sel])])
    sx, sy = pairs.dx[sel, 0] / l0, pairs.dx[sel, 1] / l0
    m1 = np.array([[np.sum(w[sel] * sx * sx), np.sum(w[sel] * sx * sy)], [np.sum(w[sel] * sx * sy), np.sum(w[sel] * sy * sy)]])
    rcond = 1.0 / (np.abs(m1).sum(axis=0).max() * np.abs(np.linalg.inv(m1)).sum(axis=0).max())
    print(f"  M1 = {m1.tolist()}, rcond1 = {rcond:.3g} (the 5-term fit's fallback needs >= {lsmps.RCOND_MIN:g})")
    rows = lsmps.first_order_rows(pairs, l0)
    grad = (rows[sel] * (pw[pairs.j[sel]] - pw[i0])[:, None]).sum(axis=0)
    du = -dt / RHO * grad
    print(f"  first-order grad P = ({grad[0]:.4g}, {grad[1]:.4g}) Pa/m -> du = ({du[0]:.3g}, {du[1]:.3g}) m/s in one step")


if __name__ == "__main__":
    if len(sys.argv) < 5:
        sys.exit(__doc__)
    main(sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4]),
         float(sys.argv[5]) if len(sys.argv) > 5 else None)
