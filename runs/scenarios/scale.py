"""Scale: random-walking e-pucks beaconing at 1 Hz on a table grown with N at constant density.

The table keeps seed 002's proportions (150 x 90) and density (10 robots on
1.5 x 0.9 m, 7.4 per m^2), so each robot's neighbourhood, and the work per
robot, stays the same as N grows. Each robot runs the random walk with IR
avoidance (``agents.random_walk``), reads its encoders, and broadcasts a
beacon every ``beacon_period_s`` over the radio. ``interface = "population"``
ticks every robot in one numpy call (``testbed.population``);
``"per_robot"`` calls one agent per robot, both with one common phase so the
two are comparable.
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal

import numpy as np
from pydantic import Field

from agents import load_population
from radio.config import RadioConfig
from radio.network import MESSAGE_COLUMNS
from runs.scenarios.base import RunResult, attach_radio, make_agent
from runs.scenarios.collect import robot_row
from runs.scenarios.columns import METRIC, ROBOT, pick
from runs.spec import RunSpec, SpecError, Strict
from testbed.arena import Arena
from testbed.placement import capacity, random_poses
from testbed.platforms import EPUCK
from testbed.recording import TrajectoryRecorder
from testbed.world import World

SEED002_DENSITY_PER_M2 = 10 / (1.5 * 0.9)


class ScaleParams(Strict):
    robots: int = Field(100, ge=1)
    """How many e-pucks; the table grows with them at ``density_per_m2``."""
    density_per_m2: float = Field(SEED002_DENSITY_PER_M2, gt=0)
    """Robots per square metre of table (seed 002: 10 on 1.5 x 0.9 m)."""
    interface: Literal["population", "per_robot"] = "population"
    """``population``: every robot ticked in one numpy call; ``per_robot``: one agent object per robot."""
    radio: RadioConfig | None = RadioConfig()
    """None: no radio (then no beacons are sent)."""
    mac_loop: Literal["processes", "compiled"] = "compiled"
    """How the radio's MACs run, not what they model (``radio.network.MAC_LOOPS``): ``compiled``, every MAC and
    the medium in one numba event loop (the same results as a SimPy process per MAC, tested; the processes run
    where it does not apply, as when messages are recorded)."""
    beacon_period_s: float = Field(1.0, gt=0)
    """How often each robot broadcasts a beacon."""
    speed_fraction: float = Field(0.5, gt=0, le=1)
    """Cruising wheel speed as a fraction of the platform's maximum."""
    tumble_rate_hz: float = Field(0.1, ge=0)
    """Rate of the random walk's spontaneous turns (a Poisson process per robot)."""
    sensor_noise: bool = True
    """Noise on the proximity, floor and encoder readings."""
    lines: bool = False
    """Boundary lines on the floor (the random walk ignores the floor sensors; they are read anyway)."""
    drive: Literal["explicit", "joint"] = "explicit"
    """How wheels pull bodies (``testbed.drive``): ``explicit`` has no joints to solve (a physics step 4.8x
    cheaper at 10,000 in one run of bench/scale.py)."""
    physics_dt_s: float = Field(0.01, gt=0, le=0.05)
    """The physics step."""
    physics_iterations: int = Field(20, ge=1)
    """pymunk's solver iterations per step."""


def table_m(p: ScaleParams) -> tuple[float, float]:
    side = math.sqrt(p.robots / p.density_per_m2 / (1.5 * 0.9))
    return (1.5 * side, 0.9 * side)


