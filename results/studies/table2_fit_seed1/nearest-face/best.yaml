# The best of 1920 configurations of a CMA-ES fit of the paper's Table II (generation 114, member 14):
# objective 132.6137092 (sum of six squared z-scores, 64 trials a member).
# hapjax explore --params best.yaml --scenario II --trials 1000 --seed 2 --out DIR  # the validation's trials
noise: 0.0
reading: nearest-face
policy: pi_tar
tie: first
alpha: 1.01887
beta: 13.7246
beta_I_a: 1.87001
beta_I_b: 21.9423
beta_U_a: 4.60138
beta_U_b: 0.122875
beta_S_a: 28.891
beta_S_b: 0.604351
stop_coverage: 0.569137
max_touches: 100
u_sigma: 1.25
