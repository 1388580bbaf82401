# The best of 1920 configurations of a CMA-ES fit of the paper's Table II (generation 102, member 3):
# objective 70.04835498 (sum of six squared z-scores, 16 trials a member).
# hapjax explore --params best.yaml --scenario II --trials 1000 --seed 1 --out DIR  # the validation's trials
noise: 0.0
reading: nearest
policy: pi_tar
tie: first
alpha: 1.00155
beta: 4.68108
beta_I_a: 3.43328
beta_I_b: 23.711
beta_U_a: 16.5204
beta_U_b: 0.447323
beta_S_a: 7.10175
beta_S_b: 0.154982
stop_coverage: 0.5
max_touches: 100
u_sigma: 1.25
