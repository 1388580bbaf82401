# The best of 1920 configurations of a CMA-ES fit of the paper's Table II (generation 106, member 5):
# objective 134.1965987 (sum of six squared z-scores, 64 trials a member).
# hapjax explore --params best.yaml --scenario II --trials 1000 --seed 1 --out DIR  # the validation's trials
noise: 0.0
reading: examples/my_reading.py:knn3
policy: pi_tar
tie: first
alpha: 1.00456
beta: 18.3986
beta_I_a: 0.232399
beta_I_b: 22.819
beta_U_a: 36.9255
beta_U_b: 0.11533
beta_S_a: 29.5112
beta_S_b: 0.391031
stop_coverage: 0.414517
max_touches: 100
u_sigma: 1.25
