"""Open-channel momentum balance: the body's drag checked against the momentum fluxes.

Diagnostic ``diagnostics.momentum_balance: {upstream_x, downstream_x, strip}`` (issue
17; docs/momentum-balance.md gives the derivation). With
the floor moving at the stream speed (no bed shear) and P = 0 on the free surface, the
force of the fluid on a body between two vertical sections is, along the stream
direction ŝ,

    F_s = S(x_up) − S(x_down) − d/dt ∫_CV ρ u_s dA,   S(x) = ∫ (P + ρ u_s²) dy,

the drop of the momentum flux (pressure plus convective) between the sections, less the
rate of change of the momentum in between (a control-volume balance of the
incompressible Euler equations; gravity has no component along a horizontal ŝ). ŝ
points from ``upstream_x`` to ``downstream_x`` along x.

Estimates from the particles (each fluid particle stands for a lattice cell of area
A = l0 × row spacing):

    S(x_s) = Σ_i (P_i + ρ u_s,i²) A K(x_i − x_s),   K(ξ) = (1/h)(1 − |ξ|/h) for |ξ| < h,

a hat of half-width h = ``strip``/2 with ∫K = 1; h is rounded to a whole number of
spacings (at least one), so that the same case keeps this property at any
``particles.spacing`` (run.json gives the strip used). On a lattice whose spacing divides h,
Σ_k l0 K(x_0 + k l0) = 1 for every offset x_0 (the translates of a hat of integer
half-width sum to one), so a column entering or leaving the strip changes S smoothly,
not by a whole column: the estimate has no crossing noise, and in a uniform stream with
hydrostatic pressure it gives ρ g h²/2 + ρ U² h exactly (midpoint rule in y, exact for a
linear P). The momentum in the control volume is M = Σ_{x_down < x_i < x_up} ρ u_s,i A.

Columns each diagnostics step: ``s_up, s_down`` (N/m), ``momentum_cv`` (N s/m),
``f_body`` (the body's force along ŝ, pressure + viscous, N/m; 0 without a drag
diagnostic or when the body is not between the sections), ``h_up, h_down`` (the water level at each section, m: the top of the
highest fluid particle with two fluid neighbours in the strip, above the bottom of the
lowest). Over the averaging window (default: the drag's), run.json gets the mean drag,
the mean balance F̄ = mean(S_up − S_down) − (M_end − M_start)/T and their relative
difference ``momentum_balance_error`` = (F̄ − mean drag)/|mean drag| (relative to the
mean S_up when there is no body). The drag's body counts only if it lies between the
sections as placed at the start (a section through it is a case error): sections
beside a body give a control volume whose balance is zero, and control volumes side by
side add up, their gaps and every part of them (S at a shared section cancels).

**Where a gap comes from** (``budget: true``). The balance is the continuum's; the
particles obey their own. Over one step the momentum of the water between the sections
changes by exactly

    M^{k+1} − M^k = Σ_{i∈CV^k} m Δu_s,i + [Σ_{i∈CV^{k+1}} − Σ_{i∈CV^k}] m u_s,i^{k+1},

the stages' impulses on the particles that were inside at r^k (viscous + gravity,
pressure correction, collision, shifting: the step keeps each one's Δu, module
timestep) plus the momentum the particles carried across the sections. Dividing by Δt
gives forces on the control volume's water: I_p, I_v, I_c, I_sh and the crossing rate C.
In the continuum I_p = ΔS_p − F_p (the section pressures less the body's reaction),
I_v = −F_v, C = ΔS_c (S split into its pressure part S_p = Σ P A K and its convective
part S_c = Σ ρ u_s² A K) and there are no collision or shifting terms. So the gap
splits exactly into

    F̄ − F = (ΔS_p − F_p − I_p) + (ΔS_c − C) − (I_v + F_v) − I_c − I_sh + (Ṁ_stages − Ṁ),

window means each: the pressure operator's force against the section pressures
(``pressure``), the flux estimate against the particles' crossings (``convection``),
the viscous force against the body's viscous drag, the collision and shifting impulses,
and a closure residual that is round-off unless a boundary component changes particles
inside the control volume (inflow and outflow must lie outside it). Columns
``cv_pressure, cv_viscous, cv_collision, cv_shifting, cv_crossing, s_up_pressure,
s_down_pressure`` (N/m); run.json's ``momentum_balance.budget``.

**Where in the depth** (``bands: [y_1, …, y_m]``, with the budget). For a horizontal
slab y_a ≤ y < y_b of the control volume, the pressure's x-force on its water in the
continuum is ∫_{y_a}^{y_b} P(x_up) − P(x_down) dy, since its horizontal faces carry P
along y only (the free surface carries none). So each slab's

    ΔS_p,b − I_p,b,   S_p,b(x_s) = Σ_{y_a ≤ y_i < y_b} P_i A K(x_i − x_s),

(I_p,b: the pressure impulses on the particles in the slab at r^k) is zero in the
continuum without a body, and the slabs' values less the body's pressure force add up to
the ``pressure`` part. The heights cut the depth into m + 1 slabs (below y_1, …, above
y_m); run.json's ``budget.bands`` lists each slab's edges, ΔS_p,b and I_p,b and their
difference, window means in N/m. A pressure part beside a body is then placed in height:
at the floor's rows, in the interior or at the surface.
"""

