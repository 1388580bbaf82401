"""The window kernel's static layout: the window levels around ô (one flat block per trial), the
tiles of the grid, the padding of log P(U|O), the table of squared distances and the refine slots
(`window_layout`). Everything here is decided at trace time from the grid, the configuration and
the batch size; the kernel itself is `hapjax.engine.kernels.window`."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from hapjax.engine.kernels.bounds import _tile_shape, tile_axes, tile_boxes
from hapjax.engine.kernels.common import max_sq_distance
from hapjax.errors import HapjaxError
from hapjax.model.config import ExploreConfig
from hapjax.model.readings import cell_of

#: Half-widths (voxels) of the windows searched around ô, level by level; a trial whose window
#: is not proved to hold the argmax goes on to the next level, and after the last to the full grid.
WINDOW_RADII = (6, 14)
#: ... and under a reading with `Cell.u_far` (`nearest-decay`): its decay lowers log P(U|O)
#: near the path, where the best voxel lies, so a wider first window proves more touches
#: (docs/performance.md).
U_FAR_RADII = (8, 14)
#: Under a cell-wise reading with `Cell.u_far` (`nearest-decay`), a touch rewrites log P(U|O)
#: over its cell from a row of the cell's values at the grid's U_ROW smallest squared distances
#: (`umap`); a trial whose u_far lies beyond them has its cell evaluated voxel by voxel.
U_ROW = 128
#: ... and where some trial's u_far lies beyond those, a row of the grid's U_ROW_WIDE smallest
#: (every one on the paper's grid, 1054), so that few voxels are evaluated one by one.
U_ROW_WIDE = 2048
#: ... and where every trial's u_far is at most (U_WINDOW + 1)², only the window of this
#: half-width around the touched voxel is rewritten (σ ≤ 1.33 under `nearest-decay`).
U_WINDOW = 9
#: Batches of at most this many trials (per device) refine every trial at once at each wider
#: level (`window.refine`), without the K-at-a-time copy of that level's search: at such sizes
#: the copy saves little work and costs compile time (docs/performance.md).
SMALL_BATCH = 8


@dataclass(frozen=True)
class WindowLevel:
    """Static layout of the window of half-width r around ô, as one flat block per trial.

    The block is the window plus a one-voxel halo on each spatial axis (z dropped on a
    one-voxel-thick grid), flattened in C order so that every pass over it runs along one long
    minor axis. Entry k of its Sobel (`target.saliency_of_flat`) is at flat block position
    k + Σ strides; entries on the halo's columns are junk and get log P(I|O) = −∞.
    """

    rr: tuple             # half-width per axis, clipped to the grid
    d2_out: int | None    # smallest squared distance outside the window (None: covers the grid)
    Wb: tuple             # block shape (window + halo) over the spatial axes
    st: tuple             # its C-order strides
    n_out: int            # Sobel outputs of the flat block
    od2: np.ndarray       # (n_out,) squared offset from ô of each output (0 on junk)
    junk: jax.Array       # (n_out,) halo columns
    voff: jax.Array       # (n_out,) flat voxel offset from ô
    ext: tuple = ()       # padding of log P(U|O) beyond this block's halo, per axis
    lsz: tuple = ()       # the slice of padded log P(U|O) read for the block
    lo: int = 0           # where the block's outputs start in that slice


def _window_level(r, shape):
    """`WindowLevel` of half-width r (`ext`, `lsz`, `lo` are set by `window_layout`)."""
    X, Y, Z = shape
    two_d = Z == 1
    sd = 2 if two_d else 3
    rr = tuple(min(r, s - 1) for s in shape)
    outside = [(q + 1) ** 2 for q, s in zip(rr, shape) if q < s - 1]
    Wb = tuple(2 * q + 3 for q in rr[:sd])
    st = tuple(int(np.prod(Wb[i + 1:])) for i in range(sd))
    n_out = int(np.prod(Wb)) - 2 * sum(st)
    idx = np.stack(np.unravel_index(np.arange(n_out) + sum(st), Wb), -1)        # (n_out, sd)
    junk = np.any((idx[:, 1:] == 0) | (idx[:, 1:] == np.asarray(Wb[1:]) - 1), axis=-1)
    off = idx - 1 - np.asarray(rr[:sd])                                          # offset from ô
    if two_d:
        off = np.concatenate([off, np.zeros((n_out, 1), int)], -1)
    return WindowLevel(rr=rr, d2_out=min(outside) if outside else None, Wb=Wb, st=st, n_out=n_out,
                       od2=np.where(junk, 0, np.sum(off**2, -1)), junk=jnp.asarray(junk),
                       voff=jnp.asarray((off[:, 0] * Y + off[:, 1]) * Z + off[:, 2], jnp.int32))


@dataclass(frozen=True)
class WindowLayout:
    """Everything static about a batch: grid, reading, tiles, window levels, slots (`window_layout`)."""

    shape: tuple
    horizon: int
    nearest: bool         # Ω of an unvisited voxel is its nearest visited voxel's (every reading but `prior`)
    cell: object          # the reading's cell-wise form (`readings.Cell`) where U is evaluated where it
                          # scores; None for `nearest`, `prior` and where U is kept as a map
    config: ExploreConfig
    B: int                # trials in the batch
    two_d: bool           # one voxel thick: z dropped from windows and tiles
    tsh: tuple            # tile side per axis
    T: tuple              # tiles per axis
    Tq: tuple             # the tile grid over the axes with several tiles
    tiles: tuple          # (lo, hi) of each tile, (n_tiles, 3) int32
    halos: tuple          # (lo, hi) of each tile with its neighbour tiles
    levels: tuple         # WindowLevel, widening
    wide_enough: bool     # the last level covers the grid: no full-grid fallback
    pw: tuple             # padding of log P(U|O) per axis (the widest window's halo)
    Psh: tuple            # padded shape of log P(U|O)
    YZ: int               # the fill's and keys' row length: (X, Y·Z) per trial
    d2_vals: np.ndarray   # the squared distances that occur on the grid
    at_np: np.ndarray     # any d² -> index of the smallest tabled one ≥ it
    at: jax.Array         # the same, as one int32 array for the kernels
    slots: tuple          # slot count of each refine level
    u_reach: int = 0      # log P(U|O) is a map; a touch changes it at d² ≤ u_reach of the touched voxel (`Cell.u_reach`)
    u_cell: object = None  # log P(U|O) is a map; a touch rewrites its cell from this Cell's U (`umap`)
    omega_cell: object = None  # Ω varies over a cell by d², as this Cell's `omega` says (`decay-omega`)
    u_owner: bool = False  # log P(U|O) is a map; a touch sets its whole cell to its own (`Cell.u_owner`)
    full: bool = False    # no windows: the whole grid is searched at every touch (`Cell.proof`, `smap`)
    fill_rows: bool = False   # the fill as `target.pad_rows` lays it out (`nearest-all`: `smap.grid_ls`)

    @property
    def u_row(self):
        """The row's length under `u_cell`: the grid's U_ROW smallest squared distances."""
        return min(U_ROW, len(self.d2_vals))

    @property
    def u_row_wide(self):
        """The wide row's length (`U_ROW_WIDE`)."""
        return min(U_ROW_WIDE, len(self.d2_vals))

    @property
    def V(self):
        return int(np.prod(self.shape))


