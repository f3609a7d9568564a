"""One step of SPHERIC Test 6 under the least-squares preset, projected two ways
(docs/results/spheric_test6.md, "What the exact projection does at the body").

Runs ``cases/spheric_test6_re100.yaml scheme.preset=lsmps`` in-process on one rank (with
any overrides, e.g. ``scheme.wall_divergence=normal scheme.wall_normal_velocity=none``)
for STEPS steps, keeps the last step's PPE as assembled (mps_petsc.timestep._assemble),
and solves it twice with scipy:

- as the step does: A P = b, A = −L with L the least-squares Laplacian in the fluid rows
  (the wall rows the extrapolation);
- with the composite fluid rows −D Ŵ G, the divergence of the gradient it is paired
  with, Ŵ the velocities the divergence reads (the fluid's own; at wall rows the
  fluid's weighted mean, with ``wall_divergence: normal`` only its tangential part, the
  normal part being the wall's): the projection is then exact,
  D Ŵ u^{k+1} = D Ŵ u* + (Δt/ρ) b' at every fluid row (b' the range-projected b).

For each: u^{k+1} = u* − (Δt/ρ) G P in the fluid; the mean u_x of the first, second and
third fluid rows in front of the square's front face; the largest miss of that
identity over the fluid rows (0 to round-off for the composite; what the step's own
projection leaves); and the ring's pressure drag C_D,p (module forces' surface pressure). Then the blends
(1 − α)(−D Ŵ G) + α A in the fluid rows for α in BLENDS: the compact rows' share damps
the particle-scale mode that the composite does not see, at the price of a miss α
times the compact rows' difference from the composite. The
closed box has no Dirichlet row: b is projected onto each matrix's range with its
left null vector, as the solver does (mps_petsc.ppe), and λ = |Δb|/|b| printed.

    usage: python run_scripts/lsmps_composite_body.py STEPS [key=value ...]
"""

import sys
from pathlib import Path

import numpy as np
import petsc4py

petsc4py.init([sys.argv[0]])
import scipy.sparse as sp  # noqa: E402
import scipy.sparse.linalg as spl  # noqa: E402
from petsc4py import PETSc  # noqa: E402

from mps_petsc import forces, lsmps, timestep  # noqa: E402
from mps_petsc.config import load_case  # noqa: E402
from mps_petsc.parallel import world  # noqa: E402
from mps_petsc.particles import BODY, FLUID  # noqa: E402
from mps_petsc.simulation import Simulation  # noqa: E402

CASE = Path(__file__).resolve().parents[1] / "cases" / "spheric_test6_re100.yaml"
BLENDS = (0.05, 0.2, 0.5)  # α of the blended rows (printed after the two above)


