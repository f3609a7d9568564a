"""The still tank's projection map and its eigenvalues (docs/lsmps.md, "The modes beside
walls and below the free surface").

cases/hydrostatic.yaml with scheme.preset=lsmps (and any overrides), in-process, one
rank, three steps from rest. The PPE matrix of the third step is kept as assembled
(mps_petsc.timestep._assemble) and, with the same step's least-squares rows, the
linear map from the fluid's u* to u^{k+1} is built:

    u^{k+1} = u* − (Δt/ρ) G P,   A P = −(ρ/Δt) D W u*   (fluid rows; wall rows: no u*),

G the scheme's pressure gradient (the 5-term fit's rows, the linear fit's in the
surface band with scheme.surface_gradient: first_order), D the least-squares
divergence, W the velocities it reads (u* of the fluid, ū* at the wall rows). It
prints the largest |λ| of that map (dense, scipy), where its mode lives (column, row
of the fluid lattice) and max |λ| − 1. Options:

- ``--composite``: the fluid rows of A replaced by −D W G (the map is then a
  projection: |M² − M| and the largest |λ| are printed);
- ``--incremental``: with the composite rows, the incremental scheme (the old P's
  gradient in the prediction, the PPE for the increment): the joint (u, P) map;
- ``--variants``: the first-order fit's rows for D, and for both G and D, in the band.

    usage: python run_scripts/lsmps_modes_eig.py [--composite] [--incremental] [--variants] [key=value ...]
"""

import sys
from pathlib import Path

import numpy as np
import petsc4py

petsc4py.init([sys.argv[0], "-ppe_ksp_rtol", "1e-13"])
import scipy.linalg as sl  # noqa: E402
import scipy.sparse as sp  # noqa: E402
import scipy.sparse.linalg as spl  # noqa: E402
from petsc4py import PETSc  # noqa: E402

from mps_petsc import lsmps, lsmps_walls, timestep  # noqa: E402
from mps_petsc.config import load_case  # noqa: E402
from mps_petsc.parallel import world  # noqa: E402
from mps_petsc.particles import FLUID  # noqa: E402
from mps_petsc.simulation import Simulation  # noqa: E402

CASE = Path(__file__).resolve().parents[1] / "cases" / "hydrostatic.yaml"


