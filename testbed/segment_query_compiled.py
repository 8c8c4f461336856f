"""pymunk's ``Space.segment_query_first`` for one robot's IR rays, compiled, in Chipmunk's own arithmetic.

A robot with an agent of its own senses alone, at its own phase, so its IR
sweep (``ProximitySensors.distances_m``) asks pymunk for each of its rays:
on the lamp about 55 us a sweep, a third of a control tick, nearly all of it
Python around the queries. Where a space holds only what this module models
(the robots' discs and static segments: the table's edge and interior
walls), one compiled call tests every ray against every shape with
Chipmunk's formulas, operation for operation: ``cpShapeSegmentQuery`` (the
point query at the ray's start, then ``CircleSegmentQuery`` or
``cpSegmentShapeSegmentQuery``) and ``cpSpaceSegmentQueryFirst`` (the nearest
hit with alpha below 1). So the distances are pymunk's floats (tested on
crowded random worlds, and the seed experiments' files are byte-identical).
``raycast_compiled._disc_alpha`` solves the same ray-disc problem for
populations, but in ``raycast``'s arithmetic (another order of terms, so
other last bits); it is not reused here for that reason.
Chipmunk's bounding-box tree only skips shapes a ray cannot reach; this loop
visits them all, so its work grows with the shapes: up to ``MAX_SHAPES``.

Anything else in the space (movable objects, obstacles, a shape a scenario
added) sends the sweep back to pymunk. One shortcut of mechanism, not of
model: a disc's centre is its body's position, which is Chipmunk's cached
centre after every step and every ``reindex_shapes_for_body``. The centres,
and the sweeping robot's own position and heading, come from the world's one
batch read per physics step (``BodyTable.current``), read again after
``Robot.carry_to``; a body moved by hand any other way between two steps is
seen where it was at the last step (pymunk's queries would see its new
position against the shapes Chipmunk last indexed). Compiled on first use and
cached, as the other kernels are.
"""

from __future__ import annotations

import atexit
import math
import weakref
from typing import Any, ClassVar

import numpy as np
import pymunk
from pymunk._chipmunk import lib

enabled = True
"""Whether per-robot IR sweeps use the compiled queries where they apply; benchmarks turn it off."""
MAX_SHAPES = 256
"""Up to this many shapes in the space the loop over all of them is used."""

_compiled = False


def _circle_alpha(cx: float, cy: float, r: float, ax: float, ay: float, bx: float, by: float) -> float:
    """``CircleSegmentQuery`` with a ray of radius 0: the fraction where a -> b enters the disc, inf if not."""
    dax, day = ax - cx, ay - cy
    dbx, dby = bx - cx, by - cy
    rsum = r + 0.0
    aa = dax * dax + day * day
    ab = dax * dbx + day * dby
    qa = aa - 2.0 * ab + (dbx * dbx + dby * dby)
    qb = ab - aa
    det = qb * qb - qa * (aa - rsum * rsum)
    if det >= 0.0:
        t = (-qb - math.sqrt(det)) / qa
        if t >= 0.0 and t <= 1.0:
            return t
    return math.inf


def _disc_hit(cx: float, cy: float, r: float, ax: float, ay: float, bx: float, by: float) -> float:
    """``cpShapeSegmentQuery`` on a circle: a ray that starts inside or on it hits at 0."""
    dx, dy = ax - cx, ay - cy
    if math.sqrt(dx * dx + dy * dy) - r <= 0.0:
        return 0.0
    return _circle_alpha(cx, cy, r, ax, ay, bx, by)


