"""Seed 003's pusher: the behaviour state machine of Chapter 4 (Fig. 14 and the pseudo-code of 4.3).

States: SEARCH, APPROACH, REPOSITION, READY_TO_PUSH, ALIGN_BOX,
COOPERATIVE_PUSH, BACKOFF, GO_AROUND_BOX and JERK. The robot sees only its
camera image (red markers on the box), its front, front-left and
front-right IR sensors, the Observer's pixel coordinates and its peer's
STATUS flag, both from the radio (``agents.box_wire``).

- D1, D2: pixel distances from the goal to the two markers; delta = |D1 - D2|.
  delta < delta_tau: the box faces the goal, push together; else align it.
- COOPERATIVE_PUSH: flag WAITING; when the peer is WAITING (or already
  PUSHING) push for T = clamp(push_s_per_px * mean(D1, D2), Tmin, Tmax);
  then compare with the Observer's next frame: still aligned and closer
  means push again, otherwise READY_TO_PUSH. A peer not ready within
  ``wait_timeout_s``, or the box moving (the front IR falls), means BACKOFF.
- ALIGN_BOX: when the peer is not ACTIVE, flag ACTIVE, push for
  ``align_push_s``, compare delta before and after: better and still
  misaligned, push again ("better" means by more than ``min_change_px``, the
  Observer's resolution: blob centroids are rounded to whole pixels and
  jitter by about one); aligned, READY_TO_PUSH; worse, yield to the peer
  for ``yield_s``. Two robots that go ACTIVE in the same instant settle it
  by id (the lower keeps pushing): the thesis does not say.
  A robot at the box (REPOSITION) holds still while its peer is ACTIVE, so
  that only one robot turns the box ("Else If (peer active) continue").
- BACKOFF: reverse ``backoff_m``; the third in a row is preceded by JERK
  (alternating pulses on the wheels).
- SEARCH: turn a random angle, drive ``probe_s`` (1 s) and read the
  Observer twice to learn the heading in its image, turn towards the box,
  drive 4 s, repeat. A downward-looking camera with rows counted downwards
  mirrors the floor, so an angle in the image is the negative of the turn.
- GO_AROUND_BOX: when the robot finds itself between box and goal (on the
  goal's side of the line through the two markers, in the Observer's
  image) it follows the box's outline, keeping it on its left, until it is
  behind. The thesis checks the side only in SEARCH; here READY_TO_PUSH
  checks it too, because a box turned by ALIGN can leave a docked robot on
  the goal's side, where every push (D1 = D2 still) drives the box away
  from the goal.

Numbers the thesis does not give (speeds, IR thresholds, time-outs,
``push_s_per_px``) are approximate and named as parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from agents.api import Action, AgentInfo, ControllerParams, Observation, TxFrame
from agents.box_wire import ACTIVE, INACTIVE, PUSHING, WAITING, ObserverPacket, StatusPacket
from agents.camera_detector import red_mask

SEARCH, APPROACH, REPOSITION, READY, ALIGN, COOP, BACKOFF, GO_AROUND, JERK = (
    "search", "approach", "reposition", "ready_to_push", "align_box", "cooperative_push", "backoff",
    "go_around_box", "jerk")
STATES = (SEARCH, APPROACH, REPOSITION, READY, ALIGN, COOP, BACKOFF, GO_AROUND, JERK)

@dataclass(frozen=True)
class BoxPusherParams(ControllerParams):
    """What each governs, and which are approximate, is in the module docstring."""

    controller: ClassVar[str] = "box_pusher"
    delta_tau_px: float = 30.0
    t_min_s: float = 4.0
    t_max_s: float = 6.0
    push_s_per_px: float = 0.02
    align_push_s: float = 2.0
    yield_s: float = 4.0
    wait_timeout_s: float = 10.0
    approach_timeout_s: float = 40.0
    reposition_timeout_s: float = 15.0
    ir_min: float = 250.0
    ir_max: float = 900.0
    ir_diff: float = 80.0
    ir_follow: float = 300.0
    approach_m_s: float = 0.08
    push_m_s: float = 0.06
    search_m_s: float = 0.1
    turn_rad_s: float = 1.0
    backoff_m: float = 0.05
    probe_s: float = 1.0
    go_s: float = 4.0
    min_blob_px: int = 20
    go_around_timeout_s: float = 60.0
    side_margin_px: float = 10.0
    min_change_px: float = 2.0
    observer_index: int = 0
    """My top marker's index in the Observer's robot list."""
    peer_id: int | None = None
    """The other pusher's robot id (None: the other of robots 0 and 1)."""


