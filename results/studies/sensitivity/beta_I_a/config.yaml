format: hapjax-sweep/1
hapjax: 0.1.0
study: explore
scenarios: [I, II, III]
materials: default
trials: 50
seed: 0
sweep:
  beta_I_a: [0.5, 0.75, 1.0, 1.5, 2.0]
  fill: [nearest, prior]
order: [scenario, beta_I_a, fill]
fixed: {noise: 0.0, tie: first, alpha: 1.01, beta: 9.0, beta_I_b: 2.5, beta_U_a: 4.0, beta_U_b: 1.0, beta_S_a: 3.0,
  beta_S_b: 1.0, stop_coverage: 0.95, max_touches: 100}
settings: 30
setting_order: scenario (explore only), then the swept names in the order given; the last name varies
  fastest (itertools.product)
keys: fold_in(fold_in(key(seed), setting), trial)
outputs: [results, trials, plot]
inputs_sha256: {materials: ba89d0c7e60c0b81caa4a83dacfb6a9d1ec0716e0eadd84f2a53d3c78eeed17a}
horizon: 100
