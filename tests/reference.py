"""An independent plain NumPy/SciPy reading of SPEC (π_tar, exploration trial, benchmark, Γ).

Written for the tests, from SPEC.md and the paper, not from hapjax's code: nothing here imports
hapjax (the tests pass hapjax objects in as plain arrays). Everything is float64.

Conventions: maps are (X, Y, Z) arrays or their C-order flattening (flat index
(x·Y + y)·Z + z); material indices are 0-based (M8 silicone → 7, M10 wood → 9).
"""

from __future__ import annotations

import functools
import math

import numpy as np
from scipy import ndimage, optimize, special, stats

#: every map is clipped to [EPS, 1 − EPS] before its Beta log-density (SPEC, π_tar "Target")
EPS = 1e-6

#: the paper's π_tar parameters and stop rule (SPEC); tests pass hapjax's ExploreParams or a dict
DEFAULTS = dict(noise=0.0, alpha=1.01, beta=9.0, beta_I_a=1.0, beta_I_b=2.5, beta_U_a=4.0,
                beta_U_b=1.0, beta_S_a=3.0, beta_S_b=1.0, stop_coverage=0.95, max_touches=100,
                u_sigma=1.25)


def param(params, name):
    """One parameter as a Python number, from a mapping, an object with attributes, or the default."""
    if params is None:
        v = DEFAULTS[name]
    elif isinstance(params, dict):
        v = params.get(name, DEFAULTS[name])
    else:
        v = getattr(params, name, DEFAULTS[name])
    return float(np.asarray(v))


# ---------------------------------------------------------------- π_tar, one equation each
def d_max(shape) -> float:
    """Largest distance between voxel centres of a grid of `shape`: the two far corners."""
    corner = np.array(shape, np.float64) - 1.0
    return float(np.linalg.norm(corner))


