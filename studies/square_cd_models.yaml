# How much the square's drag coefficient (thesis §4.2) depends on the model's choices
# rather than on the flow: the stabilised proposed model (cases/square_*_stabilised.yaml,
# beyond the thesis) at the thesis's two spacings (546 and 2281 particles, dt = 1e-4 s,
# the full 1 s on 2 ranks), under
#   original_surface  the cases as shipped: original gradient (eq. 2.21), drag from the
#                     body's ring pressure over its faces;
#   tm_surface        the Tanaka–Masunaga gradient (eq. 2.34), the one that keeps the
#                     walled still tank within docs/checks.md (docs/results/still_water_sources.md), same
#                     drag measure;
#   tm_pair           the same flow as tm_surface, with the drag taken as the reaction of
#                     the body's pair forces (the measure docs/algorithm.md prefers, which needs an
#                     antisymmetric gradient). The flow does not depend on the measure.
#   cmps_pair         the CMPS gradient as printed (eq. 2.26, cmps_printed), original Laplacian and
#                     viscosity, drag by pair reaction;
#   thesis_ops_pair   the thesis's operators for its proposed model (CMPS, HL, HV) with
#                     the stabilisers of the cases kept, drag by pair reaction;
#   *_two_layers      the same with the square's two outer rings in the PPE
#                     (geometry.1.layers=2), as the floor has two wall layers: with one,
#                     the fluid's first row reaches the body's dummies at 2 l0.
# Group `finer`: the Tanaka-Masunaga flow at l0 = 4.15 mm, where one pair_reaction run
# gives both measures (diagnostics.csv cd and cd_ring; run.json mean_cd, mean_cd_ring).
# Mean C_d over 0.2-1.0 s is each run's run.json mean_cd; the error is against the
# literature's 2.15 (metric cd_literature; the thesis gives 2.1, Lyn et al. 1.9-2.2).
name: square_cd_models
output: out/studies/square_cd_models
timeout_s: 1800
# time.end=1.0: the case runs 8 s as shipped; this study is the first second.
overrides: [diagnostics.progress_seconds=60, output.every=0.01, time.end=1.0]
cases:
  - cases/square_546_stabilised.yaml
  - {case: cases/square_546_stabilised.yaml, name: square_2281_stabilised, overrides: [particles.spacing=0.0083, scheme.source_params.relaxation_time=0.00112]}  # tau_for(l0), make_square_cases.py
variants:
  original_surface: []
  tm_surface: [scheme.gradient=tanaka_masunaga]
  tm_pair: [scheme.gradient=tanaka_masunaga, diagnostics.drag.method=pair_reaction]
  cmps_pair: [scheme.gradient=cmps_printed, diagnostics.drag.method=pair_reaction]
  thesis_ops_pair: [scheme.gradient=cmps_printed, scheme.laplacian=high_order, scheme.viscosity=high_order,
                    diagnostics.drag.method=pair_reaction]
  original_surface_two_layers: [geometry.1.layers=2]
  tm_pair_two_layers: [scheme.gradient=tanaka_masunaga, diagnostics.drag.method=pair_reaction, geometry.1.layers=2]
solvers: {case: []}
ranks: [2]
metric: cd_literature
groups:
  - name: square_cd_models     # the thesis's two spacings, every variant
  - name: finer
    cases:
    - {case: cases/square_546_stabilised.yaml, name: square_l0_00415_stabilised, overrides: [particles.spacing=0.00415, scheme.source_params.relaxation_time=0.00056]}
    variants:
      tm_pair: [scheme.gradient=tanaka_masunaga, diagnostics.drag.method=pair_reaction]
