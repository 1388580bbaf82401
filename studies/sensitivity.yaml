# One-at-a-time sensitivity of Γ/l to the π_tar parameters (SPEC "π_tar"), scenarios I–III,
# both readings of unvisited voxels (fill nearest / prior), each parameter at 0.5×, 0.75×, 1×,
# 1.5× and 2× its default with all others at their defaults; plus a 2-D map of β × P(S|O,T) a.
#
# α must stay ≥ 1 (Θ and I are defined for α ≥ 1), so for α it is α − 1 = 0.01 that is scaled
# by those factors: α ∈ {1.005, 1.0075, 1.01, 1.015, 1.02}.
#
# A modest trial count keeps the whole file to a few minutes on a 2-core CPU; raise `trials`
# for the record.  hapjax study studies/sensitivity.yaml [--out DIR]
name: sensitivity
out: results/studies/sensitivity
seed: 0
trials: 50
chunk: 250                  # 5 values × 50 trials: one chunk per group, one compiled shape for all
scenarios: [I, II, III]
studies:
  alpha:
    study: explore
    settings:
      alpha: [1.005, 1.0075, 1.01, 1.015, 1.02]   # α − 1 = 0.01 × (0.5, 0.75, 1, 1.5, 2)
      fill: [nearest, prior]
  beta:
    study: explore
    settings:
      beta: [4.5, 6.75, 9.0, 13.5, 18.0]   # 9 × (0.5, 0.75, 1, 1.5, 2)
      fill: [nearest, prior]
  beta_I_a:
    study: explore
    settings:
      beta_I_a: [0.5, 0.75, 1.0, 1.5, 2.0]   # 1 × (0.5, 0.75, 1, 1.5, 2)
      fill: [nearest, prior]
  beta_I_b:
    study: explore
    settings:
      beta_I_b: [1.25, 1.875, 2.5, 3.75, 5.0]   # 2.5 × (0.5, 0.75, 1, 1.5, 2)
      fill: [nearest, prior]
  beta_U_a:
    study: explore
    settings:
      beta_U_a: [2.0, 3.0, 4.0, 6.0, 8.0]   # 4 × (0.5, 0.75, 1, 1.5, 2)
      fill: [nearest, prior]
  beta_U_b:
    study: explore
    settings:
      beta_U_b: [0.5, 0.75, 1.0, 1.5, 2.0]   # 1 × (0.5, 0.75, 1, 1.5, 2)
      fill: [nearest, prior]
  beta_S_a:
    study: explore
    settings:
      beta_S_a: [1.5, 2.25, 3.0, 4.5, 6.0]   # 3 × (0.5, 0.75, 1, 1.5, 2)
      fill: [nearest, prior]
  beta_S_b:
    study: explore
    settings:
      beta_S_b: [0.5, 0.75, 1.0, 1.5, 2.0]   # 1 × (0.5, 0.75, 1, 1.5, 2)
      fill: [nearest, prior]
  map_beta_I_a_beta_S_b:
    # the two parameters whose one-at-a-time range moved Γ/l most (measured with 50 trials per
    # setting: beta_S_b 0.15–1.41 cm, beta_I_a 0.13–0.64 cm across the three scenarios, nearest)
    description: 2-D map of the two most sensitive parameters, P(I|O) = Beta(a, 2.5) against P(S|O,T) = Beta(3, b)
    study: explore
    settings:
      beta_I_a: [0.5, 0.75, 1.0, 1.5, 2.0]
      beta_S_b: [0.5, 0.75, 1.0, 1.5, 2.0]
      fill: nearest
