# Noise-level study (SPEC "Noise-level study"; the paper's bar figure, values lost):
# recognition rate of π_per with 1 and 5 samples per trial, and Γ/l of the three scenarios,
# over the sensor-noise level λ (noise std = λ·μ of the material, SPEC "π_per").
#
#   hapjax study studies/noise.yaml                 # -> results/studies/noise/{recognition,exploration}
#   hapjax study studies/noise.yaml --out DIR       # elsewhere
#
# Rerun the same command to resume an interrupted run.
name: noise
out: results/studies/noise
seed: 0
studies:
  recognition:
    description: recognition rate after 1 and after 5 samples (k = 0 and k = 4 of Table I)
    study: confusion
    trials: 400                 # per true material, as in Table I
    settings:
      noise: [0, 0.1, 0.25, 0.5, 0.75, 1.0]
      samples: [1, 5]           # compiled once for 5; the 1-sample rate is the first decision
  exploration:
    description: Γ/l, l and coverage of scenarios I–III, both readings of unvisited voxels
    study: explore
    scenarios: [I, II, III]
    trials: 200
    settings:
      noise: [0, 0.1, 0.25, 0.5, 0.75, 1.0]
      fill: [nearest, prior]
