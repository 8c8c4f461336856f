"""Onboard sensors: IR proximity, floor (ground) sensors, wheel encoders.

Each sensor set draws from its own random stream, so turning one sensor's
noise off or changing its parameters never shifts another's draws.

Simplifications, next to the models they concern:
- Proximity: one ray per sensor (Webots' default ``numberOfRays 1``), the
  reading from the platform's distance lookup table with Gaussian noise
  relative to the reading (Webots' convention). Every surface reflects IR
  alike (no colour or material dependence), no ambient light, no crosstalk
  between robots' emitters.
- Floor: a point sample of the floor's reflectance under each sensor, mapped
  linearly between the platform's black and white readings, relative noise.
- Range and bearing: every robot whose centre is within the sensor radius,
  with its id (as the e-puck's range-and-bearing board reports), Gaussian
  noise on range and bearing; no occlusion, no message loss.
- Encoders: the count follows the commanded wheel rotation (stepper motors
  count steps, slipping or not), plus slip noise whose variance grows with
  the distance rolled.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk

from testbed.arena import Arena
from testbed.platforms import Platform


class ProximitySensors:
    def __init__(self, platform: Platform, rng: np.random.Generator, noise: bool = True) -> None:
        self.platform, self.rng, self.noise = platform, rng, noise
        self.range_m = platform.proximity_table[-1][0]
        self.offsets = platform.proximity_positions_m
        self.angles = platform.spec.proximity_angles_rad

    def distances_m(self, space: pymunk.Space, body: pymunk.Body, query: pymunk.ShapeFilter) -> np.ndarray:
        """Distance to the first surface along each sensor's ray (inf beyond range)."""
        x, y, heading = body.position.x, body.position.y, body.angle
        c, s = math.cos(heading), math.sin(heading)
        out = np.full(len(self.offsets), np.inf)
        for i, ((ox, oy), a) in enumerate(zip(self.offsets, self.angles, strict=True)):
            start = (x + c * ox - s * oy, y + s * ox + c * oy)
            end = (start[0] + self.range_m * math.cos(heading + a), start[1] + self.range_m * math.sin(heading + a))
            hit = space.segment_query_first(start, end, 0.0, query)
            if hit is not None:
                out[i] = hit.alpha * self.range_m
        return out

    def readings(self, distances_m: np.ndarray) -> np.ndarray:
        d = np.minimum(distances_m, self.range_m)
        value = self.platform.proximity_reading(d)
        if self.noise:
            value = value * (1.0 + self.platform.proximity_noise(d) * self.rng.standard_normal(len(d)))
        return value


class FloorSensors:
    def __init__(self, platform: Platform, rng: np.random.Generator, noise: bool = True) -> None:
        self.platform, self.rng, self.noise = platform, rng, noise
        self.offsets = np.asarray(platform.floor_positions_m, float).reshape(-1, 2)

    def readings(self, arena: Arena, x: float, y: float, heading: float) -> np.ndarray:
        if len(self.offsets) == 0:
            return np.zeros(0)
        c, s = math.cos(heading), math.sin(heading)
        px = x + c * self.offsets[:, 0] - s * self.offsets[:, 1]
        py = y + s * self.offsets[:, 0] + c * self.offsets[:, 1]
        p = self.platform
        value = p.floor_black + (p.floor_white - p.floor_black) * arena.floor_reflectance(px, py)
        if self.noise:
            value = value * (1.0 + p.floor_relative_noise * self.rng.standard_normal(len(value)))
        return value


class WheelEncoders:
    def __init__(self, platform: Platform, rng: np.random.Generator, noise: bool = True) -> None:
        self.platform, self.rng, self.noise = platform, rng, noise
        self.steps_per_rad = platform.spec.steps_per_revolution / math.tau
        self.last_true = np.zeros(2)
        self.slip = np.zeros(2)

    def counts(self, wheel_angle_rad: list[float]) -> tuple[int, int]:
        true = np.asarray(wheel_angle_rad) * self.steps_per_rad
        if self.noise:
            moved = np.abs(true - self.last_true)
            self.slip += np.sqrt(self.platform.encoder_noise_steps2_per_step * moved) * self.rng.standard_normal(2)
        self.last_true = true
        left, right = np.floor(true + self.slip)
        return int(left), int(right)


class RangeBearingSensor:
    def __init__(self, radius_m: float, rng: np.random.Generator, range_sigma_m: float = 0.0,
                 bearing_sigma_rad: float = 0.0) -> None:
        self.radius_m, self.rng = radius_m, rng
        self.range_sigma_m, self.bearing_sigma_rad = range_sigma_m, bearing_sigma_rad

    def read(self, poses: np.ndarray, robot_id: int) -> tuple[tuple[int, float, float], ...]:
        """(id, range_m, bearing_rad) of every other robot within the radius, from (N, 3) poses."""
        x, y, heading = poses[robot_id]
        dx, dy = poses[:, 0] - x, poses[:, 1] - y
        distance = np.hypot(dx, dy)
        seen = np.flatnonzero((distance <= self.radius_m) & (np.arange(len(poses)) != robot_id))
        bearing = np.arctan2(dy[seen], dx[seen]) - heading
        r = distance[seen] + self.range_sigma_m * self.rng.standard_normal(len(seen))
        b = bearing + self.bearing_sigma_rad * self.rng.standard_normal(len(seen))
        return tuple((int(i), float(ri), float(math.remainder(bi, math.tau))) for i, ri, bi in zip(seen, r, b,
                                                                                                  strict=True))
