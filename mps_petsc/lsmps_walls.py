"""Wall rows of the least-squares PPE (issue 16, part 4): ``scheme.wall_condition``.

With the least-squares Laplacian a wall particle's own Laplacian row (``ppe``, the
thesis's treatment: its fit sees only the fluid side, dummies carry no pressure) does
not fix the pressure's normal derivative at the wall: from rest the first step of
the still tank gives P ≈ 0 and the fluid falls through the floor (measured,
cases/hydrostatic.yaml, l0 = 10 mm). Two replacements, for every wall or body particle
with fluid neighbours (fluid_side / the rows below):

``extrapolated`` (the preset's): the wall's pressure from the fluid's (Adami, Hu &
Adams, J. Comput. Phys. 231 (2012) 7057, eq. 27, wall at rest):

    P_w = Σ_j ω_j P_j + ρ Σ_j ω_j g·(x_w − x_j),   ω_j = w_wj / Σ_k w_wk (fluid j, k),

so the fits of fluid near the wall see a field whose normal derivative is ρ g·n.

``neumann``: the projection's own condition through the fit (Matsunaga et al.,
CMAME 358 (2020) 112624, impose a Neumann condition inside the fit),

    u^{k+1}·m = u_w·m,  u^{k+1} = u* − (Δt/ρ)∇P   ⇒   ∂P/∂m = (ρ/Δt)(ū* − u_w)·m,

m the unit normal into the fluid, m ∝ Σ_{j fluid} w_ij (x_j − x_i), ū* the fluid's
w-weighted mean u*, ∂P/∂m = Σ_j (m·c_ij)(P_j − P_i) with the least-squares gradient
rows c_ij. It reads u* with gain ρ/Δt, and where the fluid beside a wall is a few
surface particles (the walls above the water) that feedback grows: measured on the
still tank, v_max 5e-4 m/s at 0.1 s growing to a blow-up at 0.74 s, against 7e-10 m/s
at 0.1 s with ``extrapolated``.

Both: the source's ∇·u* reads ū* at the wall rows (:func:`divergence_velocity`): a
fluid fit that read the wall's own velocity would impose the no-penetration twice
(measured, still tank from rest: P ≈ 2.1 ρgh with the Neumann rows, 2.6 ρgh with
∂P/∂n = ρg·n rows), and walls are never free-surface rows (a P = 0 wall above the
water puts a kink into the fits at the contact line).

``scheme.dummy_pressure`` (true in the preset; ``extrapolated`` only): the dummy
particles carry the extrapolated pressure too, as every wall particle within the
kernel's support does in Adami et al. (their eq. 27 is for all of them), so that
the fit of a fluid particle beside a wall sees three pressure-carrying wall layers,
as many as a fluid particle inside sees on each side. Why (measured, still tank,
l0 = 10 mm): with the wall layer alone the fit of the first fluid column is one
layer deep on the wall side, and the projection u* → u* − (Δt/ρ)∇P, with the PPE
Laplacian not the product of the divergence and gradient it is paired with (the
least-squares rows: L ≠ D G), has an eigenvalue above 1 for the normal velocity of
the first row beside the walls alternating particle by particle: 1.0157 per step
(the map assembled from the step's own rows, scipy eig), a velocity seeded in that
pattern in the side columns grows 8.5 times in 0.15 s (doubling 0.049 s) whatever the
shifting, the viscosity or the density-error term (each switched off: 8.5, 8.6 and
9.5 times), and from round-off the run stops at 1.71 s. With the dummies' rows the
seeded pattern decays (1e-6 m/s → 0.95e-6 m/s in 0.15 s); with it and
``scheme.surface_gradient: first_order`` (the same kind of mode below the free
surface, module timestep) the assembled map has no eigenvalue above 1 (max |λ| − 1 =
1.4e-14; run_scripts/lsmps_modes_eig.py, docs/lsmps.md). Dummies far from the fluid get
the mean of their neighbours (:func:`extrapolated_rows`). With the composite
Laplacian L = D W G (W: ū* at wall rows) in the fluid rows the map is a projection
(|M² − M| 6e-10, largest |λ| 1, measured); it needs a stencil two fits wide and is
not done here.

``scheme.wall_normal_velocity`` (``full`` in the preset; ``extrapolated`` only): the
extrapolation above reads no velocity, so it supports the fluid against gravity and
nothing more; the fluid's normal velocity into the wall meets a response only from the
PPE rows of the fluid (the source's density error), and a free-surface particle (a
P = 0 row) has none. Measured (dam break, l0 = 12 mm, the preset before this key):
particle 614, the front's tip, slides down onto the floor as a free-surface particle
with v_y = −0.62 → −0.82 m/s over 0.100–0.118 s, the pressure gradient of its fit giving
5–9 m/s² upwards (less than g: the wall rows under it carry 40–400 Pa, ρ g times
their depth below the fluid), and passes the floor's first layer at 0.128 s. The term
adds the wall's condition of the projection, u^{k+1}·m = u_w·m with u^{k+1} = u* −
(Δt/ρ)∇P, i.e. ∂P/∂m = (ρ/Δt)(u* − u_w)·m, of which ρ g·m is already in the row:

    P_w = Σ_j ω_j [P_j + ρ g·(x_w − x_j) + (ρ/Δt) v_j m·(x_w − x_j)],
    v_j = (u*_j − u_w − Δt g)·m   (full),   v_j = min((u*_j − u_w − Δt g)·m, 0)   (approach),

m the wall particle's unit normal into the fluid (:func:`fluid_side`). It is Adami et
al.'s eq. 27 with the wall's acceleration a_w read as the acceleration that stops the
fluid's relative normal velocity within the step, (u*_j − Δt g − u_w)·m / Δt, and the
Neumann rows' condition (below; Matsunaga et al. 2020) written into the extrapolation.
At rest v_j = 0 and the row is the hydrostatic one. ``approach`` keeps only fluid
moving into the wall (a wall that pushes and does not pull); measured, it rectifies
round-off in the still tank (drift 2.6e-5 l0 at 4 s, growing about linearly, against
1.3e-8 l0 with ``full``) and the 6 mm dam break stops at 0.9775 s, so the preset takes
``full`` (docs/lsmps.md, "The dam break"). ``none``: the row above.
The term's price, measured (6 mm dam break, the preset with the dam break's surface rule and
with the keys below; docs/results/dam_break_band.md, "Starts taken together"): it reads the
normal velocity of every fluid neighbour within 3 l0, not the fluid's at the wall, so under
the surge's nose, fluid coming down onto the floor, the floor
rows carry −4.8 … +10 kPa beside a layer whose ρ g h is 0.6–1.6 kPa; the floor's first
fluid row is slowed to rest and pushed back (−0.47 m/s at t = 0.25 s against 2.6 m/s above
it) and the front rides over it. ``none`` with ``scheme.wall_divergence: normal`` keeps
that row with the fluid above it. ``gap`` keeps of each v_j only what would close the
fluid particle's gap to the wall, less l0/2 (GAP_CLEARANCE), within the step,
v_j → min(v_j + max(m·(x_j − x_w) − l0/2, 0)/Δt, 0): 0 at rest and wherever the fluid
can still slow down before the wall. Measured (the same 6 mm support-rule run with
``gap``, docs/results/dam_break_band.md): the floor row is freed and overtakes the fluid
above it (3.11 against 2.45 m/s at 0.2 s, 5.12 against 2.71 at 0.246 s), the front runs
ahead of the reference (+0.032) and the run blows up at 0.246 s, before the impact; at
12 mm a particle passes the far wall at 0.324 s. Not in the preset. ``near`` keeps the
``full`` v_j of the fluid neighbours within 1.5 l0 of the wall particle (NEAR_REACH: the
first fluid row) and none above: the support rule with it runs all six 12 and 6 mm dam-break
starts through the impact to 0.6 s (and 3 mm to 0.35 s), its floor row slowed less than with
``full`` (6 mm, 1.79 against 2.42 m/s above at 0.2 s, 1.03 against 2.80 at 0.3 s; ``full``:
0.57 / 2.31, −0.47 / 2.77), its front nearer the reference's band at 12 and 6 mm but not
converging (docs/results/dam_break_band.md). Not in the preset.

``scheme.wall_velocity_support`` f (default 0, off, and 0 in the preset): the term's weights become
w_wj / max(Σ_k w_wk, f n0). Adami's ω_j = w_wj / Σ_k w_wk extrapolates a pressure, and
for that the normalisation is right whatever the support; for the velocity term it
makes a wall particle that one fluid particle reaches at the edge of the kernel hold
that particle as if the whole support were fluid moving at its velocity. Measured
(1.5 mm dam break, Courant 0.15, both blow-ups; docs/results/dam_break_band.md): a
splash particle 3.05 l0 from the far wall, the only fluid neighbour of a wall
particle (w = 0.016 against n0 = 18.98 at r_e = 3.1 l0), moving into it at 3.8 m/s
gave that wall row P_w = 5.3e5 Pa. With f n0 in the denominator a row with a full
fluid side (Σw ≥ f n0) is unchanged and a sparsely reached one holds its fluid with
their share of a full support. With f = 0.25 (and the cone rule, the gain bound and the
surface rcond) the 1.5 mm dam break at Courant 0.15 runs past the impact to 0.4 s (every
run before stopped at 0.31–0.36 s); not yet in the preset (not measured on the other
cases).

Both rows are written in the PPE's form Σ_j a_ij (P_j − P_i) = s_i (module ppe), on
the Laplacian rows' scale (see each function). Wall particles with no fluid
neighbour keep their Laplacian row (without ``dummy_pressure``) (no fluid fit reaches them: pair lists are
symmetric). Moving walls: ``extrapolated`` leaves out the wall's acceleration a_w
(Adami's (g − a_w)): exact for walls at rest or in uniform motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import lsmps
from . import lsmps_kernels as kern
from .neighbours import Pairs
from .particles import BODY, DUMMY, FLUID, WALL


@dataclass
class FluidSide:
    """Per owned particle: ``rows`` (a wall or body particle with fluid neighbours),
    ``m`` the unit normal into the fluid, ``u_bar`` ū*, the w-weighted mean of the
    fluid neighbours' u* (both 0 where ``rows`` is false)."""

    rows: np.ndarray
    m: np.ndarray
    u_bar: np.ndarray


