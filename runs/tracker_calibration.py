"""``testbed tracker calibrate``: measure the image pipeline, write the analytic model's parameters.

The pipeline renders and segments every trajectory sample of a recorded run,
seeded with the true initial positions (as an operator initialises
SwisTrack), and its output is compared with ground truth by track id:
- ``rms_error_m``: 2-D RMS position error of correctly identified robots;
- ``position_sigma_m``: the per-axis sigma that error implies;
- ``dropout_prob`` / ``contact_dropout_prob``: a robot without its track,
  clear of others / touching another;
- ``id_swaps``: tracks further than ``swap_distance_m`` from the robot whose
  id they carry (after contact), excluded from the RMS.
"""

from __future__ import annotations

import math
import time
import tomllib
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from runs.render import find_run, robot_radius_m
from runs.results import write_csv_gz, write_toml
from testbed.tracking import arena_scene
from tracker.camera import Camera, Scene, render
from tracker.model import AnalyticTracker, AnalyticTrackerParams
from tracker.pipeline import Pipeline, PipelineConfig

DEFAULT_RUN = """
name = "tracker_calibration_run"
scenario = "avoid"
seed = 7
replicates = 1
duration_s = 60.0
[params]
robots = 10
[record]
trajectories = true
trajectory_rate_hz = 10.0
"""


@dataclass(frozen=True)
class TrackerErrors:
    frames: int
    rms_error_m: float
    position_sigma_m: float
    dropout_prob: float
    contact_dropout_prob: float
    id_swaps: int
    merged_blobs: int
    fps: float
    clear_samples: int = 0
    """Robot-frames clear of others: what ``dropout_prob`` rests on."""
    contact_samples: int = 0
    """Robot-frames touching another: what ``contact_dropout_prob`` rests on."""


def score(truth: np.ndarray, frames: list, contact_distance_m: float, swap_distance_m: float = 0.03
          ) -> tuple[TrackerErrors, list[tuple]]:
    """Compare frames with true poses (samples, N, 3) by track id."""
    squared, rows = [], []
    clear = clear_missing = touching = touching_missing = swaps = merged = 0
    for poses, frame in zip(truth, frames, strict=True):
        d = np.hypot(poses[:, None, 0] - poses[None, :, 0], poses[:, None, 1] - poses[None, :, 1])
        np.fill_diagonal(d, np.inf)
        touch = d.min(axis=1) < contact_distance_m
        tracks = {t.track_id: t for t in frame.tracks}
        merged += frame.events.get("merged", 0)
        for robot, (x, y, _) in enumerate(poses):
            track = tracks.get(robot)
            found = track is not None
            if touch[robot]:
                touching += 1
                touching_missing += not found
            else:
                clear += 1
                clear_missing += not found
            if not found:
                rows.append((frame.t_s, robot, "", "", 0, int(touch[robot])))
                continue
            ex, ey = track.x_m - x, track.y_m - y
            if math.hypot(ex, ey) > swap_distance_m:
                swaps += 1
            else:
                squared.append(ex * ex + ey * ey)
            rows.append((frame.t_s, robot, ex, ey, 1, int(touch[robot])))
    mean_sq = float(np.mean(squared)) if squared else float("nan")
    errors = TrackerErrors(len(frames), math.sqrt(mean_sq), math.sqrt(mean_sq / 2),
                           clear_missing / max(clear, 1), touching_missing / max(touching, 1), swaps, merged, 0.0,
                           clear, touching)
    return errors, rows


def pipeline_errors(truth: np.ndarray, times: np.ndarray, camera: Camera, scene: Scene, seed: int,
                    contact_distance_m: float) -> tuple[TrackerErrors, list[tuple]]:
    pipeline = Pipeline(camera, scene, config=PipelineConfig(max_tracks=truth.shape[1]))
    pipeline.seed({i: (float(x), float(y)) for i, (x, y, _) in enumerate(truth[0])})
    rng = np.random.default_rng(seed)
    base = pipeline.background.astype(np.uint8)
    from runs.runner import progress_bar

    start = time.perf_counter()
    frames = []
    bar = progress_bar(len(times), "tracker calibrate: frames", True)
    for t, poses in zip(times, truth, strict=True):
        frames.append(pipeline.process(render(camera, scene, poses, rng, base=base), float(t)))
        bar.update()
    bar.close()
    fps = len(frames) / (time.perf_counter() - start)
    errors, rows = score(truth, frames, contact_distance_m)
    return replace(errors, fps=fps), rows


def analytic_errors(truth: np.ndarray, times: np.ndarray, params: AnalyticTrackerParams, seed: int) -> TrackerErrors:
    model = AnalyticTracker(params, np.random.default_rng(seed))
    frames = [model.frame(float(t), poses) for t, poses in zip(times, truth, strict=True)]
    return score(truth, frames, params.contact_distance_m)[0]


def load_truth(run_dir: Path, run_id: str) -> tuple[np.ndarray, np.ndarray, Scene]:
    run, arena, traj = find_run(run_dir, run_id)
    traj = traj.sort_values(["t_s", "robot"])
    times = np.sort(traj.t_s.unique())
    n = traj.robot.nunique()
    truth = traj[["x_m", "y_m", "heading_rad"]].to_numpy().reshape(len(times), n, 3)
    return truth, times, arena_scene(arena, robot_radius_m(run))


def calibrate(run_dir: Path | None, out: Path, run_id: str = "0000", camera: Camera | None = None,
              marker: str = "disc", latency_s: float = 0.1, seed: int = 1) -> tuple[TrackerErrors, dict]:
    """Measure the pipeline on a run and write ``out/tracker_model.toml``; return errors and parameters."""
    if run_dir is None:
        from runs.runner import run_experiment
        from runs.spec import ExperimentSpec

        run_dir = out / "run"
        run_experiment(ExperimentSpec(**tomllib.loads(DEFAULT_RUN)), run_dir, jobs=1, progress=False,
                       command=["testbed", "tracker", "calibrate"])
    truth, times, scene = load_truth(run_dir, run_id)
    scene = replace(scene, marker=marker)
    contact = 2 * scene.robot_radius_m + 0.005
    errors, rows = pipeline_errors(truth, times, camera or Camera(), scene, seed, contact)
    params = AnalyticTrackerParams(position_sigma_m=round(errors.position_sigma_m, 7),
                                   dropout_prob=round(errors.dropout_prob, 6),
                                   contact_dropout_prob=round(errors.contact_dropout_prob, 6),
                                   contact_distance_m=round(contact, 6), latency_s=latency_s)
    write_toml(out / "tracker_model.toml", {"tracker": asdict(params)})
    write_csv_gz(out / "tracker_errors.csv.gz", ("t_s", "robot", "error_x_m", "error_y_m", "found", "touching"),
                 rows)
    return errors, asdict(params)
