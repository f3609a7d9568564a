"""One MPS time step, in the order of the thesis algorithm (§3.1, steps 3–10).

Positions and velocities of fluid particles are advanced; wall, dummy and body
particles keep theirs unless a boundary component moves them.

    3. ownership (migration), halo, neighbour search at r^k (cut-off r_e + skin)
    4. pnd n^k
    5. prediction u* = u^k + Δt(ν∇²u^k + g), r* = r^k + Δt u*
    6. at r*: n*, free surface (Dirichlet rows), PPE blocks with none pinned, PPE
       source, assembly, KSP solve
    7. pressure gradient
    8–9. u^{k+1} = u* − (Δt/ρ)∇P, r^{k+1} = r* + Δt u′ (= r^k + Δt u^{k+1})
    10. boundaries (inflow, outflow, moving walls, domain exit)

:func:`advance` is that list: one call per stage, and between them every halo
refresh, naming the fields it refreshes. The stages below it, in the same order,
hand their intermediate arrays on in a :class:`StepState`; each opens the PETSc
event of its phase (module events). What the step reads of the case was resolved
at set-up (``sim.physics``, ``sim.scheme``, module model), and the drag is booked by
``sim.body_force`` (module forces).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache, partial

import numpy as np

from . import operators as ops
from . import lsmps, lsmps_walls, ppe_blocks, shifting
from .collision import close_pairs, collide
from .decomposition import Halo, migrate
from .errors import SimulationError
from .events import phase
from .neighbours import PairList, Pairs
from .particles import DUMMY, FLUID
from .ppe import assemble
from .sources import SourceState
from .viscous import number_fluid_rows


@dataclass
class StepInfo:
    """What a step leaves for diagnostics and the progress line."""

    ksp_iterations: int = 0
    ksp_reason: int = 0
    fluid_neighbours: np.ndarray | None = None  # per owned particle, at r*
    max_speed: float = 0.0
    max_pnd_ratio: float = 0.0  # max n*/n0 over this rank's owned fluid
    exits: int = 0  # fluid particles that left the domain box this step (this rank)
    outflow: int = 0  # fluid particles deleted by boundary components (this rank)
    pinned_blocks: int = 0  # PPE blocks with no Dirichlet row, one row pinned (all ranks)
    ppe_retried: bool = False  # the pressure solve failed once and was retried (ppe.RETRY_OPTIONS)
    fit_fallbacks: int = 0  # solved least-squares PPE rows whose fit fell back (this rank; sim.count_ppe_rows)
    mps_rows: int = 0  # solved least-squares PPE rows given the MPS row by the sum / gain bounds (this rank)
    impulses: dict | None = None  # per owned particle, by stage (sim.record_impulses: _record_impulse)


@dataclass
class StepState:
    """The intermediate arrays of one step, handed from stage to stage.

    A stage that makes the last use of a large one takes it (:meth:`take`): the
    array then dies with that stage's locals, which keeps the step's peak memory
    where it was when the step was one function with ``del`` lines (the r^k
    candidates are gone before the KSP, the Laplacian coefficients too)."""

    skin: float  # extra neighbour cut-off (skin_width)
    n_own: int = 0
    kind: np.ndarray | None = None  # of every local particle (owned and ghost)
    fluid: np.ndarray | None = None  # owned fluid particles
    carries_p: np.ndarray | None = None  # local particles in the PPE (has_pressure)
    candidates: PairList | None = None  # pairs within r_e + skin at r^k
    n_k: np.ndarray | None = None  # n^k (owned)
    n_prev: np.ndarray | None = None  # n^{k-1}, for sources that need it
    dndt_k: np.ndarray | None = None  # (Dn/Dt)^k, for sources that need it
    n_visc: int = 0  # global number of viscous unknowns (implicit viscosity)
    n_star: np.ndarray | None = None  # n* (owned)
    dndt_star: np.ndarray | None = None  # (Dn/Dt)*, for sources that need it
    close: object = None  # collision candidates at r* (collision model on)
    lap: np.ndarray | None = None  # PPE Laplacian coefficients per pair at r*
    n_surface: np.ndarray | None = None  # pnd at scheme.free_surface.radius (r*), when one is set
    centroid: np.ndarray | None = None  # |neighbours' w-weighted centroid − r*_i| / l0 (free_surface.centroid)
    cone_occupied: np.ndarray | None = None  # a neighbour in the 90° cone away from that centroid (free_surface.cone)
    wall_side: object = None  # lsmps_walls.FluidSide of the wall rows (scheme.wall_condition: neumann)
    grad_c: np.ndarray | None = None  # ∇C at r*, all pairs (shifting on)
    pins: ppe_blocks.Pins | None = None  # the PPE's blocks with no Dirichlet row, pinned
    impulses: dict | None = None  # x^k, each stage's Δu_x, x and u_x before the boundaries (when asked)

    def take(self, name: str):
        """The field ``name``, which the state then forgets (its last use)."""
        value = getattr(self, name)
        setattr(self, name, None)
        return value


def has_pressure(kind: np.ndarray, dummies: bool = False) -> np.ndarray:
    """Particles that take part in the PPE and the gradient (all but dummies; all with
    ``dummies``, scheme.dummy_pressure: module lsmps_walls)."""
    return np.ones(len(kind), bool) if dummies else kind != DUMMY


def skin_width(sim) -> float:
    """Extra cut-off so the r^k pair list is complete at r*: every particle may move
    up to skin/2 between the two. Δt·(v_max + |g|Δt) bounds that move; the factor 3
    leaves room for the viscous term, and 0.1 l0 keeps the skin from vanishing."""
    g = np.hypot(*sim.physics.gravity)
    return max(0.1 * sim.ref.l0, 3.0 * sim.dt * (sim.max_speed + g * sim.dt))


def advance(sim) -> StepInfo:
    """Advance ``sim`` by one step of size ``sim.dt`` (thesis §3.1, steps 3–10)."""
    ps, info = sim.particles, StepInfo()
    st = StepState(skin=skin_width(sim), impulses={} if sim.record_impulses else None)

    # ---- 3. ownership, halo and neighbour search at r^k --------------------------------
    halo = _ownership_and_halo(sim, st)
    pairs_k = _neighbours_at_rk(sim, st)
    # ---- 4. particle number density n^k -----------------------------------------------
    _pnd_at_rk(sim, st, pairs_k)
    # ---- 5. prediction: u* = u^k + Δt(ν∇²u^k + g), r* = r^k + Δt u* --------------------
    if sim.scheme.implicit_viscosity:
        _number_viscous_rows(sim, st)
        halo.refresh(ps, ["visc_row"])  # global viscous rows of fluid ghosts
    _predict(sim, st, pairs_k)  # uses up pairs_k
    halo.refresh(ps, ["position", "velocity", "ppe_row"])  # r*, u* and PPE rows of ghosts
    # ---- 6. PPE at r*: free surface, source, matrix, solve -----------------------------
    pairs_s = _neighbours_at_rstar(sim, st)
    ppe_pairs = _pnd_at_rstar(sim, st, pairs_s, info)  # uses up pairs_s
    _free_surface(sim, st, ppe_pairs, info)
    # the columns of Dirichlet neighbours are eliminated (free_surface: the surface band's gradient)
    halo.refresh(ps, ["dirichlet", "free_surface"] if sim.scheme.surface_gradient == "first_order" else ["dirichlet"])
    _pin_isolated_blocks(sim, st, ppe_pairs, halo, info)
    if sim.scheme.fluid_side_walls:
        _wall_side(sim, st, ppe_pairs)
        halo.refresh(ps, [DIV_VELOCITY])  # ū* of ghost wall rows, for the source's ∇·u*
    if st.pins.n_pinned:
        halo.refresh(ps, ["dirichlet"])  # the pinned rows' columns are eliminated too
    _pressure(sim, st, ppe_pairs, info)
    halo.refresh(ps, ["pressure"])  # neighbours' P^{k+1} for the gradient
    # ---- 7. pressure gradient ---------------------------------------------------------
    _pressure_minimum(sim, st, ppe_pairs)
    if sim.scheme.ghost_pressure_minimum:
        halo.refresh(ps, ["pressure_min"])  # CMPS reads φ̂_j
    grad = _gradient(sim, st, ppe_pairs)
    # ---- 8–9. velocity correction and position update ----------------------------------
    _correct(sim, st, grad)
    if sim.scheme.collision_distance is not None:
        halo.refresh(ps, ["velocity"])  # u^{k+1} of ghosts for the collision test
        _collide(sim, st)
    if sim.scheme.shifting is not None:
        halo.refresh(ps, ["velocity"])  # u^{k+1} of ghosts for the fitted ∇u
        _shift(sim, st, ppe_pairs)
    info.max_speed = _max_speed(sim)
    _record_end_of_step(sim, st, info)  # diagnostics.momentum_balance.budget only
    # ---- 10. boundaries ---------------------------------------------------------------
    _boundaries(sim, info)
    return info


# ======================================================================================
# 3. Ownership, halo, neighbours at r^k
# ======================================================================================
def _ownership_and_halo(sim, st: StepState) -> Halo:
    """Re-cut the slabs if the load drifted past ``decomposition.rebalance``, migrate
    particles to their owners, and copy in the ghosts within r_e + skin."""
    ps = sim.particles
    with phase("mps:halo"):
        if sim.slabs.imbalance(ps.n_own) > sim.rebalance:
            sim.slabs.balance(ps.owned("position"))  # cuts follow the particles again
        migrate(sim.slabs, ps)
        halo = Halo(sim.slabs, ps, width=sim.ref.re + st.skin)
    st.n_own, st.kind = ps.n_own, ps["kind"]
    st.fluid = st.kind[: st.n_own] == FLUID
    st.carries_p = has_pressure(st.kind, sim.scheme.dummy_pressure)
    return halo


def _neighbours_at_rk(sim, st: StepState) -> Pairs:
    """Candidate pairs within r_e + skin (kept for r*), and the pairs within r_e at r^k."""
    ps = sim.particles
    with phase("mps:neighbours"):
        st.candidates = PairList(ps["position"], st.n_own, sim.ref.re + st.skin)
        return st.candidates.at(ps["position"], sim.ref.re)


# ======================================================================================
# 4. Particle number density n^k
# ======================================================================================
def _pnd_at_rk(sim, st: StepState, pairs_k: Pairs) -> None:
    """n^k (eq. 2.19), and for the sources that ask, n^{k-1} and (Dn/Dt)^k."""
    ps, src = sim.particles, sim.source
    with phase("mps:pnd"):
        st.n_k = ops.pnd(pairs_k)
        if src.needs_n_history:
            # No n^{k-1} yet (first step, inflow particle): the pnd field is 0, use n^k.
            n_prev = ps.owned("pnd")
            st.n_prev = np.where(n_prev > 0.0, n_prev, st.n_k)
        # (Dn/Dt)^k at r^k with u^k (ghosts hold u^k since the halo above), over all
        # pairs: n counts dummies too, and Dn/Dt must be the rate of that same n
        # (docs/operators.md). Only for sources that ask (ECS, proposed).
        if src.needs_dndt_k:
            st.dndt_k = ops.pnd_rate(pairs_k, ps["velocity"], sim.ref.re)


# ======================================================================================
# 5. Prediction: viscosity and gravity
# ======================================================================================
def _number_viscous_rows(sim, st: StepState) -> None:
    """Global rows of the implicit viscous system, one per owned fluid particle."""
    with phase("mps:explicit"):
        sim.particles["visc_row"], st.n_visc = number_fluid_rows(sim.comm, st.fluid)


def _predict(sim, st: StepState, pairs_k: Pairs) -> None:
    """u* of the fluid (solids keep their velocity), the body's viscous force, and
    r* = r^k + Δt u* for the fluid and for prescribed motion (inflow buffer); then
    the PPE rows of r*'s pressure-carrying particles."""
    ps = sim.particles
    with phase("mps:explicit"):
        # Viscous partners: those that carry a pressure (not dummies). n^k and (Dn/Dt)^k
        # were the last uses of the full r^k list, so it is narrowed in place.
        visc_pairs = pairs_k.narrow(np.ones(st.n_own, bool), st.carries_p)
        u = ps["velocity"]  # u^k until u* is written below
        u_star = _predicted_velocity(sim, st, visc_pairs, u)
        # The body's share of ν∇²u_i, at u^k (explicit) or u*_i (implicit).
        u_i = u_star if sim.scheme.implicit_viscosity else u
        sim.body_force.record_viscous(ps, visc_pairs, partial(sim.scheme.viscosity, ref=sim.ref), u, u_i,
                                      sim.physics.viscosity, sim.physics.density)
        n_own, dt = st.n_own, sim.dt
        _record_impulse(st, "position_k", ps["position"][:n_own, 0])
        _record_impulse(st, "position_k_y", ps["position"][:n_own, 1])  # the budget's slabs
        _record_impulse(st, "viscous", u_star[:, 0] - u[:n_own, 0])  # ν∇²u + g
        ps["velocity"][:n_own] = u_star
        ps["position"][:n_own] += np.where(st.fluid[:, None], dt * u_star, 0.0)
        moving = sim.prescribed_motion()  # inflow buffer: moves with its own velocity
        if moving is not None:
            ps["position"][:n_own][moving] += dt * u_star[moving]
        sim.number_rows(ps, st.carries_p)