def solid_rows(kind: np.ndarray, dummies: bool = False) -> np.ndarray:
    """Wall and body particles (and dummies with ``dummies``: scheme.dummy_pressure)."""
    solid = (kind == WALL) | (kind == BODY)
    return solid | (kind == DUMMY) if dummies else solid


def fluid_side(pairs: Pairs, kind: np.ndarray, velocity: np.ndarray, dummies: bool = False) -> FluidSide:
    """m_i ∝ Σ_{j fluid} w_ij (x_j − x_i) and ū*_i = Σ_{j fluid} w_ij u*_j / Σ w_ij of
    the owned wall and body particles of ``pairs`` (the PPE pairs at r*; dummies too
    with ``dummies``)."""
    n_own = pairs.n_own
    solid = solid_rows(kind[:n_own], dummies)
    # Σ w, Σ w dx, Σ w u* over the fluid neighbours of the solid rows: one compiled pass
    # (lsmps_kernels; the numpy form gathered (m, 2) arrays per pair)
    sw, m, wu = kern.fluid_side(lsmps.row_offsets(pairs), pairs.j, _f64(pairs.dx), _f64(pairs.w),
                                kind == FLUID, solid, _f64(velocity))
    norm = np.hypot(m[:, 0], m[:, 1])
    rows = solid & (sw > 0) & (norm > 0)
    m = np.where(rows[:, None], m / np.where(rows, norm, 1.0)[:, None], 0.0)
    u_bar = np.where(rows[:, None], wu / np.where(rows, sw, 1.0)[:, None], 0.0)
    return FluidSide(rows, m, u_bar)


