"""Write the flow-around-a-square cases (thesis §4.2) from one channel design.

    .venv/bin/python run_scripts/make_square_cases.py      # rewrites cases/square_*.yaml

The thesis's Figure 4.4 (the channel, with its dimensions) is lost in the text we
have, so the channel is chosen here to match its particle counts with one design for
every case, which keeps the cases comparable:

* channel length 35 l0 (0.581 m at l0 = 0.0166 m) between the outlet (x = 0, left)
  and the inlet (right): the flow runs right to left, as in the thesis;
* a gap of 5 l0 (0.083 m) between the floor and the bottom of the square;
* water depth = gap + side + "solid depth", the thesis's submergence of the body's
  top below the undisturbed surface (0.05, 0.15, 0.10 m for Cases 1, 2, 3);
* the square's downstream face 13 l0 (Case 3; 14 l0 for the small square) from the
  outlet, so the wake has as much room as the upstream flow has ahead of it;
* a gate above the inlet: a wall as wide as the inflow's columns (3 l0) from the
  water's surface 0.3 m up. The body's drag must be balanced by a higher level
  upstream (about ρg h Δh = F, Δh ≈ 4 cm at C_d = 2), and the starting surge rises
  further; without the gate that water rose above the inflow's top (0.33–0.40 m
  against 0.282 m at the inlet by t = 0.75–1 s, measured at l0 = 16.6, 8.3 and
  4.15 mm) and spilled back over the inflow and off the end of the floor; at
  l0 = 4.15 mm a particle above the inlet was stopped by the speed check at t = 0.95 s. With
  the gate the inflow enters beneath it, as under a sluice.

Particle counts (thesis in brackets): Case 1 376 (369), Case 2 586 (579), Case 3
and square_546 559 (546), square_2281 at l0 = 0.0083 m 2236 (2281): within 2.5%.
Finer, beyond the thesis: 8944 at l0 = 4.15 mm and 35 776 at 2.075 mm (the same
channel). The deep channel (square_deep_546_stabilised; 20 % blockage, 1.59 m long,
0.5 m deep): 2844 at 16.6 mm, 11 376 at 8.3 mm, 45 504 at 4.15 mm.

Other spacings are not written as files: the lengths of the discretisation (floor
layers, the gate's width) are written in spacings ("-4 l0", "0.581 + 3 l0") and every
face is snapped to the lattice of the run's spacing (mps_petsc/snap.py), so
``particles.spacing=0.00415`` on square_546.yaml gives the 4.15 mm channel above (the
stabilised cases add ``scheme.source_params.relaxation_time=`` tau_for(l0)).
"""

from __future__ import annotations

import os

import yaml

HERE = os.path.dirname(os.path.abspath(__file__))
CASES = os.path.join(HERE, "..", "cases")

# The model of the thesis's Cases 1–3 and scenario 3: CMPS, HS, HL, HV and ECS.
SCENARIO = {
    1: {"gradient": "cmps_printed", "laplacian": "original", "viscosity": "original", "source": "high_source"},
    2: {"gradient": "cmps_printed", "laplacian": "high_order", "viscosity": "high_order", "source": "high_source"},
    3: {"gradient": "cmps_printed", "laplacian": "high_order", "viscosity": "high_order", "source": "ecs"},
}
# The thesis's proposed model (§3.2, §4.2.4) with the operators the thesis gives it
# (line numbers of the thesis's text). §3.2 builds on "the original MPS method
# (equation 2.24)" (line 514) and sets its gradient condition (3.7) against "the
# original MPS gradient" (line 532); the algorithm's step 7 takes the gradient from
# "the original equation 2.21 or its variants" (line 485); the runs keep "the same
# initial conditions as in the previous scenario" (line 653, and line 665 for 2281
# particles), which are Δt, l0, r_e, the count, v and L, and name no operator; CMPS,
# HL and HV are never named for the proposed model. So: the original gradient (2.21),
# Laplacian (2.22) and viscous term; the source (3.6) (line 520) with the thesis's α,
# β1, β2, γ (line 522); negative pressure allowed (line 514); the gradient condition
# (3.7) at 0.95 n0 (lines 530–532); Dirichlet P = 0 exactly where (2.25) puts it
# (n* < β n0, lines 347–353), with no neighbour-count test (min_neighbours 0): a block
# of the PPE left with no Dirichlet row is pinned instead (mps_petsc/ppe_blocks.py).
# Drag by surface pressure: the original gradient's pair share is no force.
PROPOSED = {"gradient": "original", "laplacian": "original", "viscosity": "original", "source": "proposed",
            "source_params": {"alpha": 0.1, "beta1": 0.01, "beta2": 0.01, "gamma": 0.97},
            "negative_pressure": "allow", "gradient_condition": 0.95,
            "free_surface": {"beta": 0.97, "min_neighbours": 0.0}}