def _predicted_velocity(sim, st: StepState, visc_pairs: Pairs, u: np.ndarray) -> np.ndarray:
    """u* = u^k + Δt(ν∇²u^k + g) at the fluid, u^k elsewhere; with implicit viscosity
    (I − Δt ν L) u* = u^k + Δt g over the fluid (module viscous), the solids'
    velocities being the no-slip data."""
    ref, dt, n_own = sim.ref, sim.dt, st.n_own
    nu, gravity = sim.physics.viscosity, sim.physics.gravity
    if nu > 0:
        coef = sim.scheme.viscosity(visc_pairs, ref)
    if sim.scheme.implicit_viscosity:
        return sim.visc_solver.solve(visc_pairs, coef, u, sim.particles["visc_row"], st.n_visc, nu, dt,
                                     u[:n_own] + dt * gravity)
    accel = np.tile(gravity, (n_own, 1))
    if nu > 0:
        accel += nu * ops.apply_laplacian(visc_pairs, coef, u)
    u_star = u[:n_own].copy()
    u_star += np.where(st.fluid[:, None], dt * accel, 0.0)  # solids keep their velocity
    return u_star


# ======================================================================================
# 6. PPE at r*: neighbours, n*, free surface, source, matrix, solve
# ======================================================================================
def _neighbours_at_rstar(sim, st: StepState) -> Pairs:
    """The pairs within r_e at r*, from the r^k candidates (used up here: they are
    rebuilt next step). Complete only if no particle moved more than skin/2: a
    larger move stops the run (SimulationError)."""
    ps = sim.particles
    with phase("mps:neighbours"):
        candidates = st.take("candidates")
        _check_skin(sim, candidates, st.skin)
        return candidates.at(ps["position"], sim.ref.re)


