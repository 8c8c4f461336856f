"""Many robots of one platform ticked by one population agent: sensing and actuation in numpy.

The per-robot path (``World.add_agent``) calls an agent per robot per tick,
casting each IR ray through pymunk. A population ticks all its robots at one
instant (one phase, not one per robot), casts every ray with
``testbed.raycast``, reads floor sensors and encoders as arrays, and commands
all drives at once. Sensor noise is drawn from one stream per population
(``population/<name>/...``), not one per robot: for the same seed the draws
differ from the per-robot path's, the models are the same. With noise off the
two paths give the same observations to rounding (tested).

Simplification: rays see robots and walls analytically; static obstacles and
movable objects, if the arena has any, are found with pymunk queries per ray
(correct, but slow at scale).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

from agents.api import PopulationAgent, PopulationInfo, PopulationObservation, RxBatch
from testbed import (
    drive_compiled,
    encoders_compiled,
    floor_compiled,
    population_sensing_compiled,
    proximity_compiled,
    raycast_compiled,
)
from testbed.arena import Arena
from testbed.raycast import ray_distances_m
from testbed.robot import Robot


class Population:
    def __init__(self, world: Any, name: str, robots: Sequence[Robot], agent: PopulationAgent,
                 params: dict[str, Any] | None = None, period_s: float | None = None, phase_s: float = 0.0) -> None:
        platforms = {r.platform.spec.name for r in robots}
        if len(platforms) != 1:
            raise ValueError(f"a population has one platform; got {sorted(platforms)}")
        self.world, self.name, self.robots, self.agent = world, name, list(robots), agent
        self.platform = robots[0].platform
        spec = self.platform.spec
        self.period_s = period_s or spec.control_period_s
        self.ids = np.array([r.id for r in robots])
        self.drive_rows = np.array([r.drive.index for r in robots])
        self.radii_m = np.zeros(0)
        self.offsets_m = np.asarray(self.platform.proximity_positions_m, float).reshape(-1, 2)
        self.angles_rad = np.asarray(spec.proximity_angles_rad, float)
        self.floor_offsets_m = np.asarray(self.platform.floor_positions_m, float).reshape(-1, 2)
        self.steps_per_rad = spec.steps_per_revolution / math.tau
        self.last_true = np.zeros((len(robots), 2))
        self._table_columns = robots[0].proximity.table_columns  # the platform's, as each robot's sensors hold it
        self.slip = np.zeros((len(robots), 2))
        streams = world.streams
        self.rng = {k: streams.get(f"population/{name}/{k}") for k in ("proximity", "floor", "odometry")}
        segments = world.arena.wall_segments()
        self.walls = (np.array([a for a, _ in segments], float), np.array([b for _, b in segments], float),
                      world.arena.wall_thickness_m / 2)
        self.timing_s = {"sensors": 0.0, "agents": 0.0}
        self.row_by_id = np.full(int(self.ids.max()) + 1, -1, np.int64)
        """Robot id -> its row here (-1: not in this population), for the frames it receives."""
        self.row_by_id[self.ids] = np.arange(len(self.ids))
        self._pending: list[tuple] = []
        """What ``receive`` and ``receive_frames`` were given since the last tick, in order."""
        self.sensing_kit: tuple[np.ndarray, bool] | None = None
        """The constants ``population_sensing_compiled`` packs, made at the first tick (and its noise flag)."""
        world.join_population(self, self.robots)
        agent.reset(PopulationInfo(tuple(int(i) for i in self.ids), spec, self.period_s, dict(params or {}),
                                   streams.get(f"population/{name}/agent")))
        world.env.process_of_delays(self._control(phase_s))

    # --- sensing ------------------------------------------------------------------------
    def _all_poses(self) -> np.ndarray:
        """Every robot's pose from the physics step's read; this population's own kept in ``poses``."""
        world = self.world
        bodies = world.bodies
        bodies.current(world.physics_steps)  # the physics step's read, if it made one at this step
        poses = bodies.poses()
        if len(self.radii_m) != len(world.robots):  # robots were added since the last tick
            self.radii_m = np.array([r.platform.radius_m for r in world.robots])
        self.poses = poses[self.ids]
        return poses

    def proximity_distances_m(self) -> np.ndarray:
        world = self.world
        poses = self._all_poses()
        sweep = raycast_compiled.ray_distances_m if raycast_compiled.use_for(len(poses)) else ray_distances_m
        everyone = sweep(poses, self.radii_m, self.offsets_m, self.angles_rad, self.platform.proximity_table[-1][0],
                         self.walls)
        distances = everyone[self.ids]
        if world.arena.obstacles or world.arena.movables:  # rare: let pymunk find the other shapes
            for row, robot in enumerate(self.robots):
                distances[row] = np.minimum(distances[row], robot.proximity.distances_m(
                    world.space, robot.body, robot.query_filter))
        return distances

    def observe(self, t_s: float, tick: int) -> PopulationObservation:
        """Every robot's readings: in one compiled call where it applies (``population_sensing_compiled``),
        else each sensor's arithmetic in a compiled loop of its own (``proximity_compiled``,
        ``floor_compiled``, ``encoders_compiled``): the same floats as the arrays below, tested."""
        if population_sensing_compiled.applies(self):
            readings = population_sensing_compiled.readings(self, self._all_poses())
            return PopulationObservation(t_s, tick, *readings, self.collect_rx())
        distances = self.proximity_distances_m()
        return PopulationObservation(t_s, tick, self._proximity(distances), self._floor(), self._steps(),
                                     self.collect_rx())

    def _proximity(self, distances_m: np.ndarray) -> np.ndarray:
        p, noise = self.platform, self.world.sensor_noise
        range_m = p.proximity_table[-1][0]
        if proximity_compiled.enabled:
            draws = self.rng["proximity"].standard_normal(distances_m.shape) if noise else np.zeros(distances_m.shape)
            return proximity_compiled.readings(distances_m.ravel(), range_m, self._table_columns, draws.ravel(),
                                               noise).reshape(distances_m.shape)
        distances = np.minimum(distances_m, range_m)
        proximity = p.proximity_reading(distances)
        if noise:
            proximity = proximity * (1.0 + p.proximity_noise(distances)
                                     * self.rng["proximity"].standard_normal(distances.shape))
        return proximity

    def _floor(self) -> np.ndarray:
        p, noise, arena = self.platform, self.world.sensor_noise, self.world.arena
        shape = (len(self.poses), len(self.floor_offsets_m))
        if floor_compiled.enabled and type(arena).floor_reflectance is Arena.floor_reflectance:
            draws = self.rng["floor"].standard_normal(shape) if noise and shape[1] else np.zeros(shape)
            x, y, h = self.poses[:, 0], self.poses[:, 1], self.poses[:, 2]
            return floor_compiled.readings_many(x, y, np.cos(h), np.sin(h), self.floor_offsets_m, p.floor_black,
                                                p.floor_white - p.floor_black,
                                                (bool(arena.lines), arena.line_width_m, *arena.area_m), draws,
                                                p.floor_relative_noise, noise)
        x, y, h = self.poses[:, 0:1], self.poses[:, 1:2], self.poses[:, 2:3]
        c, s = np.cos(h), np.sin(h)
        fx, fy = self.floor_offsets_m[:, 0][None], self.floor_offsets_m[:, 1][None]
        floor = p.floor_black + (p.floor_white - p.floor_black) * arena.floor_reflectance(
            x + c * fx - s * fy, y + s * fx + c * fy)
        if noise and floor.size:
            floor = floor * (1.0 + p.floor_relative_noise * self.rng["floor"].standard_normal(floor.shape))
        return floor

    def _steps(self) -> np.ndarray:
        p, noise = self.platform, self.world.sensor_noise
        true = self.world.drives.wheel_angle_rad[self.drive_rows] * self.steps_per_rad
        if encoders_compiled.enabled:
            draws = self.rng["odometry"].standard_normal(true.shape) if noise else np.zeros(true.shape)
            return encoders_compiled.counts(true, self.last_true, self.slip, p.encoder_noise_steps2_per_step, draws,
                                            noise)
        if noise:
            moved = np.abs(true - self.last_true)
            self.slip += np.sqrt(p.encoder_noise_steps2_per_step * moved) * self.rng["odometry"].standard_normal(
                true.shape)
        self.last_true = true
        return np.floor(true + self.slip).astype(np.int64)

    def receive(self, robot_ids: list[int] | np.ndarray, payload: bytes, source: int,
                rssi_dbm: list[float] | np.ndarray, t_s: float) -> None:
        """One frame's copies at some of this population's robots (``World.deliver`` and the radio's bulk
        path): kept as they came, made into arrays at the next tick."""
        self._pending.append((robot_ids, None, payload, source, rssi_dbm, t_s))

    def receive_frames(self, robot_ids: np.ndarray, sizes: np.ndarray, payloads: list[bytes], sources: np.ndarray,
                       rssi_dbm: np.ndarray, t_s: np.ndarray) -> None:
        """Many frames' copies, frame after frame (``sizes[k]`` of ``robot_ids`` for frame k): ``receive`` of
        each, kept as one chunk."""
        self._pending.append((robot_ids, sizes, payloads, sources, rssi_dbm, t_s))

    def collect_rx(self) -> RxBatch | None:
        """The frames received since the last tick, in the order they arrived (None: none)."""
        if not self._pending:
            return None
        pending, self._pending = self._pending, []
        sizes: list[int] = []
        payloads: list[bytes] = []
        sources: list[int] = []
        times: list[float] = []
        for ids, size, payload, source, _, t_s in pending:
            if size is None:  # one frame (``receive``)
                sizes.append(len(ids))
                payloads.append(payload)
                sources.append(source)
                times.append(t_s)
            else:
                sizes.extend(size.tolist())
                payloads.extend(payload)
                sources.extend(source.tolist())
                times.extend(t_s.tolist())
        counts = np.array(sizes, np.int64)
        robot = self.row_by_id[np.concatenate([np.asarray(entry[0], np.int64) for entry in pending])]
        return RxBatch(len(self.ids), robot, np.repeat(np.array(sources, np.int64), counts),
                       np.concatenate([np.asarray(entry[4], float) for entry in pending]),
                       np.repeat(np.array(times, float), counts), np.repeat(np.arange(len(counts)), counts),
                       tuple(payloads))

    # --- the tick -----------------------------------------------------------------------
    def _command(self, wheels_rad_s: Any) -> None:
        """The agent's wheel speeds into the drives: 0 for a dead robot, clipped to each drive's limit; in one
        compiled loop for a float array of the population's shape (``drive_compiled.command``, the same
        operations)."""
        drives = self.world.drives
        if (drive_compiled.use_for(len(self.ids)) and isinstance(wheels_rad_s, np.ndarray)
                and wheels_rad_s.dtype == np.float64 and wheels_rad_s.shape == (len(self.ids), 2)):
            drive_compiled.command(wheels_rad_s, self.drive_rows, drives)
            return
        alive = drives.enabled[self.drive_rows]  # a dead robot's drive is disabled for good
        wheels = np.where(alive[:, None], wheels_rad_s, 0.0)
        limit = drives.max_wheel_speed_rad_s[self.drive_rows, None]
        drives.wheels_rad_s[self.drive_rows] = np.minimum(np.maximum(wheels, -limit), limit)

    def _control(self, phase_s: float) -> Iterator[float]:
        """The population's control ticks (a process of delays: ``Kernel.process_of_delays``)."""
        env, world = self.world.env, self.world
        yield phase_s
        tick = 0
        clock = time.perf_counter
        while True:
            start = clock()
            obs = self.observe(env.now, tick)
            sensed = clock()
            action = self.agent.step(obs)
            self._command(action.wheels)
            if action.tx:
                alive = world.drives.enabled[self.drive_rows].tolist()  # a dead robot's is disabled
                sent = [(row, frame) for row, frame in action.tx if alive[row]]
                if world.radio is None:
                    world.unsent_frames += len(sent)
                else:
                    ids = self.ids
                    world.radio.send_many([int(ids[row]) for row, _ in sent], [frame.payload for _, frame in sent],
                                          [frame.destination for _, frame in sent])
            done = clock()
            self.timing_s["sensors"] += sensed - start
            self.timing_s["agents"] += done - sensed
            tick += 1
            yield phase_s + tick * self.period_s - env.now

