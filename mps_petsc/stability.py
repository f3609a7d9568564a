"""Checks after every step that stop a run going wrong, with a reason in words.

Each check is cheap (one pass over the owned particles and one reduction) and raises
:class:`Breach`, a :class:`~mps_petsc.errors.SimulationError` that names the
step, the time, the quantity and up to five particles involved; the run then stops
with exit status 3, writes the last good state as a snapshot and records the
breach in run.json (``reason``, and ``failure`` with the quantity by name).

The limits live under the case key ``checks`` (null switches a check off):

* non-finite position, velocity or pressure: always on;
* ``time.max_courant``: the largest v Δt / l0 (the Courant number);
* ``max_speed``: speeds above this many times the scene's reference speed (the
  free-fall speed sqrt(2 g h) over the fluid's height h, or the largest initial or
  inflow speed, whichever is larger);
* ``max_pnd_ratio``: n*/n0 of a fluid particle above this (particles collapsing onto
  each other: a pair at 0.2 l0 alone gives about 2.3 at r_e = 2.1 l0);
* ``penetration``: fluid particles that passed the centre line of the first layer of
  a wall or a body (they are inside the solid; the box of a shape under prescribed
  motion moves with it, module motion);
* ``max_exits``: more fluid particles than this leaving the domain box in one step
  (outflow deletions are not exits).

KSP divergence is reported by the pressure solver itself (a negative reason).
"""

from __future__ import annotations

import numpy as np

from . import geometry, kernels
from .boundaries import BOUNDARIES
from .particles import FLUID
from .errors import SimulationError


class Breach(SimulationError):
    """A check failed. ``quantity``: its name; ``ids``: particles involved."""

    def __init__(self, sim, quantity: str, detail: str, ids=()):
        self.ids = [int(i) for i in ids][:5]
        self.step, self.time = sim.step_index, sim.time
        who = f" (particle ids {self.ids})" if self.ids else ""
        super().__init__(f"step {sim.step_index}, t = {sim.time:.6g} s: {quantity}: {detail}{who}", quantity)

    def record(self) -> dict:
        return {"quantity": self.quantity, "step": self.step, "time": self.time, "ids": self.ids}


def reference_speed(case: dict) -> float:
    """sqrt(2 g h) over the fluid's height, or the largest imposed speed."""
    g = float(np.hypot(*case["physics"]["gravity"]))
    speeds = [0.0]
    for s in case["geometry"]:
        if s["type"] == "fluid_block":
            speeds.append(np.sqrt(2.0 * g * (s["max"][1] - s["min"][1])))
            speeds.append(float(np.hypot(*s["velocity"])))
    for name, p in case["boundaries"].items():
        if p.get("velocity") is not None:
            speeds.append(float(np.hypot(*p["velocity"])))
        if hasattr(BOUNDARIES.get(name), "max_speed"):  # a prescribed motion's table
            speeds.append(BOUNDARIES[name].max_speed(p))
    return max(speeds)


def _ids_where(sim, mask: np.ndarray) -> list:
    """Up to five ids of owned particles where ``mask``, gathered from all ranks."""
    local = sim.particles.owned("id")[mask][:5].tolist()
    return [i for part in sim.comm.allgather(local) for i in part][:5]