def _check_skin(sim, candidates: PairList, skin: float) -> None:
    """Raise if some particle moved more than skin/2 since the candidates were built."""
    ps, comm = sim.particles, sim.comm
    moved = comm.max(candidates.max_displacement(ps["position"]))
    if 2.0 * moved > skin:
        d = np.sqrt(((ps.owned("position") - candidates.reference[: ps.n_own]) ** 2).sum(axis=1))
        far = [i for part in comm.allgather(ps.owned("id")[2.0 * d > skin][:5].tolist()) for i in part][:5]
        raise SimulationError(
            f"step {sim.step_index + 1}, t = {sim.time + sim.dt:.6g} s: a particle moved "
            f"{moved:.3g} m in one step, more than half the neighbour skin {skin:.3g} m "
            f"(velocity blow-up or Δt too large; particle ids {far})",
            quantity="particle displacement beyond the skin")


def _pnd_at_rstar(sim, st: StepState, pairs_s: Pairs, info: StepInfo) -> Pairs:
    """n*, the fluid-neighbour count, (Dn/Dt)* (sources that ask) and the collision
    candidates, over all r* pairs; then the r* list narrowed in place to the pairs
    among pressure-carrying particles, all the rest of the step needs (one list in
    memory, not two)."""
    ps, ref, kind = sim.particles, sim.ref, st.kind
    with phase("mps:pnd"):
        st.n_star = ops.pnd(pairs_s)
        info.fluid_neighbours = pairs_s.count_i(kind == FLUID).astype(np.float64)
        # (Dn/Dt)* over all pairs, dummies included, as n* (the rate of the same n).
        if sim.source.needs_dndt:
            st.dndt_star = ops.pnd_rate(pairs_s, ps["velocity"], ref.re)
        if sim.scheme.collision_distance is not None:
            st.close = close_pairs(pairs_s, kind, ref.l0, sim.scheme.collision_distance,
                                   sim.scheme.collision_solid_distance)
        info.max_pnd_ratio = float(st.n_star[st.fluid].max() / ref.n0) if st.fluid.any() else 0.0
        if sim.scheme.shifting is not None:  # ∇C over every pair (dummies too), as n*
            st.grad_c = shifting.concentration_gradient(pairs_s, ref.n0, ps.n)
        sch = sim.scheme
        if sch.surface_ratio is not None and sch.surface_centroid is None:  # the surface test's own pnd
            st.n_surface = ops.pnd_at(pairs_s, sch.surface_ratio * ref.l0)  # all pairs, as n*; no weights kept
        elif sch.surface_ratio is not None or sch.surface_centroid is not None:  # the surface tests' weights
            w_s = ops.weight(pairs_s.r, sch.surface_ratio * ref.l0) if sch.surface_ratio is not None else pairs_s.w
            if sch.surface_ratio is not None:  # the surface test's own pnd, all pairs as n*
                st.n_surface = pairs_s.sum_i(w_s)
            if sch.surface_centroid is not None:
                offset = weighted_offset(pairs_s, w_s)  # Σ_j w_ij r_ij⃗, read by both tests
                st.centroid = neighbour_centroid(pairs_s, w_s, ref.l0, offset)
                if sch.surface_cone:
                    st.cone_occupied = cone_occupied(pairs_s, w_s, offset)
        return pairs_s.narrow(st.carries_p, st.carries_p)


