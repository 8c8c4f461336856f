"""Drive a circle at constant speed: seed 001's leader ("moved along a circular path at 0.15 m/s")."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from agents.api import Action, AgentInfo, ControllerParams, Observation


@dataclass(frozen=True)
class CircleParams(ControllerParams):
    controller: ClassVar[str] = "circle"
    speed_m_s: float = 0.15
    """Seed 001's leader speed."""
    radius_m: float = 1.0


class CircleAgent:
    def reset(self, info: AgentInfo) -> None:
        p = CircleParams.of(info.params)
        self.wheels = info.platform.wheel_speeds(p.speed_m_s, p.speed_m_s / p.radius_m)  # counter-clockwise

    def step(self, obs: Observation) -> Action:
        return Action(wheels=self.wheels)