class Checks:
    """The checks a case asks for, built once."""

    def __init__(self, case: dict):
        self.case = case
        c = case["checks"]
        self.l0 = case["particles"]["spacing"]
        self.max_courant = case["time"]["max_courant"]
        self.max_speed = None if c["max_speed"] is None else c["max_speed"] * reference_speed(case)
        self.max_pnd_ratio = c["max_pnd_ratio"]
        self.max_exits = c["max_exits"]
        self.solids = _solid_regions(case) if c["penetration"] else []

    def __call__(self, sim, info) -> None:
        self.finite(sim)
        self.courant(sim)
        if self.max_speed is not None:
            self.speed(sim)
        if self.max_pnd_ratio is not None:
            ratio = float(sim.comm.max(info.max_pnd_ratio))
            if ratio > self.max_pnd_ratio:
                raise Breach(sim, "pnd collapse", f"n*/n0 = {ratio:.3g} > checks.max_pnd_ratio = {self.max_pnd_ratio:g}")
        if self.solids:
            self.penetration(sim)
        if self.max_exits is not None:
            n = int(sim.comm.sum(info.exits))
            if n > self.max_exits:
                raise Breach(sim, "particles leaving the domain",
                             f"{n} fluid particles left the domain box in one step (> checks.max_exits = {self.max_exits})")

    def finite(self, sim) -> None:
        ps = sim.particles
        bad = ~np.isfinite(ps.owned("position")).all(axis=1) | ~np.isfinite(ps.owned("velocity")).all(axis=1)
        bad |= ~np.isfinite(ps.owned("pressure"))
        if sim.comm.any(bad.any()):
            n = int(sim.comm.sum(int(bad.sum())))
            raise Breach(sim, "non-finite values", f"{n} particles have non-finite position, velocity or pressure",
                         _ids_where(sim, bad))

    def courant(self, sim) -> None:
        """Stop when a particle crosses more than ``time.max_courant`` spacings in a
        step: the MPS step is not stable there, and the neighbour skin (which grows
        with the speed) would soon make the pair list quadratic in the particle count."""
        courant = sim.max_speed * sim.dt / self.l0
        if courant > self.max_courant:
            speed = sim.speeds()
            raise Breach(sim, "Courant number", f"{courant:.3g} > time.max_courant = {self.max_courant:g} "
                         f"(speed {sim.max_speed:.3g} m/s): velocity blow-up or Δt too large",
                         _ids_where(sim, speed >= sim.max_speed * (1 - 1e-12)))

    def speed(self, sim) -> None:
        if sim.max_speed > self.max_speed:
            speed = sim.speeds()
            raise Breach(sim, "velocity blow-up", f"speed {sim.max_speed:.3g} m/s > checks.max_speed × reference "
                         f"= {self.max_speed:.3g} m/s", _ids_where(sim, speed > self.max_speed))

    def penetration(self, sim) -> None:
        ps = sim.particles
        # Every solid's box, moved with its shape under prescribed motion (module
        # motion); one compiled pass over the particles (numpy's box tests made four
        # temporaries of the particles' size per box: 7 ms a step at 1e5).
        shifts = [_offset(sim, name) for _, _, name in self.solids]
        lo = np.array([b[0] + d for b, d in zip(self.solids, shifts)], dtype=np.float64).reshape(-1, 2)
        hi = np.array([b[1] + d for b, d in zip(self.solids, shifts)], dtype=np.float64).reshape(-1, 2)
        inside = kernels.inside_boxes(np.ascontiguousarray(ps.owned("position"), dtype=np.float64),
                                      ps.owned("kind") == FLUID, lo, hi)
        if sim.comm.any(inside.any()):
            n = int(sim.comm.sum(int(inside.sum())))
            raise Breach(sim, "particles through a wall or body",
                         f"{n} fluid particles inside a solid (past its first layer)", _ids_where(sim, inside))


def _offset(sim, name) -> np.ndarray | float:
    """How far a boundary component has moved the shape ``name`` by now (0 if none)."""
    for c in sim.boundaries:
        shift = c.offset(name, sim.time) if hasattr(c, "offset") else None
        if shift is not None:
            return shift
    return 0.0


def _solid_regions(case: dict) -> list:
    """Boxes (lo, hi, shape name) a fluid particle must not enter: the solid between the
    centre lines of the first and the last layer of each solid shape (for a wall box,
    its walls), so a fluid particle that touches a face (its centre ½ l0 outside the
    outer particles, where the collision model acts at 0.5 l0) is not inside.

    The top of an open wall box's walls is a face fluid can land on (splash over the
    dam break's far wall): its box ends at the top row's centre line, ½ l0 below the
    wall's top. With the box to the top face instead, a free-surface droplet (P = 0,
    so no pressure holds it off) falling onto the wall's top counted as inside the
    moment it touched (docs/results/dam_break.md: 3 of 4 jittered 6 mm runs stopped
    at 0.78–0.82 s so)."""
    l0, ratio = case["particles"]["spacing"], case["particles"]["radius_ratio"]
    half = 0.5 * l0
    boxes = []
    for s in case["geometry"]:
        if s["type"] in geometry.SOLIDS:
            lo, hi = geometry.face_box(s)
            boxes.append((lo + half, hi - half, s.get("name")))
        elif s["type"] == "wall_box":
            olo, ohi = geometry.outer_box(s, l0, ratio)
            olo, ohi = olo + half, ohi - half  # the outermost particles' centre lines
            ilo, ihi = np.array(s["min"]) - half, np.array(s["max"]) + half  # the first layer's
            top = ohi[1] if s["open_top"] else ihi[1]
            name = s.get("name")
            boxes.append((np.array([olo[0], olo[1]]), np.array([ilo[0], top]), name))  # left wall
            boxes.append((np.array([ihi[0], olo[1]]), np.array([ohi[0], top]), name))  # right wall
            boxes.append((np.array([olo[0], olo[1]]), np.array([ohi[0], ilo[1]]), name))  # floor
            if not s["open_top"]:
                boxes.append((np.array([olo[0], ihi[1]]), np.array([ohi[0], ohi[1]]), name))
    return boxes
