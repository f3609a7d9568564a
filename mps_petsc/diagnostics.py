"""Diagnostics chosen by name under the case key ``diagnostics`` and the CSV they fill.

Every row of ``diagnostics.csv`` has the columns ``step, time, dt, ksp_iterations,
ksp_reason, wall_s, n_fluid, pinned_blocks`` (PPE blocks with no Dirichlet row that
the step pinned, module ppe_blocks), then the columns of each diagnostic the case names.
A diagnostic's values are global: reduced over the ranks, written by rank 0.
"""

from __future__ import annotations

import csv
import os

import numpy as np

from .errors import CaseError
from .schema import Leaf, non_negative, positive, resolve_params
from .events import phase
from .momentum_balance import MomentumBalance
from .times import stored_time
from .particles import BODY, FLUID, WALL

BASE_COLUMNS = ("step", "time", "dt", "ksp_iterations", "ksp_reason", "wall_s", "n_fluid", "pinned_blocks")


class FrontPosition:
    """Surge front of a dam break, ``front_x`` (m).

    Rule: front_x = max over fluid particles i of (x_i + l0/2), counting only particles
    with at least two fluid neighbours within r_e at the last r* (isolated splashes
    ahead of the front are left out). The + l0/2 is the particle's own half-width, so
    the initial column of width a gives front_x = a exactly.
    """

    columns = ("front_x",)

    def __init__(self, case):
        self.half = 0.5 * case["particles"]["spacing"]

    def values(self, sim) -> dict:
        ps = sim.particles
        x = ps.owned("position")[:, 0]
        fluid = ps.owned("kind") == FLUID
        if sim.last.fluid_neighbours is not None and len(sim.last.fluid_neighbours) == ps.n_own:
            fluid &= sim.last.fluid_neighbours >= 2
        local = (x[fluid].max() + self.half) if fluid.any() else -np.inf
        return {"front_x": float(sim.comm.max(local))}


PAIR_FORCE_GRADIENTS = ("cmps", "cmps_printed", "tanaka_masunaga")  # pair terms equal and opposite


