"""Timing helper shared by the benchmarks."""

import time


def best_of(fn, repeat=5):
    """The shortest wall time of ``repeat`` calls of ``fn`` [s]."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)
