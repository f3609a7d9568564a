# Survival of the thesis's proposed model as an ensemble (issue 19): the square of thesis
# §4.2 at 546 and 2281 particles (dt = 1e-4 s, the full 1 s, 2 ranks), each cell run as
# 8 members whose start positions differ by a seeded 1e-6 l0 jitter (particles.jitter,
# far below any error of the scheme). A single run of this wake is one sample; the
# ensemble gives the fraction that reaches 1 s, the failure times and reasons, and
# C_d's mean and spread over 0.2-1 s and over all steps (ensemble.md).
#   thesis          cases/square_546.yaml as shipped: source (3.6), original gradient
#                   (2.21), Laplacian (2.22) and viscosity, Dirichlet as (2.25), (3.7) on
#   thesis_no_gc    the same without the gradient condition (3.7)
#   cmps_hl_hv      the project's earlier pairing of the same source with CMPS as printed
#                   (2.26), HL and HV (not the thesis's choice; cases/square_546_cmps_hl.yaml
#                   without its extra Dirichlet rule and pair-reaction drag, so that only
#                   the operators change)
#   cmps_hl_hv_no_gc  the same without (3.7)
# The 546-particle cells of the original operators ran on 2 ranks (group square_survival);
# the rest on 1 rank, two groups at a time (on this 2-core machine a 546-particle run took
# 67-70 s on 2 ranks, about 136 core-seconds, and 84 s on 1 rank with a second study
# sharing the cores; the rank count changes a run only at solver tolerance:
# docs/results/ranks.md). Groups can run side by side:
#   python -m mps_petsc.study studies/square_survival.yaml --group n2281_thesis &
#   python -m mps_petsc.study studies/square_survival.yaml --group cmps_546 ...
#   python -m mps_petsc.study studies/square_survival.yaml --report      # the merged tables
# About 3 h of one core when every member survives; failures end sooner.
name: square_survival
output: out/studies/square_survival
timeout_s: 1800
overrides: [diagnostics.progress_seconds=120]
solvers: {case: []}
ensemble: {members: 8, jitter: 1.0e-6, seed: 1}
groups:
  - name: square_survival
    cases: [cases/square_546.yaml]
    ranks: [2]
    variants:
      thesis: []
      thesis_no_gc: [scheme.gradient_condition=null]
  - name: cmps_546
    cases: [cases/square_546.yaml]
    ranks: [1]
    variants: &cmps
      cmps_hl_hv: [scheme.gradient=cmps_printed, scheme.laplacian=high_order, scheme.viscosity=high_order]
      cmps_hl_hv_no_gc: [scheme.gradient=cmps_printed, scheme.laplacian=high_order, scheme.viscosity=high_order,
                         scheme.gradient_condition=null]
  - name: n2281_thesis
    cases: [cases/square_2281.yaml]
    ranks: [1]
    variants:
      thesis: []
      thesis_no_gc: [scheme.gradient_condition=null]
  - name: n2281_cmps
    cases: [cases/square_2281.yaml]
    ranks: [1]
    variants: *cmps
