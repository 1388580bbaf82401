"""The `hapjax` command line: a thin layer over the Python API.

Each subcommand lives in its own module under `hapjax/commands/` and exposes
`register(subparsers)`, which adds a parser whose `func(args)` runs it. Errors a user can
cause (`HapjaxError`) become one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from hapjax import __version__
from hapjax.engine.xla_cache import enable_compilation_cache
from hapjax.errors import HapjaxError


class _NamesHelp(argparse.HelpFormatter):
    """Help strings may name what a choice takes today — %(readings)s, %(policies)s, %(ties)s, %(fills)s —
    looked up in its one home (`hapjax.model.settings.PARAMS`) only when help is printed."""

    def _get_help_string(self, action):
        h = super()._get_help_string(action) or ""
        for name in ("reading", "policy", "tie", "fill"):
            tag = f"%({'policie' if name == 'policy' else name}s)s"
            if tag in h:
                from hapjax.model.settings import PARAMS

                h = h.replace(tag, PARAMS[name].allowed().removeprefix("one of ").replace("%", "%%"))
        return h


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kw):
        base = kw.get("formatter_class", argparse.HelpFormatter)
        kw["formatter_class"] = type("Help", (_NamesHelp, base), {})
        super().__init__(*args, **kw)

    def error(self, message):  # one line, exit 2, like HapjaxError
        sys.stderr.write(f"hapjax: error: {message}\n")
        sys.exit(2)


def build_parser() -> argparse.ArgumentParser:
    import hapjax.io.commands as pkg

    parser = _Parser(prog="hapjax", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"hapjax {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for mod in sorted(m.name for m in pkgutil.iter_modules(pkg.__path__)):
        importlib.import_module(f"hapjax.io.commands.{mod}").register(sub)
    return parser


def use_every_core() -> int | None:
    """One XLA host device per CPU core, so that sweeps shard their chunks over all of them.

    Sets `--xla_force_host_platform_device_count` in XLA_FLAGS before JAX starts (JAX's own way
    to get several CPU devices; results are byte-identical for any device count). Nothing is
    changed when XLA_FLAGS already sets it, when HAPJAX_CPU_DEVICES=1, or once JAX is imported.
    HAPJAX_CPU_DEVICES=N asks for N devices. Returns the count set, or None.
    """
    import os

    flags = os.environ.get("XLA_FLAGS", "")
    want = os.environ.get("HAPJAX_CPU_DEVICES")
    if "xla_force_host_platform_device_count" in flags or "jax" in sys.modules:
        return None
    try:
        n = int(want) if want else (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                                    else os.cpu_count() or 1)
    except ValueError:
        raise HapjaxError(f"HAPJAX_CPU_DEVICES={want!r} is not an integer") from None
    if want and n < 1:
        raise HapjaxError(f"HAPJAX_CPU_DEVICES={want!r} must be an integer ≥ 1")
    if n <= 1:
        return None
    os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={n}".strip()
    return n


def main(argv=None) -> int:
    try:
        use_every_core()
    except HapjaxError as e:
        sys.stderr.write(f"hapjax: error: {e}\n")
        return 2
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        enable_compilation_cache()
        rc = args.func(args)
    except HapjaxError as e:   # one line, whatever a quoted file or library message held
        sys.stderr.write(f"hapjax: error: {' '.join(str(e).split())}\n")
        return 2
    except OSError as e:   # the environment (a full disk, a vanished folder): one line, not a traceback
        where = f"{e.filename}: " if getattr(e, "filename", None) else ""
        sys.stderr.write(f"hapjax: error: {where}{e.strerror or e}\n")
        return 2
    except KeyboardInterrupt:
        kept = getattr(args, "interrupted", "nothing of this run is kept; rerun the command")
        sys.stderr.write(f"hapjax: interrupted; {kept}\n")
        return 130
    return int(rc or 0)


if __name__ == "__main__":
    sys.exit(main())
