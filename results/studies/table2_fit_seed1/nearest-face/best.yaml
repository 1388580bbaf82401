# The best of 1920 configurations of a CMA-ES fit of the paper's Table II (generation 103, member 0):
# objective 137.4777692 (sum of six squared z-scores, 16 trials a member).
# hapjax explore --params best.yaml --scenario II --trials 1000 --seed 2 --out DIR  # the validation's trials
noise: 0.0
reading: nearest-face
policy: pi_tar
tie: first
alpha: 1.00134
beta: 11.8372
beta_I_a: 0.186934
beta_I_b: 7.10613
beta_U_a: 11.5966
beta_U_b: 1.4196
beta_S_a: 11.1383
beta_S_b: 0.198274
stop_coverage: 0.635072
max_touches: 100
u_sigma: 1.25
