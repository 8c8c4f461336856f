"""Wiring a tracker into the world: the analytic model or the full image pipeline, at a frame rate."""

from __future__ import annotations

from collections.abc import Callable
from contextvars import ContextVar

import numpy as np

from testbed.arena import Arena
from testbed.world import World
from tracker.camera import Camera, Scene, render
from tracker.frames import TrackerFrame
from tracker.model import AnalyticTracker, AnalyticTrackerParams
from tracker.pipeline import Pipeline, PipelineConfig
from tracker.service import TrackerService

FRAME_LISTENERS: ContextVar[tuple[Callable[[TrackerFrame], None], ...]] = ContextVar("frame_listeners", default=())
"""Called with every tracker frame when it becomes available (live mode: zenoh, SwisTrack TCP output)."""


def _with_listeners(service: TrackerService) -> TrackerService:
    service.listeners.extend(FRAME_LISTENERS.get())
    return service


def arena_scene(arena: Arena, robot_radius_m: float, marker: str = "disc") -> Scene:
    """What the overhead camera sees of an arena."""
    return Scene(table_m=arena.table_bounds_m, area_m=arena.area_m, line_width_m=arena.line_width_m,
                 lines=arena.lines, walls=arena.walls, obstacles=arena.obstacles, robot_radius_m=robot_radius_m,
                 marker=marker)


def scene_of(world: World, marker: str = "disc") -> Scene:
    radius = world.robots[0].platform.radius_m if world.robots else 0.0355
    return arena_scene(world.arena, radius, marker)


def analytic_tracker(world: World, params: AnalyticTrackerParams, rate_hz: float,
                     outages: tuple[tuple[float, float], ...] = ()) -> TrackerService:
    model = AnalyticTracker(params, world.streams.get("tracker/noise"))

    def capture(t_s: float) -> Callable[[], TrackerFrame]:
        return model.capture(t_s, world.poses())  # (the frame made when read: ``TrackerService``)
    return _with_listeners(TrackerService(world.env, capture, rate_hz, params.latency_s, outages))


def image_tracker(world: World, camera: Camera, rate_hz: float, latency_s: float, marker: str = "disc",
                  outages: tuple[tuple[float, float], ...] = ()) -> TrackerService:
    """Render every frame and run the SwisTrack-like pipeline on it (slow, faithful)."""
    scene = scene_of(world, marker)
    pipeline = Pipeline(camera, scene, config=PipelineConfig(max_tracks=len(world.robots)))  # SwisTrack's MaxNumber
    pipeline.seed({r.id: r.pose[:2] for r in world.robots})
    rng = world.streams.get("tracker/pixels")
    base = pipeline.background.astype(np.uint8)

    def capture(t_s: float) -> TrackerFrame:
        return pipeline.process(render(camera, scene, world.poses(), rng, base=base), t_s)
    return _with_listeners(TrackerService(world.env, capture, rate_hz, latency_s, outages))
