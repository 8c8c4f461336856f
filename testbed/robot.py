"""A simulated robot: a disc body, its drive, its sensors and its counters."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pymunk

from agents.api import Action, Observation, RxFrame
from testbed import sensing_compiled
from testbed.arena import ROBOT, Arena
from testbed.drive import DifferentialDrive, DriveModel, DriveTable
from testbed.pan_tilt import PanTiltUnit
from testbed.platforms import Platform
from testbed.rng import Streams
from testbed.segment_query_compiled import RayScene
from testbed.sensors import FloorSensors, ProximitySensors, WheelEncoders


@dataclass
class RobotCounters:
    distance_m: float = 0.0
    robot_collisions: int = 0
    wall_collisions: int = 0
    object_collisions: int = 0
    ticks: int = 0


class Robot:
    def __init__(self, robot_id: int, platform: Platform, space: pymunk.Space, arena: Arena,
                 pose: tuple[float, float, float], streams: Streams, sensor_noise: bool = True,
                 drives: DriveTable | None = None, drive_model: DriveModel = "joint") -> None:
        self.id, self.platform, self.space, self.arena = robot_id, platform, space, arena
        radius = platform.radius_m
        self.body = pymunk.Body(platform.mass_kg, pymunk.moment_for_circle(platform.mass_kg, 0, radius))
        self.body.position, self.body.angle = (pose[0], pose[1]), pose[2]
        self.shape = pymunk.Circle(self.body, radius)
        self.shape.collision_type, self.shape.friction, self.shape.elasticity = ROBOT, 0.3, 0.0
        # Own group: the robot's own rays and shape never see each other.
        self.shape.filter = pymunk.ShapeFilter(group=robot_id + 1)
        self.query_filter = pymunk.ShapeFilter(group=robot_id + 1)
        space.add(self.body, self.shape)
        self.drive = DifferentialDrive(space, self.body, platform, drives if drives is not None else DriveTable(),
                                       drive_model)
        prefix = f"robot/{robot_id}"
        self.proximity = ProximitySensors(platform, streams.get(f"{prefix}/proximity"), sensor_noise)
        self.floor = FloorSensors(platform, streams.get(f"{prefix}/floor"), sensor_noise)
        self.encoders = WheelEncoders(platform, streams.get(f"{prefix}/odometry"), sensor_noise)
        self.counters = RobotCounters()
        self.alive = True
        self.on_stop: Callable[[Robot], None] | None = None
        """Called once when the robot dies (the world keeps an array of who is alive for bulk delivery)."""
        self.on_carried: Callable[[Robot], None] | None = None
        """Called when the robot is put down by hand (``carry_to``): its body moved outside a physics step."""
        self.ray_scene: RayScene | None = None
        """The world's compiled IR queries (``testbed.segment_query_compiled``); None: pymunk's, ray by ray."""
        self.leds: tuple[int, ...] | None = None
        self.sensing_kit: tuple[np.ndarray, np.ndarray, tuple[bool, bool, bool]] | None = None
        """The robot's constants packed for its compiled sensing, the array it reads into, and the sensors'
        noise switches they were made with (``sensing_compiled``), made at its first tick."""
        self.pan_tilt: PanTiltUnit | None = None
        """A pan-tilt camera mount, on robots that carry one (``testbed.pan_tilt``)."""

    @property
    def pose(self) -> tuple[float, float, float]:
        p = self.body.position
        return (p.x, p.y, math.remainder(self.body.angle, math.tau))

    @property
    def led_on(self) -> bool:
        """Whether any of its LEDs is lit (what a viewer and the LED recording show)."""
        return bool(self.leds and any(self.leds))

    def observe(self, t_s: float, tick: int, rx: tuple[RxFrame, ...] = ()) -> Observation:
        pan = None if self.pan_tilt is None else self.pan_tilt.angle_at(t_s)
        if self.ray_scene is not None:  # every sensor in one compiled call, where it applies
            values = sensing_compiled.readings(self, self.ray_scene)
            if values is not None:
                k, m = len(self.proximity.angles), len(self.floor.offsets)
                return Observation(t_s=t_s, tick=tick, proximity=tuple(values[:k]), floor=tuple(values[k:k + m]),
                                   wheel_steps=(int(values[k + m]), int(values[k + m + 1])), rx=rx,
                                   camera_pan_rad=pan)
        if self.ray_scene is None:
            x, y, heading = self.pose
            distances = self.proximity.distances_m(self.space, self.body, self.query_filter)
        else:  # the pose from the world's one read per physics step, which the sweep reads too
            x, y, heading = self.ray_scene.pose(self)
            distances = self.ray_scene.distances_m(self)
        return Observation(
            t_s=t_s, tick=tick,
            proximity=tuple(self.proximity.readings(distances).tolist()),
            floor=tuple(self.floor.readings(self.arena, x, y, heading)),
            wheel_steps=self.encoders.counts(self.drive.wheel_angles_rad()),
            rx=rx,
            camera_pan_rad=pan,
        )

    def act(self, action: Action, t_s: float = 0.0) -> None:
        self.drive.command(*action.wheels)
        self.leds = action.leds
        if self.pan_tilt is not None:
            self.pan_tilt.command(t_s, action.camera_pan_rad_s)

    def carry_to(self, pose: tuple[float, float, float]) -> None:
        """Put the robot down at ``pose``, at rest, as a person does who carries it there (seed 004's
        operators line each team up behind the leader by hand)."""
        self.body.position, self.body.angle = pose[:2], pose[2]
        self.body.velocity, self.body.angular_velocity = (0.0, 0.0), 0.0
        if self.drive.control is not None:
            self.drive.control.position = pose[:2]
        self.space.reindex_shapes_for_body(self.body)
        if self.on_carried is not None:
            self.on_carried(self)

    def stop(self) -> None:
        """A dead robot: wheels stop for good, the body stays as an obstacle."""
        self.alive = False
        self.drive.enabled = False
        if self.on_stop is not None:
            self.on_stop(self)
