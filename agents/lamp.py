"""Algorithm I of seed 002: layered nearest-neighbour control of the table lamp.

Every tracker packet carries all robots' positions (1 cm) and the current
target (its command byte: 0 = random walk, k = the k-th configuration). On
each packet the robot re-calibrates its odometry and, if the target is a
configuration, picks the nearest unfilled position of the lowest layer that
is not yet complete, then turns in place towards it and drives straight.
On an obstacle it makes a random backoff (0.2-0.6 s) and a random turn in
place (45-180 degrees away from the obstacle), then drives straight for a
random 0.5-2 s before it re-attempts its target: without that leg, turning
straight back to the target would bring it to the same blockade forever
(the paper counts on "the stochastic nature of the control primitives" to
get around blockades; the ranges are our choice, and ``escape_turn_first``
gives the paper's literal order, turn then backoff). A boundary line under the floor sensors makes it back off and turn
when it is heading away from its target; heading towards it, it crosses
(it is coming back from outside, where a backoff may have carried it). Its heading comes from the
difference between successive fixes after straight driving, and from
odometry in between. It stops when it is on its position.

Choices the paper leaves open (all parameters):
- A fix is ``fix_age_s`` old when it arrives (tracker latency, radio,
  control tick); the robot adds the odometry displacement since then.
- Near its target (``final_approach_m``) the robot ignores its IR sensors,
  or it could never slot in beside a neighbour 3 cm away.
- A position counts as filled when a robot's fix is within
  ``fill_tolerance_m`` of it; the robot itself stops within ``arrive_m``.
- Relayed scheme: only the relay robot listens to the basestation; it
  rebroadcasts each packet once, at its next tick; the others act only on
  relayed copies. With ``handover_s`` set, when no relayed packet has been
  heard for ``handover_s`` times a robot's rank after the current relay, that
  robot takes over the relay role (an option, not in the paper).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from itertools import repeat
from typing import ClassVar

from agents.api import Action, AgentInfo, ControllerParams, Observation, TxFrame
from agents.avoid import Escape, EscapeParams
from agents.position_wire import DEFAULT_LAYOUT, PacketLayout, PositionPacket

BASESTATION = 0xFFFD


@dataclass(frozen=True)
class Slot:
    x_m: float
    y_m: float
    heading_rad: float
    layer: int


def filled_slots(others: list[tuple[float, float]], slots: list[Slot], fill_tolerance_m: float) -> list[bool]:
    """Whether someone else stands on each slot: it changes only when a packet brings new positions, so the
    agent keeps it between packets instead of testing every pair at every tick."""
    if not others:
        return [False] * len(slots)
    n = len(others)
    return [min(map(math.dist, others, repeat((s.x_m, s.y_m), n))) < fill_tolerance_m for s in slots]


def open_slots(slots: list[Slot], filled: list[bool]) -> list[Slot]:
    """The unfilled slots of the lowest layer not yet complete, in their order: what a robot may take. Like
    ``filled``, it changes only when a packet brings new positions."""
    open_layers = [s.layer for s, f in zip(slots, filled, strict=True) if not f]
    if not open_layers:
        return []  # every position is taken by someone else
    current = min(open_layers)
    return [s for s, f in zip(slots, filled, strict=True) if s.layer == current and not f]


def allocate(me: tuple[float, float], others: list[tuple[float, float]], slots: list[Slot],
             fill_tolerance_m: float, filled: list[bool] | None = None,
             candidates: list[Slot] | None = None) -> Slot | None:
    """Layered nearest-neighbour allocation from one robot's point of view (``filled``: ``filled_slots`` of
    ``others``, and ``candidates``: ``open_slots`` of those, if known already)."""
    if not slots:
        return None
    if candidates is None:
        if filled is None:
            filled = filled_slots(others, slots, fill_tolerance_m)
        candidates = open_slots(slots, filled)
    if not candidates:
        return None
    distances = [math.dist(me, (s.x_m, s.y_m)) for s in candidates]
    nearest = min(distances)
    # Holding an available position nobody else fills: stay on it.
    if nearest < fill_tolerance_m:
        return candidates[next(k for k, d in enumerate(distances) if d < fill_tolerance_m)]
    if distances.count(nearest) == 1:  # (a tie is rare: it alone needs the slots' coordinates to break it)
        return candidates[distances.index(nearest)]
    best = min(range(len(candidates)), key=lambda k: (distances[k], candidates[k].x_m, candidates[k].y_m))
    return candidates[best]


@dataclass(frozen=True)
class LampAgentParams(ControllerParams):
    """What the lamp scenario hands each robot; the motion constants are approximate (the module docstring)."""

    controller: ClassVar[str] = "lamp"
    targets: dict = field(default_factory=dict)
    """Layer -> the configuration's slots as [x_m, y_m, heading_rad, layer] (layer 1: the first phase)."""
    robots: int = 10
    scheme: str = "direct"
    """``direct`` (fixes from the basestation) or ``relayed`` (from robot ``relay``)."""
    relay: int = 0
    basestation: int = BASESTATION
    """The basestation's radio address."""
    layout: dict = field(default_factory=dict)
    """The position packet's layout (``PacketLayout.as_dict``); {}: ``DEFAULT_LAYOUT``."""
    fill_tolerance_m: float = 0.03
    arrive_m: float = 0.012
    final_approach_m: float = 0.06
    fix_age_s: float = 0.25
    turn_threshold_rad: float = 0.25
    handover_s: float | None = None
    speed_fraction: float = 0.8
    escape_turn_rad: tuple[float, float] = (math.pi / 4, math.pi)
    escape_backoff_s: tuple[float, float] = (0.2, 0.6)
    escape_forward_s: tuple[float, float] | None = (0.5, 2.0)
    escape_turn_first: bool = False


