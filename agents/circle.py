"""Drive a circle at constant speed: seed 001's leader ("moved along a circular path at 0.15 m/s")."""

from __future__ import annotations

from agents.api import Action, AgentInfo, Observation


class CircleAgent:
    def reset(self, info: AgentInfo) -> None:
        speed = float(info.params.get("speed_m_s", 0.15))
        radius = float(info.params.get("radius_m", 1.0))
        self.wheels = info.platform.wheel_speeds(speed, speed / radius)  # counter-clockwise

    def step(self, obs: Observation) -> Action:
        return Action(wheels=self.wheels)
