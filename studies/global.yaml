# Global sensitivity of π_tar (SPEC "π_tar"): Sobol' indices of mean Γ/l, mean l and the coverage
# rate over the eight π_tar parameters, each over 0.5×–2× its default (α − 1 scaled, as in the
# one-at-a-time study studies/sensitivity.yaml: α ∈ [1.005, 1.02]), all eight varied at once.
# Scenarios I–III, fill nearest, 20 trials a setting and scenario.
#
# SALib draws the Saltelli sample (N base samples → N (2·8 + 2) = 18 N settings per scenario),
# seeded by `seed`, which also seeds the bootstrap of the intervals: reruns are byte-identical.
#
#   hapjax study studies/global.yaml            # -> results/studies/global/sobol
#
# Outputs: design.csv (the sample), results.csv (one row per setting), indices.csv
# (S1, S1_conf, ST, ST_conf), indices_s2.csv (S2), indices.png. Per-setting trial CSVs are
# skipped (`outputs: [results, plot]`): thousands of settings would be thousands of files.
name: global
out: results/studies/global
seed: 0
trials: 20
chunk: 512                  # the explore default: measured faster than 4096 here (67 s vs 87 s, N = 16)
scenarios: [I, II, III]
studies:
  sobol:
    description: Sobol' first-order, total and second-order indices of the eight π_tar parameters
    study: explore
    method: sobol
    base_samples: 256            # 256 × 18 = 4,608 settings a scenario (common random numbers: see docs/sensitivity.md)
    parameters:                  # 0.5× … 2× the defaults
      alpha: [1.005, 1.02]       # α − 1 = 0.01 × (0.5 … 2)
      beta: [4.5, 18.0]
      beta_I_a: [0.5, 2.0]
      beta_I_b: [1.25, 5.0]
      beta_U_a: [2.0, 8.0]
      beta_U_b: [0.5, 2.0]
      beta_S_a: [1.5, 6.0]
      beta_S_b: [0.5, 2.0]
    settings: {fill: nearest}
    metrics: [gamma_per_l, l, covered]
    resamples: 1000
    confidence: 0.95
    outputs: [results, plot]
