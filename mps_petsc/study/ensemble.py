"""Ensembles of a study (:mod:`mps_petsc.study`): one run repeated under small stated
perturbations, and what the repeats say together (issue 19, survival as an ensemble).

A single run of a chaotic flow (the square's wake) is one sample: whether it survives
to the end time, and its mean C_d, change when anything below the discretisation's
error changes. A study file's ``ensemble`` key (top level or per group) turns each run
of the matrix into ``members`` runs::

    ensemble:
      members: 8          # runs per cell of the matrix
      jitter: 1.0e-6      # particles.jitter of every member (spacings; 0: none)
      seed: 1             # member k gets particles.seed = seed + k
      ksp_rtol: [1.0e-8, 1.0e-9]   # optional: member k runs with -ppe_ksp_rtol ksp_rtol[k % len]

At least one perturbation must be given (identical members are one run repeated).
Member k's directory is the run's with ``__m<k>`` appended. After every run the study
rewrites ``ensemble.md`` and ``ensemble.csv`` in its output directory, one line per
cell (group, case, variant, solver, ranks):

- ``members``, ``survived`` (status ``finished``), their fraction;
- the failure times (run.json ``time`` of each member that stopped) and what stopped
  them, by the quantity the check named (``velocity blow-up``, ``pnd collapse``, ...),
  each with its count;
- C_d over the case's averaging window (run.json ``mean_cd``: ``average_from`` to
  ``average_to`` or the end) and over every diagnostics row after step 0 (``cd``
  column), each as mean ± sample standard deviation and [min, max] over the members
  that survived, and the same over all members (each over the part it ran);

and ``ensemble_cd.png``: every member's C_d(t), one panel per cell, each failure a
black x at its time.
"""

from __future__ import annotations

import csv
import math
import re
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

from ..errors import CaseError
from .atomic import write_atomically

KEYS = ("members", "jitter", "seed", "ksp_rtol")
NAN = float("nan")


def parse(src: str, key: str, value) -> dict | None:
    """The checked ``ensemble`` mapping (None where absent); CaseError naming the key."""
    if value is None:
        return None
    if not isinstance(value, dict):
        raise CaseError(src, key, f"expected a mapping with members, jitter, seed, ksp_rtol, got {value!r}")
    for k in value:
        if k not in KEYS:
            raise CaseError(src, f"{key}.{k}", f"unknown key; allowed: {', '.join(KEYS)}")
    n = value.get("members")
    if isinstance(n, bool) or not isinstance(n, int) or n < 2:
        raise CaseError(src, f"{key}.members", f"expected an integer >= 2, got {n!r}")
    jitter = value.get("jitter", 1.0e-6)
    if isinstance(jitter, bool) or not isinstance(jitter, (int, float)) or jitter < 0:
        raise CaseError(src, f"{key}.jitter", f"expected a number >= 0 (spacings), got {jitter!r}")
    seed = value.get("seed", 1)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise CaseError(src, f"{key}.seed", f"expected an integer >= 0, got {seed!r}")
    rtol = value.get("ksp_rtol")
    if rtol is not None:
        if isinstance(rtol, (int, float)) and not isinstance(rtol, bool):
            rtol = [rtol]
        if (not isinstance(rtol, list) or not rtol
                or not all(isinstance(r, (int, float)) and not isinstance(r, bool) and 0 < r < 1 for r in rtol)):
            raise CaseError(src, f"{key}.ksp_rtol", f"expected a list of tolerances in (0, 1), got {rtol!r}")
    if jitter == 0 and (rtol is None or len(set(rtol)) < 2):
        raise CaseError(src, key, "an ensemble needs a perturbation: jitter > 0, or two or more ksp_rtol values")
    return {"members": n, "jitter": float(jitter), "seed": seed,
            "ksp_rtol": None if rtol is None else [float(r) for r in rtol]}


def member(ens: dict, k: int) -> tuple[list, list, str]:
    """(overrides, PETSc flags, directory suffix) of member ``k``."""
    overrides = [f"particles.jitter={ens['jitter']!r}", f"particles.seed={ens['seed'] + k}"] if ens["jitter"] else []
    flags = ["-ppe_ksp_rtol", repr(ens["ksp_rtol"][k % len(ens["ksp_rtol"])])] if ens["ksp_rtol"] else []
    return overrides, flags, f"__m{k:02d}"


def describe(ens: dict) -> str:
    parts = []
    if ens["jitter"]:
        parts.append(f"start positions jittered by {ens['jitter']:g} l0 (uniform per coordinate), "
                     f"member k seeded {ens['seed']} + k")
    if ens["ksp_rtol"]:
        parts.append("member k with -ppe_ksp_rtol " + ", ".join(f"{r:g}" for r in ens["ksp_rtol"])
                     + " in turn (k mod " + str(len(ens["ksp_rtol"])) + ")")
    return f"{ens['members']} members; " + "; ".join(parts)


