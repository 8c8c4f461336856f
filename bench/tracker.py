"""Tracker speed: frames per second of the image pipeline and of the analytic model.

The image pipeline (render + background subtraction + blobs + tracking) at
640 x 480 and 1280 x 960 with 10 and 100 robots (on a table grown to keep
seed 002's density), and the analytic model on the same poses, in one
invocation; the ratio is what the analytic model saves. Rendering and
processing are timed apart.

Usage: python bench/tracker.py [--frames 40]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

# Scripts here are named like the packages they measure; keep this folder off the import path
# (spawned worker processes inherit the path).
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != os.path.dirname(os.path.abspath(__file__))]

import numpy as np  # noqa: E402

from testbed.placement import random_poses  # noqa: E402
from tracker.camera import Camera, Scene, render  # noqa: E402
from tracker.model import AnalyticTracker, AnalyticTrackerParams  # noqa: E402
from tracker.pipeline import Pipeline, PipelineConfig  # noqa: E402


def setup(robots: int, width: int, height: int):
    side = math.sqrt(robots / 10)
    area = (1.5 * side, 0.9 * side)
    scene = Scene(table_m=(-0.1, -0.1, area[0] + 0.1, area[1] + 0.1), area_m=area)
    hfov = 2 * math.degrees(math.atan((area[0] + 0.3) / 2 / 2.0))
    camera = Camera(width_px=width, height_px=height, position_m=(area[0] / 2, area[1] / 2, 2.0),
                    look_at_m=(area[0] / 2, area[1] / 2, 0.0), hfov_deg=hfov)
    rng = np.random.default_rng(1)
    poses = np.array(random_poses(robots, (0, 0, *area), 0.0355, rng, clearance_m=0.02))
    return camera, scene, poses, rng


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=40)
    args = parser.parse_args()
    print(f"{'robots':>6} {'resolution':>11} {'render fps':>11} {'process fps':>12} {'pipeline fps':>13} "
          f"{'analytic fps':>13} {'ratio':>8}")
    for robots in (10, 100):
        for width, height in ((640, 480), (1280, 960)):
            camera, scene, poses, rng = setup(robots, width, height)
            pipeline = Pipeline(camera, scene, config=PipelineConfig(max_tracks=robots))
            pipeline.seed({i: (p[0], p[1]) for i, p in enumerate(poses)})
            base = pipeline.background.astype(np.uint8)
            start = time.perf_counter()
            images = [render(camera, scene, poses, rng, base=base) for _ in range(args.frames)]
            render_s = time.perf_counter() - start
            start = time.perf_counter()
            for k, image in enumerate(images):
                pipeline.process(image, k * 0.1)
            process_s = time.perf_counter() - start
            model = AnalyticTracker(AnalyticTrackerParams(), rng)
            reps = args.frames * 50
            start = time.perf_counter()
            for k in range(reps):
                model.frame(k * 0.1, poses)
            analytic_fps = reps / (time.perf_counter() - start)
            pipeline_fps = args.frames / (render_s + process_s)
            print(f"{robots:>6} {width:>5}x{height:<5} {args.frames / render_s:>11.1f} "
                  f"{args.frames / process_s:>12.1f} {pipeline_fps:>13.1f} {analytic_fps:>13.0f} "
                  f"{analytic_fps / pipeline_fps:>8.0f}")
    print(f"robots={robots} resolution={width}x{height} pipeline_fps={pipeline_fps:.1f} "
          f"analytic_fps={analytic_fps:.0f} speedup={analytic_fps / pipeline_fps:.0f}")


if __name__ == "__main__":
    main()
