format: hapjax-sweep/1
hapjax: 0.1.0
study: explore
scenarios: [I, II, III]
materials: default
trials: 1000
seed: 1
sweep:
  alpha: [1.06223]
  beta: [3.39447]
  beta_I_a: [0.988785]
  beta_I_b: [3.47582]
  beta_U_a: [2.29768]
  beta_U_b: [9.99278]
  beta_S_a: [20.8396]
  beta_S_b: [9.79142]
  stop_coverage: [0.369994]
  u_sigma: [4.79107]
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
