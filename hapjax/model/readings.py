"""Readings: how π_tar sees the voxels it has not touched.

The paper scores every voxel of the grid (eq:equationMain) from its perceived material map Ω and
its uncertainty U, but says nothing of voxels not yet touched. A *reading* is that rule: a pure,
jit-able function

    reading(x: ReadingInputs, params: ExploreParams) -> ReadingMaps | (omega, U) | (omega, U, S)

from the per-voxel posteriors and the path so far (`ReadingInputs`, one trial, flat over the V
voxels in C order) to the maps π_tar scores: Ω (V,) and U (V,) in [0, 1], and optionally S (V,)
(when left out, S is the Sobel saliency of Ω, eq:ssDetermination). It runs once per touch, after
the touch's evidence is in, batched by vmap over trials.

Built in (`readings()` lists them): `prior` and `nearest` (SPEC), `nearest-face`,
`nearest-decay` (σ = `u_sigma`), `nearest-all` and `decay-omega`. Others plug in without
editing hapjax: `register_reading(name, fn)` from Python, or `FILE.py:NAME` wherever a reading is
named (CLI `--reading`, `simulate(reading=)`, a YAML study's `reading:`), loaded and checked by
`resolve_reading`. docs/extending.md shows how.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import math
from dataclasses import dataclass, field
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from hapjax.errors import HapjaxError
from hapjax.model import target as tar
from hapjax.model.params import ExploreParams
from hapjax.model.registry import Registry, is_file_spec  # noqa: F401  (is_file_spec: public here too)

BIG = np.iinfo(np.int32).max
#: How many nearest visited voxels `ReadingInputs.knearest` lists.
K_NEAREST = 4


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class ReadingInputs:
    """What a reading sees, one trial after touch `j`: flat (V,) maps in C order over (x, y, z).

    Every visited voxel's own entries come from its posterior; an unvisited voxel's are the
    uniform prior's. `nearest`, `d2_nearest`, `knearest` and `d2_knearest` are kept
    incrementally by the kernels; a kernel keeps only the inputs its reading reads
    (`inputs_read`), so an input costs nothing to the readings that do not use it.
    """

    log_post: jax.Array      # (V, N) normalised log posterior (uniform −log N while unvisited)
    omega: jax.Array         # (V,) Ω of the voxel's own posterior (0.5 while unvisited)
    U: jax.Array             # (V,) U of the voxel's own posterior (1 while unvisited)
    visited: jax.Array       # (V,) bool
    first_visit: jax.Array   # (V,) int32 touch of the first visit (int32 max while unvisited)
    nearest: jax.Array       # (V,) int32 nearest visited voxel, earliest visited on ties (itself if visited)
    d2_nearest: jax.Array    # (V,) float32 squared distance to it, in voxels²
    log_post_nearest: jax.Array  # (V, N) its log posterior, log_post[nearest] (gathered for you)
    post_nearest: jax.Array  # (N, V) its posterior as probabilities, material first: exp(log_post_nearest).T
    knearest: jax.Array      # (K, V) int32 the K = K_NEAREST nearest visited voxels, nearest first
                             # (earliest visited first on ties), −1 where fewer are visited
    d2_knearest: jax.Array   # (K, V) float32 their squared distances (inf where −1)
    path: jax.Array          # (H,) int32 the distinct visited voxels in first-visit order, −1 beyond
    n_visited: jax.Array     # () int32 how many there are
    last: jax.Array          # () int32 ô, the voxel touched last
    coords: jax.Array        # (V, 3) int32 voxel coordinates
    task: jax.Array          # (2,) int32 the task's materials a, b (0-based)
    shape: tuple = field(metadata=dict(static=True), default=(1, 1, 1))


class ReadingMaps(NamedTuple):
    """What π_tar scores: Ω and U (V,), and S (V,) when the reading sets it (else the Sobel of Ω)."""

    omega: jax.Array
    U: jax.Array
    S: jax.Array | None = None


def as_maps(out) -> ReadingMaps:
    """A reading's return value as ReadingMaps (a tuple of 2 or 3 arrays is accepted)."""
    if isinstance(out, ReadingMaps):
        return out
    if isinstance(out, (tuple, list)) and len(out) in (2, 3):
        return ReadingMaps(*out)
    raise HapjaxError(f"a reading returns (omega, U) or (omega, U, S), got {type(out).__name__}")