def default_radii(config: ExploreConfig) -> tuple:
    """The window half-widths of `config`'s reading: U_FAR_RADII under a `Cell.u_far`, else
    WINDOW_RADII."""
    cell = cell_of(config.reading)
    return U_FAR_RADII if cell is not None and cell.u_far is not None else WINDOW_RADII


def window_layout(shape, config: ExploreConfig, B: int, radii=None) -> WindowLayout:
    """The static layout of a batch of B trials on `shape` under `config` (`radii`: the windows'
    half-widths, default `default_radii(config)`)."""
    radii = default_radii(config) if radii is None else tuple(radii)
    X, Y, Z = shape
    two_d = Z == 1
    if list(radii) != sorted(radii):
        raise HapjaxError(f"window radii must increase, got {radii}")
    cell = cell_of(config.reading)
    full = cell is not None and not cell.proof
    levels = []
    for r in () if full else radii:
        levels.append(_window_level(r, shape))
        if levels[-1].d2_out is None:
            break                   # this window always covers the grid: no wider level
    wide_enough = full or levels[-1].d2_out is None
    # log P(U|O) is kept padded by the widest window's halo, −∞ outside the grid
    pw = (0, 0, 0) if full else tuple(0 if (two_d and i == 2) else q + 1 for i, q in enumerate(levels[-1].rr))
    Psh = tuple(s + 2 * w for s, w in zip(shape, pw))

    def block_geometry(L):
        ext = tuple(0 if (two_d and i == 2) else w - (q + 1) for i, (w, q) in enumerate(zip(pw, L.rr)))
        lsz = (L.Wb[0] - 2,) + L.Wb[1:] + ((1,) if two_d else ())
        return dataclasses.replace(L, ext=ext, lsz=lsz, lo=sum(L.st) - L.st[0])

    nearest = config.reading == "nearest" or cell is not None
    omega_cell = cell if cell is not None and cell.omega is not None else None
    u_reach, u_cell, u_owner = 0, None, False
    if cell is not None and cell.u_reach is not None and cell.omega is None:   # U as a map, like `nearest`'s
        u_reach, cell = int(cell.u_reach), None
    elif cell is not None and cell.u_far is not None:
        u_cell, cell = cell, None
    elif cell is not None and cell.u_owner and cell.omega is None:
        u_owner, cell = True, None
    if full and cell is not None:
        raise HapjaxError(f"reading {config.reading!r}: a cell without a proof must keep log P(U|O) as a map "
                          "(Cell.u_reach, u_far or u_owner)")
    # slots of the wider levels: fewer and fewer trials get that far (B/16 for `nearest`, where
    # 2 % of touches pass the first level; B/8 for `prior`, where a third do)
    n_more = len(levels) - 1 + (0 if wide_enough else 1)
    slots = tuple(B if B <= SMALL_BATCH else min(B, max(2, B // ((16 if nearest else 8) * 4**i)))
                  for i in range(n_more))
    # log P(I|O) is tabled at the squared distances that occur on the grid: `at[k]` is the index
    # of the smallest one ≥ k (k's own where k occurs; else the suffix max from there is the sup
    # over distances ≥ k)
    d2_vals = np.unique(np.add.outer(np.add.outer(np.arange(X) ** 2, np.arange(Y) ** 2), np.arange(Z) ** 2))
    at_np = np.searchsorted(d2_vals, np.arange(max_sq_distance(shape) + 1))
    tlo, thi, T = tile_boxes(shape)
    nlo, nhi, _ = tile_boxes(shape, halo=True)
    return WindowLayout(
        shape=tuple(shape), horizon=config.horizon, nearest=nearest, cell=cell, config=config, B=B, two_d=two_d,
        tsh=_tile_shape(shape), T=T, Tq=tile_axes(shape)[1], tiles=(tlo, thi), halos=(nlo, nhi),
        levels=tuple(block_geometry(L) for L in levels), wide_enough=wide_enough, pw=pw, Psh=Psh,
        YZ=Y * Z, d2_vals=d2_vals, at_np=at_np, at=jnp.asarray(at_np, jnp.int32), slots=slots,
        u_reach=u_reach, u_cell=u_cell, omega_cell=omega_cell, u_owner=u_owner, full=full,
        fill_rows=full and two_d and u_cell is None and omega_cell is None)


def interior(lay: WindowLayout, LUp):
    """The grid's voxels (X, Y, Z) of one trial's padded log P(U|O) (flat, `WindowLayout.Psh`)."""
    return jax.lax.slice(LUp.reshape(lay.Psh), lay.pw, tuple(w + q for w, q in zip(lay.pw, lay.shape)))


def sq_dists(lay: WindowLayout, xyz):
    """(X, Y·Z) int32: every voxel's squared distance to voxel xyz, in the fill's layout."""
    ax = [(jnp.arange(q, dtype=jnp.int32) - xyz[i]) ** 2 for i, q in enumerate(lay.shape)]
    return ax[0][:, None] + (ax[1][:, None] + ax[2][None, :]).reshape(1, lay.YZ)


def reach_offsets(u_reach: int, two_d: bool) -> np.ndarray:
    """(n, 3) int32: the voxel offsets at squared distance 0 < d² ≤ u_reach (z kept 0 on a
    one-voxel-thick grid)."""
    R = int(np.floor(np.sqrt(u_reach)))
    r = np.arange(-R, R + 1)
    o = np.stack(np.meshgrid(r, r, [0] if two_d else r, indexing="ij"), -1).reshape(-1, 3)
    d2 = np.sum(o**2, axis=1)
    return o[(d2 > 0) & (d2 <= u_reach)].astype(np.int32)
