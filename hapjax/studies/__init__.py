"""Studies and reproduction: `simulate`, the confusion study, sweeps, YAML study files, the paper's
results (`reproduce`), the fit of the material table (`calibrate`) and the benchmark suite."""