from __future__ import annotations

import numpy as np

from . import geometry
from .errors import CaseError
from .particles import FLUID
from .schema import Leaf, non_negative, positive, resolve_params


def _body_box(case) -> tuple | None:
    """[min, max] of the faces of the drag's body as placed at the start (None without one)."""
    name = (case["diagnostics"].get("drag") or {}).get("body")
    body = next((s for s in case["geometry"] if name is not None and s.get("name") == name), None)
    return geometry.face_box(body) if body is not None else None


def hat_weights(x: np.ndarray, centre: float, half_width: float) -> np.ndarray:
    """K(x − centre) of a hat of half-width ``half_width`` with unit integral."""
    return np.maximum(0.0, 1.0 - np.abs(x - centre) / half_width) / half_width


class MomentumBalance:
    """Momentum fluxes through two sections of an open channel and the balance of
    the body's force between them (module docstring)."""

    columns = ("s_up", "s_down", "momentum_cv", "f_body", "h_up", "h_down")
    SCHEMA = {"upstream_x": Leaf("float", None), "downstream_x": Leaf("float", None),
              "strip": Leaf("float", None, positive),
              "average_from": Leaf("float", None, non_negative, nullable=True),
              "average_to": Leaf("float", None, positive, nullable=True),
              "budget": Leaf("bool", False), "bands": Leaf("any", None, nullable=True)}
    budget_columns = ("cv_pressure", "cv_viscous", "cv_collision", "cv_shifting", "cv_crossing",
                      "s_up_pressure", "s_down_pressure")
    STAGES = ("pressure", "viscous", "collision", "shifting")

    def __init__(self, case):
        p = case["diagnostics"]["momentum_balance"]
        self.x_up, self.x_down = p["upstream_x"], p["downstream_x"]
        self.sign = 1.0 if self.x_down > self.x_up else -1.0  # ŝ = sign · x̂
        l0 = case["particles"]["spacing"]
        self.half = max(1, round(0.5 * p["strip"] / l0)) * l0  # whole spacings (docstring)
        self.density = case["physics"]["density"]
        self.cell = l0 * geometry.row_spacing(case)
        self.l0 = l0
        drag = case["diagnostics"].get("drag") or {}
        start = p["average_from"] if p["average_from"] is not None else drag.get("average_from", 0.2)
        end = p["average_to"] if p["average_to"] is not None else drag.get("average_to")
        self.window = (start, np.inf if end is None else end)
        # The body's force enters the balance only if the body lies between the sections
        # (a control volume beside it has no body in it: its balance is S_up − S_down − dM/dt = 0).
        box = _body_box(case)
        self.has_body = box is not None and min(self.x_up, self.x_down) < box[0][0] and box[1][0] < max(self.x_up, self.x_down)
        self.budget = bool(p.get("budget"))
        if self.budget:
            self.columns = self.columns + self.budget_columns
        # the slabs' edges in y (module docstring, "where in the depth"); none without bands
        self.band_edges = np.array([-np.inf, *sorted(p.get("bands") or []), np.inf]) if p.get("bands") else None
        self.sums = {"time": 0.0, "s_up": 0.0, "s_down": 0.0, "f_body": 0.0,
                     "m_start": 0.0, "t_start": 0.0, "m_end": 0.0, "t_end": 0.0, "started": 0.0}
        if self.budget:  # Σ Δt·term over the window (the cv_ terms: the steps after its first)
            self.sums.update({c: 0.0 for c in self.budget_columns + ("f_pressure", "f_viscous")})
        if self.band_edges is not None:  # per slab: S_p,up, S_p,down, I_p
            self.sums["bands"] = np.zeros((len(self.band_edges) - 1, 3)).tolist()
        self.last = {c: 0.0 for c in self.columns}

    @classmethod
    def check(cls, params, case, src):
        p = resolve_params(cls.SCHEMA, params, src, "diagnostics.momentum_balance")
        bands = p["bands"]
        if bands is not None:
            if not isinstance(bands, list) or not bands or any(
                    isinstance(y, bool) or not isinstance(y, (int, float)) for y in bands) or len(set(bands)) < len(bands):
                raise CaseError(src, "diagnostics.momentum_balance.bands", "expected a list of distinct heights (m)")
            if not p["budget"]:
                raise CaseError(src, "diagnostics.momentum_balance.bands", "needs budget: true (the slabs split its pressure part)")
        if p["upstream_x"] == p["downstream_x"]:
            raise CaseError(src, "diagnostics.momentum_balance", "upstream_x and downstream_x must differ")
        box = _body_box(case)
        if box is not None:
            for key in ("upstream_x", "downstream_x"):
                if box[0][0] < p[key] < box[1][0]:
                    raise CaseError(src, f"diagnostics.momentum_balance.{key}",
                                    f"the section x = {p[key]:g} cuts the body '{case['diagnostics']['drag']['body']}' "
                                    f"(x from {box[0][0]:g} to {box[1][0]:g}): put it upstream or downstream of it")
        return p

    def _budget_terms(self, sim, y: np.ndarray, k_up: np.ndarray, k_down: np.ndarray,
                      p_flux: np.ndarray) -> np.ndarray:
        """This rank's [I_p, I_v, I_c, I_sh, C, S_p,up, S_p,down, F_p, F_v] of the last step
        (module docstring), from the impulses the step kept; with bands, then each slab's
        [S_p,up, S_p,down, I_p]. k_up, k_down: the sections' hat weights of the fluid."""
        imp = sim.last.impulses
        n_bands = 0 if self.band_edges is None else len(self.band_edges) - 1
        out = np.zeros(10 + 3 * n_bands)
        out[5] = p_flux @ k_up
        out[6] = p_flux @ k_down
        if n_bands:
            slab = np.searchsorted(self.band_edges, y, side="right") - 1  # slab b: edges[b] <= y < edges[b+1]
            out[10::3] = np.bincount(slab, p_flux * k_up, n_bands)
            out[11::3] = np.bincount(slab, p_flux * k_down, n_bands)
        bf = sim.body_force
        if bf and self.has_body:
            out[7], out[8] = self.sign * float(bf.pressure[0]), self.sign * float(bf.viscous[0])
        if imp is None:  # before the first step
            return out
        lo, hi = sorted((self.x_up, self.x_down))
        m_dt = self.density * self.cell / sim.dt
        fluid = imp["fluid"]
        was_in = fluid & (imp["position_k"] > lo) & (imp["position_k"] < hi)
        now_in = fluid & (imp["position"] > lo) & (imp["position"] < hi)
        for k, stage in enumerate(self.STAGES):
            if stage in imp:
                out[k] = m_dt * self.sign * imp[stage][was_in].sum()
        if n_bands and "pressure" in imp:
            slab_k = np.searchsorted(self.band_edges, imp["position_k_y"], side="right") - 1
            out[12::3] = m_dt * self.sign * np.bincount(slab_k[was_in], imp["pressure"][was_in], n_bands)
        u_end = self.sign * imp["velocity"]
        out[4] = m_dt * (u_end[now_in].sum() - u_end[was_in].sum())
        return out

    def _sample(self, sim) -> np.ndarray:
        """Global [S_up, S_down, M, f_body, top_up, −bottom_up, top_down, −bottom_down]
        (then the budget's terms, :meth:`_budget_terms`, when it is on)."""
        ps = sim.particles
        fluid = ps.owned("kind") == FLUID
        x, y = ps.owned("position")[fluid, 0], ps.owned("position")[fluid, 1]
        u_s = self.sign * ps.owned("velocity")[fluid, 0]
        flux = (ps.owned("pressure")[fluid] + self.density * u_s**2) * self.cell
        lo, hi = sorted((self.x_up, self.x_down))
        inside = (x > lo) & (x < hi)
        k_up, k_down = hat_weights(x, self.x_up, self.half), hat_weights(x, self.x_down, self.half)
        sums = np.array([flux @ k_up, flux @ k_down,
                         self.density * self.cell * u_s[inside].sum(), 0.0])
        bf = sim.body_force
        if bf and self.has_body:  # a NoBodyForce is false
            # Each rank holds its share of the body's force (module forces).
            sums[3] = self.sign * float(bf.pressure[0] + bf.viscous[0])
        if self.budget:
            p_flux = ps.owned("pressure")[fluid] * self.cell
            sums = np.concatenate([sums, self._budget_terms(sim, y, k_up, k_down, p_flux)])
        sums = sim.comm.sum(sums)
        joined = np.ones(len(x), bool)
        if sim.last.fluid_neighbours is not None and len(sim.last.fluid_neighbours) == ps.n_own:
            joined = sim.last.fluid_neighbours[fluid] >= 2  # splashes do not set a level
        extremes = []
        for xs in (self.x_up, self.x_down):
            near = joined & (np.abs(x - xs) < self.half)
            top = (y[near] + 0.5 * self.l0).max() if near.any() else -np.inf
            bottom = (y[near] - 0.5 * self.l0).min() if near.any() else np.inf
            extremes += [top, -bottom]
        return np.concatenate([sums[:4], sim.comm.max(np.array(extremes)), sums[4:]])

    def observe(self, sim) -> None:
        sample = self._sample(sim)
        s_up, s_down, m, f, top_up, nbot_up, top_down, nbot_down = sample[:8]
        level = lambda top, nbot: float(top + nbot) if np.isfinite(top) else 0.0  # noqa: E731
        self.last = {"s_up": float(s_up), "s_down": float(s_down), "momentum_cv": float(m),
                     "f_body": float(f), "h_up": level(top_up, nbot_up), "h_down": level(top_down, nbot_down)}
        if self.budget:
            terms = dict(zip(self.budget_columns + ("f_pressure", "f_viscous"), map(float, sample[8:18])))
            self.last.update({c: terms[c] for c in self.budget_columns})
        if self.window[0] <= sim.time <= self.window[1] * (1 + 1e-12):
            if self.budget:
                # The stages' terms of the steps after the window's first sample add up to
                # M's change between its first and last samples (module docstring).
                for c in self.budget_columns + ("f_pressure", "f_viscous"):
                    if self.sums["started"] or not c.startswith("cv_"):
                        self.sums[c] += terms[c] * sim.dt
                if self.band_edges is not None:  # S_p every sample, I_p (a step's) after the first
                    slabs = np.asarray(self.sums["bands"]) + sample[18:].reshape(-1, 3) * sim.dt * np.array(
                        [1.0, 1.0, 1.0 if self.sums["started"] else 0.0])
                    self.sums["bands"] = slabs.tolist()
            if not self.sums["started"]:
                self.sums.update(started=1.0, m_start=float(m), t_start=sim.time)
            self.sums["s_up"] += s_up * sim.dt
            self.sums["s_down"] += s_down * sim.dt
            self.sums["f_body"] += f * sim.dt
            self.sums["time"] += sim.dt
            self.sums.update(m_end=float(m), t_end=sim.time)

    def values(self, sim) -> dict:
        return dict(self.last)

    def summary(self) -> dict:
        t = self.sums["time"]
        if t <= 0:
            return {"momentum_balance": None, "momentum_balance_error": None}
        s_up, s_down, drag = self.sums["s_up"] / t, self.sums["s_down"] / t, self.sums["f_body"] / t
        # The momentum change between the window's first and last samples, over their
        # span (one step shorter than the flux means' window: negligible over many steps).
        span = self.sums["t_end"] - self.sums["t_start"]
        rate = (self.sums["m_end"] - self.sums["m_start"]) / span if span > 0 else 0.0
        balance = s_up - s_down - rate
        ref = abs(drag) if self.has_body else abs(s_up)
        end = None if np.isinf(self.window[1]) else self.window[1]
        out = {"window": [self.window[0], end], "window_seconds": t, "strip": 2.0 * self.half,
               "mean_drag": drag, "mean_balance": balance, "mean_s_up": s_up,
               "mean_s_down": s_down, "momentum_rate": rate,
               "relative_to": "mean_drag" if self.has_body else "mean_s_up"}
        if self.budget:
            out["budget"] = self._budget_summary(t, span, s_up - s_down, rate, drag)
        return {"momentum_balance": out,
                "momentum_balance_error": (balance - drag) / ref if ref > 0 else None}

    def _budget_summary(self, t: float, span: float, d_s: float, rate: float, drag: float) -> dict:
        """The window's gap F̄ − F split into its parts (module docstring), N/m."""
        mean = {c: self.sums[c] / t for c in ("s_up_pressure", "s_down_pressure", "f_pressure", "f_viscous")}
        # The cv_ sums run over the steps after the window's first sample: their means over its span.
        cv = {c: (self.sums[c] / span if span > 0 else 0.0) for c in self.budget_columns if c.startswith("cv_")}
        d_sp = mean["s_up_pressure"] - mean["s_down_pressure"]
        parts = {"pressure": d_sp - mean["f_pressure"] - cv["cv_pressure"],
                 "convection": (d_s - d_sp) - cv["cv_crossing"],
                 "viscous": -(cv["cv_viscous"] + mean["f_viscous"]),
                 "collision": -cv["cv_collision"], "shifting": -cv["cv_shifting"],
                 "closure": sum(cv.values()) - rate}
        out = {}
        if self.band_edges is not None:
            slabs = np.asarray(self.sums["bands"])
            edges = [None if not np.isfinite(e) else float(e) for e in self.band_edges]
            out["bands"] = []
            for b, (sp_up, sp_down, i_p) in enumerate(slabs):
                d_spb, i_pb = (sp_up - sp_down) / t, (i_p / span if span > 0 else 0.0)
                out["bands"].append({"y": [edges[b], edges[b + 1]], "d_s_pressure": d_spb,
                                     "cv_pressure": i_pb, "pressure": d_spb - i_pb})
        return {"gap": d_s - rate - drag, "parts": parts, "cv_means": cv, **out,
                "mean_s_up_pressure": mean["s_up_pressure"], "mean_s_down_pressure": mean["s_down_pressure"],
                "mean_drag_pressure": mean["f_pressure"], "mean_drag_viscous": mean["f_viscous"]}

    def state(self) -> dict:
        return {"sums": self.sums, "last": self.last}

    def restore(self, state) -> None:
        self.sums = dict(state["sums"])
        self.last = dict(state["last"])
