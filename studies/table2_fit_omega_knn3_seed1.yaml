# studies/table2_fit.yaml's decay-omega and knn3 fits on another seed (seed 1), apart from
# table2_fit_seed1.yaml so that those two fits' folder stays as it ran. Everything but the seed,
# the name and the folder must stay as in table2_fit.yaml (tests/test_fit.py checks it);
# REPORT.md's fit section quotes this folder's objectives beside the first seed's.
#
#   hapjax study studies/table2_fit_omega_knn3_seed1.yaml   # -> results/studies/table2_fit_omega_knn3_seed1/
name: table2_fit_omega_knn3_seed1
out: results/studies/table2_fit_omega_knn3_seed1
seed: 1
trials: 64                     # per member and scenario (the paper had 10)
chunk: 512
scenarios: [I, II, III]
studies:
  decay-omega:
    study: explore
    method: cmaes
    population: 16
    generations: 120
    validation_trials: 1000
    parameters: &with_sigma
      alpha: [1.001, 1.1]
      beta: [1.8, 81.0]
      beta_I_a: [0.1, 10.0]
      beta_I_b: [0.25, 25.0]
      beta_U_a: [0.4, 40.0]
      beta_U_b: [0.1, 10.0]
      beta_S_a: [0.3, 30.0]
      beta_S_b: [0.1, 10.0]
      stop_coverage: [0.3, 1.0]
      u_sigma: [0.25, 5.0]
    settings: {reading: decay-omega}
  knn3:
    description: the example user reading of examples/my_reading.py
    study: explore
    method: cmaes
    population: 16
    generations: 120
    validation_trials: 1000
    parameters:
      alpha: [1.001, 1.1]
      beta: [1.8, 81.0]
      beta_I_a: [0.1, 10.0]
      beta_I_b: [0.25, 25.0]
      beta_U_a: [0.4, 40.0]
      beta_U_b: [0.1, 10.0]
      beta_S_a: [0.3, 30.0]
      beta_S_b: [0.1, 10.0]
      stop_coverage: [0.3, 1.0]
    settings: {reading: "examples/my_reading.py:knn3"}
