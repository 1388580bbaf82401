# studies/table2_fit.yaml's nearest and nearest-face fits on another seed (seed 1): whether a second
# seed lands on the same objective tells a converged fit from a lucky one. Everything but the seed,
# the name and the folder must stay as in table2_fit.yaml (tests/test_fit.py checks it); REPORT.md's
# fit section quotes this folder's objectives beside the first seed's.
#
#   hapjax study studies/table2_fit_seed1.yaml      # -> results/studies/table2_fit_seed1/
name: table2_fit_seed1
out: results/studies/table2_fit_seed1
seed: 1
trials: 64                     # per member and scenario (the paper had 10)
chunk: 512
scenarios: [I, II, III]
studies:
  nearest:
    description: the default reading
    study: explore
    method: cmaes
    population: 16
    generations: 120
    sigma0: 0.25
    validation_trials: 1000
    parameters: &pi_tar
      alpha: [1.001, 1.1]
      beta: [1.8, 81.0]
      beta_I_a: [0.1, 10.0]
      beta_I_b: [0.25, 25.0]
      beta_U_a: [0.4, 40.0]
      beta_U_b: [0.1, 10.0]
      beta_S_a: [0.3, 30.0]
      beta_S_b: [0.1, 10.0]
      stop_coverage: [0.3, 1.0]
    settings: {reading: nearest}
  nearest-face:
    study: explore
    method: cmaes
    population: 16
    generations: 120
    validation_trials: 1000
    parameters: *pi_tar
    settings: {reading: nearest-face}
