# The best of 1920 configurations of a CMA-ES fit of the paper's Table II (generation 38, member 14):
# objective 47.41219987 (sum of six squared z-scores, 16 trials a member).
# hapjax explore --params best.yaml --scenario II --trials 1000 --seed 2 --out DIR  # the validation's trials
noise: 0.0
reading: nearest
policy: pi_tar
tie: first
alpha: 1.04245
beta: 6.32881
beta_I_a: 0.130446
beta_I_b: 0.762108
beta_U_a: 37.0543
beta_U_b: 0.161427
beta_S_a: 9.79946
beta_S_b: 0.325744
stop_coverage: 0.519192
max_touches: 100
u_sigma: 1.25
