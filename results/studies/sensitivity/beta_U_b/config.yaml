format: hapjax-sweep/1
hapjax: 0.1.0
study: explore
scenarios: [I, II, III]
materials: default
trials: 50
seed: 0
sweep:
  beta_U_b: [0.5, 0.75, 1.0, 1.5, 2.0]
  fill: [nearest, prior]
order: [scenario, beta_U_b, fill]
fixed: {noise: 0.0, reading: nearest, policy: pi_tar, tie: first, alpha: 1.01, beta: 9.0, beta_I_a: 1.0,
  beta_I_b: 2.5, beta_U_a: 4.0, beta_S_a: 3.0, beta_S_b: 1.0, stop_coverage: 0.95, max_touches: 100, u_sigma: 1.25}
settings: 30
setting_order: scenario (explore only), then the swept names in the order given; the last name varies
  fastest (itertools.product)
streams: common
keys: fold_in(fold_in(key(seed), 0), trial)
outputs: [results, trials, plot]
inputs_sha256: {materials: 543b83ad2def63cb0cc6fc9f09ebf8e3bc73c9afe45d2b9fe5291ceb9a3a135f}
horizon: 100