# ----------------------------------------------------------------- one member's C_d


def cd_series(outdir: Path):
    """(t, cd) of the run's diagnostics after step 0, or empty arrays."""
    from ..post.results import ResultsError, load

    try:
        d = load(outdir).diagnostics
    except (OSError, ResultsError):
        return np.array([]), np.array([])
    if "cd" not in d or "step" not in d:
        return np.array([]), np.array([])
    keep = (d["step"] > 0) & np.isfinite(d["cd"])
    return d["time"][keep], d["cd"][keep]


def member_columns(outdir: Path, summary: dict) -> dict:
    """``cd_window`` (run.json mean_cd) and ``cd_all`` (mean of the cd column after step 0)."""
    w = summary.get("mean_cd")
    w = float(w) if isinstance(w, (int, float)) and not isinstance(w, bool) else NAN
    _, cd = cd_series(outdir)
    return {"cd_window": w, "cd_all": float(cd.mean()) if cd.size else NAN}


# ----------------------------------------------------------------- the summary


def stop_kind(reason: str) -> str:
    """What stopped a run, from run.json's reason ``step N, t = X s: QUANTITY: details``
    (the checks' wording, docs/checks.md): the quantity, else the reason itself."""
    m = re.match(r"^step \d+, t = [^:]+ s: ([^:]+)(:|$)", reason or "")
    return m.group(1).strip() if m else (reason or "unknown")


def _stats(values) -> dict:
    v = np.array([x for x in values if isinstance(x, float) and math.isfinite(x)])
    if not v.size:
        return {"n": 0, "mean": NAN, "std": NAN, "min": NAN, "max": NAN}
    return {"n": int(v.size), "mean": float(v.mean()), "std": float(v.std(ddof=1)) if v.size > 1 else NAN,
            "min": float(v.min()), "max": float(v.max())}


def _text(s: dict) -> str:
    if not s["n"]:
        return "–"
    spread = f" ± {s['std']:.3f}" if math.isfinite(s["std"]) else ""
    return f"{s['mean']:.3f}{spread} [{s['min']:.3f}, {s['max']:.3f}] (n={s['n']})"


def cells(runs) -> dict:
    """Members with a row, by (group, case, variant, solver, ranks), in study order."""
    out = defaultdict(list)
    for r in runs:
        if r.member is not None and r.row:
            out[(r.group.name, r.case, r.variant, r.solver, r.ranks)].append(r)
    return out


def summarise(runs) -> list[dict]:
    """One dict per cell (module docstring)."""
    out = []
    for (g, case, variant, solver, ranks), members in cells(runs).items():
        rows = [m.row for m in members]
        ok = [r for r in rows if r["status"] == "finished"]
        failed = [r for r in rows if r["status"] != "finished"]
        total = members[0].group.ensemble["members"]
        reasons = Counter(stop_kind(r["reason"]) if r["reason"] else r["status"] for r in failed)
        out.append({
            "group": g, "case": case, "variant": variant, "solver": solver, "ranks": ranks,
            "members": len(rows), "of": total, "survived": len(ok),
            "fraction": len(ok) / len(rows) if rows else NAN,
            "failure_times": sorted(r["time"] for r in failed if math.isfinite(r["time"])),
            "reasons": reasons.most_common(),
            "cd_window_survivors": _stats([r["cd_window"] for r in ok]),
            "cd_all_survivors": _stats([r["cd_all"] for r in ok]),
            "cd_window_all": _stats([r["cd_window"] for r in rows]),
            "cd_all_all": _stats([r["cd_all"] for r in rows]),
        })
    return out


CSV_COLUMNS = ["group", "case", "variant", "solver", "ranks", "members", "survived", "fraction",
               "failure_times", "reasons", "cd_window_mean", "cd_window_std", "cd_window_min", "cd_window_max",
               "cd_all_mean", "cd_all_std", "cd_all_min", "cd_all_max", "cd_window_all_mean",
               "cd_window_all_std", "cd_all_all_mean", "cd_all_all_std"]


