"""Random walk plus a periodic radio beacon: every robot broadcasts its id and a counter.

It is the traffic of the scale scenario (1 Hz beacons) and a minimal example
of a controller that talks: received beacons are counted per neighbour.
"""

from __future__ import annotations

import struct
from collections import Counter
from dataclasses import dataclass
from typing import ClassVar

from agents.api import Action, AgentInfo, Observation, TxFrame
from agents.avoid import AvoidAgent, EscapeParams

BEACON = struct.Struct("<BHI")  # magic, robot id, counter
BEACON_MAGIC = 0xBE


@dataclass(frozen=True)
class BeaconParams(EscapeParams):
    controller: ClassVar[str] = "beacon"
    beacon_period_s: float = 1.0
    """Time between two of this robot's beacons (seed 002's scale scenario: 1 Hz)."""


class BeaconAgent(AvoidAgent):
    def __init__(self, **params) -> None:
        self.params = BeaconParams.of(params)
        self.beacon_period_s = self.params.beacon_period_s

    def reset(self, info: AgentInfo) -> None:
        super().reset(info)
        self.robot_id = info.robot_id
        self.every_ticks = max(1, round(self.beacon_period_s / info.control_period_s))
        self.offset = int(info.rng.integers(self.every_ticks))  # robots do not beacon in lockstep
        self.sent = 0
        self.heard: Counter[int] = Counter()
        self.malformed = 0

    def step(self, obs: Observation) -> Action:
        for frame in obs.rx:
            if len(frame.payload) == BEACON.size and frame.payload[0] == BEACON_MAGIC:
                _, robot, _ = BEACON.unpack(frame.payload)
                self.heard[robot] += 1
            else:
                self.malformed += 1
        action = super().step(obs)
        if obs.tick % self.every_ticks == self.offset:
            self.sent += 1
            payload = BEACON.pack(BEACON_MAGIC, self.robot_id, self.sent)
            return Action(wheels=action.wheels, tx=(TxFrame(payload),))
        return action
