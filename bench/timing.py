"""Timing helper shared by the benchmarks: warm up, then the median of repeated runs."""

import statistics
import time


def median_ms(fn, repeats: int = 7, warmup: int = 1) -> float:
    """Median wall time of ``fn()`` in milliseconds after ``warmup`` untimed calls."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append((time.perf_counter() - start) * 1e3)
    return statistics.median(times)


def interleaved_median_ms(fns: dict, rounds: int = 5, block: int = 5, warmup_s: float = 1.0) -> dict:
    """Median wall time (ms) of each of ``fns`` (name → callable), timed in turns: ``rounds`` rounds
    of ``block`` calls of each, so that all of them see the same machine (a shared virtual machine
    can change speed by tens of percent within seconds, and under sustained load),
    while each call but a block's first finds its own data in the caches, as in a loop. First they
    run in turns for ``warmup_s`` seconds, untimed."""
    start = time.perf_counter()
    while time.perf_counter() - start < warmup_s:
        for fn in fns.values():
            fn()
    times = {name: [] for name in fns}
    for _ in range(rounds):
        for name, fn in fns.items():
            fn()  # the block's first call: another function's data was in the caches
            for _ in range(block):
                t = time.perf_counter()
                fn()
                times[name].append((time.perf_counter() - t) * 1e3)
    return {name: statistics.median(values) for name, values in times.items()}