def divergence_velocity(side: FluidSide, velocity: np.ndarray, n_own: int, mode: str = "fluid_mean",
                        gravity=(0.0, 0.0), dt: float = 0.0) -> np.ndarray:
    """The owned velocities for the PPE source's ∇·u*: u* of the fluid, and at the wall
    rows (``scheme.wall_divergence``):

    ``fluid_mean``: ū*. The no-penetration condition is the wall rows' (:func:`neumann_rows`,
    or the extrapolation's normal-velocity term); a fluid fit that read the wall's own
    velocity as well would impose it twice (measured, still tank from rest: pressure
    slope 2.1 ρg with the Neumann rows, 1.6 ρg with the extrapolated rows; the wall's
    velocity with no gravity term in the extrapolation gives 0.6 ρg: the least-squares
    divergence of a velocity jump is no sharp layer).

    ``normal``: ū* + [(u_w + Δt g − ū*)·m] m, the fluid's tangential velocity and the
    wall's normal one, moved by the prediction's Δt g as the fluid is (the hydrostatic
    part is the extrapolation's, ρ g·(x_w − x_j), so at rest the row reads ū* and
    imposes nothing twice). The body's motion then enters the source as a jump in
    the normal velocity, as a moving wall's velocity enters the continuity equation
    in SPH (Adami et al. 2012), instead of through the extrapolated pressure.
    Measured on SPHERIC Test 6 at D/l0 = 10 (docs/results/spheric_test6.md): with
    ``wall_normal_velocity: full`` the ring and the first fluid row form a
    checkerboard (P 1.39 and −0.14 at the front face, the second row 0.57 at t = 2.5)
    and the mean C_D over t = 1.5–3 rises from 4.26 to 5.88 when Δt is halved, because
    the term asks every fluid neighbour within the fit, whose velocity differs from the
    body's by the flow's own gradient, to reach the body's velocity in one step; with
    ``normal`` and no term the face pressure is smooth (ring 0.14, rows 0.15, 0.17) and
    the same mean goes from 2.84 to 2.32. Neither is the reference's drag (1.87 over
    3–7, start-up peak 8.9): with ``normal`` the first fluid row in front of the face
    moves at 0.77 U (1.00 U under the original scheme): the step's projection, whose
    least-squares Laplacian is not the product of this divergence and the gradient,
    leaves 62–92 % of the divergence beside the body in place (one step rebuilt with
    scipy, run_scripts/lsmps_composite_body.py)."""
    if mode == "normal":
        reference = velocity[:n_own] + dt * np.asarray(gravity, dtype=np.float64)
        jump = ((reference - side.u_bar) * side.m).sum(axis=1)
        wall = side.u_bar + jump[:, None] * side.m
        return np.where(side.rows[:, None], wall, velocity[:n_own])
    return np.where(side.rows[:, None], side.u_bar, velocity[:n_own])