# The project's earlier pairing, not the thesis's: the proposed source on the operators
# of the thesis's scenarios 1–3 (CMPS as printed, HL, HV), with the neighbour-count
# surface test at 0.5; kept as a named variant for comparison
# (cases/square_546_cmps_hl.yaml; 2281 particles by particles.spacing=0.0083).
PROPOSED_CMPS_HL = dict(PROPOSED, gradient="cmps_printed", laplacian="high_order", viscosity="high_order",
                        free_surface={"beta": 0.97, "min_neighbours": 0.5})


# Beyond the thesis: the proposed model made to survive, each change measured on
# square_546 at Δt = 1e-4 s (the proposed source on CMPS, HL and HV, now
# square_546_cmps_hl, stopped at t ≈ 0.08 s, a particle pushed into the square; see
# the variant study):
# * original gradient and Laplacian: CMPS does not keep the still tank at rest
#   (mean ½|u|² 0.1 J/kg against 5e-4 with the original gradient), and HL as published
#   is not consistent (docs/operators.md);
# * density relaxation τ = 2.24 ms at l0 = 16.6 mm (sources.density_relaxation): the
#   proposed source does not restore n0, so compressed regions collapse (n*/n0 = 2 by
#   t = 0.13–0.27 s). τ scales with l0 (tau_for): the term restores a particle-scale
#   density error in τ, so it answers like a fluid with a sound speed of l0/τ = 7.4 m/s,
#   about 7 times the free stream, and that ratio is kept at every spacing (as a
#   weakly compressible model keeps its sound speed). With τ = 2.24 ms held fixed,
#   l0/τ falls below the stream speed at l0 = 2.075 mm and the inflow's columns
#   compress the fluid at the inlet's floor corner to n*/n0 = 2 by t = 0.035 s
#   (measured; with τ = 1.12 or 0.56 ms it ran past t = 0.06 s, as far as it was run);
# * collision at 0.5 l0 (as the dam break): without it, pnd collapse by 0.27 s;
# * buffered outlet (boundaries.Outflow): the deleting outlet drains the channel;
# * drag by surface pressure (forces): the original gradient's pair share is no force.
STABILISED = {"gradient": "original", "laplacian": "original", "viscosity": "original", "source": "proposed",
              "source_params": {"alpha": 0.1, "beta1": 0.01, "beta2": 0.01, "gamma": 0.97},  # + tau_for(l0)
              "negative_pressure": "allow", "gradient_condition": 0.95,
              "collision": {"distance": 0.5, "restitution": 0.2}}


TAU_L0 = 2.24e-3 / 0.0166  # τ per metre of l0: l0/τ = 7.4 m/s at every spacing


def tau_for(l0: float) -> float:
    """The stabilised model's density relaxation time at spacing l0 (see STABILISED)."""
    return round(TAU_L0 * l0, 10)


def r(v: float) -> float:
    return round(v, 10)


