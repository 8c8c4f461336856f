"""Seed 001's AutoPercep data collection: robots random-walk, cameras record, MoCap labels.

Five Osoyoo cars (``params.robots``; seven for the generalisation set) move
randomly in a 3 x 4 m walled arena, kept apart by a closed-loop controller
on the MoCap poses (seed 001 Sec. III-A: "a MoCap-based closed-loop
controller prevented collisions with other robots and the arena walls"):
a loop function, not the robots' own controllers, as in the paper. Each
robot's camera captures 640 x 480 at 30 fps from its own phase, and every
``save_every``-th frame is stored with its timestamp; the MoCap records every
robot's pose at 100 Hz. The labelling pipeline (``runs.scenarios.perception_labels``) then
pairs, transforms, filters and sorts, and the run writes a dataset folder:

    datasets/<run>/images/r<robot>_<frame>.jpg
    datasets/<run>/labels.csv     one row per kept frame (runs.scenarios.perception_labels.label_columns)
    datasets/<run>/stats.json     frames, kept, label counts, distance histogram (0.25 m bins)

Modelled imperfections, each a parameter: camera timestamp jitter
(``frame_jitter_s``), MoCap noise and per-robot dropout (a marker occluded
for one record). A frame whose nearest complete MoCap record (every robot
tracked) is ``window_s`` or more away is dropped, as in the paper. Values
not given by the paper are marked approximate below.
"""

from __future__ import annotations

import json
import math
from typing import ClassVar

import cv2
import numpy as np
from pydantic import Field

from runs.results import csv_bytes
from runs.scenarios.base import RunResult
from runs.scenarios.columns import METRIC, ROBOT, pick
from runs.scenarios.perception_labels import LabelConfig, label, label_columns, nearest_records
from runs.spec import RunSpec, SpecError, Strict
from testbed.arena import Arena
from testbed.onboard_camera import OnboardCamera, render
from testbed.placement import capacity, random_poses
from testbed.platforms import OSOYOO
from testbed.world import World
from tracker.model import AnalyticTracker, AnalyticTrackerParams

ROBOT_HEIGHT_M = 0.15
"""Height of the car's body as the cameras see it (approximate)."""
WALL_HEIGHT_M = 0.5
"""The arena's surrounding light panels (approximate)."""


class AutoPercepParams(Strict):
    robots: int = Field(5, ge=2)
    """Osoyoo cars in the arena (seed 001: five; seven for the generalisation set)."""
    arena_m: tuple[float, float] = (4.0, 3.0)
    """The walled arena (seed 001: 3 x 4 m)."""
    cruise_m_s: float = Field(0.2, gt=0)
    """Seed 001: the cars drive at 20-35 cm/s."""
    turn_rate_hz: float = Field(0.2, ge=0)
    """How often a robot picks a new random heading (approximate)."""
    keep_apart_m: float = Field(0.6, gt=0)
    """The MoCap controller steers away from robots and walls closer than this (approximate)."""
    save_every: int = Field(3, ge=1)
    """Store every n-th camera frame (3: 10 images per robot and second)."""
    frame_jitter_s: float = Field(0.002, ge=0)
    """Standard deviation of camera timestamps around the capture time (approximate)."""
    mocap_rate_hz: float = Field(100.0, gt=0)
    """MoCap records per second (seed 001: 100 Hz)."""
    mocap_sigma_m: float = Field(0.0005, ge=0)
    """Qualisys-class systems reach sub-millimetre error (approximate)."""
    mocap_dropout_prob: float = Field(0.01, ge=0, le=1)
    """A robot missing from one MoCap record (approximate)."""
    window_s: float = Field(0.005, gt=0)
    """A frame is kept only if a complete MoCap record lies closer in time than this (seed 001: 5 ms)."""
    occlusion_deg: float = Field(5.0, ge=0)
    """A neighbour hidden behind a nearer one within this bearing is not labelled visible."""
    max_neighbours: int = Field(4, ge=1)
    """Label slots per frame (the nearest visible neighbours first)."""
    jpeg_quality: int = Field(90, ge=10, le=100)
    """Quality of the stored JPEG images."""
    camera: OnboardCamera = OnboardCamera()
    """Every robot's onboard camera."""


