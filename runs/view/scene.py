"""The scene (what does not move) and a world's state (what does), as JSON for the page.

A scene holds the arena to scale (table, boundary lines, walls, obstacles,
movable objects where they start), the robots' footprint radius, the
scenario's targets where it has them (the lamp's two configurations) and the
fixed radio nodes (the lamp's basestation). A state holds the simulated
time, each robot's pose and LED state, and optionally the movable objects'
poses, tracker fixes and radio frames with their fates.
"""

from __future__ import annotations

from typing import Any

from runs.render import robot_radius_m
from runs.scenarios import get_scenario
from runs.spec import RunSpec
from testbed.arena import Arena

FATES = ("received", "noise", "collision", "busy", "host_drop", "duplicate")
"""The fates a radio line is drawn in (the page's legend, in this order)."""


def arena_json(arena: Arena) -> dict[str, Any]:
    return {"area_m": list(arena.area_m), "table_bounds_m": list(arena.table_bounds_m), "lines": arena.lines,
            "line_width_m": arena.line_width_m, "wall_thickness_m": arena.wall_thickness_m,
            "walls": [[*a, *b] for a, b in arena.walls],
            "obstacles": [[list(p) for p in poly] for poly in arena.obstacles],
            "movables": [{"name": m.name, "vertices_m": [list(v) for v in m.vertices_m],
                          "position_m": list(m.position_m), "angle_rad": m.angle_rad} for m in arena.movables]}


def scene_of(run: RunSpec, title: str = "", arena: Arena | None = None) -> dict[str, Any]:
    """The scene of ``run`` from its spec (``arena``: the one it ran in, if known; else the scenario's, or a
    default table for a scenario that builds its arena during the run)."""
    scenario = get_scenario(run.scenario)
    params = run.params
    if arena is None:
        arena = scenario.arena(params) if hasattr(scenario, "arena") else Arena()
    targets = scenario.targets_m(params) if hasattr(scenario, "targets_m") else []
    nodes = scenario.fixed_nodes_m(params) if hasattr(scenario, "fixed_nodes_m") else {}
    radius = robot_radius_m(run)
    return {"title": title or f"{run.scenario}, run {run.run_id} (seed {run.seed})", "scenario": run.scenario,
            "run": run.run_id, "arena": arena_json(arena), "robot_radius_m": radius,
            "targets": [{"label": label, "points_m": [list(p) for p in points]} for label, points in targets],
            "target_tolerance_m": float(getattr(params, "fill_tolerance_m", radius)),
            "nodes": {str(k): [x, y, name] for k, (name, x, y) in nodes.items()}, "fates": list(FATES),
            "version": 0}


def world_state(world: Any, rtf: float | None = None) -> dict[str, Any]:
    """A live world's state now (reads only: watching never changes a run)."""
    robots = []
    for robot in world.robots:
        x, y, heading = robot.pose
        robots.append([robot.id, x, y, heading, int(robot.led_on), int(robot.alive)])
    movables = [[name, body.position.x, body.position.y, body.angle] for name, body in world.movables.items()]
    return {"t_s": world.env.now, "rtf": rtf, "robots": robots, "movables": movables}
