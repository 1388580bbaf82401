# The best of 1920 configurations of a CMA-ES fit of the paper's Table II (generation 105, member 5):
# objective 158.6131765 (sum of six squared z-scores, 64 trials a member).
# hapjax explore --params best.yaml --scenario II --trials 1000 --seed 1 --out DIR  # the validation's trials
noise: 0.0
reading: nearest-face
policy: pi_tar
tie: first
alpha: 1.00131
beta: 12.7512
beta_I_a: 3.29068
beta_I_b: 16.1274
beta_U_a: 3.80033
beta_U_b: 0.151594
beta_S_a: 25.7411
beta_S_b: 1.08048
stop_coverage: 0.635037
max_touches: 100
u_sigma: 1.25