# ============================================================================ the built-ins

def prior(x: ReadingInputs, params) -> ReadingMaps:
    """SPEC variant `prior`, the literal reading: an unvisited voxel keeps the uniform prior
    (Ω = 0.5, U = 1)."""
    return ReadingMaps(x.omega, x.U)


def nearest(x: ReadingInputs, params) -> ReadingMaps:
    """SPEC variant `nearest` (the default): Ω of an unvisited voxel is the Ω of its nearest
    visited voxel (earliest on ties); U stays its own (1 while unvisited)."""
    return ReadingMaps(x.omega[x.nearest], x.U)


def nearest_face(x: ReadingInputs, params) -> ReadingMaps:
    """SPEC variant `nearest-face`: Ω as `nearest`; an unvisited voxel with a visited voxel at
    distance exactly 1 takes the U of its nearest visited voxel (earliest on ties); other
    unvisited voxels keep U = 1."""
    U = jnp.where(x.visited, x.U, jnp.where(x.d2_nearest == 1.0, x.U[x.nearest], 1.0))
    return ReadingMaps(x.omega[x.nearest], U)


def nearest_all(x: ReadingInputs, params) -> ReadingMaps:
    """`nearest-all`: Ω and U of every unvisited voxel are those of its nearest visited voxel
    (`nearest-face` without the distance limit: "regions already explored" as Voronoi cells)."""
    return ReadingMaps(x.omega[x.nearest], x.U[x.nearest])


def decayed_post(x: ReadingInputs, sigma):
    """p = w·p_n + (1 − w)/N, p_n the posterior of the nearest visited voxel, w = exp(−d²/(2σ²))
    (d = 0, w = 1 and p = its own posterior at a visited voxel): probabilities, (N, V) — material
    first (`post_nearest`), so that `entropy_u` and `omega_of` run along the voxels
    (docs/performance.md)."""
    return decay_mix(x.post_nearest, x.d2_nearest, sigma)


def entropy_u(pT):
    """U = H(p)/log N of probabilities pT (N, V), material first; 0·log 0 = 0
    (eq:uncertainty_level_cell_v). The sum over materials is N adds of (V,) rows, which XLA:CPU
    vectorises along V (a reduction over the minor axis of 10 fused the logs into scalar code).

    The most likely material k's term is −p_k·log1p(−r), r = Σ_{i≠k} p_i, not −p_k·log p_k: a
    near-certain posterior has p_k within an ulp of 1 in float32, so log p_k would be 0 or −6e-8,
    while the entropy is ≈ r, which the other terms keep to full relative precision (SPEC
    "Numerics"; P(U|O) = B(4, 1) reads 3·log U there).
    """
    N = pT.shape[0]
    best = pT[0]
    for k in range(1, N):
        best = jnp.maximum(best, pT[k])
    h = jnp.zeros(pT.shape[1:], pT.dtype)
    r = jnp.zeros(pT.shape[1:], pT.dtype)
    taken = jnp.zeros(pT.shape[1:], bool)
    for k in range(N):
        q = pT[k]
        top = (q == best) & ~taken            # the first most likely material
        taken = taken | top
        rest = jnp.where(q > 0.0, q * jnp.log(jnp.where(q > 0.0, q, 1.0)), 0.0)
        h = h - jnp.where(top, 0.0, rest)
        r = r + jnp.where(top, 0.0, q)
    h = h - best * jnp.log1p(-jnp.minimum(r, 1.0))
    return h / math.log(N)


def omega_of(pT, a, b):
    """Ω of probabilities pT (N, V), on `target.omega`'s grid (eq:omegaDetermination)."""
    pa, pb = jnp.take(pT, a, axis=0), jnp.take(pT, b, axis=0)
    return jnp.round(((1.0 - (pb - pa)) * 0.5) * tar.OMEGA_GRID) / tar.OMEGA_GRID


def nearest_decay(x: ReadingInputs, params) -> ReadingMaps:
    """SPEC variant `nearest-decay` (σ = params.u_sigma): Ω as `nearest`; U of every voxel is
    H(p)/log N of p = w·p_n + (1 − w)/N (`decayed_post`)."""
    return ReadingMaps(x.omega[x.nearest], entropy_u(decayed_post(x, params.u_sigma)))


