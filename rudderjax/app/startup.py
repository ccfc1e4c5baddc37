"""Start-up of the command line: what a command does not need is not imported.

xarray asks, for every array it wraps, whether it is a dask array, and to answer imports
``dask.array`` when dask is installed (0.3-0.5 s, for a Dataset of NumPy arrays; ``dask.base``, which
xarray imports too, is 0.06 s). :func:`defer_dask` makes that question free while ``dask.array`` is
not imported: no object can be a dask array before it is, and once it is (a Zarr store opened with
dask, a user's own import) xarray's own answer is used again.

Writing a netCDF file, xarray asks which dask scheduler is active (to choose its file lock), and dask
answers by importing ``distributed`` when it is installed (0.2-0.4 s) to look for a Client.
:func:`defer_distributed` answers "threaded", dask's own answer when there is no Client, while
``distributed`` is not imported and dask's configuration names no scheduler: a Client cannot exist
before ``distributed`` is imported. Only the command line calls these; the library leaves xarray as it is.
"""

from __future__ import annotations

import functools
import sys

__all__ = ["defer_dask", "defer_distributed"]


class _DaskUntilImported:
    """Stands in for xarray's record of the dask module until ``dask.array`` is imported by anyone."""

    def __init__(self, cache: dict, record_type):
        self._cache = cache
        self._record_type = record_type

    def _real(self):
        record = self._record_type("dask")  # imports dask: only reached once it is imported anyway
        self._cache["dask"] = record
        return record

    @property
    def type(self) -> tuple:
        if "dask.array" not in sys.modules:
            return ()  # isinstance(x, ()) is False: nothing is a dask array before dask.array exists
        return self._real().type

    def __getattr__(self, name):  # module, version, available: xarray's own record
        return getattr(self._real(), name)


def defer_dask() -> bool:
    """Keep xarray from importing ``dask.array`` until something else does; returns whether it took.

    Does nothing where ``dask.array`` is imported already, or where xarray keeps its record elsewhere (another
    xarray version): then xarray behaves exactly as without this call.
    """
    if "dask.array" in sys.modules:
        return False
    try:
        from xarray.namedarray import pycompat
    except ImportError:
        return False
    cache = getattr(pycompat, "_cached_duck_array_modules", None)
    record_type = getattr(pycompat, "DuckArrayModule", None)
    if not isinstance(cache, dict) or record_type is None or "dask" in cache:
        return False
    cache["dask"] = _DaskUntilImported(cache, record_type)
    return True


_SCHEDULER_USERS = ("xarray.backends.locks", "xarray.backends.writers")  # the modules that call get_dask_scheduler


def _threaded_until_distributed(original):
    """xarray's ``get_dask_scheduler``, answered without importing ``distributed`` where no Client can exist."""

    @functools.wraps(original)
    def get_dask_scheduler(get=None, collection=None):
        if get is None and collection is None and "distributed" not in sys.modules:
            try:
                import dask
            except ImportError:
                return original(get, collection)
            # dask.base.get_scheduler: a configured scheduler first, then a Client (none without distributed),
            # then None, which xarray reports as "threaded"
            if not dask.config.get("scheduler", None) and not dask.config.get("get", None):
                return "threaded"
        return original(get, collection)

    get_dask_scheduler.deferred = original
    return get_dask_scheduler


def defer_distributed() -> bool:
    """Keep xarray's writers from importing ``distributed`` until something else does; returns whether it took.

    Does nothing where ``distributed`` is imported already, or where xarray keeps the function elsewhere
    (another xarray version): then xarray behaves exactly as without this call.
    """
    if "distributed" in sys.modules:
        return False
    try:
        from xarray.backends import locks, writers  # noqa: F401 (both hold the function)
    except ImportError:
        return False
    original = getattr(locks, "get_dask_scheduler", None)
    if original is None or hasattr(original, "deferred"):
        return False
    users = [sys.modules[name] for name in _SCHEDULER_USERS if name in sys.modules]
    if not all(getattr(m, "get_dask_scheduler", None) is original for m in users):
        return False
    deferred = _threaded_until_distributed(original)
    for module in users:
        module.get_dask_scheduler = deferred
    return True
