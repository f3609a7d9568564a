"""Particle shifting (issue 16, part 5): Fickian shifting after the position update.

Lind, Xu, Stansby & Rogers, J. Comput. Phys. 231 (2012) 1499–1523, with the
diffusion coefficient tied to the velocity as in Skillen, Lind, Stansby & Rogers,
CMAME 265 (2013) 163–173 (docs/lsmps.md):

    δr_i = −D_i ∇C_i,     D_i = A l0 |u_i| Δt + B l0²,     |δr_i| ≤ δ_max l0,

- C the particle concentration, C = n/n0 (the pnd over every pair, dummies
  included, at r*), and ∇C_i = (d/n0) Σ_j (r_ij⃗/r_ij²) w_ij, the MPS gradient of the
  concentration (the original gradient, eq. 2.21, of φ ≡ 1 with φ̂_i = 0): zero on a
  regular lattice, pointing to where particles crowd;
- ``coefficient`` A (Skillen et al.: 2), ``constant`` B (Lind et al.'s D = ½h² is
  the constant form; 0 by default), ``max`` δ_max (0.1);
- at the free surface (free-surface particles of this step) the component along the
  surface normal n̂ = −∇C/|∇C| is removed, δr ← (I − n̂n̂ᵀ)δr (Lind et al. §3.2), so
  that the surface does not diffuse outwards. With n̂ from the same ∇C that drives
  the shift, this leaves surface particles unshifted (a smoothed normal would leave
  them a tangential part; not done here); particles with no least-squares fit
  (isolated, lsmps NO_FIT) are not shifted;
- fields follow the particle by the Taylor expansion with the fitted gradient:
  u_i ← u_i + (δr_i·∇)u_i, ∇u by the least-squares fit of the PPE pairs at r*.
  P is not corrected: the next step solves for it afresh (it is that solve's
  initial guess only).

Only fluid particles are shifted; walls, dummies and bodies keep their positions.
"""

from __future__ import annotations

import numpy as np

from . import kernels
from .lsmps_kernels import NO_FIT

DIM = 2


def concentration_gradient(pairs, n0: float, n_local: int) -> np.ndarray:
    """∇C_i = (d/n0) Σ_j (r_ij⃗/r_ij²) w_ij per owned i (all the pairs given; ``n_local``
    the number of local particles, owned and ghost, the pairs index)."""
    ones, zeros = np.ones(n_local), np.zeros(n_local)
    empty = np.zeros(0, np.bool_)
    return DIM / n0 * kernels.sum_gradient(pairs.i, pairs.j, ones, zeros, empty, pairs.w, pairs.r, pairs.dx,
                                           pairs.n_own)


def displacement(grad_c: np.ndarray, speed: np.ndarray, dt: float, l0: float, params: dict,
                 surface: np.ndarray, movable: np.ndarray) -> np.ndarray:
    """δr per owned particle (module docstring); 0 where ``movable`` is false."""
    d = params["coefficient"] * l0 * speed * dt + params["constant"] * l0**2
    dr = -d[:, None] * grad_c
    gnorm = np.hypot(grad_c[:, 0], grad_c[:, 1])
    nhat = np.where((gnorm > 0)[:, None], -grad_c / np.where(gnorm > 0, gnorm, 1.0)[:, None], 0.0)
    along = (dr * nhat).sum(axis=1)
    dr = np.where(surface[:, None], dr - along[:, None] * nhat, dr)
    size = np.hypot(dr[:, 0], dr[:, 1])
    cap = params["max"] * l0
    dr *= np.where(size > cap, cap / np.where(size > 0, size, 1.0), 1.0)[:, None]
    return np.where(movable[:, None], dr, 0.0)


def shift(ps, fit, grad_c: np.ndarray, fluid: np.ndarray, surface: np.ndarray, dt: float, l0: float,
          params: dict) -> float:
    """Move the owned fluid particles of ``ps`` by δr and correct their velocities
    by (δr·∇)u with the fit ``fit`` (lsmps.LeastSquares of the PPE pairs; ghosts'
    velocities must be current). Returns max |δr| / l0 over this rank's particles."""
    n_own = ps.n_own
    u = ps["velocity"]
    speed = np.hypot(u[:n_own, 0], u[:n_own, 1])
    movable = fluid & (fit.status != NO_FIT)
    dr = displacement(grad_c, speed, dt, l0, params, surface, movable)
    grad_u = fit.gradients(u)  # ∇u_x, ∇u_y in one pass
    gx, gy = grad_u[:, 0, :], grad_u[:, 1, :]
    du = np.stack([(dr * gx).sum(axis=1), (dr * gy).sum(axis=1)], axis=1)
    ps["velocity"][:n_own] += du
    ps["position"][:n_own] += dr
    return float(np.hypot(dr[:, 0], dr[:, 1]).max() / l0) if n_own else 0.0
