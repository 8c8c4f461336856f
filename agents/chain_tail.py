"""The Tail with the estimator on board: chain rule, dead reckoning, range-and-bearing, radio updates.

The Tail follows robot 2 by the chain rule (``agents.chain``) and, every
tick, feeds its ``TailEstimator`` with its dead-reckoned pose (from its wheel
encoders) and robot 2's sensed position. A ``POSES`` frame over the radio
(every ``comm_every_steps`` in the intermittent-communication variant)
carries every robot's true pose at the step it names; the Tail passes them to
the estimator. The networks come in ``params["nets"]`` (plain lists).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import ClassVar

from agents.api import Action, AgentInfo, Observation
from agents.chain import ChainAgent, ChainParams
from agents.chain_estimator import ChainNets, TailEstimator, relative
from agents.mlp import MLP

POSES_HEADER = struct.Struct("<HB")  # step, robots
POSE = struct.Struct("<hhh")  # x, y in 0.1 mm, heading in 1e-4 rad


def pack_poses(step: int, poses: list[tuple[float, float, float]]) -> bytes:
    return POSES_HEADER.pack(step & 0xFFFF, len(poses)) + b"".join(
        POSE.pack(round(x * 1e4), round(y * 1e4), round(math.remainder(h, math.tau) * 1e4)) for x, y, h in poses)


def unpack_poses(payload: bytes) -> tuple[int, list[tuple[float, float, float]]] | None:
    if len(payload) < POSES_HEADER.size:
        return None
    step, n = POSES_HEADER.unpack_from(payload)
    if len(payload) != POSES_HEADER.size + n * POSE.size:
        return None
    poses = [POSE.unpack_from(payload, POSES_HEADER.size + i * POSE.size) for i in range(n)]
    return step, [(x / 1e4, y / 1e4, h / 1e4) for x, y, h in poses]


@dataclass(frozen=True, kw_only=True)
class ChainTailParams(ChainParams):
    controller: ClassVar[str] = "chain_tail"
    nets: dict
    """The trained estimator's three networks (``MLP.to_dict`` of x, y, theta)."""
    initial_headings: dict
    """Chain index -> heading each robot starts with, in the Tail's frame."""


class ChainTailAgent(ChainAgent):
    Params: ClassVar[type[ChainParams]] = ChainTailParams

    def reset(self, info: AgentInfo) -> None:
        super().reset(info)
        nets = self.p.nets
        self.nets = ChainNets(MLP.from_dict(nets["x"]), MLP.from_dict(nets["y"]), MLP.from_dict(nets["theta"]))
        headings = {int(k): float(v) for k, v in self.p.initial_headings.items()}
        self.estimator = TailEstimator(self.nets, self.n, headings)
        self.pose = (0.0, 0.0, 0.0)  # dead reckoning, from where the Tail started
        self.odometry: list[tuple[float, float, float]] = []
        self.last_steps: tuple[int, int] | None = None
        self.rad_per_step = 2 * math.pi / info.platform.steps_per_revolution

    def _dead_reckon(self, steps: tuple[int, int]) -> None:
        if self.last_steps is not None:
            s = self.spec
            dl = (steps[0] - self.last_steps[0]) * self.rad_per_step * s.wheel_radius_m
            dr = (steps[1] - self.last_steps[1]) * self.rad_per_step * s.wheel_radius_m
            x, y, h = self.pose
            mid = h + (dr - dl) / (2 * s.axle_m)
            self.pose = (x + (dl + dr) / 2 * math.cos(mid), y + (dl + dr) / 2 * math.sin(mid),
                         h + (dr - dl) / s.axle_m)
        self.last_steps = steps

    def report(self) -> dict:
        """For the scenario's errors: the estimate of every robot from 3 on at every step (None before the
        first), in the Tail's frame, and the dead-reckoned poses."""
        estimates = {}
        for k in range(3, self.n + 1):
            row = (self.estimator.estimate(k, t, pose) for t, pose in enumerate(self.odometry))
            estimates[str(k)] = [None if e is None else [float(e[0]), float(e[1])] for e in row]
        return {"estimates": estimates, "odometry": [[float(v) for v in pose] for pose in self.odometry]}

    def step(self, obs: Observation) -> Action:
        self._dead_reckon(obs.wheel_steps)
        self.odometry.append(self.pose)
        follower = self.neighbour(obs, 2)
        self.estimator.observe(obs.tick, self.pose, None if follower is None else (float(follower[0]),
                                                                                   float(follower[1])))
        for frame in obs.rx:
            decoded = unpack_poses(frame.payload)
            if decoded is None or decoded[0] >= len(self.odometry):
                continue
            step, poses = decoded
            ids = [self.ids[k] for k in range(1, self.n + 1)]
            if max(ids) >= len(poses):
                continue
            tail_true = poses[ids[0]]
            rel = {k: (*relative(tail_true, poses[robot_id][:2]), poses[robot_id][2] - tail_true[2])
                   for k, robot_id in enumerate(ids, start=1)}
            self.estimator.receive(step, self.odometry[step], rel)
        return super().step(obs)
