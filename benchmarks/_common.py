"""Helpers for the benchmark scripts: medians of repeated runs, BENCH lines."""

from __future__ import annotations

import statistics
import time


def median_time(fn, *, repeat: int = 20, warmup: int = 2) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bench(name: str, value: float, unit: str) -> None:
    print(f"BENCH {name}={value:.6g} {unit}", flush=True)