def decay_omega(x: ReadingInputs, params) -> ReadingMaps:
    """`decay-omega` (σ = params.u_sigma): Ω and U both from p = w·p_n + (1 − w)/N, so an
    unvisited voxel's Ω fades from its nearest visited voxel's toward 0.5 with distance."""
    p = decayed_post(x, params.u_sigma)
    omega = jnp.where(x.visited, x.omega, omega_of(p, x.task[0], x.task[1]))
    return ReadingMaps(omega, jnp.where(x.visited, x.U, entropy_u(p)))


# ============================================================================ cells

class CellInputs(NamedTuple):
    """A batch of n voxels, each seen through its nearest visited voxel (its *owner*): the owner's
    posterior as probabilities `post` (N, n), material first, and its own Ω and U (n,); the
    voxel's squared distance to it `d2` (n,) float32 (0: the voxel is its own owner, visited)."""

    post: jax.Array
    omega: jax.Array
    U: jax.Array
    d2: jax.Array


class Cell(NamedTuple):
    """A reading written cell-wise: Ω and U of a voxel as functions of its owner and its squared
    distance d² to it alone (`CellInputs`), so the window kernel can update the touched voxel's
    Voronoi cell, evaluate U where it scores, and bound the rest of the grid.

    `omega(c, params, task)` and `U(c, params)` give (n,); `omega` None means the owner's own Ω
    over the whole cell. `window`: the window kernel runs the reading by default (else the
    generic kernel does, where the window's proof fails too often to pay: docs/performance.md). Both must be monotone in d² from their value at the owner's d² toward
    their value at d² = ∞ (each voxel of a tile at distance ≥ d₀ then lies between the values
    at d₀ and at ∞: the kernel's tile bounds, `engine.kernels.cells`). The tests hold each
    built-in cell to its reading, voxel for voxel, and the window kernel to the generic
    kernel's trials.

    `u_reach` (an int, or None): a promise that `U` is the owner's U at d² ≤ u_reach and 1
    beyond (`nearest-face`: 1), with `omega` None. A touch then changes U only within that
    reach of the touched voxel, and the window kernel keeps log P(U|O) as a map, updated there,
    as it does for `nearest` (whose reach is 0), instead of evaluating U where it scores.

    `u_far(params)` (or None): a promise that `U` at d² ≥ u_far(params) is its value at d² = ∞,
    bit for bit, and that this value is the same whatever the owner. The window kernel then also
    keeps log P(U|O) as a map: a touch rewrites its own cell from the cell's values at the grid's
    squared distances below that, and leaves the voxels beyond alone (`engine.kernels.umap`).
    Under `decay-omega` the promise covers Ω too: at d² ≥ u_far it is 0.5, whatever the owner.

    `u_owner`: a promise that `U` is the owner's U at every d² (`nearest-all`), with `omega`
    None; log P(U|O) is then a map that a touch sets over its whole cell, as the fill.

    `proof`: False where the window's proof fails at most touches (the score is nearly flat away
    from ô but for log P(I|O)). The window kernel then skips the windows and takes the argmax
    over the whole grid at every touch, from maps of log P(U|O) and log P(S|O,T) that each touch
    updates where it changed them (`engine.kernels.smap`); the cell must keep log P(U|O) as a
    map (`u_reach`, `u_far` or `u_owner`).
    """

    U: Callable
    omega: Callable | None = None
    window: bool = True
    u_reach: int | None = None
    u_far: Callable | None = None
    u_owner: bool = False
    proof: bool = True


def decay_mix(post, d2, sigma, N: int | None = None):
    """p = w·p_n + (1 − w)/N, w = exp(−d²/(2σ²)), of probabilities post (N, n) (`decayed_post`);
    `N` the number of materials when post holds only some of their rows."""
    N = post.shape[0] if N is None else N
    w = jnp.exp(-d2 / (2.0 * sigma * sigma))
    return w[None, :] * post + ((1.0 - w) / N)[None, :]


def _face_u(c: CellInputs, params):
    return jnp.where(c.d2 <= 1.0, c.U, 1.0)


def _all_u(c: CellInputs, params):
    return c.U


def _decay_u(c: CellInputs, params):
    return entropy_u(decay_mix(c.post, c.d2, params.u_sigma))


