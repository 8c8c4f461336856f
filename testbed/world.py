"""The world: one SimPy environment driving a pymunk space, robots and their agents.

Processes are plain generators: one steps the physics at a fixed step, one
per robot runs its agent's control tick at the platform's period with a
per-robot phase, and scenarios add their own (recorders, basestations,
faults) with ``every``. SimPy time is seconds.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any, Protocol

import numpy as np
import pymunk
import simpy

from agents.api import Action, Agent, AgentInfo, RxFrame
from testbed.arena import MOVABLE, ROBOT, WALL, Arena
from testbed.bodies import BodyTable
from testbed.drive import DriveTable
from testbed.platforms import Platform
from testbed.rng import Streams
from testbed.robot import Robot


class Radio(Protocol):
    """What the world needs of a radio network (``radio.network.RadioNetwork``)."""

    on_receive: Callable[[int, bytes, int, float, float], None]

    def send(self, source: int, payload: bytes, destination: int) -> None: ...

    def add_node(self, node_id: int, position: Callable[[], tuple[float, float, float]]) -> None: ...


class World:
    def __init__(self, arena: Arena, seed: int, physics_dt_s: float = 0.01, sensor_noise: bool = True) -> None:
        self.arena, self.physics_dt_s, self.sensor_noise = arena, physics_dt_s, sensor_noise
        self.streams = Streams(seed)
        self.env = simpy.Environment()
        self.space = pymunk.Space()
        self.space.gravity = (0.0, 0.0)
        # Chipmunk's defaults assume pixel units; in metres they must shrink.
        self.space.collision_slop = 1e-4
        self.space.iterations = 20
        self.movables = arena.build(self.space)
        self.robots: list[Robot] = []
        self.drives = DriveTable()
        self.bodies = BodyTable(self.space)
        self.odometer_m = np.zeros(0)
        self._by_shape: dict[pymunk.Shape, Robot] = {}
        self.inboxes: dict[int, list[RxFrame]] = {}
        self.radio: Radio | None = None
        self.unsent_frames = 0
        self.physics_steps = 0
        self._stop = self.env.event()
        self.stop_reason: str | None = None
        self.space.on_collision(ROBOT, ROBOT, begin=self._robot_robot)
        self.space.on_collision(ROBOT, WALL, begin=self._robot_other("wall_collisions"))
        self.space.on_collision(ROBOT, MOVABLE, begin=self._robot_other("object_collisions"))
        self.env.process(self._physics())

    # --- building -------------------------------------------------------------------
    def attach_radio(self, radio: Radio, antenna_height_m: float = 0.05) -> None:
        """Put every robot (present and future) on ``radio``; received frames reach agents' ``obs.rx``."""
        self.radio, self.antenna_height_m = radio, antenna_height_m
        radio.on_receive = self._receive
        for robot in self.robots:
            self._join_radio(robot)

    def add_robot(self, platform: Platform, pose: tuple[float, float, float]) -> Robot:
        robot = Robot(len(self.robots), platform, self.space, self.arena, pose, self.streams, self.sensor_noise,
                      self.drives)
        self.robots.append(robot)
        self.bodies.add(robot.body, robot.drive.control)
        self.odometer_m = np.append(self.odometer_m, 0.0)
        self._by_shape[robot.shape] = robot
        self.inboxes[robot.id] = []
        if self.radio is not None:
            self._join_radio(robot)
        return robot

    def _join_radio(self, robot: Robot) -> None:
        body, height = robot.body, self.antenna_height_m

        def position() -> tuple[float, float, float]:
            p = body.position
            return (p.x, p.y, height)
        self.radio.add_node(robot.id, position)

    def _receive(self, node: int, payload: bytes, source: int, rssi_dbm: float, t_s: float) -> None:
        if node in self.inboxes and self.robots[node].alive:
            self.deliver(node, RxFrame(payload, source, rssi_dbm, t_s))

    def add_agent(self, robot: Robot, agent: Agent, params: dict[str, Any] | None = None,
                  period_s: float | None = None, phase_s: float | None = None) -> None:
        """Tick ``agent`` for ``robot`` every control period, from a random phase."""
        period = period_s or robot.platform.spec.control_period_s
        if phase_s is None:
            phase_s = round(float(self.streams.get(f"robot/{robot.id}/phase").uniform(0, period)), 6)
        stream = f"robot/{robot.id}/agent"
        info = AgentInfo(robot_id=robot.id, platform=robot.platform.spec, control_period_s=period,
                         params=dict(params or {}), rng=self.streams.get(stream),
                         rng_seed={"entropy": self.streams.seed, "spawn_key": list(self.streams.key(stream))})
        agent.reset(info)
        self.env.process(self._control(robot, agent, period, phase_s))

    def every(self, period_s: float, fn: Callable[[float], None], phase_s: float = 0.0) -> None:
        """Call ``fn(t_s)`` at ``phase_s + k * period_s`` for k = 0, 1, ..."""
        def loop() -> Iterator[simpy.Event]:
            k = 0
            yield self.env.timeout(phase_s)
            while True:
                fn(self.env.now)
                k += 1
                yield self.env.timeout(phase_s + k * period_s - self.env.now)
        self.env.process(loop())

    def at(self, t_s: float, fn: Callable[[float], None]) -> None:
        """Call ``fn(t_s)`` once at ``t_s``."""
        def once() -> Iterator[simpy.Event]:
            yield self.env.timeout(t_s)
            fn(self.env.now)
        self.env.process(once())

    # --- running ------------------------------------------------------------------------
    def run(self, until_s: float) -> str:
        """Run until simulated time ``until_s`` or until a scenario calls ``stop``; return the reason."""
        try:
            self.env.run(until=simpy.AnyOf(self.env, [self.env.timeout(max(until_s - self.env.now, 0.0)), self._stop]))
        finally:
            for robot, distance in zip(self.robots, self.odometer_m, strict=True):
                robot.counters.distance_m = float(distance)
        return self.stop_reason or "duration"

    def stop(self, reason: str) -> None:
        if not self._stop.triggered:
            self.stop_reason = reason
            self._stop.succeed()

    def deliver(self, robot_id: int, frame: RxFrame) -> None:
        """Hand a received frame to a robot; its agent sees it at its next tick."""
        self.inboxes[robot_id].append(frame)

    def poses(self) -> np.ndarray:
        """(N, 3) array of x, y, heading."""
        return np.array([r.pose for r in self.robots]).reshape(-1, 3)

    # --- processes ----------------------------------------------------------------------
    def _physics(self) -> Iterator[simpy.Event]:
        dt = self.physics_dt_s
        while True:
            yield self.env.timeout(dt)
            if self.robots:
                self.bodies.read()
                self.bodies.write_controls(*self.drives.control_velocities(self.bodies.angles()))
                self.drives.turn(dt)
            self.space.step(dt)
            self.physics_steps += 1
            if self.robots:
                self.bodies.read()
                v = self.bodies.velocities()
                self.odometer_m += np.hypot(v[:, 0], v[:, 1]) * dt

    def _control(self, robot: Robot, agent: Agent, period_s: float, phase_s: float) -> Iterator[simpy.Event]:
        yield self.env.timeout(phase_s)
        tick = 0
        while robot.alive:
            inbox = self.inboxes[robot.id]
            rx, inbox[:] = tuple(inbox), []
            action: Action = agent.step(robot.observe(self.env.now, tick, rx))
            robot.act(action)
            for frame in action.tx:
                if self.radio is None:
                    self.unsent_frames += 1
                else:
                    self.radio.send(robot.id, frame.payload, frame.destination)
            tick += 1
            robot.counters.ticks = tick
            yield self.env.timeout(phase_s + tick * period_s - self.env.now)

    # --- collision bookkeeping --------------------------------------------------------
    def _robot_robot(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
        for shape in arbiter.shapes:
            self._by_shape[shape].counters.robot_collisions += 1

    def _robot_other(self, counter: str) -> Callable[[pymunk.Arbiter, pymunk.Space, Any], None]:
        def begin(arbiter: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
            robot = self._by_shape[arbiter.shapes[0]]
            setattr(robot.counters, counter, getattr(robot.counters, counter) + 1)
        return begin