def channel(name, l0, side_cells, submergence_cells, speed, dt, scheme, comment, end=1.0, stabilised=False,
            length_cells=35, gap_cells=5, downstream_cells=None):
    """A case dict for a square of side ``side_cells`` l0 whose top is
    ``submergence_cells`` l0 below the surface, in the shared channel design. The
    channel's length, the gap under the square and the distance from the outlet to
    the square's downstream face are given in cells of the thesis spacing (16.6 mm)."""
    scale = round(0.0166 / l0)  # 1 at the thesis spacing, 2 at half of it
    nx, gap = length_cells * scale, gap_cells * scale
    depth = gap + side_cells + submergence_cells
    length, height = nx * l0, depth * l0
    if downstream_cells is None:
        downstream_cells = 13 if side_cells == 6 * scale else 14
    downstream = downstream_cells * scale
    x0, y0 = downstream * l0, gap * l0
    side = side_cells * l0
    buffer = 3  # inflow columns: ⌈r_e/l0⌉ at r_e = 2.1 l0
    floor_hi = f"{r(length)} + {buffer + 4} l0"
    gate_rows = round(0.3 / l0)
    sch = {"free_surface": {"beta": 0.97, "min_neighbours": 0.5}, "negative_pressure": "clamp", "gradient_condition": None,
           "source_params": {}, "collision": {"distance": None}}
    sch.update(scheme)
    if "collision" in scheme:
        sch["collision"] = dict(scheme["collision"])
    case = {
        "name": name,
        "physics": {"density": 1000.0, "viscosity": 1.0e-6, "gravity": [0.0, -9.81]},
        "particles": {"spacing": l0, "radius_ratio": 2.1},
        "time": {"end": end, "dt": dt, "cfl": None},
        "scheme": sch,
        "domain": {"min": [r(-0.2), r(-0.1)], "max": [r(length + 0.3), r(height + 0.6)]},
        "geometry": [
            {"type": "fluid_block", "min": [0.0, 0.0], "max": [r(length), r(height)], "velocity": [-speed, 0.0],
             "name": "water"},
            {"type": "square_body", "center": [r(x0 + side / 2), r(y0 + side / 2)], "side": r(side), "name": "square"},
            # Lengths of the discretisation in spacings (mps_petsc/snap.py), so that a
            # spacing override keeps two wall and two dummy layers, the floor's 4 l0 and
            # 7 l0 beyond the ends and the gate as wide as the inflow's columns.
            {"type": "solid_block", "min": ["-4 l0", "-2 l0"], "max": [floor_hi, 0.0], "kind": "wall",
             "name": "floor"},
            {"type": "solid_block", "min": ["-4 l0", "-4 l0"], "max": [floor_hi, "-2 l0"],
             "kind": "dummy", "name": "floor_dummies"},
            {"type": "solid_block", "min": [r(length), r(height)], "max": [f"{r(length)} + {buffer} l0",
             r(height + gate_rows * l0)], "kind": "wall", "name": "inlet_gate"},
        ],
        "boundaries": {
            "inflow": {"x": r(length), "velocity": [-speed, 0.0], "y_min": 0.0, "y_max": r(height)},
            "outflow": {"x": 0.0, "side": "min"},
            "moving_floor": {"shape": ["floor", "floor_dummies"], "velocity": [-speed, 0.0]},
        },
        "diagnostics": {"every": 10, "drag": {"body": "square", "velocity": [-speed, 0.0], "length": r(side),
                                              "average_from": 0.2},
                        "surface_profile": {"times": [0.25, 0.5, 0.75, 1.0], "x_min": 0.0, "x_max": r(length)},
                        # The open-channel momentum balance (mps_petsc/momentum_balance.py): one
                        # section 6 cells inside the inlet, one 5 cells from the outlet, strips of
                        # 4 cells; the drag must equal the drop of momentum flux between them.
                        "momentum_balance": {"upstream_x": r(length - 6 * scale * l0),
                                             "downstream_x": r(5 * scale * l0), "strip": r(4 * scale * l0)}},
        "output": {"dir": f"out/{name}", "every": 0.05},
        "solver": {"ksp_type": "cg", "pc_type": "hypre", "ksp_rtol": 1.0e-8},
    }
    if stabilised:
        case["boundaries"]["outflow"].update({"buffer": True, "velocity": [-speed, 0.0]})
        case["diagnostics"]["drag"]["method"] = "surface_pressure"
    head = (f"# {comment}\n# Channel design and particle counts: run_scripts/make_square_cases.py (this file is "
            f"written by it).\n# l0 = {l0} m, square side {side:.4f} m ({side_cells} l0), top {submergence_cells} l0 "
            f"= {submergence_cells * l0:.4f} m below the surface,\n# water depth {height:.4f} m, channel "
            f"{length:.4f} m, free stream {speed} m/s (right to left), dt = {dt} s,\n# blockage (side / depth) "
            f"{side_cells / depth:.0%}.\n")
    return head, case