class ScaleScenario:
    name = "scale"
    metrics: ClassVar[dict[str, str]] = {
        **pick(METRIC, "sim_time_s"),
        "table_x_m": "The table's length for this many robots", "table_y_m": "Its width",
        **pick(METRIC, "mean_distance_m", "robot_collisions", "wall_collisions"),
        "mean_beacons_heard_per_robot_s": "Beacons a robot's controller heard per second, mean over robots",
        **pick(METRIC, "frames_sent", "frames_received")}
    robot_columns: ClassVar[dict[str, str]] = {
        **pick(ROBOT, "robot", "distance_m", "robot_collisions", "wall_collisions"),
        "beacons_heard": "Beacons this robot's controller heard",
        **pick(ROBOT, "final_x_m", "final_y_m", "final_heading_rad", "frames_sent", "frames_received")}
    Params = ScaleParams

    def arena(self, p: ScaleParams) -> Arena:
        return Arena(area_m=table_m(p), lines=p.lines)

    def live_refusal(self, p: ScaleParams) -> str | None:
        """Why ``testbed live`` cannot run these parameters (None: it can)."""
        if p.interface == "population":
            return ("params.interface: the population interface steps every robot in one call in this process; "
                    "live mode runs one agent per robot: set params.interface=\"per_robot\"")
        return None

    def check(self, p: ScaleParams) -> None:
        fit = capacity((0.0, 0.0, *table_m(p)), EPUCK.radius_m)
        if p.robots > fit:
            raise SpecError("params.density_per_m2", f"{p.robots} e-pucks do not fit at {p.density_per_m2} per m^2; "
                            f"at most {fit} at this density")

    def run(self, run: RunSpec) -> RunResult:
        p: ScaleParams = run.params
        arena = self.arena(p)
        world = World(arena, run.seed, physics_dt_s=p.physics_dt_s, sensor_noise=p.sensor_noise,
                      physics_iterations=p.physics_iterations, drive_model=p.drive)
        network = None
        if p.radio is not None:
            network = attach_radio(world, p.radio, run.record.messages, p.mac_loop)
        poses = random_poses(p.robots, (0.0, 0.0, *arena.area_m), EPUCK.radius_m, world.streams.get("placement"))
        robots = [world.add_robot(EPUCK, pose) for pose in poses]
        params = {"speed_fraction": p.speed_fraction, "tumble_rate_hz": p.tumble_rate_hz,
                  "beacon_period_s": p.beacon_period_s if network is not None else math.inf}
        if p.interface == "population":
            agent = load_population("random_walk")
            population = world.add_population("epuck", robots, agent, params)
            heard = lambda: agent.heard_total  # noqa: E731
        else:
            agents = [make_agent("random_walk") for _ in robots]
            for robot, a in zip(robots, agents, strict=True):
                world.add_agent(robot, a, params, phase_s=0.0)
            population = None
            heard = lambda: np.array([a.report()["beacons_heard"] for a in agents])  # noqa: E731
        recorder = TrajectoryRecorder(world, run.record.trajectory_rate_hz) if run.record.trajectories else None
        world.run(run.duration_s)
        heard_total = heard()
        rows = [robot_row(robot, self.robot_columns, {"beacons_heard": int(h)}, network)
                for robot, h in zip(world.robots, heard_total, strict=True)]
        metrics = {
            "sim_time_s": world.env.now,
            "table_x_m": arena.area_m[0], "table_y_m": arena.area_m[1],
            "mean_distance_m": float(np.mean([r["distance_m"] for r in rows])),
            "robot_collisions": world.robot_contacts,
            "wall_collisions": sum(r["wall_collisions"] for r in rows),
            "mean_beacons_heard_per_robot_s": float(np.mean(heard_total)) / max(world.env.now, 1e-9),
        }
        if network is not None:
            metrics.update({"frames_sent": sum(r["frames_sent"] for r in rows),
                            "frames_received": sum(r["frames_received"] for r in rows)})
        timing = {"physics": world.physics_wall_s}
        if population is not None:
            timing.update(population.timing_s)
        return RunResult(status="ok", metrics=metrics, robots=rows,
                         trajectories=recorder.rows() if recorder is not None else None,
                         messages=network.messages if network is not None and run.record.messages else None,
                         message_columns=MESSAGE_COLUMNS, sim_time_s=world.env.now, extra={"wall_s": timing})


SCALE = ScaleScenario()
