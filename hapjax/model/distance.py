"""Euclidean distance of every voxel to the nearest voxel of a set (the benchmark B, SPEC "metric").

Exact, in NumPy: the squared distance d²(x) = min over set voxels y of |x − y|² separates into one
minimum per axis, d²ₖ(x) = min_j (d²ₖ₋₁(x with xₖ = j) + (xₖ − j)²) (Felzenszwalb & Huttenlocher's
decomposition, each 1-D pass by brute force over its line). Every d² is an integer, so the result
is the float64 square root of the exact integer, as `scipy.ndimage.distance_transform_edt` gives
it (`tests/test_distance.py`); computed here without importing scipy.ndimage at every start.
"""

from __future__ import annotations

import numpy as np

#: Elements of one pass's (lines, n, n) block: memory follows this, not the grid.
BLOCK = 1 << 22


def distance_to(mask: np.ndarray) -> np.ndarray:
    """float64 Euclidean distance (in voxels) of every voxel to the nearest True voxel of `mask`.

    Args:
      mask: bool array of any rank with at least one True voxel.
    """
    mask = np.asarray(mask, bool)
    if not mask.any():
        raise ValueError("distance_to needs at least one voxel in the set")
    big = sum(int(s) * int(s) for s in mask.shape) + 1      # above every squared distance
    d2 = np.where(mask, 0, big).astype(np.int64)
    for axis, n in enumerate(mask.shape):
        if n == 1:
            continue
        j = np.arange(n)
        step = (j[:, None] - j[None, :]) ** 2                # (i, j) → (i − j)²
        lines = np.moveaxis(d2, axis, -1).reshape(-1, n)
        out = np.empty_like(lines)
        per = max(1, BLOCK // (n * n))
        for a in range(0, len(lines), per):
            out[a:a + per] = (lines[a:a + per, None, :] + step).min(axis=-1)
        shape = np.moveaxis(d2, axis, -1).shape
        d2 = np.moveaxis(out.reshape(shape), -1, axis)
    return np.sqrt(d2.astype(np.float64))
