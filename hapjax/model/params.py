"""The traced parameters of an exploration trial: one pytree, sweepable without recompiling.

The static choices (reading, policy, tie rule, horizon) are `hapjax.model.config.ExploreConfig`;
every user-settable name with its default, kind and range is `hapjax.model.settings.PARAMS`.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import jax
import jax.numpy as jnp


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class ExploreParams:
    """Traced parameters of π_tar and of the exploration trial (scalars, or batched by vmap)."""

    noise: jax.Array = 0.0            # λ, additive sensor noise as a fraction of μ
    alpha: jax.Array = 1.01           # inhibition α
    beta: jax.Array = 9.0             # inhibition β (exponent read as β − 1)
    beta_I_a: jax.Array = 1.0         # P(I|O) = Beta(1, 2.5)
    beta_I_b: jax.Array = 2.5
    beta_U_a: jax.Array = 4.0         # P(U|O) = Beta(4, 1)
    beta_U_b: jax.Array = 1.0
    beta_S_a: jax.Array = 3.0         # P(S|O,T) = Beta(3, 1)
    beta_S_b: jax.Array = 1.0
    stop_coverage: jax.Array = 0.95   # fraction of benchmark voxels within Chebyshev 1
    max_touches: jax.Array = 100      # stop after this many touches (≤ the static horizon)
    u_sigma: jax.Array = 1.25         # σ of the decaying readings (`nearest-decay`, `decay-omega`), voxels

    def as_arrays(self) -> "ExploreParams":
        kw = {f.name: jnp.asarray(getattr(self, f.name),
                                  jnp.int32 if f.name == "max_touches" else jnp.float32)
              for f in fields(self)}
        return ExploreParams(**kw)

    def replace(self, **kw) -> "ExploreParams":
        return replace(self, **kw)
