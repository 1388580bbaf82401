# Readings and policies side by side (docs/extending.md "Readings and policies"): every built-in
# reading of unvisited voxels, `nearest-decay` over σ, the example user reading `knn3`, and the
# baseline policies, on Scenarios I–III, 200 trials a setting, λ = 0 (Table II's conditions).
# One row of results.csv per setting (scenario × design row) with columns scenario, reading,
# policy and u_sigma beside the statistics; l_vs_gamma_per_l.png puts each setting beside the
# paper's ten trials per scenario. REPORT.md's "Why l is twice the paper's" quotes the table.
#
#   hapjax study studies/readings.yaml          # from the repository root -> results/studies/readings
name: readings
out: results/studies/readings
seed: 0
trials: 200
scenarios: [I, II, III]
studies:
  compare:
    description: l and Γ/l of each reading and policy against the paper's Table II
    study: explore
    design: studies/readings_design.csv
    figure: paper_table2
    outputs: [results, trials]
