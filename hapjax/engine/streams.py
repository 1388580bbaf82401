"""Trial streams: which random numbers the settings of a sweep share (jax-free, cheap to import).

A trial's key is `fold_in(fold_in(key(seed), r), t)` (confusion: `fold_in(fold_in(fold_in(
key(seed), r), m), t)`) for stream r: 0 for every setting under common random numbers, the
setting's index under 'independent'. Nothing else enters a key, so results do not depend on the
chunking, the device or process count, or the order of settings.
"""

from __future__ import annotations

import numpy as np

from hapjax.errors import HapjaxError

#: How the settings of a sweep draw their trials' random numbers. 'common' (the default): trial t
#: of every setting draws the same numbers, whatever the setting's parameters or its place in the
#: sweep (common random numbers: two settings differ by their parameters only). 'independent':
#: each setting draws its own, folding in its index.
STREAMS = ("common", "independent")

#: The key of trial t (confusion: of material m's trial t) under each rule, as provenance says.
KEY_RULE = {
    ("explore", "common"): "fold_in(fold_in(key(seed), 0), trial)",
    ("explore", "independent"): "fold_in(fold_in(key(seed), setting), trial)",
    ("confusion", "common"): "fold_in(fold_in(fold_in(key(seed), 0), material), trial)",
    ("confusion", "independent"): "fold_in(fold_in(fold_in(key(seed), setting), material), trial)",
}


def stream_index(streams: str, setting):
    """The index folded into a trial's key for setting `setting` (int or integer array): 0 for
    every setting under common random numbers, the setting's own index under 'independent'."""
    if streams == "common":
        return np.zeros_like(np.asarray(setting))
    if streams == "independent":
        return np.asarray(setting)
    raise HapjaxError(f"streams={streams!r} is not allowed (allowed: {', '.join(STREAMS)})")
