"""Seed 001's labelling pipeline: onboard camera frames paired with motion-capture records.

1. Pair each frame with the temporally closest MoCap record in which the
   focal robot and its neighbours are tracked; keep the pair only if the
   timestamps differ by less than ``window_s`` (5 ms, half the 100 Hz
   MoCap period).
2. Transform the neighbours into the focal robot's frame (x forward, y
   left) from its tracked position and heading.
3. A neighbour is visible if its bearing from the camera lies within the
   field of view and no nearer neighbour lies within ``occlusion_deg``
   (5 degrees) of that bearing; the nearer one stays visible.
4. Sort the visible neighbours by distance; keep at most ``max_neighbours``
   (4).

Pure numpy over recorded data: it labels simulated or real recordings alike.
It is the scenario's (``runs.scenarios.autopercep``) analysis, not tracker
code, so it lives beside it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from testbed.geometry import to_robot_frame


@dataclass(frozen=True)
class LabelConfig:
    window_s: float = 0.005
    hfov_deg: float = 70.0
    occlusion_deg: float = 5.0
    max_neighbours: int = 4
    camera_offset_m: float = 0.1
    """Lens ahead of the robot's centre: bearings are taken from the lens, positions from the centre."""


def nearest_records(frame_times_s: np.ndarray, record_times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index of the closest record (sorted times) for each frame, and the absolute mismatch."""
    record_times_s = np.asarray(record_times_s, float)
    frame_times_s = np.asarray(frame_times_s, float)
    right = np.clip(np.searchsorted(record_times_s, frame_times_s), 1, len(record_times_s) - 1)
    left = right - 1
    take_left = np.abs(frame_times_s - record_times_s[left]) <= np.abs(record_times_s[right] - frame_times_s)
    index = np.where(take_left, left, right)
    return index, np.abs(frame_times_s - record_times_s[index])


def visible(relative: np.ndarray, config: LabelConfig) -> np.ndarray:
    """Boolean mask over neighbours (robot-frame positions): in the field of view and not occluded."""
    relative = np.asarray(relative, float).reshape(-1, 2)
    lens_x = relative[:, 0] - config.camera_offset_m
    bearing = np.degrees(np.arctan2(relative[:, 1], lens_x))
    distance = np.hypot(lens_x, relative[:, 1])
    in_view = (np.abs(bearing) <= config.hfov_deg / 2) & (lens_x > 0)
    keep = in_view.copy()
    for i in np.flatnonzero(in_view):
        nearer = in_view & (distance < distance[i])
        if np.any(nearer & (np.abs(bearing - bearing[i]) < config.occlusion_deg)):
            keep[i] = False
    return keep


def label(pose: np.ndarray, neighbours: np.ndarray, ids: np.ndarray, config: LabelConfig) -> list[tuple]:
    """The visible neighbours as (id, x_m, y_m, distance_m), nearest first, at most ``max_neighbours``."""
    relative = to_robot_frame(pose, neighbours)
    mask = visible(relative, config)
    distance = np.hypot(relative[:, 0], relative[:, 1])
    order = [i for i in np.argsort(distance, kind="stable") if mask[i]][:config.max_neighbours]
    return [(int(ids[i]), float(relative[i, 0]), float(relative[i, 1]), float(distance[i])) for i in order]


def label_columns(max_neighbours: int) -> tuple[str, ...]:
    """Columns of a labels CSV: one row per kept frame, neighbour slots padded with exist = 0."""
    slots = tuple(f"n{k}_{c}" for k in range(max_neighbours) for c in ("id", "x_m", "y_m", "exist"))
    return ("image", "robot", "t_frame_s", "t_mocap_s", "mismatch_ms", "visible", *slots)