def main(argv):
    steps = int(argv[0])
    overrides = argv[1:]
    case = load_case(str(CASE), ["scheme.preset=lsmps", "particles.spacing=0.1", "output.dir=/tmp/lsmps_comp_unused",
                                 "output.every=100"] + overrides)
    cap = {}
    assemble = timestep._assemble

    def keep(sim, st, pairs):
        system = assemble(sim, st, pairs)
        if sim.step_index + 1 == steps:
            ps = sim.particles
            cap.update(A=system.to_scipy().copy(), b=np.array(system.rhs, copy=True), pairs=pairs,
                       kind=st.kind.copy(), carries=st.carries_p.copy(), dirichlet=ps["dirichlet"].copy(),
                       row=ps["ppe_row"].copy(), u=ps["velocity"].copy(), x=ps["position"].copy(),
                       udiv=ps[timestep.DIV_VELOCITY].copy(), side=st.wall_side, dt=sim.dt)
        return system

    timestep._assemble = keep
    sim = Simulation(case, world(), PETSc.COMM_WORLD)
    while sim.step_index < steps:
        sim.step()
    pp, kind, row, dt = cap["pairs"], cap["kind"], cap["row"], cap["dt"]
    n = pp.n_own
    assert len(kind) == n, "one rank, no ghosts"
    pp.restore_geometry(cap["x"], sim.ref.re)
    fit = lsmps.fit_for(pp, sim.ref)
    i, j = pp.i, pp.j
    cx, cy = fit.coef[:, 0], fit.coef[:, 1]
    rho = case["physics"]["density"]
    fl = kind == FLUID
    side = cap["side"]
    normal_mode = sim.scheme.wall_divergence == "normal"

    def grad_op(cf):  # (n, n): Σ_j c_ij (P_j − P_i)
        return sp.csr_matrix((np.r_[cf, -cf], (np.r_[i, i], np.r_[j, i])), shape=(n, n))

    Gx, Gy = grad_op(cx), grad_op(cy)
    # Ŵ: velocity the divergence reads, as a linear map of the particles' velocity field
    # (n, 2 components) -> (n, 2); wall rows: the w-weighted mean of the fluid neighbours
    ww = np.where(fl[j] & side.rows[i], pp.w, 0.0)
    sw = np.bincount(i, ww, n)
    Mean = sp.csr_matrix((ww / np.where(sw[i] > 0, sw[i], 1.0), (i, j)), shape=(n, n))
    Id_f = sp.diags(fl.astype(float))
    rows_w = sp.diags(side.rows.astype(float))
    m = side.m
    # components: W_xx, W_xy, W_yx, W_yy (n, n) each: fluid identity; wall rows mean, projected
    if normal_mode:  # tangential part only: (I − m mᵀ)
        txx, txy, tyy = 1 - m[:, 0] ** 2, -m[:, 0] * m[:, 1], 1 - m[:, 1] ** 2
    else:
        txx, txy, tyy = np.ones(n), np.zeros(n), np.ones(n)
    Wxx = Id_f + rows_w @ sp.diags(txx) @ Mean
    Wxy = rows_w @ sp.diags(txy) @ Mean
    Wyy = Id_f + rows_w @ sp.diags(tyy) @ Mean

    def div_of(ux_op, uy_op):  # D applied to a field given as operators (n, k) for u_x, u_y
        return Gx @ ux_op + Gy @ uy_op

    unk = cap["carries"] & ~cap["dirichlet"]
    E = sp.csr_matrix((np.ones(unk.sum()), (np.nonzero(unk)[0], row[unk])), shape=(n, cap["A"].shape[0]))
    # pressure correction of the velocity field: δu = −(Δt/ρ) G P, only fluid rows move
    GxE, GyE = (Id_f @ Gx @ E), (Id_f @ Gy @ E)
    Lc = div_of(Wxx @ GxE + Wxy @ GyE, Wxy @ GxE + Wyy @ GyE).tocsr()  # D Ŵ G (n, nrow)
    A = cap["A"].tolil()
    A2 = cap["A"].tolil()
    frows = np.nonzero(fl & unk)[0]
    for pi in frows:
        A2.rows[row[pi]], A2.data[row[pi]] = [], []
    A2 = A2.tocsr() - (E.T[:, frows] @ Lc[frows])  # fluid rows: −D Ŵ G
    b = cap["b"]
    body = kind == BODY
    c = cap["x"][body].mean(axis=0)
    us, ud = cap["u"], cap["udiv"]

    def solve(M, label):
        # closed box: the constant is M's right null vector; b is projected onto M's range
        # as the solver does (mps_petsc.ppe: the left null vector y, Mᵀy = 0, and
        # b − (yᵀb / yᵀy) y), then the system is solved with one row pinned and the mean
        # of P removed. The projection's size relative to b is printed (λ).
        M = sp.csr_matrix(M)
        nr = M.shape[0]
        keep = np.arange(1, nr)
        Mt = M.T.tocsc()
        y = np.ones(nr)
        y[keep] = spl.spsolve(Mt[keep][:, keep], -Mt[keep][:, [0]].toarray().ravel())
        bb = b - (y @ b) / (y @ y) * y
        lam = np.linalg.norm(bb - b) / np.linalg.norm(b)
        P = np.zeros(nr)
        P[keep] = spl.spsolve(M.tocsc()[keep][:, keep], bb[keep])
        P -= P.mean()
        Pn = E @ P
        unew = us.copy()
        unew[fl, 0] -= dt / rho * (Gx @ Pn)[fl]
        unew[fl, 1] -= dt / rho * (Gy @ Pn)[fl]
        # the divergence the next source would read, with the wall rows' normal velocity fixed
        udn = unew.copy()
        wr = side.rows
        mean_new = np.c_[Mean @ unew[:, 0], Mean @ unew[:, 1]]
        if normal_mode:
            un_w = (ud[wr] * m[wr]).sum(axis=1)  # the wall's normal velocity as the step read it
            tang = mean_new[wr] - (mean_new[wr] * m[wr]).sum(axis=1)[:, None] * m[wr]
            udn[wr] = tang + un_w[:, None] * m[wr]
        else:
            udn[wr] = mean_new[wr]
        div = Gx @ udn[:, 0] + Gy @ udn[:, 1]
        # expected with an exact projection of the (range-projected) source: the fluid rows
        # read −L P = b', so with L = D Ŵ G, D Ŵ u^(k+1) = D Ŵ u* + (Δt/ρ) b'
        div_star = Gx @ ud[:, 0] + Gy @ ud[:, 1]
        expect = div_star.copy()
        expect[unk] += dt / rho * bb[row[unk]]
        miss = div - expect
        d = cap["x"] - c
        out = []
        for k in range(3):
            sel = fl & (np.abs(d[:, 1]) < 0.25) & (np.abs(d[:, 0] - (0.5 + (k + 0.5) * sim.ref.l0)) < 0.5 * sim.ref.l0)
            out.append(unew[sel, 0].mean())
        ring = forces.ring_normals(d[body], 1.0, sim.ref.l0)
        Fp = -sim.ref.l0 * (Pn[body][:, None] * ring).sum(axis=0)
        print(f"{label:10s} front rows u_x {out[0]:.3f} {out[1]:.3f} {out[2]:.3f} (body {us[body, 0].mean():.3f}); "
              f"max |D W u^(k+1) − (D W u* + (Δt/ρ) b')| fluid {np.abs(miss[fl & unk]).max():.3e} "
              f"(max |D W u*| {np.abs(div_star[fl]).max():.3e}); C_D,p ring {-2 * Fp[0]:.3f}; λ {lam:.2e}")

    print(f"step {steps}, t = {sim.time:.3f}, dt = {dt:.4g}, wall_divergence {sim.scheme.wall_divergence}, "
          f"wall_normal_velocity {sim.scheme.wall_normal_velocity}; PPE rows {cap['A'].shape[0]}, "
          f"entries per row: step {cap['A'].nnz / cap['A'].shape[0]:.1f}, composite {A2.nnz / A2.shape[0]:.1f}")
    solve(A, "step")
    solve(A2, "composite")
    for alpha in BLENDS:  # fluid rows (1 − α)(−D Ŵ G) + α (the step's): the compact rows damp
        solve((1 - alpha) * A2 + alpha * sp.csr_matrix(cap["A"]), f"blend {alpha:g}")  # wall rows agree


if __name__ == "__main__":
    main(sys.argv[1:])