def write(fname, head, case):
    with open(os.path.join(CASES, fname), "w") as fh:
        fh.write(head)
        fh.write(yaml.safe_dump(case, sort_keys=False, default_flow_style=None, width=110))


def main():
    l0 = 0.0166
    thesis = "thesis §4.2"
    write("square_case1.yaml", *channel(
        "square_case1", l0, 3, 3, 2.081, 1.0e-3, SCENARIO[3],
        f"Case 1 of {thesis}: small square (L = 3 l0 = 0.05 m), solid depth 0.05 m, v = 2.081 m/s, "
        "369 fluid particles in the thesis;\n# CMPS + HS + HL + HV + ECS, negative pressure clamped. Thesis: survived "
        "495 ms (dt 1e-3) / 189 ms (dt 1e-4), mean Cd 0.47 / 0.62."))
    write("square_case2.yaml", *channel(
        "square_case2", l0, 3, 9, 1.0405, 1.0e-3, SCENARIO[3],
        f"Case 2 of {thesis}: small square, deeper (solid depth 0.15 m), v = 1.0405 m/s, 579 fluid particles in "
        "the thesis;\n# CMPS + HS + HL + HV + ECS. Thesis: survived 873 ms / 54 ms, mean Cd 0.47 / 4.95."))
    write("square_case3.yaml", *channel(
        "square_case3", l0, 6, 6, 1.0405, 1.0e-3, SCENARIO[3],
        f"Case 3 of {thesis}: square of side 6 l0 = 0.1 m, solid depth 0.10 m, v = 1.0405 m/s, 546 fluid "
        "particles in the thesis;\n# CMPS + HS + HL + HV + ECS. Thesis: survived 72 ms / 63 ms, mean Cd 4.31 / 17.06."))
    proposed_note = ("\n# The proposed model (thesis §3.2, §4.2.4) with the thesis's operators: the original gradient "
                     "(2.21), Laplacian (2.22)\n# and viscous term (§3.2 builds on 'the original MPS method', thesis "
                     "line 514; (3.7) against 'the original MPS gradient',\n# line 532; step 7, line 485; 'the same "
                     "initial conditions as in the previous scenario', line 653); source (3.6)\n# (line 520) with "
                     "alpha = 0.1, beta1 = beta2 = 0.01, gamma = beta = 0.97 (line 522); negative pressure allowed "
                     "(line 514);\n# gradient condition (3.7) at 0.95 n0 (lines 530-532); Dirichlet P = 0 exactly where "
                     "(2.25) puts it (lines 347-353),\n# no neighbour-count test (min_neighbours 0; blocks with no "
                     "Dirichlet row are pinned). Drag by surface pressure.\n# Thesis: 1 s, mean Cd 2.1.")

    def proposed(name, sp, model, comment):
        head, case = channel(name, sp, 6 * round(0.0166 / sp), 6 * round(0.0166 / sp), 1.0405, 1.0e-4, model,
                             comment)
        if model["gradient"] == "original":
            case["diagnostics"]["drag"]["method"] = "surface_pressure"
        return head, case

    write("square_546.yaml", *proposed(
        "square_546", l0, PROPOSED,
        f"Case 3's set-up ({thesis}) with the proposed model at dt = 1e-4 s, 546 fluid particles in the thesis." + proposed_note))
    write("square_546_cmps_hl.yaml", *proposed(
        "square_546_cmps_hl", l0, PROPOSED_CMPS_HL,
        f"Case 3's set-up ({thesis}), the proposed model's source on CMPS as printed, HL and HV: the project's "
        "earlier pairing,\n# not the thesis's (the thesis names no operator for its proposed model but the "
        "original ones; see square_546.yaml).\n# Source (3.6) with the thesis's alpha, beta1, beta2, gamma, "
        "negative pressure allowed, gradient condition (3.7) at 0.95 n0,\n# surface also where a fluid particle "
        "has fewer than 0.5 N0 neighbours; drag by pair reaction.\n# 2281 particles: particles.spacing=0.0083."))
    # The thesis's second named run; finer ones are square_546.yaml with an override
    # (particles.spacing=0.00415 or 0.002075: mps_petsc/snap.py keeps the design).
    for tag, sp, note in (("2281", 0.0083, "2281 fluid particles in the thesis (l0 = 0.0083 m; thesis line 665)"),):
        write(f"square_{tag}.yaml", *proposed(
            f"square_{tag}", sp, PROPOSED,
            f"Case 3's set-up ({thesis}) with the proposed model, {note}." + proposed_note))


    note = ("\n# Beyond the thesis (make_square_cases.py, STABILISED): the proposed source (3.6) with the thesis's "
            "alpha, beta1, beta2, gamma,\n# negative pressure allowed and the gradient condition, plus a density "
            "relaxation tau = 2.24 ms x l0 / 16.6 mm, a collision at 0.5 l0,\n# original gradient and Laplacian, a buffered outlet "
            "and the drag by surface pressure.")
    EIGHT_S = "\n# It runs 8 s (about ten shedding periods in the thesis's channel) for the mean C_d over 0.2-8 s and its interval (analysis drag)."
    # These two study C_d, so they run 8 s (issue 17, item 4): about ten shedding periods of
    # the thesis's channel after the start-up (St ≈ 0.13, 0.74 s; 10.1 periods measured at
    # 16.6 mm over 0.2–8 s, docs/results/channel_momentum.md). The mean is over 0.2 s to the end.
    # One file; the other spacings by override, with tau_for(l0) beside it:
    # particles.spacing=0.0083 scheme.source_params.relaxation_time=0.00112 (and 0.00415 /
    # 0.00056, 0.002075 / 0.00028).
    for tag, sp in (("546", 0.0166),):
        k = round(0.0166 / sp)
        scheme = dict(STABILISED, source_params=dict(STABILISED["source_params"], relaxation_time=tau_for(sp)))
        write(f"square_{tag}_stabilised.yaml", *channel(
            f"square_{tag}_stabilised", sp, 6 * k, 6 * k, 1.0405, 1.0e-4, scheme,
            f"Case 3's set-up ({thesis}), l0 = {sp} m, the proposed model stabilised." + note + EIGHT_S, end=8.0,
            stabilised=True))

    # A deep channel, beyond the thesis: the same square, submergence and model, with
    # the blockage cut from 35 % to 20 % (gap under the square 0.3 m, depth 0.5 m) and
    # 10 sides of wake (1.59 m long), to say how much of C_d is the channel's. Measured
    # (docs/results/square_deep.md): C_d is lower here (1.32 against 1.72 at 16.6 mm), and the level still
    # stands 4–7 cm higher upstream, a head several times the body's drag, so most of
    # it is carried by the channel's ends, not the body.
    # Finer by override, as the stabilised square above.
    for tag, sp in (("546", 0.0166),):
        k = round(0.0166 / sp)
        scheme = dict(STABILISED, source_params=dict(STABILISED["source_params"], relaxation_time=tau_for(sp)))
        write(f"square_deep_{tag}_stabilised.yaml", *channel(
            f"square_deep_{tag}_stabilised", sp, 6 * k, 6 * k, 1.0405, 1.0e-4, scheme,
            f"Case 3's square and submergence ({thesis}) in a deep channel (20 % blockage), l0 = {sp} m, the "
            "proposed model stabilised." + note + EIGHT_S, end=8.0, stabilised=True, length_cells=96, gap_cells=18, downstream_cells=60))


if __name__ == "__main__":
    main()
