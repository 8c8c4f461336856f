"""Wheel encoders' counts (``WheelEncoders.counts``, ``Population.observe``) compiled.

Each tick a robot's encoders turn the wheels' true rotation into steps, add
slip noise whose variance grows with the steps rolled since the last tick
(``slip += sqrt(k * |true - last|) * z``) and count ``floor(true + slip)``.
For one robot that is two numbers in Python, for a population of a few
dozen a handful of numpy calls on two-column arrays: call overhead either
way. This loop does the same operations in the same order, elementwise, so
the counts and the slip are the same floats and integers (tested against
both). The normal draws stay numpy's, from the sensor's stream.
"""

from __future__ import annotations

import math

import numpy as np

enabled = True
"""Whether the encoders use the compiled loop; benchmarks turn it off."""

_compiled = False


def _counts(true_steps: np.ndarray, last_true: np.ndarray, slip: np.ndarray, noise_steps2_per_step: float,
            draws: np.ndarray, noisy: bool, out: np.ndarray) -> None:
    for i in range(true_steps.shape[0]):
        for j in range(true_steps.shape[1]):
            true = true_steps[i, j]
            if noisy:
                slip[i, j] += math.sqrt(noise_steps2_per_step * abs(true - last_true[i, j])) * draws[i, j]
            last_true[i, j] = true
            out[i, j] = math.floor(true + slip[i, j])


def _compile() -> None:
    global _counts, _compiled
    from numba import njit

    _counts = njit(cache=True)(_counts)
    _compiled = True


def counts(true_steps: np.ndarray, last_true: np.ndarray, slip: np.ndarray, noise_steps2_per_step: float,
           draws: np.ndarray, noisy: bool) -> np.ndarray:
    """(robots, wheels) steps counted at the true rotations ``true_steps`` (in steps); ``last_true`` and
    ``slip`` (the same shape) are updated in place; ``draws``: standard normals, unread when not ``noisy``."""
    if not _compiled:
        _compile()
    out = np.empty(true_steps.shape, np.int64)
    _counts(true_steps, last_true, slip, noise_steps2_per_step, draws, noisy, out)
    return out


def warm() -> None:
    """Compile, or load from the cache, now rather than at the first tick."""
    counts(np.ones((1, 2)), np.zeros((1, 2)), np.zeros((1, 2)), 0.1, np.zeros((1, 2)), True)