class MocapController:
    """Random headings, and steering away from what is near: on the latest MoCap poses."""

    def __init__(self, world: World, p: AutoPercepParams, rng: np.random.Generator) -> None:
        self.world, self.p, self.rng = world, p, rng
        self.targets = rng.uniform(-math.pi, math.pi, len(world.robots))
        self.poses: np.ndarray | None = None

    def tick(self, t_s: float) -> None:
        if self.poses is None:
            return
        p, poses, spec = self.p, self.poses, OSOYOO.spec
        n = len(poses)
        dt = spec.control_period_s
        change = self.rng.random(n) < p.turn_rate_hz * dt
        self.targets = np.where(change, self.rng.uniform(-math.pi, math.pi, n), self.targets)
        x0, y0, x1, y1 = self.world.arena.table_bounds_m
        for i in range(n):
            x, y, h = poses[i]
            push = np.zeros(2)
            for j in range(n):
                if j != i:
                    d = np.array([x - poses[j, 0], y - poses[j, 1]])
                    dist = float(np.hypot(*d))
                    if dist < p.keep_apart_m:
                        push += d / max(dist, 1e-6) * (p.keep_apart_m - dist)
            for gap, direction in ((x - x0, (1, 0)), (x1 - x, (-1, 0)), (y - y0, (0, 1)), (y1 - y, (0, -1))):
                if gap < p.keep_apart_m:
                    push += np.array(direction, float) * (p.keep_apart_m - gap) * 2
            desired = np.array([math.cos(self.targets[i]), math.sin(self.targets[i])]) + 4 * push
            heading = math.atan2(desired[1], desired[0])
            if np.hypot(*push) > 0.05:
                self.targets[i] = heading  # keep going the way that was free
            error = math.remainder(heading - h, math.tau)
            v = p.cruise_m_s * max(0.0, math.cos(error))
            omega = max(-2.0, min(2.0, 3.0 * error))
            r, axle = spec.wheel_radius_m, spec.axle_m
            self.world.robots[i].drive.command((v - omega * axle / 2) / r, (v + omega * axle / 2) / r)