class Drag:
    """Force of the fluid on a body and its drag coefficient (thesis §4.2, docs/algorithm.md):
    ``fx, fy`` (N per m of span, pressure + viscous, module :mod:`forces`) and

        C_d = 2 F·V̂ / (ρ |V|² A),  A = ``length`` (per unit span), V = ``velocity``,

    positive when the body is pushed downstream (a body moving through fluid at rest
    with velocity W: V = −W, the stream it sees). ``cd_p`` and ``cd_v`` are the
    pressure and the viscous parts (cd = cd_p + cd_v; F_p and F_v of module
    :mod:`forces`). Evaluated every step; the mean of C_d over steps with
    ``average_from`` ≤ t ≤ ``average_to`` (weighted by Δt) goes to run.json as
    ``mean_cd``, with the parts as ``mean_cd_pressure`` and ``mean_cd_viscous`` and
    the window as ``average_from``, ``average_to`` (null: to the end) and ``cd_window``.
    With ``method: pair_reaction`` the ring's surface-pressure measure of the same flow
    (plus the same viscous force) is reported beside it: column ``cd_ring``, run.json
    ``mean_cd_ring`` (module :mod:`forces`)."""

    columns = ("fx", "fy", "cd", "cd_p", "cd_v")
    SCHEMA = {"body": Leaf("str", None), "velocity": Leaf("vec2", None),
              "length": Leaf("float", None, positive),
              "average_from": Leaf("float", 0.2, non_negative),
              "average_to": Leaf("float", None, positive, nullable=True),
              "method": Leaf("str", "pair_reaction", choices=("pair_reaction", "surface_pressure"))}

    def __init__(self, case):
        p = case["diagnostics"]["drag"]
        v = np.array(p["velocity"])
        self.direction = v / np.hypot(*v)
        self.scale = 2.0 / (case["physics"]["density"] * float(v @ v) * p["length"])
        self.window = (p["average_from"], np.inf if p["average_to"] is None else p["average_to"])
        self.both = p["method"] == "pair_reaction"  # the ring's measure beside the pairs'
        if self.both:
            self.columns = Drag.columns + ("cd_ring",)
        self.sums = {"cd": 0.0, "cd_pressure": 0.0, "cd_viscous": 0.0, "cd_ring": 0.0, "time": 0.0}
        self.last = {c: 0.0 for c in self.columns}
        self.ring_complete = True  # false after restoring a checkpoint that lacks cd_ring
        self.viscous_complete = True  # ... that lacks the viscous sum

    @classmethod
    def check(cls, params, case, src):
        p = resolve_params(cls.SCHEMA, params, src, "diagnostics.drag")
        if np.hypot(*p["velocity"]) == 0:
            raise CaseError(src, "diagnostics.drag.velocity", "the free-stream velocity must not be zero")
        if p["method"] == "pair_reaction" and case["scheme"]["gradient"] not in PAIR_FORCE_GRADIENTS:
            # Measured: a square held in the still-water tank (tests/test_square.py)
            # feels +82 N/m with CMPS (ρgL² = 98.1, ρg(L − l0)² = 79.5 N/m), but
            # −17.5 N/m (pushed down) with the original gradient, whose pair terms
            # (φ_j − φ̂_i) are not equal and opposite: their share is not a force.
            raise CaseError(src, "diagnostics.drag", f"the body force is the reaction of pair forces, which "
                            f"needs an antisymmetric gradient ({', '.join(PAIR_FORCE_GRADIENTS)}); "
                            f"scheme.gradient is {case['scheme']['gradient']!r}; or use method: surface_pressure")
        bodies = [s for s in case["geometry"] if s.get("name") == p["body"]]
        if not bodies or bodies[0]["type"] != "square_body":
            raise CaseError(src, "diagnostics.drag.body", f"no square_body is called {p['body']!r}")
        return p

    def observe(self, sim) -> None:
        bf = sim.body_force
        f = sim.comm.sum(np.concatenate([bf.pressure, bf.viscous, bf.ring]))  # every rank's share
        total = f[:2] + f[2:4]
        cd, cd_p = self.scale * float(total @ self.direction), self.scale * float(f[:2] @ self.direction)
        cd_v = self.scale * float(f[2:4] @ self.direction)
        cd_ring = self.scale * float((f[4:] + f[2:4]) @ self.direction)
        self.last = {"fx": float(total[0]), "fy": float(total[1]), "cd": cd, "cd_p": cd_p, "cd_v": cd_v}
        if self.both:
            self.last["cd_ring"] = cd_ring
        if self.window[0] <= sim.time <= self.window[1] * (1 + 1e-12):
            self.sums["cd"] += cd * sim.dt
            self.sums["cd_pressure"] += cd_p * sim.dt
            self.sums["cd_viscous"] += cd_v * sim.dt
            self.sums["cd_ring"] += cd_ring * sim.dt
            self.sums["time"] += sim.dt

    def values(self, sim) -> dict:
        return dict(self.last)

    def summary(self) -> dict:
        t = self.sums["time"]
        to = None if np.isinf(self.window[1]) else self.window[1]
        if t <= 0:
            return {"mean_cd": None, "cd_window": list(self.window[:1]) + [None],
                    "average_from": self.window[0], "average_to": to}
        out = {"mean_cd": self.sums["cd"] / t, "mean_cd_pressure": self.sums["cd_pressure"] / t,
               "mean_cd_viscous": self.sums["cd_viscous"] / t if self.viscous_complete else None,
               "cd_window": [self.window[0], to], "cd_window_seconds": t,
               "average_from": self.window[0], "average_to": to}
        if self.both:
            out["mean_cd_ring"] = self.sums["cd_ring"] / t if self.ring_complete else None
        return out

    def state(self) -> dict:
        return {"sums": self.sums, "last": self.last}

    def restore(self, state) -> None:
        self.ring_complete = "cd_ring" in state["sums"]
        self.viscous_complete = "cd_viscous" in state["sums"]
        self.sums = {"cd_ring": 0.0, "cd_viscous": 0.0, **state["sums"]}
        self.last = {**{c: 0.0 for c in self.columns}, **state["last"]}


