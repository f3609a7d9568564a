"""Reading a finished run: the still-water tank against hydrostatics (docs/checks.md),
and the drag coefficient's course in time.

``python -m mps_petsc.post.analysis hydrostatic OUTDIR`` prints one line per snapshot;
``python -m mps_petsc.post.analysis drag OUTDIR [INTERVAL]`` one line per interval (s),
then the window's mean with its 95 % batch-means interval and the shedding periods it covers;
``python -m mps_petsc.post.analysis body_pressure OUTDIR`` the pressure on each face of
the body, averaged over the snapshots in the drag window. Every function takes a run
(:func:`mps_petsc.load`) or its directory.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np

from ..forces import ring_normals
from ..particles import BODY, FLUID
from ..statistics import batch_means, shedding_periods
from .results import ResultsError, Run, load


def _as_run(run_or_dir) -> Run:
    return run_or_dir if isinstance(run_or_dir, Run) else load(run_or_dir)


@dataclass
class HydrostaticRow:
    time: float
    mean_rel_error: float  # mean bottom-row pressure / mean ρg(h − y) − 1
    max_rel_error: float  # max over bottom-row particles of |P − ρg(h − y)| / ρg(h − y)
    max_drift: float  # largest displacement from the initial position, in l0
    median_drift: float
    kinetic_energy: float  # mean ½|u|² of fluid particles, J/kg


def hydrostatic(run) -> list[HydrostaticRow]:
    """Pressure of the bottom row of fluid particles (those that started within l0 of
    the floor) against ρ g (h − y), h the depth of the first fluid block, and the drift
    of every fluid particle from where it started (along a periodic axis, to the
    nearest image); one row per snapshot after the first."""
    run = _as_run(run)
    case = run.case
    l0 = case["particles"]["spacing"]
    block = next(s for s in case["geometry"] if s["type"] == "fluid_block")
    floor, h = block["min"][1], block["max"][1] - block["min"][1]
    rho = case["physics"]["density"]
    g = float(np.hypot(*case["physics"]["gravity"]))
    fields = ("id", "kind", "position", "pressure", "velocity")
    first = run.snapshot(0, fields)
    fluid0 = first["kind"] == FLUID
    start = dict(zip(first["id"][fluid0], first["position"][fluid0]))
    bottom_ids = {i for i, x in start.items() if x[1] - floor < l0}
    domain = case.get("domain") or {}
    rows = []
    for k in range(1, len(run)):
        s = run.snapshot(k, fields)
        fl = s["kind"] == FLUID
        ids, x, p, u = s["id"][fl], s["position"][fl], s["pressure"][fl], s["velocity"][fl]
        x_start = np.array([start[i] for i in ids])
        d = x - x_start
        for a, periodic in enumerate(domain.get("periodic") or (False, False)):
            if periodic:  # a particle wrapped to the other end has not moved a period
                period = domain["max"][a] - domain["min"][a]
                d[:, a] -= period * np.round(d[:, a] / period)
        drift = np.hypot(*d.T) / l0
        bot = np.array([i in bottom_ids for i in ids])
        exact = rho * g * (h - (x[bot, 1] - floor))
        rows.append(HydrostaticRow(
            time=s.time,
            mean_rel_error=float(p[bot].mean() / exact.mean() - 1.0),
            max_rel_error=float(np.abs(p[bot] / exact - 1.0).max()),
            max_drift=float(drift.max()), median_drift=float(np.median(drift)),
            kinetic_energy=float(0.5 * (u**2).sum(axis=1).mean())))
    return rows


@dataclass
class DragRow:
    start: float
    end: float
    mean_cd: float  # mean of the sampled C_d over [start, end) ([start, end] for the last)
    std_cd: float  # its standard deviation over the samples: the step-to-step noise
    samples: int


def drag(run, interval: float = 0.1) -> tuple[list[DragRow], DragRow]:
    """C_d from diagnostics.csv (sampled every ``diagnostics.every`` steps) in
    intervals of ``interval`` seconds from the start of run.json's averaging window
    (the last one closed at the window's end, and shorter if the window is not a
    whole number of intervals), and over the whole window. The sampled mean differs
    from run.json's ``mean_cd``, which weights every step, by the sampling alone. A
    trend across the intervals says the window is not yet a steady state; the
    standard deviation, how noisy the force is from one sample to the next."""
    run = _as_run(run)
    if not (run.outdir / "run.json").is_file():
        raise ResultsError(f"{run.outdir}: no run.json")
    window = run.summary.get("cd_window") or [0.0, None]
    data = run.diagnostics
    if "cd" not in data or len(data["cd"]) == 0:
        raise ResultsError(f"{run.outdir}/diagnostics.csv has no cd column (no diagnostics.drag)")
    t, cd = data["time"], data["cd"].astype(float)
    lo = window[0]
    hi = window[1] if window[1] is not None else t.max() + 1e-12
    keep = (t >= lo - 1e-12) & (t <= hi + 1e-12)
    t, cd = t[keep], cd[keep]
    rows = []
    edges = list(np.arange(lo, hi - 1e-9, interval)) + [hi]  # the last interval may be shorter
    for k, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
        last = k == len(edges) - 2  # closed at the window's end, so no sample is left out
        m = (t >= a - 1e-12) & ((t <= b + 1e-12) if last else (t < b - 1e-12))
        if m.any():
            rows.append(DragRow(float(a), float(b), float(cd[m].mean()), float(cd[m].std()), int(m.sum())))
    whole = DragRow(float(lo), float(hi), float(cd.mean()) if cd.size else float("nan"),
                    float(cd.std()) if cd.size else float("nan"), int(cd.size))
    return rows, whole


@dataclass
class DragMean:
    """The window's mean C_d with its 95 % batch-means interval, and the shedding
    periods the window covers (mps_petsc/statistics.py)."""

    mean_cd: float
    half_width_95: float  # mean ± this is the 95 % interval (Student's t over the batches)
    batches: int
    periods: float  # window length / shedding period (from the lift, fy)
    period_s: float | None  # shedding period from the lift's crossings (s)
    period_spectrum_s: float | None  # from the lift's spectral peak (s)
    strouhal: float | None  # L / (period · |V|), from diagnostics.drag's length and velocity


def drag_mean(run, batches: int = 5, smooth: float | None = None) -> DragMean:
    """Mean C_d over run.json's window with a confidence interval from ``batches``
    batch means, and the number of shedding periods it covers, from the lift's
    (``fy``) spectrum in the band of Strouhal numbers 0.05–0.5 and its upward
    crossings with hysteresis after a moving average over ``smooth`` seconds (default
    a quarter of the spectral period; mps_petsc/statistics.py). The interval is trustworthy when each batch spans several periods
    (periods / batches ≳ 2): with fewer, the batch means are correlated and the
    interval too narrow; the numbers printed let the reader judge."""
    run = _as_run(run)
    window = run.summary.get("cd_window") or [0.0, None]
    data = run.diagnostics
    if "cd" not in data or len(data["cd"]) == 0:
        raise ResultsError(f"{run.outdir}/diagnostics.csv has no cd column (no diagnostics.drag)")
    t = data["time"]
    hi = window[1] if window[1] is not None else t.max() + 1e-12
    keep = (t >= window[0] - 1e-12) & (t <= hi + 1e-12)
    stats = batch_means(t[keep], data["cd"][keep].astype(float), batches)
    drag_case = (run.case.get("diagnostics") or {}).get("drag") or {}
    band = None
    if drag_case.get("length") and drag_case.get("velocity"):
        # Plausible shedding: St = f L / U in [0.05, 0.5] (a square's is 0.13, Lyn et al.
        # 1995); outside it the lift's power is particle noise or the window's drift.
        f_unit = float(np.hypot(*drag_case["velocity"])) / drag_case["length"]
        band = (0.05 * f_unit, 0.5 * f_unit)
    shed = shedding_periods(t[keep], data["fy"][keep].astype(float), smooth, band) if "fy" in data else {}
    period = shed.get("period_crossings") or shed.get("period_spectrum")
    strouhal = None
    if period and drag_case.get("length") and drag_case.get("velocity"):
        strouhal = drag_case["length"] / (period * float(np.hypot(*drag_case["velocity"])))
    return DragMean(stats["mean"], stats["half_width_95"], batches, shed.get("periods", 0.0),
                    shed.get("period_crossings"), shed.get("period_spectrum"), strouhal)


@dataclass
class FaceRow:
    face: str  # "upstream", "downstream", or the outward normal ("+y", "-y", ...)
    mean_cp: float  # mean over the snapshots of the face's mean C_p
    std_cp: float  # standard deviation over the snapshots of the face's mean C_p
    cd_share: float  # this face's contribution to C_d: −(l0/L) Σ_face C_p (n·V̂)
    fluid_cp: tuple  # mean C_p of the fluid in front of the face, rows 1, 2 (nan where none)


def body_pressure(run) -> tuple[list[FaceRow], int]:
    """The pressure on each face of the drag body, from the snapshots in particles.h5
    whose time is in the drag window (from ``diagnostics.drag.average_from``).

    Each particle of the body's outer ring stands for l0 of its face, a corner for
    l0 of each of its two faces (as ``drag.method: surface_pressure``, mps_petsc.forces).
    A face's pressure coefficient is taken against the undisturbed hydrostatic
    pressure, the level being the top of the first fluid block h:

        C_p = (P − ρ g (h − y)) / (½ ρ |V|²),

    so the upstream face's C_p holds both the stagnation pressure and the rise of the
    level upstream, and the downstream face's C_p the base pressure and the fall of
    the level behind. A face's share of C_d is −(l0/L) Σ_face C_p (n·V̂); opposite
    faces hold particles at the same heights, so the hydrostatic parts cancel and the
    shares sum to the snapshot's C_d by surface pressure.

    Beside each face, the mean C_p of the fluid in front of it, over the face's span
    (tangential offset within L/2 of the centre), in two rows: 0 < s ≤ l0 and
    l0 < s ≤ 2 l0, s the distance out from the face. A gradient whose pair force on
    the body reads the fluid's pressure as well as the ring's (pair reaction) sees
    these rows; a jump between the ring and row 1 is where the two drag measures part.

    A body that moves (``boundaries.prescribed_motion``, SPHERIC Test 6) is followed:
    its centre in a snapshot is the case's centre plus the displacement of the mean
    position of the body-kind particles since the first snapshot (a rigid motion
    without rotation moves every particle by the same vector).
    Returns the rows and the number of snapshots used."""
    run = _as_run(run)
    outdir, case = run.outdir, run.case
    drag_cfg = (case.get("diagnostics") or {}).get("drag")
    if not drag_cfg:
        raise ValueError(f"{outdir}: the case has no diagnostics.drag")
    body = next(s for s in case["geometry"] if s.get("name") == drag_cfg["body"])
    if body["type"] != "square_body":
        raise ValueError(f"{outdir}: body {drag_cfg['body']!r} is a {body['type']}, not a square_body")
    l0 = case["particles"]["spacing"]
    rho = case["physics"]["density"]
    g = float(np.hypot(*case["physics"]["gravity"]))
    h = next(s for s in case["geometry"] if s["type"] == "fluid_block")["max"][1]
    V = np.asarray(drag_cfg["velocity"], dtype=float)
    speed = float(np.hypot(*V))
    q, L = 0.5 * rho * speed**2, drag_cfg.get("length") or body["side"]
    t_from = drag_cfg.get("average_from") or 0.0
    faces = {}  # (axis, sign) -> per-snapshot (mean C_p, C_d share, fluid row 1, row 2)
    used = 0
    first = run.snapshot(0, ("kind", "position")) if len(run.times) else None
    start = first["position"][first["kind"] == BODY].mean(axis=0) if first is not None else None
    for k, t in enumerate(run.times):
        if t < t_from - 1e-12:
            continue
        s = run.snapshot(k, ("kind", "position", "pressure"))
        kind, x_all, p_all = s["kind"], s["position"], s["pressure"]
        cp_all = (p_all - rho * g * (h - x_all[:, 1])) / q
        b = kind == BODY
        centre = np.asarray(body["center"]) + (x_all[b].mean(axis=0) - start)  # follows a moving body
        x, cp = x_all[b], cp_all[b]
        normal = ring_normals(x - centre, body["side"], l0)
        d_fluid = x_all[kind == FLUID] - centre
        cp_fluid = cp_all[kind == FLUID]
        used += 1
        for axis in (0, 1):
            for sign in (1.0, -1.0):
                on = normal[:, axis] == sign
                share = -l0 * cp[on].sum() * sign * V[axis] / speed / L
                out = sign * d_fluid[:, axis] - body["side"] / 2  # distance out from the face
                span = np.abs(d_fluid[:, 1 - axis]) < body["side"] / 2
                rows_cp = [cp_fluid[span & (out > row * l0) & (out <= (row + 1) * l0)] for row in (0, 1)]
                faces.setdefault((axis, sign), []).append(
                    (cp[on].mean(), share, *(r.mean() if r.size else np.nan for r in rows_cp)))
    if not used:
        raise ValueError(f"{outdir}: no snapshot at t >= {t_from} s (the drag window)")
    rows = []
    for (axis, sign), v in faces.items():
        v = np.array(v)
        dot = sign * V[axis]
        name = "upstream" if dot < 0 else "downstream" if dot > 0 else ("+" if sign > 0 else "-") + "xy"[axis]
        with np.errstate(invalid="ignore"):  # a face with no fluid in front in any snapshot
            fluid = tuple(float(np.nanmean(v[:, c])) if np.isfinite(v[:, c]).any() else float("nan")
                          for c in (2, 3))
        rows.append(FaceRow(name, float(v[:, 0].mean()), float(v[:, 0].std()), float(v[:, 1].mean()), fluid))
    return rows, used


USAGE = ("usage: python -m mps_petsc.post.analysis hydrostatic OUTDIR | drag OUTDIR [INTERVAL_S]"
         " | body_pressure OUTDIR\n")


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) >= 2 and argv[0] == "drag" and len(argv) <= 3:
        try:
            interval = float(argv[2]) if len(argv) == 3 else 0.1
            if not interval > 0:
                raise ValueError(f"the interval must be positive, got {argv[2]}")
            rows, whole = drag(argv[1], interval)
        except (OSError, ValueError) as e:
            sys.stderr.write(f"mps_petsc.post.analysis: error: {e}\n")
            return 2
        print("| t (s) | mean C_d | std of C_d | samples |")
        print("|---|---|---|---|")
        for r in rows + [whole]:
            print(f"| {r.start:.2f}–{r.end:.2f} | {r.mean_cd:.3f} | {r.std_cd:.3f} | {r.samples} |")
        try:
            m = drag_mean(argv[1])
        except ValueError as e:  # too few samples for the batches
            print(f"no interval: {e}")
            return 0
        head = f"mean C_d {m.mean_cd:.3f} ± {m.half_width_95:.3f} (95 %, {m.batches} batch means); "
        if m.period_s is None and m.period_spectrum_s is None:
            print(head + "no shedding period found at St 0.05–0.5 (a window shorter than two such "
                  "periods holds none; the interval then rests on the batches alone)")
            return 0
        period = "none found" if m.period_s is None else f"{m.period_s:.3g} s"
        st = "" if m.strouhal is None else f", St = {m.strouhal:.3f}"
        print(head + f"shedding period {period} (spectrum {m.period_spectrum_s or float('nan'):.3g} s){st}; "
              f"the window covers {m.periods:.1f} periods")
        return 0
    if len(argv) == 2 and argv[0] == "body_pressure":
        try:
            rows, used = body_pressure(argv[1])
        except (OSError, ValueError) as e:
            sys.stderr.write(f"mps_petsc.post.analysis: error: {e}\n")
            return 2
        print(f"{used} snapshots; C_p against the undisturbed hydrostatic pressure")
        print("| face | mean C_p (ring) | std of C_p | share of C_d | fluid C_p, row 1 | row 2 |")
        print("|---|---|---|---|---|---|")
        for r in rows:
            print(f"| {r.face} | {r.mean_cp:+.3f} | {r.std_cp:.3f} | {r.cd_share:+.3f} | "
                  f"{r.fluid_cp[0]:+.3f} | {r.fluid_cp[1]:+.3f} |")
        print(f"| all | | | {sum(r.cd_share for r in rows):+.3f} | | |")
        return 0
    if len(argv) != 2 or argv[0] != "hydrostatic":
        sys.stderr.write(USAGE)
        return 2
    print("| t (s) | bottom P mean rel. error | max rel. error | max drift (l0) | median drift (l0) | KE (J/kg) |")
    print("|---|---|---|---|---|---|")
    for r in hydrostatic(argv[1]):
        print(f"| {r.time:.2f} | {r.mean_rel_error:+.4f} | {r.max_rel_error:.4f} | {r.max_drift:.3f} | "
              f"{r.median_drift:.3f} | {r.kinetic_energy:.2e} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