def _segment_hit(pax: float, pay: float, pbx: float, pby: float, nx: float, ny: float, sr: float,
                 ax: float, ay: float, bx: float, by: float) -> float:
    """``cpShapeSegmentQuery`` on a segment shape (ends pa, pb, normal n, radius sr)."""
    ddx, ddy = pax - pbx, pay - pby  # cpClosetPointOnSegment(a, pa, pb)
    t = (ddx * (ax - pbx) + ddy * (ay - pby)) / (ddx * ddx + ddy * ddy)
    t = t if t < 1.0 else 1.0  # cpfclamp01: cpfmax(0, cpfmin(t, 1))
    t = 0.0 if t < 0.0 else t
    ex, ey = ax - (pbx + ddx * t), ay - (pby + ddy * t)
    if math.sqrt(ex * ex + ey * ey) - sr <= 0.0:
        return 0.0
    d = (pax - ax) * nx + (pay - ay) * ny
    r = sr + 0.0
    fnx, fny = (-nx, -ny) if d > 0.0 else (nx, ny)
    offx, offy = fnx * r - ax, fny * r - ay
    sax, say = pax + offx, pay + offy
    sbx, sby = pbx + offx, pby + offy
    dx, dy = bx - ax, by - ay
    if (dx * say - dy * sax) * (dx * sby - dy * sbx) <= 0.0:
        d_offset = d + (-r if d > 0.0 else r)
        near = -d_offset
        far = (dx * nx + dy * ny) - d_offset
        if near * far < 0.0:
            return near / (near - far)
        return math.inf
    if r != 0.0:
        first, second = _circle_alpha(pax, pay, sr, ax, ay, bx, by), _circle_alpha(pbx, pby, sr, ax, ay, bx, by)
        return first if first < second else second
    return math.inf


