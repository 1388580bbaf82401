"""Checks of command-line arguments that need neither JAX nor the model, run before either is
imported, so that a user's mistake (`--trials -5`, a missing file, an unwritable `--out`) is
answered in a fraction of a second. The loaders check the same things again, with the same
messages; these only answer first."""

from __future__ import annotations

from pathlib import Path

from hapjax.errors import HapjaxError

#: Built-in scenario names (as `hapjax.model.scenarios.BUILTIN`, which imports JAX).
BUILTIN_SCENARIOS = ("I", "II", "III")


def at_least_one(value, name: str) -> None:
    """`name=value must be ≥ 1` for an integer below one (as `simulate` says it)."""
    if value is not None and value < 1:
        raise HapjaxError(f"{name}={value} must be ≥ 1")


def materials_file(path) -> None:
    """A `--materials` file that cannot be read: the message `load_table` gives."""
    if path is None:
        return
    p = Path(path)
    try:
        with p.open("rb"):
            pass
    except OSError as e:
        raise HapjaxError(f"materials file {str(p)!r}: cannot be read ({e.strerror})") from None


def scenario_file(spec) -> None:
    """A `--scenario` that is neither built in nor a file: the message `load_scenario` gives."""
    if spec is None or spec in BUILTIN_SCENARIOS:
        return
    if not Path(spec).exists():
        raise HapjaxError(f"scenario {spec!r}: not a built-in scenario ({', '.join(BUILTIN_SCENARIOS)}) "
                          "and no such file")


def out_folder(path, flag: str = "--out"):
    """`hapjax.engine.runner.check_out_folder` (NumPy only, no JAX)."""
    from hapjax.engine.runner import check_out_folder

    return check_out_folder(path, flag)