def main(argv):
    flags = {a for a in argv if a.startswith("--")}
    overrides = [a for a in argv if not a.startswith("--")]
    case = load_case(str(CASE), ["scheme.preset=lsmps", "output.dir=/tmp/lsmps_modes_unused"] + overrides)
    cap = {}
    assemble = timestep._assemble

    def keep(sim, st, pairs):
        system = assemble(sim, st, pairs)
        cap.update(A=system.to_scipy().copy(), pairs=pairs, kind=st.kind.copy(), carries=st.carries_p.copy(),
                   dirichlet=sim.particles["dirichlet"].copy(), row=sim.particles["ppe_row"].copy())
        return system

    timestep._assemble = keep
    sim = Simulation(case, world(), PETSc.COMM_WORLD)
    for _ in range(3):
        sim.step()
    pp, kind, carries, dirichlet, row = cap["pairs"], cap["kind"], cap["carries"], cap["dirichlet"], cap["row"]
    ps, n = sim.particles, sim.particles.n_own
    assert len(kind) == n, "one rank, no ghosts"
    pp.restore_geometry(ps["position"], sim.ref.re)
    fit = lsmps.fit_for(pp, sim.ref)
    i, j, l0 = pp.i, pp.j, sim.ref.l0
    fl = kind == FLUID
    fidx = np.nonzero(fl)[0]
    nf = len(fidx)
    fmap = -np.ones(n, int)
    fmap[fidx] = np.arange(nf)
    # W: the velocities D reads, from the fluid's (identity; ū* at the wall rows)
    side = lsmps_walls.fluid_side(pp, kind, ps["velocity"], sim.scheme.dummy_pressure)
    ww = np.where(fl[j] & side.rows[i], pp.w, 0.0)
    sw = pp.sum_i(ww)
    m = ww > 0
    W1 = sp.csr_matrix((np.r_[np.ones(nf), ww[m] / sw[i[m]]], (np.r_[fidx, i[m]], np.r_[np.arange(nf), fmap[j[m]]])),
                       shape=(n, nf))
    W = sp.kron(W1, sp.eye(2)).tocsr()

    def div_op(cfx, cfy):
        out = None
        for cf, comp in ((cfx, 0), (cfy, 1)):
            op = sp.csr_matrix((np.r_[cf, -cf], (np.r_[i, i], np.r_[2 * j + comp, 2 * i + comp])), shape=(n, 2 * n))
            out = op if out is None else out + op
        return out

    def grad_op(cf):
        return sp.csr_matrix((np.r_[cf, -cf], (np.r_[i, i], np.r_[j, i])), shape=(n, n))

    cx, cy = fit.coef[:, 0], fit.coef[:, 1]
    fs = ps["free_surface"][:n].astype(bool)
    band = fl & (fs | (pp.count_i(fs) > 0))
    first = lsmps.first_order_rows(pp, l0)
    gx, gy = cx, cy
    if sim.scheme.surface_gradient == "first_order":
        gx, gy = np.where(band[i], first[:, 0], cx), np.where(band[i], first[:, 1], cy)
    A = cap["A"].tocsc()
    unk = carries & ~dirichlet
    E = sp.csr_matrix((np.ones(unk.sum()), (np.nonzero(unk)[0], row[unk])), shape=(n, A.shape[0]))
    Sf = sp.csr_matrix((np.ones(nf), (np.arange(nf), fidx)), shape=(nf, n))
    srows = fl & unk
    Ssel = sp.diags(srows.astype(float))
    dt, rho = sim.dt, case["physics"]["density"]
    pos = ps["position"][fidx]
    c0 = np.rint((pos[:, 0] - pos[:, 0].min()) / l0).astype(int)
    r0 = np.rint((pos[:, 1] - pos[:, 1].min()) / l0).astype(int)

    def spectrum(A_, Gx, Gy, D, label):
        B = E.T @ Ssel @ D @ W
        P = E @ spl.splu(A_.tocsc()).solve(-(rho / dt) * B.toarray())
        M = np.eye(2 * nf)
        M[0::2] += -(dt / rho) * (Sf @ Gx @ P)
        M[1::2] += -(dt / rho) * (Sf @ Gy @ P)
        ev, vec = sl.eig(M)
        o = np.argsort(-np.abs(ev))
        v = vec[:, o[0]]
        top = np.argsort(-np.hypot(np.abs(v[0::2]), np.abs(v[1::2])))[:3]
        print(f"{label}: largest |λ| {np.abs(ev[o[0]]):.5f} (max |λ| − 1 = {np.abs(ev).max() - 1:.2e}), "
              f"mode at (col, row) {[(int(c0[t]), int(r0[t])) for t in top]}, "
              f"x/y share {np.linalg.norm(v[0::2]):.2f}/{np.linalg.norm(v[1::2]):.2f}", flush=True)
        return M

    Gx, Gy, D = grad_op(gx), grad_op(gy), div_op(cx, cy)
    print(f"overrides {overrides}: dummy_pressure {sim.scheme.dummy_pressure}, "
          f"surface_gradient {sim.scheme.surface_gradient}, {A.nnz / A.shape[0]:.1f} entries per PPE row")
    spectrum(A, Gx, Gy, D, "the step's map")
    if "--variants" in flags:
        fx, fy = np.where(band[i], first[:, 0], cx), np.where(band[i], first[:, 1], cy)
        spectrum(A, Gx, Gy, div_op(fx, fy), "first-order D in the surface band")
        spectrum(A, grad_op(fx), grad_op(fy), div_op(fx, fy), "first-order G and D in the surface band")
    if "--composite" in flags or "--incremental" in flags:
        perm = np.empty(2 * nf, int)
        perm[0::2], perm[1::2] = np.arange(nf), nf + np.arange(nf)
        Gf = sp.vstack([Sf @ Gx, Sf @ Gy]).tocsr()[perm]
        Lc = (D @ W @ Gf @ E).tocsr()
        rowsel = np.nonzero(srows)[0]
        A2 = A.tolil()
        for pi in rowsel:
            A2.rows[row[pi]], A2.data[row[pi]] = [], []
        A2 = A2.tocsr() - (E.T[:, rowsel] @ Lc[rowsel])
        print(f"composite rows: {A2.nnz / A2.shape[0]:.1f} entries per PPE row")
        M2 = spectrum(A2, Gx, Gy, D, "composite L = D W G")
        print(f"  |M² − M| = {np.abs(M2 @ M2 - M2).max():.1e}")
        if "--incremental" in flags:
            fr = np.zeros(A.shape[0])
            fr[row[srows]] = 1.0
            F = (sp.diags(fr) @ (A - A2)).toarray()
            lu = spl.splu(A)
            p_u = lu.solve(-(rho / dt) * (E.T @ Ssel @ D @ W).toarray())
            p_p = lu.solve(F)
            Gi = np.zeros((2 * nf, A.shape[0]))
            Gi[0::2], Gi[1::2] = (Sf @ Gx @ E).toarray(), (Sf @ Gy @ E).toarray()
            J = np.block([[np.eye(2 * nf) - (dt / rho) * Gi @ p_u, -(dt / rho) * Gi @ p_p], [p_u, p_p]])
            print(f"incremental (u, P) map: largest |λ| {np.abs(sl.eigvals(J)).max():.5f}")


if __name__ == "__main__":
    main(sys.argv[1:])
