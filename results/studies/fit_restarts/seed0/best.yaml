# The best of 10112 configurations of a CMA-ES fit of the paper's Table II (generation 351, member 10):
# objective 118.4986106 (sum of six squared z-scores, 64 trials a member).
# hapjax explore --params best.yaml --scenario II --trials 1000 --seed 1 --out DIR  # the validation's trials
noise: 0.0
reading: nearest-face
policy: pi_tar
tie: first
alpha: 1.00152
beta: 12.3098
beta_I_a: 1.62557
beta_I_b: 24.5222
beta_U_a: 4.10105
beta_U_b: 0.103765
beta_S_a: 29.4933
beta_S_b: 0.100124
stop_coverage: 0.532909
max_touches: 100
u_sigma: 1.25
