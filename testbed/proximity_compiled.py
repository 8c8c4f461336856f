"""One robot's IR readings (``ProximitySensors.readings``) compiled: numpy's ``interp`` in its own arithmetic.

A robot with an agent of its own reads its eight IR sensors alone at each
tick: a clip, two ``np.interp`` calls on the platform's lookup table and
the noise, some 15 us of numpy call overhead on the lamp for eight numbers.
This loop does the same operations in the same order: numpy's ``arr_interp``
(``numpy/_core/src/multiarray/compiled_base.c``: the interval found by
bisection, a sample point met exactly returns its value, otherwise
``slope * (x - xp[j]) + fp[j]`` with the slope of that interval, and the
other end's formula if that gives NaN), then ``reading * (1 + noise * z)``.
So the readings are numpy's floats (tested on distances that hit every
sample point, lie between them and beyond the table). The normal draws stay
numpy's, drawn by the caller from the sensor's stream as before. Compiled on
first use and cached, as the other kernels are.
"""

from __future__ import annotations

import math

import numpy as np

enabled = True
"""Whether ``ProximitySensors.readings`` uses the compiled loop; benchmarks turn it off."""

_compiled = False


def _interp(x: float, xp: np.ndarray, fp: np.ndarray) -> float:
    """``np.interp(x, xp, fp)`` for one x, with numpy's default left and right values."""
    n = xp.shape[0]
    if math.isnan(x):
        return x
    if x < xp[0]:
        return fp[0]
    if x >= xp[n - 1]:  # (at the last point the search below ends there too: most rays see nothing)
        return fp[n - 1]
    lo, hi = 0, n  # the largest j with xp[j] <= x, as binary_search_with_guess returns
    while lo < hi:
        mid = lo + ((hi - lo) >> 1)
        if x >= xp[mid]:
            lo = mid + 1
        else:
            hi = mid
    j = lo - 1
    if j == n - 1 or xp[j] == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    value = slope * (x - xp[j]) + fp[j]
    if math.isnan(value):
        value = slope * (x - xp[j + 1]) + fp[j + 1]
        if math.isnan(value) and fp[j] == fp[j + 1]:
            value = fp[j]
    return value


def _readings(distances_m: np.ndarray, range_m: float, distance: np.ndarray, reading: np.ndarray,
              noise: np.ndarray, draws: np.ndarray, noisy: bool) -> np.ndarray:
    out = np.empty(distances_m.shape[0])
    for i in range(distances_m.shape[0]):
        d = distances_m[i]
        d = d if d < range_m else range_m  # np.minimum, for distances that are never NaN
        value = _interp(d, distance, reading)
        if noisy:
            value = value * (1.0 + _interp(d, distance, noise) * draws[i])
        out[i] = value
    return out


def _compile() -> None:
    global _interp, _readings, _compiled
    from numba import njit

    _interp = njit(cache=True)(_interp)
    _readings = njit(cache=True)(_readings)
    _compiled = True


def readings(distances_m: np.ndarray, range_m: float, columns: tuple[np.ndarray, np.ndarray, np.ndarray],
             draws: np.ndarray, noisy: bool) -> np.ndarray:
    """Readings at ``distances_m`` from a lookup table's contiguous ``columns`` (distance, reading,
    relative noise), with the standard normal ``draws`` (one per sensor; unread when not ``noisy``)."""
    if not _compiled:
        _compile()
    return _readings(distances_m, range_m, *columns, draws, noisy)


def warm() -> None:
    """Compile, or load from the cache, now rather than at the first tick."""
    readings(np.array([0.01, np.inf]), 0.07, (np.array([0.0, 0.07]), np.array([3.0, 1.0]), np.array([0.1, 0.1])),
             np.zeros(2), True)