def _free_surface(sim, st: StepState, ppe_pairs: Pairs, info: StepInfo) -> None:
    """The Dirichlet rows of the PPE (P = 0): free-surface particles, and particles
    whose Laplacian row sum vanishes (no PPE neighbour); ``free_surface`` and
    ``dirichlet`` of the owned particles. Keeps the Laplacian coefficients for the
    assembly."""
    ps, ref, sch, n_own = sim.particles, sim.ref, sim.scheme, st.n_own
    with phase("mps:pnd"):
        st.lap = sch.laplacian(ppe_pairs, ref)
        replaced = None
        if sch.row_sum_min > 0 or sch.row_gain_max > 0:  # too small a diagonal, too large a gain: the MPS row
            st.lap, replaced = lsmps.positive_rows(ppe_pairs, st.lap, ref, sch.row_sum_min, sch.row_gain_max,
                                                   return_replaced=True)
        count = ppe_pairs.count_i()  # pressure-carrying neighbours
        if sch.symmetric_laplacian:
            isolated = ppe_pairs.sum_i(st.lap) <= 0.0
        else:  # least-squares rows may sum to ≤ 0 at one-sided (wall) fits: count partners
            isolated = count == 0
        # Surface: n* < β n0 (eq. 2.25), or (fluid only) fewer pressure-carrying
        # neighbours than min_neighbours·N0. The second test catches small groups (splashes, particles
        # pushed into the dummy layers) whose pnd passes β n0 because they sit close to
        # each other or to dummies: such a group is a block of the PPE with zero row
        # sums and no Dirichlet row, which makes the matrix singular. Walls are left out:
        # a wall corner has few pressure-carrying neighbours but a full pnd.
        n_test, n0_test = st.n_star, ref.n0
        if sch.surface_ratio is not None:  # n < β n0 at the radius free_surface.radius (lsmps preset: 2.1 l0)
            n_test, n0_test = st.take("n_surface"), _lattice_n0(sim, sch.surface_ratio)
        free_surface = (n_test < sch.beta * n0_test) | (st.fluid & (count < sch.min_neighbours * ref.count0))
        if sch.surface_centroid is not None:  # a one-sided neighbourhood whose pnd a compression made full
            one_sided = st.take("centroid") > sch.surface_centroid
            if sch.surface_cone:  # ... unless compressed (n ≥ n0) with neighbours beyond it too
                one_sided &= ~(st.take("cone_occupied") & (n_test >= n0_test))
            free_surface |= st.fluid & one_sided
        if sch.fluid_side_walls:  # walls take the fluid's rows (lsmps_walls), above the water too: no P = 0 kink
            free_surface &= st.fluid
        ps["free_surface"][:n_own] = free_surface & st.carries_p[:n_own]
        ps["dirichlet"] = (free_surface | isolated) & st.carries_p[:n_own]
        if sim.count_ppe_rows:  # diagnostics.ppe_rows: the solved fluid rows that are not the 5-term fit's
            solved = st.fluid & ~ps["dirichlet"]  # (wall rows: lsmps_walls may replace them in the assembly)
            info.fit_fallbacks = int(np.count_nonzero(solved & (lsmps.fit_for(ppe_pairs, ref).status != lsmps.FULL)))
            info.mps_rows = int(np.count_nonzero(solved & replaced)) if replaced is not None else 0


