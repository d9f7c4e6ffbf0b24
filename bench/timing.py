"""The one timing rule of the benchmarks that report CPU time: the least of repeated calls."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any


def least(fn: Callable[[], Any], repeat: int = 1) -> tuple[float, float, Any]:
    """(least process CPU seconds, least wall seconds, last result) of `repeat` calls of fn.

    CPU time is the figure to compare on a shared machine (wall time counts the other
    processes, and one slow run would decide a single measurement); wall time is the one that
    counts work spread over several processes.
    """
    cpu = wall = float("inf")
    out = None
    for _ in range(repeat):
        c0, w0 = time.process_time(), time.perf_counter()
        out = fn()
        cpu = min(cpu, time.process_time() - c0)
        wall = min(wall, time.perf_counter() - w0)
    return cpu, wall, out
