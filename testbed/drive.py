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

import numpy as np
import pymunk

from testbed.arena import add_floor_friction
from testbed.platforms import Platform


class DriveTable:
    """Wheel commands, wheel angles and drive constants of every robot in a world, one row each."""

    def __init__(self) -> None:
        self.wheels_rad_s = np.zeros((0, 2))
        self.wheel_angle_rad = np.zeros((0, 2))
        self.enabled = np.zeros(0, bool)
        self.wheel_radius_m = np.zeros(0)
        self.axle_m = np.zeros(0)
        self.max_wheel_speed_rad_s = np.zeros(0)

    def __len__(self) -> int:
        return len(self.enabled)

    def add(self, platform: Platform) -> int:
        spec = platform.spec
        self.wheels_rad_s = np.vstack([self.wheels_rad_s, [0.0, 0.0]])
        self.wheel_angle_rad = np.vstack([self.wheel_angle_rad, [0.0, 0.0]])
        self.enabled = np.append(self.enabled, True)
        self.wheel_radius_m = np.append(self.wheel_radius_m, spec.wheel_radius_m)
        self.axle_m = np.append(self.axle_m, spec.axle_m)
        self.max_wheel_speed_rad_s = np.append(self.max_wheel_speed_rad_s, spec.max_wheel_speed_rad_s)
        return len(self) - 1

    def command_all(self, wheels_rad_s: np.ndarray) -> None:
        """Every robot's wheel speeds at once (the population interface), clipped to each platform's limit."""
        limit = self.max_wheel_speed_rad_s[:, None]
        self.wheels_rad_s = np.minimum(np.maximum(np.asarray(wheels_rad_s, float), -limit), limit)

    def control_velocities(self, angles_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The control bodies' (vx, vy, angular velocity) for the coming step, from the bodies' headings."""
        wheels = np.where(self.enabled[:, None], self.wheels_rad_s, 0.0)
        left, right = wheels[:, 0], wheels[:, 1]
        speed = self.wheel_radius_m * (left + right) / 2
        return speed * np.cos(angles_rad), speed * np.sin(angles_rad), self.wheel_radius_m * (right - left) / self.axle_m

    def turn(self, dt_s: float) -> None:
        """Turn the wheels through one step (encoders count this, slipping or not)."""
        self.wheel_angle_rad += np.where(self.enabled[:, None], self.wheels_rad_s, 0.0) * dt_s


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
