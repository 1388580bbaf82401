format: hapjax-sweep/1
hapjax: 0.1.0
study: explore
scenarios: [I, II, III]
materials: default
trials: 1000
seed: 1
sweep:
  alpha: [1.01183]
  beta: [11.6564]
  beta_I_a: [3.18756]
  beta_I_b: [9.15068]
  beta_U_a: [38.5681]
  beta_U_b: [0.912533]
  beta_S_a: [23.2693]
  beta_S_b: [0.355055]
  stop_coverage: [0.478748]
  u_sigma: [0.39621]
  reading: [nearest-decay]
order: [scenario, alpha, beta, beta_I_a, beta_I_b, beta_U_a, beta_U_b, beta_S_a, beta_S_b, stop_coverage,
  u_sigma, reading]
fixed: {noise: 0.0, fill: nearest, policy: pi_tar, tie: first, max_touches: 100}
settings: 3
setting_order: scenario (explore only), then the swept names in the order given; the last name varies
  fastest (itertools.product)
streams: common
keys: fold_in(fold_in(key(seed), 0), trial)
outputs: [results, trials]
inputs_sha256: {materials: 543b83ad2def63cb0cc6fc9f09ebf8e3bc73c9afe45d2b9fe5291ceb9a3a135f}
horizon: 100