def neumann_rows(pairs: Pairs, coef: np.ndarray, source: np.ndarray, side: FluidSide,
                 velocity: np.ndarray, dirichlet: np.ndarray, ref, density: float, dt: float):
    """(coef, source, rows): the PPE's per-pair coefficients and per-owned-particle
    source with the rows of ``side.rows`` that are not Dirichlet replaced by the
    Neumann rows of the module docstring. ``pairs``: the PPE pairs (pressure-carrying
    i and j, grouped by i); ``velocity``: the solids' own velocities (owned)."""
    n_own, i = pairs.n_own, pairs.i
    rows = side.rows & ~dirichlet[:n_own]
    fit = lsmps.fit_for(pairs, ref)
    m = side.m
    normal_coef = (m[i, 0] * fit.coef[:, 0] + m[i, 1] * fit.coef[:, 1]) / ref.l0
    coef = np.where(rows[i], normal_coef, coef)
    rhs = density / dt * ((side.u_bar - velocity[:n_own]) * m).sum(axis=1) / ref.l0
    return coef, np.where(rows, rhs, source), rows


def extrapolated_rows(pairs: Pairs, coef: np.ndarray, source: np.ndarray, kind: np.ndarray,
                      dirichlet: np.ndarray, gravity: np.ndarray, density: float, scale: float,
                      dummies: bool = False, normal_velocity: str = "none", side: FluidSide | None = None,
                      velocity: np.ndarray | None = None, dt: float = 0.0, support: float = 0.0,
                      l0: float = 0.0):
    """Wall rows by extrapolation of the fluid's pressure (Adami, Hu & Adams, J. Comput.
    Phys. 231 (2012) 7057, eq. 27, with the wall at rest: a_w = 0):

        P_w = Σ_j ω_j P_j + ρ Σ_j ω_j g·(x_w − x_j),   ω_j = w_wj / Σ_{k fluid} w_wk,

    over the fluid j of wall or body particle w. Written in the PPE's form
    Σ_j a_ij (P_j − P_i) = s_i with a_ij = k ω_j (fluid j; 0 otherwise) and
    s_i = k ρ Σ_j ω_j g·(x_j − x_i), k = ``scale`` (the Dirichlet rows' diagonal, so
    these rows sit on the Laplacian rows' scale). No u* enters the row.

    ``dummies`` (scheme.dummy_pressure): the dummies are rows too, and every solid row
    with no fluid neighbour (outer layers, corners, walls far above the water), which
    no fluid fit reads, gets the mean of its PPE neighbours, P_w = Σ_k w_wk P_k / Σ_k
    w_wk (a_ij = k w_ij / Σ w, s_i = 0: the original MPS row, normalised, a
    diagonally dominant row that keeps the system well posed; the least-squares row
    of such a particle, fitted over three or more wall layers alone, made GMRES
    diverge in the first step, measured).

    ``support`` (f n0 of scheme.wall_velocity_support; 0: off): the normal-velocity
    term's weights are w_wj / max(Σ_k w_wk, support) (module docstring)."""
    n_own = pairs.n_own
    solid = solid_rows(kind[:n_own], dummies)
    g = np.asarray(gravity, dtype=np.float64)
    term = normal_velocity != "none"
    m = side.m if term else np.zeros((n_own, 2))
    u = _f64(velocity) if term else np.zeros((0, 2))
    # One compiled pass (lsmps_kernels.extrapolated_rows): the numpy form of these rows and
    # of normal_velocity_term (kept below as the formula's reference) took 0.75 s a step at
    # 1e5 particles in (m,) and (m, 2) temporaries (measured, dam break, 1 rank).
    return kern.extrapolated_rows(lsmps.row_offsets(pairs), pairs.j, _f64(pairs.dx), _f64(pairs.w),
                                  _f64(coef), _f64(source), kind == FLUID, solid,
                                  np.ascontiguousarray(dirichlet[:n_own], dtype=np.bool_), g[0], g[1],
                                  float(density), float(scale), bool(dummies), term, _f64(m), u, float(dt),
                                  NORMAL_VELOCITY_MODES.get(normal_velocity, 0), float(support),
                                  MODE_DISTANCE.get(normal_velocity, 0.0) * float(l0))


