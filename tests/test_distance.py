"""`hapjax.model.distance.distance_to` against scipy.ndimage.distance_transform_edt, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from hapjax.model import distance
from hapjax.model.distance import distance_to


@settings(max_examples=60, deadline=None)
@given(shape=st.lists(st.integers(1, 9), min_size=1, max_size=3), density=st.floats(0.0, 0.3),
       seed=st.integers(0, 2**31 - 1))
def test_distance_is_scipys_edt(shape, density, seed):
    rng = np.random.default_rng(seed)
    mask = rng.random(shape) < density
    mask.flat[rng.integers(mask.size)] = True              # at least one voxel of the set
    ours = distance_to(mask)
    assert ours.dtype == np.float64
    assert ours.tobytes() == ndimage.distance_transform_edt(~mask).tobytes()


def test_small_blocks_give_the_same_distances(monkeypatch):
    """The block size (memory) does not change a bit."""
    mask = np.zeros((13, 11, 7), bool)
    mask[3, 4, 2] = mask[10, 0, 6] = True
    ref = distance_to(mask)
    monkeypatch.setattr(distance, "BLOCK", 5)
    assert distance_to(mask).tobytes() == ref.tobytes()


def test_builtin_scenarios_keep_their_distances():
    import hapjax

    for name in ("I", "II", "III"):
        sc = hapjax.load_scenario(name)
        ref = ndimage.distance_transform_edt(~np.asarray(sc.benchmark)).astype(np.float32)
        assert np.asarray(sc.dist_benchmark).tobytes() == ref.tobytes(), name


def test_an_empty_set_is_refused():
    with pytest.raises(ValueError):
        distance_to(np.zeros((3, 3), bool))
