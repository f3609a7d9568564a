"""The case file: schema, defaults, validation and command-line overrides.

A case is one YAML file (contract in the project notes, §5). Every key has its
default here and nowhere else; unknown keys, wrong types and values out of range
are errors that name the file and the key path in one line (:class:`CaseError`).
Validation is pure and deterministic, so every rank reaches the same verdict
without communicating.
"""

from __future__ import annotations

import copy
import os
from dataclasses import dataclass
from typing import Any, Callable

import yaml


class CaseError(Exception):
    """A case file or command-line value is wrong. ``str(e)`` is the one line shown."""

    def __init__(self, source: str, key: str, message: str):
        self.source, self.key, self.message = source, key, message
        where = f"{source}: {key}: " if key else f"{source}: "
        super().__init__(where + message)


# --------------------------------------------------------------------------------------
# Leaf types
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Leaf:
    """A scalar or short-vector key: its kind, default and range check."""

    kind: str  # float | int | bool | str | vec2 | bool2 | dict | any
    default: Any = None
    check: Callable[[Any], str | None] | None = None  # returns an error text or None
    nullable: bool = False
    choices: tuple = ()


def positive(v):
    return None if v > 0 else "must be > 0"


def non_negative(v):
    return None if v >= 0 else "must be >= 0"


def open_unit(v):
    return None if 0 < v < 1 else "must lie in (0, 1)"


def above_one(v):
    return None if v > 1 else "must be > 1"


def _coerce(leaf: Leaf, value, src, key):
    """Return ``value`` converted to the leaf's kind, or raise CaseError."""
    if value is None:
        if leaf.nullable:
            return None
        raise CaseError(src, key, "must not be null")
    k = leaf.kind
    if k == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise CaseError(src, key, f"expected a number, got {value!r}")
        value = float(value)
        if value != value or value in (float("inf"), float("-inf")):
            raise CaseError(src, key, "must be finite")
    elif k == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise CaseError(src, key, f"expected an integer, got {value!r}")
    elif k == "bool":
        if not isinstance(value, bool):
            raise CaseError(src, key, f"expected true or false, got {value!r}")
    elif k == "str":
        if not isinstance(value, str):
            raise CaseError(src, key, f"expected a string, got {value!r}")
        if leaf.choices and value not in leaf.choices:
            raise CaseError(src, key, f"unknown value {value!r}; choose one of {', '.join(leaf.choices)}")
    elif k == "vec2":
        if not (isinstance(value, (list, tuple)) and len(value) == 2):
            raise CaseError(src, key, f"expected a list of two numbers, got {value!r}")
        out = []
        for c in value:
            if isinstance(c, bool) or not isinstance(c, (int, float)):
                raise CaseError(src, key, f"expected a list of two numbers, got {value!r}")
            out.append(float(c))
        value = out
    elif k == "bool2":
        if not (isinstance(value, (list, tuple)) and len(value) == 2 and all(isinstance(c, bool) for c in value)):
            raise CaseError(src, key, f"expected a list of two booleans, got {value!r}")
        value = list(value)
    elif k == "dict":
        if not isinstance(value, dict):
            raise CaseError(src, key, f"expected a mapping, got {value!r}")
        value = dict(value)
    if leaf.check is not None and k in ("float", "int"):
        err = leaf.check(value)
        if err:
            raise CaseError(src, key, err)
    return value


# --------------------------------------------------------------------------------------
# The schema. Names of variants come from the registries, which are imported lazily
# to keep this module free of numerical code.
# --------------------------------------------------------------------------------------
def _scheme_schema():
    from . import operators, sources

    return {
        "gradient": Leaf("str", "original", choices=tuple(operators.GRADIENTS)),
        "laplacian": Leaf("str", "original", choices=tuple(operators.LAPLACIANS)),
        "viscosity": Leaf("str", "original", choices=tuple(operators.VISCOSITIES)),
        "source": Leaf("str", "original", choices=tuple(sources.SOURCES)),
        "source_params": Leaf("dict", {}),
        "free_surface": {
            "beta": Leaf("float", 0.97, open_unit),
            "min_neighbours": Leaf("float", 0.5, open_unit),
        },
        "negative_pressure": Leaf("str", "clamp", choices=("clamp", "allow")),
        "gradient_condition": Leaf("float", None, open_unit, nullable=True),
        "collision": {
            "distance": Leaf("float", None, open_unit, nullable=True),  # in l0; null = off
            "restitution": Leaf("float", 0.2, lambda v: None if 0 <= v <= 1 else "must lie in [0, 1]"),
        },
    }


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
            out[k] = _coerce(node, data[k], src, path)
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


def resolve_params(schema: dict, params, src: str, prefix: str) -> dict:
    """Validate a component's flat parameter mapping against ``schema`` (Leaf per key):
    unknown keys, wrong types and missing required keys (default None, not nullable)
    are errors naming ``prefix.key``; absent keys take their defaults. Used by the
    boundary components and the diagnostics that take parameters."""
    if not isinstance(params, dict):
        raise CaseError(src, prefix, "expected a mapping of parameters")
    for k in params:
        if k not in schema:
            raise CaseError(src, f"{prefix}.{k}", "unknown key")
    out = {}
    for k, leaf in schema.items():
        if k in params:
            out[k] = _coerce(leaf, params[k], src, f"{prefix}.{k}")
        elif leaf.default is None and not leaf.nullable:
            raise CaseError(src, f"{prefix}.{k}", "missing required key")
        else:
            out[k] = copy.deepcopy(leaf.default)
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
    from . import boundaries, decomposition, diagnostics, geometry, sources

    geometry.check_shapes(case, src)
    decomposition.check_periodic(case, src)
    sources.check_params(case, src)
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
    if data is None:
        data = {}
    for item in overrides:
        apply_override(data, item, path)
    case = _resolve(schema(), data, path, "")
    _check_consistency(case, path)
    return case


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
    """The resolved case as YAML text, as stored in every output file."""
    return yaml.safe_dump(case, sort_keys=False, default_flow_style=None)
