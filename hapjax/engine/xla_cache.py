"""JAX's persistent compilation cache for hapjax: compiled kernels kept on disk between runs.

Used by the command line (every command) and by the Python API (`hapjax.simulate`, `hapjax.sweep`,
`hapjax.reproduce` turn it on at their first call unless the caller has set a JAX cache folder of
its own), so that a second process loads the kernels instead of compiling them.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from hapjax.engine.cache import OFF
from hapjax.errors import HapjaxError

_DONE = [False]


def enable_compilation_cache() -> str | None:
    """Keep compiled kernels on disk between runs (JAX's persistent compilation cache).

    The folder is $HAPJAX_CACHE, else $XDG_CACHE_HOME/hapjax/xla (~/.cache/hapjax/xla);
    HAPJAX_CACHE=off disables it. A later run of the same command then loads the kernels instead
    of compiling them. Returns the folder, or None when disabled (or the default folder is not
    writable).

    Raises:
      HapjaxError: HAPJAX_CACHE names a folder that cannot be created or written.
    """
    where = os.environ.get("HAPJAX_CACHE")
    if where and where.strip().lower() in OFF:       # the executables cache's words (engine.cache)
        return None
    path = Path(where) if where else Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "hapjax" / "xla"
    try:
        path.mkdir(parents=True, exist_ok=True)
        ok = os.access(path, os.W_OK | os.X_OK)
    except OSError:
        ok = False
    if not ok:
        if where:
            raise HapjaxError(f"HAPJAX_CACHE={where!r} is not a writable folder; "
                              "set it to one, or HAPJAX_CACHE=off")
        return None
    if "jax" not in sys.modules:
        # JAX reads these when it is imported: a command that never needs JAX never imports it
        os.environ["JAX_COMPILATION_CACHE_DIR"] = str(path)
        os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0.5"
        return str(path)
    import jax

    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    return str(path)


def enable_for_api() -> str | None:
    """`enable_compilation_cache` once per process, unless JAX already has a cache folder (the
    caller's own choice wins): what the API's entry points call first."""
    if _DONE[0]:
        return None
    _DONE[0] = True
    if "jax" in sys.modules:
        import jax

        if jax.config.jax_compilation_cache_dir:
            return None
    return enable_compilation_cache()