class SurfaceProfile:
    """Height of the free surface over x at given times (thesis Fig. 4.17), to
    ``surface_profile.csv`` (columns ``time, x, height``).

    Rule: x is cut into bins of width ``bin`` (default l0) over [``x_min``, ``x_max``];
    the height of a bin is the largest y + l0/2 of the fluid particles in it that
    have at least two fluid neighbours (as for the dam-break front: isolated splashes
    do not count); empty bins are left out. A time is taken at the first step that
    reaches it (t ≥ t_k − Δt/2)."""

    columns = ()
    SCHEMA = {"times": Leaf("any", [0.25, 0.5, 0.75, 1.0]), "x_min": Leaf("float", None),
              "x_max": Leaf("float", None), "bin": Leaf("float", None, positive, nullable=True)}
    POSITIONS = {"x_min": 0, "x_max": 0}  # on the lattice lines (module snap)

    def __init__(self, case):
        p = case["diagnostics"]["surface_profile"]
        self.times = sorted(float(t) for t in p["times"])
        self.half = 0.5 * case["particles"]["spacing"]
        width = p["bin"] or case["particles"]["spacing"]
        self.edges = np.arange(p["x_min"], p["x_max"] + 0.5 * width, width)
        self.path = os.path.join(case["output"]["dir"], "surface_profile.csv")
        self.done = 0

    @classmethod
    def check(cls, params, case, src):
        p = resolve_params(cls.SCHEMA, params, src, "diagnostics.surface_profile")
        times = p["times"]
        if not isinstance(times, list) or not times or any(
                isinstance(t, bool) or not isinstance(t, (int, float)) or t < 0 for t in times):
            raise CaseError(src, "diagnostics.surface_profile.times", "expected a list of times >= 0")
        if p["x_max"] <= p["x_min"]:
            raise CaseError(src, "diagnostics.surface_profile", "x_max must be above x_min")
        return p

    def start(self, sim) -> None:
        """On restart, drop rows a killed run wrote after the checkpoint's time."""
        if sim.step_index > 0 and sim.comm.is_root and os.path.exists(self.path):
            rewrite_csv(self.path, lambda header, r: float(r[0]) <= stored_time(sim.time) * (1 + 1e-12))

    def observe(self, sim) -> None:
        if self.done >= len(self.times) or sim.time < self.times[self.done] - 0.5 * sim.dt:
            return
        ps = sim.particles
        x, y = ps.owned("position")[:, 0], ps.owned("position")[:, 1]
        keep = ps.owned("kind") == FLUID
        if sim.last.fluid_neighbours is not None and len(sim.last.fluid_neighbours) == ps.n_own:
            keep &= sim.last.fluid_neighbours >= 2
        b = np.searchsorted(self.edges, x[keep], side="right") - 1
        inside = (b >= 0) & (b < len(self.edges) - 1)
        top = np.full(len(self.edges) - 1, -np.inf)
        np.maximum.at(top, b[inside], y[keep][inside] + self.half)
        top = sim.comm.max(top)
        if sim.comm.is_root:
            new = self.done == 0 and not os.path.exists(self.path)
            with open(self.path, "a", newline="") as fh:
                w = csv.writer(fh)
                if new:
                    w.writerow(["time", "x", "height"])
                centres = 0.5 * (self.edges[:-1] + self.edges[1:])
                for xc, h in zip(centres, top):
                    if np.isfinite(h):
                        w.writerow([repr(stored_time(sim.time)), repr(float(xc)), repr(float(h))])
        self.done += 1

    def values(self, sim) -> dict:
        return {}

    def summary(self) -> dict:
        return {}

    def state(self) -> dict:
        return {"done": self.done}

    def restore(self, state) -> None:
        self.done = int(state["done"])


