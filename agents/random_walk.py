"""Run-and-tumble random walk with IR avoidance and a 1 Hz beacon: the scale scenario's controller.

Drive straight; when an obstacle is near in front, turn in place away from it
for ``turn_s``; tumble (turn for a random time, either way) with probability
``tumble_rate_hz`` per second. Every ``beacon_period_s`` (the nearest whole
number of ticks) broadcast a beacon (``BEACON``: id, sequence number, encoder
counts), robot i at ticks i, i + period, ...: spread out, not all at once;
and count the beacons heard.

Two forms of one controller: ``RandomWalkAgent`` (one robot, the agent
contract) and ``RandomWalkPopulation`` (every robot of a kind in one numpy
call). Given the same observations and with ``tumble_rate_hz = 0`` they act
identically (tested); with tumbles their random draws differ (one stream per
robot against one per population).

The population's decisions (avoid, tumble, turn, wheels) are one compiled
loop over the robots (numba, ``_decide``): at ten robots the same steps as
numpy arrays are some twenty calls of about 2 us each. The loop takes the
same operations in the same order, so the wheels and turn times are the same
floats (tested against ``RandomWalkPopulation(compiled=False)``, the arrays);
the random draws stay numpy's, from the agent's stream as before.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from agents.api import (
    Action,
    AgentInfo,
    ControllerParams,
    Observation,
    PlatformSpec,
    PopulationAction,
    PopulationInfo,
    PopulationObservation,
    RxBatch,
    TxFrame,
)

BEACON = struct.Struct("<HHii")  # robot id, sequence number, left and right encoder counts


@dataclass(frozen=True)
class RandomWalkParams(ControllerParams):
    controller: ClassVar[str] = "random_walk"
    speed_fraction: float = 0.5
    turn_s: float = 0.6
    tumble_rate_hz: float = 0.1
    tumble_max_s: float = 1.5
    beacon_period_s: float = 1.0
    front_half_angle_rad: float = math.radians(50)


def front_sensors(spec: PlatformSpec, half_angle_rad: float) -> tuple[list[int], list[int]]:
    """Indices of the front sensors on the left (positive angle) and on the right."""
    angles = [math.remainder(a, math.tau) for a in spec.proximity_angles_rad]
    left = [i for i, a in enumerate(angles) if 0 <= a <= half_angle_rad]
    right = [i for i, a in enumerate(angles) if -half_angle_rad <= a < 0]
    return left, right


def near(spec: PlatformSpec, readings: np.ndarray) -> np.ndarray:
    return readings > spec.proximity_near if spec.proximity_rises_near else readings < spec.proximity_near


def _decide(proximity: np.ndarray, near_reading: float, rises_near: bool, left: np.ndarray, right: np.ndarray,
            turn_left_s: np.ndarray, turn_s: float, tumble_draws: np.ndarray, tumble_p: float,
            tumble_lengths: np.ndarray, cruise: float, dt: float, done_s: float, wheels: np.ndarray) -> None:
    """``RandomWalkPopulation.step``'s arrays robot by robot: ``turn_left_s`` updated, ``wheels`` written;
    ``tumble_draws`` empty when tumbles are off; ``done_s``: ``dt`` plus the tolerance a turn ends within."""
    for i in range(proximity.shape[0]):
        left_near = right_near = False
        for q in left:
            left_near |= proximity[i, q] > near_reading if rises_near else proximity[i, q] < near_reading
        for q in right:
            right_near |= proximity[i, q] > near_reading if rises_near else proximity[i, q] < near_reading
        turn = turn_left_s[i]
        if (left_near or right_near) and turn == 0:
            turn = (-1.0 if left_near and not right_near else 1.0) * turn_s  # obstacle on the left: clockwise
        if tumble_draws.shape[0] and tumble_draws[i] < tumble_p and turn == 0:
            turn = tumble_lengths[i]
        sign = np.sign(turn)
        if sign == 0:
            wheels[i, 0] = wheels[i, 1] = cruise
        else:
            wheels[i, 0], wheels[i, 1] = sign * -cruise, sign * cruise
        turn_left_s[i] = 0.0 if np.abs(turn) <= done_s else turn - sign * dt


_compiled = False
_NO_DRAWS = np.zeros(0)


def _compile() -> None:
    global _decide, _compiled
    from numba import njit

    _decide = njit(cache=True)(_decide)
    _compiled = True


def warm() -> None:
    """Compile the decisions' loop, or load it from the cache, now rather than at the first tick."""
    if not _compiled:
        _compile()
    _decide(np.zeros((1, 2)), 1.0, True, np.zeros(1, np.intp), np.ones(1, np.intp), np.zeros(1), 0.5,
            np.zeros(1), 0.1, np.zeros(1), 1.0, 0.1, 0.1 + 1e-12, np.empty((1, 2)))


