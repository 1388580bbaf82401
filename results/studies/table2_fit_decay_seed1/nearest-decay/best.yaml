# The best of 1920 configurations of a CMA-ES fit of the paper's Table II (generation 109, member 13):
# objective 77.98622692 (sum of six squared z-scores, 64 trials a member).
# hapjax explore --params best.yaml --scenario II --trials 1000 --seed 2 --out DIR  # the validation's trials
noise: 0.0
reading: nearest-decay
policy: pi_tar
tie: first
alpha: 1.02779
beta: 9.20714
beta_I_a: 8.41041
beta_I_b: 9.88347
beta_U_a: 39.9326
beta_U_b: 2.4272
beta_S_a: 4.72351
beta_S_b: 0.292916
stop_coverage: 0.370671
max_touches: 100
u_sigma: 0.566426
