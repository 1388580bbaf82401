"""Policies: the rule that picks the next touch. π_tar is the paper's; the others are baselines a
reviewer asks for first ("how much better than simple strategies is the model?").

A policy is a pure function `policy(x: PolicyInputs) -> int32 flat voxel index`, run once per
touch after the reading (`hapjax.model.readings`) has produced the maps.

- `pi_tar` (the paper, eq:equationMain): argmax of log P(I|O) + log P(U|O) + log P(S|O,T);
- `greedy-uncertain`: π_tar without the saliency term, argmax of log P(I|O) + log P(U|O);
- `random-neighbour`: a uniformly random unvisited face neighbour of ô, else any face neighbour;
- `edge-oracle`: knows the map: the nearest benchmark voxel not yet covered (within Chebyshev
  distance 1 of a visited voxel), ties to the lowest index — the lower bound on l under the
  stop rule.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import jax
import jax.numpy as jnp

from hapjax.errors import HapjaxError
from hapjax.model import target as tar


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class PolicyInputs:
    """One trial after touch j: the scored maps' log densities and what the baselines need."""

    LI: jax.Array            # (V,) log P(I|O) at each voxel's distance from ô
    LU: jax.Array            # (V,) log P(U|O)
    LS: jax.Array            # (V,) log P(S|O,T)
    visited: jax.Array       # (V,) bool
    covered: jax.Array       # (V,) bool: within Chebyshev distance 1 of a visited voxel
    benchmark: jax.Array     # (V,) bool: the benchmark path B
    coords: jax.Array        # (V, 3) int32
    last: jax.Array          # () int32 ô
    key: jax.Array           # this touch's key, fold_in(trial key, j)
    random_ties: bool = field(metadata=dict(static=True), default=False)
    shape: tuple = field(metadata=dict(static=True), default=(1, 1, 1))


def _argmax(score, x: PolicyInputs):
    tie_key = jax.random.fold_in(x.key, 1) if x.random_ties else None
    return tar.select_target(score, tie_key)


def pi_tar(x: PolicyInputs):
    """ô = argmax_v P(O | t, s, i, u), eq:equationMain (ties: the config's tie rule)."""
    return _argmax(x.LI + x.LU + x.LS, x)


def greedy_uncertain(x: PolicyInputs):
    """π_tar without the saliency term: argmax of log P(I|O) + log P(U|O)."""
    return _argmax(x.LI + x.LU, x)


def random_neighbour(x: PolicyInputs):
    """A uniformly random unvisited face neighbour of ô, else a uniformly random face neighbour."""
    c = x.coords[x.last]
    hi = jnp.asarray(x.shape) - 1
    steps = jnp.concatenate([jnp.eye(3, dtype=jnp.int32), -jnp.eye(3, dtype=jnp.int32)])   # (6, 3)
    nb = c[None, :] + steps
    inside = jnp.all((nb >= 0) & (nb <= hi), axis=-1)
    flat = (jnp.clip(nb[:, 0], 0, hi[0]) * x.shape[1] + jnp.clip(nb[:, 1], 0, hi[1])) * x.shape[2] \
        + jnp.clip(nb[:, 2], 0, hi[2])
    fresh = inside & ~x.visited[flat]
    pool = jnp.where(jnp.any(fresh), fresh, inside)
    r = jax.random.uniform(jax.random.fold_in(x.key, 2), (6,))
    return flat[jnp.argmax(jnp.where(pool, r, -1.0))].astype(jnp.int32)


def edge_oracle(x: PolicyInputs):
    """The nearest benchmark voxel not yet covered (Euclidean from ô), ties to the lowest index;
    ô itself when every benchmark voxel is covered (the trial has then stopped)."""
    d = x.coords - x.coords[x.last]
    d2 = jnp.sum(d * d, axis=-1)
    todo = x.benchmark & ~x.covered
    big = jnp.iinfo(jnp.int32).max
    key = jnp.where(todo, d2, big)
    best = jnp.min(key)
    idx = jnp.arange(key.shape[0], dtype=jnp.int32)
    nxt = jnp.min(jnp.where(key == best, idx, key.shape[0])).astype(jnp.int32)
    return jnp.where(best < big, nxt, x.last).astype(jnp.int32)


POLICIES: dict[str, Callable] = {
    "pi_tar": pi_tar,
    "random-neighbour": random_neighbour,
    "greedy-uncertain": greedy_uncertain,
    "edge-oracle": edge_oracle,
}
#: Policies that read the saliency S (the others let the kernel skip it).
USES_SALIENCY = ("pi_tar",)


def policies() -> tuple[str, ...]:
    return tuple(POLICIES)


def get_policy(name: str) -> Callable:
    try:
        return POLICIES[name]
    except KeyError:
        raise HapjaxError(f"policy {name!r} is not allowed (allowed: {', '.join(POLICIES)})") from None


def policy_saliency(omega, S, shape, policy: str):
    """The S a policy scores: the reading's own S, else the Sobel of Ω (eq:ssDetermination) for a
    policy that reads S, else zeros (not computed)."""
    if S is not None:
        return S
    if policy in USES_SALIENCY:
        return tar.saliency(omega.reshape(shape)).reshape(-1)
    return jnp.zeros_like(omega)


def pick(params, config, shape, LI, omega, U, S, visited, covered_padded, benchmark, coords, last, key, j):
    """One trial's next target under `config.policy` from the reading's maps (flat (V,)) and
    log P(I|O) (`LI`), and whether the maps were finite: (int32 flat index, bool).

    `covered_padded`: the stop rule's (X+2, Y+2, Z+2) coverage grid; `key`: the trial's key."""
    finite = jnp.all(jnp.isfinite(omega)) & jnp.all(jnp.isfinite(U)) & jnp.all(jnp.isfinite(S))
    LU = tar.log_beta(U, params.beta_U_a, params.beta_U_b)
    LS = (tar.log_beta(S, params.beta_S_a, params.beta_S_b) if config.policy in USES_SALIENCY
          else jnp.zeros_like(LU))
    px = PolicyInputs(LI=LI, LU=LU, LS=LS, visited=visited, covered=covered_padded[1:-1, 1:-1, 1:-1].reshape(-1),
                      benchmark=benchmark, coords=coords, last=last, key=jax.random.fold_in(key, j),
                      random_ties=config.tie == "random", shape=shape)
    return get_policy(config.policy)(px), finite

