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

from testbed import floor_compiled, proximity_compiled
from testbed.arena import Arena
from testbed.platforms import Platform
from testbed.rng import NormalDraws


class ProximitySensors:
    def __init__(self, platform: Platform, rng: np.random.Generator, noise: bool = True) -> None:
        self.platform, self.rng, self.noise = platform, rng, noise
        self.draws = NormalDraws(rng)
        self.range_m = platform.proximity_table[-1][0]
        self.offsets = platform.proximity_positions_m
        self.angles = platform.spec.proximity_angles_rad
        self.offsets_array = np.array(self.offsets, float).reshape(-1, 2)
        self.angles_array = np.array(self.angles, float).reshape(-1)
        table = np.asarray(platform.proximity_table, float).reshape(-1, 3)
        self.table_columns = tuple(np.ascontiguousarray(table[:, k]) for k in range(3))
        self._no_draws = np.zeros(len(self.angles))

    def distances_m(self, space: pymunk.Space, body: pymunk.Body, query: pymunk.ShapeFilter,
                    bounding_box_first: bool = True) -> np.ndarray:
        """Distance to the first surface along each sensor's ray (inf beyond range).

        ``bounding_box_first``: one query for the shapes whose bounding box meets the box around all
        rays, and the rays cast only if there is one. A ray can hit only a shape whose box it meets
        (Chipmunk's own segment query tests the same boxes first), so the answer is the same as casting
        every ray (tested); most sweeps of a robot in the open cost one query instead of eight."""
        x, y, heading = body.position.x, body.position.y, body.angle
        c, s = math.cos(heading), math.sin(heading)
        rays = []
        for (ox, oy), a in zip(self.offsets, self.angles, strict=True):
            start = (x + c * ox - s * oy, y + s * ox + c * oy)
            rays.append((start, (start[0] + self.range_m * math.cos(heading + a),
                                 start[1] + self.range_m * math.sin(heading + a))))
        out = np.full(len(rays), np.inf)
        if bounding_box_first and rays:
            xs = [p[0] for ray in rays for p in ray]
            ys = [p[1] for ray in rays for p in ray]
            if not space.bb_query(pymunk.BB(min(xs), min(ys), max(xs), max(ys)), query):
                return out
        for i, (start, end) in enumerate(rays):
            hit = space.segment_query_first(start, end, 0.0, query)
            if hit is not None:
                out[i] = hit.alpha * self.range_m
        return out

    def readings(self, distances_m: np.ndarray) -> np.ndarray:
        """The platform's table at each distance, with relative noise (``proximity_compiled``: the same floats
        in one compiled loop, for one robot's few sensors)."""
        if proximity_compiled.enabled and len(distances_m) == len(self._no_draws):
            draws = self.draws.take(len(distances_m)) if self.noise else self._no_draws
            return proximity_compiled.readings(distances_m, self.range_m, self.table_columns, draws, self.noise)
        d = np.minimum(distances_m, self.range_m)
        value = self.platform.proximity_reading(d)
        if self.noise:
            value = value * (1.0 + self.platform.proximity_noise(d) * self.draws.take(len(d)))
        return value


class FloorSensors:
    def __init__(self, platform: Platform, rng: np.random.Generator, noise: bool = True) -> None:
        self.platform, self.rng, self.noise = platform, rng, noise
        self.draws = NormalDraws(rng)
        self.offsets = [(float(ox), float(oy)) for ox, oy in platform.floor_positions_m]
        self.offsets_array = np.array(self.offsets, float).reshape(-1, 2)
        self._no_draws = np.zeros(len(self.offsets))

    def readings(self, arena: Arena, x: float, y: float, heading: float) -> list[float]:
        """In plain floats, one point at a time (the same IEEE operations as the population's arrays;
        ``floor_compiled``: the same floats in one compiled loop, on an arena with the plain floor)."""
        if not self.offsets:
            return []
        c, s = math.cos(heading), math.sin(heading)
        p = self.platform
        if floor_compiled.enabled and type(arena).reflectance_at is Arena.reflectance_at:
            draws = self.draws.take(len(self.offsets)) if self.noise else self._no_draws
            floor = (bool(arena.lines), arena.line_width_m, *arena.area_m)
            return floor_compiled.readings(x, y, c, s, self.offsets_array, p.floor_black,
                                           p.floor_white - p.floor_black, floor, draws, p.floor_relative_noise,
                                           self.noise).tolist()
        black, span, reflectance = p.floor_black, p.floor_white - p.floor_black, arena.reflectance_at
        values = [black + span * reflectance(x + c * ox - s * oy, y + s * ox + c * oy) for ox, oy in self.offsets]
        if self.noise:
            k, draws = p.floor_relative_noise, self.draws.take(len(values)).tolist()
            values = [v * (1.0 + k * d) for v, d in zip(values, draws, strict=True)]
        return values


class WheelEncoders:
    def __init__(self, platform: Platform, rng: np.random.Generator, noise: bool = True) -> None:
        self.platform, self.rng, self.noise = platform, rng, noise
        self.draws = NormalDraws(rng)
        self.steps_per_rad = platform.spec.steps_per_revolution / math.tau
        self.state = np.zeros(4)
        """Each wheel's last true rotation, then each wheel's slip (steps): one array, which the robot's
        compiled sensing (``sensing_compiled``) updates in place as this method does."""

    def counts(self, wheel_angle_rad: list[float] | np.ndarray) -> tuple[int, int]:
        """Steps counted by each wheel, in plain floats (two wheels: numpy's call overhead is the cost)."""
        left, right = wheel_angle_rad
        left, right = float(left) * self.steps_per_rad, float(right) * self.steps_per_rad
        last_left, last_right, slip_left, slip_right = self.state.tolist()
        if self.noise:
            k = self.platform.encoder_noise_steps2_per_step
            draw_left, draw_right = self.draws.take(2).tolist()
            slip_left = slip_left + math.sqrt(k * abs(left - last_left)) * draw_left
            slip_right = slip_right + math.sqrt(k * abs(right - last_right)) * draw_right
        self.state[:] = (left, right, slip_left, slip_right)
        return math.floor(left + slip_left), math.floor(right + slip_right)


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