FRONT, FRONT_LEFT, LEFT, FRONT_RIGHT = 0, 1, 2, 7
"""Khepera IV IR sensor indices (sensor 0 ahead, counter-clockwise)."""


def red_runs(image: np.ndarray, min_px: int) -> tuple[float, int] | None:
    """Centre column and pixel count of the largest run of columns holding red, None if none."""
    counts = red_mask(image).sum(axis=0)
    edges = np.diff(np.concatenate([[0], (counts > 0).astype(np.int8), [0]]))
    best = None
    for a, z in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
        total = int(counts[a:z].sum())
        if total >= min_px and (best is None or total > best[1]):
            best = (float((counts[a:z] * np.arange(a, z)).sum() / total), total)
    return best


class BoxPusherAgent:
    def reset(self, info: AgentInfo) -> None:
        self.id, self.spec, self.rng = info.robot_id, info.platform, info.rng
        self.p = BoxPusherParams.of(info.params)
        self.me = int(self.p.observer_index)
        """My top marker's index in the Observer's robot list."""
        self.peer = 1 - self.id if self.p.peer_id is None else int(self.p.peer_id)
        self.state, self.entered, self.phase, self.phase_t = SEARCH, 0.0, "turn", 0.0
        self.status, self.peer_status, self.sequence = INACTIVE, INACTIVE, 0
        self.latest: ObserverPacket | None = None
        self.latest_t = -math.inf
        self.memo: dict[str, float] = {}
        self.backoffs_in_row, self.jerked = 0, False
        self.transitions: list[tuple[float, str, str]] = []
        self.malformed = 0
        self.pushes = {"cooperative": 0, "align": 0}
        self.width = None
        self.mirror = -1.0
        """Sign from an image angle to a floor turn (learned wrong? SEARCH flips it after a failed try)."""

    # --- plumbing --------------------------------------------------------------------------
    def report(self) -> dict:
        """For the thesis' metrics: the behaviour changes (time, from, to), pushes by kind, frames dropped."""
        return {"transitions": [[float(t), a, b] for t, a, b in self.transitions], "pushes": dict(self.pushes),
                "malformed": int(self.malformed)}

    def step(self, obs: Observation) -> Action:
        for frame in obs.rx:
            try:
                if frame.payload[:1] == b"\xb3":
                    self.latest, self.latest_t = ObserverPacket.decode(frame.payload), frame.t_s
                else:
                    status = StatusPacket.decode(frame.payload)
                    if status.robot_id == self.peer:
                        self.peer_status = status.status
            except ValueError:
                self.malformed += 1
        self.width = obs.camera.shape[1] if obs.camera is not None else 192
        red = red_runs(obs.camera, int(self.p.min_blob_px)) if obs.camera is not None else None
        wheels = getattr(self, "_" + self.state)(obs, red)
        self.sequence += 1
        status = StatusPacket(self.id, self.status, self.sequence).encode()
        return Action(wheels=wheels, tx=(TxFrame(status),))

    def go(self, state: str, t_s: float, phase: str = "") -> None:
        if state != self.state:
            self.transitions.append((t_s, self.state, state))
        self.state, self.entered, self.phase, self.phase_t = state, t_s, phase, t_s

    def set_phase(self, phase: str, t_s: float) -> None:
        self.phase, self.phase_t = phase, t_s

    def drive(self, v: float, omega: float = 0.0) -> tuple[float, float]:
        return self.spec.wheel_speeds(v, omega)

    def view(self) -> tuple[float, float, float] | None:
        """D1, D2 and delta from the latest complete Observer frame."""
        pkt = self.latest
        if pkt is None or not pkt.complete:
            return None
        d1, d2 = math.dist(pkt.marker1, pkt.goal), math.dist(pkt.marker2, pkt.goal)
        return d1, d2, abs(d1 - d2)

    def fresh(self, since_s: float) -> bool:
        return self.latest_t > since_s and self.view() is not None

    def aligned_with_box(self, obs: Observation) -> bool:
        ir = obs.proximity
        return ir[FRONT] >= self.p.ir_max and abs(ir[FRONT_LEFT] - ir[FRONT_RIGHT]) <= self.p.ir_diff

    def box_moved(self, obs: Observation) -> bool:
        return obs.proximity[FRONT] < 0.6 * self.p.ir_max

    # --- behaviours --------------------------------------------------------------------------
    def _search(self, obs: Observation, red) -> tuple[float, float]:
        t, p = obs.t_s, self.p
        if red is not None:
            self.go(GO_AROUND if self.wrong_side() else APPROACH, t, "turn")
            return self.drive(0.0)
        if obs.proximity[FRONT] >= p.ir_min and self.phase != "turn":
            self.memo["turn_s"] = float(self.rng.uniform(0.5, 2.0))
            self.set_phase("turn", t)
        own = self.latest.robots[self.me] if self.latest is not None and self.me < len(self.latest.robots) else None
        if self.phase == "turn":
            if "turn_s" not in self.memo:
                self.memo["turn_s"] = float(self.rng.uniform(0.0, math.pi) / p.turn_rad_s)
            if t - self.phase_t < self.memo["turn_s"]:
                return self.drive(0.0, p.turn_rad_s)
            self.memo.pop("turn_s")
            self.set_phase("probe", t)
            self.memo["probe_from"] = own
        if self.phase == "probe":
            if t - self.phase_t < p.probe_s:
                return self.drive(p.search_m_s)
            start, box = self.memo.get("probe_from"), self.box_centre()
            if start is None or own is None or box is None or math.dist(start, own) < 2:
                self.set_phase("go", t)  # nothing to aim with: keep exploring
            else:
                h = (own[0] - start[0], own[1] - start[1])
                g = (box[0] - own[0], box[1] - own[1])
                angle = math.atan2(h[0] * g[1] - h[1] * g[0], h[0] * g[0] + h[1] * g[1])
                self.memo["aim"] = self.mirror * angle
                self.memo["distance_before"] = math.dist(own, box)
                self.set_phase("aim", t)
        if self.phase == "aim":
            aim = self.memo.get("aim", 0.0)
            if t - self.phase_t < abs(aim) / p.turn_rad_s:
                return self.drive(0.0, math.copysign(p.turn_rad_s, aim))
            self.set_phase("go", t)
        if t - self.phase_t < p.go_s:
            return self.drive(p.search_m_s)
        box, before = self.box_centre(), self.memo.pop("distance_before", None)
        if before is not None and own is not None and box is not None and math.dist(own, box) > before:
            self.mirror = -self.mirror  # verify direction: we went the wrong way
        self.set_phase("probe", t)
        self.memo["probe_from"] = own
        return self.drive(p.search_m_s)

    def box_centre(self) -> tuple[float, float] | None:
        pkt = self.latest
        if pkt is None or pkt.marker1 is None or pkt.marker2 is None:
            return None
        return ((pkt.marker1[0] + pkt.marker2[0]) / 2, (pkt.marker1[1] + pkt.marker2[1]) / 2)

    def wrong_side(self) -> bool:
        """On the goal's side of the box: robot and goal on the same side of the line through the two markers.

        A camera's projection keeps points on the same side of a line, so the test holds in the warped
        image. A goal within ``side_margin_px`` of that line (the box points at it) has no wrong side, and a
        robot within it (at an end of the box) is on neither."""
        pkt = self.latest
        if pkt is None or not pkt.complete or self.me >= len(pkt.robots) or pkt.robots[self.me] is None:
            return False
        (ax, ay), (bx, by) = pkt.marker1, pkt.marker2
        length = math.hypot(bx - ax, by - ay)
        if length < 1:
            return False

        def side(q) -> float:  # signed distance from the markers' line, in pixels
            return ((bx - ax) * (q[1] - ay) - (by - ay) * (q[0] - ax)) / length
        goal, robot = side(pkt.goal), side(pkt.robots[self.me])
        margin = self.p.side_margin_px
        return abs(goal) > margin and math.copysign(1.0, goal) * robot > margin

    def _approach(self, obs: Observation, red) -> tuple[float, float]:
        t, p = obs.t_s, self.p
        if obs.proximity[FRONT] >= p.ir_min:
            self.go(REPOSITION, t)
            return self.drive(0.0)
        if t - self.entered > p.approach_timeout_s:
            self.go(BACKOFF, t)
            return self.drive(0.0)
        if red is None:
            self.go(SEARCH, t, "turn")
            return self.drive(0.0)
        error = (red[0] - (self.width - 1) / 2) / (self.width / 2)  # > 0: red on the right
        return self.drive(p.approach_m_s, -1.5 * error)

    def _reposition(self, obs: Observation, red) -> tuple[float, float]:
        t, p, ir = obs.t_s, self.p, obs.proximity
        if self.peer_status == ACTIVE:
            self.entered = t  # the peer is aligning the box: keep off it until it is done
            return self.drive(0.0)
        if t - self.entered > p.reposition_timeout_s:
            self.go(BACKOFF, t)
            return self.drive(0.0)
        if ir[FRONT] < 0.5 * p.ir_min:
            self.go(APPROACH if red is not None else SEARCH, t, "turn")
            return self.drive(0.0)
        if ir[FRONT] < p.ir_max:
            return self.drive(0.03, 0.002 * (ir[FRONT_LEFT] - ir[FRONT_RIGHT]))
        diff = ir[FRONT_LEFT] - ir[FRONT_RIGHT]
        if abs(diff) > p.ir_diff:
            pulse = int((t - self.entered) / 0.1) % 2 == 0  # JERK left or right: short pulses
            return self.drive(0.0, math.copysign(p.turn_rad_s, diff) if pulse else 0.0)
        self.go(READY, t)
        return self.drive(0.0)

    def _ready_to_push(self, obs: Observation, red) -> tuple[float, float]:
        t = obs.t_s
        if not self.aligned_with_box(obs):
            self.go(REPOSITION, t)
            return self.drive(0.0)
        view = self.view()
        if view is None:
            return self.drive(0.0)  # no Observer frame yet: wait for the stimulus
        if self.wrong_side():
            self.go(GO_AROUND, t, "turn")
            return self.drive(-self.p.approach_m_s)
        self.backoffs_in_row = 0
        self.go(COOP if view[2] < self.p.delta_tau_px else ALIGN, t, "wait")
        return self.drive(0.0)

    def push(self, obs: Observation) -> tuple[float, float]:
        ir = obs.proximity
        return self.drive(self.p.push_m_s, 0.002 * (ir[FRONT_LEFT] - ir[FRONT_RIGHT]))

    def _cooperative_push(self, obs: Observation, red) -> tuple[float, float]:
        t, p = obs.t_s, self.p
        if self.phase == "wait":
            self.status = WAITING
            if self.peer_status in (WAITING, PUSHING):
                d1, d2, _ = self.view()
                self.memo["before"] = (d1 + d2) / 2
                self.memo["push_s"] = min(p.t_max_s, max(p.t_min_s, p.push_s_per_px * (d1 + d2) / 2))
                self.status = PUSHING
                self.pushes["cooperative"] += 1
                self.set_phase("push", t)
            elif t - self.phase_t > p.wait_timeout_s or self.box_moved(obs):
                self.status = INACTIVE
                self.go(BACKOFF, t)
                return self.drive(0.0)
            else:
                return self.drive(0.0)
        if self.phase == "push":
            if t - self.phase_t < self.memo["push_s"]:
                return self.push(obs)
            self.status = INACTIVE
            self.set_phase("settle", t)
        if not self.fresh(self.phase_t + 0.2):
            return self.drive(0.0)
        d1, d2, delta = self.view()
        closer = (d1 + d2) / 2 < self.memo["before"] - p.min_change_px
        if closer and delta <= p.delta_tau_px and self.aligned_with_box(obs):
            self.set_phase("wait", t)
        else:
            self.go(READY, t)
        return self.drive(0.0)

    def _align_box(self, obs: Observation, red) -> tuple[float, float]:
        t, p = obs.t_s, self.p
        if self.phase == "wait":
            if self.peer_status in (ACTIVE, PUSHING):
                if self.box_moved(obs):
                    self.go(BACKOFF, t)
                return self.drive(0.0)
            self.status = ACTIVE
            self.memo["before"] = self.view()[2]
            self.set_phase("push", t)
        if self.phase == "push":
            if self.peer_status == ACTIVE and self.id > self.peer and t - self.phase_t < 0.3:
                self.status = INACTIVE  # both went active at once: the lower id keeps pushing
                self.set_phase("yield", t)
                return self.drive(0.0)
            if t - self.phase_t < p.align_push_s:
                return self.push(obs)
            self.pushes["align"] += 1
            self.set_phase("settle", t)
        if self.phase == "settle":
            if not self.fresh(self.phase_t + 0.2):
                return self.drive(0.0)
            delta = self.view()[2]
            if delta <= p.delta_tau_px:
                self.status = INACTIVE
                self.go(READY, t)
            elif delta < self.memo["before"] - p.min_change_px:
                self.memo["before"] = delta  # a positive change: keep aligning
                self.set_phase("push", t)
            else:
                self.status = INACTIVE
                self.set_phase("yield", t)
            return self.drive(0.0)
        if t - self.phase_t < p.yield_s:
            return self.drive(0.0)
        self.go(READY, t)
        return self.drive(0.0)

    def _backoff(self, obs: Observation, red) -> tuple[float, float]:
        t, p = obs.t_s, self.p
        if self.phase == "":
            self.backoffs_in_row += 1
            if self.backoffs_in_row >= 3 and not self.jerked:
                self.jerked = True
                self.go(JERK, t)
                return self.drive(0.0)
            self.set_phase("reverse", t)
        if t - self.phase_t < p.backoff_m / p.approach_m_s:
            return self.drive(-p.approach_m_s)
        if self.backoffs_in_row >= 3:
            self.backoffs_in_row, self.jerked = 0, False
        self.go(APPROACH if red is not None else SEARCH, t, "turn")
        return self.drive(0.0)

    def _jerk(self, obs: Observation, red) -> tuple[float, float]:
        t = obs.t_s
        pulse = int((t - self.entered) / 0.25)
        if pulse >= 4:
            self.go(BACKOFF, t, "reverse")
            return self.drive(0.0)
        return self.drive(0.0, (1 if pulse % 2 == 0 else -1) * 2 * self.p.turn_rad_s)

    def _go_around_box(self, obs: Observation, red) -> tuple[float, float]:
        t, p, ir = obs.t_s, self.p, obs.proximity
        if t - self.entered > p.go_around_timeout_s:
            self.go(SEARCH, t, "turn")
            return self.drive(0.0)
        if t - self.entered > 2.0 and not self.wrong_side():
            self.go(SEARCH, t, "turn")  # behind the box now: SEARCH turns towards the red
            return self.drive(0.0)
        if ir[FRONT] >= p.ir_min or ir[FRONT_LEFT] >= p.ir_min:
            return self.drive(0.0, -p.turn_rad_s)  # box ahead: turn right, keep it on the left
        if ir[LEFT] < 0.3 * p.ir_follow and ir[FRONT_LEFT] < 0.3 * p.ir_follow:
            if self.phase == "turn":
                return self.drive(p.search_m_s)  # not yet along the box: go on until it is felt
            return self.drive(0.05, 0.8)  # past a corner: curve left round it
        self.phase = "follow"
        return self.drive(p.search_m_s, 0.003 * (p.ir_follow - ir[LEFT]))
