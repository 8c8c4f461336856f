"""The IR sweep of ``testbed.raycast`` compiled with numba: every robot's rays against every disc and wall.

At a few dozen robots the numpy sweep is all call overhead (a k-d tree built
and some forty array operations for 80 rays); a compiled double loop over
rays, discs and wall capsules does the same geometry in a few microseconds.
The arithmetic is ``raycast``'s term by term, so results are its floats
(tested; and pymunk's ``segment_query_first``'s to rounding). Up to
``MAX_ROBOTS`` the loop tests every pair; beyond, where that would grow as
N^2, a cell grid finds the discs each robot might see (cells at least as
wide as a ray reaches to a disc's centre, and no more than about a dozen a
robot, so a sparse field is not a sea of empty cells), and the headings'
cosines and sines are numpy's, taken as ``raycast`` takes them: a large
population's readings are the floats the numpy sweep gave it. Measured
against the k-d tree sweep on the same poses: 4.8x at 1,000 robots and 3.3x
at 10,000 on tables at seed 002's density (``bench/scale.py``'s IR sweep
rows), 2.4-2.7x at 10,000 on the sparse field.

The kernels are compiled on first use and cached next to this file
(``cache=True``): the first process after an install compiles them (1.9 s
in a fresh clone here), every later one loads them (0.65 s: numba's import
and its cache; ``bench/scale.py`` loads them during setup, timed apart).
"""

from __future__ import annotations

import math

import numpy as np

enabled = True
"""Whether populations use the compiled sweep where it pays; ``bench/scale.py`` turns it off to measure it."""
MAX_ROBOTS = 128
"""Up to this many robots every pair is tested (it beat the numpy sweep's k-d tree 1.8x at 100 robots and lost
8x at 1,000); beyond, a cell grid finds the discs each robot might see."""


def _disc_alpha(ox: float, oy: float, dx: float, dy: float, cx: float, cy: float, r: float) -> float:
    mx, my = ox - cx, oy - cy
    a = dx * dx + dy * dy
    b = mx * dx + my * dy
    c = mx * mx + my * my - r * r
    disc = b * b - a * c
    if disc < 0:
        return math.inf
    alpha = (-b - math.sqrt(disc)) / a
    return alpha if 0.0 <= alpha <= 1.0 else math.inf


def _capsule_alpha(ox: float, oy: float, dx: float, dy: float, ax: float, ay: float, bx: float, by: float,
                   r: float) -> float:
    sx, sy = bx - ax, by - ay
    length = math.sqrt(sx * sx + sy * sy)
    nx, ny = -sy / length, sx / length
    side = (ox - ax) * nx + (oy - ay) * ny
    sign = 1.0 if side >= 0 else -1.0
    px, py = ax + nx * sign * r, ay + ny * sign * r
    denom = dx * nx + dy * ny
    best = math.inf
    if denom != 0:
        alpha = ((px - ox) * nx + (py - oy) * ny) / denom
        along = ((ox + alpha * dx - px) * sx + (oy + alpha * dy - py) * sy) / (length * length)
        if 0.0 <= alpha <= 1.0 and 0.0 <= along <= 1.0:
            best = alpha
    return min(best, _disc_alpha(ox, oy, dx, dy, ax, ay, r), _disc_alpha(ox, oy, dx, dy, bx, by, r))


def _sweep_robot(i: int, poses: np.ndarray, radii: np.ndarray, offsets: np.ndarray, ca: np.ndarray,
                 sa: np.ndarray, range_m: float, starts: np.ndarray, ends: np.ndarray, wall_radius: float,
                 out: np.ndarray) -> None:
    """Robot ``i``'s rays into ``out`` (one per sensor); ``ca``, ``sa``: each ray's end in the robot's frame.

    A disc or wall farther from the robot's centre than a ray can reach (the farthest sensor's offset plus the
    range, and a micrometre for rounding) is not tested: its test would give no hit (inf), which the minimum
    ignores; on a table most walls and robots are that far."""
    n = poses.shape[0]
    x, y = poses[i, 0], poses[i, 1]
    reach = _reach(offsets, range_m)
    near = np.empty(n, np.int64)
    count = 0
    for j in range(n):
        gap = reach + radii[j]
        if j != i and (poses[j, 0] - x) ** 2 + (poses[j, 1] - y) ** 2 <= gap * gap:
            near[count] = j
            count += 1
    _rays(i, math.cos(poses[i, 2]), math.sin(poses[i, 2]), near[:count], poses, radii, offsets, ca, sa, range_m,
          reach, starts, ends, wall_radius, np.empty(starts.shape[0], np.int64), out)


