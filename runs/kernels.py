"""Every compiled kernel a run may use, loaded (or compiled, the first time) before the run starts.

numba compiles each kernel at its first call and caches it; loading it from
the cache still takes a fraction of a second. Live mode and the benchmarks
load them all first, so that no first tick or timed run pays for it.
"""

from __future__ import annotations

import time

from agents import random_walk
from radio import air_compiled, links_compiled, mac_compiled, range_query_compiled
from testbed import (
    chipmunk_compiled,
    drive_compiled,
    encoders_compiled,
    floor_compiled,
    population_sensing_compiled,
    proximity_compiled,
    raycast_compiled,
    segment_query_compiled,
    sensing_compiled,
)

KERNELS = (segment_query_compiled, proximity_compiled, floor_compiled, sensing_compiled, encoders_compiled,
           raycast_compiled, population_sensing_compiled, drive_compiled, range_query_compiled, air_compiled,
           links_compiled, mac_compiled, random_walk, chipmunk_compiled)


def warm_all() -> float:
    """Load every kernel; returns the wall seconds it took."""
    start = time.perf_counter()
    for kernel in KERNELS:
        kernel.warm()
    return time.perf_counter() - start
