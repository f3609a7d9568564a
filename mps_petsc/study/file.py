"""The study file of :mod:`mps_petsc.study`: its schema, its checks, and the runs it names.

:func:`load_study` reads and checks a study file (unknown keys, wrong types, missing
case files, metric parameters), :func:`plan` expands it into one :class:`RunSpec` per
case x variant x solver set x rank count, after resolving every case with every
variant's overrides through the case schema (in a child interpreter:
:func:`resolve_cases`). Mistakes are :class:`mps_petsc.errors.CaseError`, one line
naming the file and the key.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from ..config import load_case  # load_case: in a child only (resolve_cases)
from ..errors import CaseError
from .ensemble import member as ensemble_member
from .ensemble import parse as parse_ensemble
from .metrics import METRICS

MATRIX_KEYS = ("cases", "variants", "solvers", "ranks", "metric", "overrides", "ensemble")
TOP_KEYS = ("name", "description", "output", "timeout_s", "groups") + MATRIX_KEYS
GROUP_KEYS = ("name",) + MATRIX_KEYS
DEFAULTS = {"variants": {"default": []}, "solvers": {"default": []}, "ranks": [1],
            "metric": "none", "overrides": [], "ensemble": None}
NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]*$")


@dataclass
class Group:
    """One matrix: every case x variant x solver x rank count, one metric."""

    name: str
    cases: list  # paths of case files (a path may repeat, with its own overrides)
    variants: dict  # name -> list of "key=value"
    solvers: dict  # name -> list of PETSc tokens
    ranks: list
    metric: str
    metric_params: dict
    overrides: list
    where: str = ""  # key path of the group in the study file ("" at the top level)
    labels: list = field(default_factory=list)  # per case: its name (the file's stem by default)
    case_overrides: list = field(default_factory=list)  # per case: its own overrides, before the group's
    ensemble: dict | None = None  # module ensemble: each run repeated as perturbed members


@dataclass
class Study:
    name: str
    path: str
    description: str
    output: Path
    timeout_s: float
    groups: list


@dataclass
class RunSpec:
    """One run of the matrix, with what the study knows before running it."""

    group: Group
    case_path: str
    case: str  # label: the case file's stem
    variant: str
    solver: str
    ranks: int
    overrides: list  # group's then variant's, without output.dir
    flags: list
    outdir: Path
    spacing: float
    row: dict = field(default_factory=dict)  # what the run gave (study_report.COLUMNS)
    member: int | None = None  # ensemble member (module ensemble), None outside an ensemble

    @property
    def label(self) -> str:
        tail = "" if self.member is None else f"__m{self.member:02d}"
        return f"{self.group.name}/{self.case}__{self.variant}__{self.solver}__np{self.ranks}{tail}"


def _err(src, key, msg):
    return CaseError(src, key, msg)


def _names(src, key, value, what):
    if not isinstance(value, dict) or not value:
        raise _err(src, key, f"expected a non-empty mapping of {what}, got {value!r}")
    for name in value:
        if not isinstance(name, str) or not NAME_RE.match(name):
            raise _err(src, f"{key}.{name}", "a name is letters, digits and _ . + - (no spaces)")
    return value


def _override_list(src, key, value):
    """``[key=value, ...]`` or ``{key.path: value}`` as a list of override strings."""
    if value is None:
        return []
    if isinstance(value, dict):
        out = []
        for k, v in value.items():
            text = v if isinstance(v, str) else json.dumps(v)
            out.append(f"{k}={text}")
        value = out
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise _err(src, key, f"expected a list of key.path=value strings, got {value!r}")
    for item in value:
        k, eq, _ = item.partition("=")
        if not eq or not k or k.startswith("-") or any(not p for p in k.split(".")):
            raise _err(src, key, f"{item!r} is not key.path=value")
        if k == "output.dir":
            raise _err(src, key, "output.dir is set by the study (use the study's output key)")
    return value


def _flag_list(src, key, value):
    """PETSc flags as tokens, from one string or a list of strings."""
    if value is None:
        return []
    if isinstance(value, str):
        value = shlex.split(value)
    if not isinstance(value, list) or not all(isinstance(v, (str, int, float)) for v in value):
        raise _err(src, key, f"expected PETSc options as a string or a list, got {value!r}")
    tokens = [str(v) for v in value]
    if tokens and not tokens[0].startswith("-"):
        raise _err(src, key, f"PETSc options start with '-', got {tokens[0]!r}")
    for t in tokens:
        if t.startswith("--") or ("=" in t and not t.startswith("-")) or t.endswith((".yaml", ".yml")):
            raise _err(src, key, f"{t!r} is not a PETSc option (overrides belong in variants)")
    return tokens


def _ranks(src, key, value):
    if isinstance(value, int) and not isinstance(value, bool):
        value = [value]
    if (not isinstance(value, list) or not value
            or not all(isinstance(r, int) and not isinstance(r, bool) and r > 0 for r in value)):
        raise _err(src, key, f"expected a list of positive integers, got {value!r}")
    return list(dict.fromkeys(value))


def _metric(src, key, value):
    params = {}
    if isinstance(value, dict):
        params = dict(value)
        value = params.pop("name", None)
    if value is None:
        value = "none"
    if not isinstance(value, str) or value not in METRICS:
        raise _err(src, key, f"unknown metric {value!r}; choose one of {', '.join(METRICS)}")
    allowed = METRICS[value].params()
    for p, v in params.items():
        if p not in allowed:
            extra = f"; it takes {', '.join(allowed)}" if allowed else "; it takes none"
            raise _err(src, f"{key}.{p}", f"unknown parameter of {value}{extra}")
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))):
            raise _err(src, f"{key}.{p}", f"expected a number, got {v!r}")
    return value, params


def _case_paths(src, key, value, base: Path):
    """(paths, labels, overrides) of the entries of ``cases``: a path, or
    ``{case: PATH, name: LABEL, overrides: [k=v, ...]}`` (one case file at another
    spacing: ``overrides: [particles.spacing=0.006, time.dt=5.0e-4]``)."""
    if isinstance(value, (str, dict)):
        value = [value]
    if not isinstance(value, list) or not value or not all(isinstance(c, (str, dict)) for c in value):
        raise _err(src, key, f"expected a list of case files, got {value!r}")
    out, labels, extra = [], [], []
    for n, c in enumerate(value):
        label, over = None, []
        if isinstance(c, dict):
            where = f"{key}[{n}]"
            for k in c:
                if k not in ("case", "name", "overrides"):
                    raise _err(src, f"{where}.{k}", "unknown key; allowed: case, name, overrides")
            if not isinstance(c.get("case"), str):
                raise _err(src, f"{where}.case", "missing required key (the case file)")
            label = c.get("name")
            if label is not None and (not isinstance(label, str) or not NAME_RE.match(label)):
                raise _err(src, f"{where}.name", "a name is letters, digits and _ . + - (no spaces)")
            over = _override_list(src, f"{where}.overrides", c.get("overrides"))
            c = c["case"]
        for cand in (Path(c), base / c):
            if cand.is_file():
                out.append(str(cand))
                break
        else:
            raise _err(src, key, f"case file {c!r} not found (relative to the current directory or the study file)")
        labels.append(label or Path(out[-1]).stem)
        extra.append(over)
    if len(set(labels)) != len(labels):
        raise _err(src, key, "two cases with the same name (give one a name:)")
    return out, labels, extra


def _group(src, key, data: dict, top: dict, base: Path, name: str) -> Group:
    def get(k):
        if k in data:
            return data[k], f"{key}.{k}" if key else k
        return top.get(k, DEFAULTS.get(k)), k

    cases, ck = get("cases")
    if cases is None:
        raise _err(src, f"{key}.cases" if key else "cases", "missing required key")
    variants, vk = get("variants")
    solvers, sk = get("solvers")
    ranks, rk = get("ranks")
    metric, mk = get("metric")
    overrides, ok = get("overrides")
    ens, ek = get("ensemble")
    mname, mparams = _metric(src, mk, metric)
    paths, labels, extra = _case_paths(src, ck, cases, base)
    return Group(
        name=name,
        cases=paths, labels=labels, case_overrides=extra,
        variants={n: _override_list(src, f"{vk}.{n}", v) for n, v in _names(src, vk, variants, "variants").items()},
        solvers={n: _flag_list(src, f"{sk}.{n}", v) for n, v in _names(src, sk, solvers, "solver option sets").items()},
        ranks=_ranks(src, rk, ranks), metric=mname, metric_params=mparams,
        overrides=_override_list(src, ok, overrides), where=key, ensemble=parse_ensemble(src, ek, ens))


def _mapping(src, key, data, allowed):
    if not isinstance(data, dict):
        raise _err(src, key or "(top level)", f"expected a mapping, got {data!r}")
    for k in data:
        if k not in allowed:
            raise _err(src, f"{key}.{k}" if key else str(k), f"unknown key; allowed: {', '.join(allowed)}")


def load_study(path: str, out: str | None = None) -> Study:
    """Read and check the study file at ``path``; raise CaseError (one line) if wrong."""
    src = path
    if not os.path.isfile(path):
        raise _err(src, "", "no such study file")
    try:
        data = yaml.safe_load(Path(path).read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark else "YAML"
        raise _err(src, "", f"does not parse as YAML ({where}: {getattr(exc, 'problem', exc)})") from None
    _mapping(src, "", data, TOP_KEYS)
    name = data.get("name", Path(path).stem)
    if not isinstance(name, str) or not NAME_RE.match(name):
        raise _err(src, "name", f"expected a name (letters, digits, _ . + -), got {name!r}")
    timeout = data.get("timeout_s", 3600)
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or timeout <= 0:
        raise _err(src, "timeout_s", f"expected a positive number of seconds, got {timeout!r}")
    output = out or data.get("output") or f"out/studies/{name}"
    if not isinstance(output, str):
        raise _err(src, "output", f"expected a directory path, got {output!r}")
    base = Path(path).resolve().parent
    if "groups" in data:
        glist = data["groups"]
        if not isinstance(glist, list) or not glist:
            raise _err(src, "groups", "expected a non-empty list of groups")
        groups = []
        for i, g in enumerate(glist):
            key = f"groups[{i}]"
            _mapping(src, key, g, GROUP_KEYS)
            gname = g.get("name")
            if not isinstance(gname, str) or not NAME_RE.match(gname):
                raise _err(src, f"{key}.name", f"each group needs a name (letters, digits, _ . + -), got {gname!r}")
            groups.append(_group(src, key, g, data, base, gname))
        if len({g.name for g in groups}) != len(groups):
            raise _err(src, "groups", "two groups with the same name")
    else:
        groups = [_group(src, "", data, data, base, name)]
    desc = data.get("description", "")
    return Study(name, path, desc if isinstance(desc, str) else str(desc), Path(output), float(timeout), groups)


def resolve_cases(items, src: str = "study") -> list[dict]:
    """Resolve each ``(case path, overrides)`` with :func:`mps_petsc.config.load_case`
    in a child interpreter; ``[{"spacing": l0} or {"error": one line}, ...]``.

    A child, because validating a case imports modules that import petsc4py, and
    PETSc's initialisation would make this process an MPI singleton, whose
    environment makes every later ``mpirun`` child exit 1 without a word."""
    code = "from mps_petsc.study.file import _resolve_cases_child; _resolve_cases_child()"
    try:
        p = subprocess.run([sys.executable, "-c", code], input=json.dumps(items), capture_output=True,
                           text=True, env=dict(os.environ), timeout=600)
        lines = p.stdout.strip().splitlines()
        if p.returncode != 0 or not lines:
            raise ValueError((p.stderr.strip().splitlines() or [f"exit status {p.returncode}"])[-1])
        return json.loads(lines[-1])
    except (OSError, ValueError, subprocess.TimeoutExpired) as exc:
        raise _err(src, "cases", f"could not check the cases ({exc})") from None


def _resolve_cases_child() -> None:
    """The child of :func:`resolve_cases`: JSON list on stdin, one JSON line out."""
    out = []
    for path, overrides in json.load(sys.stdin):
        try:
            out.append({"spacing": load_case(path, overrides)["particles"]["spacing"]})
        except CaseError as exc:
            out.append({"error": str(exc)})
    print(json.dumps(out))


def plan(study: Study) -> list[RunSpec]:
    """Every run of the study, in order, each case resolved with its overrides (so a
    wrong override or value is reported now, naming the group and variant)."""
    combos = [(g, i, v) for g in study.groups for i in range(len(g.cases)) for v in g.variants]
    resolved = resolve_cases([[g.cases[i], g.case_overrides[i] + g.overrides + g.variants[v]]
                              for g, i, v in combos], study.path)
    runs = []
    for (g, i, vname), res in zip(combos, resolved):
        if "error" in res:
            key = f"{g.where}.variants.{vname}" if g.where else f"variants.{vname}"
            raise _err(study.path, key, res["error"])
        overrides = list(g.case_overrides[i]) + list(g.overrides) + list(g.variants[vname])
        case_path, stem = g.cases[i], g.labels[i]
        for sname, flags in g.solvers.items():
            for r in g.ranks:
                outdir = study.output / "runs" / g.name / f"{stem}__{vname}__{sname}__np{r}"
                if not g.ensemble:
                    runs.append(RunSpec(g, case_path, stem, vname, sname, r, overrides, list(flags),
                                        outdir, float(res["spacing"])))
                    continue
                for k in range(g.ensemble["members"]):
                    extra, more_flags, tail = ensemble_member(g.ensemble, k)
                    runs.append(RunSpec(g, case_path, stem, vname, sname, r, overrides + extra,
                                        list(flags) + more_flags, outdir.with_name(outdir.name + tail),
                                        float(res["spacing"]), member=k))
    return runs