def _csv_row(c: dict) -> dict:
    row = {k: c[k] for k in ("group", "case", "variant", "solver", "ranks", "members", "survived", "fraction")}
    row["failure_times"] = " ".join(f"{t:.4f}" for t in c["failure_times"])
    row["reasons"] = " | ".join(f"{n}x {why}" for why, n in c["reasons"])
    for name, key in (("cd_window", "cd_window_survivors"), ("cd_all", "cd_all_survivors")):
        for s in ("mean", "std", "min", "max"):
            row[f"{name}_{s}"] = c[key][s]
    for name, key in (("cd_window_all", "cd_window_all"), ("cd_all_all", "cd_all_all")):
        for s in ("mean", "std"):
            row[f"{name}_{s}"] = c[key][s]
    return {k: ("" if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()}


def write(study, runs) -> dict:
    """(Re)write ensemble.md, ensemble.csv and ensemble_cd.png; their paths ({} if no
    group has an ensemble)."""
    if not any(g.ensemble for g in study.groups):
        return {}
    summary = summarise(runs)
    out = study.output
    paths = {"ensemble_csv": out / "ensemble.csv", "ensemble_md": out / "ensemble.md",
             "ensemble_png": out / "ensemble_cd.png"}
    def write_csv(scratch):
        with open(scratch, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=CSV_COLUMNS)
            w.writeheader()
            for c in summary:
                w.writerow(_csv_row(c))

    write_atomically(paths["ensemble_csv"], write_csv)
    text = "\n".join(markdown(study, runs, summary))
    write_atomically(paths["ensemble_md"], lambda scratch: scratch.write_text(text))
    plot(paths["ensemble_png"], runs)
    return paths


def markdown(study, runs, summary) -> list[str]:
    lines = [f"# Ensembles of study `{study.name}`", ""]
    for g in study.groups:
        if g.ensemble:
            lines.append(f"- group `{g.name}`: {describe(g.ensemble)}.")
    lines += ["", "C_d window: each member's run.json `mean_cd` (its case's `average_from` to `average_to` "
              "or the end); C_d all steps: the mean of each member's diagnostics `cd` after step 0. "
              "Each as mean ± sample standard deviation [min, max] (n members) over the members that "
              "reached the end time; the columns 'all members' take every member over the part it ran.", "",
              "| group | case | variant | solver | ranks | survived | failure times (s) | C_d window | "
              "C_d all steps | C_d window, all members | C_d all steps, all members |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for c in summary:
        times = ", ".join(f"{t:.3f}" for t in c["failure_times"]) or "–"
        done = f"{c['survived']}/{c['members']}" + ("" if c["members"] == c["of"] else f" (of {c['of']} planned)")
        lines.append(f"| {c['group']} | {c['case']} | {c['variant']} | {c['solver']} | {c['ranks']} | {done} | "
                     f"{times} | {_text(c['cd_window_survivors'])} | {_text(c['cd_all_survivors'])} | "
                     f"{_text(c['cd_window_all'])} | {_text(c['cd_all_all'])} |")
    lines.append("")
    failing = [c for c in summary if c["reasons"]]
    if failing:
        lines += ["Why members stopped:", ""]
        for c in failing:
            lines.append(f"- {c['case']} / {c['variant']} / {c['solver']} / np {c['ranks']}: "
                         + "; ".join(f"{n}× {why}" for why, n in c["reasons"]))
        lines.append("")
    lines += ["Members:", "", "| cell | member | status | t end (s) | stopped by | C_d window | C_d all steps | outdir |",
              "|---|---|---|---|---|---|---|---|"]
    for key, members in cells(runs).items():
        for m in members:
            r = m.row
            why = "–" if r["status"] == "finished" else stop_kind(r["reason"])
            lines.append(f"| {'/'.join(map(str, key[1:4]))} np{key[4]} | {m.member} | {r['status']} | "
                         f"{r['time']:.4f} | {why} | {r['cd_window']:.4f} | {r['cd_all']:.4f} | `{r['outdir']}` |")
    lines.append("")
    return lines


def plot(path: Path, runs) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = cells(runs)
    n = max(len(groups), 1)
    fig, axes = plt.subplots(n, 1, figsize=(7.0, 2.8 * n), squeeze=False)
    for ax, (key, members) in zip(axes[:, 0], groups.items()):
        for i, m in enumerate(members):
            t, cd = cd_series(m.outdir)
            if t.size:
                ax.plot(t, cd, lw=0.6, color=f"C{i % 10}")
                if m.row["status"] != "finished":
                    ax.plot(t[-1], cd[-1], "x", color="k", ms=8, mew=1.5)
        ok = sum(1 for m in members if m.row["status"] == "finished")
        ax.set_title(f"{'/'.join(map(str, key[1:4]))}, np {key[4]}: {ok}/{len(members)} reached the end "
                     "(x: a member's stop)", fontsize=9)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("C_d")
        ax.grid(True, lw=0.4, alpha=0.5)
    fig.tight_layout()
    write_atomically(path, lambda scratch: fig.savefig(scratch, dpi=120))
    plt.close(fig)
