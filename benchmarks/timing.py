"""Timing helpers shared by the benchmark scripts (run them from the repository root)."""

from __future__ import annotations

import time

import numpy as np


def timings(fn, repeat: int):
    """Wall seconds of ``repeat`` calls of ``fn`` (ndarray) and the last call's result."""
    ts, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return np.array(ts), out


def median_time(fn, repeat: int):
    """Median wall seconds of ``repeat`` calls of ``fn``, and the last call's result."""
    ts, out = timings(fn, repeat)
    return float(np.median(ts)), out
