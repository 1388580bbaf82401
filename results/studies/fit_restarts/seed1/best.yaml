# The best of 10864 configurations of a CMA-ES fit of the paper's Table II (generation 155, member 5):
# objective 130.8762267 (sum of six squared z-scores, 64 trials a member).
# hapjax explore --params best.yaml --scenario II --trials 1000 --seed 2 --out DIR  # the validation's trials
noise: 0.0
reading: nearest-face
policy: pi_tar
tie: first
alpha: 1.02197
beta: 13.583
beta_I_a: 1.91316
beta_I_b: 22.0681
beta_U_a: 4.53448
beta_U_b: 0.129328
beta_S_a: 28.7449
beta_S_b: 0.654475
stop_coverage: 0.57301
max_touches: 100
u_sigma: 1.25
