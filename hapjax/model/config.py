"""The static choices of an exploration trial: each value compiles once (`ExploreConfig`).

The names a choice may take live in one place each: readings in `hapjax.model.readings.READINGS`,
policies in `hapjax.model.policies.POLICIES`, tie rules in `TIES` here, kernels in
`hapjax.engine.kernels.KERNELS`. The CLI, `--list-params`, sweeps and YAML studies read them
through `hapjax.model.settings.PARAMS`.
"""

from __future__ import annotations

from dataclasses import dataclass

from hapjax.errors import HapjaxError
from hapjax.model.policies import resolve_policy
from hapjax.model.readings import cell_of, resolve_reading

#: The readings `fill` names (the older name of `reading`); the window kernel implements them.
FILLS = ("nearest", "prior")
#: Argmax tie rules: the lowest flat index, or uniformly among the tied maxima.
TIES = ("first", "random")


@dataclass(frozen=True, init=False)
class ExploreConfig:
    """Static choices: they change code paths or shapes, so each value compiles once.

    `reading` names how π_tar sees unvisited voxels (`hapjax.model.readings`; a registered name or
    FILE.py:NAME), `policy` the rule that picks the next touch (`hapjax.model.policies`).
    `fill=` is the older name of `reading` (for 'nearest' and 'prior'), still accepted.
    """

    reading: str = "nearest"  # reading of unvisited voxels
    tie: str = "first"        # argmax ties: 'first' (lowest flat index) or 'random'
    horizon: int = 100        # scan length; a trial stops at min(max_touches, horizon)
    policy: str = "pi_tar"    # the next-touch rule

    def __init__(self, reading: str | None = None, tie: str = "first", horizon: int = 100,
                 policy: str = "pi_tar", *, fill: str | None = None):
        if fill is not None:
            if fill not in FILLS:
                raise HapjaxError(f"fill={fill!r} is not allowed (allowed: {', '.join(FILLS)}; "
                                  "other readings: reading=NAME)")
            if reading is not None and reading != fill:
                raise HapjaxError(f"fill={fill!r} and reading={reading!r} disagree (fill is the older name of reading)")
            reading = fill
        reading = "nearest" if reading is None else reading
        object.__setattr__(self, "reading", resolve_reading(reading))
        object.__setattr__(self, "tie", tie)
        object.__setattr__(self, "horizon", horizon)
        object.__setattr__(self, "policy", resolve_policy(policy))
        if self.tie not in TIES:
            raise HapjaxError(f"tie={self.tie!r} is not allowed (allowed: {', '.join(TIES)})")
        if not (isinstance(self.horizon, int) and self.horizon >= 1):
            raise HapjaxError(f"max_touches={self.horizon!r} must be an integer ≥ 1")

    @property
    def fill(self) -> str:
        """The older name of `reading`."""
        return self.reading

    @property
    def fast(self) -> bool:
        """Every kernel implements this configuration (π_tar with `nearest` or `prior`)."""
        return self.policy == "pi_tar" and self.reading in FILLS

    @property
    def windowed(self) -> bool:
        """The window kernel runs this configuration: π_tar with `nearest`, `prior` or a cell-wise
        reading it runs by default (`readings.CELLS`, `Cell.window`); the others run on the
        generic kernel."""
        cell = cell_of(self.reading)
        return self.fast or (self.policy == "pi_tar" and cell is not None and cell.window)
