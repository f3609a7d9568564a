"""Linear stability of still water in MPS: the growth rates of small disturbances.

A validation script for issue 2 (the still tank drifts), not a test. It runs a case
(default cases/still_water_periodic.yaml: no side walls) to time T0, takes the state
there as the base, and builds the Jacobian J of one time step, z^{k+1} = F(z^k), over
the fluid particles' positions (in l0) and velocities (in l0/Δt) by central
differences (ε = 1e-7 l0; the PPE is solved by LU so that F is smooth to round-off).
An eigenvalue λ of J with |λ| > 1 is a disturbance that grows by |λ| per step, at
the rate σ = ln|λ|/Δt. The script prints the largest |λ| and σ, and where the
fastest mode's displacement lies (near the side faces, the surface, the floor).

What it showed (issue 2's note): σ = +28.8/s at l0 = 10 mm, Δt = 1 ms, for the
shipped original scheme; σ ∝ √(g/l0) (14.3/s with g/4, 40.8/s at l0 = 5 mm), and the
same with the Kondo–Koshizuka source, any relaxation, no collision. The cause is the
P̂_min of the original gradient (eq. 2.21): in still water P_i − P̂_i ≈ 2ρg l0 (the
lowest pressure near i is 2 l0 above it), a uniform repulsion between all pairs, and
under a uniform repulsion the square lattice has negative stiffness against rows
sliding past each other (``--shear`` prints it). The PPE source cannot see that
motion: sliding rows leave the pnd unchanged to first order.

usage: still_water_modes.py [CASE.yaml] [--t0 0.5] [--shear] [key=value ...]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np


def shear_stiffness(ratio: float, lattice: str = "square") -> float:
    """Stiffness against alternate rows sliding in x, under pair forces f(r) = w(r)/r
    along r_ij (the original gradient's pair term at a uniform P − P̂): Σ over
    neighbours in odd rows of 2 ∂F_x/∂x. Positive: rows pushed further apart
    (unstable). ``lattice``: square (spacing 1) or triangular (rows √3/2 apart, odd
    rows shifted by ½)."""
    m = int(np.ceil(ratio)) + 2
    k = 0.0
    for a in range(-m, m + 1):
        for b in range(-m, m + 1):
            if b % 2 == 0:
                continue
            x, y = (a, b) if lattice == "square" else (a + 0.5, b * np.sqrt(3) / 2)
            r = np.hypot(x, y)
            if r >= ratio:
                continue
            f = (ratio / r - 1) / r
            fp = -ratio / r**3 - (ratio / r - 1) / r**2  # d(w/r)/dr
            k += 2 * (fp * (x / r) ** 2 + (f / r) * (y / r) ** 2)
    return k


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("case", nargs="?", default="cases/still_water_periodic.yaml")
    ap.add_argument("--t0", type=float, default=0.5, help="time of the base state (s)")
    ap.add_argument("--shear", action="store_true", help="print the lattice's shear stiffness and exit")
    ap.add_argument("overrides", nargs="*")
    args = ap.parse_intermixed_args(argv)
    if args.shear:
        for ratio in (2.1, 2.5, 3.1, 3.5, 4.1):
            print(f"r_e = {ratio} l0: row-sliding stiffness, square lattice {shear_stiffness(ratio):+.3f}, "
                  f"triangular {shear_stiffness(ratio, 'triangular'):+.3f} (> 0: unstable)")
        return 0

    import petsc4py

    petsc4py.init([sys.argv[0], "-ppe_ksp_type", "preonly", "-ppe_pc_type", "lu"])
    from petsc4py import PETSc

    from mps_petsc.config import load_case
    from mps_petsc.parallel import world
    from mps_petsc.particles import FLUID, ParticleSet
    from mps_petsc.simulation import Simulation
    from mps_petsc.timestep import advance

    case = load_case(args.case, args.overrides + ["output.dir=/tmp/still_water_modes", "time.end=1e9"])
    sim = Simulation(case, world(), PETSc.COMM_WORLD)
    while sim.time < args.t0 - 1e-12:
        sim.step()
    base = sim.particles.persistent_owned(copy=True)
    order = np.argsort(base["id"])
    base = {k: v[order] for k, v in base.items()}
    fl = np.nonzero(base["kind"] == FLUID)[0]
    nf, l0, dt, vmax = len(fl), sim.ref.l0, sim.dt, sim.max_speed

    def step_map(z: np.ndarray) -> np.ndarray:
        f = {k: v.copy() for k, v in base.items()}
        f["position"][fl] = l0 * z[: 2 * nf].reshape(nf, 2)
        f["velocity"][fl] = (l0 / dt) * z[2 * nf :].reshape(nf, 2)
        sim.particles, sim.max_speed, sim.dt = ParticleSet(f), vmax, dt
        advance(sim)
        ps = sim.particles
        o = np.argsort(ps.owned("id"))
        fluid = ps.owned("kind")[o] == FLUID
        x, u = ps.owned("position")[o][fluid], ps.owned("velocity")[o][fluid]
        for a, periodic in enumerate(case["domain"]["periodic"]):
            if periodic:  # the image nearest the base position (wrapping is not motion)
                period = case["domain"]["max"][a] - case["domain"]["min"][a]
                d = x[:, a] - base["position"][fl, a]
                x[:, a] -= period * np.round(d / period)
        return np.concatenate([(x / l0).ravel(), (u * dt / l0).ravel()])

    z0 = np.concatenate([(base["position"][fl] / l0).ravel(), (base["velocity"][fl] * dt / l0).ravel()])
    h = 1e-7
    t = time.perf_counter()
    jac = np.empty((len(z0), len(z0)))
    for c in range(len(z0)):
        e = np.zeros(len(z0))
        e[c] = h
        jac[:, c] = (step_map(z0 + e) - step_map(z0 - e)) / (2 * h)
    lam, vec = np.linalg.eig(jac)
    order = np.argsort(-np.abs(lam))
    lam, vec = lam[order], vec[:, order]
    print(f"{args.case} at t = {args.t0} s: {nf} fluid particles, Jacobian {len(z0)}² in "
          f"{time.perf_counter() - t:.0f} s (Δt = {dt:g} s, l0 = {l0:g} m)")
    print("largest |λ| per step: " + " ".join(f"{abs(v):.5f}" for v in lam[:8]))
    print("growth rates σ = ln|λ|/Δt (1/s): " + " ".join(f"{np.log(abs(v)) / dt:+.1f}" for v in lam[:8]))
    g = float(np.hypot(*case["physics"]["gravity"]))
    print(f"σ / sqrt(g/l0) = {np.log(abs(lam[0])) / dt / np.sqrt(g / l0):.3f}")
    # Where the fastest mode lives: its share of |displacement|² by region of the
    # base state (within 3 l0 of the tank's side faces, of the surface, of the floor).
    x = base["position"][fl]
    amp = np.abs(vec[: 2 * nf, 0]).reshape(nf, 2)
    share = (amp**2).sum(axis=1)
    share /= share.sum()
    fluid0 = next(sh for sh in case["geometry"] if sh["type"] == "fluid_block")
    near_side = (x[:, 0] - fluid0["min"][0] < 3 * l0) | (fluid0["max"][0] - x[:, 0] < 3 * l0)
    near_top = x[:, 1] > x[:, 1].max() - 3 * l0
    near_floor = x[:, 1] < x[:, 1].min() + 3 * l0
    regions = {"side walls": near_side & ~near_top, "surface": near_top & ~near_side,
               "surface at the walls": near_top & near_side, "floor": near_floor & ~near_side,
               "interior": ~(near_side | near_top | near_floor)}
    print("fastest mode, share of |displacement|² (particles' share of the fluid): " + ", ".join(
        f"{k} {share[m].sum():.2f} ({m.mean():.2f})" for k, m in regions.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