def _reach(offsets: np.ndarray, range_m: float) -> float:
    """How far from a robot's centre its rays reach: the farthest sensor's offset plus the range (and a
    micrometre for rounding)."""
    reach = 0.0
    for q in range(offsets.shape[0]):
        reach = max(reach, math.sqrt(offsets[q, 0] ** 2 + offsets[q, 1] ** 2))
    return reach + range_m + 1e-6


def _rays(i: int, c: float, s: float, near: np.ndarray, poses: np.ndarray, radii: np.ndarray, offsets: np.ndarray,
          ca: np.ndarray, sa: np.ndarray, range_m: float, reach: float, starts: np.ndarray, ends: np.ndarray,
          wall_radius: float, walls: np.ndarray, out: np.ndarray) -> None:
    """Robot ``i``'s rays (heading cosine ``c``, sine ``s``) against the discs ``near`` and the walls within
    ``reach`` (``walls``: room for their indices)."""
    x, y = poses[i, 0], poses[i, 1]
    wall_count = 0
    for w in range(starts.shape[0]):
        sx, sy = ends[w, 0] - starts[w, 0], ends[w, 1] - starts[w, 1]
        t = ((x - starts[w, 0]) * sx + (y - starts[w, 1]) * sy) / (sx * sx + sy * sy)
        t = min(max(t, 0.0), 1.0)
        gap = reach + wall_radius
        if (x - starts[w, 0] - t * sx) ** 2 + (y - starts[w, 1] - t * sy) ** 2 <= gap * gap:
            walls[wall_count] = w
            wall_count += 1
    for q in range(ca.shape[0]):
        ox = x + c * offsets[q, 0] - s * offsets[q, 1]
        oy = y + s * offsets[q, 0] + c * offsets[q, 1]
        dx, dy = c * ca[q] - s * sa[q], s * ca[q] + c * sa[q]
        best = math.inf
        for k in range(near.shape[0]):
            j = near[k]
            best = min(best, _disc_alpha(ox, oy, dx, dy, poses[j, 0], poses[j, 1], radii[j]))
        for k in range(wall_count):
            w = walls[k]
            best = min(best, _capsule_alpha(ox, oy, dx, dy, starts[w, 0], starts[w, 1], ends[w, 0], ends[w, 1],
                                            wall_radius))
        out[q] = best * range_m


def _grid_sweep(poses: np.ndarray, radii: np.ndarray, cos_h: np.ndarray, sin_h: np.ndarray, offsets: np.ndarray,
                ca: np.ndarray, sa: np.ndarray, range_m: float, starts: np.ndarray, ends: np.ndarray,
                wall_radius: float) -> np.ndarray:
    """Every robot's rays, the discs each might hit found in a grid of square cells at least as wide as a ray
    reaches to the farthest disc's centre (so they lie in the robot's cell and the eight around it), and wide
    enough that there are at most about a dozen cells a robot (a sparse field is not a grid of empty cells)."""
    n, k = poses.shape[0], ca.shape[0]
    out = np.empty((n, k))
    reach = _reach(offsets, range_m)
    x0, y0 = poses[:, 0].min(), poses[:, 1].min()
    width_m, height_m = poses[:, 0].max() - x0, poses[:, 1].max() - y0
    cell_m = max(reach + radii.max(), math.sqrt(width_m * height_m / (4 * n)), (width_m + height_m) / (4 * n))
    columns = int(width_m / cell_m) + 1
    rows = int(height_m / cell_m) + 1
    cell = np.empty(n, np.int64)
    first = np.zeros(columns * rows + 1, np.int64)  # robots of cell c: order[first[c]:first[c + 1]]
    for i in range(n):
        cell[i] = int((poses[i, 0] - x0) / cell_m) * rows + int((poses[i, 1] - y0) / cell_m)
        first[cell[i] + 1] += 1
    for c in range(columns * rows):
        first[c + 1] += first[c]
    order = np.empty(n, np.int64)
    filled = first[:-1].copy()
    for i in range(n):  # (robots in index order within a cell)
        order[filled[cell[i]]] = i
        filled[cell[i]] += 1
    near, walls = np.empty(n, np.int64), np.empty(starts.shape[0], np.int64)
    for i in range(n):
        x, y = poses[i, 0], poses[i, 1]
        column, row = cell[i] // rows, cell[i] % rows
        count = 0
        for a in range(max(column - 1, 0), min(column + 2, columns)):
            for b in range(max(row - 1, 0), min(row + 2, rows)):
                for at in range(first[a * rows + b], first[a * rows + b + 1]):
                    j = order[at]
                    gap = reach + radii[j]
                    if j != i and (poses[j, 0] - x) ** 2 + (poses[j, 1] - y) ** 2 <= gap * gap:
                        near[count] = j
                        count += 1
        _rays(i, cos_h[i], sin_h[i], near[:count], poses, radii, offsets, ca, sa, range_m, reach, starts, ends,
              wall_radius, walls, out[i])
    return out


