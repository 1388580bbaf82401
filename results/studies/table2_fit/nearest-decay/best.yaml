# The best of 1920 configurations of a CMA-ES fit of the paper's Table II (generation 118, member 13):
# objective 47.98056708 (sum of six squared z-scores, 64 trials a member).
# hapjax explore --params best.yaml --scenario II --trials 1000 --seed 1 --out DIR  # the validation's trials
noise: 0.0
reading: nearest-decay
policy: pi_tar
tie: first
alpha: 1.01183
beta: 11.6564
beta_I_a: 3.18756
beta_I_b: 9.15068
beta_U_a: 38.5681
beta_U_b: 0.912533
beta_S_a: 23.2693
beta_S_b: 0.355055
stop_coverage: 0.478748
max_touches: 100
u_sigma: 0.39621
