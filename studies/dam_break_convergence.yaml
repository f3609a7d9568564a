# Dam break at l0 = 12, 6 and 3 mm (cases/dam_break.yaml at three spacings, 1 s), original MPS as
# shipped and with the renormalised high-order Laplacian in the PPE
# (scheme.laplacian; the viscous term keeps scheme.viscosity = original), on 1 and 2
# ranks: the surge-front error against Martin & Moyce (1952) against the wall time.
# The l0 = 3 mm runs take 8-10 min each (2 cores, loaded) and stop before t = 1 s
# with exit status 3 (docs/results/dam_break.md): the front error (t <= 0.35 s)
# comes before that, and the row says "failed". About 45 min in all.
name: dam_break_convergence
output: out/studies/dam_break_convergence
timeout_s: 1800
# The finer resolutions are the same case file at another spacing (the scene is snapped
# to the lattice: mps_petsc/snap.py), dt scaled with l0 as the thesis's Courant number.
cases:
  - cases/dam_break.yaml
  - {case: cases/dam_break.yaml, name: dam_break_l0_006, overrides: [particles.spacing=0.006, time.dt=5.0e-4]}
  - {case: cases/dam_break.yaml, name: dam_break_l0_003, overrides: [particles.spacing=0.003, time.dt=2.5e-4]}
# time.cfl=null: fixed Δt, as the results file was measured (the case is adaptive since 2026-12-23).
overrides: [diagnostics.progress_seconds=60, time.cfl=null]
variants:
  original: []
  hl_renormalised: [scheme.laplacian=high_order_renormalised]
solvers: {case: []}
ranks: [1, 2]
metric: front_rms
