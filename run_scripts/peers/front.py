"""The benchmark's one front rule, "the furthest fluid along the floor", for particles
and for a VOF grid, and the front errors every tool is scored by.

Particles (mps_petsc, PySPH): front = max over fluid particles i of (x_i + dx/2), over
the particles whose centre lies within ``band``·dx of the floor and that have at least
``min_neighbours`` other fluid particles within 2 dx (a drop thrown ahead of the surge
is not the front). The + dx/2 is the particle's own half-width: the initial column of
width a gives exactly a, as mps_petsc's ``front_position`` diagnostic does.

VOF (interFoam): along the first cell row above the floor, the furthest x where the
water fraction passes ``level``, interpolated linearly between cell centres (the rule of
the grid-solver reference in /work/shared/reference/README.md), and the wall's face once
the last cell is wet. The α = 0.5 level is the particle edge's counterpart.

Errors: Z = x/a and T = t·sqrt(2g/a);
- against a reference front (T_r, Z_r): RMS of Z(T_r) − Z_r over T_r in [0.3, 3]
  (the window of the issue on convergence), Z interpolated linearly in T;
- against Martin & Moyce: mps_petsc.post.plot.front_error (raw and with T − 0.175).
"""

from __future__ import annotations

import math

import numpy as np

A = 0.216            # column width (m), cases/dam_break.yaml
G = 9.81
T_WINDOW = (0.3, 3.0)


def particle_front(x, y, dx, floor=0.0, band=2.0, min_neighbours=2):
    """Front x (m) of fluid particles at (x, y) of spacing dx (module docstring)."""
    from scipy.spatial import cKDTree

    x, y = np.asarray(x, float), np.asarray(y, float)
    if x.size == 0:
        return math.nan
    pts = np.column_stack([x, y])
    counts = np.array([len(n) - 1 for n in cKDTree(pts).query_ball_point(pts, 2.0 * dx)])
    keep = ((y - floor) < band * dx) & (counts >= min_neighbours)
    return float(x[keep].max() + 0.5 * dx) if keep.any() else math.nan


def vof_front(xc, alpha, level):
    """Furthest x along one cell row (centres ``xc``, ascending) where ``alpha`` >= level,
    interpolated to where it crosses ``level`` towards the next cell; NaN if nowhere."""
    xc, alpha = np.asarray(xc, float), np.asarray(alpha, float)
    wet = np.nonzero(alpha >= level)[0]
    if wet.size == 0:
        return math.nan
    i = int(wet[-1])
    if i + 1 >= xc.size:  # wet up to the far wall: the front is the wall's face
        return float(xc[i] + 0.5 * (xc[i] - xc[i - 1])) if i > 0 else float(xc[i])
    a0, a1 = alpha[i], alpha[i + 1]
    f = (a0 - level) / (a0 - a1) if a0 != a1 else 0.0
    return float(xc[i] + f * (xc[i + 1] - xc[i]))


def to_TZ(t, x):
    t, x = np.asarray(t, float), np.asarray(x, float)
    ok = np.isfinite(t) & np.isfinite(x)
    order = np.argsort(t[ok], kind="stable")
    return t[ok][order] * math.sqrt(2 * G / A), x[ok][order] / A


def rms_against(T, Z, T_ref, Z_ref, window=T_WINDOW):
    """RMS of Z(T_ref) − Z_ref over T_ref within ``window`` and within the run's own
    time range; NaN when the run does not cover the window's end (a stopped run is not
    scored on a shorter window)."""
    T_ref, Z_ref = np.asarray(T_ref, float), np.asarray(Z_ref, float)
    keep = (T_ref >= window[0]) & (T_ref <= window[1]) & np.isfinite(Z_ref)
    if len(T) == 0 or T[-1] < window[1] - 1e-9:
        return math.nan
    d = np.interp(T_ref[keep], T, Z) - Z_ref[keep]
    return float(np.sqrt(np.mean(d * d)))


def martin_moyce_rms(t, x, shift=0.0):
    from mps_petsc.post.plot import front_error

    return front_error(t, x, A, [0.0, -G], shift=shift)