class PressureProbes:
    """Pressure at named points, a column ``p_<name>`` (Pa) each diagnostics step.

    Rule: the mean of P^{k+1} over the pressure-carrying particles (fluid and wall
    layer; dummies carry none) of the probe's ``kind`` (``any``, ``fluid`` or
    ``wall``) whose centres lie within ``radius`` (m; null: l0) of ``at``; NaN when
    there is none (a dry probe). Equal weights: the probe reads the particles the PPE
    solved for, it does not interpolate. A wall probe at a wall's first-layer centre
    line with radius 0.75 l0 reads the one or two first-layer particles at that height
    (the far-wall pressure of issue 16, run_scripts/dam_break_wall_pressure.py).

    ``diagnostics.pressure_probes: {far_wall_016: {at: [0.867, 0.016], kind: wall,
    radius: 0.0045}}``"""

    SCHEMA = {"at": Leaf("vec2", None), "radius": Leaf("float", None, positive, nullable=True),
              "kind": Leaf("str", "any", choices=("any", "fluid", "wall"))}
    KINDS = {"any": (FLUID, WALL, BODY), "fluid": (FLUID,), "wall": (WALL, BODY)}

    def __init__(self, case):
        l0 = case["particles"]["spacing"]
        probes = case["diagnostics"]["pressure_probes"]
        self.names = list(probes)
        self.columns = tuple(f"p_{n}" for n in self.names)
        self.at = np.array([probes[n]["at"] for n in self.names], dtype=float)
        self.radius = np.array([probes[n]["radius"] or l0 for n in self.names])
        self.kinds = [self.KINDS[probes[n]["kind"]] for n in self.names]

    @classmethod
    def check(cls, params, case, src):
        if not isinstance(params, dict) or not params:
            raise CaseError(src, "diagnostics.pressure_probes", "expected a mapping of probe names to {at, radius, kind}")
        out = {}
        for name, p in params.items():
            if not isinstance(name, str) or not name.isidentifier():
                raise CaseError(src, f"diagnostics.pressure_probes.{name}",
                                "a probe's name must be a word of letters, digits and _ (it names the column p_<name>)")
            out[name] = resolve_params(cls.SCHEMA, p, src, f"diagnostics.pressure_probes.{name}")
        return out

    def values(self, sim) -> dict:
        ps = sim.particles
        x, kind, p = ps.owned("position"), ps.owned("kind"), ps.owned("pressure")
        sums = np.zeros((2, len(self.names)))
        for k in range(len(self.names)):  # a few probes, each one array pass
            near = np.isin(kind, self.kinds[k]) & (((x - self.at[k]) ** 2).sum(axis=1) <= self.radius[k] ** 2)
            sums[:, k] = p[near].sum(), near.sum()
        total, count = sim.comm.sum(sums)
        mean = np.where(count > 0, total / np.maximum(count, 1), np.nan)
        return {c: float(v) for c, v in zip(self.columns, mean)}


class PpeRows:
    """How many least-squares PPE rows were not the 5-term fit's, columns ``fit_fallbacks``
    and ``mps_rows`` (all ranks), each step's fluid rows that the PPE solved (not Dirichlet;
    wall rows are left out, since scheme.wall_condition may replace them in the assembly):

    - ``fit_fallbacks``: rows whose particle's fit fell back (FIRST_ORDER or NO_FIT,
      mps_petsc.lsmps: too few neighbours or rcond₁ < 1e-3), which take the original MPS
      Laplacian row;
    - ``mps_rows``: rows of a 5-term fit replaced by the MPS row by ``scheme.row_sum_min``
      or ``scheme.row_gain_max`` (lsmps.positive_rows).

    ``diagnostics.ppe_rows: true``; needs ``scheme.laplacian: lsmps``. The step counts
    them only when a case asks (Simulation.count_ppe_rows)."""

    columns = ("fit_fallbacks", "mps_rows")

    def __init__(self, case):
        pass

    @classmethod
    def check(cls, params, case, src):
        if params and case["scheme"]["laplacian"] != "lsmps":
            raise CaseError(src, "diagnostics.ppe_rows", f"counts the least-squares PPE rows; it needs "
                            f"scheme.laplacian: lsmps, not {case['scheme']['laplacian']}")
        return params

    def values(self, sim) -> dict:
        counts = sim.comm.sum(np.array([sim.last.fit_fallbacks, sim.last.mps_rows], dtype=np.int64))
        return {"fit_fallbacks": int(counts[0]), "mps_rows": int(counts[1])}


# Order matters: momentum_balance reads the body force the step left, as drag does.
DIAGNOSTICS = {"front_position": FrontPosition, "drag": Drag, "surface_profile": SurfaceProfile,
               "momentum_balance": MomentumBalance, "pressure_probes": PressureProbes, "ppe_rows": PpeRows}


def check(case: dict, src: str) -> None:
    """Validate (and fill) the parameters of the diagnostics that take a mapping."""
    d = case["diagnostics"]
    for name, cls in DIAGNOSTICS.items():
        if hasattr(cls, "check") and d.get(name) is not None:
            d[name] = cls.check(d[name], case, src)


def make_diagnostics(case: dict) -> list:
    return [cls(case) for name, cls in DIAGNOSTICS.items() if case["diagnostics"].get(name)]


