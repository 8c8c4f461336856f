"""Random-walk obstacle avoidance on the seed 002 table: the kernel's demonstration scenario.

With ``radio`` set, the robots are radio nodes; the ``beacon`` controller then
broadcasts once per ``beacon_period_s`` and counts what it hears.
"""

from __future__ import annotations

from typing import ClassVar, Literal

from pydantic import Field

from agents import CONTROLLERS
from radio.config import RadioConfig
from radio.network import MESSAGE_COLUMNS
from runs.scenarios.base import RunResult, attach_radio, make_agent
from runs.scenarios.collect import robot_row
from runs.scenarios.columns import METRIC, ROBOT, pick
from runs.spec import RunSpec, SpecError, Strict
from testbed.arena import Arena
from testbed.placement import capacity, random_poses
from testbed.platforms import PLATFORMS
from testbed.recording import TrajectoryRecorder
from testbed.world import World

PlatformName = Literal["epuck", "khepera4", "thymio2", "gritsbot", "pioneer"]


class AvoidParams(Strict):
    robots: int = Field(10, ge=1)
    """How many robots, placed at random without overlap inside the marked area."""
    platform: PlatformName = "epuck"
    """The robot model (``testbed.platforms``)."""
    area_m: tuple[float, float] = (1.5, 0.9)
    """Marked area inside the boundary lines (seed 002: 150 x 90 cm)."""
    controller: str = "avoid"
    """``avoid``: drive straight, and on IR contact or a boundary line back off and turn away at random
    (``agents.avoid``); ``beacon``: the same, and a broadcast every ``beacon_period_s``; or any controller
    registered in ``agents.CONTROLLERS`` that needs no arguments (agents/README.md: writing one)."""
    beacon_period_s: float = Field(1.0, gt=0)
    """How often the ``beacon`` controller broadcasts."""
    radio: RadioConfig | None = None
    """None: no radio. A table (even empty, ``[params.radio]``) puts every robot on the air."""
    sensor_noise: bool = True
    """Noise on the proximity, floor and encoder readings (the platform's measured spreads)."""
    physics_dt_s: float = Field(0.01, gt=0, le=0.05)
    """The physics step."""


def placement_bounds(arena: Arena) -> tuple[float, float, float, float]:
    return (0.0, 0.0, arena.area_m[0], arena.area_m[1])


class AvoidScenario:
    name = "avoid"
    Params = AvoidParams
    metrics: ClassVar[dict[str, str]] = {
        **pick(METRIC, "sim_time_s", "mean_distance_m", "robot_collisions", "wall_collisions"),
        "max_outside_area_m": "How far any robot got outside the marked area (0: none left it)",
        **pick(METRIC, "frames_sent", "frames_received"),
        "frames_lost_collision": "Frames lost at a receiver to a collision or a busy receiver, summed over robots "
                                 "(with a radio)"}
    robot_columns: ClassVar[dict[str, str]] = {
        **pick(ROBOT, "robot", "platform", "distance_m", "robot_collisions", "wall_collisions"),
        "max_outside_area_m": "How far this robot got outside the marked area",
        **pick(ROBOT, "final_x_m", "final_y_m", "final_heading_rad", "frames_sent", "frames_received"),
        "frames_collided": "Frames this robot lost to a collision or a busy receiver (with a radio)"}

    def arena(self, params: AvoidParams) -> Arena:
        return Arena(area_m=params.area_m)

    def check(self, params: AvoidParams) -> None:
        if min(params.area_m) <= 0:
            raise SpecError("params.area_m", "both sides must be positive")
        radius = PLATFORMS[params.platform].radius_m
        fit = capacity(placement_bounds(self.arena(params)), radius)
        if params.controller not in CONTROLLERS:
            raise SpecError("params.controller", f"unknown controller {params.controller!r}; registered: "
                            + ", ".join(sorted(CONTROLLERS)))
        if params.controller == "beacon" and params.radio is None:
            raise SpecError("params.radio", "the beacon controller needs a radio: add a [params.radio] table")
        if params.robots > fit:
            raise SpecError("params.robots", f"{params.robots} {params.platform} robots do not fit in "
                            f"{params.area_m[0]} x {params.area_m[1]} m without overlap; at most {fit}")

    def run(self, run: RunSpec) -> RunResult:
        p: AvoidParams = run.params
        arena = self.arena(p)
        world = World(arena, run.seed, physics_dt_s=p.physics_dt_s, sensor_noise=p.sensor_noise)
        platform = PLATFORMS[p.platform]
        network = None
        if p.radio is not None:
            network = attach_radio(world, p.radio, run.record.messages)
        poses = random_poses(p.robots, placement_bounds(arena), platform.radius_m, world.streams.get("placement"))
        agents = []
        for pose in poses:
            robot = world.add_robot(platform, pose)
            kwargs = {"beacon_period_s": p.beacon_period_s} if p.controller == "beacon" else {}
            agents.append(make_agent(p.controller, **kwargs))
            world.add_agent(robot, agents[-1])
        recorder = TrajectoryRecorder(world, run.record.trajectory_rate_hz)
        world.run(run.duration_s)
        samples = recorder.poses()
        outside = arena.outside_area_m(samples[:, :, 0], samples[:, :, 1]).max(axis=0)
        robots = []
        for robot, out in zip(world.robots, outside, strict=True):
            own = {"max_outside_area_m": float(out)}
            if network is not None:
                fates = network.counters[robot.id].fates
                own["frames_collided"] = fates["collision"] + fates["busy"]
            robots.append(robot_row(robot, self.robot_columns, own, network))
        metrics = {
            "sim_time_s": world.env.now,
            "mean_distance_m": sum(r["distance_m"] for r in robots) / len(robots),
            "robot_collisions": world.robot_contacts,
            "wall_collisions": sum(r["wall_collisions"] for r in robots),
            "max_outside_area_m": float(outside.max()),
        }
        if network is not None:
            sent = sum(r["frames_sent"] for r in robots)
            metrics.update({"frames_sent": sent, "frames_received": sum(r["frames_received"] for r in robots),
                            "frames_lost_collision": sum(r["frames_collided"] for r in robots)})
        return RunResult(status="ok", metrics=metrics, robots=robots,
                         trajectories=recorder.rows() if run.record.trajectories else None,
                         messages=network.messages if network is not None and run.record.messages else None,
                         message_columns=MESSAGE_COLUMNS, sim_time_s=world.env.now)


AVOID = AvoidScenario()
