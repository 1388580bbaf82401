format: hapjax-sweep/1
hapjax: 0.1.0
study: explore
scenarios: [I, II, III]
materials: default
trials: 200
seed: 0
order: [scenario, reading, policy, u_sigma]
fixed: {noise: 0.0, fill: nearest, tie: first, alpha: 1.01, beta: 9.0, beta_I_a: 1.0, beta_I_b: 2.5, beta_U_a: 4.0,
  beta_U_b: 1.0, beta_S_a: 3.0, beta_S_b: 1.0, stop_coverage: 0.95, max_touches: 100}
settings: 48
setting_order: scenario (explore only), then the design's rows in the order given
streams: common
keys: fold_in(fold_in(key(seed), 0), trial)
outputs: [results, trials]
inputs_sha256: {materials: 543b83ad2def63cb0cc6fc9f09ebf8e3bc73c9afe45d2b9fe5291ceb9a3a135f}
design:
  columns: [reading, policy, u_sigma]
  rows: 16
  sha256: 0242cc82f24cc5a2bf4bb31de8caec485d755aeb5b0bb2bcfed6d24e36708d9f
horizon: 100