DIV_VELOCITY = "divergence_velocity"  # per-step field: u* of the fluid, ū* at wall rows


def _wall_side(sim, st: StepState, ppe_pairs: Pairs) -> None:
    """Neumann walls (module lsmps_walls): each wall row's normal into the fluid and
    the fluid's ū* beside it, and the velocities the source's ∇·u* reads (ū* at
    the wall rows; the caller refreshes the ghosts' ``divergence_velocity``)."""
    ps = sim.particles
    with phase("mps:pnd"):
        st.wall_side = lsmps_walls.fluid_side(ppe_pairs, st.kind, ps["velocity"], sim.scheme.dummy_pressure)
        ps[DIV_VELOCITY] = lsmps_walls.divergence_velocity(st.wall_side, ps["velocity"], st.n_own,
                                                           sim.scheme.wall_divergence, sim.physics.gravity, sim.dt)


def weighted_offset(pairs: Pairs, w: np.ndarray) -> np.ndarray:
    """Σ_j w_ij r_ij⃗ for every owned i (``w`` one weight per pair)."""
    return pairs.sum_i(w[:, None] * pairs.dx)


def neighbour_centroid(pairs: Pairs, w: np.ndarray, l0: float, offset: np.ndarray | None = None) -> np.ndarray:
    """|Σ_j w_ij (r_j − r_i)| / (l0 Σ_j w_ij) over all ``pairs`` (every kind, as n*),
    ``w`` one weight per pair (the surface test's radius): how far the weighted
    centroid of i's neighbours lies from i, in l0 (0 where i has none).

    The neighbourhood particles' centroid deviation (NPCD) test of Tsukamoto, Cheng &
    Motezuki (Int. J. Numer. Meth. Fluids, 2016): a particle is on the free surface where its
    neighbours sit on one side of it, however close they are. The pnd test (eq. 2.25)
    misses a compressed surface particle, whose few neighbours sit closer than l0 and
    fill its pnd; the centroid test does not. On the square lattice at radius 2.1 l0 the
    top row of a flat surface gives 0.491, the row below 0.015, an interior particle and
    one beside a wall with its dummies 0."""
    sw = pairs.sum_i(w)
    c = weighted_offset(pairs, w) if offset is None else offset
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(sw > 0, np.hypot(c[:, 0], c[:, 1]) / (l0 * np.where(sw > 0, sw, 1.0)), 0.0)


def cone_occupied(pairs: Pairs, w: np.ndarray, offset: np.ndarray | None = None) -> np.ndarray:
    """Whether any neighbour j (w_ij > 0, every kind) lies in the 90° cone from r_i
    along n_i = −Σ_j w_ij r_ij⃗ / |Σ_j w_ij r_ij⃗|, the direction away from the neighbours'
    centroid: r_ij⃗·n_i > |r_ij⃗| cos 45°. False where i has no neighbour or no offset.

    The centroid test (:func:`neighbour_centroid`) reads a density gradient as a
    surface: a cluster compressed against a wall corner has its centroid 0.2–0.4 l0 off
    towards the denser side though fluid and wall surround it (the dam break at 3 mm
    under the least-squares preset, at the far wall's impact: n/n0 = 1.5–2.5, P = 0,
    then a pnd collapse; docs/results/dam_break_band.md). A free surface has empty space
    on its far side, which this tests directly: a simplified form of the scan region of
    Marrone et al., "Fast free-surface detection and level-set function definition in
    SPH solvers", J. Comput. Phys. 229 (2010), a cone in place of their umbrella. On a
    flat lattice surface the top row's cone (upwards) is empty, since its neighbours lie
    at or below its level. The step (:func:`_free_surface`) lifts the centroid's mark
    only where the cone is occupied and the pnd is at least n0: in a sparse splash a
    particle with a neighbour or two beyond it is still better at P = 0 (at 6 mm, with
    the cone alone, such a particle at n/n0 ≈ 0.75 took a one-sided row, 119 kPa, and
    the run stopped on a velocity blow-up at the impact)."""
    c = weighted_offset(pairs, w) if offset is None else offset  # ``offset``: the step's, not summed again
    norm = np.hypot(c[:, 0], c[:, 1])
    n = -c / np.where(norm > 0, norm, 1.0)[:, None]
    along = np.einsum("ij,ij->i", pairs.dx, n[pairs.i])
    inside = (w > 0) & (along > pairs.r * np.sqrt(0.5))
    return pairs.sum_i(inside.astype(np.float64)) > 0