@functools.lru_cache(maxsize=64)
def theta(alpha: float, beta: float) -> float:
    """Θ = 1 / max_{d∈[0,1]} d^(α−1)(1−d)^(β−1), the maximum found numerically (no closed form used)."""

    def f(d):
        d = np.asarray(d, np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.power(d, alpha - 1.0) * np.power(1.0 - d, beta - 1.0)

    grid = np.linspace(0.0, 1.0, 200001)
    fg = f(grid)
    i = int(np.nanargmax(fg))
    best = float(fg[i])
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    if hi > lo:
        r = optimize.minimize_scalar(lambda d: -f(d), bounds=(lo, hi), method="bounded",
                                     options=dict(xatol=1e-15, maxiter=500))
        best = max(best, float(-r.fun))
    return 1.0 / best


def inhibition(d, alpha: float = 1.01, beta: float = 9.0):
    """I(d) = 1 − Θ d^(α−1)(1−d)^(β−1), exponent read as β−1 (SPEC)."""
    d = np.asarray(d, np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.power(d, alpha - 1.0) * np.power(1.0 - d, beta - 1.0)
    return 1.0 - theta(float(alpha), float(beta)) * f


def uncertainty(p):
    """U = H(M) / log N of probabilities p (..., N)."""
    p = np.asarray(p, np.float64)
    return stats.entropy(p, axis=-1) / math.log(p.shape[-1])


def omega(p, a: int, b: int):
    """Ω = (1 − (P(M=b) − P(M=a))) / 2 of probabilities p (..., N)."""
    p = np.asarray(p, np.float64)
    return (1.0 - (p[..., b] - p[..., a])) / 2.0


def saliency(omega_map):
    """S = max_i |sobel_i(Ω)| / 16, scipy.ndimage.sobel with edge-replicate ('nearest') padding."""
    om = np.asarray(omega_map, np.float64)
    s = [np.abs(ndimage.sobel(om, axis=i, mode="nearest")) for i in range(om.ndim)]
    return np.max(s, axis=0) / 16.0


def log_beta(x, a: float, b: float):
    """log Beta(a, b) density of x clipped to [EPS, 1 − EPS]."""
    x = np.clip(np.asarray(x, np.float64), EPS, 1.0 - EPS)
    return stats.beta.logpdf(x, a, b)


def score(I, U, S, params=None):
    """log P(I|O) + log P(U|O) + log P(S|O,T) (P(t) constant, dropped)."""
    return (log_beta(I, param(params, "beta_I_a"), param(params, "beta_I_b"))
            + log_beta(U, param(params, "beta_U_a"), param(params, "beta_U_b"))
            + log_beta(S, param(params, "beta_S_a"), param(params, "beta_S_b")))


def argmax_first(x) -> int:
    """Flat C-order index of the maximum, ties to the lowest index."""
    flat = np.asarray(x).reshape(-1)
    return int(np.flatnonzero(flat == flat.max())[0])


def posterior(loglik):
    """Normalised probabilities from accumulated log-likelihoods (..., N), uniform prior."""
    ll = np.asarray(loglik, np.float64)
    return np.exp(ll - _logsumexp(ll))


def _logsumexp(ll):
    m = np.max(ll, axis=-1, keepdims=True)
    return m + np.log(np.sum(np.exp(ll - m), axis=-1, keepdims=True))


def coords(shape):
    """(V, 3) integer coordinates of every voxel in flat C order."""
    return np.stack(np.unravel_index(np.arange(int(np.prod(shape))), shape), axis=-1).astype(np.int64)


def k_nearest(shape, visits, K):
    """(V, K) indices into `visits` (in visit order) of every voxel's K nearest, nearest first and
    the earliest visited first among equidistant, and (V, K) their squared distances; fewer
    columns while fewer than K are visited."""
    xyz = coords(shape)
    d2 = np.sum((xyz[:, None, :] - xyz[None, np.asarray(visits, int), :]) ** 2, axis=-1)  # exact integers
    order = np.lexsort((np.broadcast_to(np.arange(d2.shape[1]), d2.shape), d2), axis=1)[:, :K]
    return order, np.take_along_axis(d2, order, 1)


def filled_maps(p, visit_order, shape, task, fill, params=None):
    """U and Ω as π_tar reads them, flat (V,), under reading `fill`.

    Args:
      p: (V, N) posteriors (rows of unvisited voxels are ignored).
      visit_order: (V,) first-visit touch of every voxel, −1 if unvisited.
      fill: the reading (SPEC "Unvisited voxels"):
        'prior' — Ω = 0.5, U = 1 unvisited;
        'nearest' — Ω of the nearest visited voxel (Euclidean, earliest visited among
          equidistant); U = 1 unvisited;
        'nearest-face' — Ω as nearest; an unvisited voxel with a visited voxel at distance
          exactly 1 takes the U of its nearest visited voxel; other unvisited voxels U = 1;
        'nearest-all' — Ω and U of the nearest visited voxel;
        'nearest-decay' — Ω as nearest; U = H(q)/log N, q = w·p_n + (1 − w)/N,
          w = exp(−d²/(2σ²)) (σ = params' u_sigma), p_n the nearest visited voxel's posterior;
        'decay-omega' — Ω and U both of q (visited voxels: their own);
        'knn3' — Ω of an unvisited voxel the mean Ω of its 3 nearest visited voxels (earliest
          visited first on ties; all while fewer than 3); U = 1 unvisited.
    """
    a, b = int(task[0]), int(task[1])
    visited = visit_order >= 0
    U_own = np.where(visited, uncertainty(p), 1.0)
    Om_own = np.where(visited, omega(p, a, b), 0.5)
    if fill == "prior":
        return U_own, Om_own
    xyz = coords(shape)
    vis = np.flatnonzero(visited)
    vis = vis[np.argsort(visit_order[vis], kind="stable")]          # in visit order
    d2 = np.sum((xyz[:, None, :] - xyz[None, vis, :]) ** 2, axis=-1)  # exact integers
    src = vis[np.argmin(d2, axis=1)]       # argmin: first (earliest visited) among equidistant
    dmin = d2.min(axis=1)
    if fill == "nearest":
        return U_own, Om_own[src]
    if fill == "nearest-face":
        return np.where(visited, U_own, np.where(dmin == 1, U_own[src], 1.0)), Om_own[src]
    if fill == "nearest-all":
        return U_own[src], Om_own[src]
    if fill in ("nearest-decay", "decay-omega"):
        N = p.shape[-1]
        w = np.exp(-dmin / (2.0 * param(params, "u_sigma") ** 2))
        q = w[:, None] * p[src] + (1.0 - w)[:, None] / N
        if fill == "nearest-decay":
            return uncertainty(q), Om_own[src]
        return np.where(visited, U_own, uncertainty(q)), np.where(visited, Om_own, omega(q, a, b))
    if fill == "knn3":
        order = k_nearest(shape, vis, 3)[0]
        return U_own, np.where(visited, Om_own, Om_own[vis[order]].mean(axis=1))
    raise ValueError(fill)


def maps(loglik, visit_order, last, shape, task, params=None, fill="nearest"):
    """Every π_tar map after a history: dict of flat (V,) I, U, Omega, S, score.

    Args:
      loglik: (V, N) accumulated log-likelihoods; visit_order: (V,) first-visit touch or −1;
      last: flat index of ô, the voxel touched last.
    """
    p = posterior(loglik)
    U, Om = filled_maps(p, visit_order, shape, task, fill, params)
    S = saliency(Om.reshape(shape)).reshape(-1)
    xyz = coords(shape)
    d = np.linalg.norm(xyz - xyz[last], axis=-1) / d_max(shape)
    I = inhibition(d, param(params, "alpha"), param(params, "beta"))
    return dict(I=I, U=U, Omega=Om, S=S, score=score(I, U, S, params))


# ---------------------------------------------------------------- benchmark, Γ, stop rule
def benchmark(materials, a: int, b: int):
    """B: voxels of material a or b with a face neighbour of the other one, (X, Y, Z) bool."""
    m = np.asarray(materials)
    X, Y, Z = m.shape
    out = np.zeros(m.shape, bool)
    for x in range(X):
        for y in range(Y):
            for z in range(Z):
                if m[x, y, z] not in (a, b):
                    continue
                other = b if m[x, y, z] == a else a
                for dx, dy, dz in ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)):
                    u, w, t = x + dx, y + dy, z + dz
                    if 0 <= u < X and 0 <= w < Y and 0 <= t < Z and m[u, w, t] == other:
                        out[x, y, z] = True
                        break
    return out


