# The best of 1920 configurations of a CMA-ES fit of the paper's Table II (generation 119, member 1):
# objective 121.2570635 (sum of six squared z-scores, 64 trials a member).
# hapjax explore --params best.yaml --scenario II --trials 1000 --seed 1 --out DIR  # the validation's trials
noise: 0.0
reading: decay-omega
policy: pi_tar
tie: first
alpha: 1.04263
beta: 7.89354
beta_I_a: 0.256075
beta_I_b: 1.02778
beta_U_a: 2.17385
beta_U_b: 5.81892
beta_S_a: 19.612
beta_S_b: 9.79598
stop_coverage: 0.372429
max_touches: 100
u_sigma: 4.57587
