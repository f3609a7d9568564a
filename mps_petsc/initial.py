"""Initial fields given by formula (case key ``initial``), registry by name (issue 16).

``initial: {velocity: NAME, params: {...}}`` sets the velocity of every fluid particle
at t = 0 from ``VELOCITIES[NAME](position, **params)``; ``none`` (the default) keeps
the shapes' own (``fluid_block.velocity``). Applied once, when the particles are
generated: a restart reads the velocities of its checkpoint.

- ``taylor_green``: the decaying Taylor–Green vortex at t = 0 (Taylor & Green, Proc.
  R. Soc. A 158 (1937) 499; the periodic form of docs/lsmps.md),
  u = −U cos(2πx/L) sin(2πy/L), v = U sin(2πx/L) cos(2πy/L), divergence-free; its
  exact solution at time t is this times e^{−bt}, b = 8π²ν/L², with
  P = −(ρU²/4) e^{−2bt} (cos 4πx/L + cos 4πy/L) (:func:`taylor_green_exact`).

``particles.jitter: a`` (spacings, default 0) moves each fluid particle's start
position by an offset uniform in [−a, a]·l0 per coordinate (:func:`jitter`). The
offset is a hash of (``particles.seed``, id, coordinate), not a draw from a stream, so
that a particle gets the same offset on any rank count and in any order: an ensemble
member is one run, whatever the decomposition (issue 19, survival as an ensemble).
"""

from __future__ import annotations

import numpy as np

from .errors import CaseError


def taylor_green(position: np.ndarray, U: float = 1.0, L: float = 1.0, origin=(0.0, 0.0)) -> np.ndarray:
    """Taylor–Green velocity at t = 0 (module docstring), (n, 2)."""
    k = 2.0 * np.pi / L
    x, y = position[:, 0] - origin[0], position[:, 1] - origin[1]
    return np.stack([-U * np.cos(k * x) * np.sin(k * y), U * np.sin(k * x) * np.cos(k * y)], axis=1)


def taylor_green_exact(position: np.ndarray, t: float, nu: float, rho: float, U: float = 1.0, L: float = 1.0,
                       origin=(0.0, 0.0)):
    """(u (n, 2), P (n,)) of the decaying vortex at time t (module docstring)."""
    b = 8.0 * np.pi**2 * nu / L**2
    u = taylor_green(position, U, L, origin) * np.exp(-b * t)
    k = 4.0 * np.pi / L
    x, y = position[:, 0] - origin[0], position[:, 1] - origin[1]
    p = -rho * U**2 / 4.0 * np.exp(-2.0 * b * t) * (np.cos(k * x) + np.cos(k * y))
    return u, p


_MASK64 = np.uint64(0xFFFFFFFFFFFFFFFF)


def _splitmix64(x: np.ndarray) -> np.ndarray:
    """SplitMix64's finaliser (Steele, Lea & Flood, OOPSLA 2014), on uint64 arrays:
    consecutive inputs give statistically independent 64-bit outputs."""
    with np.errstate(over="ignore"):
        x = (x + np.uint64(0x9E3779B97F4A7C15)) & _MASK64
        x = ((x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)) & _MASK64
        x = ((x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)) & _MASK64
        return x ^ (x >> np.uint64(31))


def jitter(ids: np.ndarray, seed: int, amplitude: float) -> np.ndarray:
    """Offsets (n, 2) uniform in [−amplitude, amplitude], a function of (seed, id,
    coordinate) only (module docstring)."""
    ids = np.asarray(ids, dtype=np.int64).astype(np.uint64)
    base = _splitmix64(np.full(1, np.uint64(seed % 2**64)))[0]
    key = np.stack([2 * ids, 2 * ids + np.uint64(1)], axis=1) ^ base
    u = (_splitmix64(key) >> np.uint64(11)).astype(np.float64) * 2.0**-53  # [0, 1)
    return amplitude * (2.0 * u - 1.0)


VELOCITIES = {"none": None, "taylor_green": taylor_green}
PARAMS = {"taylor_green": ("U", "L", "origin")}


def check(case: dict, src: str) -> None:
    """Unknown parameters of ``initial.params`` are one-line errors."""
    name, params = case["initial"]["velocity"], case["initial"]["params"]
    allowed = PARAMS.get(name, ())
    for k in params:
        if k not in allowed:
            raise CaseError(src, f"initial.params.{k}", f"unknown parameter for initial velocity {name!r}"
                            + (f"; choose from {', '.join(allowed)}" if allowed else ""))


def apply(case: dict, ps, fluid_kind: int) -> None:
    """Set the fluid's velocities of ``ps`` (owned) from the case's ``initial``, and
    jitter the fluid's positions by ``particles.jitter`` (module docstring)."""
    fluid = ps.owned("kind") == fluid_kind
    p = case["particles"]
    if p["jitter"] > 0.0:
        ps["position"][: ps.n_own][fluid] += jitter(ps.owned("id")[fluid], p["seed"], p["jitter"] * p["spacing"])
    fn = VELOCITIES[case["initial"]["velocity"]]
    if fn is None:
        return
    ps["velocity"][: ps.n_own][fluid] = fn(ps.owned("position")[fluid], **case["initial"]["params"])
