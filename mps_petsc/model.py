"""What the time step reads from a case, resolved once at set-up.

:class:`Physics` holds the fluid's constants, :class:`Scheme` the choices of the MPS
scheme (operators, free-surface test, pressure clamp, gradient condition, collision).
The step (module timestep) reads these and never the case dict, so a misspelt key
fails when the simulation is built, not a thousand steps in, and the step's
arithmetic does not hide behind dictionary look-ups.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from . import lsmps, operators


@dataclass(frozen=True)
class Physics:
    """ρ, ν and g⃗ of the case (``physics``)."""

    density: float  # ρ, kg/m³
    viscosity: float  # kinematic ν, m²/s
    gravity: np.ndarray  # g⃗, m/s² (read-only)

    @classmethod
    def from_case(cls, case: dict) -> "Physics":
        p = case["physics"]
        gravity = np.array(p["gravity"], dtype=np.float64)
        gravity.flags.writeable = False
        return cls(p["density"], p["viscosity"], gravity)


@dataclass(frozen=True)
class Scheme:
    """The scheme's choices (``scheme``), with the operators looked up by name."""

    gradient: Callable  # ∇P operator, operators.GRADIENTS
    laplacian: Callable  # PPE Laplacian coefficients, operators.LAPLACIANS
    viscosity: Callable  # viscous coefficients a_ij, operators.VISCOSITIES
    implicit_viscosity: bool  # u* from the viscous KSP (implicit viscosity and ν > 0)
    ghost_pressure_minimum: bool  # the gradient reads φ̂_j of neighbours (CMPS as printed)
    global_pressure_minimum: bool  # the gradient reads one φ̌ = min P over all ranks (consistent CMPS)
    beta: float  # free surface where n* < β n0 (eq. 2.25)
    min_neighbours: float  # ... or (fluid) fewer PPE neighbours than this times N0
    clamp_negative_pressure: bool  # original MPS: P < 0 set to 0 after the solve
    gradient_condition: float | None  # no ∇P where n* ≤ this times n0 (eq. 3.7); None: off
    collision_distance: float | None  # in l0; None: no collision model
    restitution: float  # of the collision model
    collision_solid_distance: float | None  # in l0, fluid–solid pairs; None: collision_distance
    # Issue 16 (scheme.preset: lsmps). The PPE sources' ∇·u*: the least-squares
    # divergence with the least-squares gradient (Tamai & Koshizuka 2014), the MPS
    # divergence (operators.divergence) otherwise.
    divergence: Callable = operators.divergence
    symmetric_laplacian: bool = True  # False: the PPE is assembled and solved as non-symmetric
    surface_ratio: float | None = None  # free-surface pnd radius in l0 (None: r_e)
    surface_centroid: float | None = None  # also surface where the neighbours' centroid is this far (l0)
    surface_cone: bool = False  # ... but not where compressed with fluid beyond (timestep.cone_occupied)
    shifting: dict | None = None  # scheme.shifting when enabled (module shifting), else None
    wall_condition: str = "ppe"  # ppe | neumann | extrapolated: the wall rows (module lsmps_walls)
    dummy_pressure: bool = False  # dummies carry the wall rows' pressure too (lsmps_walls; lsmps preset)
    surface_gradient: str = "fit"  # fit | first_order: ∇P in the free-surface band (timestep._gradient)
    surface_gradient_rcond: float = 0.0  # first_order: no gradient where rcond₁(M1) is below this; 0: off
    wall_normal_velocity: str = "none"  # none | approach | full | gap | near: the extrapolated wall rows' u·n term (lsmps_walls)
    wall_velocity_support: float = 0.0  # f: that term's weights w_wj / max(Σ_k w_wk, f n0); 0: w_wj / Σ_k w_wk
    wall_divergence: str = "fluid_mean"  # fluid_mean | normal: the wall rows' velocity in ∇·u* (lsmps_walls)
    row_sum_min: float = 0.0  # η of lsmps.positive_rows (PPE rows with Σc < η Σc_MPS take the MPS row); 0: off
    row_gain_max: float = 0.0  # κ of lsmps.positive_rows (PPE rows with Σ|c| > κ Σc take the MPS row); 0: off

    @property
    def fluid_side_walls(self) -> bool:
        """Whether the wall rows are the fluid's (neumann, extrapolated): walls are then
        never free surface, and the source's ∇·u* reads ū* at them (lsmps_walls)."""
        return self.wall_condition != "ppe"

    @property
    def symmetric_ppe(self) -> bool:
        """Whether the PPE's rows as assembled are symmetric: the Laplacian's, and wall
        rows that are not Laplacian rows (the fluid-side wall conditions) break it."""
        return self.symmetric_laplacian and not self.fluid_side_walls

    @classmethod
    def from_case(cls, case: dict) -> "Scheme":
        s = case["scheme"]
        return cls(
            gradient=operators.GRADIENTS[s["gradient"]],
            laplacian=operators.LAPLACIANS[s["laplacian"]],
            viscosity=operators.VISCOSITIES[s["viscosity"]],
            implicit_viscosity=s["viscosity"] in operators.IMPLICIT_VISCOSITIES and case["physics"]["viscosity"] > 0,
            ghost_pressure_minimum=s["gradient"] == "cmps_printed",
            global_pressure_minimum=s["gradient"] == "cmps",
            beta=s["free_surface"]["beta"],
            min_neighbours=s["free_surface"]["min_neighbours"],
            clamp_negative_pressure=s["negative_pressure"] == "clamp",
            gradient_condition=s["gradient_condition"],
            collision_distance=s["collision"]["distance"],
            restitution=s["collision"]["restitution"],
            collision_solid_distance=s["collision"]["solid_distance"],
            divergence=lsmps.divergence if s["gradient"] == "lsmps" else operators.divergence,
            symmetric_laplacian=getattr(operators.LAPLACIANS[s["laplacian"]], "symmetric", True),
            surface_ratio=s["free_surface"]["radius"],
            surface_centroid=s["free_surface"]["centroid"],
            surface_cone=s["free_surface"]["cone"],
            shifting=dict(s["shifting"]) if s["shifting"]["enabled"] else None,
            wall_condition=s["wall_condition"],
            dummy_pressure=s["dummy_pressure"],
            surface_gradient=s["surface_gradient"],
            surface_gradient_rcond=s["surface_gradient_rcond"],
            wall_normal_velocity=s["wall_normal_velocity"],
            wall_velocity_support=s["wall_velocity_support"],
            wall_divergence=s["wall_divergence"],
            row_sum_min=s["row_sum_min"],
            row_gain_max=s["row_gain_max"],
        )
