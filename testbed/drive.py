"""Traction-limited differential drive.

The wheels' commanded speeds set the velocity of a kinematic control body;
a pivot and a gear joint whose forces are capped at the traction limit
(mu * m * g, and that force times half the axle as torque) drag the robot
after it. Unobstructed, the robot moves exactly as the wheels command; pushed
against a wall or another robot it stops or is shoved, while the wheels keep
turning: the encoders count wheel rotation, not body motion (wheel slip).

Simplifications: motors reach the commanded speed within one physics step
(the e-puck's steppers nearly do; Chipmunk integrates positions before it
solves velocities, so a command shows in the pose one step later); lateral and longitudinal traction share one limit; no
wheel-floor contact geometry.

Every robot's wheel state lives in one ``DriveTable`` of arrays, so the
physics step commands all drives with a few numpy operations (the same
arithmetic, element by element, as one robot at a time); ``DifferentialDrive``
is one robot's view of its row.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import pymunk

from testbed.arena import add_floor_friction
from testbed.platforms import Platform


class DriveTable:
    """Wheel commands, wheel angles and drive constants of every robot in a world, one row each.

    The arrays grow by doubling, so adding N robots costs O(N); the public names are views of the rows in use.
    """

    FIELDS: ClassVar[dict[str, int]] = {  # name: columns (0 for a vector)
        "wheels_rad_s": 2, "wheel_angle_rad": 2, "enabled": 0, "wheel_radius_m": 0, "axle_m": 0,
        "max_wheel_speed_rad_s": 0}

    def __init__(self) -> None:
        self.count = 0
        self._rows = {name: np.zeros((8, width) if width else 8, bool if name == "enabled" else float)
                      for name, width in self.FIELDS.items()}

    def __len__(self) -> int:
        return self.count

    def _view(self, name: str) -> np.ndarray:
        return self._rows[name][:self.count]

    wheels_rad_s = property(lambda self: self._view("wheels_rad_s"), doc="(robots, 2) commanded, rad/s")
    wheel_angle_rad = property(lambda self: self._view("wheel_angle_rad"), doc="(robots, 2) turned so far")
    enabled = property(lambda self: self._view("enabled"), doc="False for a dead robot")
    wheel_radius_m = property(lambda self: self._view("wheel_radius_m"))
    axle_m = property(lambda self: self._view("axle_m"))
    max_wheel_speed_rad_s = property(lambda self: self._view("max_wheel_speed_rad_s"))

    def add(self, platform: Platform) -> int:
        if self.count == len(self._rows["enabled"]):
            self._rows = {k: np.concatenate([v, np.zeros_like(v)]) for k, v in self._rows.items()}
        spec, i = platform.spec, self.count
        self.count += 1
        self.enabled[i] = True
        self.wheel_radius_m[i], self.axle_m[i] = spec.wheel_radius_m, spec.axle_m
        self.max_wheel_speed_rad_s[i] = spec.max_wheel_speed_rad_s
        return i

    def control_velocities(self, angles_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The control bodies' (vx, vy, angular velocity) for the coming step, from the bodies' headings."""
        wheels = np.where(self.enabled[:, None], self.wheels_rad_s, 0.0)
        left, right = wheels[:, 0], wheels[:, 1]
        speed = self.wheel_radius_m * (left + right) / 2
        angular = self.wheel_radius_m * (right - left) / self.axle_m
        return speed * np.cos(angles_rad), speed * np.sin(angles_rad), angular

    def turn(self, dt_s: float) -> None:
        """Turn the wheels through one step (encoders count this, slipping or not)."""
        self.wheel_angle_rad[:] += np.where(self.enabled[:, None], self.wheels_rad_s, 0.0) * dt_s


class DifferentialDrive:
    """One robot's row of a ``DriveTable``, and its control body in the space."""

    def __init__(self, space: pymunk.Space, body: pymunk.Body, platform: Platform, table: DriveTable) -> None:
        self.body, self.platform, self.table = body, platform, table
        self.index = table.add(platform)
        force = platform.drive_force_n
        self.control, _, _ = add_floor_friction(space, body, force, force * platform.spec.axle_m / 2)

    def command(self, left_rad_s: float, right_rad_s: float) -> None:
        limit = self.platform.spec.max_wheel_speed_rad_s
        self.table.wheels_rad_s[self.index] = (min(max(float(left_rad_s), -limit), limit),
                                               min(max(float(right_rad_s), -limit), limit))

    @property
    def wheels_rad_s(self) -> tuple[float, float]:
        left, right = self.table.wheels_rad_s[self.index]
        return float(left), float(right)

    @property
    def wheel_angle_rad(self) -> np.ndarray:
        return self.table.wheel_angle_rad[self.index]

    @property
    def enabled(self) -> bool:
        return bool(self.table.enabled[self.index])

    @enabled.setter
    def enabled(self, value: bool) -> None:
        self.table.enabled[self.index] = value