def _decay_far(params):
    """d² beyond which p = w·p_n + (1 − w)/N is 1/N in float32, every material: there
    w < e⁻²⁸ ≈ 6.9e-13 (d² ≥ 56σ², with margin for the rounding of d²/2σ²) is below 2⁻⁴⁰, under
    half an ulp of 1 (so 1 − w rounds to 1) and of 1/N for N < 2¹⁵ (so w·p_n vanishes beside it)."""
    return 56.0 * params.u_sigma * params.u_sigma


def _decay_omega_u(c: CellInputs, params):
    return jnp.where(c.d2 == 0.0, c.U, entropy_u(decay_mix(c.post, c.d2, params.u_sigma)))


def _decay_omega_omega(c: CellInputs, params, task):
    rows = jnp.stack([jnp.take(c.post, task[0], axis=0), jnp.take(c.post, task[1], axis=0)])
    return jnp.where(c.d2 == 0.0, c.omega, omega_of(decay_mix(rows, c.d2, params.u_sigma, c.post.shape[0]), 0, 1))


#: The built-in readings written cell-wise (`Cell`). `nearest` is the window kernel's own case (U
#: changes at the touched voxel only), `prior` its other one. Under `nearest-all` and
#: `decay-omega` the score is flat away from ô but for log P(I|O), and a tile's separate maxima
#: of U and S overstate its best voxel by 1–2.4 nats: the proof fails at 88 % and 94 % of their
#: touches on Scenario II, so the window kernel searches their whole grid (`proof` False;
#: docs/performance.md).
CELLS = {
    "nearest-face": Cell(U=_face_u, u_reach=1),
    "nearest-all": Cell(U=_all_u, u_owner=True, proof=False),
    "nearest-decay": Cell(U=_decay_u, u_far=_decay_far),
    "decay-omega": Cell(U=_decay_omega_u, omega=_decay_omega_omega, u_far=_decay_far, proof=False),
}


def cell_of(name: str) -> Cell | None:
    """The cell-wise form of reading `name` (`CELLS`), or None (the generic kernel runs it)."""
    return CELLS.get(name)


BUILTIN = {
    "prior": prior,
    "nearest": nearest,
    "nearest-face": nearest_face,
    "nearest-decay": nearest_decay,
    "nearest-all": nearest_all,
    "decay-omega": decay_omega,
}


# ============================================================================ the registry

def readings() -> tuple[str, ...]:
    """The names a reading may be given by: built-ins first, then the registered ones."""
    return READINGS.names()


def get_reading(name: str) -> Callable:
    """The function of a registered reading (built-in, `register_reading`, or a loaded file)."""
    return READINGS.get(name)


def register_reading(name: str, fn: Callable) -> str:
    """Add reading `fn` under `name` after checking it (`check_reading`) on a small example grid.

    Raises:
      HapjaxError: a taken name, a bad signature, wrong output shapes or non-finite values.
    """
    return READINGS.register(name, fn)


def resolve_reading(name: str) -> str:
    """Check a reading's name, loading `FILE.py:NAME` once (registered under that string).

    Returns the name to put in `ExploreConfig.reading`.
    """
    return READINGS.resolve(name)


def check_reading(fn, name: str, shape=(6, 5, 1), n_materials: int = 10) -> None:
    """Check a reading's signature, output shapes and values on a small example trial.

    The example: a grid of `shape`, three voxels visited with random posteriors. The reading
    must take (inputs, params), return Ω and U (and optionally S) of shape (V,), finite.
    """
    if not callable(fn):
        raise HapjaxError(f"reading {name!r} is not a function")
    try:
        sig = inspect.signature(fn)
        sig.bind(None, None)
    except (TypeError, ValueError):
        raise HapjaxError(f"reading {name!r} must take two arguments (inputs, params)") from None
    x = example_inputs(shape, n_materials)
    V = int(np.prod(shape))
    params = ExploreParams().as_arrays()
    try:
        out = jax.eval_shape(lambda x: tuple(a for a in as_maps(fn(x, params)) if a is not None), x)
    except HapjaxError as e:
        raise HapjaxError(f"reading {name!r}: {e}") from None
    except Exception as e:  # tracing the user's function
        raise HapjaxError(f"reading {name!r} fails on an example trial ({type(e).__name__}: {e})") from None
    for label, a in zip(("omega", "U", "S"), out):
        if a.shape != (V,) or not jnp.issubdtype(a.dtype, jnp.floating):
            raise HapjaxError(f"reading {name!r}: {label} has shape {a.shape} and dtype {a.dtype}, "
                              f"expected ({V},) floats for a grid of {V} voxels")
    vals = jax.jit(lambda x: tuple(a for a in as_maps(fn(x, params)) if a is not None))(x)
    for label, a in zip(("omega", "U", "S"), vals):
        if not bool(jnp.all(jnp.isfinite(a))):
            raise HapjaxError(f"reading {name!r}: {label} is not finite (NaN or inf) on an example trial")


