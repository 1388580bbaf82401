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
keys: fold_in(fold_in(key(seed), setting), trial)
outputs: [results, trials]
inputs_sha256: {materials: ba89d0c7e60c0b81caa4a83dacfb6a9d1ec0716e0eadd84f2a53d3c78eeed17a}
design:
  columns: [reading, policy, u_sigma]
  rows: 16
  sha256: 0242cc82f24cc5a2bf4bb31de8caec485d755aeb5b0bb2bcfed6d24e36708d9f
horizon: 100
