"""The case file: schema, defaults, validation and command-line overrides.

A case is one YAML file (every key in docs/case-file.md). Every key has its
default here and nowhere else; unknown keys, wrong types and values out of range
are errors that name the file and the key path in one line (:class:`CaseError`).
Validation is pure and deterministic, so every rank reaches the same verdict
without communicating.
"""

from __future__ import annotations

import copy
import os

import yaml

from .errors import CaseError
from .schema import Leaf, above_one, coerce, non_negative, open_unit, positive


# --------------------------------------------------------------------------------------
# The schema. Names of variants come from the registries, which are imported lazily
# to keep this module free of numerical code.
# --------------------------------------------------------------------------------------
def _scheme_schema():
    from . import operators, presets, sources

    return {
        **presets.scheme_keys(),  # preset, shifting (module presets)
        "gradient": Leaf("str", "original", choices=tuple(operators.GRADIENTS)),
        "laplacian": Leaf("str", "original", choices=tuple(operators.LAPLACIANS)),
        "viscosity": Leaf("str", "original", choices=tuple(operators.VISCOSITIES)),
        "source": Leaf("str", "original", choices=tuple(sources.SOURCES)),
        "source_params": Leaf("dict", {}),
        "free_surface": {
            "beta": Leaf("float", 0.97, open_unit),
            # Off by default (issue 19): it makes sparse fluid neighbourhoods surface, which
            # changes the physics; blocks of the PPE with no Dirichlet row are pinned instead
            # (module ppe_blocks). Shipped cases that relied on the old 0.5 state it.
            "min_neighbours": Leaf("float", 0.0, lambda v: None if 0 <= v < 1 else "must lie in [0, 1)"),
            **presets.free_surface_keys(),  # radius of the pnd the test reads
        },
        "negative_pressure": Leaf("str", "clamp", choices=("clamp", "allow")),
        "gradient_condition": Leaf("float", None, open_unit, nullable=True),
        "collision": {
            "distance": Leaf("float", None, open_unit, nullable=True),  # in l0; null = off
            "restitution": Leaf("float", 0.2, lambda v: None if 0 <= v <= 1 else "must lie in [0, 1]"),
            # in l0, for a fluid particle and a wall, dummy or body particle; null = distance
            "solid_distance": Leaf("float", None, open_unit, nullable=True),
        },
    }


def _initial_names() -> tuple:
    from . import initial

    return tuple(initial.VELOCITIES)