def _lattice_n0(sim, ratio: float) -> float:
    """n0 of the case's lattice at r = ratio·l0 (the free-surface test's own radius)."""
    p = sim.case["particles"]
    return _lattice_n0_cached(p["spacing"], ratio, p["lattice"])


@lru_cache(maxsize=8)
def _lattice_n0_cached(l0: float, ratio: float, lattice: str) -> float:
    return ops.Reference.from_lattice(l0, ratio, lattice).n0


def _pin_isolated_blocks(sim, st: StepState, ppe_pairs: Pairs, halo: Halo, info: StepInfo) -> None:
    """PPE blocks with no Dirichlet row (a singular matrix) get one pinned row each
    (module ppe_blocks; its block labels cross ranks through ``halo``)."""
    with phase("mps:pnd"):
        st.pins = ppe_blocks.pin_rows(sim.particles, ppe_pairs, st.carries_p, sim.comm, halo)
        info.pinned_blocks = st.pins.n_pinned


def _pressure(sim, st: StepState, ppe_pairs: Pairs, info: StepInfo) -> None:
    """Assemble and solve the PPE at r*; P^{k+1} (clamped at 0 in original MPS) and
    n^k into the owned particles' fields."""
    ps, n_own = sim.particles, st.n_own
    with phase("mps:assembly"):
        system = _assemble(sim, st, ppe_pairs)
    # Memory: while the KSP and the AMG hierarchy live, the pairs keep only i and j
    # (the r* positions do not change before the gradient recomputes the rest).
    ppe_pairs.drop_geometry()
    with phase("mps:solve"):
        rows = np.nonzero(st.carries_p[:n_own])[0]
        p = np.zeros(n_own)
        p[rows] = sim.ppe.solve(system, ps["pressure"][rows])
        info.ksp_iterations, info.ksp_reason = sim.ppe.last_iterations, sim.ppe.last_reason
        info.ppe_retried = sim.ppe.last_retried
        p = st.pins.level(sim.comm, p, ps["pressure"][:n_own])  # pinned blocks keep their mean
    if sim.scheme.clamp_negative_pressure:
        p = np.maximum(p, 0.0)  # original MPS: negative pressures are set to zero
    ps["pressure"][:n_own] = p
    ps["pnd"][:n_own] = st.n_k


def _assemble(sim, st: StepState, ppe_pairs: Pairs):
    """The PPE's rows (module ppe): Laplacian coefficients (used up here), the
    source, and the Dirichlet rows of ``dirichlet``."""
    ps, ref = sim.particles, sim.ref
    lap, source = st.take("lap"), _source(sim, st, ppe_pairs)
    if sim.scheme.wall_condition == "extrapolated":  # P_w from the fluid's P (Adami et al. 2012)
        lap, source, _ = lsmps_walls.extrapolated_rows(ppe_pairs, lap, source, st.kind, ps["dirichlet"],
                                                       sim.physics.gravity, sim.physics.density,
                                                       2.0 * ops.DIM / ref.lam, sim.scheme.dummy_pressure,
                                                       sim.scheme.wall_normal_velocity, st.wall_side,
                                                       ps["velocity"], sim.dt,
                                                       sim.scheme.wall_velocity_support * ref.n0, ref.l0)
    elif sim.scheme.wall_condition == "neumann":  # wall rows: ∂P/∂m through the least-squares fit
        lap, source, _ = lsmps_walls.neumann_rows(ppe_pairs, lap, source, st.take("wall_side"), ps["velocity"],
                                                  ps["dirichlet"], ref, sim.physics.density, sim.dt)
    return assemble(ppe_pairs, lap, source, st.carries_p, ps["dirichlet"],
                    ps["ppe_row"], sim.n_rows_global, diagonal=2.0 * ops.DIM / ref.lam,
                    symmetric=sim.scheme.symmetric_ppe)


def _source(sim, st: StepState, ppe_pairs: Pairs) -> np.ndarray:
    """The PPE right-hand side of the case's source (module sources); the source's
    inputs die here, before the matrix is built."""
    ps, ref, src = sim.particles, sim.ref, sim.source
    u_div = ps[DIV_VELOCITY] if sim.scheme.fluid_side_walls else ps["velocity"]  # ū* at walls (lsmps_walls)
    div = sim.scheme.divergence(ppe_pairs, u_div, ref) if src.needs_div else None
    hist = src.needs_n_history
    state = SourceState(n_star=st.n_star, dndt_star=st.take("dndt_star"), n0=ref.n0, dt=sim.dt,
                        density=sim.physics.density, n_k=st.n_k if hist else None,
                        n_prev=st.take("n_prev") if hist else None, dndt_k=st.take("dndt_k"),
                        div_star=div, ns0=ref.ns0)
    return src.rhs(state)


