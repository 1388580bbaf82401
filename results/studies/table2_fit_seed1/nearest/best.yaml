# The best of 1920 configurations of a CMA-ES fit of the paper's Table II (generation 116, member 12):
# objective 44.12749429 (sum of six squared z-scores, 64 trials a member).
# hapjax explore --params best.yaml --scenario II --trials 1000 --seed 2 --out DIR  # the validation's trials
noise: 0.0
reading: nearest
policy: pi_tar
tie: first
alpha: 1.04654
beta: 2.71849
beta_I_a: 0.243784
beta_I_b: 24.1815
beta_U_a: 32.4184
beta_U_b: 0.273462
beta_S_a: 27.2527
beta_S_b: 1.06751
stop_coverage: 0.48569
max_touches: 100
u_sigma: 1.25
