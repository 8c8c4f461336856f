"""The arena: a table with boundary lines on its floor, walls, obstacles and movable objects.

Coordinates are metres with the origin at the lower-left corner of the marked
area (the inside edge of the boundary lines), x along its length. The lines
are drawn just outside the marked area, so the free area is exactly
``area_m``; the table extends ``table_margin_m`` beyond the marked area on
every side and its edge is a wall (a real e-puck would fall off; here it
stops).

Simplifications: the floor has two reflectances (white table, black line);
static walls and obstacles are rigid and, unless ``wall_friction`` says otherwise, frictionless against robots; a
movable object slides with Coulomb floor friction, either at its centre
(``friction_cells = 1``: a capped force and a capped torque, so it turns about
its centre) or spread over its footprint as a uniform pressure on a grid of
points (``friction_cells > 1``), so a long box pushed at one end pivots about a
point near its other end as a real one does. Validated against the
hand-computed pivot of a uniform bar (``tests/test_drive.py``): pushed
sideways at one end, a bar of length L on uniform friction turns about the
point L / sqrt(2) from the pushed end. The floor is flat and its friction the
same everywhere (the thesis' worn floor with bumps is not modelled).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pymunk

ROBOT, WALL, MOVABLE = 1, 2, 3  # pymunk collision types

Point = tuple[float, float]


@dataclass(frozen=True)
class MovableObject:
    """A rigid convex polygon that slides on the floor (e.g. seed 003's box)."""

    name: str
    vertices_m: tuple[Point, ...]
    position_m: Point
    angle_rad: float = 0.0
    mass_kg: float = 1.0
    floor_friction: float = 0.4
    """Coulomb friction coefficient against the floor."""
    friction_cells: int = 1
    """Cells along the footprint's longer side that the floor friction is spread over (square-ish cells, an
    equal share of the weight at each cell's centre inside the footprint); 1: all of it at the centre."""


@dataclass(frozen=True)
class Arena:
    area_m: Point = (1.5, 0.9)
    """Marked area inside the boundary lines (seed 002: 150 x 90 cm)."""
    line_width_m: float = 0.02
    """Width of the black boundary line; seed 002 does not give it: approximate."""
    lines: bool = True
    table_margin_m: float = 0.1
    """How far the table extends beyond the marked area; approximate for seed 002."""
    walls: tuple[tuple[Point, Point], ...] = ()
    """Interior walls as segments."""
    wall_thickness_m: float = 0.01
    wall_friction: float = 0.0
    """Walls' and obstacles' pymunk friction against robots (pymunk multiplies the two shapes'); 0: they slide."""
    obstacles: tuple[tuple[Point, ...], ...] = ()
    """Static convex polygons."""
    movables: tuple[MovableObject, ...] = field(default=())

    @property
    def table_bounds_m(self) -> tuple[float, float, float, float]:
        m = self.table_margin_m
        return (-m, -m, self.area_m[0] + m, self.area_m[1] + m)

    def floor_reflectance(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """1 on the white table, 0 on a boundary line."""
        x, y = np.asarray(x, float), np.asarray(y, float)
        if not self.lines:
            return np.ones(np.broadcast(x, y).shape)
        w = self.line_width_m
        length, width = self.area_m
        outer = (x > -w) & (x < length + w) & (y > -w) & (y < width + w)
        inner = (x >= 0) & (x <= length) & (y >= 0) & (y <= width)
        return np.where(outer & ~inner, 0.0, 1.0)

    def reflectance_at(self, x: float, y: float) -> float:
        """``floor_reflectance`` of one point, in plain floats: a robot's floor sensors read three points
        per tick, where numpy's call overhead costs more than the arithmetic."""
        if not self.lines:
            return 1.0
        w = self.line_width_m
        length, width = self.area_m
        outer = -w < x < length + w and -w < y < width + w
        inner = 0 <= x <= length and 0 <= y <= width
        return 0.0 if outer and not inner else 1.0

    def outside_area_m(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """How far a point lies outside the marked area (0 inside)."""
        x, y = np.asarray(x, float), np.asarray(y, float)
        dx = np.maximum(np.maximum(-x, x - self.area_m[0]), 0.0)
        dy = np.maximum(np.maximum(-y, y - self.area_m[1]), 0.0)
        return np.hypot(dx, dy)

    def wall_segments(self) -> tuple[tuple[Point, Point], ...]:
        """The table edge's four sides, then the interior walls: every static segment of the arena."""
        x0, y0, x1, y1 = self.table_bounds_m
        corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        return tuple((corners[i], corners[(i + 1) % 4]) for i in range(4)) + tuple(self.walls)

    def build(self, space: pymunk.Space) -> dict[str, pymunk.Body]:
        """Add the table edge, walls and obstacles to ``space``; return the movable bodies."""
        radius = self.wall_thickness_m / 2
        segments = self.wall_segments()
        static = space.static_body
        for a, b in segments:
            shape = pymunk.Segment(static, a, b, radius)
            shape.collision_type, shape.friction, shape.elasticity = WALL, self.wall_friction, 0.0
            space.add(shape)
        for vertices in self.obstacles:
            shape = pymunk.Poly(static, vertices)
            shape.collision_type, shape.friction, shape.elasticity = WALL, self.wall_friction, 0.0
            space.add(shape)
        return {m.name: add_movable(space, m) for m in self.movables}


def add_floor_friction(space: pymunk.Space, body: pymunk.Body, force_n: float,
                       torque_nm: float) -> tuple[pymunk.Body, pymunk.PivotJoint, pymunk.GearJoint]:
    """Drag ``body`` towards the velocity of a kinematic control body with bounded force.

    This is pymunk's top-down friction idiom: a pivot joint and a gear joint
    with no positional correction (``max_bias = 0``) act as velocity
    constraints whose force is capped at the traction (or friction) limit.
    With the control body at rest they are Coulomb friction; a drive moves the
    control body to pull the robot along.
    """
    control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    control.position = body.position
    pivot = pymunk.PivotJoint(control, body, (0, 0), (0, 0))
    pivot.max_bias, pivot.max_force = 0.0, force_n
    gear = pymunk.GearJoint(control, body, 0.0, 1.0)
    gear.max_bias, gear.max_force = 0.0, torque_nm
    space.add(control, pivot, gear)
    return control, pivot, gear


def add_movable(space: pymunk.Space, obj: MovableObject) -> pymunk.Body:
    moment = pymunk.moment_for_poly(obj.mass_kg, obj.vertices_m)
    body = pymunk.Body(obj.mass_kg, moment)
    body.position, body.angle = obj.position_m, obj.angle_rad
    shape = pymunk.Poly(body, obj.vertices_m)
    shape.collision_type, shape.friction, shape.elasticity = MOVABLE, 0.3, 0.0
    space.add(body, shape)
    force = obj.floor_friction * obj.mass_kg * 9.81
    if obj.friction_cells <= 1:
        reach = max(np.hypot(*v) for v in obj.vertices_m)
        add_floor_friction(space, body, force, force * reach / 2)
        return body
    points = friction_points(obj.vertices_m, obj.friction_cells)
    for point in points:  # a velocity constraint at each point, capped at its share of the friction
        joint = pymunk.PivotJoint(space.static_body, body, (0.0, 0.0), point)
        joint.max_bias, joint.max_force = 0.0, force / len(points)
        space.add(joint)
    return body


def friction_points(vertices_m: tuple[Point, ...], cells: int) -> list[Point]:
    """Centres of a grid of near-square cells over a convex footprint (in its own frame), ``cells`` along the
    longer side of its bounding box, keeping those inside it: where a uniform floor pressure acts."""
    xs, ys = zip(*vertices_m, strict=True)
    x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    side = max(x1 - x0, y1 - y0) / cells
    nx, ny = max(1, round((x1 - x0) / side)), max(1, round((y1 - y0) / side))
    points = [(x0 + (i + 0.5) * (x1 - x0) / nx, y0 + (j + 0.5) * (y1 - y0) / ny) for i in range(nx) for j in range(ny)]
    inside = [p for p in points if inside_convex(p, vertices_m)]
    return inside or [(0.0, 0.0)]


def inside_convex(point: Point, vertices_m: tuple[Point, ...]) -> bool:
    """Whether ``point`` is inside (or on) a convex polygon, whichever way round its vertices go."""
    px, py = point
    crosses = [(bx - ax) * (py - ay) - (by - ay) * (px - ax)
               for (ax, ay), (bx, by) in zip(vertices_m, (*vertices_m[1:], vertices_m[0]), strict=True)]
    return all(c >= -1e-12 for c in crosses) or all(c <= 1e-12 for c in crosses)
