# The best of 1920 configurations of a CMA-ES fit of the paper's Table II (generation 14, member 14):
# objective 81.9567568 (sum of six squared z-scores, 64 trials a member).
# hapjax explore --params best.yaml --scenario II --trials 1000 --seed 2 --out DIR  # the validation's trials
noise: 0.0
reading: examples/my_reading.py:knn3
policy: pi_tar
tie: first
alpha: 1.09388
beta: 2.47487
beta_I_a: 0.409865
beta_I_b: 21.4172
beta_U_a: 7.99328
beta_U_b: 0.100146
beta_S_a: 26.6385
beta_S_b: 0.210186
stop_coverage: 0.375335
max_touches: 100
u_sigma: 1.25
