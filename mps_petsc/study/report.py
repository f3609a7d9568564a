"""What a study (:mod:`mps_petsc.study`) writes: one row per run, then study.csv,
study.md and error_vs_time.png.

A row is read from the run's own files (run.json, diagnostics.csv, the study.log the
study captured), so a run that crashed, failed or timed out is a row like the others,
with its status and the reason. Quantities that need several runs (the error against
the finest resolution, the observed order, the pressure difference against the first
solver) are worked out here from the rows.
"""

from __future__ import annotations

import csv
import math
import os
import re
import shlex
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from ..post.results import ResultsError, load
from .atomic import write_atomically
from .ensemble import describe as describe_ensemble
from .ensemble import member_columns
from .ensemble import write as write_ensembles
from .metrics import METRICS, max_pressure_difference, observed_orders, relative_to_finest

COLUMNS = ["group", "case", "spacing", "variant", "solver", "ranks", "particles", "steps", "time",
           "wall_s", "elapsed_s", "ksp_mean", "ksp_max", "metric", "error", "value", "order",
           "dp_max", "dp_rel", "status", "exit_code", "reason", "note", "load_before",
           "reused", "outdir", "overrides", "flags", "member", "cd_window", "cd_all"]
VALUE_LABEL = {"hydrostatic": "signed error (last)", "cd_literature": "mean C_d", "cd_finest": "mean C_d"}
NAN = float("nan")


# ----------------------------------------------------------------- one run's row


def _run_json(outdir: Path) -> dict:
    """run.json of the run; ``{}`` where there is none or it does not read (a crash)."""
    try:
        return load(outdir).summary
    except (OSError, ResultsError):
        return {}


def _log_reason(text: str) -> str:
    """The line of a run's log that says why it stopped: our one-line message, else
    PETSc's error text, else the last line naming an error, else the last line."""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip() and not ln.startswith("$ ")]
    ours = [ln for ln in lines if ln.startswith("mps_petsc:")]
    petsc = [ln for ln in lines if re.match(r"^\[\d+\] ", ln) and "() at " not in ln
             and "fatal error" not in ln]
    named = [ln for ln in lines if "rror" in ln]
    pick = (ours or petsc or named or lines or [""])[-1]
    return re.sub(r"^\[\d+\] ", "", pick.removeprefix("mps_petsc: "))[:300]


def _num(v):
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else NAN


def collect(run, result: dict) -> dict:
    """The row of ``run`` (a :class:`mps_petsc.study.RunSpec`) after
    :func:`mps_petsc.study.execute` gave ``result``: what run.json, diagnostics.csv
    and the log say, and the group's metric."""
    out = run.outdir
    rj = _run_json(out)
    try:
        log = (out / "study.log").read_text(errors="replace")
    except OSError:
        log = ""
    rc = result.get("exit_code")
    notes = []
    if result.get("timed_out"):
        status, reason = "timeout", f"stopped after the study's timeout_s (elapsed {result['elapsed_s']:.0f} s)"
    elif rj.get("status") in ("finished", "failed", "interrupted"):
        status, reason = rj["status"], rj.get("reason", "")
        if status == "finished" and rc != 0:
            notes.append(f"run.json says finished but the exit status is {rc}")
    elif rc == 2:
        status, reason = "error", _log_reason(log)
    else:
        status, reason = "crashed", _log_reason(log) or f"exit status {rc}"
    unused = re.findall(r"warning: unused PETSc options?: (.*)", log)
    if unused:
        notes.append("unused PETSc options: " + " ".join(u.strip() for u in unused))

    try:
        diag = load(out).diagnostics
    except (OSError, ResultsError):
        diag = {}
    k = np.array([])
    if "ksp_iterations" in diag and "step" in diag:
        k = diag["ksp_iterations"][diag["step"] > 0]
        k = k[np.isfinite(k)]
    metric = METRICS[run.group.metric]
    m = metric.evaluate(out, **run.group.metric_params)
    if m.note:
        notes.append(m.note)
    return {
        "group": run.group.name, "case": run.case, "spacing": run.spacing, "variant": run.variant,
        "solver": run.solver, "ranks": run.ranks, "particles": rj.get("n_particles", ""),
        "steps": rj.get("steps", ""), "time": _num(rj.get("time")), "wall_s": _num(rj.get("wall_s")),
        "elapsed_s": result.get("elapsed_s", NAN), "ksp_mean": float(k.mean()) if k.size else NAN,
        "ksp_max": int(k.max()) if k.size else "", "metric": metric.name, "error": m.error,
        "value": m.value, "order": NAN, "dp_max": NAN, "dp_rel": NAN, "status": status,
        "exit_code": rc, "reason": reason, "note": "; ".join(notes),
        "load_before": result.get("load_before", NAN), "reused": bool(result.get("reused")),
        "outdir": str(out),
        "overrides": " ".join(run.overrides), "flags": shlex.join(run.flags),
        "member": "" if run.member is None else run.member,
        **member_columns(out, rj)}


