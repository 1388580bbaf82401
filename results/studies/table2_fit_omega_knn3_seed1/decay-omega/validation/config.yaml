format: hapjax-sweep/1
hapjax: 0.1.0
study: explore
scenarios: [I, II, III]
materials: default
trials: 1000
seed: 2
sweep:
  alpha: [1.03238]
  beta: [39.5499]
  beta_I_a: [0.100065]
  beta_I_b: [2.51615]
  beta_U_a: [12.2171]
  beta_U_b: [2.21894]
  beta_S_a: [18.3055]
  beta_S_b: [1.33807]
  stop_coverage: [0.569898]
  u_sigma: [2.4174]
  reading: [decay-omega]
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
