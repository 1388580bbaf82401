# The best of 1920 configurations of a CMA-ES fit of the paper's Table II (generation 119, member 2):
# objective 105.3898786 (sum of six squared z-scores, 64 trials a member).
# hapjax explore --params best.yaml --scenario II --trials 1000 --seed 1 --out DIR  # the validation's trials
noise: 0.0
reading: decay-omega
policy: pi_tar
tie: first
alpha: 1.06223
beta: 3.39447
beta_I_a: 0.988785
beta_I_b: 3.47582
beta_U_a: 2.29768
beta_U_b: 9.99278
beta_S_a: 20.8396
beta_S_b: 9.79142
stop_coverage: 0.369994
max_touches: 100
u_sigma: 4.79107
