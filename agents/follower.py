"""Follow the nearest robot seen by the onboard camera: seed 001's leader-follower controller.

Seed 001 Sec. III-D: a proportional controller ``v_x = K_p x, v_y = K_p y``
on the relative position error. Here the error is the nearest detected
robot's position (``agents.camera_detector``, from the image alone) minus
the desired place ``follow_distance_m`` straight ahead; the holonomic
velocity is turned into the unicycle's forward speed and turn rate through
a point ``lookahead_m`` ahead of the axle (v = v_x, omega = v_y /
lookahead), clipped to the platform's speed. ``K_p = 73`` in the paper,
without units; read as cm/s per m of error it is 0.73 1/s, the default here.
With no robot in view the follower stops and turns towards where it last
saw one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

from agents.api import Action, AgentInfo, ControllerParams, Observation
from agents.camera_detector import CameraModel, detect


@dataclass(frozen=True)
class FollowerParams(ControllerParams):
    controller: ClassVar[str] = "follower"
    kp: float = 0.73
    """Seed 001's K_p = 73, read as cm/s per m of error (the module's docstring)."""
    follow_distance_m: float = 0.6
    lookahead_m: float = 0.2
    camera: dict = field(default_factory=dict)
    """The camera's calibration, ``CameraModel``'s fields (an unknown one is an error)."""


class FollowerAgent:
    def reset(self, info: AgentInfo) -> None:
        p = FollowerParams.of(info.params)
        self.spec = info.platform
        self.kp, self.distance, self.lookahead = float(p.kp), float(p.follow_distance_m), float(p.lookahead_m)
        self.camera = CameraModel.of(p.camera, "follower")
        self.last_side = 1.0
        self.detections: list[tuple[float, float, float] | None] = []
        """(t, x, y) of the robot followed at each tick, None when nothing was seen: for evaluation."""

    def report(self) -> dict:
        """What the scenario's metrics read after the run (JSON: plain floats, None where nothing was seen)."""
        return {"detections": [None if d is None else [float(v) for v in d] for d in self.detections]}

    def step(self, obs: Observation) -> Action:
        seen = detect(obs.camera, self.camera) if obs.camera is not None else []
        spec = self.spec
        if not seen:
            self.detections.append(None)
            return Action(wheels=spec.wheel_speeds(0.0, 0.5 * self.last_side))
        x, y = seen[0]
        self.detections.append((obs.t_s, x, y))
        self.last_side = 1.0 if y >= 0 else -1.0
        vmax = spec.max_speed_m_s
        v = max(-vmax, min(vmax, self.kp * (x - self.distance)))
        omega = self.kp * y / self.lookahead
        limit = 2 * vmax / spec.axle_m
        omega = max(-limit, min(limit, omega))
        return Action(wheels=spec.wheel_speeds(v, omega))
