# The best of 1920 configurations of a CMA-ES fit of the paper's Table II (generation 119, member 10):
# objective 57.2218311 (sum of six squared z-scores, 16 trials a member).
# hapjax explore --params best.yaml --scenario II --trials 1000 --seed 1 --out DIR  # the validation's trials
noise: 0.0
reading: decay-omega
policy: pi_tar
tie: first
alpha: 1.00105
beta: 5.42183
beta_I_a: 0.89657
beta_I_b: 19.5209
beta_U_a: 6.07141
beta_U_b: 8.77737
beta_S_a: 21.0077
beta_S_b: 8.30137
stop_coverage: 0.501731
max_touches: 100
u_sigma: 3.51266
