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

Two models of the same traction limit (``DRIVE_MODELS``):
- ``joint`` (the default): the constraint above, solved by Chipmunk with the
  contacts. Two joints per robot are most of the solver's work: at 10,000
  e-pucks a physics step took 14.6 ms with them (batched) and 3.0 ms
  without (one run of bench/scale.py, which prints the ratio).
- ``explicit``: before each step a force and a torque, capped at the
  traction limit, are applied that would bring the body's velocity to the
  commanded one within the step (``traction_forces``); Chipmunk adds them to
  the velocity before it solves the contacts, as it does the joints' impulses.
  Unobstructed the robot moves exactly as commanded, a step later, like the
  joints when they converge; against an obstacle the wheels push with the
  same capped force, but the force is fixed before the solver runs instead
  of being solved with the contacts, so a shoved robot resists a little
  less smoothly. Used by the scale scenario; every seed scenario keeps
  ``joint``, so their results are unchanged.
"""

from __future__ import annotations

from typing import ClassVar, Literal, NamedTuple

import numpy as np
import pymunk

from testbed.arena import add_floor_friction
from testbed.platforms import Platform

DriveModel = Literal["joint", "explicit"]
DRIVE_MODELS: tuple[DriveModel, ...] = ("joint", "explicit")


class DriveArrays(NamedTuple):
    """A ``DriveTable``'s views of the rows in use, as the compiled steps take them."""

    wheels_rad_s: np.ndarray
    enabled: np.ndarray
    wheel_radius_m: np.ndarray
    axle_m: np.ndarray
    wheel_angle_rad: np.ndarray
    traction_m_s2: np.ndarray
    traction_rad_s2: np.ndarray
    mass_kg: np.ndarray
    moment_kg_m2: np.ndarray
    max_wheel_speed_rad_s: np.ndarray


class DriveTable:
    """Wheel commands, wheel angles and drive constants of every robot in a world, one row each.

    The arrays grow by doubling, so adding N robots costs O(N); the public names are views of the rows in use.
    """

    FIELDS: ClassVar[dict[str, int]] = {  # name: columns (0 for a vector)
        "wheels_rad_s": 2, "wheel_angle_rad": 2, "enabled": 0, "wheel_radius_m": 0, "axle_m": 0,
        "max_wheel_speed_rad_s": 0, "traction_m_s2": 0, "traction_rad_s2": 0,
        "mass_kg": 0, "moment_kg_m2": 0}

    def __init__(self) -> None:
        self.count = 0
        self._views: DriveArrays | None = None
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
    traction_m_s2 = property(lambda self: self._view("traction_m_s2"), doc="traction force / mass")
    traction_rad_s2 = property(lambda self: self._view("traction_rad_s2"), doc="traction torque / moment")
    mass_kg = property(lambda self: self._view("mass_kg"))
    moment_kg_m2 = property(lambda self: self._view("moment_kg_m2"))

    def add(self, platform: Platform) -> int:
        if self.count == len(self._rows["enabled"]):
            self._rows = {k: np.concatenate([v, np.zeros_like(v)]) for k, v in self._rows.items()}
        spec, i = platform.spec, self.count
        self.count += 1
        self._views = None
        self.enabled[i] = True
        self.wheel_radius_m[i], self.axle_m[i] = spec.wheel_radius_m, spec.axle_m
        self.max_wheel_speed_rad_s[i] = spec.max_wheel_speed_rad_s
        force = platform.drive_force_n
        moment = pymunk.moment_for_circle(platform.mass_kg, 0, platform.radius_m)
        self.traction_m_s2[i] = force / platform.mass_kg
        self.traction_rad_s2[i] = force * spec.axle_m / 2 / moment
        self.mass_kg[i], self.moment_kg_m2[i] = platform.mass_kg, moment
        return i

    def control_velocities(self, angles_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The control bodies' (vx, vy, angular velocity) for the coming step, from the bodies' headings."""
        wheels = np.where(self.enabled[:, None], self.wheels_rad_s, 0.0)
        left, right = wheels[:, 0], wheels[:, 1]
        speed = self.wheel_radius_m * (left + right) / 2
        angular = self.wheel_radius_m * (right - left) / self.axle_m
        return speed * np.cos(angles_rad), speed * np.sin(angles_rad), angular

    def traction_forces(self, angles_rad: np.ndarray, velocities: np.ndarray, angular_rad_s: np.ndarray,
                        dt_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Force (x, y) and torque that take each body towards its commanded velocity, capped at traction."""
        vx, vy, w = self.control_velocities(angles_rad)
        dvx, dvy = vx - velocities[:, 0], vy - velocities[:, 1]
        dv = np.hypot(dvx, dvy)
        cap = self.traction_m_s2 * dt_s
        scale = np.where(dv > cap, cap / np.maximum(dv, 1e-300), 1.0) * self.mass_kg / dt_s
        w_cap = self.traction_rad_s2 * dt_s
        return dvx * scale, dvy * scale, np.clip(w - angular_rad_s, -w_cap, w_cap) * self.moment_kg_m2 / dt_s

    def arrays(self) -> DriveArrays:
        """The views, kept until a robot is added: the compiled steps (``drive_compiled``) and each tick's
        command ask for them, and ten properties cost as much as a step."""
        if self._views is None:
            self._views = DriveArrays(*(self._view(name) for name in DriveArrays._fields))
        return self._views

    def turn(self, dt_s: float) -> None:
        """Turn the wheels through one step (encoders count this, slipping or not)."""
        a = self.arrays()
        a.wheel_angle_rad[:] += np.where(a.enabled[:, None], a.wheels_rad_s, 0.0) * dt_s


class DifferentialDrive:
    """One robot's row of a ``DriveTable``, and its control body in the space."""

    def __init__(self, space: pymunk.Space, body: pymunk.Body, platform: Platform, table: DriveTable,
                 model: DriveModel = "joint") -> None:
        self.body, self.platform, self.table = body, platform, table
        self.index = table.add(platform)
        self.limit_rad_s = platform.spec.max_wheel_speed_rad_s
        force = platform.drive_force_n
        self.control: pymunk.Body | None = None  # the explicit model has no control body
        if model == "joint":
            self.control, _, _ = add_floor_friction(space, body, force, force * platform.spec.axle_m / 2)

    def command(self, left_rad_s: float, right_rad_s: float) -> None:
        """Each speed clamped to the platform's limit (what ``min(max(v, -limit), limit)`` gives, NaN included),
        written element by element: a tuple assigned to the row cost three times as much, at every tick."""
        limit, left, right = self.limit_rad_s, float(left_rad_s), float(right_rad_s)
        wheels, i = self.table.arrays().wheels_rad_s, self.index
        wheels[i, 0] = -limit if left < -limit else limit if left > limit else left
        wheels[i, 1] = -limit if right < -limit else limit if right > limit else right

    @property
    def wheels_rad_s(self) -> tuple[float, float]:
        left, right = self.table.wheels_rad_s[self.index]
        return float(left), float(right)

    @property
    def wheel_angle_rad(self) -> np.ndarray:
        return self.table.wheel_angle_rad[self.index]

    def wheel_angles_rad(self) -> list[float]:
        """``wheel_angle_rad`` as two floats (what the encoders read at every tick)."""
        return self.table.arrays().wheel_angle_rad[self.index].tolist()

    @property
    def enabled(self) -> bool:
        return bool(self.table.enabled[self.index])

    @enabled.setter
    def enabled(self, value: bool) -> None:
        self.table.enabled[self.index] = value