class DiagnosticsWriter:
    """Handler: one row of ``diagnostics.csv`` every ``diagnostics.every`` steps.

    Its state (rows written) goes into each checkpoint; on restart :meth:`start` cuts
    the file back to the rows that were there at the checkpoint (rows with
    step <= the checkpoint's step, at most that many), so each step appears once."""

    name = "diagnostics"

    def __init__(self, case: dict, clock):
        self.every = case["diagnostics"]["every"]
        self.items = make_diagnostics(case)
        self.path = os.path.join(case["output"]["dir"], "diagnostics.csv")
        self.clock = clock
        self.columns = list(BASE_COLUMNS) + [c for d in self.items for c in d.columns]
        self.fh = None
        self.writer = None
        self.rows = 0
        self.resume = None

    def state(self) -> dict:
        return {"rows": self.rows,
                "items": {type(d).__name__: d.state() for d in self.items if hasattr(d, "state")}}

    def restore(self, state: dict | None) -> None:
        self.resume = state

    def summary(self) -> dict:
        """What the diagnostics add to run.json (the mean drag coefficient)."""
        out = {}
        for d in self.items:
            if hasattr(d, "summary"):
                out.update(d.summary())
        return out

    def start(self, sim) -> None:
        if self.resume is not None:
            self.rows = self.resume["rows"]
            for d in self.items:
                saved = self.resume.get("items", {}).get(type(d).__name__)
                if saved is not None and hasattr(d, "restore"):
                    d.restore(saved)
        for d in self.items:
            if hasattr(d, "start"):
                d.start(sim)
        if sim.comm.is_root:
            new = sim.step_index == 0 or not os.path.exists(self.path)
            if not new:
                self.rows = truncate_rows(self.path, sim.step_index, self.rows if self.resume else None)
            self.fh = open(self.path, "w" if new else "a", newline="")
            self.writer = csv.writer(self.fh)
            if new:
                self.writer.writerow(self.columns)
        if sim.step_index == 0:
            self.write(sim)

    def after_step(self, sim) -> None:
        with phase("mps:diagnostics"):
            for d in self.items:
                if hasattr(d, "observe"):
                    d.observe(sim)
        if sim.step_index % self.every == 0:
            self.write(sim)

    def finish(self, sim) -> None:
        if sim.step_index % self.every != 0:
            self.write(sim)
        self.close()

    def row(self, sim) -> dict:
        ps = sim.particles
        n_fluid = int(sim.comm.sum(int((ps.owned("kind") == FLUID).sum())))
        row = {"step": sim.step_index, "time": stored_time(sim.time), "dt": sim.dt,
               "ksp_iterations": sim.last.ksp_iterations, "ksp_reason": sim.last.ksp_reason,
               "wall_s": self.clock(), "n_fluid": n_fluid, "pinned_blocks": sim.last.pinned_blocks}
        for d in self.items:
            row.update(d.values(sim))
        return row

    def write(self, sim) -> None:
        with phase("mps:diagnostics"):
            row = self.row(sim)
            if self.writer is not None:
                self.writer.writerow([_fmt(row[c]) for c in self.columns])
                self.fh.flush()
        self.rows += 1
        self.latest = row

    def close(self) -> None:
        if self.fh is not None:
            self.fh.close()
            self.fh = None


def truncate_rows(path: str, step: int, max_rows: int | None) -> int:
    """Keep the header and the data rows with ``step <= step`` (the first ``max_rows`` of
    them if given) of the CSV at ``path``, rewritten atomically; return the rows kept."""
    def keep(header, r):
        col = header.index("step") if "step" in header else 0
        return r[col].lstrip("-").isdigit() and int(r[col]) <= step
    return rewrite_csv(path, keep, max_rows)


def rewrite_csv(path: str, keep, max_rows: int | None = None) -> int:
    """Rewrite the CSV at ``path`` atomically with its header and the non-empty data rows
    for which ``keep(header, row)`` holds (the first ``max_rows`` of them if given);
    return the rows kept."""
    with open(path, newline="") as fh:
        lines = list(csv.reader(fh))
    if not lines:
        return 0
    header = lines[0]
    kept = [r for r in lines[1:] if r and keep(header, r)]
    if max_rows is not None:
        kept = kept[:max_rows]
    tmp = path + ".tmp"
    with open(tmp, "w", newline="") as fh:
        csv.writer(fh).writerows([header] + kept)
    os.replace(tmp, path)
    return len(kept)


def _fmt(v):
    return repr(float(v)) if isinstance(v, float) else v
