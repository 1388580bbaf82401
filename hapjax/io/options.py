"""Options several commands share, parsed the same way: --seed, --force and what an interrupt kept."""

from __future__ import annotations

import argparse

from hapjax.errors import HapjaxError

MAX_SEED = 2**32 - 1


def parse_seed(value, flag: str = "--seed") -> int:
    """An integer seed in 0..2³²−1 (JAX folds it into a 32-bit key), else one HapjaxError line."""
    try:
        seed = int(str(value).strip())
    except ValueError:
        raise HapjaxError(f"{flag}={value!r} is not an integer") from None
    if not 0 <= seed <= MAX_SEED:
        raise HapjaxError(f"{flag}={seed} must be in 0..{MAX_SEED}")
    return seed


def add_force(p, what: str = "another run in --out") -> None:
    """--force: replace another run in the output folder (every command that writes one)."""
    p.add_argument("--force", action="store_true", help=f"replace {what} (files it does not own are kept)")


def on_interrupt(p, message: str) -> None:
    """What the CLI prints after Ctrl-C for this command: say truthfully what was kept."""
    p.set_defaults(interrupted=message)


class DefaultsHelp(argparse.HelpFormatter):
    """Help that ends each option's line with its default, where it has one worth saying."""

    def _get_help_string(self, action):
        text = action.help or ""
        if action.default in (None, False, "", argparse.SUPPRESS) or "default" in text:
            return text
        return f"{text} (default %(default)s)"
