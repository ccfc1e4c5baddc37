"""JAX's persistent compilation cache for the command line, so that a second run starts fast.

Each command compiles its programs (the force map, a steering run, the fit's residuals and probes)
the first time it runs; with the cache, a later run of the same command on inputs of the same
shapes loads the compiled programs from disk instead (``benchmarks/bench_cli.py`` measures it;
docs/performance.md has the table). The library itself never turns the cache on: only
:func:`rudderjax.app.cli.main` does, through :func:`enable_compilation_cache`.

The folder is ``$RUDDERJAX_CACHE_DIR`` if set, else ``rudderjax/jax`` in the user's cache folder
(``$XDG_CACHE_HOME`` or ``~/.cache`` on Linux, ``~/Library/Caches`` on macOS, ``%LOCALAPPDATA%`` on
Windows). ``RUDDERJAX_NO_CACHE=1`` turns it off. It can be deleted at any time.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

__all__ = ["cache_dir", "enable_compilation_cache", "use_cache_folder"]

_OFF = {"1", "true", "yes", "on"}


def cache_dir() -> Path | None:
    """The folder of the compilation cache, or None where ``RUDDERJAX_NO_CACHE`` turns it off."""
    if os.environ.get("RUDDERJAX_NO_CACHE", "").strip().lower() in _OFF:
        return None
    explicit = os.environ.get("RUDDERJAX_CACHE_DIR", "").strip()
    if explicit:
        return Path(explicit).expanduser()
    if sys.platform == "win32":
        base = Path(os.environ.get("LOCALAPPDATA") or Path.home() / "AppData" / "Local")
    elif sys.platform == "darwin":
        base = Path.home() / "Library" / "Caches"
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "rudderjax" / "jax"


def enable_compilation_cache() -> Path | None:
    """Point JAX's persistent compilation cache at :func:`cache_dir` (every compilation is kept, however
    short: a command compiles many small programs). Returns the folder, or None when it is off or the
    folder cannot be created (the command then compiles as without a cache)."""
    path = cache_dir()
    if path is None:
        return None
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    use_cache_folder(path)
    return path


def use_cache_folder(path) -> None:
    """Point JAX's persistent compilation cache at the folder ``path`` (an existing folder), keeping every
    compilation however short (the test suite's workers share one this way, tests/conftest.py)."""
    import jax

    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)  # -1: no size threshold
