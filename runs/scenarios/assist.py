"""Seed 004: a leader deploys sensor-limited robots through a building of rooms and doorways.

The map (``building``; ``runs.scenarios.assist_buildings``, approximate: the
paper's environment of Fig. 1 is not given) is a corridor between two walls
with doorways into rooms, and a second way round a blocked corridor doorway:
``rooms`` (12 x 8 m, 1 m doorways) or ``offices`` (14 x 9 m, 0.85 m doorways,
sites behind sharp turns). The leader (Pioneer 3-DX-like, id 0)
starts at home at the corridor's west end, the team's simple robots
(AmigoBot-like, ids 1..n) lined up behind it front to back (the paper
initialises them so by hand). Deployment positions and the points where
the leader stops to assist come from the experiment's ``assignment``: the
paper plans them with an algorithm of its reference [8], not reproduced,
that keeps positions out of doorways and pathways: here each lies one to
two metres to the side of where the chain ends, within the marker camera's
range of the leader.

Sensors: the leader's laser (``testbed.laser``, SICK LMS200-like) and rear
marker camera (``testbed.fiducial_camera``, the paper's measured range and
accuracy) on a pan-tilt unit it turns to keep the marker in view and pans
slowly to find it again (``testbed.pan_tilt``: Sony EVI-D30 figures; the
paper names no camera); the simple robots' crude camera (``testbed.onboard_camera`` at
160 x 120 with a 55 degree field, CMUcam-like: approximate). All talk over
the testbed's radio (the paper used an ad hoc wireless network; this radio
does not attenuate through walls). An operator node at home sends Start.

Faults (``fault`` at ``fault_at_s``): ``leader_camera`` (the marker camera
reports failure), ``simple_motor`` (robot 1's wheels stop ``fault_at_s``
after it enters Short-Dist-Navigate), ``lost_robot`` (robot 1's camera goes
blank at ``fault_at_s``, while chaining: it stops and pans, and the chain
behind it with it), ``localization_drift`` (the leader's
left encoder counts half a turn the wheel does not make, within 0.5 s, as
when it spins on a cable: about 50 degrees of heading error, beyond the
scan matcher's window; larger errors can alias in the symmetric corridor,
the matcher settling on a wrong pose with a good fit, which no residual
reveals: a failure the leader cannot diagnose),
``radio`` (the leader's radio dies), ``blocked_doorway`` (an unmapped box
stands in the first doorway of the route from the start).

Campaigns (``campaign``): the paper ran its 61 deployments one team after
another, leaving the consequences of a failure for the next team ("partially
blocked doorways"). With ``campaign`` the same leader takes each later team in
turn once it is back home; the team waits in the building's ``depot`` until then and is
put in line behind the leader, as the paper's operators did by hand. Robots
of earlier teams stay where they ended, deployed or failed, as obstacles the
next chain has to pass. A leader camera or radio failure ends the campaign
(the later teams are ``not_attempted``).

Metrics per deployment (robots.csv): time from SDN to SNDR, the error
against the target (truth) when the robot took up its sensor role
(``placement_error_m``) and at the end (``final_error_m``: the simple robots
have no obstacle avoidance, so a later chain can shove a deployed one), the
first failure diagnosed, and per-module
success as the paper's Table II lists them (localization, path planning,
navigation, chaining, marker detection, communication); per run: the
success rate, whether the leader made it home, the failures diagnosed.
"""

from __future__ import annotations

import math
from typing import Annotated, ClassVar, Literal

import numpy as np
from pydantic import Field

from agents.deploy_wire import START, Message
from radio.basestation import Basestation
from radio.config import RadioConfig
from radio.network import RadioNetwork
from runs.scenarios.assist_buildings import BUILDINGS
from runs.scenarios.base import RunResult, attach_radio, make_agent
from runs.scenarios.collect import robot_row
from runs.scenarios.columns import ROBOT, pick
from runs.spec import RunSpec, SpecError, Strict
from testbed.arena import Arena
from testbed.fiducial_camera import FiducialCamera
from testbed.laser import LaserScanner
from testbed.onboard_camera import OnboardCamera, render
from testbed.pan_tilt import EVI_D30, PanTiltUnit
from testbed.platforms import AMIGOBOT, PIONEER
from testbed.recording import TrajectoryRecorder
from testbed.world import World

ROBOT_HEIGHT_M = 0.4
"""Height of the red blob robots carry for chaining (approximate)."""


