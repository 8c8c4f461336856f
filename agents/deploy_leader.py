"""Seed 004's leader: navigate, assist, transition, return home (Fig. 3), with Table III's recoveries.

- Localization: odometry from the encoders, corrected once a second by
  matching the laser scan to the known map (``agents.scan_match``). A scan
  whose beams fall mostly (``crowded_fraction``) 0.3 m or more short of
  the map is skipped: robots crowding the laser say little about the map,
  and matching them would look like drift.
- Navigate (Long-Dist-Navigation): a wavefront plan (``agents.planner``) to
  the assist point of the first simple robot still in the chain, followed
  by pursuit of its waypoints; the simple robots chain behind by camera.
- Assist (Short-Dist-Navigation): SDN to that robot, RTW to the others; it
  detects the robot's marker (id, distance, orientation), estimates its
  global pose from its own, and sends a velocity command every ``s``
  (``command_s``) until the robot is within ``tolerance_m`` of its target;
  then ADP and SNDR, and LDN to the rest (Transition).
- Every message is acknowledged; ``retries`` unanswered sends is a
  communication failure.

Failure states (Table III) and what the leader does:
- can't reach waypoint (no progress for ``stuck_s``): put the laser's
  unexplained hits on the grid and re-plan; if that leaves no path, forget
  those marks (robots move) and plan on the map alone; no path even then:
  return home;
- lost simple robot: the leader stops whenever the robot behind is out of
  view or further back than ``wait_gap_m``; after ``lost_s`` of waiting it
  sends RTW to it and moves on to the next robot in the chain;
- leader camera failure: RTW to all, report, return home;
- simple robot motor failure (three commands running move it less than
  ``stall_m`` and turn it less than 0.15 rad, judged on half a second of
  averaged marker estimates), localization drift (scan residual over
  ``drift_residual_m`` three matches running, or over twice that once),
  can't detect marker (for ``marker_timeout_s``): if the robot is within
  ``close_enough_m`` of its target, SNDR as if deployed; else RTW; then the
  next robot. After drift the leader re-localizes with a wide search (an
  addition: the table only says what becomes of the simple robot);
- communication failure: return home.

Home is reached within ``home_radius_m`` of it: robots left waiting near
home can stand on the very spot. The paper gives none of the speeds,
time-outs and thresholds in ``DeployLeaderParams`` except ``command_s`` (its s, 0.5
to 3 s): they are approximate, and parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from agents.api import Action, AgentInfo, ControllerParams, Observation, TxFrame
from agents.deploy_wire import ACK, ADP, CMD, LDN, RTW, SDN, SNDR, START, Message, ack, incoming
from agents.planner import GridMap
from agents.scan_match import match, predicted_ranges


@dataclass(frozen=True, kw_only=True)
class DeployLeaderParams(ControllerParams):
    """The map and team the scenario hands over, then the speeds, time-outs and thresholds (approximate: the
    paper gives only ``command_s``, the module docstring says what each governs)."""

    controller: ClassVar[str] = "deploy_leader"
    walls: list
    """The map's wall segments, [[[x, y], [x, y]], ...]."""
    bounds_m: list
    """[x0, y0, x1, y1] of the map."""
    home: list
    """The leader's start pose [x, y, heading]."""
    team: list
    """[{"id", "target", "assist"}, ...] in deployment order."""
    next_teams: list = field(default_factory=list)
    """A campaign's later teams, in order, each like ``team``: back home after a team's mission, the leader
    takes the next one and waits for Start again (the paper: it "returns to its home position to pick up
    another team")."""
    v_m_s: float = 0.3
    too_close_m: float = 0.8
    home_radius_m: float = 0.8
    command_s: float = 1.0
    tolerance_m: float = 0.25
    close_enough_m: float = 1.0
    wait_gap_m: float = 1.8
    lost_s: float = 25.0
    stuck_s: float = 10.0
    marker_timeout_s: float = 20.0
    stall_m: float = 0.06
    drift_residual_m: float = 0.15
    retries: int = 4
    resend_s: float = 0.5
    crowded_fraction: float = 0.4
    laser_offset_m: float = 0.15
    laser_range_m: float = 8.0
    laser_fov_deg: float = 180.0
    inflate_m: float = 0.35
    planner_max_radius_m: float = 0.0
    """0: the shortest path; > 0: Player's wavefront cost, which keeps paths this far from walls where it
    can (``agents.planner``; Player's default 1 m)."""
    planner_dist_penalty: float = 1.0
    """Player's ``dist_penalty`` (its default 1.0)."""
    search_pan_rad_s: float = math.radians(20.0)
    """How fast the marker camera pans to find a lost marker (the paper: "slowly"; approximate)."""
    track_gain_1_s: float = 3.0
    """Pan rate per radian of the marker's offset from the image's centre while tracking it (approximate)."""
    pan_limit_rad: float = math.radians(100.0)
    """The pan unit's range either side of straight back (Sony EVI-D30)."""


