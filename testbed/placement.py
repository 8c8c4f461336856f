"""Random placement of robots without overlap: a shuffled, jittered grid.

Rejection sampling can fail on a crowded table even when the robots fit; a
grid of cells one body (plus clearance) wide always succeeds when the count
fits, and says so exactly when it does not.
"""

from __future__ import annotations

import math

import numpy as np


def grid_shape(bounds_m: tuple[float, float, float, float], radius_m: float,
               clearance_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The cells' x and y centres: cell k is (xs[k % len(xs)], ys[k // len(xs)]), one robot each."""
    x0, y0, x1, y1 = bounds_m
    pitch = 2 * radius_m + clearance_m
    nx = max(int((x1 - x0 - 2 * radius_m) // pitch) + 1, 0) if x1 - x0 >= 2 * radius_m else 0
    ny = max(int((y1 - y0 - 2 * radius_m) // pitch) + 1, 0) if y1 - y0 >= 2 * radius_m else 0
    return x0 + radius_m + pitch * np.arange(nx), y0 + radius_m + pitch * np.arange(ny)


def capacity(bounds_m: tuple[float, float, float, float], radius_m: float, clearance_m: float = 0.01) -> int:
    xs, ys = grid_shape(bounds_m, radius_m, clearance_m)
    return len(xs) * len(ys)


def random_poses(n: int, bounds_m: tuple[float, float, float, float], radius_m: float, rng: np.random.Generator,
                 clearance_m: float = 0.01) -> list[tuple[float, float, float]]:
    """``n`` non-overlapping poses with uniformly random headings."""
    xs, ys = grid_shape(bounds_m, radius_m, clearance_m)
    cells = len(xs) * len(ys)  # a field of 10,000 robots has 30 million cells: index them, do not list them
    if n > cells:
        raise ValueError(f"{n} robots of radius {radius_m} m do not fit; at most {cells}")
    picked = rng.permutation(cells)[:n]
    chosen = np.column_stack([xs[picked % len(xs)], ys[picked // len(xs)]])
    x0, y0, x1, y1 = bounds_m
    slack = clearance_m / 2
    poses = []
    for x, y in chosen:
        jx, jy = rng.uniform(-slack, slack, 2)
        poses.append((float(np.clip(x + jx, x0 + radius_m, x1 - radius_m)),
                      float(np.clip(y + jy, y0 + radius_m, y1 - radius_m)),
                      float(rng.uniform(-math.pi, math.pi))))
    return poses
