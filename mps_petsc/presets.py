"""Scheme presets: a whole scheme chosen by one case key, ``scheme.preset`` (issue 16).

A preset is a list of case keys with values (dotted paths, as on the command line).
``original`` is today's default scheme (thesis §2.2: original operators and source,
r_e = 2.1 l0, CG + BoomerAMG); ``lsmps`` the least-squares scheme (mps_petsc.lsmps,
Tamai & Koshizuka 2014; docs/lsmps.md): least-squares gradient, Laplacian (PPE, and
the viscous term) and divergence over r < 3.1 l0, the Δt-independent divergence
source (sources.DivergenceRelaxed), negative pressure allowed,
the free-surface test on the pnd of r_e = 2.1 l0 (``free_surface.radius``, see
model.Scheme), wall rows extrapolated from the fluid, dummies included
(``dummy_pressure``, mps_petsc.lsmps_walls), with the fluid's normal velocity
(``wall_normal_velocity: full``, lsmps_walls), the MPS row where a least-squares PPE
row's sum is below 0.25 of the MPS row's (``row_sum_min``, lsmps.positive_rows), the
collision model at 0.5 l0, against walls too (mps_petsc.collision; docs/lsmps.md, "The dam break"),
Fickian shifting (mps_petsc.shifting), GMRES + BoomerAMG for the non-symmetric PPE
(mps_petsc.ppe).

Which keys win (the layers, lowest first): code defaults < preset < keys written
beside it. "Beside it" is the layer the preset is written in:

- ``scheme.preset`` in the case file: the preset fills the keys the case file and the
  command line do not write (every key written there overrides one choice);
- ``scheme.preset=...`` on the command line: the preset replaces the case file's
  values of its keys (the file is the layer below), and the other command-line
  overrides still override the preset.

Validation (:func:`check`): a least-squares operator with a pair list shorter than
its fit (``particles.radius_ratio`` < 3.1), and CG for a non-symmetric Laplacian,
are one-line CaseErrors.
"""

from __future__ import annotations

import copy

from .errors import CaseError
from .schema import Leaf, non_negative, open_unit

# The preset's keys, applied to the raw case mapping before validation.
PRESETS: dict[str, dict[str, object]] = {
    "original": {
        "particles.radius_ratio": 2.1,
        "scheme.gradient": "original",
        "scheme.laplacian": "original",
        "scheme.viscosity": "original",
        "scheme.source": "original",
        "scheme.source_params": {},
        "scheme.negative_pressure": "clamp",
        "scheme.gradient_condition": None,
        "scheme.free_surface.radius": None,
        "scheme.shifting.enabled": False,
        "scheme.wall_condition": "ppe",
        "scheme.dummy_pressure": False,
        "scheme.surface_gradient": "fit",
        "scheme.surface_gradient_rcond": 0.0,
        "scheme.wall_normal_velocity": "none",
        "scheme.wall_velocity_support": 0.0,
        "scheme.wall_divergence": "fluid_mean",
        "scheme.row_sum_min": 0.0,
        "scheme.row_gain_max": 0.0,
        "diagnostics.ppe_rows": False,
    },
    "lsmps": {
        "particles.radius_ratio": 3.1,
        "scheme.gradient": "lsmps",
        "scheme.laplacian": "lsmps",
        "scheme.viscosity": "lsmps",
        "scheme.source": "divergence_relaxed",
        "scheme.source_params": {},
        "scheme.negative_pressure": "allow",
        "scheme.gradient_condition": None,
        "scheme.collision.distance": 0.5,
        # the same distance against walls: the preset's dam-break figures were measured so,
        # and with the shipped case's 0.7 l0 it stops at 0.331 s at 12 mm (pnd collapse)
        "scheme.collision.solid_distance": None,
        "scheme.free_surface.radius": 2.1,
        "scheme.shifting.enabled": True,
        "scheme.wall_condition": "extrapolated",
        "scheme.dummy_pressure": True,
        "scheme.surface_gradient": "first_order",
        "scheme.surface_gradient_rcond": 0.0,
        "scheme.wall_normal_velocity": "full",
        "scheme.wall_velocity_support": 0.0,
        "scheme.wall_divergence": "fluid_mean",
        "scheme.row_sum_min": 0.25,
        "scheme.row_gain_max": 0.0,
        "diagnostics.ppe_rows": True,  # the fit's fallbacks counted each diagnostics step (issue 16 item 1)
        "solver.ksp_type": "gmres",
        "solver.pc_type": "hypre",
    },
}