class AssistParams(Strict):
    building: Literal["rooms", "offices"] = "rooms"
    """The map (``runs.scenarios.assist_buildings``): ``rooms``, 1 m doorways, every site one turn off the
    corridor (the model before); ``offices``, 0.85 m doorways off a 1.5 m corridor and a lobby."""
    assignment: int = Field(0, ge=0)
    """Which team and deployment positions (the building's ``assignments``: four single, three two-robot
    deployments)."""
    campaign: tuple[Annotated[int, Field(ge=0)], ...] = ()
    """Later teams of the same run, as assignments the same leader deploys one after another (Sec. VII-A:
    a deployment's failures were left for the next team to cope with, "partially blocked doorways if a
    prior deployment resulted in a simple robot being caught on the doorway"). A later team waits in the
    building's ``depot`` and is put in line behind the leader once it is home and takes the team (by hand, as the
    paper's robots were lined up); what the teams before left where they failed stays where it is."""
    fault: Literal["none", "leader_camera", "simple_motor", "lost_robot", "localization_drift", "radio",
                   "blocked_doorway"] = "none"
    """The fault injected (see the module's docstring)."""
    fault_at_s: float = Field(0.0, ge=0)
    """When it strikes (for simple_motor: this long after robot 1 enters Short-Dist-Navigate)."""
    command_s: float = Field(1.0, gt=0, le=5)
    """The paper's s: 0.5 to 3 s."""
    tolerance_m: float = Field(0.25, gt=0)
    """The leader stops commanding a robot this close to its target."""
    close_enough_m: float = Field(1.0, gt=0)
    """After a robot's failure, it takes up its sensor role anyway if this close to its target."""
    follow_m: float = Field(0.8, gt=0)
    """The gap a chaining simple robot keeps to the robot ahead."""
    camera: OnboardCamera = OnboardCamera(width_px=160, height_px=120, hfov_deg=55.0, height_m=0.25, offset_m=0.12,
                                          noise_std=2.0)
    """The simple robots' crude CMUcam-like camera (approximate)."""
    marker_camera: Literal["pan_tilt", "wide"] = "pan_tilt"
    """The leader's marker camera: ``pan_tilt``, a 48.8 degree camera on a pan-tilt unit that the leader
    turns to keep the marker in view and pans slowly to find it again (Sec. VII-D; ``testbed.pan_tilt``,
    Sony EVI-D30 figures); ``wide``, the model before: 200 degrees behind the leader at once."""
    search_pan_deg_s: float = Field(20.0, gt=0, le=80)
    """How fast the leader pans to find a lost marker (the paper: "slowly"; approximate, within the
    EVI-D30's 3.3 to 80 degrees/s)."""
    planner: Literal["shortest", "player_wavefront"] = "shortest"
    """The leader's path cost (``agents.planner``): ``shortest`` (the model before) hugs corners at the
    planner's clearance; ``player_wavefront``, the cost of Player's wavefront driver with its defaults
    (walls penalised within 1 m; the paper's robots ran on Player, its own "dual wavefront" planner is
    not given), keeps to the middle of corridors and doorways."""
    lineup_sd_m: float = Field(0.0, ge=0, le=0.2)
    """How far from its place in line each simple robot stands at Start (Gaussian, per axis): the paper's
    operators lined the teams up by hand (approximate; 0: exactly in line)."""
    lineup_sd_deg: float = Field(0.0, ge=0, le=30)
    """How far its heading is from the leader's (Gaussian; approximate, 0: the same)."""
    wall_friction: float = Field(0.0, ge=0, le=1)
    """Friction of the walls against a robot, pymunk's coefficient, which it multiplies by the robot's 0.3:
    0 (the model before) lets a robot that cuts a corner slide round a door jamb; 1 gives the robot's own
    0.3, about a plastic bumper on painted wood (approximate), so it can be caught there (Sec. VII-A)."""


def in_line(k: int, leader: tuple[float, float, float]) -> tuple[float, float, float]:
    """Where a team's k-th robot waits for Start: in line behind the leader, front to back, facing it."""
    x, y, heading = leader
    gap = 0.8 * (k + 1)
    return (x - gap * math.cos(heading), y - gap * math.sin(heading), heading)


