"""One key-folding helper (hapjax.engine.keys) for every study's key rule."""

import numpy as np


def test_fold_keys_is_every_study_key_rule():
    """engine/keys.fold_keys gives the keys each study derives today (explore's trial_keys, the
    sweep's two- and three-index chains), so they can all call it."""
    import jax

    from hapjax.engine.kernels import trial_keys
    from hapjax.engine.keys import fold_keys
    from hapjax.studies.sweep.run import _keys2, _keys3

    t = np.arange(5)
    kd = jax.random.key_data
    np.testing.assert_array_equal(kd(fold_keys(3, 2, t)), kd(trial_keys(3, t, setting=2)))
    np.testing.assert_array_equal(kd(fold_keys(3, t % 2, t)), kd(_keys2(3, t % 2, t)))
    np.testing.assert_array_equal(kd(fold_keys(3, t % 2, t % 3, t)), kd(_keys3(3, t % 2, t % 3, t)))
