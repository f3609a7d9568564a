# Drag coefficient of the square (thesis §4.2) against run time: the stabilised
# proposed model (cases/square_*_stabilised.yaml, beyond the thesis; the thesis's own
# model stops at t ~ 0.1 s in this code) at l0 = 16.6, 8.3, 4.15 and 2.075 mm,
# dt = 1e-4 s, the full 1 s on 2 ranks (the finest run took 32 minutes on this
# 2-core machine); mean C_d over 0.2-1.0 s (diagnostics.drag.average_from = 0.2,
# run.json mean_cd).
# Error: |mean C_d - that of the finest run| (metric cd_finest); each run's mean_cd is
# in its run.json, to set against the literature's 2.15 (Venugopal et al., cited by the
# thesis).
name: square_cd
output: out/studies/square_cd
timeout_s: 3600
# time.end=1.0: the case runs 8 s as shipped; this study is the first second.
overrides: [diagnostics.progress_seconds=60, output.every=0.25, time.end=1.0]
# Finer spacings: the same case file by override, with the relaxation time tau_for(l0)
# of run_scripts/make_square_cases.py (2.24 ms x l0 / 16.6 mm).
cases:
  - cases/square_546_stabilised.yaml
  - {case: cases/square_546_stabilised.yaml, name: square_2281_stabilised, overrides: [particles.spacing=0.0083, scheme.source_params.relaxation_time=0.00112]}
  - {case: cases/square_546_stabilised.yaml, name: square_l0_00415_stabilised, overrides: [particles.spacing=0.00415, scheme.source_params.relaxation_time=0.00056]}
  - {case: cases/square_546_stabilised.yaml, name: square_l0_002075_stabilised, overrides: [particles.spacing=0.002075, scheme.source_params.relaxation_time=0.00028]}
variants: {stabilised: []}
solvers: {case: []}
ranks: [2]
metric: cd_finest
