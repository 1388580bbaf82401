# The best of 1920 configurations of a CMA-ES fit of the paper's Table II (generation 107, member 10):
# objective 60.70780334 (sum of six squared z-scores, 64 trials a member).
# hapjax explore --params best.yaml --scenario II --trials 1000 --seed 1 --out DIR  # the validation's trials
noise: 0.0
reading: nearest
policy: pi_tar
tie: first
alpha: 1.0217
beta: 1.81085
beta_I_a: 0.390499
beta_I_b: 6.96867
beta_U_a: 15.8096
beta_U_b: 0.530855
beta_S_a: 8.45865
beta_S_b: 0.562708
stop_coverage: 0.478654
max_touches: 100
u_sigma: 1.25