class RandomWalkPopulation:
    def __init__(self, compiled: bool = True) -> None:
        """``compiled``: decide in one compiled loop (``_decide``), else in numpy arrays (the reference)."""
        self.compiled = compiled

    def reset(self, info: PopulationInfo) -> None:
        if self.compiled:  # loaded now, not inside the first tick: a live agent's tick has a wall-clock deadline
            warm()
        self.info, self.p, self.rng = info, RandomWalkParams.of(info.params), info.rng
        spec, n = info.platform, len(info.robot_ids)
        self.left, self.right = (np.array(side, np.intp) for side in front_sensors(spec, self.p.front_half_angle_rad))
        self.cruise = self.p.speed_fraction * spec.max_wheel_speed_rad_s
        self.spin = np.array([-self.cruise, self.cruise])  # (left, right) wheels turning counter-clockwise
        self.turn_left_s = np.zeros(n)  # > 0: turning counter-clockwise for this long; < 0: clockwise
        self.ids = np.asarray(info.robot_ids)
        period = self.p.beacon_period_s  # inf: never; else the nearest whole number of ticks
        self.beacon_every = 0 if math.isinf(period) else max(1, round(period / info.control_period_s))
        self.seq = np.zeros(n, int)
        self.heard_total = np.zeros(n, int)

    def step(self, obs: PopulationObservation) -> PopulationAction:
        wheels = self._decided(obs) if self.compiled else self._decided_in_arrays(obs)
        if obs.rx is not None:
            self.heard_total += obs.rx.counts()
        tx: tuple = ()
        if self.beacon_every:
            # robot i beacons at ticks = i (mod the beacon period): spread out, not all at once
            due = np.flatnonzero((obs.tick - self.ids) % self.beacon_every == 0)
            self.seq[due] = (self.seq[due] + 1) & 0xFFFF
            left, right = obs.wheel_steps[due].T.tolist()  # (plain ints, column by column)
            tx = tuple((row, TxFrame(BEACON.pack(robot, seq, steps_left, steps_right)))
                       for row, robot, seq, steps_left, steps_right in zip(
                           due.tolist(), self.ids[due].tolist(), self.seq[due].tolist(), left, right, strict=True))
        return PopulationAction(wheels=wheels, tx=tx)

    def _decided(self, obs: PopulationObservation) -> np.ndarray:
        if not _compiled:
            _compile()
        spec, dt, n = self.info.platform, self.info.control_period_s, len(self.ids)
        draws, lengths, p = _NO_DRAWS, _NO_DRAWS, 0.0
        if self.p.tumble_rate_hz > 0:  # drawn as the arrays draw them
            p = self.p.tumble_rate_hz * dt
            draws = self.rng.random(n)
            lengths = self.rng.uniform(-self.p.tumble_max_s, self.p.tumble_max_s, n)
        wheels = np.empty((n, 2))
        _decide(np.ascontiguousarray(obs.proximity, float), float(spec.proximity_near),
                bool(spec.proximity_rises_near), self.left, self.right, self.turn_left_s, float(self.p.turn_s),
                draws, p, lengths, float(self.cruise), dt, dt + 1e-12, wheels)
        return wheels

    def _decided_in_arrays(self, obs: PopulationObservation) -> np.ndarray:
        spec, dt, n = self.info.platform, self.info.control_period_s, len(self.ids)
        close = near(spec, obs.proximity)
        left_near, right_near = close[:, self.left].any(axis=1), close[:, self.right].any(axis=1)
        blocked = (left_near | right_near) & (self.turn_left_s == 0)
        away = np.where(left_near & ~right_near, -1.0, 1.0)  # obstacle on the left: turn clockwise
        self.turn_left_s = np.where(blocked, away * self.p.turn_s, self.turn_left_s)
        if self.p.tumble_rate_hz > 0:
            tumble = (self.rng.random(n) < self.p.tumble_rate_hz * dt) & (self.turn_left_s == 0)
            length = self.rng.uniform(-self.p.tumble_max_s, self.p.tumble_max_s, n)
            self.turn_left_s = np.where(tumble, length, self.turn_left_s)
        sign = np.sign(self.turn_left_s)
        wheels = np.where(sign[:, None] == 0, self.cruise, sign[:, None] * self.spin)
        self.turn_left_s = np.where(np.abs(self.turn_left_s) <= dt + 1e-12, 0.0,
                                    self.turn_left_s - sign * dt)
        return wheels


class RandomWalkAgent:
    """The same controller for one robot, as a population of one."""

    def reset(self, info: AgentInfo) -> None:
        self.population = RandomWalkPopulation()
        self.population.reset(PopulationInfo((info.robot_id,), info.platform, info.control_period_s,
                                             info.params, info.rng))

    def report(self) -> dict:
        return {"beacons_heard": int(self.population.heard_total[0])}

    def step(self, obs: Observation) -> Action:
        action = self.population.step(PopulationObservation(
            obs.t_s, obs.tick, np.asarray([obs.proximity]), np.asarray([obs.floor]),
            np.asarray([obs.wheel_steps]), RxBatch.of_frames((obs.rx,))))
        left, right = action.wheels[0]
        return Action(wheels=(float(left), float(right)), tx=tuple(frame for _, frame in action.tx))
