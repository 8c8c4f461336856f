"""Finding neighbour robots in an onboard camera image, with numpy only (it runs on the robot).

Robots are red cylinders (``testbed.onboard_camera``). The detector masks
red pixels, splits the image into runs of columns that contain red (a dark
outline separates overlapping robots), and for each run takes the lowest red
row as the robot's base on the floor: with the lens ``camera_height_m``
above a flat floor, a base ``dv`` rows under the horizon lies at depth
``f * height / dv``. The run's middle column gives the bearing. A partly
occluded robot yields a shortened run, so its bearing is off by up to half
its width: that is the detector's error, not hidden.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CameraModel:
    """What the controller knows of its camera (a calibration)."""

    width_px: int = 640
    height_px: int = 480
    hfov_deg: float = 70.0
    camera_height_m: float = 0.12
    camera_offset_m: float = 0.1
    robot_radius_m: float = 0.125
    min_width_px: int = 3

    @classmethod
    def of(cls, data: dict, controller: str) -> CameraModel:
        """From a controller's ``camera`` table; a key that is not a field is an error naming it."""
        unknown = sorted(set(data) - set(cls.__dataclass_fields__))
        if unknown:
            raise ValueError(f"{controller}: unknown camera parameter(s) {', '.join(unknown)}")
        return cls(**data)

    @property
    def focal_px(self) -> float:
        return (self.width_px / 2) / math.tan(math.radians(self.hfov_deg) / 2)


def red_mask(image: np.ndarray) -> np.ndarray:
    b, g, r = (image[..., k].astype(np.int16) for k in range(3))
    return (r > 140) & (r - g > 80) & (r - b > 80)


def detect(image: np.ndarray, camera: CameraModel) -> list[tuple[float, float]]:
    """Neighbours' centres (x forward, y left, metres) in the robot's frame, nearest first."""
    mask = red_mask(image)
    columns = mask.any(axis=0)
    if not columns.any():
        return []
    edges = np.diff(np.concatenate([[0], columns.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    rows = np.arange(mask.shape[0])[:, None]
    lowest = np.where(mask, rows, -1).max(axis=0)
    f = camera.focal_px
    cx, cy = (camera.width_px - 1) / 2, (camera.height_px - 1) / 2
    found = []
    for a, b in zip(starts, ends, strict=True):
        if b - a < camera.min_width_px:
            continue
        below = lowest[a:b].max() - cy
        if below <= 0.5:
            continue  # base at or above the horizon: too far to range
        near = f * camera.camera_height_m / below
        bearing = math.atan(-((a + b - 1) / 2 - cx) / f)
        d = near / math.cos(bearing) + camera.robot_radius_m
        found.append((camera.camera_offset_m + d * math.cos(bearing), d * math.sin(bearing)))
    return sorted(found, key=lambda p: math.hypot(*p))
