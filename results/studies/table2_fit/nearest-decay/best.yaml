# The best of 1920 configurations of a CMA-ES fit of the paper's Table II (generation 113, member 9):
# objective 57.88282807 (sum of six squared z-scores, 16 trials a member).
# hapjax explore --params best.yaml --scenario II --trials 1000 --seed 1 --out DIR  # the validation's trials
noise: 0.0
reading: nearest-decay
policy: pi_tar
tie: first
alpha: 1.00288
beta: 5.91318
beta_I_a: 0.198469
beta_I_b: 23.1233
beta_U_a: 39.6798
beta_U_b: 0.660852
beta_S_a: 20.6771
beta_S_b: 0.650294
stop_coverage: 0.501823
max_touches: 100
u_sigma: 0.458132
