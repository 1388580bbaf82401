"""Sweeps: the Cartesian product of parameter values, run as one traced batch axis in chunks.

A sweep is a `SweepSpec` (study, scenarios, trials, seed, and the values of each swept name).
`plan_sweep` validates it completely — names, types, ranges, files — before anything is written,
and lays it out:

- **Settings.** The product is taken over the scenarios first (explore only), then over the
  swept names in the order given, the last one fastest (`itertools.product` order). Setting `s`
  is the index in that product; names not swept keep their defaults (`PARAMS`; the confusion
  study's λ defaults to 0.5 as in the paper's Table I).
- **Design points.** Instead of the product, `make_spec(design=...)` (`--design FILE.csv`,
  `design:` in a study file) takes an explicit list of settings: one row per setting, one column
  per name (`hapjax.studies.sweep.design`). The scenarios stay the outer loop; setting `s` is
  then (scenario, row). Both forms reach `plan_sweep` as the spec's rows (`SweepSpec.rows()`),
  so grouping, chunking, keys, resume and devices are the same code; a design that *is* a
  product (every combination, in product order) is stored as that product, with identical files.
- **Keys.** Common random numbers by default (`streams='common'`): trial `t` of every setting
  uses `fold_in(fold_in(key(seed), 0), t)` (explore) or `fold_in(fold_in(fold_in(key(seed), 0),
  m), t)` for true material `m` (confusion, 0-based), so a setting gives the same trials wherever
  it sits in a sweep, and two settings differ by their parameters only. `streams='independent'`
  folds in the setting's index `s` instead of 0. Keys depend on nothing else, so results do not
  depend on `--chunk`, the device count, the process count, resumption or the order of settings
  (`hapjax.engine.rng.KEY_RULE`, recorded in the manifest and provenance).
- **Groups.** Numeric parameters are traced: every numeric value × trial of a group is one item
  of a flat batch axis of `ExploreParams` leaves and keys. Static choices split the settings into
  groups, one compile each: explore groups by (scenario, reading, tie, policy) — the scenario because
  `run_batch` takes one scenario (same-shape scenarios reuse the compile) — and every group
  shares one horizon, the largest `max_touches` of the sweep (`max_touches` itself stays traced:
  a trial stops at its own value). Confusion has one group, compiled for the largest `samples`
  of the sweep; a setting with fewer samples reports the first decisions of its trials, which do
  not depend on the number drawn after them.
- **Chunks.** Each group's items (setting-major, then material for confusion, then trial) are
  cut into chunks of `--chunk` items (fewer if the largest group is smaller). Every chunk is
  padded to one shape — a multiple of the local device count — sharded over a 1-D
  `Mesh(jax.local_devices(), ('batch',))`, run, and the padding dropped: one compile per group
  shape, the same numbers whatever the chunking.

`run_sweep` runs the chunks through `hapjax.engine.runner` (atomic chunk files, manifest, resume) and
streams the outputs setting by setting, so memory follows the chunk, not the trial count:

- `results.csv`, one row per setting: `setting`, `scenario` (explore), the swept names, `trials`,
  then for explore `{gamma_per_l,gamma,l}_{mean,std,lo,hi}` (lo/hi: 95 % Student-t interval of
  the mean; std and interval empty for one trial) and `covered_{rate,lo,hi}` (95 % Wilson);
  for confusion `samples`, `decisions` (trials × materials), `rate`, `rate_lo`, `rate_hi` after
  the setting's `samples`, and `rate_k`, `rate_k_lo`, `rate_k_hi` after k = 1 … samples
  (average recognition rate over all materials, Wilson intervals; empty beyond `samples`).
- `trials/setting_{s:04d}.csv`: `setting` and the swept parameters' values on every row, then
  explore `scenario,trial,l,gamma,gamma_per_l,covered`; confusion `material,trial,decided_1,…`
  (1-based material numbers).
- `line.png` or `heatmap.png` (`hapjax.io.plots.sweep`; none for a design that is not a product).
"""

# The package's API: what a sweep is (spec), its layout (plan), running it (run), its files
# (outputs).

from hapjax.studies.sweep.design import (  # noqa: F401
    DESIGN_FILE,
    design_text,
    parse_design,
    product_axes,
    read_design,
    write_design,
)
from hapjax.studies.sweep.outputs import (  # noqa: F401
    Moments,
    confusion_header,
    explore_header,
    fmt,
    setting_segments,
    trial_header,
    value_columns,
    wilson,
    write_outputs,
)
from hapjax.studies.sweep.plan import (  # noqa: F401
    Group,
    Plan,
    plan_sweep,
)
from hapjax.studies.sweep.run import (  # noqa: F401
    Executor,
    _keys2,
    _keys3,
    execute,
    prepare_sweep,
    run_sweep,
)
from hapjax.studies.sweep.spec import (  # noqa: F401
    DEFAULT_CHUNK,
    DEFAULT_CHUNKS,
    DESIGN_ORDER,
    EXPLORE_COLUMNS,
    EXPLORE_FIELDS,
    MAX_SEED,
    OUTPUTS,
    SETTING_ORDER,
    STUDIES,
    STUDY_DEFAULTS,
    SWEEP_FORMAT,
    Z95,
    SweepSpec,
    check_int,
    check_study,
    default_value,
    list_params,
    make_spec,
    param_for,
    parse_set,
    parse_values,
    study_params,
)
