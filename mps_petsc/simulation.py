"""The simulation: set-up from a case (thesis §3.1 steps 1–2) and the time loop.

Output, diagnostics and the progress line are handlers called after each step; the
step itself (:func:`mps_petsc.timestep.advance`) knows nothing of them.
"""

from __future__ import annotations

import time as _time

import numpy as np

from . import geometry, initial, operators, threads
from .boundaries import make_boundaries
from .decomposition import Slabs, migrate
from .ppe import PressureSolver
from .particles import FLUID, ParticleSet
from .sources import make_source
from .forces import BodyForce
from .model import Physics, Scheme
from .stability import Checks
from .timestep import StepInfo, advance


class Simulation:
    """Particles, scheme and solver of one run on one rank."""

    def __init__(self, case: dict, comm, petsc_comm, restart=None):
        """``restart``: a :class:`mps_petsc.checkpoint.Checkpoint` to continue from
        instead of generating the particles."""
        self.case, self.comm = case, comm
        threads.limit_loaded()  # one BLAS thread per rank where numpy came in before this package
        p = case["particles"]
        self.ref = operators.Reference.from_lattice(p["spacing"], p["radius_ratio"], p["lattice"])
        # What the step reads of the case, resolved once (module model).
        self.physics, self.scheme = Physics.from_case(case), Scheme.from_case(case)
        self.source = make_source(case["scheme"])
        self.rebalance = case["decomposition"]["rebalance"]  # recut above this imbalance
        self.boundaries = make_boundaries(case)
        self.time, self.step_index = 0.0, 0
        self.dt = case["time"]["dt"]
        self.max_speed = 0.0
        self.n_rows_global = 0
        self.slabs = Slabs(comm, case["decomposition"]["axis"], domain=case["domain"])
        if restart is None:
            self.particles = self._generate()
            initial.apply(case, self.particles, FLUID)  # velocity by formula (case key initial)
            self.max_speed = float(comm.max(self.speeds().max() if self.particles.n_own else 0.0))
        else:
            self.particles = self._restore(restart)
        for component in self.boundaries:
            if hasattr(component, "start"):
                component.start(self)
        self.ppe = PressureSolver(petsc_comm, case["solver"], symmetric=self.scheme.symmetric_ppe)
        self.visc_solver = None
        if case["scheme"]["viscosity"] in operators.IMPLICIT_VISCOSITIES:
            from .viscous import ViscousSolver

            self.visc_solver = ViscousSolver(petsc_comm, case["viscous_solver"])
        self.body_force = BodyForce.from_case(case)
        # Per-stage impulses kept by the step, only for the momentum budget (module momentum_balance).
        self.record_impulses = bool((case["diagnostics"].get("momentum_balance") or {}).get("budget"))
        self.count_ppe_rows = bool(case["diagnostics"].get("ppe_rows"))  # diagnostics.PpeRows
        self.checks = Checks(case)
        self.pinned_total = {"blocks": 0, "steps": 0}  # over this process's steps (from a restart: since it)
        self.good = None
        self.last = StepInfo()

    # -- set-up ------------------------------------------------------------------------
    def _generate(self) -> ParticleSet:
        """Each rank generates one strip of the lattice, then the slabs are balanced."""
        axis, comm = self.slabs.axis, self.comm
        lo, hi = geometry.axis_extent(self.case, axis)
        edges = np.linspace(lo, hi, comm.size + 1)
        edges[0], edges[-1] = -np.inf, np.inf
        parts = [geometry.generate(self.case, axis, edges[comm.rank], edges[comm.rank + 1])]
        parts += [c.generate(self.case, axis, edges[comm.rank], edges[comm.rank + 1])
                  for c in self.boundaries if hasattr(c, "generate")]
        ps = ParticleSet({k: np.concatenate([p[k] for p in parts]) for k in parts[0]})
        self.slabs.cuts = edges
        self.slabs.balance(ps["position"])
        migrate(self.slabs, ps)
        return ps

    def _restore(self, ckpt) -> ParticleSet:
        """The particles of a checkpoint, each rank reading only its rows.

        Same number of ranks: rank r takes back exactly the rows it wrote, in its order,
        under the stored cuts, so the next step is the one the run would have taken
        (bitwise). Otherwise rank r reads a contiguous 1/size share of the rows, the
        slabs are balanced on those positions and the particles migrate to their owners.
        """
        comm = self.comm
        self.time, self.step_index = ckpt.time, ckpt.step
        self.dt, self.max_speed = ckpt.dt, ckpt.max_speed
        saved = ckpt.handlers.get("boundaries", {})
        for component in self.boundaries:  # inflow counters and the like
            if hasattr(component, "restore"):
                component.restore(saved.get(type(component).__name__))
        if ckpt.ranks == comm.size:
            offsets = np.concatenate([[0], np.cumsum(ckpt.counts)])
            ps = ParticleSet(ckpt.rows(offsets[comm.rank], offsets[comm.rank + 1]))
            self.slabs.cuts = ckpt.cuts.copy()
            return ps
        bounds = ckpt.n * np.arange(comm.size + 1) // comm.size
        ps = ParticleSet(ckpt.rows(bounds[comm.rank], bounds[comm.rank + 1]))
        self.slabs.balance(ps["position"])
        migrate(self.slabs, ps)
        return ps

    def speeds(self) -> np.ndarray:
        """|u| of every owned particle."""
        v = self.particles.owned("velocity")
        return np.sqrt((v**2).sum(axis=1))

    def number_rows(self, ps, carries_p: np.ndarray) -> None:
        """Global PPE row of every owned particle that carries a pressure (−1 otherwise),
        numbered by an exclusive scan of owned unknowns."""
        own = carries_p[: ps.n_own]
        n_local = int(own.sum())
        start = self.comm.exscan(n_local)
        self.n_rows_global = int(self.comm.sum(n_local))
        rows = np.full(ps.n_own, -1, np.int64)
        rows[own] = start + np.arange(n_local)
        ps["ppe_row"] = rows

    def prescribed_motion(self) -> np.ndarray | None:
        """Owned non-fluid particles that move with their own velocity (boundary
        components' ``moving``), or None when no component moves any."""
        masks = [c.moving(self) for c in self.boundaries if hasattr(c, "moving")]
        if not masks:
            return None
        return np.logical_or.reduce(masks)

    def inside_domain(self) -> np.ndarray:
        """Owned particles inside the domain box; a periodic axis never removes any
        (migration wraps positions back into [min, max) at the start of a step)."""
        d = self.case["domain"]
        x = self.particles.owned("position")
        inside = np.ones(len(x), bool)
        for a in (0, 1):
            if not d["periodic"][a]:
                inside &= (x[:, a] >= d["min"][a]) & (x[:, a] <= d["max"][a])
        return inside

    # -- time loop -----------------------------------------------------------------------
    def choose_dt(self) -> float:
        """Fixed Δt = ``time.dt``, or with ``time.cfl`` set an adaptive one:

            Δt = min(time.dt, cfl · l0 / v_max, viscous_number · l0² / ν (explicit viscosity)),

        growing by at most ``time.dt_growth`` per step (it may shrink at once).

        Why the cap on growth: the PPE source of original MPS carries 1/Δt² (and HS-type
        sources 1/Δt), so a Δt that jumps makes the pressure of the density error jump
        with it; the thesis saw exactly that (§4.2.3: velocity errors shrink Δt, the
        1/Δt² term grows, the run crashes). Changing Δt smoothly, and writing the
        density term with a fixed relaxation time (``source_params.relaxation_time``)
        so that it does not depend on Δt at all, removes that coupling; a velocity
        that keeps growing is then stopped by the Courant and speed checks instead of
        being chased down to Δt → 0. The viscous limit: explicit viscosity is stable
        for νΔt/l0² below about 0.5 on the r_e = 2.1 l0 lattice (mps_petsc.viscous);
        0.125 leaves a factor 4. Implicit viscosity has no limit."""
        t = self.case["time"]
        dt = t["dt"]
        if t["cfl"] is not None:
            if self.max_speed > 0:
                dt = min(dt, t["cfl"] * self.ref.l0 / self.max_speed)
            nu = self.physics.viscosity
            if nu > 0 and self.visc_solver is None:
                dt = min(dt, t["viscous_number"] * self.ref.l0**2 / nu)
            if self.step_index > 0:
                dt = min(dt, t["dt_growth"] * self.dt)
        left = t["end"] - self.time
        # Land on t_end without a sliver of a step: stretch the last step by < 1e-6 dt.
        if left < dt * (1 + 1e-6):
            return left
        # Adaptive Δt: t_end less than two steps away is reached in two equal steps, not
        # a full step and a sliver (measured: SPHERIC Test 6 left 5e-7 = 1e-4 Δt for the
        # last step; the original source's 1/Δt² turned the density error into a
        # pressure that threw particles at 1.5e3 m/s). A fixed Δt divides t_end and never
        # gets here but within the 1e-6 above.
        if t["cfl"] is not None and left < 2.0 * dt:
            return 0.5 * left
        return dt

    def step(self) -> StepInfo:
        """One step, then the stability checks (module stability). The state before
        the step is kept (a copy of the owned persistent fields) so that a failed run
        can still write its last good state."""
        self.dt = self.choose_dt()
        self.good = (self.time, self.step_index, self.dt, self.max_speed, self.particles.persistent_owned(copy=True))
        for component in self.boundaries:  # Δt known: a prescribed motion sets the step's velocity
            if hasattr(component, "prepare"):
                component.prepare(self)
        info = advance(self)
        self.time += self.dt
        self.step_index += 1
        self.max_speed = info.max_speed
        self.last = info
        if info.pinned_blocks:  # run.json: how often block pinning (module ppe_blocks) acted
            self.pinned_total["blocks"] += info.pinned_blocks
            self.pinned_total["steps"] += 1
        self.checks(self, info)
        return info

    def rewind(self) -> bool:
        """Go back to the state before the last step (after a failure); False if none."""
        if self.good is None:
            return False
        self.time, self.step_index, self.dt, self.max_speed, fields = self.good
        self.particles = ParticleSet(fields)
        self.last = StepInfo()
        self.good = None
        return True

    def run(self, handlers=(), should_stop=lambda: False) -> str:
        """Step to ``time.end`` (or ``time.max_steps``), calling each handler after each
        step and ``finish`` at the end. Returns "finished" or "interrupted".

        ``should_stop`` is asked after every step on every rank and the answers are
        reduced, so all ranks stop after the same step; handlers with a ``stopped``
        method (the checkpointer) are then called before every handler's ``finish``."""
        t_end = self.case["time"]["end"]
        max_steps = self.case["time"]["max_steps"]
        for h in handlers:
            h.start(self)
        status = "finished"
        while self.time < t_end * (1 - 1e-12) and (max_steps is None or self.step_index < max_steps):
            self.step()
            for h in handlers:
                h.after_step(self)
            if self.comm.any(should_stop()):
                status = "interrupted"
                for h in handlers:
                    if hasattr(h, "stopped"):
                        h.stopped(self)
                break
        else:
            status = "finished"
        for h in handlers:
            h.finish(self)
        return status


class Clock:
    """Wall seconds since the run started; a restarted run starts at the checkpoint's
    ``offset`` so that ``wall_s`` counts the whole run."""

    def __init__(self, offset: float = 0.0):
        self.t0 = _time.perf_counter() - offset

    def __call__(self) -> float:
        return _time.perf_counter() - self.t0