def scheme_keys() -> dict:
    """The schema keys this module adds to ``scheme`` (config._scheme_schema)."""
    return {
        "preset": Leaf("str", "original", choices=tuple(PRESETS)),
        # ppe: wall and body particles solve the PPE like fluid (thesis); neumann: their rows
        # are ∂P/∂m = (ρ/Δt)(ū* − u_w)·m through the least-squares fit; extrapolated:
        # P_w = Σ ω_j P_j + ρ Σ ω_j g·(x_w − x_j) over the fluid (module lsmps_walls)
        "wall_condition": Leaf("str", "ppe", choices=("ppe", "neumann", "extrapolated")),
        # dummies carry the extrapolated wall pressure too, so that the fluid's fits near a
        # wall see as many pressure-carrying layers as inside (module lsmps_walls)
        "dummy_pressure": Leaf("bool", False),
        # fit: the scheme's gradient everywhere; first_order: at fluid particles on or next to
        # a free surface, the pressure gradient of the least-squares fit's linear part
        # (lsmps.first_order_rows; needs scheme.gradient: lsmps; module timestep)
        "surface_gradient": Leaf("str", "fit", choices=("fit", "first_order")),
        # first_order only: no gradient where the first-order fit's 2 × 2 moment matrix has
        # rcond₁ below this (0: every invertible one; the 5-term fit's own fallback uses 1e-3)
        "surface_gradient_rcond": Leaf("float", 0.0, non_negative),
        # none: P_w = Σ ω_j [P_j + ρ g·(x_w − x_j)]; approach / full: plus (ρ/Δt) v_j m·(x_w − x_j),
        # v_j = (u*_j − u_w − Δt g)·m, min(v_j, 0) for approach, for gap only the part that would
        # close the gap to the wall less l0/2 within the step, for near the full v_j of the fluid
        # within 1.5 l0 of the wall particle only (extrapolated only; module lsmps_walls)
        "wall_normal_velocity": Leaf("str", "none", choices=("none", "approach", "full", "gap", "near")),
        # f: the normal-velocity term's weights are w_wj / max(Σ_k w_wk, f n0) instead of
        # w_wj / Σ_k w_wk, so a wall row that a few distant fluid particles reach holds them
        # with their share of a full support, not all of it (0: off; module lsmps_walls)
        "wall_velocity_support": Leaf("float", 0.0, non_negative),
        # the velocity the source's ∇·u* reads at a fluid-side wall row: fluid_mean, ū* (the
        # fluid's w-weighted mean); normal: ū* with its normal part replaced by the wall's,
        # (u_w + Δt g)·m (module lsmps_walls, divergence_velocity; wall_condition != ppe)
        "wall_divergence": Leaf("str", "fluid_mean", choices=("fluid_mean", "normal")),
        # η: a least-squares PPE row with Σ_j c_ij < η Σ_j c^MPS_ij takes the original MPS row
        # (lsmps.positive_rows; 0: off; needs scheme.laplacian: lsmps)
        "row_sum_min": Leaf("float", 0.0, non_negative),
        # κ: a least-squares PPE row with Σ_j |c_ij| > κ Σ_j c_ij (its gain over the
        # neighbours' pressures) takes the original MPS row too (lsmps.positive_rows; 0: off)
        "row_gain_max": Leaf("float", 0.0, non_negative),
        "shifting": {
            # Lind et al. 2012 particle shifting (mps_petsc.shifting); off in 'original'.
            "enabled": Leaf("bool", False),
            # δr = −D∇C, D = coefficient·l0|u|Δt + constant·l0², |δr| ≤ max·l0 (module shifting)
            "coefficient": Leaf("float", 2.0, non_negative),
            "constant": Leaf("float", 0.0, non_negative),
            "max": Leaf("float", 0.1, open_unit),
        },
    }


def free_surface_keys() -> dict:
    """Keys added to ``scheme.free_surface``: ``radius`` (in l0; null: r_e) of the pnd
    the surface test n < β n0 reads (model.Scheme), ``centroid`` (in l0; null: off),
    the neighbourhood-centroid test beside it (timestep._free_surface), and ``cone``,
    which narrows that test to particles with empty space beyond them."""
    return {"radius": Leaf("float", None, lambda v: None if v > 1 else "must be > 1", nullable=True),
            # also surface (fluid only): the w-weighted centroid of the neighbours within that
            # radius lies more than this (in l0) from the particle (timestep._free_surface)
            "centroid": Leaf("float", None, lambda v: None if 0 < v < 1 else "must lie in (0, 1)",
                             nullable=True),
            # the centroid test spares a compressed particle (pnd ≥ n0) with a neighbour in the
            # 90° cone pointing away from the centroid: fluid beyond it (timestep.cone_occupied)
            "cone": Leaf("bool", False)}


def _has(data: dict, path: str) -> bool:
    node = data
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            return False
        node = node[part]
    return True


def _set(data: dict, path: str, value) -> None:
    parts = path.split(".")
    node = data
    for p in parts[:-1]:
        if not isinstance(node.get(p), dict):
            node[p] = {}
        node = node[p]
    node[parts[-1]] = copy.deepcopy(value)


def _name(data: dict, src: str):
    scheme = data.get("scheme")
    name = scheme.get("preset") if isinstance(scheme, dict) else None
    if name is None:
        return None
    if name not in PRESETS:
        raise CaseError(src, "scheme.preset", f"unknown value {name!r}; choose one of {', '.join(PRESETS)}")
    return name