@functools.lru_cache(maxsize=None)
def inputs_read(name: str) -> frozenset[str]:
    """The fields of `ReadingInputs` that reading `name` reads: those its jaxpr on an example
    trial consumes. The kernels keep the costly ones (`knearest`, …) only for such readings."""
    fn = get_reading(name)
    x = example_inputs()
    names = [f.name for f in dataclasses.fields(ReadingInputs) if not f.metadata.get("static")]
    params = ExploreParams().as_arrays()

    def run(*vals):
        xi = ReadingInputs(**dict(zip(names, vals)), shape=x.shape)
        return tuple(a for a in as_maps(fn(xi, params)) if a is not None)

    jaxpr = jax.make_jaxpr(run)(*(getattr(x, k) for k in names)).jaxpr
    used = {id(v) for e in jaxpr.eqns for v in e.invars} | {id(v) for v in jaxpr.outvars}
    return frozenset(k for k, v in zip(names, jaxpr.invars) if id(v) in used)


def kept_nearest(name: str) -> int:
    """How many nearest visited voxels the kernels keep for reading `name`: K_NEAREST when it
    reads `knearest` or `d2_knearest` (`inputs_read`), else 0."""
    return K_NEAREST if inputs_read(name) & {"knearest", "d2_knearest"} else 0


def example_inputs(shape=(6, 5, 1), n_materials: int = 10, seed: int = 0, n_visits: int = 3) -> ReadingInputs:
    """A small, concrete `ReadingInputs`: `n_visits` visited voxels with random posteriors."""
    rng = np.random.default_rng(seed)
    V = int(np.prod(shape))
    coords = np.stack(np.unravel_index(np.arange(V), shape), -1).astype(np.int32)
    visits = rng.choice(V, size=min(n_visits, V), replace=False)
    log_post = np.full((V, n_materials), -math.log(n_materials), np.float32)
    raw = rng.normal(size=(len(visits), n_materials)) * 3
    log_post[visits] = raw - np.log(np.exp(raw).sum(-1, keepdims=True))
    lp = jnp.asarray(log_post)
    visited = np.zeros(V, bool)
    visited[visits] = True
    first = np.full(V, BIG, np.int32)
    first[visits] = np.arange(len(visits))
    d2 = np.sum((coords[:, None] - coords[visits][None]) ** 2, -1)     # visits in visit order
    near = visits[np.argmin(d2, axis=1)]
    order = np.argsort(d2, axis=1, kind="stable")[:, :K_NEAREST]        # ties: earlier visit first
    kn = np.full((V, K_NEAREST), -1, np.int32)
    kd = np.full((V, K_NEAREST), np.inf, np.float32)
    kn[:, :order.shape[1]] = visits[order]
    kd[:, :order.shape[1]] = np.take_along_axis(d2, order, 1)
    path = np.full(max(8, len(visits)), -1, np.int32)
    path[:len(visits)] = visits
    task = jnp.asarray([min(7, n_materials - 2), min(9, n_materials - 1)], jnp.int32)
    return ReadingInputs(
        log_post=lp, omega=jnp.where(jnp.asarray(visited), tar.omega(lp, task[0], task[1]), 0.5),
        U=jnp.where(jnp.asarray(visited), tar.uncertainty(lp), 1.0), visited=jnp.asarray(visited),
        first_visit=jnp.asarray(first), nearest=jnp.asarray(near, jnp.int32),
        d2_nearest=jnp.asarray(d2.min(1), jnp.float32), log_post_nearest=lp[near],
        post_nearest=jnp.exp(lp[near]).T, knearest=jnp.asarray(kn.T), d2_knearest=jnp.asarray(kd.T),
        path=jnp.asarray(path),
        n_visited=jnp.int32(len(visits)), last=jnp.int32(visits[-1]), coords=jnp.asarray(coords),
        task=task, shape=tuple(shape))


#: The readings by name (`hapjax.model.registry.Registry`): the built-ins, then the user's.
READINGS = Registry("reading", BUILTIN, check_reading)
