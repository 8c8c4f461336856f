"""Random-walk obstacle avoidance: the 30 s randomisation phase of seed 002's test class 1.

Drive straight; on IR contact in front or a boundary line under a floor sensor,
back off for a random time, then turn in place by a random angle (away from
the side that saw the obstacle), then drive straight again (or turn first,
then back off: ``turn_first``). The escape
manoeuvre is a plain queue of timed wheel commands so other controllers (the
lamp's Algorithm I) reuse it.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import ClassVar

from agents.api import Action, AgentInfo, ControllerParams, Observation, PlatformSpec


@dataclass(frozen=True)
class EscapeParams(ControllerParams):
    controller: ClassVar[str] = "avoid"
    speed_fraction: float = 0.8
    """Cruise wheel speed as a fraction of the platform's limit."""
    backoff_s: tuple[float, float] = (0.2, 0.6)
    turn_rad: tuple[float, float] = (math.pi / 4, math.pi)
    front_half_angle_rad: float = math.radians(60)
    """Proximity sensors within this angle of straight ahead trigger an escape."""
    forward_s: tuple[float, float] | None = None
    """If set, a third leg: drive straight for a random time in the new direction (ended early by an
    obstacle in front), so the escape carries the robot past what blocked it."""
    turn_first: bool = False
    """On an obstacle, turn in place, then back off (seed 002's order for the lamp: the backoff then
    moves the robot sideways to the obstacle); otherwise back off, then turn. A line always makes the
    robot back off first: the floor sensors are at the front, so backing over a line goes unseen."""


class Escape:
    """Random backoff then random turn in place, as a queue of (ticks, wheels)."""

    def __init__(self, platform: PlatformSpec, period_s: float, rng, params: EscapeParams) -> None:
        self.platform, self.period_s, self.rng, self.p = platform, period_s, rng, params
        self.cruise = params.speed_fraction * platform.max_wheel_speed_rad_s
        self.plan: deque[tuple[int, tuple[float, float]]] = deque()
        angles = [abs(math.remainder(a, math.tau)) for a in platform.proximity_angles_rad]
        self.front = [i for i, a in enumerate(angles) if a <= params.front_half_angle_rad]
        self.rear = [i for i, a in enumerate(angles) if a >= math.pi - params.front_half_angle_rad]

    @property
    def active(self) -> bool:
        return bool(self.plan)

    def trigger(self, obs: Observation, use_floor: bool = True) -> bool:
        """Start an escape if an obstacle is close in front or (``use_floor``) a line is underneath."""
        spec = self.platform
        near = [i for i in self.front if spec.is_near(obs.proximity[i])]
        on_line = [j for j, v in enumerate(obs.floor) if v < spec.floor_line_threshold] if use_floor else []
        if not near and not on_line:
            return False
        if near:
            side = sum(math.sin(spec.proximity_angles_rad[i]) for i in near)
        else:  # floor sensors are numbered right to left across the front
            side = sum(j - (len(obs.floor) - 1) / 2 for j in on_line)
        direction = -1.0 if side > 0 else 1.0 if side < 0 else float(self.rng.choice((-1.0, 1.0)))
        # A line is seen by the front floor sensors only: back away from it before turning.
        self.start(direction, turn_first=self.p.turn_first and bool(near))
        return True

    def start(self, direction: float, turn_first: bool | None = None) -> None:
        """Queue a backoff of random duration and a turn of random angle (+1 = counter-clockwise)."""
        spec, w = self.platform, self.cruise
        backoff_s = self.rng.uniform(*self.p.backoff_s)
        angle = self.rng.uniform(*self.p.turn_rad)
        turn_rate = 2 * spec.wheel_radius_m * w / spec.axle_m  # rad/s when turning in place
        self.plan.clear()
        backoff = (max(1, round(backoff_s / self.period_s)), (-w, -w))
        turn = (max(1, round(angle / turn_rate / self.period_s)), (-direction * w, direction * w))
        first = self.p.turn_first if turn_first is None else turn_first
        self.plan.extend((turn, backoff) if first else (backoff, turn))
        if self.p.forward_s is not None:
            self.plan.append((max(1, round(self.rng.uniform(*self.p.forward_s) / self.period_s)), (w, w)))

    def next_wheels(self, obs: Observation | None = None) -> tuple[float, float]:
        """The next tick's wheel speeds. A backoff ends early when the rear sensors see something, a
        forward leg (and the escape) when the front ones do."""
        if obs is not None and self.plan:
            left, right = self.plan[0][1]
            if left < 0 and right < 0 and any(self.platform.is_near(obs.proximity[i]) for i in self.rear):
                self.plan.popleft()
            elif left > 0 and right > 0 and (any(self.platform.is_near(obs.proximity[i]) for i in self.front)
                                             or any(v < self.platform.floor_line_threshold for v in obs.floor)):
                self.plan.clear()
            if not self.plan:
                return (0.0, 0.0)
        ticks, wheels = self.plan[0]
        if ticks <= 1:
            self.plan.popleft()
        else:
            self.plan[0] = (ticks - 1, wheels)
        return wheels


class AvoidAgent:
    """Random walk with obstacle and boundary-line avoidance."""

    def __init__(self, **params) -> None:
        self.params = EscapeParams.of(params)

    def reset(self, info: AgentInfo) -> None:
        self.escape = Escape(info.platform, info.control_period_s, info.rng, self.params)

    def step(self, obs: Observation) -> Action:
        if not self.escape.active:
            self.escape.trigger(obs)
        if self.escape.active:
            return Action(wheels=self.escape.next_wheels(obs))
        return Action(wheels=(self.escape.cruise, self.escape.cruise))