def dist_to_benchmark(bench):
    """min_{b∈B} ‖v − b‖ for every voxel, by brute force: (X, Y, Z) float64."""
    shape = bench.shape
    xyz = coords(shape).astype(np.float64)
    bx = xyz[np.asarray(bench).reshape(-1)]
    d = np.sqrt(np.min(np.sum((xyz[:, None, :] - bx[None, :, :]) ** 2, axis=-1), axis=1))
    return d.reshape(shape)


def gamma(path, bench):
    """Γ = Σ_i min_{b∈B} ‖v_i − b‖ of a path (l, 3) of voxel coordinates; returns (Γ, Γ/l)."""
    path = np.asarray(path, np.int64).reshape(-1, 3)
    dist = dist_to_benchmark(bench)
    g = float(np.sum(dist[path[:, 0], path[:, 1], path[:, 2]]))
    return g, g / max(len(path), 1)


def coverage(path, bench):
    """Fraction of benchmark voxels within Chebyshev distance 1 of a voxel of the path (l, 3)."""
    bench = np.asarray(bench, bool)
    bx = np.argwhere(bench)
    path = np.asarray(path, np.int64).reshape(-1, 3)
    if len(path) == 0:
        return 0.0
    cheb = np.max(np.abs(bx[:, None, :] - path[None, :, :]), axis=-1)   # (|B|, l)
    return float(np.mean(np.min(cheb, axis=1) <= 1))


def stops_after(path, bench, stop_coverage: float = 0.95, max_touches: int = 100) -> int:
    """l: the touch count after which the stop rule ends a trial that follows `path` (≥ l touches)."""
    path = np.asarray(path, np.int64).reshape(-1, 3)
    for j in range(1, len(path) + 1):
        if coverage(path[:j], bench) >= stop_coverage or j >= max_touches:
            return j
    return len(path)


# ---------------------------------------------------------------- the trial loop
def log_likelihood(table_arrays, e: float, c: float):
    """log N(e; μ_E, σ_E) + log N(c; μ_C, σ_C) for every material, (N,)."""
    t = {k: np.asarray(table_arrays[k], np.float64) for k in ("mu_E", "sigma_E", "mu_C", "sigma_C")}
    return stats.norm.logpdf(e, t["mu_E"], t["sigma_E"]) + stats.norm.logpdf(c, t["mu_C"], t["sigma_C"])


