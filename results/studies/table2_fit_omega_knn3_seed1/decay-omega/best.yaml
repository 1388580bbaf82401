# The best of 1920 configurations of a CMA-ES fit of the paper's Table II (generation 25, member 5):
# objective 109.5576794 (sum of six squared z-scores, 64 trials a member).
# hapjax explore --params best.yaml --scenario II --trials 1000 --seed 2 --out DIR  # the validation's trials
noise: 0.0
reading: decay-omega
policy: pi_tar
tie: first
alpha: 1.03238
beta: 39.5499
beta_I_a: 0.100065
beta_I_b: 2.51615
beta_U_a: 12.2171
beta_U_b: 2.21894
beta_S_a: 18.3055
beta_S_b: 1.33807
stop_coverage: 0.569898
max_touches: 100
u_sigma: 2.4174