class AutoPercepScenario:
    name = "autopercep"
    Params = AutoPercepParams
    metrics: ClassVar[dict[str, str]] = {
        **pick(METRIC, "sim_time_s"),
        "frames": "Camera frames stored (every save_every-th), all robots",
        "frames_kept": "Frames with a complete MoCap record within window_s: the dataset's rows",
        "kept_fraction": "frames_kept / frames",
        "mean_visible": "Mean number of neighbours labelled visible in a kept frame",
        **{f"frames_with_{k}_visible": f"Kept frames with {k} neighbours visible (one column for each count "
                                       "up to max_neighbours)" for k in range(5)},
        "mean_label_distance_m": "Mean distance of the labelled neighbours",
        "image_mb": "Size of the stored images"}
    robot_columns: ClassVar[dict[str, str]] = {**pick(ROBOT, "robot"),
                                               "frames": "Frames this robot's camera stored",
                                               "frames_kept": "Of those, kept in the dataset"}
    files: ClassVar[dict[str, str]] = {
        "datasets/RUN/images/rROBOT_FRAME.jpg": "The stored camera frames",
        "datasets/RUN/labels.csv": "One row per kept frame: image, robot, camera and MoCap times, their "
                                   "mismatch (ms), the number visible, and per neighbour slot its id, position in the "
                                   "camera's frame and whether the slot is filled "
                                   "(runs.scenarios.perception_labels.label_columns)",
        "datasets/RUN/stats.json": "Frames, kept, label counts and a distance histogram (0.25 m bins)"}

    def arena(self, p: AutoPercepParams) -> Arena:
        return Arena(area_m=p.arena_m, lines=False, table_margin_m=0.0)

    def check(self, p: AutoPercepParams) -> None:
        fit = capacity((0.0, 0.0, *p.arena_m), OSOYOO.radius_m, 0.3)
        if p.robots > fit:
            raise SpecError("params.robots", f"{p.robots} cars do not fit {p.arena_m} m with 0.3 m between them; "
                            f"at most {fit}")
        if p.max_neighbours >= p.robots:
            raise SpecError("params.max_neighbours", f"must be less than params.robots ({p.robots})")

    def run(self, run: RunSpec) -> RunResult:
        p: AutoPercepParams = run.params
        arena = self.arena(p)
        world = World(arena, run.seed)
        poses = random_poses(p.robots, (0.0, 0.0, *arena.area_m), OSOYOO.radius_m, world.streams.get("placement"),
                             clearance_m=0.3)
        for pose in poses:
            world.add_robot(OSOYOO, pose)
        mocap = AnalyticTracker(AnalyticTrackerParams(
            position_sigma_m=p.mocap_sigma_m, dropout_prob=p.mocap_dropout_prob,
            contact_dropout_prob=p.mocap_dropout_prob, latency_s=0.0, heading=True, heading_sigma_rad=0.002),
            world.streams.get("mocap"))
        records: list[tuple[float, np.ndarray]] = []  # (t, (N, 3) with nan where missing)
        controller = MocapController(world, p, world.streams.get("controller"))

        def record(t_s: float) -> None:
            frame = mocap.frame(t_s, world.poses())
            table = np.full((p.robots, 3), np.nan)
            for track in frame.tracks:
                table[track.track_id] = (track.x_m, track.y_m, track.heading_rad)
            records.append((round(t_s, 6), table))
            if not np.isnan(table).any():
                controller.poses = table
        world.every(1.0 / p.mocap_rate_hz, record)
        world.every(OSOYOO.spec.control_period_s, controller.tick, phase_s=0.005)

        walls = arena.wall_segments()
        frames: list[tuple[int, int, float, bytes]] = []  # robot, frame number, timestamp, jpeg
        for robot in world.robots:
            self._camera(world, robot.id, p, walls, frames)
        world.run(run.duration_s)
        return self._dataset(run, p, records, frames)

    def _camera(self, world: World, robot_id: int, p: AutoPercepParams, walls, frames: list) -> None:
        period = 1.0 / p.camera.fps
        stream = world.streams.get(f"robot/{robot_id}/camera")
        phase = float(stream.uniform(0, period))
        count = [0]

        def capture(t_s: float) -> None:
            k = count[0]
            count[0] += 1
            if k % p.save_every:
                return
            poses = world.poses()
            others = np.delete(poses, robot_id, axis=0)
            image = render(p.camera, poses[robot_id], others, OSOYOO.radius_m, ROBOT_HEIGHT_M, walls, WALL_HEIGHT_M,
                           stream)
            ok, jpeg = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, p.jpeg_quality])
            if not ok:
                raise RuntimeError("OpenCV could not encode a camera frame as JPEG")
            stamp = t_s + float(stream.normal(0.0, p.frame_jitter_s)) if p.frame_jitter_s else t_s
            frames.append((robot_id, k, round(stamp, 6), jpeg.tobytes()))
        world.every(period, capture, phase_s=phase)

    def _dataset(self, run: RunSpec, p: AutoPercepParams, records, frames) -> RunResult:
        config = LabelConfig(window_s=p.window_s, hfov_deg=p.camera.hfov_deg, occlusion_deg=p.occlusion_deg,
                             max_neighbours=p.max_neighbours, camera_offset_m=p.camera.offset_m)
        complete = [(t, table) for t, table in records if not np.isnan(table).any()]
        times = np.array([t for t, _ in complete])
        folder = f"datasets/{run.run_id}"
        files: dict[str, bytes] = {}
        rows, counts, distances = [], np.zeros(p.max_neighbours + 1, int), []
        frames = sorted(frames, key=lambda f: (f[2], f[0]))
        index, mismatch = nearest_records(np.array([f[2] for f in frames]), times) if len(times) else ([], [])
        for (robot, k, stamp, jpeg), i, m in zip(frames, index, mismatch, strict=True):
            if m >= p.window_s:
                continue
            t_mocap, table = complete[i]
            ids = np.array([j for j in range(p.robots) if j != robot])
            labels = label(table[robot], table[ids], ids, config)
            name = f"images/r{robot}_{k:06d}.jpg"
            files[f"{folder}/{name}"] = jpeg
            slots: list = []
            for n in range(p.max_neighbours):
                slots += [labels[n][0], round(labels[n][1], 5), round(labels[n][2], 5), 1] if n < len(labels) \
                    else ["", 0.0, 0.0, 0]
            rows.append((name, robot, stamp, t_mocap, round(m * 1000, 3), len(labels), *slots))
            counts[len(labels)] += 1
            distances += [d for *_, d in labels]
        files[f"{folder}/labels.csv"] = csv_bytes(label_columns(p.max_neighbours), rows)
        histogram, edges = np.histogram(distances, bins=np.arange(0.0, 5.25, 0.25))
        stats = {"frames": len(frames), "kept": len(rows), "kept_fraction": len(rows) / max(len(frames), 1),
                 "label_counts": {str(k): int(c) for k, c in enumerate(counts)},
                 "distance_histogram": {"bin_edges_m": [round(e, 2) for e in edges.tolist()],
                                        "counts": histogram.tolist()},
                 "mocap_records": len(records), "complete_mocap_records": len(complete),
                 "image_bytes": sum(len(f[3]) for f in frames)}
        files[f"{folder}/stats.json"] = (json.dumps(stats, indent=2, sort_keys=True) + "\n").encode()
        metrics = {"sim_time_s": run.duration_s, "frames": len(frames), "frames_kept": len(rows),
                   "kept_fraction": stats["kept_fraction"],
                   "mean_visible": float(np.mean([r[5] for r in rows])) if rows else 0.0,
                   **{f"frames_with_{k}_visible": int(c) for k, c in enumerate(counts)},
                   "mean_label_distance_m": float(np.mean(distances)) if distances else 0.0,
                   "image_mb": round(stats["image_bytes"] / 1e6, 3)}
        per_robot = [{"robot": r, "frames": sum(1 for f in frames if f[0] == r),
                      "frames_kept": sum(1 for row in rows if row[1] == r)} for r in range(p.robots)]
        return RunResult(status="ok", metrics=metrics, robots=per_robot, files=files, sim_time_s=run.duration_s)


AUTOPERCEP = AutoPercepScenario()
