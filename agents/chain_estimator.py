"""Seed 000's remote teammate localization, on the Tail: three small networks applied along the chain.

Trained on 3-robot chains (Tail 1, Follower 2, Head 3), with features in the
Tail's frame at step t (seed 000 Sec. IX-A):

- ``ANN_x``: robot 2's pose at t and its position at t+1, both in 1@t -> x of robot 3 at t in 1@t;
- ``ANN_y``: the same plus x_3 -> y of robot 3;
- ``ANN_theta``: the same plus x_3, y_3 -> robot 2's heading change from t to t+1. The paper's target is
  the heading at t+1 in 1@t, which is the input heading plus this change; learning the change instead
  keeps the network's error from adding up as a bias at every step of the heading recursion (with the
  absolute target, headings drifted by about 0.01 rad per step here).

Applied recursively (Sec. IX-C): robot k acts as the Tail of robots k+1 and
k+2, so once robot k+1's positions at t and t+1 and headings of k and k+1 at
t are known (sensed or estimated), robot k+2's position at t and robot k+1's
heading at t+1 follow. Each level lags one step more. The estimator works in
the Tail's dead-reckoned frame (its odometry from the start), which chains
the paper's frame transformations; initial headings are known, as the paper
assumes. Intermittent communication replaces estimates by received true
poses at the step they describe.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from agents.mlp import MLP

Pose = tuple[float, float, float]


def relative(origin: Pose, point: tuple[float, float]) -> tuple[float, float]:
    """``point`` (world) in the frame of ``origin``."""
    dx, dy = point[0] - origin[0], point[1] - origin[1]
    c, s = math.cos(origin[2]), math.sin(origin[2])
    return (c * dx + s * dy, -s * dx + c * dy)


def absolute(origin: Pose, point: tuple[float, float]) -> tuple[float, float]:
    c, s = math.cos(origin[2]), math.sin(origin[2])
    return (origin[0] + c * point[0] - s * point[1], origin[1] + s * point[0] + c * point[1])


def features(tail: Pose, follower_t: Pose, follower_next: tuple[float, float]) -> list[float]:
    """ANN_x's five inputs: the follower's pose at t and position at t+1, in the tail's frame at t."""
    x, y = relative(tail, follower_t[:2])
    xn, yn = relative(tail, follower_next)
    return [x, y, math.remainder(follower_t[2] - tail[2], math.tau), xn, yn]


@dataclass
class ChainNets:
    x: MLP
    y: MLP
    theta: MLP

    def predict(self, inputs: list[float]) -> tuple[float, float, float]:
        x3 = float(self.x.predict(np.array(inputs))[0])
        y3 = float(self.y.predict(np.array([*inputs, x3]))[0])
        th = float(self.theta.predict(np.array([*inputs, x3, y3]))[0])
        return x3, y3, th


class TailEstimator:
    """Positions of robots 3..n (chain indices; 1 is the Tail) at past steps, in the Tail's odometric frame."""

    def __init__(self, nets: ChainNets, robots: int, initial_headings: dict[int, float]) -> None:
        self.nets, self.n = nets, robots
        self.pos: dict[int, dict[int, tuple[float, float]]] = {k: {} for k in range(1, robots + 1)}
        self.theta: dict[int, dict[int, float]] = {k: {0: h} for k, h in initial_headings.items()}
        self.known: set[tuple[int, int]] = set()  # (robot, step) given by communication: never overwritten
        self.next_step = dict.fromkeys(range(1, robots - 1), 0)

    def observe(self, step: int, tail_pose: Pose, follower_rel: tuple[float, float] | None) -> None:
        """The Tail's own (dead-reckoned) pose and robot 2's sensed position (its frame) at ``step``."""
        self.pos[1][step] = tail_pose[:2]
        self.theta[1][step] = tail_pose[2]
        if follower_rel is not None and (2, step) not in self.known:
            self.pos[2][step] = absolute(tail_pose, follower_rel)
        self._advance()

    def receive(self, step: int, tail_pose: Pose, true_rel: dict[int, Pose]) -> None:
        """True poses of robots (chain index -> pose in the Tail's true frame) at ``step``.

        Everything derived from ``step`` on is derived again from them (the frame arrives a step or more
        after the step it describes, when the estimates from that step are already made)."""
        for k in range(1, self.n - 1):
            if self.next_step[k] > step:
                for t in range(step, self.next_step[k]):
                    if (k + 2, t) not in self.known:
                        self.pos[k + 2].pop(t, None)
                    if (k + 1, t + 1) not in self.known:
                        self.theta.get(k + 1, {}).pop(t + 1, None)
                self.next_step[k] = step
        for k, (x, y, h) in true_rel.items():
            if k == 1:
                continue
            self.pos[k][step] = absolute(tail_pose, (x, y))
            self.theta.setdefault(k, {})[step] = math.remainder(tail_pose[2] + h, math.tau)
            self.known.add((k, step))
        self._advance()

    def _advance(self) -> None:
        for k in range(1, self.n - 1):  # robot k is the tail of (k+1, k+2)
            t = self.next_step[k]
            while True:
                tail_t = self._pose(k, t)
                follower_t = self._pose(k + 1, t)
                follower_next = self.pos[k + 1].get(t + 1)
                if tail_t is None or follower_t is None or follower_next is None:
                    break
                x3, y3, th = self.nets.predict(features(tail_t, follower_t, follower_next))
                if (k + 2, t) not in self.known:
                    self.pos[k + 2][t] = absolute(tail_t, (x3, y3))
                if (k + 1, t + 1) not in self.known:
                    self.theta.setdefault(k + 1, {})[t + 1] = math.remainder(follower_t[2] + th, math.tau)
                t += 1
            self.next_step[k] = t

    def _pose(self, k: int, t: int) -> Pose | None:
        p, h = self.pos[k].get(t), self.theta.get(k, {}).get(t)
        return None if p is None or h is None else (p[0], p[1], h)

    def estimate(self, k: int, step: int, tail_pose: Pose) -> tuple[float, float] | None:
        """Robot k's estimated position at ``step`` in the frame of ``tail_pose`` (the Tail then)."""
        p = self.pos[k].get(step)
        return None if p is None else relative(tail_pose, p)
