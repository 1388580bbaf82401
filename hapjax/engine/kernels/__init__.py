"""The exploration trial — π_per and π_tar in an action–perception loop, scanned over touches —
as three kernels that compute the same trials touch for touch (the tests hold them to it):

- `window` ("fast", the engine): a batch of trials; per touch it updates what the touch changed
  and scores only a window around ô, proving by per-tile bounds (`bounds`) that the window holds
  the global argmax (wider windows, then the full grid, for the few trials where it cannot);
- `incremental`: one trial, updating only what a touch changes, with a full-grid argmax;
- `dense` (the reference): every map recomputed from the evidence and the path at every touch.

`common` holds what they share (the touch, the stop rule, the scan over blocks of touches),
`batch` runs a batch by kernel name (`run_batch`) and makes the per-trial keys. How the fast
kernel works and what it costs: docs/performance.md.
"""

from hapjax.engine.kernels.batch import (  # noqa: F401
    KERNEL_NAMES,
    broadcast_params,
    run_batch,
    trial_keys,
)
from hapjax.engine.kernels.bounds import (  # noqa: F401
    S_BINS,
    _tile_shape,
    box_sq_distance,
    log_beta_sup,
    raise_tile_max_saliency,
    sup_bin,
    tile_boxes,
    tiles_of,
    widen_tile_bounds,
    with_neighbours,
)
from hapjax.engine.kernels.common import (  # noqa: F401
    BLOCK,
    TrialResult,
    flat_index,
    log_inhibition,
    log_inhibition_table,
    max_sq_distance,
    offsets_sq,
    touch_normals,
    unflatten,
)
from hapjax.engine.kernels.dense import dense_maps, trial_dense  # noqa: F401
from hapjax.engine.kernels.incremental import trial  # noqa: F401
from hapjax.engine.kernels.window import (  # noqa: F401
    PROOF_MARGIN,
    WINDOW_RADII,
    trials_window,
    window_fits,
)
