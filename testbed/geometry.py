"""Coordinate frames: world positions seen from a robot (x forward, y left)."""

from __future__ import annotations

import math

import numpy as np


def to_robot_frame(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N, 2) positions of ``points`` (N, >= 2, world) in the frame of ``pose`` (x, y, heading)."""
    x, y, heading = (float(v) for v in pose)
    points = np.atleast_2d(np.asarray(points, float))
    dx, dy = points[:, 0] - x, points[:, 1] - y
    c, s = math.cos(heading), math.sin(heading)
    return np.column_stack([c * dx + s * dy, -s * dx + c * dy])
