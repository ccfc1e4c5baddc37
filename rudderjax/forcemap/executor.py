"""The executor of a chunk plan: one thread per CPU core, results handed to the sink in grid order.

At most ``workers`` chunks are in flight (and held in memory) at a time; a chunk the sink already
holds (a resumed netCDF file) is skipped. An error in a chunk, or an interruption, cancels the chunks
not yet started (running ones finish unwritten) and closes the sink, so that what was written stays
readable and a resumed run continues from it.
"""

from __future__ import annotations

import os
import sys
import time
from collections import deque
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor

__all__ = ["cores", "Progress", "run_chunks"]


def cores() -> int:
    """CPU cores this process may run on (its affinity mask where the OS has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


class Progress:
    """Progress of ``total`` points: a tqdm bar (``show=True``), a callback ``show(done, total)``, or nothing."""

    def __init__(self, total: int, show):
        self.total, self.done, self.t0 = total, 0, time.perf_counter()
        self.callback = show if callable(show) else None
        self.enabled = bool(show) and self.callback is None
        self._bar = None
        if self.enabled:
            try:
                from tqdm.auto import tqdm

                self._bar = tqdm(total=total, unit="pt", unit_scale=True, desc="force map", file=sys.stderr)
            except ImportError:  # tqdm is a dependency; this keeps a stripped install working
                self._bar = None

    def update(self, k: int) -> None:
        self.done += k
        if self.callback is not None:
            self.callback(self.done, self.total)
        elif self._bar is not None:
            self._bar.update(k)
        elif self.enabled:
            rate = self.done / max(time.perf_counter() - self.t0, 1e-9)
            print(f"\rforce map: {self.done}/{self.total} points ({rate:.3g} pt/s)", end="", file=sys.stderr)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
        elif self.enabled:
            print(file=sys.stderr)


def run_chunks(chunks: Iterable, compute: Callable, sink, *, workers: int, progress: Progress) -> None:
    """Run ``compute(chunk)`` for every chunk on ``workers`` threads and ``sink.write(chunk, result)`` in order.

    Args:
        chunks: objects with a ``points`` attribute (e.g. :class:`rudderjax.forcemap.plan.Chunk`), in the
            order the sink receives them.
        compute: chunk -> result; called from worker threads.
        sink: has ``done(chunk) -> bool``, ``write(chunk, result)`` and ``close()`` (see
            :mod:`rudderjax.forcemap.sinks`); closed on return and on error.
        workers: chunks in flight at a time (>= 1).
        progress: updated by each chunk's points, closed on return.
    """

    def finish(chunk, future):
        sink.write(chunk, future.result())
        progress.update(chunk.points)

    pending = deque()  # chunks in flight, finished in grid order: at most `workers` held in memory
    try:
        with ThreadPoolExecutor(max_workers=workers) as pool:
            try:
                for chunk in chunks:
                    if sink.done(chunk):
                        progress.update(chunk.points)
                        continue
                    pending.append((chunk, pool.submit(compute, chunk)))
                    if len(pending) >= workers:
                        finish(*pending.popleft())
                while pending:
                    finish(*pending.popleft())
            except BaseException:
                for _, future in pending:  # chunks not started are dropped; running ones finish unwritten
                    future.cancel()
                raise
    finally:
        progress.close()
        sink.close()
