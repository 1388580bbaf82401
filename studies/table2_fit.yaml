# Table II as an inverse problem (docs/fit.md): is there a configuration of the paper's model that
# gives the paper's paths? For each reading of unvisited voxels, CMA-ES (pycma) fits the eight π_tar
# parameters, the reading's σ where it has one, and the stop rule's coverage fraction to the six
# Table II means (l and Γ/l in Scenarios I–III), measured in the paper's standard errors
# (σ / √10; Γ/l's σ floored at 0.05, its printing's rounding).
#
#   hapjax study studies/table2_fit.yaml            # -> results/studies/table2_fit/<reading>/
#
# The box: every π_tar parameter 0.1×–10× its default on a log scale; α and β through α − 1 and
# β − 1 (α − 1 = 0.01 × 0.1…10; β − 1 = 8 × 0.1…10, since β must stay above 1); σ 0.2×–4×;
# stop_coverage 0.3–1 (linear). The start is the paper's parameters (SPEC defaults).
#
# Each generation's population is one sweep over design points, scenarios I–III, every member on
# the same trial keys (common random numbers). Rerun the same command to resume a killed fit from
# its last finished generation; the same seed writes the same bytes.
#
# Budget: 16 members × 120 generations × 3 scenarios × 64 trials = 368,640 trials per reading
# (a few million touches), then 3 × 1,000 validation trials; sized from the touches/s of a
# scaled-down copy of this file on the 2-core machine (docs/fit.md "Budget"). Each reading's
# provenance.json records the touches/s of its own run.
name: table2_fit
out: results/studies/table2_fit
seed: 0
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
  nearest-decay:
    study: explore
    method: cmaes
    population: 16
    generations: 120
    validation_trials: 1000
    parameters: &with_sigma
      <<: *pi_tar
      u_sigma: [0.25, 5.0]
    settings: {reading: nearest-decay}
  decay-omega:
    study: explore
    method: cmaes
    population: 16
    generations: 120
    validation_trials: 1000
    parameters: *with_sigma
    settings: {reading: decay-omega}
  knn3:
    description: the example user reading of examples/my_reading.py
    study: explore
    method: cmaes
    population: 16
    generations: 120
    validation_trials: 1000
    parameters: *pi_tar
    settings: {reading: "examples/my_reading.py:knn3"}
