"""Parameters: traced pytrees (sweepable without recompiling) and static choices of reading.

`PARAMS` is the registry of every user-settable name with its default, type and allowed range;
the sweep CLI, the YAML studies and `--list-params` all read it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import jax
import jax.numpy as jnp

from hapjax.errors import HapjaxError

FILLS = ("nearest", "prior")          # the readings `fill` names (the older name of `reading`)
TIES = ("first", "random")


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class ExploreParams:
    """Traced parameters of π_tar and of the exploration trial (scalars, or batched by vmap)."""

    noise: jax.Array = 0.0            # λ, additive sensor noise as a fraction of μ
    alpha: jax.Array = 1.01           # inhibition α
    beta: jax.Array = 9.0             # inhibition β (exponent read as β − 1)
    beta_I_a: jax.Array = 1.0         # P(I|O) = Beta(1, 2.5)
    beta_I_b: jax.Array = 2.5
    beta_U_a: jax.Array = 4.0         # P(U|O) = Beta(4, 1)
    beta_U_b: jax.Array = 1.0
    beta_S_a: jax.Array = 3.0         # P(S|O,T) = Beta(3, 1)
    beta_S_b: jax.Array = 1.0
    stop_coverage: jax.Array = 0.95   # fraction of benchmark voxels within Chebyshev 1
    max_touches: jax.Array = 100      # stop after this many touches (≤ the static horizon)
    u_sigma: jax.Array = 1.25         # σ of the decaying readings (`nearest-decay`, `decay-omega`), voxels

    def as_arrays(self) -> "ExploreParams":
        kw = {f.name: jnp.asarray(getattr(self, f.name),
                                  jnp.int32 if f.name == "max_touches" else jnp.float32)
              for f in fields(self)}
        return ExploreParams(**kw)

    def replace(self, **kw) -> "ExploreParams":
        return replace(self, **kw)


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
        from hapjax.model.policies import get_policy
        from hapjax.model.readings import resolve_reading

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
        get_policy(policy)
        object.__setattr__(self, "policy", policy)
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
        """The window kernel implements this configuration (π_tar with `nearest` or `prior`)."""
        return self.policy == "pi_tar" and self.reading in FILLS


@dataclass(frozen=True)
class Param:
    """One user-settable parameter: its default, kind and allowed range."""

    name: str
    default: object
    kind: str                 # 'float', 'int' or 'choice'
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple = ()
    studies: tuple = ("explore",)
    traced: bool = True
    doc: str = ""

    def allowed(self) -> str:
        if self.kind == "choice":
            return "one of " + ", ".join(self.choices)
        if self.kind == "reading":
            from hapjax.model.readings import readings

            return "one of " + ", ".join(readings()) + ", or FILE.py:NAME"
        lo = "(" if self.low_open else "["
        hi = ")" if self.high_open else "]"
        low = "-inf" if self.low is None else f"{self.low:g}"
        high = "inf" if self.high is None else f"{self.high:g}"
        return f"{'an integer' if self.kind == 'int' else 'a number'} in {lo}{low}, {high}{hi}"

    def parse(self, raw) -> object:
        """Parse and range-check one value; raises HapjaxError naming key, value and what is allowed."""
        if self.kind == "choice":
            v = str(raw).strip()
            if v not in self.choices:
                raise HapjaxError(f"{self.name}={raw!r} is not allowed (allowed: {self.allowed()})")
            return v
        if self.kind == "reading":
            from hapjax.model.readings import readings, resolve_reading

            v = str(raw).strip()
            if v not in readings() and ".py:" not in v:
                raise HapjaxError(f"{self.name}={raw!r} is not allowed (allowed: {self.allowed()})")
            return resolve_reading(v)
        try:
            if self.kind == "int":
                f = float(raw)
                if not f.is_integer():
                    raise ValueError
                v = int(f)
            else:
                v = float(raw)
        except (TypeError, ValueError):
            raise HapjaxError(f"{self.name}={raw!r} is not {'an integer' if self.kind == 'int' else 'a number'} "
                              f"(allowed: {self.allowed()})") from None
        if not math.isfinite(v):
            raise HapjaxError(f"{self.name}={raw!r} is not finite (allowed: {self.allowed()})")
        bad = ((self.low is not None and (v < self.low or (self.low_open and v == self.low)))
               or (self.high is not None and (v > self.high or (self.high_open and v == self.high))))
        if bad:
            raise HapjaxError(f"{self.name}={raw!r} is out of range (allowed: {self.allowed()})")
        return v


_B = dict(low=0.0, low_open=True, kind="float")
PARAMS: dict[str, Param] = {p.name: p for p in [
    Param("noise", 0.0, "float", low=0.0, studies=("explore", "confusion"),
          doc="λ: sensor noise std as a fraction of μ (confusion default 0.5, exploration 0)"),
    Param("fill", "nearest", "choice", choices=FILLS, traced=False,
          doc="reading of unvisited voxels (the older name of `reading`)"),
    Param("reading", "nearest", "reading", traced=False,
          doc="reading of unvisited voxels: a built-in name or FILE.py:NAME"),
    Param("policy", "pi_tar", "choice", choices=("pi_tar", "random-neighbour", "greedy-uncertain", "edge-oracle"),
          traced=False, doc="next-touch rule"),
    Param("tie", "first", "choice", choices=TIES, traced=False, doc="argmax tie rule"),
    Param("alpha", 1.01, "float", low=1.0, doc="inhibition α (Θ is finite for α ≥ 1)"),
    Param("beta", 9.0, "float", low=1.0, low_open=True, doc="inhibition β"),
    Param("beta_I_a", 1.0, doc="P(I|O) Beta a", **_B),
    Param("beta_I_b", 2.5, doc="P(I|O) Beta b", **_B),
    Param("beta_U_a", 4.0, doc="P(U|O) Beta a", **_B),
    Param("beta_U_b", 1.0, doc="P(U|O) Beta b", **_B),
    Param("beta_S_a", 3.0, doc="P(S|O,T) Beta a", **_B),
    Param("beta_S_b", 1.0, doc="P(S|O,T) Beta b", **_B),
    Param("stop_coverage", 0.95, "float", low=0.0, high=1.0, low_open=True,
          doc="stop when this fraction of benchmark voxels is covered"),
    Param("max_touches", 100, "int", low=1, high=10000, doc="touch limit per trial"),
    Param("u_sigma", 1.25, doc="σ (voxels) of nearest-decay and decay-omega", **_B),
    Param("samples", 1, "int", low=1, high=1000, studies=("confusion",), traced=False,
          doc="samples per confusion trial (k+1)"),
]}
