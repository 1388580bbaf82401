# The best of 1920 configurations of a CMA-ES fit of the paper's Table II (generation 111, member 5):
# objective 46.5534336 (sum of six squared z-scores, 64 trials a member).
# hapjax explore --params best.yaml --scenario II --trials 1000 --seed 1 --out DIR  # the validation's trials
noise: 0.0
reading: nearest-decay
policy: pi_tar
tie: first
alpha: 1.00354
beta: 38.1633
beta_I_a: 9.94824
beta_I_b: 4.93149
beta_U_a: 39.9668
beta_U_b: 0.84285
beta_S_a: 28.6975
beta_S_b: 0.182177
stop_coverage: 0.495451
max_touches: 100
u_sigma: 0.39095