def schema():
    return {
        "name": Leaf("str", "case"),
        "physics": {
            "density": Leaf("float", 1000.0, positive),
            "viscosity": Leaf("float", 1.0e-6, non_negative),
            "gravity": Leaf("vec2", [0.0, -9.81]),
        },
        "particles": {
            "spacing": Leaf("float", None, positive),
            "radius_ratio": Leaf("float", 2.1, above_one),
            "lattice": Leaf("str", "square", choices=("square", "triangular")),  # module geometry
            # round: shapes snapped to the lattice of the spacing (adjustments printed, run.json
            # geometry_adjusted); strict: every extent must be whole spacings (module snap)
            "snap": Leaf("str", "round", choices=("round", "strict")),
            # seeded perturbation of the fluid's start positions, in spacings (module initial):
            # the ensemble studies' "same run, another sample" (issue 19)
            "jitter": Leaf("float", 0.0, non_negative),
            "seed": Leaf("int", 0),
        },
        "time": {
            "end": Leaf("float", None, positive),
            "dt": Leaf("float", None, positive),
            "cfl": Leaf("float", None, positive, nullable=True),
            "max_steps": Leaf("int", None, positive, nullable=True),
            "max_courant": Leaf("float", 1.0, positive),  # v_max Δt / l0 above it stops the run
            "viscous_number": Leaf("float", 0.125, positive),  # adaptive Δt: ν Δt / l0² at most this
            "dt_growth": Leaf("float", 1.1, above_one),  # adaptive Δt grows at most by this per step
        },
        "scheme": _scheme_schema(),
        # initial fields by formula (module initial): velocity NAME, its params
        "initial": {"velocity": Leaf("str", "none", choices=_initial_names()),
                    "params": Leaf("dict", {})},
        # periodic: per axis; a periodic axis wraps at domain.min/max (its length is the period).
        "domain": {"min": Leaf("vec2", None), "max": Leaf("vec2", None),
                   "periodic": Leaf("bool2", [False, False])},
        "geometry": "geometry",
        "boundaries": Leaf("dict", {}),
        "diagnostics": {
            "every": Leaf("int", 1, positive),
            "front_position": Leaf("bool", False),
            "drag": Leaf("dict", None, nullable=True),  # {body, velocity, length, average_from}
            "surface_profile": Leaf("dict", None, nullable=True),  # {times, x_min, x_max, bin}
            "momentum_balance": Leaf("dict", None, nullable=True),  # {upstream_x, downstream_x, strip}
            "pressure_probes": Leaf("dict", None, nullable=True),  # {name: {at, radius, kind}}
            "ppe_rows": Leaf("bool", False),  # least-squares PPE rows that fell back (columns fit_fallbacks, mps_rows)
            "progress_seconds": Leaf("float", 5.0, positive),
        },
        "output": {
            "dir": Leaf("str", None),
            "every": Leaf("float", 0.05, positive),
        },
        # Periodic checkpoints (null: none); one is always written when a signal stops the run.
        "checkpoint": {
            "every_steps": Leaf("int", None, positive, nullable=True),
            "every_seconds": Leaf("float", None, positive, nullable=True),
            "keep": Leaf("int", 2, positive),
        },
        # Stability checks after every step (mps_petsc.stability); null switches one off.
        "checks": {
            "max_speed": Leaf("float", 5.0, positive, nullable=True),  # × the scene's reference speed
            "max_pnd_ratio": Leaf("float", 2.0, above_one, nullable=True),  # n*/n0 of a fluid particle
            "penetration": Leaf("bool", True),
            "max_exits": Leaf("int", 10, non_negative, nullable=True),  # fluid leaving the domain in one step
        },
        "solver": Leaf("dict", {}),
        "viscous_solver": Leaf("dict", {}),  # implicit viscosity KSP (prefix visc_); code < case < command line
        "decomposition": {
            "axis": Leaf("int", 0, lambda v: None if v in (0, 1) else "must be 0 or 1"),
            "rebalance": Leaf("float", 0.1, positive),  # recut when max/mean − 1 of owned exceeds it
        },
    }


REQUIRED = {"particles.spacing", "time.end", "time.dt", "domain.min", "domain.max", "geometry", "output.dir"}


def geometry_schemas():
    from . import geometry

    return geometry.SCHEMAS


# --------------------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------------------
def _resolve(tree, data, src, prefix):
    """Validate ``data`` against the schema ``tree``; return the filled copy."""
    if not isinstance(data, dict):
        raise CaseError(src, prefix or "(top level)", f"expected a mapping, got {data!r}")
    for k in data:
        if not isinstance(k, str) or k not in tree:
            path = f"{prefix}.{k}" if prefix else str(k)
            raise CaseError(src, path, "unknown key")
    out = {}
    for k, node in tree.items():
        path = f"{prefix}.{k}" if prefix else k
        present = k in data
        if node == "geometry":
            out[k] = _resolve_geometry(data.get(k), src) if present else None
        elif isinstance(node, dict):
            out[k] = _resolve(node, data.get(k, {}) if present else {}, src, path)
        elif present:
            out[k] = coerce(node, data[k], src, path)
        else:
            out[k] = copy.deepcopy(node.default)
    return out


def _resolve_geometry(items, src):
    schemas = geometry_schemas()
    if not isinstance(items, list) or not items:
        raise CaseError(src, "geometry", "expected a non-empty list of shapes")
    out = []
    for n, item in enumerate(items):
        path = f"geometry[{n}]"
        if not isinstance(item, dict) or "type" not in item:
            raise CaseError(src, path, "each shape needs a 'type'")
        t = item["type"]
        if t not in schemas:
            raise CaseError(src, f"{path}.type", f"unknown shape {t!r}; choose one of {', '.join(schemas)}")
        body = {k: v for k, v in item.items() if k != "type"}
        shape = _resolve(schemas[t], body, src, path)
        for k, leaf in schemas[t].items():
            if shape[k] is None and not leaf.nullable:
                raise CaseError(src, f"{path}.{k}", "missing required key")
        shape["type"] = t
        out.append(shape)
    return out


