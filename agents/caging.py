"""Seed 000's caging behaviours: the Head circles an object it finds; the Tail, inferring that from its
estimate of the Head, circles the other way; when they meet, both become Followers and the ring closes.

The object is sensed like a robot, by the range-and-bearing sensor, as id
``OBJECT_ID`` at its centre, within the sensor radius of its surface. Around
it the desired circle has radius ``cage_radius_m``; circling means tracking
``u = speed * tangent + k_radial * (cage_radius - r) * outward`` (Head
counter-clockwise, Tail clockwise). Followers keep the chain rule, plus a
potential-field push away from the object inside ``cage_radius_m`` (seed
000: "a potential-field-based controller to avoid collisions").

The Tail's inference: over the last ``window_steps`` steps of its estimates
of the Head, split in thirds and averaged (the estimates are noisy), a turn
of more than ``turn_threshold_rad`` between the first and the second chord
means the Head is circling; the centre of the circle fitted to those
estimates (least squares), if its radius is plausible (under three cage
radii), is where the object should be. The Tail then heads for that
circle and circles clockwise; once it senses the object itself it circles
on its own reading. Head and Tail each switch to the Follower rule (a ring:
the Head's second neighbour is the Tail) when they sense each other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from agents.api import Action, AgentInfo, Observation
from agents.chain import ChainAgent, ChainParams
from agents.chain_estimator import relative
from agents.chain_tail import ChainTailAgent, ChainTailParams

OBJECT_ID = -1


def circling(rel_centre: np.ndarray, radius_m: float, speed: float, k_radial: float, clockwise: bool) -> np.ndarray:
    """Holonomic velocity (robot frame) that circles a centre at ``rel_centre`` at ``radius_m``, no faster than
    ``speed`` (so the chain behind keeps up)."""
    r = float(np.hypot(*rel_centre))
    outward = -rel_centre / max(r, 1e-9)
    tangent = np.array([outward[1], -outward[0]]) if not clockwise else np.array([-outward[1], outward[0]])
    u = speed * tangent + k_radial * (radius_m - r) * outward
    norm = float(np.hypot(*u))
    return u if norm <= speed else u * (speed / norm)


def fit_circle(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares (Kasa) circle through 2D points: centre, radius."""
    x, y = points[:, 0], points[:, 1]
    a = np.column_stack([2 * x, 2 * y, np.ones(len(x))])
    b = x ** 2 + y ** 2
    (cx, cy, c), *_ = np.linalg.lstsq(a, b, rcond=None)
    return np.array([cx, cy]), float(math.sqrt(max(c + cx ** 2 + cy ** 2, 0.0)))


@dataclass(frozen=True, kw_only=True)
class CagingParams(ChainParams):
    controller: ClassVar[str] = "caging"
    cage_radius_m: float
    """Radius of the circle around the object."""
    k_radial: float
    k_object: float


@dataclass(frozen=True, kw_only=True)
class CagingTailParams(ChainTailParams, CagingParams):
    controller: ClassVar[str] = "caging_tail"
    window_steps: int
    turn_threshold_rad: float
    assist: bool = True
    """Whether the Tail infers the caging from its estimates (False: it only follows)."""


def object_seen(obs: Observation) -> np.ndarray | None:
    for i, r, b in obs.neighbours:
        if i == OBJECT_ID:
            return np.array([r * math.cos(b), r * math.sin(b)])
    return None


class CagingHeadAgent(ChainAgent):
    Params: ClassVar[type[ChainParams]] = CagingParams

    def report(self) -> dict:
        return {"events": [[name, int(step)] for name, step in self.events]}

    def reset(self, info: AgentInfo) -> None:
        super().reset(info)
        self.state = "search"
        self.events: list[tuple[str, int]] = []

    def step(self, obs: Observation) -> Action:
        p, obj = self.p, object_seen(obs)
        if self.state == "search" and obj is not None:
            self.state = "circle"
            self.events.append(("head_found_object", obs.tick))
        if self.state == "circle" and self.neighbour(obs, 1) is not None:
            self.state = "ring"
            self.events.append(("head_met_tail", obs.tick))
        if self.state == "search":
            u = np.array([p.head_v_m_s, 0.0])
        elif self.state == "circle" and obj is not None:
            u = circling(obj, p.cage_radius_m, p.head_v_m_s, p.k_radial, clockwise=False)
        else:
            u = self.pull(obs, (self.n - 1, 1), p.k_f)  # the ring: the Tail is the second neighbour
        return self.track(u)


class CagingFollowerAgent(ChainAgent):
    Params: ClassVar[type[ChainParams]] = CagingParams

    def step(self, obs: Observation) -> Action:
        u = self.rule(obs)
        obj = object_seen(obs)
        if obj is not None:
            r = float(np.hypot(*obj))
            if r < self.p.cage_radius_m:
                u = u - self.p.k_object * (self.p.cage_radius_m - r) * obj / max(r, 1e-9)
        return self.track(u)


class CagingTailAgent(ChainTailAgent):
    Params: ClassVar[type[ChainParams]] = CagingTailParams

    def reset(self, info: AgentInfo) -> None:
        super().reset(info)
        self.state = "follow" if self.p.assist else "follow_only"
        self.events: list[tuple[str, int]] = []
        self.centre_estimate: np.ndarray | None = None  # in the Tail's odometric frame

    def report(self) -> dict:
        centre = None if self.centre_estimate is None else [float(v) for v in self.centre_estimate]
        return {"events": [[name, int(step)] for name, step in self.events], "centre_estimate": centre,
                "odometry": [[float(v) for v in pose] for pose in self.odometry]}

    def _infer(self, step: int) -> None:
        window = int(self.p.window_steps)
        est = self.estimator.pos[self.n]
        recent = [est[t] for t in range(step - window, step) if t in est]
        if len(recent) < window * 0.9:
            return
        pts = np.array(recent)
        a, b, c = (chunk.mean(axis=0) for chunk in np.array_split(pts, 3))  # averaged: estimates are noisy
        turn = math.remainder(math.atan2(*(c - b)[::-1]) - math.atan2(*(b - a)[::-1]), math.tau)
        if abs(turn) > self.p.turn_threshold_rad:
            centre, radius = fit_circle(pts)
            if radius < 3 * self.p.cage_radius_m:
                self.centre_estimate = centre
                self.state = "approach"
                self.events.append(("tail_inferred_caging", step))

    def step(self, obs: Observation) -> Action:
        action = super().step(obs)  # dead reckoning and the estimator, and the follow rule
        p = self.p
        if self.state == "follow":
            self._infer(obs.tick)
        obj = object_seen(obs)
        if self.state == "approach" and obj is not None:
            self.state = "circle"
            self.events.append(("tail_found_object", obs.tick))
        if self.state in ("approach", "circle") and self.neighbour(obs, self.n) is not None:
            self.state = "ring"
            self.events.append(("tail_met_head", obs.tick))
        if self.state == "approach":
            centre = np.array(relative(self.pose, tuple(self.centre_estimate)))
            u = circling(centre, p.cage_radius_m, p.head_v_m_s, p.k_radial, clockwise=True)
        elif self.state == "circle" and obj is not None:
            u = circling(obj, p.cage_radius_m, p.head_v_m_s, p.k_radial, clockwise=True)
        elif self.state == "ring":
            u = self.pull(obs, (2, self.n), p.k_f)
        else:
            return action
        return self.track(u)
