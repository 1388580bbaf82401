"""Every user-settable name, once: its default, kind and allowed range (`PARAMS`).

The sweep CLI and planner, the YAML studies, `hapjax explore` and `--list-params` all read this
table; a plug-in kind ('reading', 'policy') takes its names from its registry, so a registered or
FILE.py:NAME reading or policy is accepted wherever the built-ins are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hapjax.errors import HapjaxError
from hapjax.model.config import FILLS, TIES
from hapjax.model.policies import POLICIES
from hapjax.model.readings import READINGS

#: The plug-in kinds and their registries.
PLUGINS = {"reading": READINGS, "policy": POLICIES}


@dataclass(frozen=True)
class Param:
    """One user-settable parameter: its default, kind and allowed range."""

    name: str
    default: object
    kind: str                 # 'float', 'int', 'choice', or a plug-in kind of PLUGINS ('reading', 'policy')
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
        if self.kind in PLUGINS:
            return "one of " + PLUGINS[self.kind].allowed()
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
        if self.kind in PLUGINS:
            return PLUGINS[self.kind].parse(self.name, raw)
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
    Param("policy", "pi_tar", "policy", traced=False,
          doc="next-touch rule: a built-in name or FILE.py:NAME"),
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

#: The studies a parameter may apply to, and their defaults where they differ from PARAMS'.
STUDIES = ("explore", "confusion")
STUDY_DEFAULTS = {"confusion": {"noise": 0.5}}


def study_params(study: str) -> list[str]:
    """Names `study` accepts, in registry order."""
    return [n for n, p in PARAMS.items() if study in p.studies]


def default_value(name: str, study: str):
    return STUDY_DEFAULTS.get(study, {}).get(name, PARAMS[name].default)


def check_study(study) -> str:
    if study not in STUDIES:
        raise HapjaxError(f"study={study!r} is not a study (allowed: {', '.join(STUDIES)})")
    return study


def param_for(name, study: str) -> Param:
    """The registry entry of `name`, checked to apply to `study`."""
    if name not in PARAMS:
        raise HapjaxError(f"unknown parameter {name!r} (allowed: {', '.join(PARAMS)}; "
                          "see `hapjax sweep --list-params`)")
    p = PARAMS[name]
    if study not in p.studies:
        raise HapjaxError(f"parameter {name!r} does not apply to the {study} study "
                          f"(allowed for {study}: {', '.join(study_params(study))})")
    return p
