"""Running a batch of trials: the kernel by name, jitted, optionally sharded over a device mesh,
and the per-trial keys."""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp

from hapjax.engine.kernels.common import TrialResult
from hapjax.engine.kernels.dense import trial_dense
from hapjax.engine.kernels.generic import trials_generic
from hapjax.engine.kernels.incremental import trial
from hapjax.engine.kernels.window import trials_window, window_fits
from hapjax.errors import HapjaxError
from hapjax.model.config import ExploreConfig
from hapjax.model.materials import MaterialTable
from hapjax.model.params import ExploreParams
from hapjax.model.scenarios import Scenario

#: "fast" (the engine): `window.trials_window`, windowed argmax with proof; "incremental":
#: `incremental.trial`, a full-grid argmax, vmapped; "generic": `generic.trial_generic`, any
#: reading and policy; "dense": the reference (`dense.trial_dense`). All give the same trials
#: touch for touch. The window kernel implements π_tar with `nearest`, `prior` and the cell-wise
#: readings (`ExploreConfig.windowed`), the incremental kernel `nearest` and `prior`
#: (`ExploreConfig.fast`); other configurations run on the generic kernel.
KERNEL_NAMES = ("fast", "incremental", "generic", "dense")
_VMAPPED = {"incremental": trial, "dense": trial_dense}


@partial(jax.jit, static_argnames=("config", "trace", "kernel", "mesh", "slots"))
def run_batch(table: MaterialTable, scenario: Scenario, params: ExploreParams, keys: jax.Array,
              config: ExploreConfig = ExploreConfig(), trace: bool = False,
              kernel: str = "fast", mesh=None, slots: int | None = None) -> TrialResult:
    """vmap of one trial over a batch: `params` leaves and `keys` share the leading axis (B,).

    Args:
      params: ExploreParams whose leaves have shape (B,) (one setting per batch element).
      keys: (B,) trial keys, each fold_in(fold_in(seed, setting), trial).
      mesh: a one-axis `jax.sharding.Mesh` over which params and keys are sharded (B a multiple
        of its size), or None. The fast kernel then runs under `shard_map`: each device its own
        slice of the batch, with its own window proofs and slots, no collectives per touch
        (left to the SPMD partitioner, the batch-level slot logic synchronises the devices at
        every touch). The other kernels are per-trial vmaps and are partitioned as they are.
      slots: the fast and generic kernels' trials stepped at once on each device (`pool.run_pool`;
        default `window.SLOTS`, `pool.SLOTS`): a slot whose trial stopped takes the next. The other
        kernels ignore it.
    """
    if kernel not in KERNEL_NAMES:
        raise HapjaxError(f"kernel={kernel!r} is not allowed (allowed: {', '.join(KERNEL_NAMES)})")
    if (kernel == "fast" and not config.windowed) or (kernel == "incremental" and not config.fast):
        kernel = "generic"           # any reading or policy: the same trials the dense kernel gives
    if kernel == "fast" and not window_fits(scenario.shape, config.horizon):
        # the ownership key would overflow int32: same trials, slower
        kernel = "incremental" if config.fast else "generic"
    if kernel in ("fast", "generic"):
        fn = (partial(trials_window, table, scenario, config=config, trace=trace, slots=slots) if kernel == "fast" else
              partial(trials_generic, table, scenario, config=config, trace=trace, slots=slots))
        if mesh is not None and mesh.size > 1:
            spec = jax.sharding.PartitionSpec(mesh.axis_names[0])
            fn = jax.shard_map(fn, mesh=mesh, in_specs=(spec, spec), out_specs=spec, check_vma=False)
        return fn(params, keys)
    f = _VMAPPED[kernel]
    return jax.vmap(lambda p, k: f(table, scenario, p, k, config, trace))(params, keys)


def trial_keys(seed: int, trial_ids, setting: int = 0) -> jax.Array:
    """Keys of trials `trial_ids` of setting `setting`: fold_in(fold_in(key(seed), setting), t)
    (setting 0 is the common stream, `hapjax.engine.streams`). Jit-able with seed and setting
    static (`hapjax.engine.cache` keeps its executable); `hapjax.engine.keys.fold_keys` gives the
    same keys on the host (tested)."""
    base = jax.random.fold_in(jax.random.key(seed), setting)
    return jax.vmap(lambda t: jax.random.fold_in(base, t))(jnp.asarray(trial_ids, jnp.uint32))


def broadcast_params(params: ExploreParams, n: int) -> ExploreParams:
    p = params.as_arrays()
    return jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n,) + x.shape), p)

