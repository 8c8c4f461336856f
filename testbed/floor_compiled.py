"""Floor sensors (``FloorSensors.readings``, ``Population.observe``) compiled, on an arena with the plain floor.

A robot with an agent of its own reads its floor sensors alone at each tick:
three points on the lamp's e-puck, each a Python call of
``Arena.reflectance_at`` and a few multiplications, about 8 us a tick. This
loop does the same operations in the same order: each sensor's point
``(x + c * ox - s * oy, y + s * ox + c * oy)`` from the caller's cosine and
sine of the heading, the reflectance (1 on the table, 0 on a boundary line:
``Arena.reflectance_at``'s comparisons), ``black + span * reflectance``,
then ``value * (1 + noise * z)``. So the readings are the Python loop's floats
(tested). A population's arrays (``Arena.floor_reflectance``, the same
comparisons elementwise) go through the same loop, robot by robot. An arena
whose class has its own reflectance keeps the Python loop or the arrays. The
normal draws stay numpy's, from the sensor's stream.
"""

from __future__ import annotations

import numpy as np

enabled = True
"""Whether ``FloorSensors.readings`` uses the compiled loop; benchmarks turn it off."""

_compiled = False


def _readings(x: float, y: float, c: float, s: float, offsets: np.ndarray, black: float, span: float,
              lines: bool, line_width_m: float, length_m: float, width_m: float, draws: np.ndarray,
              relative_noise: float, noisy: bool) -> np.ndarray:
    out = np.empty(offsets.shape[0])
    w = line_width_m
    for i in range(offsets.shape[0]):
        ox, oy = offsets[i, 0], offsets[i, 1]
        px, py = x + c * ox - s * oy, y + s * ox + c * oy
        reflectance = 1.0
        if lines:
            outer = -w < px < length_m + w and -w < py < width_m + w
            inner = 0 <= px <= length_m and 0 <= py <= width_m
            reflectance = 0.0 if outer and not inner else 1.0
        value = black + span * reflectance
        if noisy:
            value = value * (1.0 + relative_noise * draws[i])
        out[i] = value
    return out


def _readings_many(x: np.ndarray, y: np.ndarray, c: np.ndarray, s: np.ndarray, offsets: np.ndarray, black: float,
                   span: float, lines: bool, line_width_m: float, length_m: float, width_m: float,
                   draws: np.ndarray, relative_noise: float, noisy: bool) -> np.ndarray:
    out = np.empty((x.shape[0], offsets.shape[0]))
    for i in range(x.shape[0]):
        out[i] = _readings(x[i], y[i], c[i], s[i], offsets, black, span, lines, line_width_m, length_m, width_m,
                           draws[i], relative_noise, noisy)
    return out


def _compile() -> None:
    global _readings, _readings_many, _compiled
    from numba import njit

    _readings = njit(cache=True)(_readings)  # first: _readings_many calls it by its global name
    _readings_many = njit(cache=True)(_readings_many)
    _compiled = True


def readings(x: float, y: float, c: float, s: float, offsets: np.ndarray, black: float, span: float,
             floor: tuple[bool, float, float, float], draws: np.ndarray, relative_noise: float,
             noisy: bool) -> np.ndarray:
    """The readings of sensors at ``offsets`` (sensor frame, m) of a robot at ``(x, y)`` heading (cos, sin)
    ``(c, s)``; ``floor``: the arena's (lines, line width, length, width)."""
    if not _compiled:
        _compile()
    return _readings(x, y, c, s, offsets, black, span, *floor, draws, relative_noise, noisy)


def readings_many(x: np.ndarray, y: np.ndarray, c: np.ndarray, s: np.ndarray, offsets: np.ndarray, black: float,
                  span: float, floor: tuple[bool, float, float, float], draws: np.ndarray, relative_noise: float,
                  noisy: bool) -> np.ndarray:
    """``readings`` for many robots at once (a population): (robots, sensors), ``draws`` of that shape."""
    if not _compiled:
        _compile()
    return _readings_many(x, y, c, s, offsets, black, span, *floor, draws, relative_noise, noisy)


def warm() -> None:
    """Compile, or load from the cache, now rather than at the first tick."""
    readings(0.1, 0.1, 1.0, 0.0, np.zeros((2, 2)), 300.0, 700.0, (True, 0.02, 1.0, 1.0), np.zeros(2), 0.1, True)
    poses = np.ones((2, 3))  # a population passes x and y as columns of its poses, cos and sin as arrays
    readings_many(poses[:, 0], poses[:, 1], np.ones(2), np.zeros(2), np.zeros((2, 2)), 300.0, 700.0,
                  (True, 0.02, 1.0, 1.0), np.zeros((2, 2)), 0.1, True)
