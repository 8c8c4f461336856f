"""The world: one SimPy environment driving a pymunk space, robots and their agents.

Processes are plain generators: one steps the physics at a fixed step, one
per robot runs its agent's control tick at the platform's period with a
per-robot phase, and scenarios add their own (recorders, basestations,
faults) with ``every``. SimPy time is seconds.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator, Sequence
from contextvars import ContextVar
from dataclasses import replace
from typing import Any, Protocol

import numpy as np
import pymunk
import simpy
from pymunk._chipmunk import ffi

from agents.api import Action, Agent, AgentInfo, RxFrame
from testbed import chipmunk_compiled, drive_compiled
from testbed.arena import MOVABLE, ROBOT, WALL, Arena
from testbed.bodies import BodyTable
from testbed.drive import DriveModel, DriveTable
from testbed.kernel import Kernel
from testbed.platforms import Platform
from testbed.rng import Streams
from testbed.robot import Robot
from testbed.segment_query_compiled import CountingSpace, RayScene

STEPS_IN_ONE_CALL = True
"""New worlds' ``steps_in_one_call`` (``bench/lamp.py`` turns it off for a whole run, to measure it)."""
BATCH_MIN_ROBOTS = 32
"""From this many robots the physics step reads and writes body state in batches (bench/scale.py: below it,
the batch buffers cost more than the per-robot attribute access they save)."""
STEPS_IN_ONE_CALL_MAX = 100_000
"""The most physics steps one compiled call takes (1,000 simulated seconds): a bound, should nothing be due."""


WORLD_LISTENERS: ContextVar[tuple[Callable[[World], None], ...]] = ContextVar("world_listeners", default=())
"""Called with every World when it is made (live mode: a viewer's ``tb/S/world`` publisher). A listener may
add processes that read the world; it must never change it."""


class Radio(Protocol):
    """What the world needs of a radio network (``radio.network.RadioNetwork``)."""

    on_receive: Callable[[int, bytes, int, float, float], None]
    bulk_receiver: tuple[Callable, Callable[[np.ndarray, bytes, int, np.ndarray, float], None]] | None
    frames_receiver: Callable[[np.ndarray, np.ndarray, list[bytes], np.ndarray, np.ndarray, np.ndarray], None] | None

    def send(self, source: int, payload: bytes, destination: int) -> None: ...

    def send_many(self, sources: Sequence[int], payloads: Sequence[bytes], destinations: Sequence[int]) -> None: ...

    def add_node(self, node_id: int, position: Callable[[], tuple[float, float, float]],
                 in_table: bool = False) -> None: ...

    def use_position_table(self, table: Callable[[], np.ndarray]) -> None: ...

    def payload_limit_bytes(self, node_id: int) -> int: ...


