"""Timing shared by the benchmarks: the best of a few runs, as timeit advises."""

from __future__ import annotations

import timeit
from collections.abc import Callable


def best_of(run: Callable[[], object], repeat: int) -> float:
    """The shortest wall time of ``repeat`` calls of ``run``, in seconds."""
    return min(timeit.repeat(run, number=1, repeat=repeat))