def one_line(row: dict) -> str:
    text = f"{row['status']}, {row['steps']} steps, {_f(row['wall_s'], '.1f')} s, KSP {_f(row['ksp_mean'], '.2f')}/step"
    if row["metric"] != "none":
        text += f", {row['metric']} {_f(row['error'], '.4g')}"
    if row["status"] != "finished":
        text += f" ({row['reason']})"
    return text


# -------------------------------------------------------------- across runs


def _chains(runs, key):
    out = defaultdict(list)
    for r in runs:
        if r.row:
            out[key(r)].append(r)
    return out


def cross_run(study, runs) -> None:
    """Fill in the columns that need other runs: error against the finest resolution
    (cd_finest), observed order along each chain of resolutions (same group, variant,
    solver, ranks), and the pressure difference against the first solver's run of the
    same group, case, variant and ranks (computed once per run)."""
    chains = _chains(runs, lambda r: (r.group.name, r.variant, r.solver, r.ranks, r.member))
    for chain in chains.values():
        if METRICS[chain[0].group.metric].needs_finest:
            errs = relative_to_finest([r.spacing for r in chain], [r.row["value"] for r in chain])
            for r, e in zip(chain, errs):
                r.row["error"] = e
        for r, p in zip(chain, observed_orders([r.spacing for r in chain], [r.row["error"] for r in chain])):
            r.row["order"] = p
    cells = _chains(runs, lambda r: (r.group.name, r.case, r.variant, r.ranks, r.member))
    for cell in cells.values():
        first = next(iter(cell[0].group.solvers))
        ref = next((r for r in cell if r.solver == first), None)
        if ref is None or len(cell[0].group.solvers) < 2:
            continue
        for r in cell:
            if "_dp_done" in r.row:
                continue
            d, rel, note = max_pressure_difference(ref.outdir, r.outdir)
            r.row.update(dp_max=d, dp_rel=rel, _dp_done=True)
            if note:
                r.row["note"] = "; ".join(x for x in (r.row["note"], note) if x)


def order_lines(runs) -> list[str]:
    """One line per chain of resolutions with at least one observed order."""
    lines = []
    for (g, v, s, n, _), chain in _chains(runs, lambda r: (r.group.name, r.variant, r.solver, r.ranks,
                                                           r.member)).items():
        chain = sorted(chain, key=lambda r: -r.spacing)
        parts = [f"l0 {a.spacing:g} -> {b.spacing:g} m: p = {b.row['order']:.3g}"
                 for a, b in zip(chain[:-1], chain[1:]) if math.isfinite(b.row["order"])]
        if parts:
            lines.append(f"observed order ({g}, {chain[0].group.metric}, {v}, {s}, np {n}): " + "; ".join(parts))
    return lines


# ------------------------------------------------------------------ writing


def _f(v, fmt):
    if isinstance(v, float):
        return "" if math.isnan(v) else format(v, fmt)
    return "" if v is None else str(v)