def numpy_trial(table_arrays, materials, start, task, params=None, fill="nearest", rng_samples=None,
                follow=None, tie_tol=1e-4):
    """Replay (or run) one exploration trial with the plain reference, ties to the lowest index.

    Args:
      table_arrays: mapping with (N,) arrays mu_E, sigma_E, mu_C, sigma_C.
      materials: (X, Y, Z) 0-based ground-truth material indices.
      start: (3,) start voxel; task: (a, b) 0-based task materials.
      params: mapping or object with the π_tar parameters and the stop rule (DEFAULTS if None).
      fill: 'nearest' or 'prior'.
      rng_samples: either a (T, 2) array of the sensed (e, c) of touch j = 0, 1, … (from a trace:
        the replay uses them in order, whatever voxel it touches), or a numpy Generator, which
        then draws e ~ N(μ_E(m), sqrt(σ_E² + (λμ_E)²)), c likewise, at the touched voxel's m.
      follow: optional (T, 3) path (e.g. the trace's) used only to resolve ties: where its next
        voxel scores within `tie_tol` of the reference maximum, the replay takes it instead of
        the lowest-index maximum. float32 rounding breaks mathematically exact ties (mirror-
        symmetric voxels) one way or the other; this lets a float64 replay follow such a trace.

    Returns:
      dict: path (l, 3), l, gamma, gamma_per_l, covered, samples (l, 2), `exhausted` (the given
      samples ran out before the stop rule ended the trial), `tie_follows` (touches where
      `follow` was taken over a different lowest-index maximum) and `max_gap` (largest score gap
      max − score of a voxel taken from `follow`).
    """
    materials = np.asarray(materials)
    shape = materials.shape
    V = materials.size
    a, b = int(task[0]), int(task[1])
    t = {k: np.asarray(table_arrays[k], np.float64) for k in ("mu_E", "sigma_E", "mu_C", "sigma_C")}
    N = len(t["mu_E"])
    lam = param(params, "noise")
    stop_cov = param(params, "stop_coverage")
    max_t = int(param(params, "max_touches"))
    bench = benchmark(materials, a, b)
    given = None if isinstance(rng_samples, np.random.Generator) else np.asarray(rng_samples, np.float64)
    rng = rng_samples if given is None else None

    loglik = np.zeros((V, N))
    visit_order = np.full(V, -1, np.int64)
    v = int(np.ravel_multi_index(tuple(int(s) for s in start), shape))
    path, samples = [], []
    exhausted = False
    tie_follows, max_gap = 0, 0.0
    follow = None if follow is None else np.asarray(follow, np.int64).reshape(-1, 3)
    for j in range(max_t):
        m = materials.reshape(-1)[v]
        if given is not None:
            if j >= len(given):
                exhausted = True
                break
            e, c = given[j]
        else:
            sE = math.hypot(t["sigma_E"][m], lam * t["mu_E"][m])
            sC = math.hypot(t["sigma_C"][m], lam * t["mu_C"][m])
            e, c = t["mu_E"][m] + sE * rng.standard_normal(), t["mu_C"][m] + sC * rng.standard_normal()
        loglik[v] += log_likelihood(t, e, c)
        if visit_order[v] < 0:
            visit_order[v] = j
        path.append(np.unravel_index(v, shape))
        samples.append((e, c))
        if coverage(np.array(path), bench) >= stop_cov:
            break
        sc = maps(loglik, visit_order, v, shape, (a, b), params, fill)["score"]
        v = argmax_first(sc)
        if follow is not None and j + 1 < len(follow):
            w = int(np.ravel_multi_index(tuple(follow[j + 1]), shape))
            gap = float(sc[v] - sc[w])
            if w != v and gap <= tie_tol:
                v, tie_follows, max_gap = w, tie_follows + 1, max(max_gap, gap)
    path = np.array(path, np.int64).reshape(-1, 3)
    g, gl = gamma(path, bench)
    return dict(path=path, l=len(path), gamma=g, gamma_per_l=gl,
                covered=coverage(path, bench) >= stop_cov, samples=np.array(samples).reshape(-1, 2),
                exhausted=exhausted, tie_follows=tie_follows, max_gap=max_gap)