class World:
    def __init__(self, arena: Arena, seed: int, physics_dt_s: float = 0.01, sensor_noise: bool = True,
                 physics_iterations: int = 20, drive_model: DriveModel = "joint", bulk_rx: bool = True) -> None:
        """``drive_model``: how wheels pull their bodies (``testbed.drive``); ``explicit`` is for scale.
        ``bulk_rx``: a broadcast's copies for robots of populations arrive in one call from the radio (False:
        one call per copy, as before; the same observations)."""
        self.arena, self.physics_dt_s, self.sensor_noise = arena, physics_dt_s, sensor_noise
        self.drive_model, self.bulk_rx = drive_model, bulk_rx
        self.back_to_back = True
        """Whether physics steps with nothing due between them run back to back, without an event each
        (``testbed.kernel``); benchmarks turn it off."""
        self.steps_in_one_call = STEPS_IN_ONE_CALL
        """Whether such a run of steps is one compiled call, Chipmunk's step included (the explicit drive's,
        ``chipmunk_compiled.steps``, or the joint drive's robot by robot, ``joint_steps``); benchmarks turn it
        off."""
        self.streams = Streams(seed)
        self.env = Kernel()
        self.space = CountingSpace()
        self.space.gravity = (0.0, 0.0)
        # Chipmunk's defaults assume pixel units; in metres they must shrink.
        self.space.collision_slop = 1e-4
        self.space.iterations = physics_iterations
        self.physics_wall_s = 0.0
        """Wall time spent in the physics step (drive, pymunk, odometer): for benchmarks, never for results."""
        self.control_wall_s = 0.0
        """Wall time in per-robot control ticks (sensing, agent, actuation, radio sends): for benchmarks."""
        self.agent_wall_s = 0.0
        """Of ``control_wall_s``, the agents' own ``step`` calls: what no speed-up of the testbed removes."""
        self.pymunk_wall_s = 0.0
        """Of ``physics_wall_s``, pymunk's ``Space.step`` alone (not the steps made in one compiled call)."""
        self.movables = arena.build(self.space)
        self.ray_scene = RayScene(self)
        """Per-robot IR sweeps through compiled Chipmunk queries where the space allows (the robots' own)."""
        self.robots: list[Robot] = []
        self.drives = DriveTable()
        self.bodies = BodyTable(self.space)
        self._poses: tuple[np.ndarray | None, np.ndarray] = (None, np.zeros((0, 3)))
        """The last read's state and the poses made of it (``poses``)."""
        self._odometer_m = np.zeros(8)
        self._by_shape: dict[pymunk.Shape, Robot] = {}
        self.inboxes: dict[int, list[RxFrame]] = {}
        self._population_of: list[Any] = []
        """Robot id -> the ``Population`` that ticks it (None: its own agent, frames into ``inboxes``)."""
        self._delivery: tuple[list[Any], np.ndarray, bool] | None = None
        """``_population_of`` as arrays for bulk delivery: the populations, per robot id the index of its
        population (-1: its own agent; -2: dead), and whether every robot is alive in one population; rebuilt
        when a robot is added, joins a population or dies."""
        self._control_written = np.zeros((0, 3))
        """Per robot, the control body's (vx, vy, angular velocity) last set (NaN: never)."""
        self._control_changed = np.zeros(0, np.int64)
        self._controls = np.zeros(0, np.uintp)  # (their Chipmunk bodies' addresses: ``_control_addresses``)
        self.extra_sensors: dict[int, dict[str, Callable[[float], Any]]] = {}
        """Robot id -> {Observation field: function of time}: sensors a scenario adds (camera, neighbours)."""
        self.radio: Radio | None = None
        self._radio_stamp: tuple[int, int] | None = None
        self._radio_xyz = np.zeros((0, 3))
        self.unsent_frames = 0
        self.robot_contacts = 0
        """Contacts between two robots, each counted once (each robot's ``counters.robot_collisions`` counts
        the contacts it was in, so their sum counts every contact twice)."""
        self.physics_steps = 0
        self._stop = self.env.event()
        self.stop_reason: str | None = None
        self.space.on_collision(ROBOT, ROBOT, begin=self._robot_robot)
        self.space.on_collision(ROBOT, WALL, begin=self._robot_other("wall_collisions"))
        self.space.on_collision(ROBOT, MOVABLE, begin=self._robot_other("object_collisions"))
        self._handlers_set_by_world = self.space.handlers_set
        """The collision callbacks the world set (counters only): with no others set since, Chipmunk's step may
        be called directly (``_space_steps_directly``)."""
        self.env.process_of_delays(self._physics())
        for listener in WORLD_LISTENERS.get():
            listener(self)

    # --- building -------------------------------------------------------------------
    def attach_radio(self, radio: Radio, antenna_height_m: float = 0.05) -> None:
        """Put every robot (present and future) on ``radio``; received frames reach agents' ``obs.rx``."""
        self.radio, self.antenna_height_m = radio, antenna_height_m
        radio.on_receive = self._receive
        radio.bulk_receiver = (self._receive, self._receive_many) if self.bulk_rx else None
        radio.frames_receiver = self._receive_frames if self.bulk_rx else None
        radio.use_position_table(self._radio_positions)
        for robot in self.robots:
            self._join_radio(robot)

    def add_robot(self, platform: Platform, pose: tuple[float, float, float]) -> Robot:
        robot = Robot(len(self.robots), platform, self.space, self.arena, pose, self.streams, self.sensor_noise,
                      self.drives, self.drive_model)
        self.robots.append(robot)
        self.bodies.add(robot.body, robot.drive.control)
        if len(self.robots) > len(self._odometer_m):
            self._odometer_m = np.concatenate([self._odometer_m, np.zeros_like(self._odometer_m)])
        self._by_shape[robot.shape] = robot
        self.inboxes[robot.id] = []
        self._population_of.append(None)
        self._delivery = None
        robot.on_stop = self._robot_stopped
        robot.on_carried = self._robot_carried
        robot.ray_scene = self.ray_scene
        if self.radio is not None:
            self._join_radio(robot)
        return robot

    def _join_radio(self, robot: Robot) -> None:
        body, height = robot.body, self.antenna_height_m

        def position() -> tuple[float, float, float]:
            p = body.position
            return (p.x, p.y, height)
        self.radio.add_node(robot.id, position, in_table=True)

    def _radio_positions(self) -> np.ndarray:
        """Every robot's antenna (x, y, height), row = robot id: the radio's range query in one array.

        Bodies move only in the physics step, so the array is read once per step (when a frame
        asks) and equals what each robot's own position callable would give. The positions are the
        physics step's own batch read (``BodyTable.current``), whatever the number of robots."""
        stamp = (self.physics_steps, len(self.robots))
        if self._radio_stamp != stamp:
            self.bodies.current(self.physics_steps)
            xy = self.bodies.positions()
            self._radio_xyz = np.column_stack([xy, np.full(len(xy), self.antenna_height_m)])
            self._radio_stamp = stamp
        return self._radio_xyz

    def _receive(self, node: int, payload: bytes, source: int, rssi_dbm: float, t_s: float) -> None:
        if node in self.inboxes and self.robots[node].alive:
            self.deliver(node, RxFrame(payload, source, rssi_dbm, t_s))

    def _receive_many(self, nodes: np.ndarray, payload: bytes, source: int, rssi_dbm: np.ndarray,
                      t_s: float) -> None:
        """One broadcast's intact copies at ``nodes`` (radio node ids, in order) with their RSSI: ``_receive``
        for each, but a population's robots get theirs as one chunk of arrays."""
        populations, member, one = self._delivery_rows()
        if one and nodes.max() < len(member):  # every copy to a robot, all of them in one population
            populations[0].receive(nodes, payload, source, rssi_dbm, t_s)
            return
        known = nodes < len(member)  # not a robot: a basestation
        group = np.full(len(nodes), -2)
        group[known] = member[nodes[known]]
        for k in np.flatnonzero(group == -1).tolist():  # robots with agents of their own
            self.deliver(int(nodes[k]), RxFrame(payload, source, float(rssi_dbm[k]), t_s))
        for index, population in enumerate(populations):
            mine = group == index
            if mine.any():
                population.receive(nodes[mine], payload, source, rssi_dbm[mine], t_s)

    def _receive_frames(self, nodes: np.ndarray, sizes: np.ndarray, payloads: list[bytes], sources: np.ndarray,
                        rssi_dbm: np.ndarray, t_s: np.ndarray) -> None:
        """Many broadcasts' intact copies, frame after frame (``sizes[k]`` of ``nodes`` and ``rssi_dbm`` for
        frame k): ``_receive_many`` of each, but in one chunk where one population holds every robot."""
        populations, member, one = self._delivery_rows()
        if one and nodes.max() < len(member):
            populations[0].receive_frames(nodes, sizes, payloads, sources, rssi_dbm, t_s)
            return
        at = 0
        for size, payload, source, t in zip(sizes.tolist(), payloads, sources.tolist(), t_s.tolist(), strict=True):
            self._receive_many(nodes[at:at + size], payload, source, rssi_dbm[at:at + size], t)
            at += size

    def _delivery_rows(self) -> tuple[list[Any], np.ndarray, bool]:
        """The populations, each robot's (its index there; -1: an agent of its own, -2: stopped), and
        whether every robot is alive in one population."""
        if self._delivery is None:
            populations: list[Any] = []
            member = np.full(len(self.robots), -1)
            for robot, population in zip(self.robots, self._population_of, strict=True):
                if not robot.alive:
                    member[robot.id] = -2
                elif population is not None:
                    if population not in populations:
                        populations.append(population)
                    member[robot.id] = populations.index(population)
            self._delivery = (populations, member, len(populations) == 1 and bool((member == 0).all()))
        return self._delivery

    def _robot_stopped(self, robot: Robot) -> None:
        self._delivery = None

    def _robot_carried(self, robot: Robot) -> None:
        """A body moved outside a physics step: everything read once per step reads it again, the radio's
        antenna positions too (a frame sent before the next step leaves from where the robot was put)."""
        self.bodies.moved()
        self.ray_scene.moved()
        self._radio_stamp = None

    def add_sensor(self, robot: Robot, field: str, read: Callable[[float], Any]) -> None:
        """Fill ``Observation.<field>`` of ``robot`` with ``read(t_s)`` at every control tick."""
        self.extra_sensors.setdefault(robot.id, {})[field] = read

    def add_population(self, name: str, robots: list[Robot], agent: Any, params: dict[str, Any] | None = None,
                       period_s: float | None = None, phase_s: float = 0.0) -> Any:
        """Tick ``agent`` (a ``PopulationAgent``) for all ``robots`` at once, every control period."""
        from testbed.population import Population
        return Population(self, name, robots, agent, params, period_s, phase_s)

    def add_agent(self, robot: Robot, agent: Agent, params: dict[str, Any] | None = None,
                  period_s: float | None = None, phase_s: float | None = None) -> None:
        """Tick ``agent`` for ``robot`` every control period, from a random phase."""
        period = period_s or robot.platform.spec.control_period_s
        if phase_s is None:
            phase_s = round(float(self.streams.get(f"robot/{robot.id}/phase").uniform(0, period)), 6)
        stream = f"robot/{robot.id}/agent"
        info = AgentInfo(robot_id=robot.id, platform=robot.platform.spec, control_period_s=period,
                         params=dict(params or {}), rng=self.streams.get(stream),
                         rng_seed={"entropy": self.streams.seed, "spawn_key": list(self.streams.key(stream))},
                         radio_payload_limit_bytes=None if self.radio is None else
                         self.radio.payload_limit_bytes(robot.id))
        agent.reset(info)
        self.env.process_of_delays(self._control(robot, agent, period, phase_s))

    def every(self, period_s: float, fn: Callable[[float], None], phase_s: float = 0.0) -> None:
        """Call ``fn(t_s)`` at ``phase_s + k * period_s`` for k = 0, 1, ..."""
        def loop() -> Iterator[float]:
            k = 0
            yield phase_s
            while True:
                fn(self.env.now)
                k += 1
                yield phase_s + k * period_s - self.env.now
        self.env.process_of_delays(loop())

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

    @property
    def odometer_m(self) -> np.ndarray:
        """Distance each robot's body has travelled (m), by robot id."""
        return self._odometer_m[:len(self.robots)]

    def deliver(self, robot_id: int, frame: RxFrame) -> None:
        """Hand a received frame to a robot; its agent sees it at its next tick."""
        population = self._population_of[robot_id]
        if population is None:
            self.inboxes[robot_id].append(frame)
        else:
            population.receive([robot_id], frame.payload, frame.source, [frame.rssi_dbm], frame.t_s)

    def join_population(self, population: Any, robots: list[Robot]) -> None:
        """From now on ``population`` takes the frames of ``robots`` (``Population.receive``)."""
        for robot in robots:
            if self._population_of[robot.id] is not None:
                raise ValueError(f"robot {robot.id} is in a population already")
            self._population_of[robot.id] = population
        self._delivery = None

    def poses(self) -> np.ndarray:
        """(N, 3) array of x, y, heading: each robot's ``pose``, from the physics step's one batch read
        (``BodyTable.current``) instead of two pymunk calls a robot (the tracker, the recorder and the
        lamp's monitor each ask ten times a second)."""
        state = self.bodies.current(self.physics_steps)  # (every read is a new array: it tells one step's poses)
        if self._poses[0] is not state or len(self._poses[1]) != len(self.robots):
            out = self.bodies.poses()  # a new array: its heading column is wrapped in place
            out[:, 2] = [math.remainder(a, math.tau) for a in out[:, 2].tolist()]
            self._poses = (state, out)
        return self._poses[1].copy()  # (the three who ask between two steps get one gather, each its own array)

    # --- processes ----------------------------------------------------------------------
    def _physics(self) -> Iterator[float]:
        """At each step's time, the step and those after it that nothing comes between (a process of delays:
        ``Kernel.process_of_delays``)."""
        dt, env = self.physics_dt_s, self.env
        while True:
            yield dt
            start = time.perf_counter()
            if not self._steps_in_one_call(dt, due_now=True):
                self._physics_step(dt)
            while self.back_to_back and env.peek() > env.now + dt:  # nothing is due before the next step
                if self._steps_in_one_call(dt, due_now=False):
                    continue
                env.advance_to(env.now + dt)  # (testbed.kernel: the same times, the same order)
                self._physics_step(dt)
            self.physics_wall_s += time.perf_counter() - start

    def _steps_in_one_call(self, dt: float, due_now: bool) -> int:
        """The steps until the next event is due (``due_now``: the step due now first), pymunk's own included, in
        one compiled call, the clock moved on as step by step: the explicit drive's (``chipmunk_compiled.steps``)
        or, robot by robot, the joint drive's (``chipmunk_compiled.joint_steps``, ``_drive_each``'s steps); the
        steps made (0: none, where it does not apply). pymunk's time in them is not told apart
        (``pymunk_wall_s`` leaves them out)."""
        explicit = self.drive_model == "explicit"
        if not (self.steps_in_one_call and self.back_to_back and chipmunk_compiled.enabled
                and (drive_compiled.use_for(len(self.robots)) if explicit else
                     len(self.robots) < BATCH_MIN_ROBOTS and drive_compiled.hypot_is_pythons())
                and self._space_steps_directly()):
            return 0
        env = self.env
        due, t, count = env.peek(), env.now, int(due_now)
        while due > t + dt and count < STEPS_IN_ONE_CALL_MAX:
            t += dt
            count += 1
        if explicit:
            made = chipmunk_compiled.steps(self.bodies, self.drives.arrays(), dt, self.odometer_m,
                                           self.physics_steps, count)
        else:
            made = chipmunk_compiled.joint_steps(self.bodies, self.drives.arrays(), self._control_addresses(),
                                                 *self._control_arrays(), dt, self.odometer_m, self.physics_steps,
                                                 count)
        if not made:
            return 0
        env.advance_to(t)  # (the time of the last step made: now, if it made only the step due now)
        self.physics_steps += count
        return count

    def _space_steps_directly(self) -> bool:
        """Whether pymunk's ``Space.step`` would do nothing but Chipmunk's step: not threaded, nothing deferred
        to after a step, no body added since the last (it checks their masses), and no collision callback but
        the world's counters (a scenario's might schedule an event, which must end a run of steps). These are
        pymunk's own attributes (its 7.x); where one is missing, the answer is no."""
        space = self.space
        try:
            return not (space.threaded or space._add_later or space._remove_later or space._post_step_callbacks
                        or space._bodies_to_check) and space.handlers_set == self._handlers_set_by_world
        except AttributeError:
            return False

    def _physics_step(self, dt: float) -> None:
        if self.drive_model == "explicit":
            self._drive_explicit(dt)
        elif len(self.robots) >= BATCH_MIN_ROBOTS:
            self._drive_batched(dt)
        else:
            self._drive_each(dt)

    def _drive_batched(self, dt: float) -> None:
        """One physics step with every robot's drive and odometer in numpy (``pymunk.batch``)."""
        self.bodies.current(self.physics_steps)
        self.bodies.write_controls(*self.drives.control_velocities(self.bodies.angles()))
        self.drives.turn(dt)
        self._step_space(dt)
        self.physics_steps += 1
        self.bodies.current(self.physics_steps)
        v = self.bodies.velocities()
        self.odometer_m[:] += np.hypot(v[:, 0], v[:, 1]) * dt

    def _drive_explicit(self, dt: float) -> None:
        """One physics step of the explicit drive: one batch read and one write, no joints to solve.

        Chipmunk moves bodies by the velocity they have before it applies forces and solves
        contacts, so the velocity read here is the one this step moves with: the odometer needs
        no second read."""
        bodies = self.bodies
        compiled = drive_compiled.use_for(len(self.robots))  # the same arithmetic in one compiled loop
        if compiled and chipmunk_compiled.enabled and chipmunk_compiled.step(
                bodies, self.drives.arrays(), dt, self.odometer_m, self.physics_steps):  # read to push in one call
            self._step_space(dt)
            self.physics_steps += 1
            return
        state = bodies.current(self.physics_steps)  # a population's sensors may have read it at this step
        if compiled:
            push = bodies.push_buffer()
            drive_compiled.explicit_step(state, bodies.rows, bodies.motion_cols, self.drives, dt, push,
                                         bodies.push_col, self.odometer_m)
            bodies.push()
        else:
            v = bodies.velocities()
            bodies.push_bodies(*self.drives.traction_forces(bodies.angles(), v, bodies.angular_velocities(), dt))
            self.drives.turn(dt)
            self.odometer_m[:] += np.hypot(v[:, 0], v[:, 1]) * dt
        self._step_space(dt)
        self.physics_steps += 1

    def _drive_each(self, dt: float) -> None:
        """The same step robot by robot: faster for a few robots (no batch writes), bit-identical (tested).

        A control body keeps its velocity until it is set again (it is kinematic), so it is set only
        when the command changed: a robot standing still or driving straight costs no pymunk write.
        The headings and speeds come from one batch read after each step (``BodyTable.current``), which
        the IR sweeps share; the commands and wheel turns are one compiled loop (``drive_compiled.joint_step``)."""
        drives, bodies, robots = self.drives, self.bodies, self.robots
        written, changed_rows = self._control_arrays()
        state = bodies.current(self.physics_steps)
        changed = drive_compiled.joint_step(state, bodies.rows, bodies.motion_cols[0], drives, written,
                                            changed_rows, dt)
        for i in changed_rows[:changed].tolist():
            vx, vy, angular = written[i].tolist()
            control = robots[i].drive.control
            control.velocity = (vx, vy)
            control.angular_velocity = angular
        self._step_space(dt)
        self.physics_steps += 1
        state = bodies.current(self.physics_steps)
        if drive_compiled.hypot_is_pythons():
            drive_compiled.add_distances(state, bodies.rows, bodies.motion_cols[1], self.odometer_m, dt)
        else:
            self.odometer_m[:] += [math.hypot(vx, vy) * dt for vx, vy in bodies.velocities().tolist()]

    def _control_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """The joint drive's control velocities as last set, a row per robot (NaN: never), and room for the
        rows that change at a step."""
        if len(self._control_written) != len(self.robots):
            self._control_written = np.full((len(self.robots), 3), np.nan)
            self._control_changed = np.zeros(len(self.robots), np.int64)
        return self._control_written, self._control_changed

    def _control_addresses(self) -> np.ndarray:
        """Each robot's control body, as the address of its Chipmunk body (``chipmunk_compiled.joint_steps``)."""
        if len(self._controls) != len(self.robots):
            self._controls = np.array([int(ffi.cast("uintptr_t", robot.drive.control._body))
                                       for robot in self.robots], np.uintp)
        return self._controls

    def _step_space(self, dt: float) -> None:
        start = time.perf_counter()
        self.space.step(dt)
        self.pymunk_wall_s += time.perf_counter() - start

    def _control(self, robot: Robot, agent: Agent, period_s: float, phase_s: float) -> Iterator[float]:
        """``robot``'s control ticks (a process of delays: ``Kernel.process_of_delays``)."""
        env, clock, robot_id = self.env, time.perf_counter, robot.id
        inbox = self.inboxes[robot_id]  # (the world's list for the robot: emptied in place, never replaced)
        yield phase_s
        tick = 0
        while robot.alive:
            start = clock()
            now = env.now
            rx = ()
            if inbox:  # (most ticks nothing arrived)
                rx = tuple(inbox)
                inbox.clear()
            obs = robot.observe(now, tick, rx)
            if robot_id in self.extra_sensors:
                obs = replace(obs, **{k: read(now) for k, read in self.extra_sensors[robot_id].items()})
            stepped = clock()
            action: Action = agent.step(obs)
            self.agent_wall_s += clock() - stepped
            robot.act(action, now)
            for frame in action.tx:
                if self.radio is None:
                    self.unsent_frames += 1
                else:
                    self.radio.send(robot_id, frame.payload, frame.destination)
            tick += 1
            robot.counters.ticks = tick
            self.control_wall_s += clock() - start
            yield phase_s + tick * period_s - env.now

    # --- collision bookkeeping --------------------------------------------------------
    def _robot_robot(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
        self.robot_contacts += 1
        for shape in arbiter.shapes:
            self._by_shape[shape].counters.robot_collisions += 1

    def _robot_other(self, counter: str) -> Callable[[pymunk.Arbiter, pymunk.Space, Any], None]:
        def begin(arbiter: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
            robot = self._by_shape[arbiter.shapes[0]]
            setattr(robot.counters, counter, getattr(robot.counters, counter) + 1)
        return begin
