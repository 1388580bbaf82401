format: hapjax-sweep/1
hapjax: 0.1.0
study: explore
scenarios: [I, II, III]
materials: default
trials: 20
seed: 0
order: [scenario, alpha, beta, beta_I_a, beta_I_b, beta_U_a, beta_U_b, beta_S_a, beta_S_b, fill]
fixed: {noise: 0.0, reading: nearest, policy: pi_tar, tie: first, stop_coverage: 0.95, max_touches: 100,
  u_sigma: 1.25}
settings: 13824
setting_order: scenario (explore only), then the design's rows in the order given
streams: common
keys: fold_in(fold_in(key(seed), 0), trial)
outputs: [results, plot]
inputs_sha256: {materials: 543b83ad2def63cb0cc6fc9f09ebf8e3bc73c9afe45d2b9fe5291ceb9a3a135f}
design:
  columns: [alpha, beta, beta_I_a, beta_I_b, beta_U_a, beta_U_b, beta_S_a, beta_S_b, fill]
  rows: 4608
  sha256: 0b5360f97ddd1fefa06b86d7a5928b6182bb62cfb98c61006bfdb5b1c16c47d0
horizon: 100
method:
  method: sobol
  parameters:
    alpha: [1.005, 1.02]
    beta: [4.5, 18.0]
    beta_I_a: [0.5, 2.0]
    beta_I_b: [1.25, 5.0]
    beta_U_a: [2.0, 8.0]
    beta_U_b: [0.5, 2.0]
    beta_S_a: [1.5, 6.0]
    beta_S_b: [0.5, 2.0]
  base_samples: 256
  rows: 4608
  metrics: [gamma_per_l, l, covered]
  resamples: 1000
  confidence: 0.95
  sample_seed: 0
  bootstrap_seed: numpy.random.default_rng(0), one per output column
  salib: 1.6.0
  second_order: true
  sampler: SALib.sample.sobol.sample (scrambled Sobol' sequence, Saltelli scheme)
