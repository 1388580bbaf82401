# Does a Table II fit converge to one configuration? The nearest-face fit of table2_fit.yaml on two
# seeds, each with IPOP restarts (docs/fit.md "Restarts"): a run that pycma stops before the
# generations are spent starts again from the paper's parameters with twice the population.
#
#   hapjax study studies/fit_restarts.yaml          # -> results/studies/fit_restarts/<seed>/
#
# Compare the two sub-studies' best objectives and validations (validation.csv; their Σ z² and its
# noise: hapjax.io.report_fit.z2_noise) and each run's end (provenance.json "runs"). Budget: up to
# 400 generations of 16, 32 and 64 members × 3 scenarios × 64 trials per seed, several times the
# table2_fit fit of the same reading (about 20 minutes per seed on a 2-core machine).
# The out folder is not named table2_fit_*: REPORT.md reads those as other seeds of table2_fit.
# Its committed results keep no generation_NNN/ folders (.gitignore): a rerun replays every
# generation from history.csv and writes the same history, best and validation.
name: fit_restarts
out: results/studies/fit_restarts
trials: 64
chunk: 512
scenarios: [I, II, III]
studies:
  seed0:
    description: nearest-face, seed 0, two restarts
    study: explore
    method: cmaes
    seed: 0
    population: 16
    generations: 400
    restarts: 2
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
    settings: {reading: nearest-face}
  seed1:
    description: nearest-face, seed 1, two restarts
    study: explore
    method: cmaes
    seed: 1
    population: 16
    generations: 400
    restarts: 2
    validation_trials: 1000
    parameters: *pi_tar
    settings: {reading: nearest-face}
