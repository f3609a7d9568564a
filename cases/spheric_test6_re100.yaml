# SPHERIC benchmark Test 6 (docs/spheric-test6.md): a square of
# side D = 1 moves along +x through fluid at rest in a closed 10 x 5 box (no-slip walls),
# with the test case's prescribed motion (cases/data/spheric_test6_motion.dat: it
# accelerates to U = 1 by t ~ 1.8, then moves at constant speed). rho = 1, nu = U D / Re,
# no gravity, no free surface (the PPE's constant null space, module ppe). The drag is
# C_D = 2 F.V/(rho U^2 D) with V = (-1, 0), the stream the square sees at U = 1
# (diagnostics: cd, cd_p, cd_v); mean over t = 3-7 (the reference compares t <= 7, later
# the square nears the end wall). Reference at Re = 100: start-up peak ~8.9 near t = 0.56,
# mean C_D over 3-7 ~1.87 (pressure ~1.69, viscous ~0.18).
# Spacing D/l0 = 20 (l0 = 0.05, ~20 000 particles); finer: particles.spacing=0.025 (the
# time step follows the Courant and viscous limits, time.cfl). At D/l0 = 30 and 40 these
# settings stop in the start-up (t ~ 1.4, a void behind the square); with
# scheme.shifting.enabled=true they run to the end (docs/results/spheric_test6.md).
name: spheric_test6_re100
physics: {density: 1.0, viscosity: 0.01, gravity: [0.0, 0.0]}
particles: {spacing: 0.05, radius_ratio: 2.1}
time: {end: 8.0, dt: 0.01, cfl: 0.2}
# Scheme (measured at D/l0 = 20, Re = 100; docs/results/spheric_test6.md): the original
# gradient and source (relaxation 0.2, as the dam break),
# negative pressures allowed (the wake's pressure is below the front's), the collision at
# 0.5 l0, and the drag by the ring's surface pressure (the original gradient's pair terms
# are not a force: module forces). The Tanaka-Masunaga gradient and source, the CMPS
# gradient and the TM source with the original gradient all blew up by t = 1 (most before
# the start-up peak at 0.56), with the pressure alternating from step to step. This scheme
# finishes Re = 100 at D/l0 = 10-20 and Re = 150 at 20, not yet Re = 50 nor D/l0 = 40.
# No free surface: beta = 0.01 and min_neighbours = 0.01 keep the free-surface test out of
# a closed full box. With the default 0.97 the wake behind the accelerating square and the
# flow round its corners drop below beta n0, those particles get P = 0 (a Dirichlet row in
# a pressure field otherwise fixed only up to a constant), and the run blew up at t ~ 0.5.
scheme:
  gradient: original
  laplacian: original
  viscosity: original
  source: original
  source_params: {relaxation: 0.2}
  free_surface: {beta: 0.01, min_neighbours: 0.01}
  negative_pressure: allow
  gradient_condition: null
  collision: {distance: 0.5, restitution: 0.2}
domain: {min: [-4 l0, -4 l0], max: [10 + 4 l0, 5 + 4 l0]}
geometry:
  - {type: fluid_block, min: [0.0, 0.0], max: [10.0, 5.0], name: water}
  - {type: wall_box, min: [0.0, 0.0], max: [10.0, 5.0], open_top: false, name: box}
  - {type: square_body, center: [1.5, 2.5], side: 1.0, name: square}
boundaries:
  prescribed_motion: {shape: square, table: data/spheric_test6_motion.dat, columns: spheric}
diagnostics:
  every: 1
  drag: {body: square, velocity: [-1.0, 0.0], length: 1.0, average_from: 3.0, average_to: 7.0,
         method: surface_pressure}
output: {dir: out/spheric_test6_re100, every: 0.5}
solver: {ksp_type: cg, pc_type: hypre, ksp_rtol: 1.0e-8}
