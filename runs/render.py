"""Pictures of a run from its results folder: a PNG of the trajectories or an MP4 replay."""

from __future__ import annotations

import contextlib
import io
import os
import tempfile
import tomllib
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pandas as pd

from runs.results import atomic_write
from runs.scenarios import expand, get_scenario
from runs.spec import ExperimentSpec, RunSpec, SpecError
from testbed.arena import Arena
from testbed.platforms import PLATFORMS


def find_run(results: Path, run_id: str) -> tuple[RunSpec, Arena, pd.DataFrame]:
    spec_file = results / "experiment.toml"
    if not spec_file.exists():
        raise SpecError("DIR", f"{results} is not a results folder (no experiment.toml)")
    spec = ExperimentSpec(**tomllib.loads(spec_file.read_text()))
    runs = {r.run_id: r for r in expand(spec)}
    if run_id not in runs:
        raise SpecError("--run", f"no run {run_id!r}; runs are {min(runs)} to {max(runs)}")
    traj = results / "trajectories" / f"{run_id}.csv.gz"
    if not traj.exists():
        raise SpecError("--run", f"run {run_id} has no trajectories (set record.trajectories = true)")
    run = runs[run_id]
    trajectories = pd.read_csv(traj)
    scenario = get_scenario(spec.scenario)
    if hasattr(scenario, "arena"):
        return run, scenario.arena(run.params), trajectories
    # a scenario that builds its arena during the run (seed 000's chains): the extent the robots covered
    size = (float(trajectories.x_m.max()) + 0.1, float(trajectories.y_m.max()) + 0.1) if len(trajectories) else (1, 1)
    return run, Arena(area_m=size, lines=False, table_margin_m=0.0), trajectories


def robot_radius_m(run: RunSpec) -> float:
    platform = getattr(run.params, "platform", "epuck")
    return PLATFORMS[platform].radius_m if platform in PLATFORMS else 0.035


def render_png(results: Path, run_id: str, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Polygon, Rectangle

    run, arena, traj = find_run(results, run_id)
    x0, y0, x1, y1 = arena.table_bounds_m
    fig, ax = plt.subplots(figsize=(9, 9 * (y1 - y0) / (x1 - x0) + 0.8))
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor="#f4f1ea", edgecolor="#555", lw=2))
    if arena.lines:
        w = arena.line_width_m
        ax.add_patch(Rectangle((-w / 2, -w / 2), arena.area_m[0] + w, arena.area_m[1] + w, fill=False,
                               edgecolor="black", lw=w * 72 * 9 / (x1 - x0)))
    for a, b in arena.walls:
        ax.plot([a[0], b[0]], [a[1], b[1]], color="#444", lw=3)
    for poly in arena.obstacles:
        ax.add_patch(Polygon(poly, closed=True, color="#777"))
    radius = robot_radius_m(run)
    scenario = get_scenario(run.scenario)
    targets = scenario.targets_m(run.params) if hasattr(scenario, "targets_m") else []
    for (label, points), style in zip(targets, ("--", ":"), strict=False):
        for k, (x, y) in enumerate(points):
            ax.add_patch(Circle((x, y), radius, fill=False, edgecolor="#333", lw=1.0, ls=style,
                                label=label if k == 0 else None))
    colours = plt.colormaps["tab10"]
    for robot, group in traj.groupby("robot"):
        c = colours(int(robot) % 10)
        ax.plot(group.x_m, group.y_m, color=c, lw=0.8, alpha=0.8)
        ax.plot(group.x_m.iloc[0], group.y_m.iloc[0], "o", color=c, ms=3)
        xe, ye, he = group.x_m.iloc[-1], group.y_m.iloc[-1], group.heading_rad.iloc[-1]
        ax.add_patch(Circle((xe, ye), radius, facecolor=c, edgecolor="black", lw=0.6, alpha=0.9))
        ax.plot([xe, xe + radius * np.cos(he)], [ye, ye + radius * np.sin(he)], color="black", lw=0.8)
        if int(robot) >= 0:
            ax.annotate(str(int(robot)), (xe, ye), ha="center", va="center", fontsize=7, color="white",
                        fontweight="bold")
    if targets:
        ax.legend(loc="upper right", fontsize=8, title="target positions")
    ax.set_xlim(x0 - 0.02, x1 + 0.02)
    ax.set_ylim(y0 - 0.02, y1 + 0.02)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    what = ", ".join(f"{k}={getattr(run.params, k)}" for k in ("scheme", "first", "second", "controller", "experiment")
                     if hasattr(run.params, k))
    ax.set_title(f"{results.name}, run {run_id} (seed {run.seed}){': ' + what if what else ''}\n"
                 "trajectories from the small dots; final poses filled, with robot ids", fontsize=10)
    fig.tight_layout()
    image = io.BytesIO()
    fig.savefig(image, dpi=120, format=path.suffix.lstrip(".") or "png")
    plt.close(fig)
    atomic_write(path, image.getvalue())