# scheme.wall_normal_velocity's modes as the compiled pass numbers them
NORMAL_VELOCITY_MODES = {"full": 0, "approach": 1, "gap": 2, "near": 3}
# ``gap``: the distance from a wall particle, in l0, that the fluid is held off. Wall
# particles sit on the wall's line and the first fluid row one spacing from it; fluid
# nearer than half a spacing is in the wall's half of that gap.
GAP_CLEARANCE = 0.5
# ``near``: the height above a wall particle, in l0, within which a fluid neighbour's normal
# velocity enters its row: the first fluid row (one spacing up, 1.5 keeps a row displaced by
# half a spacing), not the rows above it
NEAR_REACH = 1.5
# the distance (in l0) each mode reads, as the compiled pass's ``clearance``
MODE_DISTANCE = {"gap": GAP_CLEARANCE, "near": NEAR_REACH}


def _f64(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


def normal_velocity_term(pairs: Pairs, omega: np.ndarray, side: FluidSide, velocity: np.ndarray,
                         gravity: np.ndarray, density: float, dt: float, mode: str) -> np.ndarray:
    """(ρ/Δt) Σ_j ω_j v_j m·(x_j − x_w) per owned row i (the wall w): the source-side form
    of the part of the extrapolation P_w = Σ ω_j [P_j + ρ g·(x_w − x_j) + (ρ/Δt) v_j m·(x_w − x_j)]
    that holds the fluid's normal velocity relative to the wall; v_j = (u*_j − u_w −
    Δt g)·m (module docstring: scheme.wall_normal_velocity), with ``mode`` "approach"
    min(v_j, 0) (only fluid moving into the wall)."""
    i, j = pairs.i, pairs.j
    m = side.m[i]
    v = ((velocity[j] - velocity[i] - dt * gravity) * m).sum(axis=1)
    if mode == "approach":
        v = np.minimum(v, 0.0)
    # dx = x_j − x_w; the row k(Σ ω_j P_j − P_w) = s_w with s_w/k = (ρ/Δt) Σ ω_j v_j m·dx
    # gives P_w = Σ ω_j P_j + (ρ/Δt) Σ ω_j v_j m·(x_w − x_j)
    return density / dt * pairs.sum_i(omega * v * (m * pairs.dx).sum(axis=1))