# ======================================================================================
# 7. Pressure gradient
# ======================================================================================
def _pressure_minimum(sim, st: StepState, ppe_pairs: Pairs) -> None:
    """``pressure_min``: φ̂_i = min of P over i and its pressure-carrying neighbours,
    for every owned PPE particle (ghosts hold their P until refreshed). Wall and body
    particles too, because CMPS as printed reads φ̂_j at j (a wall's φ̂ left at its own
    P would drop its share of the pair term). The consistent CMPS reads one φ̌ instead,
    the minimum of P over every PPE particle of every rank, in every entry. A gradient
    that reads no φ̂ (``reads_minimum = False``: the least-squares one) is given P itself."""
    ps = sim.particles
    with phase("mps:correction"):
        p_all = ps["pressure"]
        if not getattr(sim.scheme.gradient, "reads_minimum", True):  # the least-squares fit reads P alone
            ps["pressure_min"] = p_all  # not read: the same array, not a pass over the pairs
            return
        p_min = p_all.copy()
        p_min[: st.n_own] = ppe_pairs.min_i(p_all[ppe_pairs.j], p_all)
        if sim.scheme.global_pressure_minimum:
            own = p_all[: st.n_own][st.carries_p[: st.n_own]]
            p_min[:] = sim.comm.min(own.min() if len(own) else np.inf)
        ps["pressure_min"] = p_min


def _gradient(sim, st: StepState, ppe_pairs: Pairs) -> np.ndarray:
    """∇P^{k+1} at r* of the owned particles, zero where the gradient condition holds;
    and the body's pressure force from the same operator (the scheme's gradient).

    ``scheme.surface_gradient: first_order`` (the lsmps preset): at fluid particles on or
    next to the free surface (:func:`_surface_band`) the gradient is that of the
    least-squares fit's linear part (lsmps.first_order_rows; exact for a linear P, the
    hydrostatic one). Why (measured, still tank, l0 = 10 mm): the 5-term fit of the row
    below the surface is one-sided (one P = 0 row above it, three rows below), and the
    projection with it has an eigenvalue 1.0156 per step for that row's vertical velocity
    alternating particle by particle (the step's map assembled and solved with scipy);
    seeded, that pattern doubles every 0.047 s and, from round-off, stops the run at
    1.81 s; with the linear fit's gradient there it decays (1e-6 → 9e-8 m/s in 0.15 s)
    and the map's largest eigenvalue is 1.00000 (docs/lsmps.md).

    ``scheme.surface_gradient_rcond`` r > 0: no gradient at a band particle whose
    first-order moment matrix has rcond₁ < r (LeastSquares.first_order_rcond). Why: a lone
    splash particle with two nearly collinear neighbours (a fluid particle 1.6 l0 away and a
    wall 3.05 l0 away) had rcond₁ 1.4e-4 and, from the wall's 5.3e5 Pa, a velocity change of
    17.7 m/s in one step (dam break, 1.5 mm; docs/results/dam_break_band.md)."""
    ps, ref, sch = sim.particles, sim.ref, sim.scheme
    with phase("mps:correction"):
        ppe_pairs.restore_geometry(ps["position"], ref.re)
        # The gradient is wanted on fluid rows only, over pressure-carrying partners:
        # those rows of ppe_pairs (the wall rows it also computes are not used).
        p_all, p_min = ps["pressure"], ps["pressure_min"]
        grad = sch.gradient(ppe_pairs, p_all, p_min, ref)
        if sch.surface_gradient == "first_order":  # the linear fit's gradient in the surface band
            band = _surface_band(ps, ppe_pairs, st)
            if band.any():
                fit = lsmps.fit_for(ppe_pairs, ref)
                rows = band
                if sch.surface_gradient_rcond > 0:  # an ill-conditioned linear fit gets no gradient, as NO_FIT
                    rows = band & (fit.first_order_rcond() >= sch.surface_gradient_rcond)
                first = fit.first_order_gradient(p_all, rows)  # first_order_rows' gradient, 0 off ``rows``
                grad = np.where(band[:, None], first, grad)
        no_gradient = None
        if sch.gradient_condition is not None:
            # Gradient condition (thesis eq. 3.7): no pressure gradient where
            # n_i ≤ β n0 (β = 0.95 in the thesis), i.e. at and near the free surface.
            no_gradient = st.n_star <= sch.gradient_condition * ref.n0
            grad[no_gradient] = 0.0
        body_gradient = partial(sch.gradient, ppe_pairs, p_all, p_min, ref)  # (select=...) by the body
        sim.body_force.record_pressure(ps, ppe_pairs, body_gradient, no_gradient)
    return grad


