# Dam break, thesis §4.1 / Table 4.1 (Koshizuka & Oka 1996 set-up): a water column
# a = 0.216 m wide and 2a = 0.432 m high collapses in a tank 4a = 0.864 m wide.
# 18 x 36 = 648 fluid particles at l0 = 0.012 m, dt = 1e-3 s, original MPS.
name: dam_break
physics:   {density: 1000.0, viscosity: 1.0e-6, gravity: [0.0, -9.81]}
particles: {spacing: 0.012, radius_ratio: 2.1}
# Δt: at most the thesis's 1e-3 s, and adaptive at Courant number 0.15 (v_max Δt / l0).
# At the fixed 1e-3 s (Courant up to ~0.3 after the impact) whether the run lives past
# the far wall's impact is decided by round-off: measured 2026-12-23, 8 runs with a
# 1e-6 l0 jitter (particles.jitter, seeds 1-8), 5 reached 1 s and 3 stopped between
# 0.875 and 0.998 s (a pressure spike where the returning wave meets fluid, Courant
# check), and the unjittered run on 2 ranks stopped at 0.901 s. With cfl 0.15: 8 of 8
# and the 2-rank run reach 1 s (about 1520 steps instead of 1000); cfl 0.2: 7 of 8.
time:      {end: 1.0, dt: 1.0e-3, cfl: 0.15}
scheme:
  gradient: original
  laplacian: original
  viscosity: original
  source: original
  # Two stabilisers the thesis does not list, both as in the sample code of
  # Koshizuka, Shibata, Kondo & Matsunaga, "Moving Particle Semi-implicit Method"
  # (Academic Press, 2018): a relaxation 0.2 of the source and a collision between
  # particles closer than 0.5 l0 (restitution 0.2). Measured at l0 = 0.012 m with the
  # thesis's relaxation 1.0 and no collision: the run blows up between t = 0.2 and
  # 0.9 s, the moment depending on the KSP tolerance (pairs at 0.4 l0 at the leading
  # edge, then a pressure spike); relaxation 0.2 alone still blew up near t = 0.9 s;
  # with both it runs to 1 s, the same at rtol 1e-8 and 1e-12.
  source_params: {relaxation: 0.2}
  free_surface: {beta: 0.97, min_neighbours: 0.5}
  negative_pressure: clamp
  gradient_condition: null
  # Against wall and dummy particles the collision acts from 0.7 l0: at 0.5 l0 a
  # splash droplet (P = 0) landing on the far wall's top falls into the wall between
  # two columns, and at 6 mm 2 of 4 jittered runs stopped so (penetration check,
  # 0.80-0.85 s); with 0.7 all 4 reach 1 s. From 0.655 l0 the impulses hold it off
  # (mps_petsc/collision.py). The front is unchanged at 12 mm; at 3 mm, one run each,
  # 0.038 from the grid solver's against 0.026 (docs/results/dam_break.md).
  collision: {distance: 0.5, restitution: 0.2, solid_distance: 0.7}
domain: {min: [-0.1, -0.1], max: [0.964, 0.7]}
geometry:
  - {type: fluid_block, min: [0.0, 0.0], max: [0.216, 0.432]}
  - {type: wall_box, min: [0.0, 0.0], max: [0.864, 0.6], open_top: true}
boundaries: {}
diagnostics: {every: 1, front_position: true}
output: {dir: out/dam_break, every: 0.05}
solver: {ksp_type: cg, pc_type: hypre, ksp_rtol: 1.0e-8}
