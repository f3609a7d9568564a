# SPHERIC Test 6 at Re = 100 (cases/spheric_test6_re100.yaml as shipped, the original
# scheme) as 4-member ensembles at D/l0 = 10, 15, 20 and 30 on 1 rank: the mean C_D over
# t = 3-7 of one run carries the particle pressure noise (its 8-batch 95 % interval is
# 0.12-0.21, docs/results/spheric_test6.md), more than the differences between spacings,
# so each spacing is run as members whose start positions differ by a seeded 1e-6 l0
# jitter (particles.jitter, far below any error of the scheme), and ensemble.md gives the
# members' mean C_D with its spread, and the fraction that reach t = 7.
# Two groups side by side on the 2 cores (about 15 min):
#   python -m mps_petsc.study studies/spheric_test6_ensemble.yaml --group coarse &
#   python -m mps_petsc.study studies/spheric_test6_ensemble.yaml --group fine
#   python -m mps_petsc.study studies/spheric_test6_ensemble.yaml --group dt   # D/l0 = 10 at
#     D/l0 = 20's Δt (0.0074, the Courant limit there) and at 0.005: spacing and Δt apart
#   python -m mps_petsc.study studies/spheric_test6_ensemble.yaml --group courant_fine &   # D/l0 = 15, 30
#   python -m mps_petsc.study studies/spheric_test6_ensemble.yaml --group courant_finest   # and 20
#     at Δt = 0.1 l0/U, D/l0 = 10's Courant number: spacing and Δt refined together, as the
#     original source's 1/Δt² density term asks of a convergence study
#   python -m mps_petsc.study studies/spheric_test6_ensemble.yaml --group shift &   # the shipped case
#   python -m mps_petsc.study studies/spheric_test6_ensemble.yaml --group shift_finest   # with
#     particle shifting (scheme.shifting.enabled) at D/l0 = 10, 15, 20 and 30
#   python -m mps_petsc.study studies/spheric_test6_ensemble.yaml --report
name: spheric_test6_ensemble
output: out/studies/spheric_test6_ensemble
timeout_s: 3600
overrides: [diagnostics.progress_seconds=120, output.every=1.0, time.end=7.0]
solvers: {case: []}
ensemble: {members: 4, jitter: 1.0e-6, seed: 1}
metric: {name: cd_literature, reference: 1.87}
groups:
  - name: coarse
    ranks: [1]
    cases:
      - {case: cases/spheric_test6_re100.yaml, name: D10, overrides: [particles.spacing=0.1]}
      - {case: cases/spheric_test6_re100.yaml, name: D15, overrides: [particles.spacing=0.06666666666666667]}
      - {case: cases/spheric_test6_re100.yaml, name: D30, overrides: [particles.spacing=0.03333333333333333]}
    variants: {original: []}
  - name: fine
    ranks: [1]
    cases:
      - {case: cases/spheric_test6_re100.yaml, name: D20}
    variants: {original: []}
  - name: dt
    ranks: [1]
    cases:
      - {case: cases/spheric_test6_re100.yaml, name: D10, overrides: [particles.spacing=0.1]}
    variants: {dt0074: [time.dt=0.0074], dt005: [time.dt=0.005]}
  - name: courant_fine
    ranks: [1]
    cases:
      - {case: cases/spheric_test6_re100.yaml, name: D15, overrides: [particles.spacing=0.06666666666666667, time.dt=0.006666666666666667]}
      - {case: cases/spheric_test6_re100.yaml, name: D30, overrides: [particles.spacing=0.03333333333333333, time.dt=0.003333333333333333]}
    variants: {c01: []}
  - name: courant_finest
    ranks: [1]
    cases:
      - {case: cases/spheric_test6_re100.yaml, name: D20}
    variants: {c01: [time.dt=0.005]}
  - name: shift
    ranks: [1]
    cases:
      - {case: cases/spheric_test6_re100.yaml, name: D10, overrides: [particles.spacing=0.1]}
      - {case: cases/spheric_test6_re100.yaml, name: D15, overrides: [particles.spacing=0.06666666666666667]}
      - {case: cases/spheric_test6_re100.yaml, name: D20}
    variants: {shifting: [scheme.shifting.enabled=true]}
  - name: shift_finest
    ranks: [1]
    cases:
      - {case: cases/spheric_test6_re100.yaml, name: D30, overrides: [particles.spacing=0.03333333333333333]}
    variants: {shifting: [scheme.shifting.enabled=true]}
