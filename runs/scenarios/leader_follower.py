"""Seed 001's leader-follower chains: a leader circles, followers track by camera alone.

Seed 001 Sec. III-D: the leader drives a circle at 0.15 m/s; with two
robots one follower tracks it, with three the second follower tracks the
first. Each follower's controller (``agents.follower``) sees only its
onboard camera's image (``testbed.onboard_camera``, rendered at its 10 Hz
control tick) and runs the colour detector on it: no pose, no ground truth.
The followers start behind the leader on its circle, ``follow_distance_m``
apart. The circle's radius is not in the paper (approximate).

Metrics per follower, after ``warmup_s``: the gap to its predecessor
against the desired distance (mean absolute, RMS, maximum; ground truth),
the detector's error against the true relative position of the predecessor
(distance and bearing), and the fraction of ticks with nothing seen.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
from pydantic import Field

from runs.scenarios.autopercep import ROBOT_HEIGHT_M, WALL_HEIGHT_M
from runs.scenarios.base import RunResult, make_agent
from runs.scenarios.collect import robot_row
from runs.scenarios.columns import METRIC, ROBOT, pick
from runs.spec import RunSpec, SpecError, Strict
from testbed.arena import Arena
from testbed.geometry import to_robot_frame
from testbed.onboard_camera import OnboardCamera, render
from testbed.platforms import OSOYOO
from testbed.recording import TrajectoryRecorder
from testbed.world import World


class LeaderFollowerParams(Strict):
    robots: int = Field(2, ge=2, le=6)
    """The leader and its followers (seed 001: two and three)."""
    arena_m: tuple[float, float] = (4.0, 3.0)
    """The walled arena (seed 001's 3 x 4 m)."""
    leader_speed_m_s: float = Field(0.15, gt=0)
    """The leader's speed on its circle (seed 001: 0.15 m/s)."""
    circle_radius_m: float = Field(1.0, gt=0)
    """The leader's circle (approximate: not in the paper)."""
    follow_distance_m: float = Field(0.6, gt=0)
    """Desired gap, centre to centre (approximate: the paper does not give it)."""
    kp: float = Field(0.73, gt=0)
    """The followers' proportional gain K_p, in 1/s (seed 001's 73 read as cm/s per m; agents.follower)."""
    lookahead_m: float = Field(0.2, gt=0)
    """Where ahead of the axle the followers' holonomic command is applied (agents.follower)."""
    warmup_s: float = Field(10.0, ge=0)
    """Metrics start after this long, once the chain has formed."""
    camera: OnboardCamera = OnboardCamera()
    """Every follower's onboard camera."""


class LeaderFollowerScenario:
    name = "leader_follower"
    Params = LeaderFollowerParams
    metrics: ClassVar[dict[str, str]] = {
        **pick(METRIC, "sim_time_s"),
        **{name.format(k=k): meaning.format(k=k) for k in range(1, 6) for name, meaning in (
            ("follower{k}_gap_mean_abs_error_m", "Follower {k}'s gap_mean_abs_error_m (robots.csv)"),
            ("follower{k}_gap_rms_error_m", "Follower {k}'s gap_rms_error_m"),
            ("follower{k}_lost_fraction", "Follower {k}'s lost_fraction"))},
        "worst_gap_rms_error_m": "The largest gap_rms_error_m over the followers",
        **pick(METRIC, "robot_collisions")}
    robot_columns: ClassVar[dict[str, str]] = {
        **pick(ROBOT, "robot"),
        "role": "`leader` or `follower`; a follower k follows robot k - 1",
        **pick(ROBOT, "distance_m"),
        "gap_mean_abs_error_m": "Mean absolute difference between the gap to the predecessor and follow_distance_m "
                                "(ground truth, after warmup_s)",
        "gap_rms_error_m": "Its root mean square",
        "gap_max_error_m": "Its largest value",
        "mean_gap_m": "Mean gap to the predecessor",
        "detection_distance_error_m": "Mean error of the detector's distance to the predecessor against the truth",
        "detection_bearing_error_deg": "Mean error of the detector's bearing",
        "lost_fraction": "Share of control ticks on which the detector saw nothing"}

    def arena(self, p: LeaderFollowerParams) -> Arena:
        return Arena(area_m=p.arena_m, lines=False, table_margin_m=0.0)

    def check(self, p: LeaderFollowerParams) -> None:
        margin = p.circle_radius_m + OSOYOO.radius_m + 0.05
        if 2 * margin > min(p.arena_m):
            raise SpecError("params.circle_radius_m", f"the circle does not fit in {p.arena_m} m; at most "
                            f"{min(p.arena_m) / 2 - OSOYOO.radius_m - 0.05:.2f}")
        if (p.robots - 1) * p.follow_distance_m > 1.5 * math.pi * p.circle_radius_m:
            raise SpecError("params.robots", "the chain is longer than three quarters of the circle")

    def run(self, run: RunSpec) -> RunResult:
        p: LeaderFollowerParams = run.params
        arena = self.arena(p)
        world = World(arena, run.seed)
        cx, cy = p.arena_m[0] / 2, p.arena_m[1] / 2
        start = -math.pi / 2
        for k in range(p.robots):
            a = start - k * p.follow_distance_m / p.circle_radius_m
            world.add_robot(OSOYOO, (cx + p.circle_radius_m * math.cos(a), cy + p.circle_radius_m * math.sin(a),
                                     a + math.pi / 2))
        world.add_agent(world.robots[0], make_agent("circle"), {"speed_m_s": p.leader_speed_m_s,
                                                                 "radius_m": p.circle_radius_m})
        walls = arena.wall_segments()
        cam = p.camera
        camera_params = {"width_px": cam.width_px, "height_px": cam.height_px, "hfov_deg": cam.hfov_deg,
                         "camera_height_m": cam.height_m, "camera_offset_m": cam.offset_m,
                         "robot_radius_m": OSOYOO.radius_m}
        followers, truth = [], {k: [] for k in range(1, p.robots)}
        for robot in world.robots[1:]:
            agent = make_agent("follower")
            world.add_agent(robot, agent, {"kp": p.kp, "follow_distance_m": p.follow_distance_m,
                                           "lookahead_m": p.lookahead_m, "camera": camera_params})
            followers.append(agent)
            world.add_sensor(robot, "camera", self._camera(world, robot.id, cam, walls, truth[robot.id]))
        recorder = TrajectoryRecorder(world, 10.0)
        world.run(run.duration_s)
        return self._metrics(run, p, world, recorder, followers, truth)

    @staticmethod
    def _camera(world: World, robot_id: int, cam: OnboardCamera, walls, truth: list):
        stream = world.streams.get(f"robot/{robot_id}/camera")

        def image(t_s: float) -> np.ndarray:
            poses = world.poses()
            truth.append((t_s, poses[robot_id], poses[robot_id - 1]))  # for evaluation only
            return render(cam, poses[robot_id], np.delete(poses, robot_id, axis=0), OSOYOO.radius_m,
                          ROBOT_HEIGHT_M, walls, WALL_HEIGHT_M, stream)
        return image

    def _metrics(self, run, p, world, recorder, followers, truth) -> RunResult:
        samples = recorder.poses()
        times = np.array(recorder.times)
        after = times >= p.warmup_s
        robots = [robot_row(world.robots[0], self.robot_columns, {"role": "leader"})]
        metrics = {"sim_time_s": world.env.now}
        for k, agent in enumerate(followers, start=1):
            gap = np.hypot(*(samples[after, k, :2] - samples[after, k - 1, :2]).T)
            error = np.abs(gap - p.follow_distance_m)
            dist_err, angle_err, lost, ticks = [], [], 0, 0
            for (t_s, own, predecessor), seen in zip(truth[k], agent.report()["detections"], strict=True):
                if t_s < p.warmup_s:
                    continue
                ticks += 1
                if seen is None:
                    lost += 1
                    continue
                tx, ty = to_robot_frame(own, predecessor[None])[0]
                dist_err.append(abs(math.hypot(seen[1], seen[2]) - math.hypot(tx, ty)))
                angle_err.append(abs(math.degrees(math.remainder(math.atan2(seen[2], seen[1]) - math.atan2(ty, tx),
                                                                 math.tau))))
            row = robot_row(world.robots[k], self.robot_columns, {
                "role": "follower", "gap_mean_abs_error_m": float(error.mean()) if len(error) else 0.0,
                "gap_rms_error_m": float(np.sqrt((error ** 2).mean())) if len(error) else 0.0,
                "gap_max_error_m": float(error.max()) if len(error) else 0.0,
                "mean_gap_m": float(gap.mean()) if len(gap) else 0.0,
                "detection_distance_error_m": float(np.mean(dist_err)) if dist_err else float("nan"),
                "detection_bearing_error_deg": float(np.mean(angle_err)) if angle_err else float("nan"),
                "lost_fraction": lost / ticks if ticks else 0.0})
            robots.append(row)
            metrics[f"follower{k}_gap_mean_abs_error_m"] = row["gap_mean_abs_error_m"]
            metrics[f"follower{k}_gap_rms_error_m"] = row["gap_rms_error_m"]
            metrics[f"follower{k}_lost_fraction"] = row["lost_fraction"]
        fl = [r for r in robots if r["role"] == "follower"]
        metrics["worst_gap_rms_error_m"] = max(r["gap_rms_error_m"] for r in fl)
        metrics["robot_collisions"] = world.robot_contacts
        return RunResult(status="ok", metrics=metrics, robots=robots,
                         trajectories=recorder.rows() if run.record.trajectories else None, sim_time_s=world.env.now)


LEADER_FOLLOWER = LeaderFollowerScenario()
