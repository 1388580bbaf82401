"""Policies: the rule that picks the next touch. π_tar is the paper's; the others are baselines a
reviewer asks for first ("how much better than simple strategies is the model?").

A policy is a pure, jit-able function `policy(x: PolicyInputs) -> int32 flat voxel index`, run
once per touch after the reading (`hapjax.model.readings`) has produced the maps. It sees the
maps (Ω, U, S, I), their log densities, the reading's inputs (the path, the posteriors, the
nearest visited voxels), the stop rule's coverage, the benchmark, the parameters and this touch's
key; what it does not read costs nothing (`policy_reads`: the kernels compute the Sobel S only
for a policy whose jaxpr reads S or log P(S|O,T)).

- `pi_tar` (the paper, eq:equationMain): argmax of log P(I|O) + log P(U|O) + log P(S|O,T);
- `greedy-uncertain`: π_tar without the saliency term, argmax of log P(I|O) + log P(U|O);
- `random-neighbour`: a uniformly random unvisited face neighbour of ô, else any face neighbour;
- `edge-oracle`: knows the map: the nearest benchmark voxel not yet covered (within Chebyshev
  distance 1 of a visited voxel), ties to the lowest index — the lower bound on l under the
  stop rule.

Others plug in without editing hapjax: `register_policy(name, fn)` from Python, or `FILE.py:NAME`
wherever a policy is named (CLI `--policy`, `--set policy=…`, a design column, a study's
`policy:`, `simulate(policy=)`), checked on an example trial by `check_policy`.
docs/extending.md shows how; examples/my_policy.py is one.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
from dataclasses import dataclass, field
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from hapjax.errors import HapjaxError
from hapjax.model import target as tar
from hapjax.model.params import ExploreParams
from hapjax.model.readings import ReadingInputs, example_inputs, get_reading
from hapjax.model.registry import Registry


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class PolicyInputs:
    """One trial after touch j: what a policy may read, flat (V,) over the voxels in C order."""

    omega: jax.Array         # (V,) Ω, the reading's perceived material map
    U: jax.Array             # (V,) U, the reading's uncertainty map
    S: jax.Array             # (V,) S, the saliency (the reading's, else the Sobel of Ω)
    I: jax.Array             # (V,) I, the inhibition of return at each voxel's distance from ô
    LI: jax.Array            # (V,) log P(I|O)
    LU: jax.Array            # (V,) log P(U|O)
    LS: jax.Array            # (V,) log P(S|O,T)
    visited: jax.Array       # (V,) bool
    covered: jax.Array       # (V,) bool: within Chebyshev distance 1 of a visited voxel
    benchmark: jax.Array     # (V,) bool: the benchmark path B
    coords: jax.Array        # (V, 3) int32
    last: jax.Array          # () int32 ô
    key: jax.Array           # this touch's key, fold_in(trial key, j)
    inputs: ReadingInputs    # the reading's inputs: posteriors, nearest visited voxels, the path
    params: ExploreParams    # the trial's traced parameters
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


BUILTIN: dict[str, Callable] = {
    "pi_tar": pi_tar,
    "random-neighbour": random_neighbour,
    "greedy-uncertain": greedy_uncertain,
    "edge-oracle": edge_oracle,
}


# ============================================================================ the registry

def policies() -> tuple[str, ...]:
    """The names a policy may be given by: built-ins first, then the registered ones."""
    return POLICIES.names()


def get_policy(name: str) -> Callable:
    """The function of a registered policy (built-in, `register_policy`, or a loaded file)."""
    return POLICIES.get(name)


def register_policy(name: str, fn: Callable) -> str:
    """Add policy `fn` under `name` after checking it (`check_policy`) on a small example trial.

    Raises:
      HapjaxError: a taken name, a bad signature, an index that is not an integer inside the
        grid, or NaN.
    """
    return POLICIES.register(name, fn)


def resolve_policy(name: str) -> str:
    """Check a policy's name, loading `FILE.py:NAME` once (registered under that string).

    Returns the name to put in `ExploreConfig.policy`.
    """
    return POLICIES.resolve(name)


def example_policy_inputs(shape=(6, 5, 1), n_materials: int = 10, seed: int = 0) -> PolicyInputs:
    """A small, concrete `PolicyInputs`: `readings.example_inputs` read by `nearest` and scored
    at the default parameters."""
    x = example_inputs(shape, n_materials, seed)
    params = ExploreParams().as_arrays()
    maps = get_reading("nearest")(x, params)
    V = int(np.prod(shape))
    bench = np.zeros(V, bool)
    bench[: max(1, V // 3)] = True
    S = tar.saliency(maps.omega.reshape(shape)).reshape(-1)
    return policy_inputs(params, shape, maps.omega, maps.U, S, None, None, x,
                         jnp.zeros(tuple(s + 2 for s in shape), bool), jnp.asarray(bench),
                         jax.random.key(seed), jnp.int32(1), random_ties=False, reads=frozenset({"S", "LS"}))


def check_policy(fn, name: str) -> None:
    """Check a policy's signature and pick on an example trial (`example_policy_inputs`): it must
    take one argument (the PolicyInputs) and return one integer flat index inside the grid."""
    if not callable(fn):
        raise HapjaxError(f"policy {name!r} is not a function")
    try:
        inspect.signature(fn).bind(None)
    except (TypeError, ValueError):
        raise HapjaxError(f"policy {name!r} must take one argument (the PolicyInputs)") from None
    x = example_policy_inputs()
    V = x.visited.shape[0]
    try:
        out = jax.eval_shape(fn, x)
    except HapjaxError as e:
        raise HapjaxError(f"policy {name!r}: {e}") from None
    except Exception as e:  # tracing the user's function
        raise HapjaxError(f"policy {name!r} fails on an example trial ({type(e).__name__}: {e})") from None
    if not hasattr(out, "shape") or out.shape != ():
        raise HapjaxError(f"policy {name!r} returns {getattr(out, 'shape', type(out).__name__)}, "
                          "expected one flat voxel index (a scalar)")
    v = np.asarray(jax.jit(fn)(x))
    if not np.issubdtype(v.dtype, np.integer):
        if not np.isfinite(v):
            raise HapjaxError(f"policy {name!r} returns {v} (not finite) on an example trial")
        raise HapjaxError(f"policy {name!r} returns a {v.dtype} ({v}); it must return an integer flat "
                          "voxel index (jnp.argmax gives one)")
    if not 0 <= int(v) < V:
        raise HapjaxError(f"policy {name!r} returns index {int(v)} on an example trial, outside the "
                          f"grid's {V} voxels (0..{V - 1})")


#: The policies by name (`hapjax.model.registry.Registry`): the built-ins, then the user's.
POLICIES = Registry("policy", BUILTIN, check_policy)


_MAP_FIELDS = ("omega", "U", "S", "I", "LI", "LU", "LS", "visited", "covered", "benchmark", "coords", "last", "key")


@functools.lru_cache(maxsize=None)
def policy_reads(name: str) -> frozenset[str]:
    """The fields of `PolicyInputs` that policy `name` reads (those its jaxpr on an example trial
    consumes; `inputs` and `params` as one name each). The kernels compute S — the Sobel of Ω —
    only for a policy that reads `S` or `LS`; XLA drops whatever else goes unread."""
    fn = get_policy(name)
    x = example_policy_inputs()
    names = list(_MAP_FIELDS) + ["inputs", "params"]
    vals = [getattr(x, k) for k in names]

    def run(*v):
        return fn(dataclasses.replace(x, **dict(zip(names, v))))

    flat, tree = jax.tree_util.tree_flatten(vals)
    owner = [i for i, v in enumerate(vals) for _ in jax.tree_util.tree_leaves(v)]
    jaxpr = jax.make_jaxpr(lambda *leaves: run(*jax.tree_util.tree_unflatten(tree, leaves)))(*flat).jaxpr
    used = {id(v) for e in jaxpr.eqns for v in e.invars} | {id(v) for v in jaxpr.outvars}
    return frozenset(names[owner[i]] for i, v in enumerate(jaxpr.invars) if id(v) in used)


def reads_saliency(name: str) -> bool:
    """Policy `name` reads S or log P(S|O,T), so the kernel must compute the Sobel of Ω."""
    return bool(policy_reads(name) & {"S", "LS"})


def policy_saliency(omega, S, shape, policy: str):
    """The S a policy scores: the reading's own S, else the Sobel of Ω (eq:ssDetermination) for a
    policy that reads S (`reads_saliency`), else zeros (not computed)."""
    if S is not None:
        return S
    if reads_saliency(policy):
        return tar.saliency(omega.reshape(shape)).reshape(-1)
    return jnp.zeros_like(omega)


def policy_inputs(params, shape, omega, U, S, I, LI, x: ReadingInputs, covered_padded, benchmark, key, j, *,
                  random_ties: bool, reads: frozenset) -> PolicyInputs:
    """The PolicyInputs of one trial after touch `j` (`key`: the trial's key). `S`, `I` and `LI`
    may be None: S then zeros unless `reads` names S or LS, I and LI from ô's distances."""
    S = jnp.zeros_like(omega) if S is None else S
    if I is None or LI is None:
        # I of eq:inhibition_level_cell_v in log space, at exact integer squared distances (as the
        # kernels' tables): a policy that reads neither costs nothing (XLA drops it)
        dv = (x.coords - x.coords[x.last]).astype(jnp.float32)
        log_I, log_1mI = tar.log_inhibition_terms(jnp.sum(dv * dv, axis=-1), shape, params.alpha, params.beta)
        I = jnp.exp(log_I) if I is None else I
        LI = tar.log_beta_of_logs(log_I, log_1mI, params.beta_I_a, params.beta_I_b) if LI is None else LI
    LU = tar.log_beta(U, params.beta_U_a, params.beta_U_b)
    LS = tar.log_beta(S, params.beta_S_a, params.beta_S_b) if reads & {"S", "LS"} else jnp.zeros_like(LU)
    return PolicyInputs(omega=omega, U=U, S=S, I=I, LI=LI, LU=LU, LS=LS, visited=x.visited,
                        covered=covered_padded[1:-1, 1:-1, 1:-1].reshape(-1), benchmark=benchmark,
                        coords=x.coords, last=x.last, key=jax.random.fold_in(key, j), inputs=x, params=params,
                        random_ties=random_ties, shape=tuple(shape))


def pick(params, config, shape, LI, omega, U, S, x: ReadingInputs, covered_padded, benchmark, key, j, I=None):
    """One trial's next target under `config.policy` from the reading's maps (flat (V,)), its
    inputs `x` and log P(I|O) (`LI`), and whether the maps were finite and the pick inside the
    grid: (int32 flat index, bool).

    `covered_padded`: the stop rule's (X+2, Y+2, Z+2) coverage grid; `key`: the trial's key."""
    ok = jnp.all(jnp.isfinite(omega)) & jnp.all(jnp.isfinite(U)) & jnp.all(jnp.isfinite(S))
    px = policy_inputs(params, shape, omega, U, S, I, LI, x, covered_padded, benchmark, key, j,
                       random_ties=config.tie == "random", reads=policy_reads(config.policy))
    nxt = jnp.asarray(get_policy(config.policy)(px))
    V = omega.shape[0]
    ok = ok & (nxt >= 0) & (nxt < V)
    return jnp.clip(nxt, 0, V - 1).astype(jnp.int32), ok
