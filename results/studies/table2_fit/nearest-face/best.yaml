# The best of 1920 configurations of a CMA-ES fit of the paper's Table II (generation 112, member 3):
# objective 74.78170356 (sum of six squared z-scores, 16 trials a member).
# hapjax explore --params best.yaml --scenario II --trials 1000 --seed 1 --out DIR  # the validation's trials
noise: 0.0
reading: nearest-face
policy: pi_tar
tie: first
alpha: 1.08737
beta: 78.4511
beta_I_a: 1.83868
beta_I_b: 4.16044
beta_U_a: 3.93961
beta_U_b: 0.158348
beta_S_a: 28.2443
beta_S_b: 0.170739
stop_coverage: 0.541546
max_touches: 100
u_sigma: 1.25