def _ray_ends(angles: np.ndarray, range_m: float) -> tuple[np.ndarray, np.ndarray]:
    k = angles.shape[0]
    ca = np.empty(k)
    sa = np.empty(k)
    for q in range(k):
        ca[q], sa[q] = range_m * math.cos(angles[q]), range_m * math.sin(angles[q])
    return ca, sa


def _sweep(poses: np.ndarray, radii: np.ndarray, offsets: np.ndarray, angles: np.ndarray, range_m: float,
           starts: np.ndarray, ends: np.ndarray, wall_radius: float) -> np.ndarray:
    n, k = poses.shape[0], angles.shape[0]
    out = np.empty((n, k))
    ca, sa = _ray_ends(angles, range_m)
    for i in range(n):
        _sweep_robot(i, poses, radii, offsets, ca, sa, range_m, starts, ends, wall_radius, out[i])
    return out


_compiled = False


def _compile() -> None:
    """Replace the functions by their numba versions (each calls the others by their global names)."""
    global _disc_alpha, _capsule_alpha, _sweep_robot, _reach, _rays, _grid_sweep, _ray_ends, _sweep, _compiled
    from numba import njit

    _disc_alpha = njit(cache=True)(_disc_alpha)
    _capsule_alpha = njit(cache=True)(_capsule_alpha)
    _reach = njit(cache=True)(_reach)
    _rays = njit(cache=True)(_rays)
    _sweep_robot = njit(cache=True)(_sweep_robot)
    _grid_sweep = njit(cache=True)(_grid_sweep)
    _ray_ends = njit(cache=True)(_ray_ends)
    _sweep = njit(cache=True)(_sweep)
    _compiled = True


def warm() -> None:
    """Compile the sweep, or load it from the cache, now rather than at the first sweep."""
    ray_distances_m(np.zeros((2, 3)), np.full(2, 0.1), np.zeros((1, 2)), np.zeros(1), 1.0)


def use_for(robots: int) -> bool:
    """Whether a sweep of this many robots runs compiled: any number, while the switch is on (all pairs up to
    ``MAX_ROBOTS``, a cell grid beyond)."""
    return enabled


def ray_distances_m(poses: np.ndarray, radii_m: np.ndarray, offsets_m: np.ndarray, angles_rad: np.ndarray,
                    range_m: float, walls: tuple[np.ndarray, np.ndarray, float] | None = None) -> np.ndarray:
    """``raycast.ray_distances_m``, compiled: its floats (tested). Beyond ``MAX_ROBOTS`` the discs come from a
    cell grid, and the cosines and sines are numpy's, taken as ``raycast`` takes them, so that a population
    gets the floats it got from the numpy sweep there before."""
    if not _compiled:
        _compile()
    starts, ends, radius = walls if walls is not None else (np.zeros((0, 2)), np.zeros((0, 2)), 0.0)
    poses = np.ascontiguousarray(poses, float)
    radii_m, offsets_m = np.ascontiguousarray(radii_m, float), np.ascontiguousarray(offsets_m, float)
    angles_rad = np.ascontiguousarray(angles_rad, float)
    starts, ends = np.ascontiguousarray(starts, float).reshape(-1, 2), np.ascontiguousarray(ends, float).reshape(-1, 2)
    if len(poses) <= MAX_ROBOTS:
        return _sweep(poses, radii_m, offsets_m, angles_rad, float(range_m), starts, ends, float(radius))
    if not len(angles_rad):
        return np.zeros((len(poses), 0))
    h = poses[:, 2]
    return _grid_sweep(poses, radii_m, np.cos(h), np.sin(h), offsets_m, range_m * np.cos(angles_rad),
                       range_m * np.sin(angles_rad), float(range_m), starts, ends, float(radius))
