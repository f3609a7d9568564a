"""Inter-particle collision: a safeguard against particles closing in on each other.

Not part of the thesis. Original MPS produces pressure noise that lets pairs of
particles approach far below l0 (seen here in the dam break: pairs at 0.4 l0 at the
leading edge before a pressure spike blows the run up). The common remedy in MPS
codes is an inelastic collision between particles closer than a distance
``distance`` (in units of l0): the approaching part of their relative normal
velocity is removed, with restitution ``restitution``. For two fluid particles
(equal mass) each takes half of the impulse; against a wall or body particle (fixed)
the fluid particle takes all of it:

    v_n = (u_i − u_j)·e_ij > 0 (approaching), e_ij = r_ij⃗ / r_ij
    Δu_i = −(1 + e) m_j/(m_i + m_j) v_n e_ij,  m_j/(m_i+m_j) = ½ (fluid j) or 1 (solid j)

and the position moves by Δt Δu_i with it. Enabled by ``scheme.collision`` (null = off).
"""

from __future__ import annotations

import numpy as np

from .neighbours import Pairs
from .particles import FLUID


def close_pairs(pairs: Pairs, kind: np.ndarray, l0: float, distance: float) -> Pairs:
    """The pairs a collision can act on: fluid i, r_ij < distance·l0 (a small list,
    taken early so the full pair list can be freed before the collision runs)."""
    return pairs.subset((pairs.r < distance * l0) & (kind[pairs.i] == FLUID))


def collide(close: Pairs, velocity: np.ndarray, kind: np.ndarray, restitution: float) -> np.ndarray:
    """Velocity change Δu_i of every owned particle (zero for non-fluid rows), over the
    pairs of :func:`close_pairs`."""
    if not len(close.i):
        return np.zeros((close.n_own, 2))
    p = close
    e = p.dx / p.r[:, None]
    vn = ((velocity[p.i] - velocity[p.j]) * e).sum(axis=1)
    share = np.where(kind[p.j] == FLUID, 0.5, 1.0)
    mag = np.where(vn > 0, -(1.0 + restitution) * share * vn, 0.0)
    return p.sum_i(mag[:, None] * e)
