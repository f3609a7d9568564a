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

``solid_distance`` (default: ``distance``) is the distance against wall, dummy and body
particles. At 0.5 l0 the gaps of a solid lattice (spacing l0) are exactly wide enough
to let a particle through: a free-surface droplet (P = 0, so no pressure holds it off)
that lands between two particles of a wall's top row sinks into the wall between
their columns, the pair normals turning horizontal as it goes (the dam break at 6 mm,
docs/results/dam_break.md). With a larger distance d the two pairs' normals still have
a vertical part when the collision starts, at height h = √(d² − l0²/4) above the row:
the two impulses take 2(1 + e)(h/d)² of the fall speed, all of it when
d ≥ (l0/2)/√(1 − 1/(2(1 + e))), 0.655 l0 for e = 0.2; at 0.7 l0 the droplet is held
above the row (tests/test_penetration.py: its lowest point 0.48 l0 above the row's
centres, against through the lattice at 0.5 and 0.6 l0).
"""

from __future__ import annotations

import numpy as np

from . import kernels
from .neighbours import Pairs
from .particles import FLUID


def close_pairs(pairs: Pairs, kind: np.ndarray, l0: float, distance: float,
                solid_distance: float | None = None) -> Pairs:
    """The pairs a collision can act on: fluid i, r_ij < distance·l0, or
    r_ij < solid_distance·l0 when j is a wall, dummy or body particle (``None``: the
    same distance); a small list, taken early so the full pair list can be freed
    before the collision runs."""
    solid = distance if solid_distance is None else solid_distance
    # One compiled pass for the mask (numpy's form gathered kind at i and j over the
    # whole list and made three temporaries of its length: 8.7 ms a step at 1e5).
    mask = kernels.close_mask(pairs.i, pairs.j, pairs.r, np.ascontiguousarray(kind, dtype=np.int8),
                              FLUID, distance * l0, solid * l0)
    return pairs.subset(mask)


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