VIDEO_CODECS = {".webm": ("VP90",), ".mp4": ("avc1", "mp4v")}
"""By file type, the codecs tried in order: VP9 in WebM plays in every browser; in MP4, H.264 where OpenCV's
build has an encoder (the pip wheels have none), else MPEG-4 part 2, which players such as VLC play and
browsers do not."""


def open_video(path: Path, rate_hz: float, size: tuple[int, int]) -> tuple[object, str]:
    """A writer for ``path`` (a file the caller made, in a folder it can write) and the codec it got."""
    import cv2

    for codec in VIDEO_CODECS[path.suffix]:
        writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*codec), float(rate_hz), size)
        if writer.isOpened():
            return writer, codec
        writer.release()
    raise SpecError("--out", f"this OpenCV build cannot write {path.suffix} video with "
                    f"{', '.join(VIDEO_CODECS[path.suffix])}; try {'.mp4' if path.suffix == '.webm' else '.webm'}")


@contextlib.contextmanager
def video_file(path: Path) -> Iterator[Path]:
    """A temporary name beside ``path``, renamed into place when the video is complete (removed if not),
    so a reader never sees half a video; an unwritable folder fails here, as an ``OSError``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    os.close(fd)
    try:
        yield Path(name)
        os.replace(name, path)
    finally:
        Path(name).unlink(missing_ok=True)


def render_mp4(results: Path, run_id: str, path: Path, px_per_m: float = 600.0, fps: float | None = None,
               speed: float = 1.0) -> tuple[int, str]:
    """Replay the trajectories as video (one frame per sample, played ``speed`` times faster than
    simulated time); return the frame count and the codec."""
    import cv2

    run, arena, traj = find_run(results, run_id)
    x0, y0, x1, y1 = arena.table_bounds_m
    width, height = int((x1 - x0) * px_per_m) // 2 * 2, int((y1 - y0) * px_per_m) // 2 * 2

    def px(x: float, y: float) -> tuple[int, int]:
        return round((x - x0) * px_per_m), round((y1 - y) * px_per_m)

    background = np.full((height, width, 3), (234, 241, 244), np.uint8)
    if arena.lines:
        w = arena.line_width_m
        cv2.rectangle(background, px(-w / 2, arena.area_m[1] + w / 2), px(arena.area_m[0] + w / 2, -w / 2),
                      (0, 0, 0), max(1, int(w * px_per_m)))
    for a, b in arena.walls:
        cv2.line(background, px(*a), px(*b), (60, 60, 60), 3)
    for poly in arena.obstacles:
        cv2.fillPoly(background, [np.array([px(*p) for p in poly], np.int32)], (110, 110, 110))
    times = np.sort(traj.t_s.unique())
    rate = fps or (1.0 / np.median(np.diff(times)) if len(times) > 1 else 10.0)
    radius = max(2, int(robot_radius_m(run) * px_per_m))
    palette = [(180, 119, 31), (14, 127, 255), (44, 160, 44), (40, 39, 214), (189, 103, 148),
               (75, 86, 140), (194, 119, 227), (127, 127, 127), (34, 189, 188), (207, 190, 23)]
    with video_file(path) as partial:
        writer, codec = open_video(partial, rate * speed, (width, height))
        for t, frame_rows in traj.groupby("t_s", sort=True):
            frame = background.copy()
            for row in frame_rows.itertuples():
                c = palette[int(row.robot) % len(palette)]
                centre = px(row.x_m, row.y_m)
                cv2.circle(frame, centre, radius, c, -1, cv2.LINE_AA)
                tip = px(row.x_m + robot_radius_m(run) * np.cos(row.heading_rad),
                         row.y_m + robot_radius_m(run) * np.sin(row.heading_rad))
                cv2.line(frame, centre, tip, (0, 0, 0), 2, cv2.LINE_AA)
            cv2.putText(frame, f"t = {t:7.2f} s", (10, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (0, 0, 0), 2)
            writer.write(frame)
        writer.release()
    return len(times), codec
