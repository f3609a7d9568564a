# Case 3's square and submergence (thesis §4.2) in a deep channel (20 % blockage), l0 = 0.0166 m, the proposed model stabilised.
# Beyond the thesis (make_square_cases.py, STABILISED): the proposed source (3.6) with the thesis's alpha, beta1, beta2, gamma,
# negative pressure allowed and the gradient condition, plus a density relaxation tau = 2.24 ms x l0 / 16.6 mm, a collision at 0.5 l0,
# original gradient and Laplacian, a buffered outlet and the drag by surface pressure.
# It runs 8 s (about ten shedding periods in the thesis's channel) for the mean C_d over 0.2-8 s and its interval (analysis drag).
# Channel design and particle counts: run_scripts/make_square_cases.py (this file is written by it).
# l0 = 0.0166 m, square side 0.0996 m (6 l0), top 6 l0 = 0.0996 m below the surface,
# water depth 0.4980 m, channel 1.5936 m, free stream 1.0405 m/s (right to left), dt = 0.0001 s,
# blockage (side / depth) 20%.
name: square_deep_546_stabilised
physics:
  density: 1000.0
  viscosity: 1.0e-06
  gravity: [0.0, -9.81]
particles: {spacing: 0.0166, radius_ratio: 2.1}
time: {end: 8.0, dt: 0.0001, cfl: null}
scheme:
  free_surface: {beta: 0.97, min_neighbours: 0.5}
  negative_pressure: allow
  gradient_condition: 0.95
  source_params: {alpha: 0.1, beta1: 0.01, beta2: 0.01, gamma: 0.97, relaxation_time: 0.00224}
  collision: {distance: 0.5, restitution: 0.2}
  gradient: original
  laplacian: original
  viscosity: original
  source: proposed
domain:
  min: [-0.2, -0.1]
  max: [1.8936, 1.098]
geometry:
- type: fluid_block
  min: [0.0, 0.0]
  max: [1.5936, 0.498]
  velocity: [-1.0405, 0.0]
  name: water
- type: square_body
  center: [1.0458, 0.3486]
  side: 0.0996
  name: square
- type: solid_block
  min: [-4 l0, -2 l0]
  max: [1.5936 + 7 l0, 0.0]
  kind: wall
  name: floor
- type: solid_block
  min: [-4 l0, -4 l0]
  max: [1.5936 + 7 l0, -2 l0]
  kind: dummy
  name: floor_dummies
- type: solid_block
  min: [1.5936, 0.498]
  max: [1.5936 + 3 l0, 0.7968]
  kind: wall
  name: inlet_gate
boundaries:
  inflow:
    x: 1.5936
    velocity: [-1.0405, 0.0]
    y_min: 0.0
    y_max: 0.498
  outflow:
    x: 0.0
    side: min
    buffer: true
    velocity: [-1.0405, 0.0]
  moving_floor:
    shape: [floor, floor_dummies]
    velocity: [-1.0405, 0.0]
diagnostics:
  every: 10
  drag:
    body: square
    velocity: [-1.0405, 0.0]
    length: 0.0996
    average_from: 0.2
    method: surface_pressure
  surface_profile:
    times: [0.25, 0.5, 0.75, 1.0]
    x_min: 0.0
    x_max: 1.5936
  momentum_balance: {upstream_x: 1.494, downstream_x: 0.083, strip: 0.0664}
output: {dir: out/square_deep_546_stabilised, every: 0.05}
solver: {ksp_type: cg, pc_type: hypre, ksp_rtol: 1.0e-08}
