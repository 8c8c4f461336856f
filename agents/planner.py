"""Grid path planning on a known map: a wavefront from the goal, then descent to it (seed 004 Sec. IV-A).

The paper's leaders plan with a "dual wavefront" planner; this is the single
wavefront it builds on, over an occupancy grid of the map's walls inflated by
the robot's radius and a clearance, thinned to waypoints wherever the path
turns. Two costs:

- ``max_radius_m = 0``: the shortest path, breadth-first distances descended
  from the start (8-connected). It hugs corners at the inflated clearance.
- ``max_radius_m > 0``: the cost of Player's ``wavefront`` driver (Player's
  ``plan_plan.c``, ``update_plan``). The paper's robots ran on Player (Sec.
  VI); its own "dual wavefront" planner (its reference [7]) is not given, so
  the model takes the cost of the wavefront planner Player ships: Dijkstra
  from the goal over 8-connected cells, each step costing its length plus
  ``dist_penalty * (max_radius_m - clearance)`` for a cell nearer a wall
  than ``max_radius_m`` (Player's defaults: 1 m and 1.0, the penalty in
  metres per cell entered). Paths keep to the middle of corridors and pass
  doorways through their centres. Obstacles the laser finds are avoided but
  not penalised (Player's dynamic obstacle distances are not modelled).

Pure Python and numpy, so it runs on the robot.
"""

from __future__ import annotations

import heapq
import math
from collections import deque

import numpy as np

Point = tuple[float, float]


class GridMap:
    def __init__(self, walls: list[tuple[Point, Point]], bounds_m: tuple[float, float, float, float],
                 resolution_m: float = 0.1, inflate_m: float = 0.35, max_radius_m: float = 0.0,
                 dist_penalty: float = 1.0) -> None:
        self.walls, self.resolution_m, self.bounds = walls, resolution_m, bounds_m
        self.max_radius_m, self.dist_penalty = max_radius_m, dist_penalty
        x0, y0, x1, y1 = bounds_m
        self.shape = (math.ceil((x1 - x0) / resolution_m), math.ceil((y1 - y0) / resolution_m))
        xs = x0 + (np.arange(self.shape[0]) + 0.5) * resolution_m
        ys = y0 + (np.arange(self.shape[1]) + 0.5) * resolution_m
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        clearance = np.full(self.shape, np.inf)
        for (ax, ay), (bx, by) in walls:
            ex, ey = bx - ax, by - ay
            t = np.clip(((gx - ax) * ex + (gy - ay) * ey) / max(ex * ex + ey * ey, 1e-12), 0, 1)
            clearance = np.minimum(clearance, np.hypot(gx - ax - t * ex, gy - ay - t * ey))
        self.free = clearance > inflate_m
        self.static_free = self.free.copy()
        self.penalty = dist_penalty * np.maximum(max_radius_m - clearance, 0.0)
        """Player's obstacle cost of entering each cell, metres."""

    def cell(self, p: Point) -> tuple[int, int]:
        i = int((p[0] - self.bounds[0]) / self.resolution_m)
        j = int((p[1] - self.bounds[1]) / self.resolution_m)
        return min(max(i, 0), self.shape[0] - 1), min(max(j, 0), self.shape[1] - 1)

    def centre(self, c: tuple[int, int]) -> Point:
        return (self.bounds[0] + (c[0] + 0.5) * self.resolution_m, self.bounds[1] + (c[1] + 0.5) * self.resolution_m)

    def block(self, p: Point, radius_m: float) -> None:
        """Mark an obstacle the map does not know (seen by the laser) and its surroundings occupied."""
        r = math.ceil(radius_m / self.resolution_m)
        i, j = self.cell(p)
        self.free[max(i - r, 0):i + r + 1, max(j - r, 0):j + r + 1] = False

    def plan(self, start: Point, goal: Point) -> list[Point] | None:
        """Waypoints from ``start`` to ``goal`` (the goal last), or None when no path exists."""
        free = self.free.copy()
        s, g = self.cell(start), self.cell(goal)
        free[s] = free[g] = True
        path = self._shortest(free, s, g) if self.max_radius_m <= 0 else self._player(free, s, g)
        if path is None:
            return None
        return self._waypoints(path, goal)

    def _shortest(self, free: np.ndarray, s: tuple[int, int], g: tuple[int, int]) -> list | None:
        distance = np.full(self.shape, -1, np.int32)
        distance[g] = 0
        queue = deque([g])
        steps = [(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1)]
        while queue:
            c = queue.popleft()
            if c == s:
                break
            for di, dj in steps[:4]:
                n = (c[0] + di, c[1] + dj)
                if 0 <= n[0] < self.shape[0] and 0 <= n[1] < self.shape[1] and free[n] and distance[n] < 0:
                    distance[n] = distance[c] + 1
                    queue.append(n)
        if distance[s] < 0:
            return None
        path, c = [s], s
        while c != g:
            options = [(c[0] + di, c[1] + dj) for di, dj in steps]
            options = [n for n in options if 0 <= n[0] < self.shape[0] and 0 <= n[1] < self.shape[1]
                       and 0 <= distance[n] < distance[c]]
            c = min(options, key=lambda n: (distance[n], abs(n[0] - c[0]) + abs(n[1] - c[1])))
            path.append(c)
        return path

    def _player(self, free: np.ndarray, s: tuple[int, int], g: tuple[int, int]) -> list | None:
        """Player's wavefront: Dijkstra from the goal, then each cell's successor towards it."""
        nx, ny = self.shape
        step = self.resolution_m
        penalty = self.penalty.tolist()
        free_list = free.tolist()
        cost = {g: 0.0}
        toward: dict[tuple[int, int], tuple[int, int]] = {}
        heap = [(0.0, g)]
        moves = [(di, dj, step * math.hypot(di, dj)) for di in (-1, 0, 1) for dj in (-1, 0, 1) if di or dj]
        while heap:
            c_cost, c = heapq.heappop(heap)
            if c == s:
                break
            if c_cost > cost[c]:
                continue
            for di, dj, length in moves:
                i, j = c[0] + di, c[1] + dj
                if not (0 <= i < nx and 0 <= j < ny and free_list[i][j]):
                    continue
                n_cost = c_cost + length + penalty[i][j]
                if n_cost < cost.get((i, j), math.inf):
                    cost[(i, j)], toward[(i, j)] = n_cost, c
                    heapq.heappush(heap, (n_cost, (i, j)))
        if s not in cost:
            return None
        path = [s]
        while path[-1] != g:
            path.append(toward[path[-1]])
        return path

    def _waypoints(self, path: list, goal: Point) -> list[Point]:
        def turns(k: int) -> bool:
            before = (path[k][0] - path[k - 1][0], path[k][1] - path[k - 1][1])
            return before != (path[k + 1][0] - path[k][0], path[k + 1][1] - path[k][1])
        waypoints = [self.centre(path[k]) for k in range(1, len(path) - 1) if turns(k)]
        return [*waypoints, goal]
