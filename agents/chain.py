"""Seed 000's chain formation: Head, Follower and Tail motion rules on a range-and-bearing sensor.

Robot 1 is the Tail, robot n the Head, robots 2..n-1 Followers (seed 000
Sec. VIII). Each rule is a holonomic reference velocity in the robot's own
frame, from the sensed positions of its chain neighbours (ids from the
range-and-bearing sensor, ``Observation.neighbours``):

- Head: as in the paper's data collection, a linear and angular velocity
  from a predetermined schedule (the paper's ``p' = T_h - p`` towards a
  target is not built; the caging Head, ``agents.caging``, drives straight
  until it senses the object);
- Follower: ``p'_i = k_f ((|p_i - p_{i-1}| - d)(p_{i-1} - p_i) + (|p_i - p_{i+1}| - d)(p_{i+1} - p_i))``;
- Tail: ``p'_1 = k_t (|p_1 - p_2| - d)(p_2 - p_1)``.

A unicycle tracks the holonomic velocity ``u`` through a point
``projection_m`` ahead of its axle (the Robotarium's single-integrator to
unicycle mapping): ``v = u_x``, ``omega = u_y / projection_m``, in the
robot's frame, then clipped to the platform's wheel speeds. A neighbour out
of sensor range contributes nothing. d, k_f, k_t and the Head's velocities
are not given numerically in the paper: approximate defaults.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from agents.api import Action, AgentInfo, ControllerParams, Observation


@dataclass(frozen=True, kw_only=True)
class ChainParams(ControllerParams):
    """The chain rule's constants (approximate: the module docstring) and the robot's place in the chain."""

    controller: ClassVar[str] = "chain"
    index: int
    """Chain index: 1 is the Tail, ``robots`` the Head."""
    robots: int
    ids: dict = field(default_factory=dict)
    """Chain index -> robot id, for reading the range-and-bearing sensor."""
    d_m: float = 0.08
    k_f: float = 30.0
    k_t: float = 20.0
    projection_m: float = 0.05
    head_v_m_s: float = 0.04
    head_schedule: list = field(default_factory=lambda: [[0.0, 0.0]])
    """[[from_s, omega_rad_s], ...], the Head's turn rate from each time on."""


def attraction(rel: np.ndarray, d_m: float) -> np.ndarray:
    """(|Δ| - d) Δ for a neighbour at relative position Δ."""
    return (float(np.hypot(*rel)) - d_m) * rel


class ChainAgent:
    Params: ClassVar[type[ChainParams]] = ChainParams

    def reset(self, info: AgentInfo) -> None:
        p = self.Params.of(info.params)
        self.p, self.spec = p, info.platform
        self.index, self.n = int(p.index), int(p.robots)  # 1 = Tail, n = Head
        self.ids = {int(k): int(v) for k, v in p.ids.items()}  # chain index -> robot id

    def neighbour(self, obs: Observation, chain_index: int) -> np.ndarray | None:
        robot_id = self.ids.get(chain_index)
        for i, r, b in obs.neighbours:
            if i == robot_id:
                return np.array([r * math.cos(b), r * math.sin(b)])
        return None

    def rule(self, obs: Observation) -> np.ndarray:
        p, i = self.p, self.index
        if i == self.n:  # Head
            return np.array([p.head_v_m_s, self.head_omega(obs.t_s) * p.projection_m])
        if i == 1:  # Tail
            return self.pull(obs, (2,), p.k_t)
        return self.pull(obs, (i - 1, i + 1), p.k_f)

    def pull(self, obs: Observation, chain_indices: tuple[int, ...], gain: float) -> np.ndarray:
        """The spacing rule's velocity from the given chain neighbours (one out of range adds nothing)."""
        u = np.zeros(2)
        for j in chain_indices:
            rel = self.neighbour(obs, j)
            if rel is not None:
                u += gain * attraction(rel, self.p.d_m)
        return u

    def head_omega(self, t_s: float) -> float:
        omega = 0.0
        for start, value in self.p.head_schedule:
            if t_s >= start:
                omega = value
        return float(omega)

    def track(self, u: np.ndarray) -> Action:
        """Wheels that track the holonomic velocity ``u`` (robot frame) through the projection point."""
        return Action(wheels=self.spec.wheel_speeds(float(u[0]), float(u[1]) / self.p.projection_m))

    def step(self, obs: Observation) -> Action:
        return self.track(self.rule(obs))
