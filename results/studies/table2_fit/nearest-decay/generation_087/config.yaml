format: hapjax-sweep/1
hapjax: 0.1.0
study: explore
scenarios: [I, II, III]
materials: default
trials: 64
seed: 0
order: [scenario, alpha, beta, beta_I_a, beta_I_b, beta_U_a, beta_U_b, beta_S_a, beta_S_b, stop_coverage,
  u_sigma, reading]
fixed: {noise: 0.0, fill: nearest, policy: pi_tar, tie: first, max_touches: 100}
settings: 48
setting_order: scenario (explore only), then the design's rows in the order given
streams: common
keys: fold_in(fold_in(key(seed), 0), trial)
outputs: [results]
inputs_sha256: {materials: 543b83ad2def63cb0cc6fc9f09ebf8e3bc73c9afe45d2b9fe5291ceb9a3a135f}
design:
  columns: [alpha, beta, beta_I_a, beta_I_b, beta_U_a, beta_U_b, beta_S_a, beta_S_b, stop_coverage, u_sigma,
    reading]
  rows: 16
  sha256: 3f495745bfd022615279b3d20d1acb0c4c6728c6b72c252550ae01f3e12bebe4
horizon: 100