def _surface_band(ps, pairs: Pairs, st: StepState) -> np.ndarray:
    """Owned fluid particles that are free surface or have a free-surface neighbour
    among ``pairs`` (the ghosts' ``free_surface`` refreshed with ``dirichlet``)."""
    surface = ps["free_surface"].astype(bool)
    near = pairs.count_i(surface) > 0
    return st.fluid & (surface[: st.n_own] | near)


# ======================================================================================
# 8–9. Velocity correction and position update
# ======================================================================================
def _correct(sim, st: StepState, grad: np.ndarray) -> None:
    """u^{k+1} = u* − (Δt/ρ)∇P and r^{k+1} = r* + Δt u′ at the fluid."""
    ps, n_own, dt = sim.particles, st.n_own, sim.dt
    with phase("mps:correction"):
        du = -dt / sim.physics.density * grad
        du[~st.fluid] = 0.0  # only fluid particles are corrected
        _record_impulse(st, "pressure", du[:, 0])
        ps["velocity"][:n_own] += du
        ps["position"][:n_own] += dt * du


def _collide(sim, st: StepState) -> None:
    """The collision model's velocity impulses (module collision), moving the
    particles by Δt times them as well."""
    ps, n_own, dt = sim.particles, st.n_own, sim.dt
    with phase("mps:correction"):
        du = collide(st.take("close"), ps["velocity"], st.kind, sim.scheme.restitution)
        _record_impulse(st, "collision", du[:, 0])
        ps["velocity"][:n_own] += du
        ps["position"][:n_own] += dt * du


def _shift(sim, st: StepState, ppe_pairs: Pairs) -> None:
    """Particle shifting (module shifting): δr = −D∇C at the fluid, the surface
    normal part removed, u corrected by (δr·∇)u with the least-squares fit: over
    3.1 l0, or over the pair list's r_e where that is shorter (the original scheme's
    2.1 l0 still holds about 12 lattice neighbours for the fit's 5 terms)."""
    ps = sim.particles
    with phase("mps:correction"):
        fit = lsmps.fit_for(ppe_pairs, sim.ref, radius=min(lsmps.RADIUS_RATIO * sim.ref.l0, sim.ref.re))
        surface = ps["free_surface"][: st.n_own]
        before = ps["velocity"][: st.n_own, 0].copy() if st.impulses is not None else None
        shifting.shift(ps, fit, st.take("grad_c"), st.fluid, surface, sim.dt, sim.ref.l0, sim.scheme.shifting)
        if before is not None:
            _record_impulse(st, "shifting", ps["velocity"][: st.n_own, 0] - before)  # (δr·∇)u


def _record_impulse(st: StepState, name: str, values: np.ndarray) -> None:
    """Keep a copy of one stage's per-particle x values when a diagnostic asked for
    them (``diagnostics.momentum_balance.budget``: the control volume's momentum by
    stage, module momentum_balance); otherwise nothing is kept."""
    if st.impulses is not None:
        st.impulses[name] = np.array(values, dtype=float)


def _record_end_of_step(sim, st: StepState, info: StepInfo) -> None:
    """x^{k+1}, u_x^{k+1} and the fluid mask of the owned particles, before the boundary
    components change the particle set, beside the stages' impulses (when asked)."""
    if st.impulses is not None:
        ps = sim.particles
        _record_impulse(st, "position", ps["position"][: st.n_own, 0])
        _record_impulse(st, "velocity", ps["velocity"][: st.n_own, 0])
        st.impulses["fluid"] = st.fluid.copy()
        info.impulses = st.impulses


def _max_speed(sim) -> float:
    """max |u^{k+1}| over all ranks (the next step's skin and Δt)."""
    with phase("mps:correction"):
        speed = sim.speeds()
        return float(sim.comm.max(speed.max() if len(speed) else 0.0))


# ======================================================================================
# 10. Boundaries
# ======================================================================================
def _boundaries(sim, info: StepInfo) -> None:
    """Boundary components (inflow, outflow, moving walls), then removal of particles
    that left the domain box; the per-particle diagnostics follow the particles."""
    ps = sim.particles
    with phase("mps:boundaries"):
        ids_before = ps.owned("id").copy()
        for component in sim.boundaries:
            info.outflow += component.apply(sim)
        inside = sim.inside_domain()
        if not inside.all():  # particles leaving the domain are removed
            info.exits = int((ps.owned("kind")[~inside] == FLUID).sum())
            ps.drop_ghosts()
            ps.keep(inside)
        if ps.n_own != len(ids_before) or not np.array_equal(ps.owned("id"), ids_before):
            info.fluid_neighbours = _follow(ids_before, info.fluid_neighbours, ps.owned("id"))


def _follow(ids_before: np.ndarray, values: np.ndarray, ids_after: np.ndarray) -> np.ndarray:
    """Per-particle ``values`` carried over to a changed set of particles (by id; new
    particles get 0)."""
    order = np.argsort(ids_before)
    pos = np.clip(np.searchsorted(ids_before, ids_after, sorter=order), 0, max(len(ids_before) - 1, 0))
    out = np.zeros(len(ids_after))
    if len(ids_before):
        hit = ids_before[order[pos]] == ids_after
        out[hit] = values[order[pos[hit]]]
    return out

