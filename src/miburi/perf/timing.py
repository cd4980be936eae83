"""Repeated-run timing: median and p95 after warm-up, with a time cap so slow rows stay bounded."""

from __future__ import annotations

import statistics
import time
from typing import Callable


def percentile(sorted_values: list[float], q: float) -> float:
    """Nearest-rank percentile of an ascending list (no interpolation between runs)."""
    return sorted_values[min(len(sorted_values) - 1, int(round(q * (len(sorted_values) - 1))))]


def measure(fn: Callable[[], object], *, warmup: int = 2, repeats: int = 10, max_seconds: float | None = None,
            min_repeats: int = 3) -> dict:
    """Time `fn()`; stops early (after at least `min_repeats`) once `max_seconds` of runs are spent,
    and says how many runs it made — a slow classical method must not eat the whole budget."""
    for _ in range(warmup):
        fn()
    times: list[float] = []
    spent = 0.0
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
        spent += times[-1]
        if max_seconds is not None and spent > max_seconds and len(times) >= min_repeats:
            break
    times.sort()
    med = statistics.median(times)
    return {"ms_median": med * 1e3, "ms_p95": percentile(times, 0.95) * 1e3, "ms_min": times[0] * 1e3,
            "repeats": len(times), "warmup": warmup, "fps": 1.0 / med if med > 0 else float("inf")}
