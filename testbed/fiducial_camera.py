"""Seed 004's marker detection on the leader's rear camera: id, distance and orientation of a simple robot.

The paper's cylindrical marker (48 cm tall, START, ID, orientation and END
stripes) is decoded from a 160 x 120 image. Its measured behaviour is the
model: when the marker is found the distance is off by about 6 cm on
average (Gaussian, sigma 0.075 m gives a mean absolute error of 6 cm), and
detection is reliable up to about 2.1 m and falls off quickly beyond
(Sec. VII-C, Fig. 5): probability ``p_near`` up to ``reliable_m``, then a
Gaussian fall with ``falloff_m``. The camera faces backwards (it is
mounted to the rear so the leader can drive forward while assisting) on a
pan-tilt unit (``testbed.pan_tilt``): it sees ``field_deg`` (the camera's
own 48.8 degrees) around where the unit points, so a leader that loses a
marker has to pan to find it again, as the paper's did. With ``pan_rad``
None the model before: ``field_deg`` (200) behind the robot at once, as if
panning took no time. A marker is seen only with a clear line of sight (no
wall between camera and marker). Bearing and orientation errors are
approximate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymunk

from testbed.arena import WALL


@dataclass(frozen=True)
class FiducialCamera:
    reliable_m: float = 2.1
    falloff_m: float = 0.2
    p_near: float = 0.98
    min_m: float = 0.5
    """Closer than this the marker does not fit the image (the paper tests from 0.5 m)."""
    field_deg: float = 200.0
    distance_sigma_m: float = 0.075
    bearing_sigma_rad: float = math.radians(2.0)
    orientation_sigma_rad: float = math.radians(8.0)

    def detection_probability(self, distance_m: float) -> float:
        if distance_m < self.min_m:
            return 0.0
        if distance_m <= self.reliable_m:
            return self.p_near
        return self.p_near * math.exp(-((distance_m - self.reliable_m) / self.falloff_m) ** 2)

    def detect(self, space: pymunk.Space, pose: tuple[float, float, float],
               targets: dict[int, tuple[float, float, float]], query: pymunk.ShapeFilter,
               rng: np.random.Generator, pan_rad: float = 0.0) -> tuple[tuple[int, float, float, float], ...]:
        """(id, distance, bearing from the leader's heading, target heading relative to the line of sight),
        for the markers within ``field_deg`` of the camera's axis: straight back, turned by ``pan_rad``."""
        x, y, heading = pose
        found = []
        for marker_id, (tx, ty, th) in sorted(targets.items()):
            d = math.hypot(tx - x, ty - y)
            bearing = math.remainder(math.atan2(ty - y, tx - x) - heading, math.tau)
            if abs(math.remainder(bearing - math.pi - pan_rad, math.tau)) > math.radians(self.field_deg) / 2:
                continue
            draw = rng.random()
            if draw >= self.detection_probability(d) or self._blocked(space, (x, y), (tx, ty), query):
                continue
            sight = math.atan2(ty - y, tx - x)
            found.append((marker_id, d + self.distance_sigma_m * rng.standard_normal(),
                          bearing + self.bearing_sigma_rad * rng.standard_normal(),
                          math.remainder(th - sight + self.orientation_sigma_rad * rng.standard_normal(), math.tau)))
        return tuple(found)

    @staticmethod
    def _blocked(space: pymunk.Space, a, b, query: pymunk.ShapeFilter) -> bool:
        return any(hit.shape.collision_type == WALL for hit in space.segment_query(a, b, 0.0, query))