class LampAgent:
    def __init__(self, **params) -> None:
        p = self.params = LampAgentParams.of(params)
        if p.scheme not in ("direct", "relayed"):
            raise ValueError(f"scheme must be 'direct' or 'relayed', got {p.scheme!r}")
        self.targets = {int(k): [Slot(x, y, h, int(layer)) for x, y, h, layer in v] for k, v in p.targets.items()}
        self.robots, self.scheme, self.relay, self.basestation = p.robots, p.scheme, p.relay, p.basestation
        self.layout = PacketLayout.of(p.layout) if p.layout else DEFAULT_LAYOUT
        self.fill_tolerance_m, self.arrive_m = p.fill_tolerance_m, p.arrive_m
        self.final_approach_m, self.fix_age_s, self.turn_threshold_rad = (p.final_approach_m, p.fix_age_s,
                                                                          p.turn_threshold_rad)
        self.handover_s = p.handover_s
        self.escape_params = EscapeParams(speed_fraction=p.speed_fraction, turn_rad=tuple(p.escape_turn_rad),
                                          backoff_s=tuple(p.escape_backoff_s), turn_first=p.escape_turn_first,
                                          forward_s=tuple(p.escape_forward_s) if p.escape_forward_s else None)

    def set_targets(self, layer: int, slots: list) -> None:
        """The slots of ``layer`` ([x_m, y_m, heading_rad, layer] each), as if the agent had been made with them:
        only before the layer's command has arrived (``runs.branching``: runs that share their start with
        other configurations get theirs where the start ends)."""
        if self.command >= layer:
            raise ValueError(f"layer {layer}'s command has arrived already")
        self.targets[int(layer)] = [Slot(x, y, h, int(lay)) for x, y, h, lay in slots]

    def reset(self, info: AgentInfo) -> None:
        self.id, self.spec = info.robot_id, info.platform
        self.escape = Escape(info.platform, info.control_period_s, info.rng, self.escape_params)
        self.cruise = self.escape.cruise
        self.metres_per_step = math.tau * self.spec.wheel_radius_m / self.spec.steps_per_revolution
        self.axle_m = self.spec.axle_m
        self.x = self.y = self.heading = 0.0
        self.localized = False
        self.steps: tuple[int, int] | None = None
        self.history: deque[tuple[float, float, float]] = deque()  # (t, x, y) odometry, for fix ageing
        self.last_fix: tuple[float, float] | None = None
        self.last_fix_t = -math.inf
        self.last_turn_t = 0.0
        self.command = 0
        self.others: list[tuple[float, float]] = []
        self._filled: tuple[list[Slot], list[bool], list[Slot]] | None = None
        self._allocated: tuple[tuple | None, tuple[float, float], Slot | None] = (None, (math.nan, math.nan), None)
        self.last_sequence: int | None = None
        self.last_packet_t = 0.0
        self.to_relay: list[bytes] = []
        self.malformed = 0
        self.target: Slot | None = None

    # --- sensing ------------------------------------------------------------------
    def _odometry(self, obs: Observation) -> None:
        steps = obs.wheel_steps
        if self.steps is not None:
            dl = (steps[0] - self.steps[0]) * self.metres_per_step
            dr = (steps[1] - self.steps[1]) * self.metres_per_step
            d, dtheta = (dl + dr) / 2, (dr - dl) / self.axle_m
            middle = self.heading + dtheta / 2
            self.x += d * math.cos(middle)
            self.y += d * math.sin(middle)
            self.heading = math.remainder(self.heading + dtheta, math.tau)
        self.steps = steps
        t_s, history = obs.t_s, self.history
        history.append((t_s, self.x, self.y))
        horizon = t_s - 2.0
        while history[0][0] < horizon:  # (never empties it: the entry just added is the newest)
            history.popleft()

    def _accepts(self, source: int) -> bool:
        if self.scheme == "direct" or self.relay == self.id:
            return source == self.basestation
        return source != self.basestation

    def _receive(self, obs: Observation) -> None:
        for frame in obs.rx:
            try:
                packet = PositionPacket.decode(frame.payload, self.layout)
            except ValueError:
                self.malformed += 1
                continue
            if not self._accepts(frame.source):
                continue
            if self.scheme == "relayed" and frame.source != self.basestation:
                self.relay = frame.source  # whoever relays is the relay (handover)
            if packet.sequence == self.last_sequence:
                continue
            self.last_sequence, self.last_packet_t = packet.sequence, obs.t_s
            if self.scheme == "relayed" and self.relay == self.id:
                self.to_relay.append(frame.payload)
            self._apply(packet, obs.t_s)

    def _apply(self, packet: PositionPacket, t_s: float) -> None:
        self.command = packet.command
        self.others = [p for i, p in enumerate(packet.positions) if i != self.id and p is not None]
        self._filled = None  # filled_slots is for the old others
        fix = packet.positions[self.id] if self.id < len(packet.positions) else None
        if fix is None:
            return
        # Heading from successive fixes, if the robot drove straight all the while.
        if (self.last_fix is not None and self.last_turn_t < self.last_fix_t - self.fix_age_s
                and math.dist(fix, self.last_fix) > 0.02):
            self.heading = math.atan2(fix[1] - self.last_fix[1], fix[0] - self.last_fix[0])
        self.last_fix, self.last_fix_t = fix, t_s
        # The fix shows where the robot was fix_age_s ago: add what odometry says it moved since.
        then = next(((x, y) for t, x, y in reversed(self.history) if t <= t_s - self.fix_age_s), (self.x, self.y))
        dx, dy = fix[0] - then[0], fix[1] - then[1]  # the correction, applied to the whole odometry track
        self.x, self.y = self.x + dx, self.y + dy
        self.history = deque([(t, x + dx, y + dy) for t, x, y in self.history])  # (a list: faster than a generator)
        self.localized = True

    def _handover(self, t_s: float) -> None:
        if self.handover_s is None or self.scheme != "relayed" or self.relay == self.id:
            return
        rank = (self.id - self.relay) % self.robots
        if t_s - self.last_packet_t > self.handover_s * rank:
            self.relay = self.id
            self.last_packet_t = t_s

    # --- acting ---------------------------------------------------------------------
    def step(self, obs: Observation) -> Action:
        self._odometry(obs)
        if obs.rx:
            self._receive(obs)
        self._handover(obs.t_s)
        tx = ()
        if self.to_relay:
            tx = tuple(TxFrame(p) for p in self.to_relay)
            self.to_relay.clear()
        return Action(wheels=self._wheels(obs), tx=tx)

    def _wheels(self, obs: Observation) -> tuple[float, float]:
        slots = self.targets.get(self.command)
        if not slots or not self.localized:
            self.target = None
            return self._random_walk(obs)
        if self._filled is None or self._filled[0] is not slots:
            filled = filled_slots(self.others, slots, self.fill_tolerance_m)
            self._filled = (slots, filled, open_slots(slots, filled))
        # The allocation depends on the robot's estimate and the open slots alone: a robot at rest (no wheel
        # step, no new fix) keeps its answer rather than asking again at every tick.
        me = (self.x, self.y)
        asked, at, target = self._allocated
        if asked is not self._filled or at != me:
            target = allocate(me, self.others, slots, self.fill_tolerance_m, *self._filled[1:])
            self._allocated = (self._filled, me, target)
        self.target = target
        if self.target is None:
            return (0.0, 0.0)
        dx, dy = self.target.x_m - self.x, self.target.y_m - self.y
        distance = math.hypot(dx, dy)
        if self.escape.active:
            return self._escaping(obs)
        if distance < self.arrive_m:
            return (0.0, 0.0)
        if distance > self.final_approach_m and self.escape.trigger(obs, use_floor=False):
            return self._escaping(obs)
        if self._leaving_area(obs):
            self.escape.start(float(self.escape.rng.choice((-1.0, 1.0))), turn_first=False)
            return self._escaping(obs)
        error = math.remainder(math.atan2(dy, dx) - self.heading, math.tau)
        if abs(error) > self.turn_threshold_rad:
            self.last_turn_t = obs.t_s
            w = self.cruise * min(1.0, max(0.3, abs(error)))
            return (-w, w) if error > 0 else (w, -w)
        v = self.cruise * min(1.0, max(0.25, distance / self.final_approach_m))
        return (v, v)

    def _leaving_area(self, obs: Observation) -> bool:
        """A line under the floor sensors while heading away from the targets: turn back.

        Heading towards the targets the robot crosses the line: it is returning
        from outside (a backoff can carry it over the line unseen).
        """
        if not any(v < self.spec.floor_line_threshold for v in obs.floor) or self.target is None:
            return False
        towards = math.atan2(self.target.y_m - self.y, self.target.x_m - self.x)
        return abs(math.remainder(towards - self.heading, math.tau)) > math.pi / 2

    def _escaping(self, obs: Observation) -> tuple[float, float]:
        left, right = self.escape.next_wheels(obs)
        if left != right:
            self.last_turn_t = obs.t_s
        return (left, right)

    def _random_walk(self, obs: Observation) -> tuple[float, float]:
        if not self.escape.active:
            self.escape.trigger(obs)
        if self.escape.active:
            return self._escaping(obs)
        return (self.cruise, self.cruise)
