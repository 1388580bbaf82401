description: Material model of Martins, Ferreira & Dias (IROS 2014), estimated by hapjax.calibrate.fit_table
  from the paper's Table I (k=0 and k=4). Features are dimensionless; per feature the geometric mean of
  mu over materials is fit.feature_scale.
materials:
- {name: acrylic, mu_E: 0.5009222, sigma_E: 0.18114768, mu_C: 0.20100449, sigma_C: 0.047182683}
- {name: brick, mu_E: 0.14616215, sigma_E: 0.037360676, mu_C: 1.1546779, sigma_C: 0.1984601}
- {name: copper, mu_E: 0.28864372, sigma_E: 0.1283741, mu_C: 0.26520133, sigma_C: 0.057897158}
- {name: damp sponge, mu_E: 10.092428, sigma_E: 3.2289174, mu_C: 2.055527, sigma_C: 0.16585188}
- {name: feather, mu_E: 208.31686, sigma_E: 23.830622, mu_C: 0.03508645, sigma_C: 0.003404912}
- {name: rough foam, mu_E: 0.46889842, sigma_E: 0.39518285, mu_C: 2.447141, sigma_C: 0.20060942}
- {name: plush toy, mu_E: 1.2401854, sigma_E: 0.10542576, mu_C: 12.035472, sigma_C: 1.3233509}
- {name: silicone, mu_E: 0.22794217, sigma_E: 0.025162458, mu_C: 25.842701, sigma_C: 9.368932}
- {name: soft foam, mu_E: 0.7313251, sigma_E: 0.51046675, mu_C: 0.3610353, sigma_C: 0.046786502}
- {name: wood, mu_E: 0.23217314, sigma_E: 0.02655804, mu_C: 0.81975746, sigma_C: 0.6041983}
fit:
  method: 'joint fit of Table I k=0 and k=4: smooth softmax(ll/T) surrogate on scrambled-Sobol common
    random numbers, T annealed; smoothed TV + recognition loss; MDS multi-start; exact argmax check'
  loss: tv
  loss_eps: 0.003
  rec_weight: 1.0
  optimizer: optax.adam, cosine-decayed step size
  seed: 0
  noise: 0.5
  feature_scale: 1.0
  starts: 24
  screen:
    steps: 400
    points: 1024
    lr: 0.05
    temperature: [1.0, 0.05]
  refine:
    steps: 1000
    points: 4096
    lr: 0.02
    temperature: [0.1, 0.01]
    starts: 4
  best_start: 2
  final_loss: 0.068506
  heldout_residual: 0.044337
  jax_version: 0.10.2
  residual:
    model: exact argmax, hapjax.perception.classify_trial
    trials_per_material: 4000
    eval_seed: 0
    mean_tv_k0: 0.041075
    mean_tv_k4: 0.007775
    tv_k0: [0.04925, 0.074, 0.01675, 0.02475, 0.0075, 0.04225, 0.011, 0.0255, 0.09425, 0.0655]
    tv_k4: [0.00975, 0.013, 0.00575, 0.0025, 0.0, 0.01525, 0.00025, 0.0, 0.02425, 0.007]
    recognition_k0: 0.6922
    recognition_k4: 0.909925
    paper_recognition_k0: 0.6955
    paper_recognition_k4: 0.91175
