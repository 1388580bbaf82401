description: Material model of Martins, Ferreira & Dias (IROS 2014), estimated by hapjax.studies.calibrate.fit_table
  from the paper's Table I (k=0 and k=4). Features are dimensionless; per feature the geometric mean of
  mu over materials is fit.feature_scale.
materials:
- {name: acrylic, mu_E: 0.5182464, sigma_E: 0.18603586, mu_C: 0.20714772, sigma_C: 0.047207132}
- {name: brick, mu_E: 0.14367218, sigma_E: 0.037677877, mu_C: 1.1633409, sigma_C: 0.20201434}
- {name: copper, mu_E: 0.30124798, sigma_E: 0.1269247, mu_C: 0.2726512, sigma_C: 0.05909576}
- {name: damp sponge, mu_E: 10.71189, sigma_E: 3.7908046, mu_C: 2.068183, sigma_C: 0.16585681}
- {name: feather, mu_E: 203.04816, sigma_E: 26.810219, mu_C: 0.027785566, sigma_C: 0.0023426204}
- {name: rough foam, mu_E: 0.4498003, sigma_E: 0.39148143, mu_C: 2.4636452, sigma_C: 0.20514172}
- {name: plush toy, mu_E: 1.2421396, sigma_E: 0.09823787, mu_C: 12.346556, sigma_C: 1.41992}
- {name: silicone, mu_E: 0.21927403, sigma_E: 0.02431342, mu_C: 28.027079, sigma_C: 15.066689}
- {name: soft foam, mu_E: 0.7324002, sigma_E: 0.5447032, mu_C: 0.37602687, sigma_C: 0.04762494}
- {name: wood, mu_E: 0.22844191, sigma_E: 0.02664223, mu_C: 0.8261833, sigma_C: 0.6094711}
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
  final_loss: 0.068645
  heldout_residual: 0.04424
  jax_version: 0.10.2
  residual:
    model: exact argmax, hapjax.model.perception.classify_trial
    trials_per_material: 4000
    eval_seed: 0
    mean_tv_k0: 0.041125
    mean_tv_k4: 0.00795
    tv_k0: [0.0475, 0.07175, 0.0165, 0.0235, 0.0075, 0.04375, 0.0115, 0.029, 0.09575, 0.0645]
    tv_k4: [0.008, 0.0165, 0.01, 0.0025, 0.0, 0.011, 0.00025, 0.0, 0.025, 0.00625]
    recognition_k0: 0.691925
    recognition_k4: 0.91065
    paper_recognition_k0: 0.6955
    paper_recognition_k4: 0.91175
  not_constrained:
    materials: [M4 damp sponge, M5 feather, M7 plush toy, M8 silicone]
    why: 'recognised in at least 399 of 400 trials after 5 samples, so Table I bounds only how far their
      Gaussians overlap the others'': their sigma_E and sigma_C (from above) and their mu along the feature
      that already separates them are free within that bound, and fits of equal residual differ there'
