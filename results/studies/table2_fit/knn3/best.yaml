# The best of 1920 configurations of a CMA-ES fit of the paper's Table II (generation 109, member 7):
# objective 80.95764981 (sum of six squared z-scores, 16 trials a member).
# hapjax explore --params best.yaml --scenario II --trials 1000 --seed 1 --out DIR  # the validation's trials
noise: 0.0
reading: examples/my_reading.py:knn3
policy: pi_tar
tie: first
alpha: 1.00101
beta: 1.80469
beta_I_a: 0.695657
beta_I_b: 0.482192
beta_U_a: 11.0771
beta_U_b: 1.04889
beta_S_a: 7.35013
beta_S_b: 9.91391
stop_coverage: 0.500893
max_touches: 100
u_sigma: 1.25
