"""Seed 004's simple robot: Wait, Long-Dist-Navigate, Short-Dist-Navigate, Sensor Net (Fig. 2).

No obstacle avoidance and no localization. In LDN it follows the red blob
of the robot ahead with its crude camera the way a CMUcam tracks a colour:
the centroid column of all red pixels in view gives the direction, and the
lowest red row (the blob's base on the floor, as ``agents.camera_detector``
ranges) the distance, kept at ``follow_m``; nearer than the base can be
seen, the top row of a blob of known height (``blob_top_m``) does. Two red robots in view pull the
centroid between them: the corner shaving the paper reports. a lost blob is sought by continuing the previous action for
``coast_s``, then panning from side to side (Sec. IV-B). In SDN it executes
each velocity command for its duration and stops. Every message is
acknowledged; a repeated one (its ACK was lost) is acknowledged again but
not executed twice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

from agents.api import Action, AgentInfo, ControllerParams, Observation
from agents.camera_detector import CameraModel, red_mask
from agents.deploy_wire import ACK, ADP, CMD, LDN, NAMES, RTW, SDN, SNDR, START, ack, incoming


@dataclass(frozen=True)
class DeploySimpleParams(ControllerParams):
    """``follow_m``, ``kp``, ``coast_s``: see the module docstring; ``blob_top_m``: the height of the top of the
    red blob the robot ahead carries; ``camera``: ``CameraModel`` fields."""

    controller: ClassVar[str] = "deploy_simple"
    follow_m: float = 0.8
    kp: float = 0.73
    coast_s: float = 1.0
    blob_top_m: float = 0.4
    camera: dict = field(default_factory=dict)


STATE_OF = {START: "ldn", LDN: "ldn", SDN: "sdn", RTW: "wait", SNDR: "sensor_net"}


class DeploySimpleAgent:
    def reset(self, info: AgentInfo) -> None:
        p = DeploySimpleParams.of(info.params)
        self.spec = info.platform
        self.follow_m = float(p.follow_m)
        self.kp = float(p.kp)
        self.coast_s = float(p.coast_s)
        self.blob_top_m = float(p.blob_top_m)
        """Height of the top of the red blob the robot ahead carries."""
        self.camera = CameraModel.of(p.camera, "deploy_simple")
        self.state = "wait"
        self.seen_sequences: set[tuple[int, int]] = set()
        self.command: tuple[float, float, float] | None = None
        self.last_wheels, self.lost_since = (0.0, 0.0), None
        self.log: list[tuple[float, str]] = []
        self.malformed = 0
        self.at_position = False

    def report(self) -> dict:
        return {"state": self.state, "malformed": self.malformed}

    def step(self, obs: Observation) -> Action:
        tx = []
        messages, malformed = incoming(obs.rx)
        self.malformed += malformed
        for frame, msg in messages:
            if msg.kind == ACK:
                continue
            tx.append(ack(frame, msg))
            key = (frame.source, msg.sequence)
            if key in self.seen_sequences:
                continue
            self.seen_sequences.add(key)
            self.log.append((obs.t_s, NAMES[msg.kind]))
            if msg.kind == CMD and self.state == "sdn":
                self.command = (msg.v_m_s, msg.omega_rad_s, obs.t_s + msg.duration_s)
            elif msg.kind == ADP:
                self.at_position = True
            elif msg.kind in STATE_OF and self.state != "sensor_net":
                self.state = STATE_OF[msg.kind]
                self.command = None
        wheels = getattr(self, "_" + self.state)(obs)
        self.last_wheels = wheels
        return Action(wheels=wheels, tx=tuple(tx))

    def _wait(self, obs: Observation):
        return (0.0, 0.0)

    def _sensor_net(self, obs: Observation):
        return (0.0, 0.0)

    def _sdn(self, obs: Observation):
        if self.command is None or obs.t_s >= self.command[2]:
            return (0.0, 0.0)
        return self.spec.wheel_speeds(self.command[0], self.command[1])

    def track(self, image) -> tuple[float, float] | None:
        """CMUcam-like colour tracking: (distance_m, bearing_rad) of the red pixels' centroid and base."""
        mask = red_mask(image)
        count = int(mask.sum())
        if count < 4:
            return None
        cam = self.camera
        f, cx, cy = cam.focal_px, (cam.width_px - 1) / 2, (cam.height_px - 1) / 2
        rows, cols = mask.nonzero()
        bearing = math.atan(-(float(cols.mean()) - cx) / f)
        if rows.max() < cam.height_px - 1:  # the blob's base on the floor is in view: range from it
            below = float(rows.max()) - cy
            distance = f * cam.camera_height_m / below if below > 0.5 else 10.0
        else:  # too close to see its base: range from its top
            above = cy - float(rows.min())
            distance = f * (self.blob_top_m - cam.camera_height_m) / above if above > 0.5 else 0.0
        return distance + cam.robot_radius_m + cam.camera_offset_m, bearing

    def _ldn(self, obs: Observation):
        seen = self.track(obs.camera) if obs.camera is not None else None
        if seen is None:
            if self.lost_since is None:
                self.lost_since = obs.t_s
            if obs.t_s - self.lost_since < self.coast_s:
                return self.last_wheels
            pan = 1.0 if int((obs.t_s - self.lost_since) / 2.0) % 2 == 0 else -1.0
            return self.spec.wheel_speeds(0.0, 0.6 * pan)
        self.lost_since = None
        distance, bearing = seen
        vmax = self.spec.max_speed_m_s
        v = max(0.0, min(0.5 * vmax, self.kp * (distance - self.follow_m)))
        omega = max(-1.5, min(1.5, 2.0 * bearing))
        return self.spec.wheel_speeds(v, omega)
