method: cmaes
optimizer: pycma 4.6.0 CMAEvolutionStrategy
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
scales: {alpha: log(x - 1), beta: log(x - 1), beta_I_a: log(x), beta_I_b: log(x), beta_U_a: log(x), beta_U_b: log(x),
  beta_S_a: log(x), beta_S_b: log(x), stop_coverage: linear}
fixed: {reading: nearest-face}
scenarios: [I, II, III]
trials: 64
population: 16
generations: 400
sigma0: 0.25
seed: 0
restarts: 2
incpopsize: 2
pycma_options:
  seed: 1
  popsize: 16
  bounds: [0.0, 1.0]
  maxiter: 400
  tolflatfitness: 5
pycma_randn: numpy.random.default_rng(seed).standard_normal
streams: common
chunk: 512
materials: default
objective: sum over scenarios I-III of ((mean - paper mean) / (paper sd / sqrt(10)))^2 for l and gamma_per_l;
  paper sd of gamma_per_l floored at 0.05
validation: {trials: 1000, seed: 1}