def replay_gaps(table_arrays, materials, task, path, samples, params=None, fill="nearest", omega_grid=False):
    """Score each touch of a recorded trial against the float64 argmax: the same maps as `maps`
    (readings 'nearest' and 'prior'), kept incrementally and with the Beta and normal densities
    written out (SciPy's per-call overhead dominated), so that a 100-touch trial replays in a
    fraction of a second.

    Args:
      path: (l, 3) the voxels touched, in order; samples: (l, 2) the (e, c) sensed at each.
      omega_grid: Ω rounded to hapjax's grid of 2^-20 (`target.omega`, SPEC "Numerics"), in
        float64: S is then the engine's S wherever float32 and float64 round Ω to the same point.

    Returns:
      (gaps, best, s_pair): for touch j = 1 … l − 1, gaps[j − 1] = max_v score(v) − score(v_j),
      with the maps after touches 0 … j − 1 (≥ 0; 0 where v_j is a maximum), best[j − 1] the
      flat index of the lowest-index maximum, and s_pair[j − 1] the saliency S of v_j and of that
      maximum.
    """
    materials = np.asarray(materials)
    shape = materials.shape
    V = materials.size
    a, b = int(task[0]), int(task[1])
    t = {k: np.asarray(table_arrays[k], np.float64) for k in ("mu_E", "sigma_E", "mu_C", "sigma_C")}
    N = len(t["mu_E"])
    xyz = coords(shape)
    flat = [int(np.ravel_multi_index(tuple(int(q) for q in p), shape)) for p in np.asarray(path)]

    def log_density(x, a_, b_):        # `log_beta` without SciPy's overhead
        x = np.clip(x, EPS, 1.0 - EPS)
        return (a_ - 1.0) * np.log(x) + (b_ - 1.0) * np.log1p(-x) - special.betaln(a_, b_)

    # log P(I|O) as a function of the squared distance (exact integers)
    D2 = int(np.sum((np.array(shape) - 1) ** 2))
    I_of_d2 = inhibition(np.sqrt(np.arange(D2 + 1, dtype=np.float64)) / d_max(shape),
                         param(params, "alpha"), param(params, "beta"))
    LI_of_d2 = log_density(I_of_d2, param(params, "beta_I_a"), param(params, "beta_I_b"))
    aU, bU = param(params, "beta_U_a"), param(params, "beta_U_b")
    aS, bS = param(params, "beta_S_a"), param(params, "beta_S_b")
    loglik = np.zeros((V, N))
    LU = np.full(V, float(log_density(1.0, aU, bU)))
    Om = np.full(V, 0.5)
    owner = np.full(V, -1, np.int64)
    mind = np.full(V, np.iinfo(np.int64).max)
    gaps, best, s_pair = [], [], []
    for j, v in enumerate(flat):
        if j >= 1:
            d2 = np.sum((xyz - xyz[flat[j - 1]]) ** 2, axis=-1)
            S = saliency((Om[owner] if fill == "nearest" else Om).reshape(shape)).reshape(-1)
            sc = LI_of_d2[d2] + LU + log_density(S, aS, bS)
            gaps.append(float(sc.max() - sc[v]))
            best.append(argmax_first(sc))
            s_pair.append((S[v], S[best[-1]]))
        e, c = samples[j]
        loglik[v] += (-0.5 * ((e - t["mu_E"]) / t["sigma_E"]) ** 2 - np.log(t["sigma_E"])
                      - 0.5 * ((c - t["mu_C"]) / t["sigma_C"]) ** 2 - np.log(t["sigma_C"]))
        p = np.exp(loglik[v] - loglik[v].max())
        p /= p.sum()
        q = p[p > 0]
        LU[v] = log_density(-np.sum(q * np.log(q)) / math.log(N), aU, bU)
        Om[v] = (1.0 - (p[b] - p[a])) / 2.0
        if omega_grid:
            Om[v] = np.round(Om[v] * 2.0**20) / 2.0**20
        d2v = np.sum((xyz - xyz[v]) ** 2, axis=-1)
        closer = d2v < mind                  # strict: equidistant keeps the earlier visit
        owner, mind = np.where(closer, v, owner), np.where(closer, d2v, mind)
    return np.array(gaps), np.array(best, np.int64), np.array(s_pair).reshape(-1, 2)
