"""Timing shared by the benchmarks."""

from __future__ import annotations

import time


def best_rate(fn, count: int, repeats: int) -> float:
    """The best of ``repeats`` rates of ``fn(count)``, in counts per second (least disturbed run)."""
    best = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        fn(count)
        best = max(best, count / (time.perf_counter() - start))
    return best