class AssistScenario:
    name = "assist"
    Params = AssistParams
    metrics: ClassVar[dict[str, str]] = {
        "stop_reason": "Why the run ended: `mission_over` (the leader finished its mission) or `duration`",
        "mission_time_s": "Simulated time when the run ended",
        "teams": "Teams the leader took out (1; a campaign's later teams count once the leader took them)",
        "team_size": "Simple robots to deploy (a campaign: all its teams')",
        "deployed": "Simple robots deployed in their sensor role",
        "success_rate": "deployed / team_size",
        "all_deployed": "Whether every one was",
        "leader_home": "Whether the leader made it back home",
        "leader_state": "The leader's state at the end (`done` when its mission ended)",
        "failures": "The failures the leader diagnosed, `kind@robot` separated by `;`",
        "replans": "Paths the leader planned again (a blocked way)",
        "plans": "Paths the leader planned",
        "relocalizations": "Wide-search relocalizations after diagnosed drift",
        "crowded_scans": "Laser scans the leader's matcher set aside (too many readings off the map)",
        "marker_searches": "Times the leader panned its marker camera to find a lost marker",
        "leader_localization_error_m": "Distance between the leader's own estimate of its position and the truth",
        "malformed_frames": "Radio frames the robots could not decode and dropped"}
    robot_columns: ClassVar[dict[str, str]] = {
        **pick(ROBOT, "robot"),
        "role": "`leader` on the leader's row (its other columns are distance_m and wall_collisions)",
        **pick(ROBOT, "distance_m", "wall_collisions"),
        "team": "The robot's team: 0, or in a campaign 1, 2, ... for the later teams",
        "team_size": "How many simple robots its team has",
        "target_x_m": "The robot's deployment position, x", "target_y_m": "Its deployment position, y",
        "deployed": "Whether it ended in its sensor role",
        "failure": "The first failure the leader diagnosed for it (empty: none): cant_detect_marker, "
                   "communication_failure, leader_camera_failure, localization_drift, lost_simple_robot, "
                   "simple_motor_failure; not_attempted: a campaign's team the leader never took out",
        "final_error_m": "Distance from its target at the end",
        "placement_error_m": "Distance from its target when it took up its sensor role (empty: never)",
        "deploy_time_s": "From Short-Dist-Navigate to Sensor-Net-Deploy-Ready (empty: not reached)",
        "state": "The simple robot's state at the end",
        "chaining_ok": "Table II, chaining: the leader saw it following before Short-Dist-Navigate",
        "marker_detection_ok": "Table II, marker detection",
        "communication_ok": "Table II, communication",
        "localization_ok": "Table II, localization",
        "navigation_ok": "Table II, navigation: Short-Dist-Navigate began",
        "path_planning_ok": "Table II, path planning: the leader never failed to plan"}

    def arena(self, p: AssistParams) -> Arena:
        b = BUILDINGS[p.building]
        obstacles = (b.doorway_block,) if p.fault == "blocked_doorway" else ()
        return Arena(area_m=b.size_m, lines=False, table_margin_m=0.0, walls=b.walls, obstacles=obstacles,
                     wall_friction=p.wall_friction)

    def check(self, p: AssistParams) -> None:
        if p.fault in ("leader_camera", "lost_robot", "localization_drift", "radio") and p.fault_at_s <= 0:
            raise SpecError("params.fault_at_s", f"fault {p.fault!r} needs a time after the start (> 0 s)")
        assignments = BUILDINGS[p.building].assignments
        for field, value in (("params.assignment", p.assignment), *(("params.campaign", a) for a in p.campaign)):
            if value >= len(assignments):
                raise SpecError(field, f"{value} is not an assignment of building {p.building!r}: "
                                f"0 to {len(assignments) - 1}")
        sites = [site for a in (p.assignment, *p.campaign) for site in assignments[a]]
        twice = sorted({site for site in sites if sites.count(site) > 1})
        if twice:
            raise SpecError("params.campaign", f"sends two robots to {', '.join(twice)}; a campaign deploys each "
                            "position once (a deployed robot stands on it)")

    @staticmethod
    def teams(p: AssistParams) -> list[list[dict]]:
        """Each team's members in deployment order, robot ids counting on across the campaign."""
        teams, robot, b = [], 1, BUILDINGS[p.building]
        for assignment in (p.assignment, *p.campaign):
            teams.append([{"id": robot + k, "target": b.sites[s][0], "assist": b.sites[s][1]}
                          for k, s in enumerate(b.assignments[assignment])])
            robot += len(teams[-1])
        return teams

    def run(self, run: RunSpec) -> RunResult:
        p: AssistParams = run.params
        arena = self.arena(p)
        world = World(arena, run.seed)
        teams, b = self.teams(p), BUILDINGS[p.building]
        leader = world.add_robot(PIONEER, b.home)
        depot, hand = iter(b.depot), world.streams.get("lineup")

        def by_hand(pose: tuple[float, float, float]) -> tuple[float, float, float]:
            dx, dy, dh = hand.standard_normal(3) * (p.lineup_sd_m, p.lineup_sd_m, math.radians(p.lineup_sd_deg))
            return (pose[0] + dx, pose[1] + dy, pose[2] + dh)
        for index, members in enumerate(teams):
            for k in range(len(members)):
                world.add_robot(AMIGOBOT, by_hand(in_line(k, b.home)) if index == 0 else next(depot))
        network = attach_radio(world, RadioConfig(), run.record.messages)
        operator = Basestation(network, (b.home[0], b.home[1] + 0.5, 1.0))
        team = [member for members in teams for member in members]
        lead = make_agent("deploy_leader")
        world.add_agent(leader, lead, {"walls": [list(map(list, w)) for w in arena.wall_segments()],
                                       "bounds_m": [0.0, 0.0, *b.size_m], "home": list(b.home), "team": teams[0],
                                       "next_teams": teams[1:],
                                       "command_s": p.command_s, "tolerance_m": p.tolerance_m,
                                       "close_enough_m": p.close_enough_m,
                                       "search_pan_rad_s": math.radians(p.search_pan_deg_s),
                                       "planner_max_radius_m": 1.0 if p.planner == "player_wavefront" else 0.0})
        cam = p.camera
        camera_params = {"width_px": cam.width_px, "height_px": cam.height_px, "hfov_deg": cam.hfov_deg,
                         "camera_height_m": cam.height_m, "camera_offset_m": cam.offset_m,
                         "robot_radius_m": AMIGOBOT.radius_m}
        simples = []
        for robot in world.robots[1:]:
            agent = make_agent("deploy_simple")
            world.add_agent(robot, agent, {"follow_m": p.follow_m, "camera": camera_params,
                                           "blob_top_m": ROBOT_HEIGHT_M})
            world.add_sensor(robot, "camera", self._eye(world, robot.id, cam))
            simples.append(agent)
        self._leader_sensors(world, leader, p)
        self._faults(world, network, p, simples)

        lined_up = {"team": 0}

        def start(t_s: float) -> None:  # the operator repeats Start until the leader leaves Wait
            report = lead.report()
            if report["state"] != "wait":
                return
            if report["team_index"] > lined_up["team"]:  # a campaign's next team: line it up behind the leader
                lined_up["team"] = report["team_index"]
                for k, member in enumerate(teams[lined_up["team"]]):
                    world.robots[member["id"]].carry_to(by_hand(in_line(k, leader.pose)))
            operator.send(Message(START, 1).encode(), leader.id)
        world.every(1.0, start, phase_s=1.0)
        world.every(1.0, lambda t: world.stop("mission_over") if lead.report()["state"] == "done" else None,
                    phase_s=1.5)
        placed: dict[int, tuple[float, float]] = {}

        def note_placed(t_s: float) -> None:  # where each robot stood when it took up its sensor role
            for robot, agent in zip(world.robots[1:], simples, strict=True):
                if robot.id not in placed and agent.report()["state"] == "sensor_net":
                    placed[robot.id] = robot.pose[:2]
        world.every(0.5, note_placed, phase_s=0.25)
        recorder = TrajectoryRecorder(world, run.record.trajectory_rate_hz)
        reason = world.run(run.duration_s)
        return self._result(run, world, reason, lead, simples, team, recorder, placed)

    @staticmethod
    def _eye(world: World, robot_id: int, cam: OnboardCamera, blind_from_s: float = math.inf):
        stream = world.streams.get(f"robot/{robot_id}/camera")
        walls = world.arena.wall_segments()

        def image(t_s: float) -> np.ndarray | None:
            if t_s >= blind_from_s:
                return None
            poses = world.poses()
            return render(cam, poses[robot_id], np.delete(poses, robot_id, axis=0), AMIGOBOT.radius_m,
                          ROBOT_HEIGHT_M, walls, 1.0, stream)
        return image

    def _leader_sensors(self, world: World, leader, p: AssistParams) -> None:
        laser, fiducial = LaserScanner(), FiducialCamera()
        if p.marker_camera == "pan_tilt":
            fiducial, leader.pan_tilt = FiducialCamera(field_deg=EVI_D30.hfov_deg), PanTiltUnit(EVI_D30)
        laser_rng = world.streams.get("robot/0/laser")
        marker_rng = world.streams.get("robot/0/fiducials")
        world.add_sensor(leader, "laser",
                         lambda t: laser.scan(world.space, leader.pose, leader.query_filter, laser_rng))
        camera_dead_at = p.fault_at_s if p.fault == "leader_camera" else math.inf

        def markers(t_s: float):
            if t_s >= camera_dead_at:
                return None
            targets = {r.id: r.pose for r in world.robots[1:]}
            pan = 0.0 if leader.pan_tilt is None else leader.pan_tilt.angle_at(t_s)
            return fiducial.detect(world.space, leader.pose, targets, leader.query_filter, marker_rng, pan)
        world.add_sensor(leader, "fiducials", markers)

    def _faults(self, world: World, network: RadioNetwork, p: AssistParams, simples: list) -> None:
        if p.fault == "lost_robot":
            world.add_sensor(world.robots[1], "camera", self._eye(world, 1, p.camera, blind_from_s=p.fault_at_s))
        elif p.fault == "simple_motor":
            since: dict[str, float] = {}

            def motor(t_s: float) -> None:
                if simples[0].report()["state"] == "sdn":
                    since.setdefault("sdn", t_s)
                    if t_s - since["sdn"] >= p.fault_at_s:
                        world.robots[1].drive.enabled = False
            world.every(0.1, motor, phase_s=0.05)
        elif p.fault == "radio":
            world.at(p.fault_at_s, lambda t: network.set_enabled(0, False))
        elif p.fault == "localization_drift":
            leader, slip = world.robots[0], {"steps": 0}
            per_tick = PIONEER.spec.steps_per_revolution * 1.0 * PIONEER.spec.control_period_s  # 1 turn/s

            def steps(t_s: float) -> tuple[int, int]:
                left, right = leader.encoders.counts(leader.drive.wheel_angle_rad.tolist())
                if p.fault_at_s <= t_s < p.fault_at_s + 0.5:
                    slip["steps"] += per_tick
                return (left + int(slip["steps"]), right)
            world.add_sensor(leader, "wheel_steps", steps)

    def _result(self, run, world, reason, lead, simples, team, recorder, placed) -> RunResult:
        robots, deployed = [], 0
        leader, reports = lead.report(), [agent.report() for agent in simples]
        failures = [e for e in leader["events"] if e[1] not in ("deployed", "home")]
        team_of = {m["id"]: (index, len(members)) for index, members in enumerate(self.teams(run.params))
                   for m in members}
        for member, simple in zip(team, reports, strict=True):
            k = member["id"]
            out = leader["outcome"].get(str(k)) or {  # a campaign's team the leader never took
                "deployed": False, "failure": "not_attempted", "sdn_s": None, "done_s": None, "chained": False,
                "messages_ok": True}
            x, y, _ = world.robots[k].pose
            error = math.dist((x, y), member["target"])
            ok = out["deployed"] and simple["state"] == "sensor_net"
            deployed += ok
            fail = out["failure"]
            robots.append(robot_row(world.robots[k], self.robot_columns, {
                "team": team_of[k][0], "team_size": team_of[k][1],
                "target_x_m": member["target"][0], "target_y_m": member["target"][1],
                "deployed": ok, "failure": fail, "final_error_m": error,
                "placement_error_m": math.dist(placed[k], member["target"]) if k in placed else float("nan"),
                "deploy_time_s": out["done_s"] - out["sdn_s"] if None not in (out["done_s"], out["sdn_s"])
                else float("nan"),
                "state": simple["state"], "chaining_ok": out["chained"],
                "marker_detection_ok": fail != "cant_detect_marker" and out["sdn_s"] is not None,
                "communication_ok": out["messages_ok"] and fail != "communication_failure",
                "localization_ok": fail != "localization_drift",
                "navigation_ok": out["sdn_s"] is not None,
                "path_planning_ok": leader["plan_failures"] == 0}))
        metrics = {"stop_reason": reason, "mission_time_s": world.env.now, "teams": leader["team_index"] + 1,
                   "team_size": len(team),
                   "deployed": deployed, "success_rate": deployed / len(team), "all_deployed": deployed == len(team),
                   "leader_home": leader["home_reached"], "leader_state": leader["state"],
                   "failures": ";".join(f"{e[1]}@{e[2]}" for e in failures),
                   "replans": leader["replans"], "plans": leader["plans"],
                   "relocalizations": leader["relocalizations"], "crowded_scans": leader["crowded_scans"],
                   "marker_searches": leader["marker_searches"],
                   "leader_localization_error_m": math.dist(leader["pose"][:2], world.robots[0].pose[:2]),
                   "malformed_frames": leader["malformed"] + sum(r["malformed"] for r in reports)}
        robots.insert(0, robot_row(world.robots[0], self.robot_columns, {"role": "leader"}))
        status = "ok" if leader["state"] == "done" else "timeout"
        return RunResult(status=status, metrics=metrics, robots=robots,
                         trajectories=recorder.rows() if run.record.trajectories else None, sim_time_s=world.env.now)


ASSIST = AssistScenario()
