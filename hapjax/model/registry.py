"""Plug-ins by name: the registry behind readings and policies (gymnax's `register` / `make`).

A `Registry` holds the built-ins of one kind first, then what a user adds: `register(name, fn)`
from Python, or a `FILE.py:NAME` string wherever a name is accepted (loaded once by `resolve`,
registered under that string). Every function is checked on an example trial by the kind's
`check` before it is registered, so a bad plug-in is one `HapjaxError` line before anything runs.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Callable

from hapjax.errors import HapjaxError


def is_file_spec(name) -> bool:
    """`name` names a function in a Python file: 'FILE.py:NAME'."""
    return isinstance(name, str) and ".py:" in name


class Registry:
    """Named functions of one kind ('reading', 'policy'): built-ins, then registered ones.

    Args:
      kind: what the functions are, for messages ('reading').
      builtin: name -> function, in the order `names()` lists them.
      check: `check(fn, name)` raises HapjaxError for a function that must not be registered.
    """

    def __init__(self, kind: str, builtin: dict[str, Callable], check: Callable[[Callable, str], None]):
        self.kind = kind
        self.builtin = tuple(builtin)
        self._fns: dict[str, Callable] = dict(builtin)
        self._check = check

    def names(self) -> tuple[str, ...]:
        """Every name a function may be given by: built-ins first, then the registered ones."""
        return tuple(self._fns)

    def allowed(self) -> str:
        """What a user may write: the names, or a file of their own."""
        return ", ".join(self._fns) + ", or FILE.py:NAME"

    def __contains__(self, name) -> bool:
        return name in self._fns

    def get(self, name: str) -> Callable:
        """The function registered under `name`."""
        try:
            return self._fns[name]
        except (KeyError, TypeError):
            raise HapjaxError(f"{self.kind} {name!r} is not registered (known: {', '.join(self._fns)}; "
                              "a file of your own: FILE.py:NAME)") from None

    def register(self, name: str, fn: Callable) -> str:
        """Add `fn` under `name` after `check`; a taken name or a bad function is refused."""
        if not isinstance(name, str) or not name or "," in name:
            raise HapjaxError(f"{self.kind} name {name!r} must be a non-empty string without commas")
        if name in self._fns and self._fns[name] is not fn:
            raise HapjaxError(f"{self.kind} {name!r} is already registered")
        self._check(fn, name)
        self._fns[name] = fn
        return name

    def resolve(self, name) -> str:
        """Check a name, loading `FILE.py:NAME` once (registered under that string).

        Returns the name to put in `ExploreConfig`.
        """
        if isinstance(name, str) and name in self._fns:
            return name
        if not is_file_spec(name):
            self.get(name)                       # raises, listing what is known
        path, _, attr = name.rpartition(":")
        p = Path(path)
        if not p.is_file():
            raise HapjaxError(f"{self.kind} {name!r}: no such file {path!r}")
        spec = importlib.util.spec_from_file_location(
            f"hapjax_user_{self.kind}_{abs(hash(str(p.resolve())))}", p)
        mod = importlib.util.module_from_spec(spec)
        try:
            spec.loader.exec_module(mod)
        except Exception as e:  # the user's module: any error is theirs, reported in one line
            raise HapjaxError(f"{self.kind} {name!r}: {path} failed to import ({type(e).__name__}: {e})") from None
        if not attr or not hasattr(mod, attr):
            raise HapjaxError(f"{self.kind} {name!r}: {path} has no function {attr!r}")
        return self.register(name, getattr(mod, attr))

    def parse(self, key: str, raw) -> str:
        """A user's value for parameter `key` (CLI, sweep, YAML): a known name or FILE.py:NAME."""
        v = str(raw).strip()
        if v not in self._fns and not is_file_spec(v):
            raise HapjaxError(f"{key}={raw!r} is not allowed (allowed: {self.allowed()})")
        return self.resolve(v)