def apply(data: dict, overrides, src: str, apply_override) -> None:
    """Apply the command line ``overrides`` and the preset to the raw case ``data``
    (in place), in the order of the module docstring."""
    cli = [o for o in overrides if o.partition("=")[0].strip() == "scheme.preset"]
    for item in cli:  # the command line's preset replaces the file's values of its keys
        apply_override(data, item, src)
    name = _name(data, src)
    if cli and name is not None:
        for path, value in PRESETS[name].items():
            _set(data, path, value)
    for item in overrides:
        if item not in cli:
            apply_override(data, item, src)
    if not cli and name is not None:  # in the file: fill what nothing wrote
        for path, value in PRESETS[name].items():
            if not _has(data, path):
                _set(data, path, value)


def check(case: dict, src: str) -> None:
    """One-line CaseErrors: a least-squares operator whose fit the pair list does not
    reach, and CG (case file) for a non-symmetric PPE Laplacian."""
    from . import operators

    s, ratio = case["scheme"], case["particles"]["radius_ratio"]
    for key, table in (("gradient", operators.GRADIENTS), ("laplacian", operators.LAPLACIANS),
                       ("viscosity", operators.VISCOSITIES)):
        need = getattr(table[s[key]], "min_radius_ratio", None)
        if need is not None and ratio < need * (1 - 1e-12):
            raise CaseError(src, "particles.radius_ratio",
                            f"is {ratio:g} but scheme.{key}: {s[key]} fits over r < {need:g} l0; "
                            f"set it >= {need:g} (scheme.preset: lsmps does)")
    if s["wall_condition"] != "ppe" and ratio < 3.1 * (1 - 1e-12):
        raise CaseError(src, "particles.radius_ratio", f"is {ratio:g} but scheme.wall_condition: {s['wall_condition']} "
                        f"belongs to the least-squares scheme (fit over r < 3.1 l0); set it >= 3.1")
    if s["dummy_pressure"] and s["wall_condition"] != "extrapolated":
        raise CaseError(src, "scheme.dummy_pressure", f"needs scheme.wall_condition: extrapolated, "
                        f"not {s['wall_condition']}")
    if s["wall_normal_velocity"] != "none" and s["wall_condition"] != "extrapolated":
        raise CaseError(src, "scheme.wall_normal_velocity", f"needs scheme.wall_condition: extrapolated, "
                        f"not {s['wall_condition']}")
    if s["wall_velocity_support"] > 0 and s["wall_normal_velocity"] == "none":
        raise CaseError(src, "scheme.wall_velocity_support", "weights the wall rows' normal-velocity term; "
                        "it needs scheme.wall_normal_velocity: approach, full, gap or near, not none")
    if s["wall_divergence"] != "fluid_mean" and s["wall_condition"] == "ppe":
        raise CaseError(src, "scheme.wall_divergence", "needs scheme.wall_condition: extrapolated or neumann, "
                        "not ppe")
    for key in ("row_sum_min", "row_gain_max"):
        if s[key] > 0 and s["laplacian"] != "lsmps":
            raise CaseError(src, f"scheme.{key}", f"bounds the least-squares Laplacian's rows; "
                            f"it needs scheme.laplacian: lsmps, not {s['laplacian']}")
    if 0 < s["row_gain_max"] < 1:
        raise CaseError(src, "scheme.row_gain_max", f"is a bound on Σ|c|/Σc, which is at least 1 for every "
                        f"row with a positive sum; {s['row_gain_max']} would replace every row (0: off)")
    if s["surface_gradient_rcond"] > 0 and s["surface_gradient"] != "first_order":
        raise CaseError(src, "scheme.surface_gradient_rcond", f"bounds the first-order surface gradient; "
                        f"it needs scheme.surface_gradient: first_order, not {s['surface_gradient']}")
    if s["surface_gradient"] == "first_order" and s["gradient"] != "lsmps":
        raise CaseError(src, "scheme.surface_gradient", f"first_order is the least-squares fit's; "
                        f"it needs scheme.gradient: lsmps, not {s['gradient']}")
    symmetric = getattr(operators.LAPLACIANS[s["laplacian"]], "symmetric", True)
    if str(case["solver"].get("ksp_type", "")).lower() == "cg":
        if not symmetric:
            raise CaseError(src, "solver.ksp_type", f"cg needs a symmetric matrix but scheme.laplacian: "
                            f"{s['laplacian']} is not; use gmres (its default) or bcgs")
        if s["wall_condition"] != "ppe":
            # Measured: SPHERIC Test 6 with wall_condition: extrapolated and the case's CG
            # stopped at the first step with DIVERGED_INDEFINITE_PC.
            raise CaseError(src, "solver.ksp_type", f"cg needs a symmetric matrix but the wall rows of "
                            f"scheme.wall_condition: {s['wall_condition']} are not Laplacian rows; "
                            f"use gmres (the default) or bcgs")
