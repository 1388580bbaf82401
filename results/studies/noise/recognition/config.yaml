format: hapjax-sweep/1
hapjax: 0.1.0
study: confusion
materials: default
trials: 400
seed: 0
sweep:
  noise: [0.0, 0.1, 0.25, 0.5, 0.75, 1.0]
  samples: [1, 5]
order: [noise, samples]
fixed: {}
settings: 12
setting_order: scenario (explore only), then the swept names in the order given; the last name varies
  fastest (itertools.product)
streams: common
keys: fold_in(fold_in(fold_in(key(seed), 0), material), trial)
outputs: [results, trials, plot]
inputs_sha256: {materials: 543b83ad2def63cb0cc6fc9f09ebf8e3bc73c9afe45d2b9fe5291ceb9a3a135f}
compiled_samples: 5
