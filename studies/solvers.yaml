# Pressure-solver experiment on the dam break (cases/dam_break.yaml, l0 = 12 mm, 1182
# particles): the same case under four PETSc option sets, only the flags changed.
# Reports wall time, KSP iterations per step, the front error against Martin & Moyce
# (full runs), and the largest pressure difference, particle by particle, against the first set
# (cg_hypre) at the last snapshot.
#
# Two groups: `short` stops after 50 steps, where the pressure difference measures
# the solvers' tolerance (rtol 1e-8 from the case); `full` runs the whole second,
# where trajectories that differ by round-off have drifted apart and the difference
# is a physical one (a particle here or there at t = 1 s), not the solver's.
#
# The direct solve: preonly + LU (MUMPS). The KSP asks for the previous pressure as
# guess except with preonly, which PETSc refuses with a nonzero guess (mps_petsc/ppe.py).
name: solvers
output: out/studies/solvers
timeout_s: 900
cases: [cases/dam_break.yaml]
variants: {original: []}
solvers:
  cg_hypre: -ppe_ksp_type cg -ppe_pc_type hypre
  cg_gamg: -ppe_ksp_type cg -ppe_pc_type gamg
  gmres_bjacobi_ilu: -ppe_ksp_type gmres -ppe_pc_type bjacobi -ppe_sub_pc_type ilu
  direct_mumps: -ppe_ksp_type preonly -ppe_pc_type lu -ppe_pc_factor_mat_solver_type mumps
ranks: [1, 2]
metric: front_rms
groups:
  - name: short
    overrides: [time.end=0.05, time.cfl=null]
    metric: none               # the front has met one experimental point by then
  - name: full
    # time.cfl=null: fixed Δt = 1e-3 s, as docs/results/solvers.md was measured (the case
    # is adaptive since 2026-12-23).
    overrides: [time.cfl=null]