def _get(case, path):
    node = case
    for part in path.split("."):
        node = node[part]
    return node


def _check_consistency(case, src):
    """Cross-key checks that a single leaf cannot express."""
    for key in sorted(REQUIRED):
        if _get(case, key) is None:
            raise CaseError(src, key, "missing required key")
    lo, hi = case["domain"]["min"], case["domain"]["max"]
    if not (lo[0] < hi[0] and lo[1] < hi[1]):
        raise CaseError(src, "domain", "min must be below max in both coordinates")
    from . import boundaries, decomposition, diagnostics, geometry, initial, presets, snap, sources

    snap.snap(case, src)
    geometry.check_shapes(case, src)
    decomposition.check_periodic(case, src)
    sources.check_params(case, src)
    presets.check(case, src)
    initial.check(case, src)
    boundaries.check(case, src)
    diagnostics.check(case, src)


def load_case(path: str, overrides: list[str] | tuple = ()) -> dict:
    """Read, override, validate and fill the case at ``path``.

    ``overrides`` are ``key.path=value`` strings from the command line; ``value`` is
    parsed as YAML (``time.end=0.1``, ``scheme.source=high_source``).
    """
    if not os.path.isfile(path):
        raise CaseError(path, "", "no such case file")
    try:
        with open(path) as fh:
            data = yaml.safe_load(fh)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark else "YAML"
        raise CaseError(path, "", f"does not parse as YAML ({where}: {getattr(exc, 'problem', exc)})") from None
    if data is None:  # nothing but blanks and comments: say so, not "domain.max: missing"
        raise CaseError(path, "", "the case file is empty")
    if not isinstance(data, dict):
        raise CaseError(path, "", f"is not a mapping of keys (got a {_yaml_kind(data)})")
    from . import presets, snap

    presets.apply(data, overrides, path, apply_override)  # the overrides, then scheme.preset

    if isinstance(data, dict):
        snap.resolve_lengths(data, path)  # "a + b l0" lengths in metres at this spacing
    case = _resolve(schema(), data, path, "")
    _check_consistency(case, path)
    return case


def _yaml_kind(value) -> str:
    """The YAML name of what a file holds at its top level, for the one-line error."""
    return {list: "list", str: "string", bool: "boolean", int: "number", float: "number"}.get(
        type(value), type(value).__name__)


def apply_override(data: dict, item: str, src: str) -> None:
    """Set ``data[a][b] = value`` for the override text ``a.b=value``. A whole-number
    part indexes a list (``geometry.1.layers=2``: the second shape's ``layers``)."""
    key, _, text = item.partition("=")
    if not key or any(not p for p in key.split(".")):
        raise CaseError("command line", item, "an override is key.path=value")
    try:
        value = yaml.safe_load(text) if text.strip() else None
    except yaml.YAMLError:
        raise CaseError("command line", key, f"value {text!r} does not parse") from None
    if isinstance(value, str):
        try:  # YAML 1.1 reads 5e-4 (no dot) as text; on the command line it means a number
            value = float(value)
        except ValueError:
            pass
    parts = key.split(".")
    node = data
    for depth, p in enumerate(parts):
        last = depth == len(parts) - 1
        if isinstance(node, list):
            if not p.isdigit() or int(p) >= len(node):
                where = ".".join(parts[:depth]) or "the case"
                raise CaseError("command line", key, f"{where} is a list of {len(node)}: "
                                f"'{p}' is not an index of it (0 to {len(node) - 1})")
            p = int(p)
            if last:
                node[p] = value
            node = node[p]
            continue
        if last:
            node[p] = value
            break
        if p not in node or node[p] is None:
            node[p] = {}
        if not isinstance(node[p], (dict, list)):
            raise CaseError("command line", key, f"{p} is not a mapping")
        node = node[p]


def dump_case(case: dict) -> str:
    """The resolved case as YAML text, as stored in every output file (the scene as
    snapped; the record of the snapping, ``geometry_adjusted``, goes to run.json)."""
    case = {k: v for k, v in case.items() if k != "geometry_adjusted"}
    return yaml.safe_dump(case, sort_keys=False, default_flow_style=None)