def _sweep(own: int, centres: np.ndarray, headings: np.ndarray, offsets: np.ndarray, angles: np.ndarray,
           range_m: float, radii: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Distance along each of robot ``own``'s rays to the nearest shape (inf: none), as
    ``ProximitySensors.distances_m``; the robot's position and heading are its row of ``centres`` and
    ``headings`` (the same floats as its body's)."""
    k = angles.shape[0]
    out = np.full(k, np.inf)
    x, y, heading = centres[own, 0], centres[own, 1], headings[own]
    c, s = math.cos(heading), math.sin(heading)
    for q in range(k):
        ox, oy = offsets[q, 0], offsets[q, 1]
        ax = x + c * ox - s * oy
        ay = y + s * ox + c * oy
        bx = ax + range_m * math.cos(heading + angles[q])
        by = ay + range_m * math.sin(heading + angles[q])
        best = 1.0
        for w in range(segments.shape[0]):
            alpha = _segment_hit(segments[w, 0], segments[w, 1], segments[w, 2], segments[w, 3], segments[w, 4],
                                 segments[w, 5], segments[w, 6], ax, ay, bx, by)
            if alpha < best:
                best = alpha
                out[q] = alpha * range_m
        for j in range(centres.shape[0]):
            if j != own:
                alpha = _disc_hit(centres[j, 0], centres[j, 1], radii[j], ax, ay, bx, by)
                if alpha < best:
                    best = alpha
                    out[q] = alpha * range_m
    return out


def _compile() -> None:
    """Replace the functions by their numba versions (each calls the others by their global names)."""
    global _circle_alpha, _disc_hit, _segment_hit, _sweep, _compiled
    from numba import njit

    _circle_alpha = njit(cache=True)(_circle_alpha)
    _disc_hit = njit(cache=True)(_disc_hit)
    _segment_hit = njit(cache=True)(_segment_hit)
    _sweep = njit(cache=True)(_sweep)
    _compiled = True


def warm() -> None:
    """Compile the sweep, or load it from the cache, now rather than at the first tick."""
    if not _compiled:
        _compile()
    _sweep(0, np.zeros((2, 2)), np.zeros(2), np.zeros((1, 2)), np.zeros(1), 0.1, np.full(2, 0.1),
           np.array([[0.0, -1.0, 0.0, 1.0, -1.0, 0.0, 0.01]]))


class CountingSpace(pymunk.Space):
    """A pymunk space that counts the calls that add or remove its shapes, bodies or joints: a RayScene
    looks at the shapes again only when the count moved (comparing them at every tick cost half a sweep).
    It counts the collision callbacks set too (``World._space_steps_directly``).

    A space still alive when the interpreter exits is emptied first (``_empty_live_spaces``): pymunk frees a
    space by listing its shapes, joints and bodies through Python callbacks, which no longer run once
    finalization has begun, so the space was freed with them still in it, and freeing its static body then
    removed it from the freed space: a world kept until exit in a ``ContextVar`` (a live viewer's listener
    may keep one) ended the process with SIGSEGV."""

    changes = 0
    handlers_set = 0
    _live: ClassVar[weakref.WeakSet[CountingSpace]] = weakref.WeakSet()

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        CountingSpace._live.add(self)

    def on_collision(self, *args: Any, **kwargs: Any) -> None:
        super().on_collision(*args, **kwargs)
        self.handlers_set += 1

    def add(self, *objs: Any) -> None:
        super().add(*objs)
        self.changes += bool(objs)  # each step ends in an add of nothing (what it deferred)

    def remove(self, *objs: Any) -> None:
        super().remove(*objs)
        self.changes += bool(objs)


@atexit.register
def _empty_live_spaces() -> None:
    for space in list(CountingSpace._live):
        space.remove(*space.constraints, *space.shapes, *space.bodies)
        static = getattr(space, "_static_body", None)  # pymunk 7 adds its static body to Chipmunk alone
        if static is not None:
            lib.cpSpaceRemoveBody(space._space, static._body)
            space._static_body = None


class RayScene:
    """A world's space as the compiled sweep sees it: the static segments, and each robot's disc, its
    centre and heading read once per physics step (and again after a robot is carried: ``moved``).
    Rebuilt when a shape is added to or removed from the space (``CountingSpace.changes``), or a robot
    to the world."""

    def __init__(self, world: Any) -> None:
        self.world = world
        self._shapes_key: tuple[int, int] | None = None
        self._modelled = False
        self._segments = np.zeros((0, 7))
        self._radii = np.zeros(0)
        self._bodies: tuple[int, np.ndarray, np.ndarray] = (-1, np.zeros((0, 2)), np.zeros(0))

    def distances_m(self, robot: Any) -> np.ndarray:
        """``robot``'s IR sweep: compiled where the space is modelled, else pymunk's queries."""
        proximity = robot.proximity
        shapes = self.shapes() if proximity.angles else None
        if shapes is not None:
            if not _compiled:
                _compile()
            _, centres, headings = self.body_state()
            return _sweep(robot.id, centres, headings, proximity.offsets_array, proximity.angles_array,
                          proximity.range_m, *shapes)
        return proximity.distances_m(robot.space, robot.body, robot.query_filter)

    def pose(self, robot: Any) -> tuple[float, float, float]:
        """``robot.pose`` (x, y, heading in [-pi, pi]) from the world's one read per physics step: the same
        floats, without pymunk's two attribute calls."""
        _, centres, headings = self.body_state()
        x, y = centres[robot.id].tolist()
        return x, y, math.remainder(headings[robot.id], math.tau)

    def shapes(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(every robot's disc radius, the static segments) where the space is modelled, else None."""
        if enabled and self._is_modelled():
            return self._radii, self._segments
        return None

    def moved(self) -> None:
        """A body moved outside a physics step: read the centres again."""
        self._bodies = (-1, *self._bodies[1:])

    def _is_modelled(self) -> bool:
        world = self.world
        key = (world.space.changes, len(world.robots))
        if key != self._shapes_key:
            self._shapes_key = key
            self._modelled = len(world.space.shapes) <= MAX_SHAPES and self._scan()
        return self._modelled

    def _scan(self) -> bool:
        """Whether every shape is a robot's centred disc or a segment of the static body, with the filters
        the sweep assumes (each robot its own group, everything else in none, every category)."""
        world = self.world
        space = world.space
        robots = {robot.shape: robot for robot in world.robots}
        segments, discs = [], 0
        everything = pymunk.ShapeFilter.ALL_CATEGORIES()
        for shape in space.shapes:
            f = shape.filter
            if f.categories != everything or f.mask != everything:
                return False
            robot = robots.get(shape)
            if robot is not None:
                if (not isinstance(shape, pymunk.Circle) or tuple(shape.offset) != (0.0, 0.0)
                        or tuple(robot.body.center_of_gravity) != (0.0, 0.0) or f.group != robot.id + 1):
                    return False
                discs += 1
            elif isinstance(shape, pymunk.Segment) and shape.body is space.static_body and f.group == 0:
                segments.append((*shape.a, *shape.b, *shape.normal, shape.radius))
            else:
                return False
        static = space.static_body
        if tuple(static.position) != (0.0, 0.0) or static.angle != 0.0:
            return False
        self._segments = np.array(segments, float).reshape(-1, 7)
        self._radii = np.array([robot.shape.radius for robot in world.robots], float)
        self.moved()
        return discs == len(world.robots)  # every robot's disc is in the space (the sweep tests them all)

    def body_state(self) -> tuple[int, np.ndarray, np.ndarray]:
        """(physics step, every robot's centre, its heading), from the world's one read per step."""
        world = self.world
        if self._bodies[0] != world.physics_steps or len(self._bodies[2]) != len(world.robots):
            world.bodies.current(world.physics_steps)
            self._bodies = (world.physics_steps, *world.bodies.centres_headings())
        return self._bodies
