"""Issue 16's dam-break figures in one table: both schemes at l0 = 12, 6, 3, 1.5 mm, the
front against the grid solver's band, the successive differences, the far wall's
pressure noise and the wall time (docs/results/dam_break_band.md).

    python run_scripts/dam_break_band.py --run OUTDIR [NAME ...] [--ranks N]   # the runs (1 rank unless --ranks, one at a time), then the table
    python run_scripts/dam_break_band.py OUTDIR [OUTDIR ...] [--figure PNG]   # the table (and the error-against-wall-time picture) of the runs in those folders
    python run_scripts/dam_break_band.py OUTDIR ... --ensemble-figure RULE PNG   # and one rule's mean fronts over its starts (e.g. supcfl)

Runs (``cases/dam_break.yaml``, to t = 0.6 s, one pressure probe, diagnostics every step):

- ``original_*``: the case as shipped (original MPS, adaptive Δt at Courant 0.15, its cap
  1e-3 s · l0 / 12 mm), as run_scripts/dam_break_wall_pressure.py runs it;
- ``lsmps_*``: the preset with the centroid surface test and β = 0.8 (``SURFACE``, the rule
  of docs/results/lsmps_dam_break.md), at the fixed Δt = 1e-3 s · l0 / 12 mm (``time.cfl=null``);
- ``cone_*``: the same with the cone test (``CONE``: ``scheme.free_surface.cone=true``), and
  jittered starts of it (``_seedS``); ``conecfl_*`` the same at the case's Courant 0.15;
  ``gain_*``, ``gaincfl_*``: those with the row-gain bound too (``scheme.row_gain_max=2``);
  ``rcondcfl_*``: ``gaincfl_*`` with ``scheme.surface_gradient_rcond=1e-3``; ``supcfl_*``:
  ``rcondcfl_*`` with ``scheme.wall_velocity_support=0.25``; ``srcwall_*``: ``rcondcfl_*`` with
  ``scheme.wall_normal_velocity=none scheme.wall_divergence=normal`` (the wall's normal
  velocity in the source, not in the wall rows' pressure); ``srcwall07_*``: those with
  ``scheme.collision.solid_distance=0.7``; ``gapcfl_*``: ``supcfl_*`` with
  ``scheme.wall_normal_velocity=gap`` (the wall term holds only the approach that would close
  a fluid particle's gap to the wall within the step); ``nearcfl_*``: with
  ``scheme.wall_normal_velocity=near`` (the term for the first fluid row over the wall only);
  1.5 mm to t = 0.4 s.

The reference (/work/shared/reference/README.md): interFoam at a/96 cells, its front at the
water fractions 0.1, 0.5 and 0.9. The α = 0.1 front is converged to ≈ 0.005 in Z between
grids; the α = 0.5 front trails it by a distance set by the cell size. "The band between
them is the reference's own uncertainty": a front inside [Z(α=0.5), Z(α=0.1)] is as close as
the reference can tell. ``band`` scores the distance outside that band,
d = max(0, Z_0.5 − Z, Z − Z_0.1); ``band 0.9`` the same for the wider [Z(α=0.9), Z(α=0.1)]. The band is 0.006–0.011 wide in Z
over the window. The mean of Z − Z(α=0.1) says whether a front runs ahead (+) or behind.

Columns: every RMS is over the reference's times with T = t·sqrt(2g/a) in [0.3, 3] (issue 16's
window), the model's Z = x/a (``front_x``, the furthest fluid particle) interpolated there; a
run that stopped before T = 3 is scored up to its end, and that is said in the table. The
successive difference: RMS over the same window of Z(l0) − Z(2 l0), same scheme. The far wall
(probe ``far_wall`` of dam_break_wall_pressure.py: the wall's first layer at y = 0.016 m):
over t_i + 0.05 s … 0.6 s (t_i: the front first at Z >= 3.95) the mean and the noise, the
standard deviation of p − p̄₅ (p̄₅ the 5 ms moving mean), and the median of |p − p̄₅|
(the largest 5 % of the samples carry about half of the variance). Wall time: run.json's
``wall_s`` (to the run's end), and the time to t = 0.35 s (past the window's end, t = 0.314 s)
from diagnostics.csv's ``wall_s``, or to the run's stop if earlier: the one the picture
compares, since the runs end at different times.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np

from launch import ROOT, mpirun, tree_env
from dam_break_wall_pressure import moving_mean, probe

REFERENCE = "/work/shared/reference/dam_break_interfoam_front.csv"
A, G, END = 0.216, 9.81, 0.6
WINDOW = (0.3, 3.0)
SCORED_TO = 0.35  # s: the wall time compared is the time to here (past T = 3, t = 0.314 s), or to a run's stop
SURFACE = ["scheme.preset=lsmps", "scheme.free_surface.centroid=0.2", "scheme.free_surface.beta=0.8"]
SPACINGS = (0.012, 0.006, 0.003, 0.0015)
RUNS = {}  # name: (scheme, l0, overrides)
for l0 in SPACINGS:
    dt = f"time.dt={1e-3 * l0 / 0.012:g}"
    RUNS[f"original_{l0 * 1e3:g}"] = ("original", l0, [dt])
    RUNS[f"lsmps_{l0 * 1e3:g}"] = ("lsmps", l0, [*SURFACE, dt, "time.cfl=null"])
# the finest spacing again from a jittered start (1e-6 l0, as docs/results/lsmps_dam_break.md's
# seeds), to the reference's end only: how far round-off alone moves the finest front
for seed in (1, 2):
    RUNS[f"lsmps_1.5_seed{seed}"] = ("lsmps, jittered start", 0.0015, [*SURFACE, "time.dt=0.000125", "time.cfl=null",
                                                               "particles.jitter=1e-6", f"particles.seed={seed}",
                                                               "time.end=0.35"])
# the surface rule with the cone test (scheme.free_surface.cone, timestep.cone_occupied): the
# centroid test no longer marks the compressed cluster at the far wall's corner P = 0
CONE = [*SURFACE, "scheme.free_surface.cone=true"]
GAIN = "scheme.row_gain_max=2"
RCOND = "scheme.surface_gradient_rcond=1e-3"
SUPPORT = "scheme.wall_velocity_support=0.25"
WALL_SOURCE = ["scheme.wall_normal_velocity=none", "scheme.wall_divergence=normal"]
# (1.5 mm to 0.4 s only, past the impact: to 0.6 s takes about an hour on 2 ranks). ``conecfl_*``:
# the same with the case's own Δt rule (Courant 0.15, Δt at most 1e-3 s · l0 / 12 mm), as the
# original runs: at the fixed Δt the jet up the far wall runs at Courant ≈ 0.5 (5.8 m/s), where
# the cone runs' 1.5 mm start stopped
for prefix, label, rule, spacings, seeds in (
        ("cone", "lsmps, cone test", ["time.cfl=null"], SPACINGS, {0.006: (1, 2, 3, 4), 0.003: (1, 2), 0.0015: (1, 2)}),
        ("conecfl", "lsmps, cone test, Courant 0.15", [], (0.003, 0.0015), {0.003: (1, 2), 0.0015: (1, 2)}),
        # ... and the row-gain bound (scheme.row_gain_max, lsmps.positive_rows): conecfl_3 blew
        # up from a row of gain 2.86 (the lattice's rows: 1)
        ("gain", "lsmps, cone test, row gain <= 2", ["time.cfl=null", GAIN], SPACINGS, {0.006: (1, 2), 0.003: (1,)}),
        ("gaincfl", "lsmps, cone test, row gain <= 2, Courant 0.15", [GAIN], (0.003, 0.0015), {0.003: (1,)}),
        # ... and no first-order surface gradient where its 2 x 2 fit is ill-conditioned
        # (scheme.surface_gradient_rcond): both 1.5 mm Courant-0.15 runs blew up from one
        ("rcondcfl", "lsmps, cone test, row gain <= 2, surface rcond >= 1e-3, Courant 0.15", [GAIN, RCOND],
         (0.003, 0.0015), {0.003: (1,)}),
        # ... and the wall rows' normal-velocity term weighted by a full support (scheme.
        # wall_velocity_support): a wall row reached by one splash particle held it at 5.3e5 Pa
        ("supcfl", "lsmps, cone test, row gain <= 2, surface rcond >= 1e-3, wall support 0.25, Courant 0.15",
         [GAIN, RCOND, SUPPORT], SPACINGS, {0.012: (1, 2, 3), 0.006: (1, 2, 3), 0.003: (1, 2, 3), 0.0015: (1, 2)}),
        # ... with no normal-velocity term in the wall rows and the wall's normal velocity in
        # the source instead (the square's choice): the term held the floor's first fluid row
        # near rest under the surge and lifted its nose off the floor (run_scripts/dam_break_tip.py)
        ("srcwall", "lsmps, cone test, row gain <= 2, surface rcond >= 1e-3, wall velocity in the source, Courant 0.15",
         [GAIN, RCOND, *WALL_SOURCE], SPACINGS, {0.012: (1, 2, 3), 0.006: (1, 2, 3), 0.003: (1,)}),
        # ... with the collision model's wall distance of the shipped case and the square's
        # runs (0.7 l0): srcwall_3 stopped on a particle through the back wall at 0.239 s
        ("srcwall07", "lsmps, cone test, row gain <= 2, surface rcond >= 1e-3, wall velocity in the source, "
         "solid distance 0.7, Courant 0.15", [GAIN, RCOND, *WALL_SOURCE, "scheme.collision.solid_distance=0.7"],
         (0.012, 0.006, 0.003), {}),
        # ... with the support rule's wall term reading only the approach speed that would close
        # a fluid particle's gap to the wall (less l0/2) within the step (wall_normal_velocity:
        # gap): the full term asks fluid 3 l0 from the floor to stop within one step
        ("gapcfl", "lsmps, cone test, row gain <= 2, surface rcond >= 1e-3, wall support 0.25, gap wall term, "
         "Courant 0.15", [GAIN, RCOND, SUPPORT, "scheme.wall_normal_velocity=gap"], SPACINGS,
         {0.012: (1, 2, 3), 0.006: (1, 2, 3), 0.003: (1, 2, 3), 0.0015: (1, 2)}),
        # ... with the full term for the first fluid row over the wall only (within 1.5 l0 of the
        # wall particle: wall_normal_velocity: near), the rows above it read no more
        ("nearcfl", "lsmps, cone test, row gain <= 2, surface rcond >= 1e-3, wall support 0.25, first-row wall term, "
         "Courant 0.15", [GAIN, RCOND, SUPPORT, "scheme.wall_normal_velocity=near"], SPACINGS,
         {0.012: (1, 2), 0.006: (1, 2), 0.003: (1, 2), 0.0015: (1,)})):
    for l0 in spacings:
        common = [*CONE, f"time.dt={1e-3 * l0 / 0.012:g}", *rule, *(["time.end=0.4"] if l0 < 0.002 else [])]
        RUNS[f"{prefix}_{l0 * 1e3:g}"] = (label, l0, common)
        for seed in seeds.get(l0, ()):
            RUNS[f"{prefix}_{l0 * 1e3:g}_seed{seed}"] = (f"{label}, jittered start", l0,
                                                         [*common, "particles.jitter=1e-6", f"particles.seed={seed}"])
# coarse to fine, so a run cut short by the session's end is the finest
ORDER = sorted(RUNS, key=lambda n: -RUNS[n][1])


def run_all(outdir: str, names=(), ranks: int = 1) -> None:
    env = tree_env(ROOT)
    for name in ORDER:
        if names and name not in names:
            continue
        _, l0, extra = RUNS[name]
        cmd = [*(mpirun(ranks) if ranks > 1 else []), sys.executable, "-m", "mps_petsc", "cases/dam_break.yaml", f"particles.spacing={l0}",
               f"time.end={END}", "diagnostics.every=1", "output.every=0.05", probe(l0),
               f"output.dir={os.path.join(outdir, name)}", *extra]  # extra last: a run's own end wins
        print(" ".join(cmd), flush=True)
        subprocess.run(cmd, cwd=ROOT, check=False, stdout=subprocess.DEVNULL, stdin=subprocess.DEVNULL, env=env)


def reference():
    d = np.genfromtxt(REFERENCE, delimiter=",", names=True)
    keep = (d["T"] >= WINDOW[0]) & (d["T"] <= WINDOW[1])
    return d["T"][keep], d["Z"][keep], d["Z_alpha01"][keep], d["Z_alpha09"][keep]


def front(run):
    d = run.diagnostics
    t, x = np.asarray(d["time"], float), np.asarray(d["front_x"], float)
    return t * math.sqrt(2 * G / A), x / A


def scores(T, Z, ref):
    """RMS against α = 0.1, 0.5, 0.9, and outside the two bands, over the window's
    reference times the run covers; and the T the scoring reached."""
    Tr, Z5, Z1, Z9 = ref
    keep = Tr <= T[-1]
    if not keep.any():
        return {}, math.nan
    z = np.interp(Tr[keep], T, Z)
    rms = lambda e: float(np.sqrt(np.mean(e * e)))  # noqa: E731
    out = {"a01": rms(z - Z1[keep]), "a05": rms(z - Z5[keep]), "a09": rms(z - Z9[keep]),
           "band": rms(np.maximum(0.0, np.maximum(Z5[keep] - z, z - Z1[keep]))),
           "band09": rms(np.maximum(0.0, np.maximum(Z9[keep] - z, z - Z1[keep]))),
           "bias": float(np.mean(z - Z1[keep]))}
    return out, float(Tr[keep][-1])


def wall_noise(run, T, Z):
    d = run.diagnostics
    hit = np.nonzero(Z >= 3.95)[0]
    if not len(hit) or "p_far_wall" not in d:  # no impact, or a run made without the probe
        return math.nan, math.nan, math.nan, 0
    t, p = np.asarray(d["time"], float), np.asarray(d["p_far_wall"], float)
    ti = t[hit[0]]
    ok = np.isfinite(p)
    tt, pp = t[ok], p[ok]
    w = (tt >= ti + 0.05) & (tt <= END)
    if w.sum() < 2:
        return math.nan, math.nan, math.nan, int(w.sum())
    res = pp[w] - moving_mean(tt, pp, 0.005)[w]
    return float(pp[w].mean()), float(res.std()), float(np.median(np.abs(res))), int(w.sum())


def collect(outdirs):
    """The runs of ORDER found in ``outdirs`` (a name in an earlier folder wins)."""
    from mps_petsc.post.results import load

    ref, rows = reference(), {}
    for name in ORDER:
        found = [os.path.join(d, name) for d in outdirs if os.path.exists(os.path.join(d, name, "diagnostics.csv"))]
        if not found:
            continue
        path = found[0]
        run = load(path)
        T, Z = front(run)
        s, T_end = scores(T, Z, ref)
        d = run.diagnostics
        t, w = np.asarray(d["time"], float), np.asarray(d["wall_s"], float)
        upto = t <= SCORED_TO + 1e-9
        wall = float(w[upto][-1]) if upto.any() else math.nan
        rows[name] = dict(run=run, T=T, Z=Z, scores=s, T_end=T_end, noise=wall_noise(run, T, Z), wall=wall)
    return ref, rows


def report(outdirs, figure: str | None = None, ensemble_figure=None) -> None:
    from mps_petsc.post.plot import front_error

    ref, rows = collect(outdirs)
    print("| run | l0 (mm) | particles | reached (s) | status | steps | wall s | wall s to 0.35 s | scored to T | "
          "RMS vs α=0.1 | α=0.5 | α=0.9 | outside band [0.5, 0.1] | outside [0.9, 0.1] | "
          "mean Z − Z(α=0.1) | step to 2 l0 | Martin & Moyce raw / T−0.175 | far wall: mean, noise, median abs. deviation (Pa, samples) |")
    print("|" + "---|" * 18)
    for name in ORDER:
        if name not in rows:
            continue
        r, (scheme, l0, _) = rows[name], RUNS[name]
        summary, s = r["run"].summary, r["scores"]
        status = summary.get("status", "?")
        fail = summary.get("failure") or {}
        if fail:
            status += f" ({fail.get('quantity')})"
        coarse = f"{name.split('_')[0]}_{2 * l0 * 1e3:g}"  # the unjittered run at 2 l0, same rule
        step = "–"
        if coarse in rows and "seed" not in name:
            Tr = ref[0][ref[0] <= min(r["T"][-1], rows[coarse]["T"][-1])]
            if len(Tr):
                e = np.interp(Tr, r["T"], r["Z"]) - np.interp(Tr, rows[coarse]["T"], rows[coarse]["Z"])
                step = f"{math.sqrt(float(np.mean(e * e))):.4f}"
        t = r["T"] / math.sqrt(2 * G / A)
        xf = r["Z"] * A
        mm = f"{front_error(t, xf, A, [0.0, -G]):.3f} / {front_error(t, xf, A, [0.0, -G], shift=-0.175):.3f}"
        pm, noise, med, n = r["noise"]
        cells = [f"{s[k]:.4f}" if k in s else "–" for k in ("a01", "a05", "a09", "band", "band09")]
        cells.append(f"{s['bias']:+.4f}" if "bias" in s else "–")
        print(f"| {name} | {l0 * 1e3:g} | {summary.get('n_particles', '?')} | {t[-1]:.4g} | {status} | "
              f"{summary.get('steps', '?')} | {summary.get('wall_s', math.nan):.0f} | {r['wall']:.0f} | {r['T_end']:.3g} | "
              + " | ".join(cells) + f" | {step} | {mm} | {pm:.0f}, {noise:.0f}, {med:.0f} ({n}) |")
    means = ensemble_report(ref, rows)
    if figure:
        plot(rows, figure)
    if ensemble_figure:
        plot_ensembles(ref, means, *ensemble_figure)


def ensembles(rows):
    """The runs grouped by rule and spacing: ``{(prefix, l0): [names]}``, the unjittered
    start and its jittered ones (``prefix_L0`` and ``prefix_L0_seedS``), groups of two or more."""
    groups = {}
    for name in ORDER:
        if name in rows:
            base = name.split("_seed")[0]
            groups.setdefault((base.rsplit("_", 1)[0], RUNS[name][1]), []).append(name)
    return {k: v for k, v in groups.items() if len(v) >= 2}


def ensemble_report(ref, rows) -> dict:
    """Round-off moves a fine front by more than the target (the jittered starts), so the
    front of one start is one sample: per rule and spacing, the starts' scores (mean, sample
    std), their mean front Z̄(T) against the band, the scatter between starts (RMS over the
    window of the starts' std of Z) and the step of Z̄ to the same rule's Z̄ at 2 l0. Each
    group is scored over the reference times every one of its starts reached. Returns each
    group's mean front for the picture: {(prefix, l0): (T, Z̄, std, starts)}."""
    groups = ensembles(rows)
    if not groups:
        return {}
    Tr = ref[0]
    print()
    print("| rule | l0 (mm) | starts | scored to T | outside band, each start | mean ± std | mean front Z̄: outside band | "
          "Z̄ − Z(α=0.1), mean | scatter between starts | step of Z̄ to 2 l0 |")
    print("|" + "---|" * 10)
    means = {}
    for (prefix, l0), names in sorted(groups.items(), key=lambda kv: (kv[0][0], -kv[0][1])):
        keep = Tr <= min(rows[n]["T"][-1] for n in names)
        if not keep.any():
            continue
        T = Tr[keep]
        z = np.array([np.interp(T, rows[n]["T"], rows[n]["Z"]) for n in names])
        zbar = z.mean(axis=0)
        means[(prefix, l0)] = (T, zbar, z.std(axis=0, ddof=1), len(names))
        sub = tuple(a[keep] for a in ref)
        s, _ = scores(T, zbar, sub)
        each = [scores(T, zi, sub)[0]["band"] for zi in z]
        scatter = math.sqrt(float(np.mean(z.std(axis=0, ddof=1) ** 2)))
        step = "–"
        if (prefix, 2 * l0) in means:
            Tc, zc = means[(prefix, 2 * l0)][:2]
            Tcom = T[T <= Tc[-1]]
            e = np.interp(Tcom, T, zbar) - np.interp(Tcom, Tc, zc)
            step = f"{math.sqrt(float(np.mean(e * e))):.4f}"
        print(f"| {prefix} | {l0 * 1e3:g} | {len(names)} | {T[-1]:.3g} | {', '.join(f'{b:.4f}' for b in each)} | "
              f"{np.mean(each):.4f} ± {np.std(each, ddof=1):.4f} | {s['band']:.4f} | {s['bias']:+.4f} | {scatter:.4f} | {step} |")
    return means


def plot_ensembles(ref, means, prefix: str, figure: str) -> None:
    """Z̄ − Z(α = 0.1) against T for one rule's spacings, ± the starts' std shaded, over
    the reference's band [Z(α=0.5) − Z(α=0.1), 0]."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    Tr, Z5, Z1 = ref[0], ref[1], ref[2]
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    ax.fill_between(Tr, Z5 - Z1, 0.0, color="0.8", label="interFoam band [α = 0.5, α = 0.1]")
    for (p, l0), (T, zbar, std, n) in sorted(means.items(), key=lambda kv: -kv[0][1]):
        if p != prefix:
            continue
        z1 = np.interp(T, Tr, Z1)
        line, = ax.plot(T, zbar - z1, label=f"{l0 * 1e3:g} mm, mean of {n} starts")
        ax.fill_between(T, zbar - z1 - std, zbar - z1 + std, color=line.get_color(), alpha=0.2, lw=0)
    ax.set_xlabel("T = t (2g/a)^1/2")
    ax.set_ylabel("Z − Z(α = 0.1)")
    ax.set_title(f"Dam-break front, {prefix}: mean over starts ± std")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(figure, dpi=120)
    print(f"wrote {figure}")


def plot(rows, figure: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for scheme, marker in (("original", "o"), ("lsmps", "s"), ("lsmps, cone test", "^")):
        names = [n for n in ORDER if RUNS[n][0] == scheme and n in rows and "a01" in rows[n]["scores"]]
        w = [rows[n]["wall"] for n in names]
        for key, style, label in (("a01", "-", "vs α = 0.1"), ("band", "--", "outside the band")):
            e = [rows[n]["scores"][key] for n in names]
            ax.loglog(w, e, style, marker=marker, label=f"{scheme}, {label}")
        for n, wi, ei in zip(names, w, [rows[n]["scores"]["a01"] for n in names]):
            ax.annotate(f"{RUNS[n][1] * 1e3:g} mm", (wi, ei), textcoords="offset points", xytext=(4, 4), fontsize=7)
    for scheme, color in (("lsmps, jittered start", "C3"), ("lsmps, cone test, jittered start", "C5")):
        jittered = [n for n in ORDER if RUNS[n][0] == scheme and n in rows and "band" in rows[n]["scores"]]
        if jittered:  # the round-off scatter, beside the lines
            ax.loglog([rows[n]["wall"] for n in jittered], [rows[n]["scores"]["band"] for n in jittered], "x",
                      color=color, ms=8, label=f"{scheme}, outside the band")
    ax.axhline(0.01, color="0.5", lw=0.8, ls=":")
    ax.set_xlabel(f"wall time to t = {SCORED_TO:g} s (s, 1 rank)")
    ax.set_ylabel("RMS of Z over T 0.3–3")
    ax.set_title("Dam break: front error against the interFoam reference")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(figure, dpi=120)
    print(f"wrote {figure}")


if __name__ == "__main__":
    args = sys.argv[1:]
    fig = None
    if "--figure" in args:
        i = args.index("--figure")
        fig = args[i + 1]
        del args[i:i + 2]
    ens = None
    if "--ensemble-figure" in args:  # --ensemble-figure RULE PNG
        i = args.index("--ensemble-figure")
        ens = (args[i + 1], args[i + 2])
        del args[i:i + 3]
    ranks = 1
    if "--ranks" in args:
        i = args.index("--ranks")
        ranks = int(args[i + 1])
        del args[i:i + 2]
    if args and args[0] == "--run":
        run_all(args[1], args[2:], ranks)
        args = [args[1]]
    report(args, fig, ens)