class DeployLeaderAgent:
    def reset(self, info: AgentInfo) -> None:
        p = self.p = DeployLeaderParams.of(info.params)
        self.id, self.spec = info.robot_id, info.platform
        self.walls = np.array([[*a, *b] for a, b in p.walls], float)
        self.grid = GridMap([tuple(map(tuple, w)) for w in p.walls], tuple(p.bounds_m),
                            inflate_m=float(p.inflate_m), max_radius_m=float(p.planner_max_radius_m),
                            dist_penalty=float(p.planner_dist_penalty))
        self.home = tuple(p.home)
        self.pose = tuple(p.home)
        self.next_teams = [list(team) for team in p.next_teams]
        self.team_index = -1
        self.targets: dict[int, tuple[float, float]] = {}
        self.assists: dict[int, tuple[float, float]] = {}
        self.outcome: dict[int, dict] = {}
        self.last_seen: dict[int, float | None] = {}
        self.take_team(p.team)
        self.state, self.t_state = "wait", 0.0
        self.sequence, self.pending = 0, {}
        self.last_steps = None
        self.path: list[tuple[float, float]] = []
        self.events: list[tuple[float, str, int]] = []
        """(t, event, robot) in order: failures, recoveries, deployments, for the run's tables."""
        self.drift_count, self.stall_count, self.residual = 0, 0, 0.0
        self.estimate: dict[int, tuple[float, float, float]] = {}
        self.malformed, self.plans, self.replans, self.plan_failures = 0, 0, 0, 0
        self.home_reached = False
        self.waiting_since: float | None = None
        self.relocalizations, self.crowded_scans = 0, 0
        self.sweep, self.searches = 0.0, 0
        """The marker camera's search: its direction (0: not searching), and how many searches so far."""
        self.recent: list[tuple[float, int, tuple[float, float, float]]] = []
        """The last half second's marker estimates: averaged while assisting, to see through their noise."""
        self.angles = np.radians(np.linspace(-p.laser_fov_deg / 2, p.laser_fov_deg / 2, 37))

    def take_team(self, team: list) -> None:
        """The next team to deploy: its robots queue up, each with its target and assist point."""
        self.team_index += 1
        self.team = [dict(member) for member in team]  # {"id", "target", "assist"}
        self.queue = [m["id"] for m in self.team]
        for m in self.team:
            self.targets[m["id"]], self.assists[m["id"]] = tuple(m["target"]), tuple(m["assist"])
            self.outcome[m["id"]] = {"deployed": False, "failure": "", "sdn_s": None, "done_s": None,
                                     "chained": False, "messages_ok": True}
            self.last_seen[m["id"]] = None

    # --- messaging ------------------------------------------------------------------------------
    def send(self, to: int, kind: int, t: float, **fields) -> None:
        self.sequence += 1
        self.pending[self.sequence] = [to, Message(kind, self.sequence, **fields), t, 1]
        self.tx.append(TxFrame(self.pending[self.sequence][1].encode(), to))

    def receive(self, obs: Observation) -> None:
        messages, malformed = incoming(obs.rx)
        self.malformed += malformed
        for frame, msg in messages:
            if msg.kind == ACK:
                self.pending.pop(msg.acked, None)
            else:
                self.tx.append(ack(frame, msg))
                if msg.kind == START and self.state == "wait":
                    self.begin(obs.t_s)

    def resend(self, t: float) -> None:
        unanswered = None
        for seq, entry in list(self.pending.items()):
            to, msg, sent, tries = entry
            if t - sent < self.p.resend_s:
                continue
            if tries >= self.p.retries:
                del self.pending[seq]
                if to in self.outcome:
                    self.outcome[to]["messages_ok"] = False
                unanswered = to if unanswered is None else unanswered
                continue
            entry[2], entry[3] = t, tries + 1
            self.tx.append(TxFrame(msg.encode(), to))
        if unanswered is not None:
            self.fail("communication_failure", unanswered, t)

    # --- the loop -----------------------------------------------------------------------------------
    def report(self) -> dict:
        """The mission as the leader saw it, for the scenario's loop functions (``state``) and its metrics
        (JSON: the outcome by robot id as a string)."""
        number = lambda v: None if v is None else float(v)  # noqa: E731
        return {"state": self.state, "home_reached": bool(self.home_reached), "team_index": self.team_index,
                "teams_left": len(self.next_teams),
                "events": [[float(t), kind, int(robot)] for t, kind, robot in self.events],
                "outcome": {str(k): {**o, "sdn_s": number(o["sdn_s"]), "done_s": number(o["done_s"])}
                            for k, o in self.outcome.items()},
                "plans": self.plans, "replans": self.replans, "plan_failures": self.plan_failures,
                "relocalizations": self.relocalizations, "crowded_scans": self.crowded_scans,
                "marker_searches": self.searches,
                "pose": [float(v) for v in self.pose], "malformed": self.malformed}

    def step(self, obs: Observation) -> Action:
        self.tx: list[TxFrame] = []
        t = obs.t_s
        self.odometry(obs)
        if obs.tick % 10 == 0 and obs.laser:
            self.localize(obs, t)
        self.receive(obs)
        self.resend(t)
        if obs.fiducials is None and self.state in ("navigate", "assist"):
            self.fail("leader_camera_failure", self.queue[0] if self.queue else -1, t)
        elif obs.fiducials:
            for marker_id, d, bearing, orient in obs.fiducials:
                x, y, h = self.pose
                sight = h + bearing
                self.estimate[marker_id] = (x + d * math.cos(sight), y + d * math.sin(sight), sight + orient)
                self.last_seen[marker_id] = t
                self.recent.append((t, marker_id, self.estimate[marker_id]))
            self.recent = [r for r in self.recent if t - r[0] <= 0.5]
        wheels = getattr(self, "_" + self.state)(obs, t)
        return Action(wheels=wheels, tx=tuple(self.tx), camera_pan_rad_s=self.aim(obs, t))

    def aim(self, obs: Observation, t: float) -> float:
        """The marker camera's pan rate: keep the robot being led or assisted centred in the image; once its
        marker has been out of view for half a second, sweep slowly towards where it was last estimated, end
        to end of the unit's range, until it shows again (Sec. VII-D: the leader "having to slowly pan its
        camera to find it again"). With no robot to watch the camera returns to straight back."""
        pan = obs.camera_pan_rad
        if pan is None:
            return 0.0  # a fixed camera
        robot = self.queue[0] if self.queue and self.state in ("navigate", "assist") else None
        if robot is None:
            self.sweep = 0.0
            return -self.p.track_gain_1_s * pan
        for marker_id, _, bearing, _ in obs.fiducials or ():
            if marker_id == robot:
                self.sweep = 0.0
                return self.p.track_gain_1_s * math.remainder(bearing - math.pi - pan, math.tau)
        seen = self.last_seen.get(robot)
        if seen is not None and t - seen <= 0.5:
            return 0.0  # a frame or two without it: hold
        if not self.sweep:
            self.searches += 1
            est = self.estimate.get(robot)
            off = 1.0 if est is None else math.remainder(
                math.atan2(est[1] - self.pose[1], est[0] - self.pose[0]) - self.pose[2] - math.pi - pan, math.tau)
            self.sweep = 1.0 if off >= 0 else -1.0
        if abs(pan) >= self.p.pan_limit_rad - 1e-3 and self.sweep * pan > 0:
            self.sweep = -self.sweep  # the end of the range: sweep back
        return self.sweep * self.p.search_pan_rad_s

    def odometry(self, obs: Observation) -> None:
        steps = np.asarray(obs.wheel_steps, float)
        if self.last_steps is not None:
            dl, dr = (steps - self.last_steps) * math.tau * self.spec.wheel_radius_m / self.spec.steps_per_revolution
            x, y, h = self.pose
            ds, dh = (dl + dr) / 2, (dr - dl) / self.spec.axle_m
            self.pose = (x + ds * math.cos(h + dh / 2), y + ds * math.sin(h + dh / 2), math.remainder(h + dh, math.tau))
        self.last_steps = steps

    def localize(self, obs: Observation, t: float) -> None:
        p = self.p
        scan = np.asarray(obs.laser)
        expected = predicted_ranges(self.walls, np.array([self.pose]), self.angles, p.laser_range_m,
                                    p.laser_offset_m)[0]
        if np.mean(scan < expected - 0.3) > p.crowded_fraction:
            self.crowded_scans += 1
            return  # mostly robots close by: this scan says little about the map; keep to odometry
        self.pose, self.residual = match(self.walls, self.pose, np.asarray(obs.laser), self.angles,
                                         p.laser_range_m, p.laser_offset_m)
        self.drift_count = self.drift_count + 1 if self.residual > p.drift_residual_m else 0
        if self.drift_count >= 3 or self.residual > 2 * p.drift_residual_m:
            self.drift_count = 0
            # Recover as AMCL does from a kidnapping: a wide search (wider window, same matcher).
            self.pose, self.residual = match(self.walls, self.pose, np.asarray(obs.laser), self.angles,
                                             p.laser_range_m, p.laser_offset_m, window_m=1.5,
                                             window_rad=0.8, steps=13, rounds=5)
            self.relocalizations += 1
            if self.state in ("navigate", "assist"):
                self.fail("localization_drift", self.queue[0] if self.queue else -1, t)

    def go(self, state: str, t: float) -> None:
        self.state, self.t_state = state, t
        self.progress = (t, self.pose[:2])

    def begin(self, t: float) -> None:
        for k in self.queue:
            self.send(k, START, t)
            self.send(k, LDN, t)
        self.navigate_to_next(t)

    def navigate_to_next(self, t: float) -> None:
        if not self.queue:
            self.plan_to(self.home[:2], t, "return_home")
            return
        self.plan_to(self.assists[self.queue[0]], t, "navigate")

    def plan_to(self, goal, t: float, state: str) -> None:
        self.plans += 1
        path = self.grid.plan(self.pose[:2], tuple(goal))
        if path is None and not (self.grid.free == self.grid.static_free).all():
            # What the laser marked may have moved (robots do): forget it and try the map alone.
            self.grid.free[:] = self.grid.static_free
            path = self.grid.plan(self.pose[:2], tuple(goal))
        if path is None:
            self.plan_failures += 1
            self.events.append((t, "no_path", -1))
            if state != "return_home":
                self.plan_to(self.home[:2], t, "return_home")
            else:
                self.go("done", t)
            return
        self.path = path
        self.go(state, t)

    def fail(self, failure: str, robot: int, t: float) -> None:
        """Table III: diagnose, then recover."""
        self.events.append((t, failure, robot))
        if robot in self.outcome and not self.outcome[robot]["failure"]:
            self.outcome[robot]["failure"] = failure
        if failure in ("communication_failure", "leader_camera_failure"):
            for k in self.queue:  # every robot still waiting for its deployment is left where it is
                if not self.outcome[k]["failure"]:
                    self.outcome[k]["failure"] = failure
                if failure == "leader_camera_failure":
                    self.send(k, RTW, t)
            self.queue = []
            self.pending.clear()
            self.plan_to(self.home[:2], t, "return_home")
            return
        if failure == "lost_simple_robot":
            self.send(robot, RTW, t)
        else:  # motor failure, localization drift, can't detect marker
            est = self.estimate.get(robot)
            close = est is not None and math.dist(est[:2], self.targets[robot]) <= self.p.close_enough_m
            if close:
                self.send(robot, SNDR, t)
                self.outcome[robot]["deployed"] = True
                self.outcome[robot]["done_s"] = t
            else:
                self.send(robot, RTW, t)
        if robot in self.queue:
            self.queue.remove(robot)
        for k in self.queue:
            self.send(k, LDN, t)
        self.navigate_to_next(t)

    # --- states ----------------------------------------------------------------------------------
    def _wait(self, obs: Observation, t: float):
        return (0.0, 0.0)

    def _done(self, obs: Observation, t: float):
        return (0.0, 0.0)

    def follow_path(self, obs: Observation, t: float) -> tuple[float, float] | None:
        """Wheel speeds towards the next waypoint; None once the last is reached."""
        last = self.p.home_radius_m if self.state == "return_home" else 0.15
        while self.path and math.dist(self.pose[:2], self.path[0]) < (last if len(self.path) == 1 else 0.35):
            self.path.pop(0)
        if not self.path:
            return None
        x, y, h = self.pose
        wx, wy = self.path[0]
        err = math.remainder(math.atan2(wy - y, wx - x) - h, math.tau)
        ahead = [r for r, a in zip(obs.laser, self.angles, strict=False) if abs(a) < 0.35]
        blocked = bool(ahead) and min(ahead) < 0.45
        v = 0.0 if blocked else self.p.v_m_s * max(0.0, math.cos(err)) ** 2
        if t - self.progress[0] > self.p.stuck_s:
            if math.dist(self.pose[:2], self.progress[1]) < 0.1:
                self.replan(obs, t)
            self.progress = (t, self.pose[:2])
        return self.spec.wheel_speeds(v, max(-1.0, min(1.0, 1.5 * err)))

    def replan(self, obs: Observation, t: float) -> None:
        """Can't reach waypoint: mark what the laser sees but the map lacks, and plan again."""
        self.events.append((t, "cant_reach_waypoint", self.queue[0] if self.queue else -1))
        self.replans += 1
        x, y, h = self.pose
        predicted = predicted_ranges(self.walls, np.array([self.pose]), self.angles, self.p.laser_range_m,
                                     self.p.laser_offset_m)[0]
        ox, oy = x + self.p.laser_offset_m * math.cos(h), y + self.p.laser_offset_m * math.sin(h)
        for r, pr, a in zip(obs.laser, predicted, self.angles, strict=True):
            if r < pr - 0.3 and r < 3.0:
                self.grid.block((ox + r * math.cos(h + a), oy + r * math.sin(h + a)), 0.3)
        goal = self.path[-1] if self.path else (self.assists[self.queue[0]] if self.queue else self.home[:2])
        self.plan_to(goal, t, self.state)

    def _navigate(self, obs: Observation, t: float):
        robot = self.queue[0] if self.queue else None
        if robot is None:
            self.navigate_to_next(t)
            return (0.0, 0.0)
        seen = self.last_seen.get(robot)
        if seen is not None and t - seen < 1.0 and self.outcome[robot]["sdn_s"] is None:
            self.outcome[robot]["chained"] = True
        est = self.estimate.get(robot)
        gap = math.dist(est[:2], self.pose[:2]) if est is not None else math.inf
        in_view = seen is not None and t - seen < 3.0
        too_close = gap < self.p.too_close_m  # nearer than the marker camera can see: right behind
        if not (in_view or too_close) or (in_view and gap > self.p.wait_gap_m):
            if self.waiting_since is None:
                self.waiting_since = t
            if t - self.waiting_since > self.p.lost_s:
                self.waiting_since = None
                self.fail("lost_simple_robot", robot, t)
                return (0.0, 0.0)
            self.progress = (t, self.pose[:2])
            return (0.0, 0.0)  # let the chain catch up (or find out it is lost)
        self.waiting_since = None
        wheels = self.follow_path(obs, t)
        if wheels is not None:
            return wheels
        self.outcome[robot]["sdn_s"] = t
        self.send(robot, SDN, t)
        for k in self.queue[1:]:
            self.send(k, RTW, t)
        self.go("assist", t)
        self.assist = {"next_s": t + 0.5, "moves": [], "start_s": t}
        return (0.0, 0.0)

    def _assist(self, obs: Observation, t: float):
        robot = self.queue[0]
        a = self.assist
        if t < a["next_s"]:
            return (0.0, 0.0)
        seen = self.last_seen.get(robot)
        if seen is None or t - seen > 0.5:  # the marker is not in view now
            if t - max(seen if seen is not None else a["start_s"], a["start_s"]) > self.p.marker_timeout_s:
                self.fail("cant_detect_marker", robot, t)
            return (0.0, 0.0)
        x, y, h = self.averaged(robot)
        a["moves"].append((x, y, h))
        tx, ty = self.targets[robot]
        distance = math.hypot(tx - x, ty - y)
        if distance <= self.p.tolerance_m:
            self.send(robot, ADP, t)
            self.send(robot, SNDR, t)
            self.outcome[robot]["deployed"] = True
            self.outcome[robot]["done_s"] = t
            self.events.append((t, "deployed", robot))
            self.queue.pop(0)
            for k in self.queue:
                self.send(k, LDN, t)
            self.navigate_to_next(t)
            return (0.0, 0.0)
        if len(a["moves"]) >= 2 and (a.get("v", 0.0) > 0.04 or abs(a.get("omega", 0.0)) > 0.2):
            (x0, y0, h0), (x1, y1, h1) = a["moves"][-2], a["moves"][-1]
            still = math.hypot(x1 - x0, y1 - y0) < self.p.stall_m and abs(math.remainder(h1 - h0, math.tau)) < 0.15
            self.stall_count = self.stall_count + 1 if still else 0
            if self.stall_count >= 3:
                self.stall_count = 0
                self.fail("simple_motor_failure", robot, t)
                return (0.0, 0.0)
        err = math.remainder(math.atan2(ty - y, tx - x) - h, math.tau)
        v = 0.0 if abs(err) > 0.5 else min(0.2, max(0.05, 0.5 * distance))
        omega = max(-0.6, min(0.6, 1.0 * err))
        a["v"], a["omega"] = v, omega
        self.send(robot, CMD, t, v_m_s=v, omega_rad_s=omega, duration_s=self.p.command_s)
        a["next_s"] = t + self.p.command_s + 0.5
        return (0.0, 0.0)

    def averaged(self, robot: int) -> tuple[float, float, float]:
        """Mean of the robot's marker estimates over the last half second (the leader stands still then)."""
        mine = np.array([e for _, k, e in self.recent if k == robot])
        if len(mine) == 0:
            return self.estimate[robot]
        return (float(mine[:, 0].mean()), float(mine[:, 1].mean()),
                math.atan2(float(np.sin(mine[:, 2]).mean()), float(np.cos(mine[:, 2]).mean())))

    def _return_home(self, obs: Observation, t: float):
        wheels = self.follow_path(obs, t)
        if wheels is not None:
            return wheels
        self.home_reached = True
        self.events.append((t, "home", -1))
        fatal = any(kind in ("leader_camera_failure", "communication_failure") for _, kind, _ in self.events)
        self.go("face_home" if self.next_teams and not fatal else "done", t)
        return (0.0, 0.0)

    def _face_home(self, obs: Observation, t: float):
        """A campaign, back home: turn to the home heading, where the next team lines up behind, then take
        that team and wait for Start."""
        err = math.remainder(self.home[2] - self.pose[2], math.tau)
        if abs(err) > 0.05:
            return self.spec.wheel_speeds(0.0, max(-0.6, min(0.6, 1.5 * err)))
        self.take_team(self.next_teams.pop(0))
        self.go("wait", t)
        return (0.0, 0.0)