def write_csv(path: Path, rows) -> None:
    def write(scratch):
        with open(scratch, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=COLUMNS, extrasaction="ignore")
            w.writeheader()
            for row in rows:
                w.writerow({k: ("" if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()})

    write_atomically(path, write)


def _md_cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def group_markdown(study, group, runs) -> list[str]:
    rows = [r.row for r in runs if r.group is group and r.row]
    metric = METRICS[group.metric]
    many_h = len({r.spacing for r in runs if r.group is group}) > 1
    many_s = len(group.solvers) > 1
    head = ["case", "l0 (m)", "variant", "solver", "ranks", "particles", "steps", "wall s", "KSP it/step"]
    if group.ensemble:
        head[5:5] = ["member", "t end (s)"]
    if group.metric != "none":
        head.append(f"error ({group.metric})")
    if group.metric in VALUE_LABEL:
        head.append(VALUE_LABEL[group.metric])
    if many_h and group.metric != "none":
        head.append("order p")
    if many_s:
        head += ["max ΔP (Pa)", "max ΔP / max P"]
    head.append("status")
    out = [f"## Group `{group.name}`: metric `{group.metric}`", "",
           metric.describe(**group.metric_params), ""]
    if many_h and group.metric != "none":
        out += ["Order p = log(e_k/e_{k+1}) / log(h_k/h_{k+1}) against the next coarser run of the same "
                "variant, solver and ranks (h = particles.spacing).", ""]
    if many_s:
        out += [f"ΔP: largest pressure difference, particle by particle (by id), at the last snapshot of "
                f"particles.h5, against the run with solver `{next(iter(group.solvers))}`.", ""]
    out += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    failures = []
    for r in rows:
        cells = [r["case"], f"{r['spacing']:g}", r["variant"], r["solver"], r["ranks"], r["particles"],
                 r["steps"], _f(r["wall_s"], ".1f"), _f(r["ksp_mean"], ".2f")]
        if group.ensemble:
            cells[5:5] = [r["member"], _f(r["time"], ".4f")]
        if group.metric != "none":
            cells.append(_f(r["error"], ".4g"))
        if group.metric in VALUE_LABEL:
            cells.append(_f(r["value"], ".4g"))
        if many_h and group.metric != "none":
            cells.append(_f(r["order"], ".3g"))
        if many_s:
            cells += [_f(r["dp_max"], ".3g"), _f(r["dp_rel"], ".2e")]
        cells.append(r["status"])
        out.append("| " + " | ".join(_md_cell(c) for c in cells) + " |")
        if r["status"] != "finished":
            who = "" if r["member"] == "" else f" / member {r['member']}"
            failures.append(f"- `{r['case']}` / `{r['variant']}` / `{r['solver']}` / np {r['ranks']}{who}: "
                            f"{r['status']} (exit {r['exit_code']}): {r['reason']}")
    out.append("")
    if failures:
        out += ["Runs that did not finish:", ""] + failures + [""]
    notes = [f"- `{r['case']}` / `{r['variant']}` / `{r['solver']}` / np {r['ranks']}: {r['note']}"
             for r in rows if r["note"]]
    if notes:
        out += ["Notes:", ""] + notes + [""]
    out.append("Variants: " + "; ".join(f"`{n}`: " + (" ".join(f"`{o}`" for o in ov) or "(no override)")
                                        for n, ov in group.variants.items()) + ".")
    out.append("Solvers: " + "; ".join(f"`{n}`: " + (f"`{shlex.join(fl)}`" if fl else "(the case's solver)")
                                       for n, fl in group.solvers.items()) + ".")
    if group.ensemble:
        out.append(f"Ensemble: {describe_ensemble(group.ensemble)} (ensemble.md).")
    if group.overrides:
        out.append("Overrides for every run: " + " ".join(f"`{o}`" for o in group.overrides) + ".")
    out.append("")
    return out


def write_markdown(path: Path, study, runs) -> None:
    done = sum(1 for r in runs if r.row)
    loads = [r.row["load_before"] for r in runs if r.row and math.isfinite(r.row["load_before"])]
    load = f"{min(loads):.2f}–{max(loads):.2f}" if loads else "n/a"
    lines = [f"# Study `{study.name}`", ""]
    if study.description:
        lines += [study.description.strip(), ""]
    reused = sum(1 for r in runs if r.row and r.row["reused"])
    again = f" ({reused} kept from an earlier study with --reuse)" if reused else ""
    lines += [f"Study file `{study.path}`; {done} of {len(runs)} runs done{again}; written "
              f"{time.strftime('%Y-%m-%d %H:%M')} on {os.cpu_count()} cores, load average "
              f"{load} before the runs. Wall s: run.json `wall_s` (the solver's own clock; mpirun "
              f"and interpreter start-up are in study.csv `elapsed_s`). KSP it/step: mean of "
              f"diagnostics.csv `ksp_iterations` over its rows after step 0.", ""]
    for g in study.groups:
        lines += group_markdown(study, g, runs)
    text = "\n".join(lines)
    write_atomically(path, lambda scratch: scratch.write_text(text))


def _varying(group):
    """Which of variant, solver, ranks tell the curves of a group apart."""
    return [k for k, n in (("variant", len(group.variants)), ("solver", len(group.solvers)),
                           ("ranks", len(group.ranks))) if n > 1]


def plot_error_vs_time(path: Path, study, runs) -> None:
    """Log-log error against wall time, one panel per group that has a metric, one
    curve per variant, solver and rank count (those that vary in the group; points in
    order of resolution, labelled with l0; a black x: a run that did not finish); points with
    no finite positive error are left out."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = [g for g in study.groups if g.metric != "none"] or study.groups[:1]
    fig, axes = plt.subplots(len(groups), 1, figsize=(6.4, 4.2 * len(groups)), squeeze=False)
    for ax, g in zip(axes[:, 0], groups):
        keys = _varying(g) or ["variant"]
        curves = _chains([r for r in runs if r.group is g], lambda r: tuple(getattr(r, k) for k in keys))
        ys = []
        many_h = len({r.spacing for r in runs if r.group is g}) > 1
        for i, (label, chain) in enumerate(sorted(curves.items(), key=lambda kv: str(kv[0]))):
            chain = sorted(chain, key=lambda r: -r.spacing)
            pts = [(r.row["wall_s"], r.row["error"], r) for r in chain
                   if r.row["wall_s"] > 0 and r.row["error"] > 0
                   and math.isfinite(r.row["wall_s"]) and math.isfinite(r.row["error"])]
            if not pts:
                continue
            colour = f"C{i % 10}"
            name = ", ".join(f"np {v}" if k == "ranks" else str(v) for k, v in zip(keys, label))
            ax.plot([p[0] for p in pts], [p[1] for p in pts], "-o", color=colour, lw=1.2, ms=5, label=name)
            for x, y, r in pts:
                if r.row["status"] != "finished":
                    ax.plot(x, y, "x", color="k", ms=9, mew=1.5)
                if many_h:
                    ax.annotate(f"{r.spacing:g}", (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7)
            ys += [p[1] for p in pts]
        if ys:
            ax.set_xscale("log")
            ax.set_yscale("log")
            lo, hi = min(ys), max(ys)
            if hi / lo < 4:  # a narrow range: show at least a factor 4 around it
                mid = math.sqrt(lo * hi)
                ax.set_ylim(mid / 2, mid * 2)
            ax.legend(fontsize=8, title=", ".join(keys), title_fontsize=8)
        else:
            text = "no error metric (cost only)" if g.metric == "none" else "no run with a finite positive error yet"
            ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes)
        ax.set_xlabel("wall time [s] (run.json wall_s)")
        ax.set_ylabel(f"error ({g.metric})")
        where = study.name if g.name == study.name else f"{study.name} / {g.name}"
        key = "labels: l0 [m]; x: did not finish" if many_h else "x: did not finish"
        ax.set_title(f"{where}: {g.metric} against wall time\n({key})", fontsize=9)
        ax.grid(True, which="both", lw=0.4, alpha=0.5)
    fig.tight_layout()
    write_atomically(path, lambda scratch: fig.savefig(scratch, dpi=130))
    plt.close(fig)


def finish(study, runs) -> dict:
    """Work out the cross-run columns and (re)write the three files; returns their paths."""
    cross_run(study, runs)
    out = study.output
    paths = {"csv": out / "study.csv", "md": out / "study.md", "png": out / "error_vs_time.png"}
    write_csv(paths["csv"], [r.row for r in runs if r.row])
    write_markdown(paths["md"], study, runs)
    plot_error_vs_time(paths["png"], study, runs)
    paths.update(write_ensembles(study, runs))
    return paths
